"""Running compiled trees in the world: the world leaf function, batched episodes and verdicts.

* :func:`world_leaf` is the interpreter's leaf function over :class:`EpisodeLeafState` (the world, the task and
  profile tables as arrays, and the first and last failing primitive). Primitive leaves step the world (:mod:`mjx_world.primitives`), condition
  leaves (ids >= 100) query it (:mod:`mjx_world.conditions`).
* :func:`run_episodes` runs S programs x M instances in fixed-size chunks of flattened
  (sample, instance) rows under one ``jit(vmap(...))`` and evaluates the goal on every final state on the host: :class:`EpisodeResult` arrays [S, M].
* :func:`compile_sample` turns raw model text (or an executed XML string) into a program with the front end
  (``bt_compile.pipeline.compile_output``), in the dialect of the profile: ``omnigibson`` = the thesis'
  executor, ``strict`` = BehaviorTree.CPP.
* :func:`verdicts` turns both into per-episode verdict dicts (architecture.md's replay contract).

Ticking uses BT.CPP ``tick_once`` per episode tick (the thesis executor ran a whole plan inside one tick);
``ticks`` counts those calls. The interpreter runs with ``sync_leaves=True``: a world step costs far more than a
control-node event, so under ``vmap`` every lane first runs its control events (which never touch the world
state) up to its next leaf call, and then all lanes step the world together, once per leaf call.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile import ast, flow, interpreter, program as program_mod
from bt_compile import status as S
from bt_compile.pytree import pytree_dataclass
from mjx_world import conditions, failures as F
from mjx_world.generator import canonical_state
from mjx_world.goal import compile_goal_host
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
    """Pad a (possibly batched) state with absent slots up to ``capacity`` objects (NumPy or JAX arrays)."""
    extra = capacity - state.capacity
    if extra == 0:
        return state
    lead = state.present.ndim - 1

    def pad(x, axes, fill):
        widths = [(0, 0)] * x.ndim
        for ax in axes:
            widths[lead + ax] = (0, extra)
        xp = np if isinstance(x, np.ndarray) else jnp        # host arrays stay on the host (no XLA op)
        return xp.pad(x, widths, constant_values=fill)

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
    """The interpreter's leaf state for world episodes. The task tables (:class:`WorldContext`) are not part
    of it: the leaf closes over them (:func:`make_world_leaf`), still traced arguments of the runner, so they
    stay unbatched constants of the interpreter loop (a carried table would be selected per event and,
    under ``vmap``, batched: a ``lax.cond`` on static data would then run both branches)."""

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


def make_world_leaf(ctx: WorldContext):
    """The world leaf function (interpreter protocol) for the task tables ``ctx``."""
    return functools.partial(world_leaf, ctx)


def world_leaf(c: WorldContext, ls: EpisodeLeafState, node, primitive, args, key):
    """The world leaf (``c`` bound by :func:`make_world_leaf`): primitives step the world, conditions query
    it."""
    args = jnp.asarray(args, jnp.int32)
    obj = jnp.where(args[0] != -1, args[0], args[1])          # first given object port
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

#: Episodes per call of the compiled runner: every call has exactly this many rows (the last chunk of a
#: batch is padded), so the executable's shapes never depend on S, M or the task.
CHUNK = {"cpu": 256, "default": 4096}


def chunk_size() -> int:
    """Rows per runner call on this backend (:data:`CHUNK`)."""
    return CHUNK.get(jax.default_backend(), CHUNK["default"])


def _outputs(r, iterations):
    ls = r.leaf_state
    return dict(status=r.status, ticks=r.ticks, fail_primitive=ls.last_fail_prim, fail_code=ls.last_fail_code,
                fail_node=ls.last_fail_node, first_fail_primitive=ls.first_fail_prim,
                first_fail_code=ls.first_fail_code, n_actions=ls.n_actions, error=r.error, final=ls.world,
                leaf_calls=r.leaf_calls, iterations=iterations)


def _one(program, world, ctx, key, *, max_ticks, mode, record_trace=False):
    r = interpreter.run(program, init_leaf_state(world), key, leaf_fn=make_world_leaf(ctx), max_ticks=max_ticks,
                        mode=mode, record_trace=record_trace, sync_leaves=True)
    return _outputs(r, jnp.asarray(-1, jnp.int32)), (r.trace_status, r.trace_ticked)


def _one_flow(program, table, world, ctx, key, *, max_ticks, mode):
    """:func:`_one` on the flow interpreter (:mod:`bt_compile.flow`; world leaves are synchronous)."""
    r, iters = flow.run(program, table, init_leaf_state(world), key, leaf_fn=make_world_leaf(ctx),
                        max_ticks=max_ticks, max_wake=interpreter.mode_wake(mode))
    return _outputs(r, iters)


#: Interpreter paths of the episode runner: ``general`` (bt_compile.interpreter, every tree) and ``flow``
#: (bt_compile.flow, trees of synchronous control flow); ``auto`` runs each row on ``flow`` when its program
#: compiles to flow tables.
PATHS = ("auto", "general", "flow")


def flow_tables(programs_np):
    """Per program of a stacked host batch: its ``flow.FlowTable`` or ``None``."""
    s = int(np.asarray(programs_np.kind).shape[0])
    return [flow.compile_flow(jax.tree_util.tree_map(lambda x, i=i: np.asarray(x)[i], programs_np)) for i in range(s)]


def choose_path(programs_np) -> str:
    """``flow`` when every program of the host batch compiles to flow tables, else ``general``."""
    return "flow" if all(t is not None for t in flow_tables(programs_np)) else "general"


def chunk_runner(max_ticks: int, mode: str, path: str):
    """The jitted chunk runner of ``path`` (``general`` | ``flow``); its arguments: :func:`chunk_args`."""
    return _runners(max_ticks, mode)[0] if path == "general" else _flow_runner(max_ticks, mode)


def chunk_args(path: str, programs_np, worlds_np, ctx, key, rows, tables=None):
    """The arguments of :func:`chunk_runner` for host rows (``tables``: their stacked flow tables; computed
    when ``None``)."""
    if path == "general":
        return programs_np, worlds_np, ctx, key, rows
    if tables is None:
        tables = flow.stack(flow_tables(programs_np))
    return programs_np, tables, worlds_np, ctx, key, rows


@functools.lru_cache(maxsize=None)
def _runners(max_ticks: int, mode: str):
    """Jitted runners shared by every task, profile and batch size.

    ``flat(programs[B], worlds[B], ctx, key, rows[B])``: one vmap over B episode rows (program and world
    already gathered per row on the host; the per-row key is ``fold_in(key, row)``). The task and profile
    tables (``ctx``) are traced arguments, so the executable depends only on (B, program bucket, capacity
    bucket, profile table shapes). A single vmap level (not vmap(vmap)) also keeps tracing cheap: batching
    the interpreter's nested while loops is the dominant trace cost and it grows with every vmap level.
    """

    def flat(programs, worlds, ctx, key, rows):
        TRACE_COUNT["batched"] += 1
        keys = jax.vmap(lambda r: jax.random.fold_in(key, r))(rows)
        f = lambda p, w, k: _one(p, w, ctx, k, max_ticks=max_ticks, mode=mode)[0]
        return jax.vmap(f)(programs, worlds, keys)

    def traced(programs, world, ctx, keys):
        f = lambda p, k: _one(p, world, ctx, k, max_ticks=max_ticks, mode=mode, record_trace=True)[1]
        return jax.vmap(f)(programs, keys)

    return jax.jit(flat, compiler_options=_compile_opts()), jax.jit(traced)


def _compile_opts():
    # On CPU, LLVM's expensive passes cost ~15 % of the runner's compile and nothing measurable at run time.
    return {"xla_llvm_disable_expensive_passes": True} if jax.default_backend() == "cpu" else None


@functools.lru_cache(maxsize=None)
def _flow_runner(max_ticks: int, mode: str):
    """``flat`` of :func:`_runners` on the flow path: ``(programs[B], tables[B], worlds[B], ctx, key, rows[B])``."""

    def flat(programs, tables, worlds, ctx, key, rows):
        TRACE_COUNT["batched"] += 1
        keys = jax.vmap(lambda r: jax.random.fold_in(key, r))(rows)
        f = lambda p, t, w, k: _one_flow(p, t, w, ctx, k, max_ticks=max_ticks, mode=mode)
        return jax.vmap(f)(programs, tables, worlds, keys)

    return jax.jit(flat, compiler_options=_compile_opts())


@functools.lru_cache(maxsize=None)
def _host_goal(task):
    """The task's goal as a NumPy function of (batched) states (no per-task XLA compile)."""
    return compile_goal_host(task)


def _gather(tree, idx: np.ndarray):
    """Rows ``idx`` of every leaf of a batched pytree, on the host (NumPy: no per-shape XLA gather)."""
    return jax.tree_util.tree_map(lambda x: np.asarray(x)[idx], tree)


def run_episodes(programs: program_mod.TickProgram, instances: WorldState, key, *, task, profile: str = "omnigibson",
                 max_ticks: int = DEFAULT_MAX_TICKS, noise: NoiseConfig = NO_NOISE, mode: str = "tick_once",
                 trace_instance: int | None = None, program_bucket: int | None = None,
                 capacity: int | None = None, chunk: int | None = None, path: str = "auto") -> EpisodeResult:
    """Run stacked ``programs`` [S] on every one of ``instances`` [M]: S x M episodes.

    The S x M (sample, instance) pairs are flattened into rows and run in chunks of ``chunk`` rows (default
    :func:`chunk_size`; the last chunk padded) by one jitted runner. Worlds are padded to a capacity bucket
    (at least ``capacity``), programs to at least ``program_bucket`` nodes, and the task/profile tables are
    passed as arrays, so ONE compiled executable serves every task, profile table, S and M of the same
    buckets (a sweep passes its largest buckets to all tasks). Row r = i * M + j (sample i, instance j) gets
    the key ``fold_in(key, r)``. The goal is evaluated on every final state on the host
    (:func:`mjx_world.goal.compile_goal_host`). ``trace_instance``: also record the per-tick trace (root
    status, leaf nodes ticked) of that instance for every sample. ``path`` (:data:`PATHS`): the interpreter
    path; ``auto`` runs the rows of programs with flow tables on :mod:`bt_compile.flow` (same results).
    """
    s = int(programs.kind.shape[0])
    m = int(instances.present.shape[0])
    cap = capacity_bucket(max(task.capacity, capacity or 0))
    size = max(int(programs.kind.shape[-1]), program_bucket or 0)
    if size > programs.kind.shape[-1]:
        programs = program_mod.stack([program_mod.pad(jax.tree_util.tree_map(lambda x: x[i], programs), size)
                                      for i in range(s)])
    worlds = pad_state(instances, cap)
    ctx = make_context(task, profile, noise, cap)
    if path not in PATHS:
        raise ValueError(f"path must be one of {PATHS}, not {path!r}")
    _, traced = _runners(int(max_ticks), mode)
    b = int(chunk or chunk_size())
    n = s * m
    progs_np = jax.tree_util.tree_map(np.asarray, programs)
    worlds_np = jax.tree_util.tree_map(np.asarray, worlds)
    ctx_np = jax.tree_util.tree_map(np.asarray, ctx)
    key = jnp.asarray(key)
    tables = flow_tables(progs_np) if path != "general" else [None] * s
    if path == "flow" and any(t is None for t in tables):
        raise ValueError("path='flow' needs programs of the flow class (bt_compile.flow.compile_flow)")
    on_flow = np.array([t is not None for t in tables])
    all_rows = np.arange(n, dtype=np.int32)
    parts, order = [], []
    for use_flow in (False, True):                       # each row on its path; row r keeps the key fold_in(key, r)
        rows = all_rows[on_flow[all_rows // max(m, 1)] == use_flow]
        if rows.size == 0:
            continue
        k = rows.size
        rows = np.concatenate([rows, np.full(-(-k // b) * b - k, rows[-1], np.int32)])  # padding repeats a row
        rows_s, rows_m = rows // max(m, 1), rows % max(m, 1)
        fn = chunk_runner(int(max_ticks), mode, "flow" if use_flow else "general")
        filler = next((t for t in tables if t is not None), None)     # rows of other programs never read it
        tab = flow.stack([filler if t is None else t for t in tables]) if use_flow else None
        chunks = []
        for lo in range(0, rows.size, b):
            sl = slice(lo, lo + b)
            args = chunk_args("flow" if use_flow else "general", _gather(progs_np, rows_s[sl]),
                              _gather(worlds_np, rows_m[sl]), ctx_np, key, rows[sl],
                              None if tab is None else _gather(tab, rows_s[sl]))
            chunks.append(fn(*args))
        parts.append((k, chunks))
        order.append(rows[:k])
    parts = [jax.tree_util.tree_map(lambda *xs, k=k: np.concatenate(xs)[:k], *jax.device_get(c)) for k, c in parts]
    inv = np.empty(n, np.int64)
    inv[np.concatenate(order)] = np.arange(n)
    out = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs)[inv].reshape((s, m) + xs[0].shape[1:]), *parts)
    del out["leaf_calls"], out["iterations"]
    out["final"] = unpad_state(out["final"], task.capacity)
    out["goal_satisfied"], out["goal_terms"] = _host_goal(task)(out["final"])
    if trace_instance is not None:
        sb = sample_bucket(s)
        progs = jax.tree_util.tree_map(
            lambda x: jnp.concatenate([x, jnp.broadcast_to(x[:1], (sb - s,) + x.shape[1:])]), programs) \
            if sb > s else programs
        one = jax.tree_util.tree_map(lambda x: x[trace_instance], worlds)
        tkeys = jax.vmap(lambda r: jax.random.fold_in(key, r))(jnp.arange(sb, dtype=jnp.int32) * m + trace_instance)
        ts, tt = traced(progs, one, ctx, tkeys)
        ts, tt = ts[:s], tt[:s]
    else:
        ts, tt = np.zeros((s, 0), np.int32), np.zeros((s, 0, 0), np.int32)
    return EpisodeResult(trace_status=ts, trace_ticked=tt, **out)


def goal_on_instances(task, instances: WorldState):
    """(satisfied bool[M], terms bool[M, T]) of the untouched instances (the verdict of trees never run)."""
    return _host_goal(task)(instances)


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
