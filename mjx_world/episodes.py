"""Compiling model outputs for a task (the compile side of the run stage, :mod:`mjx_world.evaluate`).

* :func:`compile_sample` turns raw model text (or an executed XML string) into a program with the front end
  (``bt_compile.pipeline.compile_output``), in the dialect of the profile: ``omnigibson`` = the thesis'
  executor, ``strict`` = BehaviorTree.CPP; :func:`stack_samples` stacks the programs of several samples.
* :class:`WorldContext`: the task and profile tables the world leaf (:mod:`mjx_world.leaf`) reads.

Running them, verdicts and the classifier live in :mod:`mjx_world.evaluate`.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import jax
import jax.numpy as jnp

from bt_compile import ast, program as program_mod
from bt_compile.pytree import pytree_dataclass
from mjx_world.generator import canonical_state
from mjx_world.names import make_resolve_arg
from mjx_world.profiles import as_profile
from mjx_world.primitives import ProfileTables, WorldStatics
from mjx_world.state import WorldState
from bt_compile.pipeline import compile_output

@pytree_dataclass
class WorldContext:
    """Everything task- and profile-specific the world leaf needs, as arrays (traced, not closed over)."""

    statics: WorldStatics
    tables: ProfileTables
    noise: Any                # mjx_world.outcomes.OutcomeTable: the outcome model, or uniform noise per
                              # primitive row (one pytree structure: one compiled runner for both)


# ---------------------------------------------------------------------------------------------- compiling
@dataclass(frozen=True)
class CompiledSample:
    """One model output compiled for one task: ``compiled`` is bt_compile's ``Compiled``."""

    id: str
    compiled: Any

    @property
    def runnable(self) -> bool:
        return self.compiled.program is not None


def compile_sample(text: str | None, task, *, profile: str = "omnigibson", is_xml: bool = False,
                   mapping: Mapping[str, str] | None = None, id: str = "", lexical: str = "exact") -> CompiledSample:
    """Compile raw model text (``is_xml=False``: extracted like the thesis did) or an executed XML string.
    ``lexical``: ``exact`` (the thesis executor: canonical primitive names only) or ``lenient`` (synonyms and
    case variants are rewritten to the canonical primitive, bt_compile.library)."""

    compiled = compile_output("" if text is None else text, dialect=as_profile(profile).dialect, lexical=lexical,
                              extraction="none" if is_xml else "thesis",
                              resolve_arg=make_resolve_arg(task, profile=profile, mapping=mapping))
    return CompiledSample(id, compiled)


@functools.lru_cache(maxsize=1)
def _placeholder() -> program_mod.TickProgram:
    """A one-node program standing in for samples that never run (their results are masked)."""
    node = ast.Node(tag="AlwaysFailure", id="AlwaysFailure")
    return program_mod.compile_tree(node, resolve_leaf=lambda n: (1, -1))


def stack_samples(samples: Sequence[CompiledSample], bucket: int | None = None) -> program_mod.TickProgram:
    """Stack the samples' programs [S] (placeholders for non-runnable ones), padded to one bucket (at least
    ``bucket``, so that several groups can share one compiled runner)."""
    progs = [s.compiled.program if s.runnable else _placeholder() for s in samples]
    size = max([p.size for p in progs] + [bucket or 0])
    return program_mod.stack([program_mod.pad(p, size) for p in progs])


def canonical_instances(task, m: int = 1) -> WorldState:
    """M copies of the canonical instance, stacked."""
    c = canonical_state(task)
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (m,) + x.shape), c)
