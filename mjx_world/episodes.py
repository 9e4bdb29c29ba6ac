"""Running compiled trees in the world: the world leaf function, batched episodes and verdicts.

* :func:`world_leaf` is the interpreter's leaf function over :class:`EpisodeLeafState` (the world, the task and
  profile tables as arrays, and the first and last failing primitive). Primitive leaves step the world (:mod:`mjx_world.primitives`), condition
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
from mjx_world.primitives import (NO_NOISE, PRIMITIVES, NoiseConfig, ProfileTables, WorldStatics, compile_tables,
                                  statics_from_task, step_with)
from mjx_world.state import WorldState

DIALECT = {"omnigibson": "thesis_executor", "strict": "btcpp"}
DEFAULT_MAX_TICKS = 1000   # the thesis executor's --max-ticks default


CAPACITY_BUCKETS = (32, 64, 128, 256)


def capacity_bucket(n: int) -> int:
    """The object capacity a world of ``n`` slots is padded to (one compiled runner per bucket)."""
    return next(b for b in CAPACITY_BUCKETS if n <= b)


def sample_bucket(n: int) -> int:
    """The number of program rows S is padded to (powers of two from 8), so groups share one compile."""
    b = 8
    while b < n:
        b *= 2
    return b


def pad_state(state: WorldState, capacity: int) -> WorldState:
    """Pad a (possibly batched) state with absent slots up to ``capacity`` objects."""
    extra = capacity - state.capacity
    if extra == 0:
        return state
    lead = state.present.ndim - 1

    def pad(x, axes, fill):
        widths = [(0, 0)] * x.ndim
        for ax in axes:
            widths[lead + ax] = (0, extra)
        return jnp.pad(x, widths, constant_values=fill)

    return state.replace(present=pad(state.present, [0], False), binary=pad(state.binary, [1, 2], False),
                         unary=pad(state.unary, [1], False), room=pad(state.room, [0], -1),
                         pose=pad(state.pose, [0], 0.0))


def unpad_state(state: WorldState, capacity: int) -> WorldState:
    """Inverse of :func:`pad_state` (any leading batch axes)."""
    return state.replace(present=state.present[..., :capacity], binary=state.binary[..., :capacity, :capacity],
                         unary=state.unary[..., :capacity], room=state.room[..., :capacity],
                         pose=state.pose[..., :capacity, :])


@pytree_dataclass
class WorldContext:
    """Everything task- and profile-specific the world leaf needs, as arrays (traced, not closed over)."""

    statics: WorldStatics
    tables: ProfileTables
    noise: jax.Array          # float32[P+1] action-failure probability per primitive row


def make_context(task, profile: str = "omnigibson", noise: NoiseConfig = NO_NOISE,
                 capacity: int | None = None) -> WorldContext:
    st = statics_from_task(task)
    if capacity is not None:
        st = st.padded(capacity)
    return WorldContext(st, compile_tables(profile), noise.table())


@pytree_dataclass
class EpisodeLeafState:
    """The interpreter's leaf state for world episodes."""

    world: WorldState
    ctx: WorldContext
    first_fail_node: jax.Array   # int32[] node of the first failing primitive (-1 none)
    first_fail_prim: jax.Array   # int32[] its primitive id
    first_fail_code: jax.Array   # int32[] its failure code
    last_fail_node: jax.Array    # int32[] the latest failing primitive (the one that failed the tree)
    last_fail_prim: jax.Array
    last_fail_code: jax.Array
    n_actions: jax.Array         # int32[] primitive executions


def init_leaf_state(world: WorldState, ctx: WorldContext) -> EpisodeLeafState:
    m = jnp.asarray(-1, jnp.int32)
    z = jnp.asarray(0, jnp.int32)
    return EpisodeLeafState(world, ctx, m, m, z, m, m, z, z)


def world_leaf(ls: EpisodeLeafState, node, primitive, args, key):
    """The world leaf function (interpreter protocol): primitives step the world, conditions query it."""
    args = jnp.asarray(args, jnp.int32)
    obj = jnp.where(args[0] != -1, args[0], args[1])          # first given object port
    c = ls.ctx
    world, st_p, code = step_with(ls.world, primitive, jnp.stack([obj, args[1]]), key, c.statics, c.tables, c.noise)
    is_cond = primitive >= conditions.CONDITION_BASE
    st_c = conditions.condition_status(ls.world, primitive, args)
    failed = ~is_cond & (code != F.NONE)
    first = failed & (ls.first_fail_code == F.NONE)
    pick = lambda cnd, new, old: jnp.where(cnd, new, old).astype(jnp.int32)
    ls = ls.replace(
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
    final: WorldState          # [S, M, ...]  final world states (task capacity)
    trace_status: jax.Array    # int32[S, Tt]     root status per tick of the traced instance (-1 after)
    trace_ticked: jax.Array    # int32[S, Tt, L]  leaf nodes ticked per tick of the traced instance


#: Number of times the batched episode runner has been traced (tests prove compiles are shared).
TRACE_COUNT = {"batched": 0}


def _one(program, world, ctx, key, *, max_ticks, mode, record_trace=False):
    r = interpreter.run(program, init_leaf_state(world, ctx), key, leaf_fn=world_leaf, max_ticks=max_ticks,
                        mode=mode, record_trace=record_trace)
    ls = r.leaf_state
    out = dict(status=r.status, ticks=r.ticks, fail_primitive=ls.last_fail_prim, fail_code=ls.last_fail_code,
               fail_node=ls.last_fail_node, first_fail_primitive=ls.first_fail_prim,
               first_fail_code=ls.first_fail_code, n_actions=ls.n_actions, error=r.error, final=ls.world)
    return out, (r.trace_status, r.trace_ticked)


@functools.lru_cache(maxsize=None)
def _runners(max_ticks: int, mode: str):
    """Jitted runners shared by every task and profile (tables are arguments); jit caches per shape."""

    def batched(programs, worlds, ctx, keys):
        TRACE_COUNT["batched"] += 1
        f = lambda p, w, k: _one(p, w, ctx, k, max_ticks=max_ticks, mode=mode)[0]
        return jax.vmap(jax.vmap(f, in_axes=(None, 0, 0)), in_axes=(0, None, 0))(programs, worlds, keys)

    def traced(programs, world, ctx, keys):
        f = lambda p, k: _one(p, world, ctx, k, max_ticks=max_ticks, mode=mode, record_trace=True)[1]
        return jax.vmap(f)(programs, keys)

    return jax.jit(batched), jax.jit(traced)


@functools.lru_cache(maxsize=None)
def _goal_fns(task):
    """Jitted goal over [S, M] final states and over [M] instances (per task: the goal is its structure)."""
    goal = compile_goal(task)
    return jax.jit(jax.vmap(jax.vmap(goal))), jax.jit(jax.vmap(goal))


def run_episodes(programs: program_mod.TickProgram, instances: WorldState, key, *, task, profile: str = "omnigibson",
                 max_ticks: int = DEFAULT_MAX_TICKS, noise: NoiseConfig = NO_NOISE, mode: str = "tick_once",
                 trace_instance: int | None = None) -> EpisodeResult:
    """Run stacked ``programs`` [S] on every one of ``instances`` [M] in one batched, jitted call.

    Worlds are padded to a capacity bucket and S to a sample bucket, and the task/profile tables are passed
    as arrays, so one compiled runner serves every task, profile and tree of the same bucket. Keys are split
    per (sample, instance). ``trace_instance``: also record the per-tick trace (root status, leaf nodes
    ticked) of that instance for every sample. The goal is evaluated on every final state.
    """
    s = programs.kind.shape[0]
    m = instances.present.shape[0]
    cap = capacity_bucket(task.capacity)
    sb = sample_bucket(s)
    progs = jax.tree_util.tree_map(lambda x: jnp.concatenate([x, jnp.broadcast_to(x[:1], (sb - s,) + x.shape[1:])]),
                                   programs) if sb > s else programs
    worlds = pad_state(instances, cap)
    ctx = make_context(task, profile, noise, cap)
    keys = jax.random.split(key, sb * m)
    keys = keys.reshape((sb, m) + keys.shape[1:])
    batched, traced = _runners(int(max_ticks), mode)
    out = batched(progs, worlds, ctx, keys)
    out = {k: (v[:s] if k != "final" else jax.tree_util.tree_map(lambda x: x[:s], v)) for k, v in out.items()}
    out["final"] = unpad_state(out["final"], task.capacity)
    goal_sm, _ = _goal_fns(task)
    out["goal_satisfied"], out["goal_terms"] = goal_sm(out["final"])
    if trace_instance is not None:
        one = jax.tree_util.tree_map(lambda x: x[trace_instance], worlds)
        ts, tt = traced(progs, one, ctx, keys[:, trace_instance])
        ts, tt = ts[:s], tt[:s]
    else:
        ts, tt = jnp.zeros((s, 0), jnp.int32), jnp.zeros((s, 0, 0), jnp.int32)
    return EpisodeResult(trace_status=ts, trace_ticked=tt, **out)


def goal_on_instances(task, instances: WorldState):
    """(satisfied bool[M], terms bool[M, T]) of the untouched instances (the verdict of trees never run)."""
    return _goal_fns(task)[1](instances)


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


def stack_samples(samples: Sequence[Sample], bucket: int | None = None) -> program_mod.TickProgram:
    """Stack the samples' programs [S] (placeholders for non-runnable ones), padded to one bucket (at least
    ``bucket``, so that several groups can share one compiled runner)."""
    progs = [s.compiled.program if s.runnable else _placeholder() for s in samples]
    size = max([p.size for p in progs] + [bucket or 0])
    return program_mod.stack([program_mod.pad(p, size) for p in progs])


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
                max_ticks: int = DEFAULT_MAX_TICKS, noise: NoiseConfig = NO_NOISE, bucket: int | None = None
                ) -> list[list[dict]]:
    """Verdicts [S][M] of compiled samples on instances (one batched call for all runnable samples)."""
    res = run_episodes(stack_samples(samples, bucket), instances, key, task=task, profile=profile, max_ticks=max_ticks,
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
