"""Running compiled trees in the world: the world leaf function, batched episodes and verdicts.

* :func:`make_leaf_fn` is the interpreter's leaf function over :class:`EpisodeLeafState` (the world plus the
  first and last failing primitive). Primitive leaves step the world (:mod:`mjx_world.primitives`), condition
  leaves (ids >= 100) query it (:mod:`mjx_world.conditions`).
* :func:`run_episodes` runs S programs x M instances under ``jit(vmap(vmap(...)))`` and evaluates the goal on
  every final state: :class:`EpisodeResult` arrays [S, M].
* :func:`compile_sample` turns raw model text (or an executed XML string) into a program with the front end
  (``bt_compile.pipeline.compile_output``), in the dialect of the profile: ``omnigibson`` = the thesis'
  executor, ``strict`` = BehaviorTree.CPP.
* :func:`verdicts` turns both into per-episode verdict dicts (architecture.md's replay contract).

Ticking uses BT.CPP ``tick_once`` per episode tick (the thesis executor ran a whole plan inside one tick);
``ticks`` counts those calls.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile import ast, interpreter, program as program_mod
from bt_compile import status as S
from bt_compile.pytree import pytree_dataclass
from mjx_world import conditions, failures as F
from mjx_world.generator import canonical_state
from mjx_world.goal import compile_goal
from mjx_world.names import make_resolve_arg
from mjx_world.primitives import NO_NOISE, PRIMITIVES, NoiseConfig, make_step, statics_from_task
from mjx_world.state import WorldState

DIALECT = {"omnigibson": "thesis_executor", "strict": "btcpp"}
DEFAULT_MAX_TICKS = 1000   # the thesis executor's --max-ticks default


@pytree_dataclass
class EpisodeLeafState:
    """The interpreter's leaf state for world episodes."""

    world: WorldState
    first_fail_node: jax.Array   # int32[] node of the first failing primitive (-1 none)
    first_fail_prim: jax.Array   # int32[] its primitive id
    first_fail_code: jax.Array   # int32[] its failure code
    last_fail_node: jax.Array    # int32[] the latest failing primitive (the one that failed the tree)
    last_fail_prim: jax.Array
    last_fail_code: jax.Array
    n_actions: jax.Array         # int32[] primitive executions


def init_leaf_state(world: WorldState) -> EpisodeLeafState:
    m = jnp.asarray(-1, jnp.int32)
    z = jnp.asarray(0, jnp.int32)
    return EpisodeLeafState(world, m, m, z, m, m, z, z)


def make_leaf_fn(statics, profile: str = "omnigibson", noise: NoiseConfig = NO_NOISE):
    """``leaf_fn(leaf_state, node, primitive, args, key) -> (leaf_state, status)`` for the interpreter."""
    step = make_step(statics, profile, noise)

    def leaf_fn(ls: EpisodeLeafState, node, primitive, args, key):
        args = jnp.asarray(args, jnp.int32)
        obj = jnp.where(args[0] != -1, args[0], args[1])          # first given object port
        world, st_p, code = step(ls.world, primitive, jnp.stack([obj, args[1]]), key)
        is_cond = primitive >= conditions.CONDITION_BASE
        st_c = conditions.condition_status(ls.world, primitive, args)
        failed = ~is_cond & (code != F.NONE)
        first = failed & (ls.first_fail_code == F.NONE)
        pick = lambda c, new, old: jnp.where(c, new, old).astype(jnp.int32)
        ls = EpisodeLeafState(
            world=jax.tree_util.tree_map(lambda a, b: jnp.where(is_cond, a, b), ls.world, world),
            first_fail_node=pick(first, node, ls.first_fail_node),
            first_fail_prim=pick(first, primitive, ls.first_fail_prim),
            first_fail_code=pick(first, code, ls.first_fail_code),
            last_fail_node=pick(failed, node, ls.last_fail_node),
            last_fail_prim=pick(failed, primitive, ls.last_fail_prim),
            last_fail_code=pick(failed, code, ls.last_fail_code),
            n_actions=ls.n_actions + (~is_cond).astype(jnp.int32),
        )
        return ls, jnp.where(is_cond, st_c, st_p).astype(jnp.int32)

    return leaf_fn


@pytree_dataclass
class EpisodeResult:
    """Per (sample, instance) outcome, arrays [S, M] (T = goal terms)."""

    status: jax.Array          # int32[S, M]  root status (RUNNING: tick limit, ERROR: broken contract)
    goal_satisfied: jax.Array  # bool[S, M]
    goal_terms: jax.Array      # bool[S, M, T]
    ticks: jax.Array           # int32[S, M]  tick_once calls
    fail_primitive: jax.Array  # int32[S, M]  primitive id of the last failing primitive (-1 none)
    fail_code: jax.Array       # int32[S, M]  its failure code (failures.NONE if none failed)
    fail_node: jax.Array       # int32[S, M]  its node index
    first_fail_primitive: jax.Array  # int32[S, M]
    first_fail_code: jax.Array       # int32[S, M]
    n_actions: jax.Array       # int32[S, M]  primitive executions
    error: jax.Array           # int32[S, M]  interpreter ERR_* code
    final: WorldState          # [S, M, ...]  final world states
    trace_status: jax.Array    # int32[S, Tt]     root status per tick of the traced instance (-1 after)
    trace_ticked: jax.Array    # int32[S, Tt, L]  leaf nodes ticked per tick of the traced instance


@functools.lru_cache(maxsize=64)
def _episode_fns(task, profile: str, max_ticks: int, noise: NoiseConfig, mode: str):
    """Cached jitted (batched run, traced single-instance run, goal on instances) for one configuration."""
    leaf_fn = make_leaf_fn(statics_from_task(task), profile, noise)
    goal = compile_goal(task)

    def one(program, world, key, record_trace=False):
        r = interpreter.run(program, init_leaf_state(world), key, leaf_fn=leaf_fn, max_ticks=max_ticks,
                            mode=mode, record_trace=record_trace)
        sat, terms = goal(r.leaf_state.world)
        ls = r.leaf_state
        out = dict(status=r.status, goal_satisfied=sat, goal_terms=terms, ticks=r.ticks,
                   fail_primitive=ls.last_fail_prim, fail_code=ls.last_fail_code, fail_node=ls.last_fail_node,
                   first_fail_primitive=ls.first_fail_prim, first_fail_code=ls.first_fail_code,
                   n_actions=ls.n_actions, error=r.error, final=ls.world)
        return out, (r.trace_status, r.trace_ticked)

    batched = jax.jit(jax.vmap(jax.vmap(lambda p, w, k: one(p, w, k)[0], in_axes=(None, 0, 0)),
                               in_axes=(0, None, 0)))
    traced = jax.jit(jax.vmap(lambda p, w, k: one(p, w, k, record_trace=True)[1], in_axes=(0, None, 0)))
    goal_only = jax.jit(jax.vmap(goal))
    return batched, traced, goal_only


def run_episodes(programs: program_mod.TickProgram, instances: WorldState, key, *, task, profile: str = "omnigibson",
                 max_ticks: int = DEFAULT_MAX_TICKS, noise: NoiseConfig = NO_NOISE, mode: str = "tick_once",
                 trace_instance: int | None = None) -> EpisodeResult:
    """Run stacked ``programs`` [S] on every one of ``instances`` [M] (one batched, cached, jitted call).

    Keys are split per (sample, instance). ``trace_instance``: also record the per-tick trace (root status,
    leaf nodes ticked) of that instance for every sample.
    """
    s = programs.kind.shape[0]
    m = instances.present.shape[0]
    batched, traced, _ = _episode_fns(task, profile, int(max_ticks), noise, mode)
    keys = jax.random.split(key, s * m)
    keys = keys.reshape((s, m) + keys.shape[1:])
    out = batched(programs, instances, keys)
    if trace_instance is not None:
        one = jax.tree_util.tree_map(lambda x: x[trace_instance], instances)
        ts, tt = traced(programs, one, keys[:, trace_instance])
    else:
        ts, tt = jnp.zeros((s, 0), jnp.int32), jnp.zeros((s, 0, 0), jnp.int32)
    return EpisodeResult(trace_status=ts, trace_ticked=tt, **out)


def goal_on_instances(task, instances: WorldState):
    """(satisfied bool[M], terms bool[M, T]) of the untouched instances (the verdict of trees never run)."""
    _, _, goal_only = _episode_fns(task, "omnigibson", 1, NO_NOISE, "tick_once")
    return goal_only(instances)


# ---------------------------------------------------------------------------------------------- compiling
@dataclass(frozen=True)
class Sample:
    """One model output compiled for one task: ``compiled`` is bt_compile's ``Compiled``."""

    id: str
    compiled: Any

    @property
    def runnable(self) -> bool:
        return self.compiled.program is not None


def compile_sample(text: str | None, task, *, profile: str = "omnigibson", is_xml: bool = False,
                   mapping: Mapping[str, str] | None = None, id: str = "") -> Sample:
    """Compile raw model text (``is_xml=False``: extracted like the thesis did) or an executed XML string."""
    from bt_compile.pipeline import compile_output

    compiled = compile_output("" if text is None else text, dialect=DIALECT[profile], lexical="exact",
                              extraction="none" if is_xml else "thesis",
                              resolve_arg=make_resolve_arg(task, profile=profile, mapping=mapping))
    return Sample(id, compiled)


@functools.lru_cache(maxsize=1)
def _placeholder() -> program_mod.TickProgram:
    """A one-node program standing in for samples that never run (their results are masked)."""
    node = ast.Node(tag="AlwaysFailure", id="AlwaysFailure")
    return program_mod.compile_tree(node, resolve_leaf=lambda n: (1, -1))


def stack_samples(samples: Sequence[Sample]) -> program_mod.TickProgram:
    """Stack the samples' programs [S] (placeholders for non-runnable ones), padded to one bucket."""
    progs = [s.compiled.program if s.runnable else _placeholder() for s in samples]
    return program_mod.stack(progs)


# ---------------------------------------------------------------------------------------------- verdicts
def _detail_goal(task, terms) -> str:
    unmet = [t for t, ok in zip(task.goal_terms, terms) if not ok]
    return "unsatisfied: " + "; ".join(unmet) if unmet else ""


def verdict(sample: Sample, task, r: Mapping[str, np.ndarray], goal0: tuple[bool, np.ndarray]) -> dict:
    """The verdict of one (sample, instance): ``r`` holds that episode's EpisodeResult entries (numpy scalars),
    ``goal0`` the goal of the untouched instance (used when the tree never runs)."""
    if not sample.runnable:
        sat, terms = bool(goal0[0]), np.asarray(goal0[1])
        diag = next((d.message for d in sample.compiled.diagnostics if d.severity == "error"), "")
        return dict(success=sat, bt_status="IDLE", bt_success=False, goal_satisfied=sat, ticks=0,
                    terms=[bool(x) for x in terms],
                    failure=dict(klass="none" if sat else (sample.compiled.failure_class or "malformed_xml"),
                                 primitive=None, detail=diag[:300]))
    sat = bool(r["goal_satisfied"])
    terms = np.asarray(r["goal_terms"])
    status = int(r["status"])
    code, prim = int(r["fail_code"]), int(r["fail_primitive"])
    prim_name = PRIMITIVES[prim] if 0 <= prim < len(PRIMITIVES) else (None if prim < -1 else "UNKNOWN")
    if sat:
        fail = dict(klass="none", primitive=None, detail="")
    elif status == S.RUNNING:
        fail = dict(klass="tick_limit", primitive=None, detail=f"root RUNNING after {int(r['ticks'])} ticks")
    elif status == S.ERROR:
        err = interpreter.ERROR_NAMES[int(r["error"])] if int(r["error"]) < len(interpreter.ERROR_NAMES) else "?"
        fail = dict(klass="bad_parameters" if err == "missing_param" else "unsupported_node", primitive=None,
                    detail=f"interpreter error: {err}")
    elif status == S.FAILURE and code != F.NONE:
        fail = dict(klass=F.failure_class(code), primitive=prim_name, detail=F.name(code))
    else:
        fail = dict(klass="goal_unmet", primitive=None, detail=_detail_goal(task, terms))
    return dict(success=sat, bt_status=S.name(status), bt_success=status == S.SUCCESS, goal_satisfied=sat,
                ticks=int(r["ticks"]), terms=[bool(x) for x in terms], failure=fail)


def run_samples(samples: Sequence[Sample], task, instances: WorldState, key, *, profile: str = "omnigibson",
                max_ticks: int = DEFAULT_MAX_TICKS, noise: NoiseConfig = NO_NOISE) -> list[list[dict]]:
    """Verdicts [S][M] of compiled samples on instances (one batched call for all runnable samples)."""
    res = run_episodes(stack_samples(samples), instances, key, task=task, profile=profile, max_ticks=max_ticks,
                       noise=noise)
    host = {k: np.asarray(v) for k, v in res.__dict__.items() if k not in ("final", "trace_status", "trace_ticked")}
    g_sat, g_terms = (np.asarray(x) for x in goal_on_instances(task, instances))
    out = []
    for i, smp in enumerate(samples):
        row = []
        for j in range(instances.present.shape[0]):
            row.append(verdict(smp, task, {k: v[i, j] for k, v in host.items()}, (g_sat[j], g_terms[j])))
        out.append(row)
    return out


def canonical_instances(task, m: int = 1) -> WorldState:
    """M copies of the canonical instance, stacked."""
    c = canonical_state(task)
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (m,) + x.shape), c)
