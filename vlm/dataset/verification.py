"""Verification: every label compiled (BT.CPP v4, lenient lexicon) and run by ``mjx_world.evaluate`` on the
very instance it was planned from; and the instances a dataset uses."""
from __future__ import annotations

import hashlib
from typing import Sequence

import jax
import numpy as np

from bt_compile import program as program_mod, status as S
from bt_compile.pipeline import compile_output
from mjx_world.evaluate import evaluate
from mjx_world.generator import canonical_state, sample_instances
from mjx_world.names import make_resolve_arg


def compile_label(xml: str, task, profile: str):
    """A label compiled as BT.CPP v4 with the lenient lexicon (synonyms, solitary and two-parameter forms map
    to canonical primitives) and the world's name resolution: ``bt_compile.pipeline.Compiled``."""
    return compile_output(xml, dialect="btcpp", lexical="lenient", extraction="none",
                          resolve_arg=make_resolve_arg(task, profile=profile))


def verify(task, xmls: Sequence[str], state, *, profile: str, bucket: int = 64):
    """Run every label of ``xmls`` on the one instance ``state``: bool[S], True where it compiled, returned
    SUCCESS and satisfied the BDDL goal. Programs are padded to one size (at least ``bucket``) and one
    instance is run per call, so every activity and instance shares one compiled episode runner."""
    compiled = [compile_label(x, task, profile) for x in xmls]
    ok = np.array([c.program is not None for c in compiled])
    if not ok.any():
        return ok
    progs = [c.program for c in compiled if c.program is not None]
    size = max([p.size for p in progs] + [bucket])
    stacked = program_mod.stack([program_mod.pad(c.program if c.program is not None else progs[0], size)
                                 for c in compiled])
    one = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], state)
    res = evaluate(stacked, task, one, jax.random.PRNGKey(0), profile=profile)
    good = (np.asarray(res.status)[:, 0] == S.SUCCESS) & np.asarray(res.goal_satisfied)[:, 0]
    return ok & good


def instances_for(task, n: int, seed: int = 0):
    """The ``n`` instances a dataset uses for ``task`` (numpy, leading axis n): instance 0 is the canonical
    one, the others ``mjx_world.generator.sample_instances`` draws with a key derived from (seed, activity)."""
    canon = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    drawn = jax.tree_util.tree_map(np.asarray, sample_instances(task, jax.random.PRNGKey(stable_seed(seed, task.activity) % 2**31),
                                                                max(n, 1)))
    return jax.tree_util.tree_map(lambda a, c: np.concatenate([c[None], a[1:]])[:n], drawn, canon)


def stable_seed(*parts) -> int:
    return int.from_bytes(hashlib.sha256("/".join(map(str, parts)).encode()).digest()[:8], "little")
