"""The run stage: compiled programs x world instances -> one :class:`Verdict` per (sample, instance).

``evaluate(programs[S], task, instances, key, profile=..., noise=...) -> Verdict`` (arrays [S, M], NumPy) is the
only place btbatch runs episodes; replay, sweep, calibration, throughput and the planner's checks call it (or
:func:`evaluate_samples`, which adds the front end's verdict for samples that never run), and :func:`classify`
is the one classifier that turns a verdict into a failure class.

Data flow (docs/engine.md):

* ``instances``: a :class:`Draw` (a count M and a key: instance 0 is the canonical state, 1..M-1 come from the
  jitted generator, ``mjx_world.generator.sample_instances``, on the device) or a stacked ``WorldState`` [M].
* The S x M (sample, instance) pairs are rows r = i * M + j with the key ``fold_in(key, r)``. One jitted
  function per (program bucket, capacity bucket, chunk) takes the programs [S] and instances [M] as device
  arrays and gathers each row's program and instance by row index on the device; the task and profile tables
  are traced arguments, so every task and profile shares the executable (``TRACE_COUNT["batched"]``).
* The rows of a chunk are sharded over a ``jax.sharding.Mesh`` of the devices (``shard_map``, axis ``rows``);
  each device runs its own rows with its own loops. Rows are padded to a multiple of chunk x devices
  (padding rows repeat the last episode and are dropped).
* The goal is evaluated on the device on the final states (``goal.compile_goal``, jitted once per task and
  chunk shape); only the verdict arrays are copied to the host. Final states only with ``final=True``.
* Chunk size: the (padded) rows per device, rounded up to a power of two, capped by the device's memory
  (:func:`chunk_rows`) and by :data:`CPU_LANES` on CPU, :data:`GPU_ROWS` elsewhere; a chunk's verdict goes to the
  host while the next chunk runs.

Bounds (``bt_compile.interpreter``): ``max_ticks`` outer ticks, 16 x program size events within one
micro-tick, ``MAX_WAKE`` wake-ups within one tick (more for finite loops: ``bt_compile.machine.wake``). An
episode that exhausts one ends there; ``Verdict.bound`` names it (:data:`BOUND_NAMES`) and :func:`classify` gives it the class ``tick_limit``.
"""
from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, PartitionSpec as P

from bt_compile import flow, interpreter, program as program_mod
from bt_compile import status as S
from bt_compile.library import CONDITION_BASE, CONDITIONS
from bt_compile.platform import gpu_loop_options, lowering_for
from bt_compile.pytree import pytree_dataclass, static_field
from mjx_world import failures as F, outcomes
from mjx_world.episodes import WorldContext, stack_samples
from mjx_world.generator import FAST_COMPILE, sample_instances
from mjx_world.goal import compile_goal
from mjx_world.leaf import init_leaf_state, make_world_leaf
from mjx_world.primitives import NO_NOISE, PRIMITIVES, NoiseConfig, compile_tables, statics_from_task
from mjx_world.state import WorldState, pack, words

DEFAULT_MAX_TICKS = 1000   # the thesis executor's --max-ticks default
MAX_WAKE = 64              # tick_once: extra micro-ticks within one tick (interpreter.run's default max_wake)
CAPACITY_BUCKETS = (32, 64, 128, 256)

#: Verdict.bound values: which static bound an episode exhausted.
BOUND_NONE, BOUND_TICKS, BOUND_EVENTS, BOUND_WAKE = 0, 1, 2, 3
BOUND_NAMES = ("", "ticks", "events within one tick", "wake-ups")

#: Samples per batched call of a replay (bench.replay, the calibration) and the smallest program bucket: every
#: call has the same shapes, so one compiled runner serves every task.
GROUP = 16
MIN_BUCKET = 32

#: Lanes per device call on CPU: wider vmaps gain nothing there (every lane waits for the slowest at each world
#: step) and were measured slower (the former constant chunk of 256 rows).
CPU_LANES = 256

#: Rows per device call off the CPU: the runner's rate is flat from here up (an H200: 8.57 M episodes/s at 262,144
#: rows, 8.30 M at 524,288; docs/measurements.md), and a call of several chunks copies each chunk's verdict to
#: the host while the next one runs.
GPU_ROWS = 1 << 18

#: Number of times the batched runner has been traced (tests prove that compiles are shared).
TRACE_COUNT = {"batched": 0}


@pytree_dataclass
class Verdict:
    """The outcome of every (sample, instance): arrays [S, M] (T = goal terms)."""

    status: Any            # int32  root status (RUNNING: a bound was exhausted, ERROR: broken contract)
    goal_satisfied: Any    # bool   the BDDL goal on the final state
    goal_terms: Any        # bool[..., T]
    ticks: Any             # int32  outer ticks (tick_once calls)
    n_actions: Any         # int32  primitive executions
    first_fail_node: Any   # int32  the first failing primitive's node (-1 none)
    first_fail_primitive: Any
    first_fail_code: Any   # int32  failures.NONE if none failed
    fail_node: Any         # int32  the last failing primitive (the one that failed the tree)
    fail_primitive: Any
    fail_code: Any
    error: Any             # int32  interpreter ERR_* code
    bound: Any             # int32  BOUND_* (BOUND_NONE: no bound exhausted)


@dataclass(frozen=True)
class Draw:
    """An instance spec: ``count`` instances drawn from ``key`` (instance 0 canonical, the rest from the
    generator, ``generator.sample_instances``)."""

    count: int
    key: Any


def capacity_bucket(n: int) -> int:
    """The object capacity a world of ``n`` slots is padded to (one compiled runner per bucket)."""
    return next(b for b in CAPACITY_BUCKETS if n <= b)


def pow2(n: int, lo: int = 1) -> int:
    b = lo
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

    # the bit rows: zero rows for the new slots, zero words where the capacity needs more (no unpacking)
    rel = pad(state.rel, [1], 0)
    more = words(capacity) - state.rel.shape[-1]
    if more:
        xp = np if isinstance(rel, np.ndarray) else jnp
        rel = xp.pad(rel, [(0, 0)] * (rel.ndim - 1) + [(0, more)])
    return state.replace(present=pad(state.present, [0], False), rel=rel,
                         unary=pad(state.unary, [1], False), room=pad(state.room, [0], -1),
                         pose=pad(state.pose, [0], 0.0), clock=pad(state.clock, [0], 0))


@functools.partial(jax.jit, static_argnums=(1, 2))
def _pad_worlds(worlds: WorldState, capacity: int, m_pad: int) -> WorldState:
    """Instances [M] padded to ``capacity`` objects (:func:`pad_state`) and to ``m_pad`` instances (repeating
    the last one)."""
    worlds = pad_state(worlds, capacity)
    m = worlds.present.shape[0]
    if m_pad > m:
        worlds = jax.tree_util.tree_map(lambda x: jnp.concatenate([x, jnp.repeat(x[-1:], m_pad - m, 0)]), worlds)
    return worlds


def unpad_state(state: WorldState, capacity: int) -> WorldState:
    """Inverse of :func:`pad_state` (any leading batch axes)."""
    keep = pack(np.ones(capacity, bool))          # uint32[W']: the bits of the first ``capacity`` objects
    return state.replace(present=state.present[..., :capacity], rel=state.rel[..., :capacity, :keep.shape[0]] & keep,
                         unary=state.unary[..., :capacity], room=state.room[..., :capacity],
                         pose=state.pose[..., :capacity, :], clock=state.clock[..., :capacity])


def make_context(task, profile: str = "omnigibson", noise: NoiseConfig = NO_NOISE, capacity: int | None = None):
    """The task and profile tables the world leaf needs, as arrays (traced arguments of the runner).
    ``noise``: a :class:`NoiseConfig` (uniform per primitive) or a :class:`mjx_world.outcomes.OutcomeModel`."""
    st = statics_from_task(task)
    if capacity is not None:
        st = st.padded(capacity)
    table = (noise.outcome_table(task, profile, st.capacity) if hasattr(noise, "outcome_table")
             else outcomes.uniform_table(noise, task, profile, st.capacity))
    return WorldContext(st, compile_tables(profile), table)


def _context(task, profile: str, noise, capacity: int, mesh):
    """:func:`make_context` replicated on ``mesh``'s devices, built and placed once per (task, profile, noise,
    capacity, mesh): all hashable; a noise model that is not is built every call."""
    try:
        return _placed_context(task, profile, noise, capacity, mesh)
    except TypeError:                        # unhashable noise model
        return _placed_context.__wrapped__(task, profile, noise, capacity, mesh)


@functools.lru_cache(maxsize=64)
def _placed_context(task, profile, noise, capacity, mesh):
    return jax.device_put(make_context(task, profile, noise, capacity), jax.sharding.NamedSharding(mesh, P()))


# ------------------------------------------------------------------------------------------------ devices
def local_devices(n: int | None = None) -> tuple:
    """The first ``n`` local devices (all by default)."""
    devs = jax.local_devices()
    if n is None or n <= 0:
        return tuple(devs)
    if n > len(devs):
        raise ValueError(f"--devices {n}: only {len(devs)} local device(s)")
    return tuple(devs[:n])


def initialize_distributed() -> bool:
    """``jax.distributed.initialize()`` when the environment names a coordinator (``JAX_COORDINATOR_ADDRESS``,
    ``JAX_NUM_PROCESSES``, ``JAX_PROCESS_ID``; see docs/engine.md); returns whether it did. Each process then
    evaluates its own share of the rows on its local devices."""
    if not os.environ.get("JAX_COORDINATOR_ADDRESS"):
        return False
    jax.distributed.initialize(coordinator_address=os.environ["JAX_COORDINATOR_ADDRESS"],
                               num_processes=int(os.environ["JAX_NUM_PROCESSES"]),
                               process_id=int(os.environ["JAX_PROCESS_ID"]))
    return True


def split_host(n: int | None) -> bool:
    """Present the host CPU as ``n`` JAX devices (``jax_num_cpu_devices``) so that :func:`evaluate` runs that many
    row chunks at once, one per device; returns whether it applied. It must run before JAX starts its backends
    (first device query or computation): afterwards it raises ``RuntimeError``. ``None`` or ``n <= 1`` does
    nothing. On a 2-core CPU, 2 devices gave 1.3-2x the episodes/s of one (docs/performance.md)."""
    if not n or n <= 1:
        return False
    try:
        jax.config.update("jax_num_cpu_devices", int(n))
    except RuntimeError as e:   # JAX refuses once a backend exists
        raise RuntimeError("split_host must run before JAX's first device query or computation") from e
    return True


def _device_bytes(dev) -> int:
    try:
        stats = dev.memory_stats() or {}
    except Exception:   # backends without memory stats
        stats = {}
    if stats.get("bytes_limit"):
        return int(stats["bytes_limit"]) - int(stats.get("bytes_in_use", 0))
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_AVPHYS_PAGES")) // max(1, len(jax.local_devices()))
    except (ValueError, OSError):
        return 1 << 30


def row_bytes(program_size: int, capacity: int, world_bytes: int) -> int:
    """A generous estimate of the device memory one row needs while it runs: its world (carried by the loop,
    the world step's candidates and the masked selects: ~16 copies), its program and the interpreter's
    N x N ancestor table."""
    return 16 * world_bytes + 64 * program_size * 4 + 4 * program_size * program_size + 16 * capacity * 4


def chunk_rows(n_rows: int, n_devices: int, per_row_bytes: int, dev=None) -> int:
    """Rows per device per call: the rows per device rounded up to a power of two (at least 8), at most what a
    quarter of the device's free memory holds, at most :data:`CPU_LANES` on CPU and :data:`GPU_ROWS` elsewhere."""
    dev = dev or jax.local_devices()[0]
    want = pow2(-(-n_rows // max(1, n_devices)), 8)
    cap = max(8, _device_bytes(dev) // 4 // max(1, per_row_bytes))
    cap = 1 << (cap.bit_length() - 1)
    cap = min(cap, CPU_LANES if dev.platform == "cpu" else GPU_ROWS)
    return int(min(want, cap))


# ------------------------------------------------------------------------------------------------ runner
#: Interpreter paths: ``general`` (bt_compile.interpreter, every tree), ``flow`` (bt_compile.flow: trees of
#: synchronous control flow compiled to transition tables, same results); ``auto`` runs each row on ``flow``
#: when its program compiles to flow tables (docs/performance.md).
PATHS = ("auto", "general", "flow")


def _fields(r, iterations):
    ls = r.leaf_state
    bound = jnp.where(r.error == interpreter.ERR_WAKE_LIMIT, BOUND_WAKE,
                      jnp.where(r.error == interpreter.ERR_EVENT_LIMIT, BOUND_EVENTS,
                                jnp.where(r.status == S.RUNNING, BOUND_TICKS, BOUND_NONE)))
    out = dict(status=r.status, ticks=r.ticks, n_actions=ls.n_actions, first_fail_node=ls.first_fail_node,
               first_fail_primitive=ls.first_fail_prim, first_fail_code=ls.first_fail_code,
               fail_node=ls.last_fail_node, fail_primitive=ls.last_fail_prim, fail_code=ls.last_fail_code,
               error=r.error, bound=bound.astype(jnp.int32), leaf_calls=r.leaf_calls,
               iterations=jnp.asarray(iterations, jnp.int32))
    return out, ls.world


def _one(program, world, ctx, key, *, max_ticks, mode):
    r = interpreter.run(program, init_leaf_state(world), key, leaf_fn=make_world_leaf(ctx), max_ticks=max_ticks,
                        mode=mode, sync_leaves=True, max_wake=MAX_WAKE)
    return _fields(r, -1)


def _rows_flow(programs, tables, prog, worlds, ctx, keys, *, max_ticks, mode):
    """:func:`_one` of every row on the flow interpreter (world leaves are synchronous): row ``b`` runs program
    ``prog[b]`` on ``worlds[b]`` (``flow.run_lanes``: one loop over the rows, no per-row select of the carry)."""
    r, iters = flow.run_lanes(programs, tables, prog, jax.vmap(init_leaf_state)(worlds), keys,
                              leaf_fn=make_world_leaf(ctx), max_ticks=max_ticks,
                              max_wake=interpreter.mode_wake(mode, MAX_WAKE))
    return jax.vmap(_fields)(r, iters)


def flow_tables(programs) -> list:
    """Per program of a stacked batch [S]: its ``bt_compile.flow.FlowTable``, or ``None`` (general path). A table
    is built once per program (its arrays' bytes): a sweep's repeated calls on the same trees reuse it."""
    host = jax.tree_util.tree_map(np.asarray, programs)
    leaves = jax.tree_util.tree_leaves(host)
    return [_flow_table(b"".join(np.ascontiguousarray(x[i]).tobytes() + str(x.shape[1:]).encode() for x in leaves),
                        jax.tree_util.tree_map(lambda x, i=i: x[i], host))
            for i in range(int(host.kind.shape[0]))]


_FLOW_TABLES: dict = {}


def _flow_table(key: bytes, program):
    if key not in _FLOW_TABLES:
        if len(_FLOW_TABLES) >= 4096:       # bounded: a sweep of many samples keeps the newest
            _FLOW_TABLES.pop(next(iter(_FLOW_TABLES)))
        _FLOW_TABLES[key] = flow.compile_flow(program)
    return _FLOW_TABLES[key]


#: Verdict fields the runner hands to the host in a narrower integer type than the :class:`Verdict`'s int32:
#: root statuses, interpreter errors, bounds and failure codes are small enums, node indices stay under the
#: largest program bucket and leaf ids under 100 + the conditions. The transfer of the verdict is about half
#: its int32 size (on a GPU host ~18 ms at 524,288 rows); :func:`evaluate` widens them back exactly.
_NARROW = {"status": np.int8, "error": np.int8, "bound": np.int8, "first_fail_code": np.int8, "fail_code": np.int8,
           "first_fail_node": np.int16, "fail_node": np.int16, "first_fail_primitive": np.int16,
           "fail_primitive": np.int16}
assert max(S.ERROR, S.RUNNING, S.SUCCESS, S.FAILURE, S.IDLE) < 128 and len(interpreter.ERROR_NAMES) < 128
assert len(BOUND_NAMES) < 128 and len(F.NAMES) < 128 and program_mod.BUCKETS[-1] < 2 ** 15
assert CONDITION_BASE + len(CONDITIONS) < 2 ** 15 and len(PRIMITIVES) < CONDITION_BASE


def _narrow(result):
    out, final = result
    return {k: v.astype(_NARROW[k]) if k in _NARROW else v for k, v in out.items()}, final


class _HostRows:
    """The host arrays [k, ...] of one path's rows, filled chunk by chunk (:meth:`take`) while later chunks still
    run: one allocation per field, narrowed fields (:data:`_NARROW`) widened back to int32 exactly, writable
    (the sweep writes into verdicts; ``jax.device_get`` arrays are read-only)."""

    def __init__(self, k: int):
        self.k, self.out = k, None

    @staticmethod
    def _wide(dtype) -> np.dtype:
        return np.dtype(np.int32) if dtype in (np.int8, np.int16) else np.dtype(dtype)

    def reserve(self, tree) -> None:
        """Allocate the host arrays for chunks shaped as ``tree`` (device arrays: their shapes and dtypes are
        known before they are computed) and write every page once, while the device still runs: a fresh
        array's first writes fault its pages in, which on a GPU host cost the widening copy of a 262,144-row
        chunk ~2/3 of its ~10 ms (docs/measurements.md)."""
        def alloc(x):
            a = np.empty((self.k,) + tuple(x.shape[1:]), self._wide(x.dtype))
            a.fill(0)
            return a
        self.out = jax.tree_util.tree_map(alloc, tree)

    def take(self, lo: int, tree) -> None:
        """Copy the rows ``lo ..`` of one chunk's device arrays (a pytree; waits for them) into place (the host
        arrays :meth:`reserve` made, or makes now for the first chunk)."""
        got = jax.device_get(tree)
        if self.out is None:
            self.reserve(got)

        def put(dst, x):
            n = min(x.shape[0], self.k - lo)
            dst[lo:lo + n] = x[:n]
        jax.tree_util.tree_map(put, self.out, got)


def _path_rows(on_flow: np.ndarray, m: int, use_flow: bool) -> np.ndarray:
    """The rows (``program * m + instance``, in order) of the programs whose path is ``use_flow``: each
    program's ``m`` rows are one block, so this is a concatenation of ranges (no per-row index arithmetic)."""
    progs = np.flatnonzero(on_flow == use_flow)
    return (progs[:, None].astype(np.int32) * m + np.arange(m, dtype=np.int32)[None, :]).reshape(-1)


@functools.lru_cache(maxsize=None)
def _runner(max_ticks: int, mode: str, devices: tuple, path: str = "general"):
    """The jitted ``fn(packed, worlds[M], ctx, key, rows[D * B], s, m) -> (fields, finals)``: ``packed``
    (:func:`pack_tree`) holds the programs [S] and on ``path`` ``flow`` their flow tables too; every row's
    program (row // m) and world (row % m) gathered on the device, rows sharded over ``devices``."""

    def take(tree, i):
        return jax.tree_util.tree_map(lambda x: x[i], tree)

    def local(packed, worlds, ctx, key, rows, s, m):
        programs = unpack_tree(packed)
        ps, ws = take(programs, jnp.minimum(rows // m, s - 1)), take(worlds, jnp.where(rows < s * m, rows % m, m - 1))
        keys = jax.vmap(lambda r: jax.random.fold_in(key, r))(rows)
        return _narrow(jax.vmap(lambda p, w, k: _one(p, w, ctx, k, max_ticks=max_ticks, mode=mode))(ps, ws, keys))

    def local_flow(packed, worlds, ctx, key, rows, s, m):
        programs, tables = unpack_tree(packed)
        ws = take(worlds, jnp.where(rows < s * m, rows % m, m - 1))
        keys = jax.vmap(lambda r: jax.random.fold_in(key, r))(rows)
        return _narrow(_rows_flow(programs, tables, jnp.minimum(rows // m, s - 1), ws, ctx, keys, max_ticks=max_ticks,
                                  mode=mode))

    body = local_flow if path == "flow" else local

    @functools.wraps(body)   # its name names the XLA module (figures.sh dumps `.*local_flow.*`)
    def traced(*args):
        TRACE_COUNT["batched"] += 1
        with lowering_for(devices[0].platform):     # trace only this platform's variants (bt_compile.platform)
            return body(*args)

    mesh = Mesh(np.asarray(devices), ("rows",))
    fn = jax.shard_map(traced, mesh=mesh,
                       in_specs=(P(),) * 4 + (P("rows"), P(), P()), out_specs=P("rows"), check_vma=False)
    # On CPU, LLVM's expensive passes cost ~15 % of the runner's compile and nothing measurable at run time.
    # Copy insertion with region analysis sees that the interpreter loop's nested loops and conditionals only
    # read the carried world before it is written in place: without it XLA copies the relations and unary
    # every iteration (the loop 1.19x faster, same outputs; docs/performance.md).
    # On the GPU the interpreter's loop and the loops inside it run in the CUDA graph (bt_compile.platform).
    opts = ({"xla_llvm_disable_expensive_passes": True, "xla_cpu_copy_insertion_use_region_analysis": True}
            if devices[0].platform == "cpu" else gpu_loop_options())
    return jax.jit(fn, compiler_options=opts), mesh


#: Chunk calls of one :func:`evaluate` from which the goal is compiled with XLA's optimizations on CPU: the
#: unoptimized executable builds in ~0.7 s less but runs ~8x slower (putting_away_Halloween_decorations, 512 rows:
#: ~5 ms against ~0.6 ms a chunk, docs/measurements.md), which a call of many chunks pays on every one.
GOAL_OPT_CHUNKS = 4


@functools.lru_cache(maxsize=64)
def _goal(task, capacity: int, optimized: bool = False):
    """The task's goal (``goal.compile_goal``) on a batch of padded final states, jitted (once per task and
    batch shape): ``(satisfied bool[B], terms bool[B, T])``. ``optimized``: XLA's optimizations on CPU too."""
    g = compile_goal(task)
    cap = task.capacity
    # for a call of few chunks an unoptimized executable on CPU is cheaper to build than it is slower to run
    opts = FAST_COMPILE if jax.default_backend() == "cpu" and not optimized else None
    return jax.jit(jax.vmap(lambda w: g(unpad_state(w, cap))), compiler_options=opts)


@functools.lru_cache(maxsize=None)
def _trace_runner(max_ticks: int, mode: str):
    def traced(programs, world, ctx, keys):
        f = lambda p, k: interpreter.run(p, init_leaf_state(world), k, leaf_fn=make_world_leaf(ctx),
                                         max_ticks=max_ticks, mode=mode, record_trace=True, sync_leaves=True,
                                         max_wake=MAX_WAKE)
        r = jax.vmap(f)(programs, keys)
        return r.trace_status, r.trace_ticked
    return jax.jit(traced)


def trace(programs: program_mod.TickProgram, task, instances, key, *, instance: int = 0,
          profile: str = "omnigibson", noise: NoiseConfig = NO_NOISE, max_ticks: int = DEFAULT_MAX_TICKS,
          mode: str = "tick_once", program_bucket: int | None = None):
    """The per-tick trace of every program [S] on instance ``instance`` of ``instances`` (M of them), with the
    keys :func:`evaluate` gives those rows (``fold_in(key, i * M + instance)``): ``(root status int32[S, T],
    leaf nodes ticked int32[S, T, L])`` as NumPy arrays (-1 after the end / padded)."""
    worlds = draw_instances(task, instances)
    s, m = int(programs.kind.shape[0]), int(worlds.present.shape[0])
    cap = capacity_bucket(task.capacity)
    progs = _pad_programs(programs, max(int(programs.kind.shape[-1]), program_bucket or 0), pow2(s, 8))
    one = jax.tree_util.tree_map(lambda x: x[instance], pad_state(worlds, cap))
    ctx = make_context(task, profile, noise, cap)
    rows = jnp.arange(pow2(s, 8), dtype=jnp.int32) * m + instance
    keys = jax.vmap(lambda r: jax.random.fold_in(jnp.asarray(key), r))(rows)
    ts, tt = jax.device_get(_trace_runner(int(max_ticks), mode)(progs, one, ctx, keys))
    return np.asarray(ts)[:s], np.asarray(tt)[:s]


def draw_instances(task, spec) -> WorldState:
    """The instances of ``spec`` (:class:`Draw` or a stacked ``WorldState``), as device arrays."""
    if isinstance(spec, Draw):
        return sample_instances(task, spec.key, int(spec.count))
    return jax.tree_util.tree_map(jnp.asarray, spec)


def _pad_programs(programs, size: int, s_pad: int):
    s = int(programs.kind.shape[0])
    if size > programs.kind.shape[-1]:
        programs = program_mod.stack([program_mod.pad(jax.tree_util.tree_map(lambda x: x[i], programs), size)
                                      for i in range(s)])
    if s_pad > s:
        programs = jax.tree_util.tree_map(
            lambda x: np.concatenate([np.asarray(x), np.repeat(np.asarray(x)[-1:], s_pad - s, 0)]), programs)
    return programs


@pytree_dataclass
class Packed:
    """A pytree of host arrays as one flat array per dtype (:func:`pack_tree`): an evaluator call places a few
    buffers instead of one per leaf, and the runner's executable gets a few new argument buffers a call, not
    ~90 (on a GPU each new argument buffer of a CUDA-graph executable costs the launch: docs/measurements.md,
    2026-12-25). ``layout`` (static): the treedef and, per leaf, (buffer, offset, shape)."""

    buffers: tuple
    layout: Any = static_field()


def pack_tree(tree) -> Packed:
    """``tree``'s leaves (host arrays) concatenated flat, one buffer per dtype; :func:`unpack_tree` inverts it."""
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    arrays = [np.asarray(x) for x in leaves]
    dtypes = sorted({a.dtype.str for a in arrays})
    parts, size, spec = {d: [] for d in dtypes}, dict.fromkeys(dtypes, 0), []
    for a in arrays:
        spec.append((dtypes.index(a.dtype.str), size[a.dtype.str], a.shape))
        parts[a.dtype.str].append(a.reshape(-1))
        size[a.dtype.str] += a.size
    return Packed(tuple(np.concatenate(parts[d]) for d in dtypes), (treedef, tuple(spec)))


def unpack_tree(p: Packed):
    """The pytree :func:`pack_tree` packed (slices of its buffers, traced or not)."""
    treedef, spec = p.layout
    return treedef.unflatten([p.buffers[b][o:o + int(np.prod(shape, dtype=np.int64))].reshape(shape)
                              for b, o, shape in spec])


def _prefix(progs, tables, worlds, use_flow: bool) -> tuple:
    """The replicated arguments of :func:`_runner`'s function but the task tables (its last): the programs
    [S_pad] (and on ``flow`` their flow tables stacked to S_pad: rows of general-path programs never read
    theirs) packed (:func:`pack_tree`), and the worlds."""
    if not use_flow:
        return pack_tree(progs), worlds
    filler = next(t for t in tables if t is not None)
    tab = [filler if t is None else t for t in tables]
    return pack_tree((progs, flow.stack(tab + [tab[-1]] * (int(progs.kind.shape[0]) - len(tab))))), worlds


def evaluate(programs: program_mod.TickProgram, task, instances, key, *, profile: str = "omnigibson",
             noise: NoiseConfig = NO_NOISE, max_ticks: int = DEFAULT_MAX_TICKS, mode: str = "tick_once",
             program_bucket: int | None = None, capacity: int | None = None, sample_bucket: int | None = None,
             devices: int | tuple | None = None, chunk: int | None = None, final: bool = False,
             path: str = "auto"):
    """Run stacked ``programs`` [S] on every instance of ``instances`` (a :class:`Draw` or a stacked
    ``WorldState`` [M]): a :class:`Verdict` of NumPy arrays [S, M]; with ``final=True`` also the final world
    states [S, M] (task capacity). Worlds are padded to a capacity bucket (at least ``capacity``), programs to
    at least ``program_bucket`` nodes and S to a power of two (at least ``sample_bucket``), so a sweep that
    passes its largest buckets shares one executable over all its tasks. ``devices``: a count of local devices (default all) or a tuple
    of devices. ``chunk``: rows per device per call (default :func:`chunk_rows`). ``path`` (:data:`PATHS`): the
    interpreter; ``auto`` runs the rows of programs with flow tables on :mod:`bt_compile.flow` (same verdicts)."""
    devs = devices if isinstance(devices, tuple) else local_devices(devices)
    programs = jax.device_get(programs)      # once, every field's copy started at once (flow tables, padding)
    worlds = draw_instances(task, instances)
    s = int(programs.kind.shape[0])
    m = int(worlds.present.shape[0])
    cap = capacity_bucket(max(task.capacity, capacity or 0))
    size = max(int(programs.kind.shape[-1]), program_bucket or 0)
    s_pad = max(pow2(s, 8), sample_bucket or 0)
    progs = _pad_programs(programs, size, s_pad)
    m_pad = pow2(m)
    # one XLA call for a large batch or off the CPU; small batches pad eagerly (no executable per shape)
    pad = _pad_worlds if m >= 1024 or devs[0].platform != "cpu" else _pad_worlds.__wrapped__
    worlds = pad(worlds, cap, m_pad)
    n = s * m
    d = len(devs)
    world_bytes = sum(int(np.prod(x.shape[1:])) * x.dtype.itemsize for x in jax.tree_util.tree_leaves(worlds))
    # from the padded batch, so that every call of one (S, M) bucket has the same chunk (and executable)
    b = int(chunk or chunk_rows(s_pad * m_pad, d, row_bytes(size, cap, world_bytes), devs[0]))
    step = b * d
    if path not in PATHS:
        raise ValueError(f"path must be one of {PATHS}, not {path!r}")
    tables = flow_tables(programs) if path != "general" else [None] * s
    if path == "flow" and any(t is None for t in tables):
        raise ValueError("path='flow' needs programs of the flow class (bt_compile.flow.compile_flow)")
    on_flow = np.array([t is not None for t in tables])
    key = jnp.asarray(key)
    goal = _goal(task, cap, -(-n // step) >= GOAL_OPT_CHUNKS)
    si, mi = jnp.asarray(s, jnp.int32), jnp.asarray(m, jnp.int32)
    parts, finals, order = [], [], []
    for use_flow in (False, True):           # each row on its path; row r keeps the key fold_in(key, r)
        sel = _path_rows(on_flow, m, use_flow)
        if sel.size == 0:
            continue
        k = sel.size
        sel_pad = np.concatenate([sel, np.full(-(-k // step) * step - k, sel[-1], np.int32)])  # repeats a row
        fn, mesh = _runner(int(max_ticks), mode, devs, "flow" if use_flow else "general")
        prefix = (jax.device_put(_prefix(progs, tables, worlds, use_flow), jax.sharding.NamedSharding(mesh, P()))
                  + (_context(task, profile, noise, cap, mesh),))
        rows = jax.device_put([sel_pad[lo:lo + step] for lo in range(0, sel_pad.size, step)],
                              jax.sharding.NamedSharding(mesh, P("rows")))
        host, pending = _HostRows(k), []
        # on the CPU the host's copies compete with the runner for the same cores: they wait for the last chunk
        lag = 1 if devs[0].platform != "cpu" else len(rows)
        for c, r in enumerate(rows):
            out, fin = fn(*prefix, key, r, si, mi)
            out["goal_satisfied"], out["goal_terms"] = goal(fin)
            del out["leaf_calls"], out["iterations"]
            pending.append((c * step, (out, unpad_state(fin, task.capacity) if final else None)))
            for x in jax.tree_util.tree_leaves(pending[-1][1]):
                x.copy_to_host_async()       # each chunk's copy starts as soon as its runner is done
            if c == min(lag, len(rows) - 1):  # the device has its queue: the host's arrays meanwhile
                host.reserve(pending[0][1])
            if len(pending) > lag:           # the previous chunk's rows reach the host while this one runs
                host.take(*pending.pop(0))
        for p in pending:
            host.take(*p)
        parts.append(host.out[0])
        if final:
            finals.append(host.out[1])
        order.append(sel)
    if len(order) == 1:     # every row on one path: the rows are in order already (no gather of every field)
        shape = lambda x: x.reshape((s, m) + x.shape[1:])
    else:
        inv = np.empty(n, np.int64)
        inv[np.concatenate(order)] = np.arange(n)
        shape = lambda *xs: np.concatenate(xs)[inv].reshape((s, m) + xs[0].shape[1:])
    v = Verdict(**jax.tree_util.tree_map(shape, *parts))
    if not final:
        return v
    return v, jax.tree_util.tree_map(shape, *finals)


def chunk_call(programs: program_mod.TickProgram, task, instances, key, *, rows: int, profile: str = "omnigibson",
               noise: NoiseConfig = NO_NOISE, max_ticks: int = DEFAULT_MAX_TICKS, mode: str = "tick_once",
               path: str = "auto"):
    """The jitted runner :func:`evaluate` calls for rows ``0 .. rows-1`` of ``programs`` [S] x ``instances`` on one
    device, with its arguments: ``(fn, args, path)`` (``path``: the interpreter chosen; ``fn(*args)`` gives the
    runner's fields, leaf calls and loop iterations included, and the final states). For cost analysis and
    timing (bench.profile)."""
    devs = local_devices(1)
    worlds = draw_instances(task, instances)
    s, m = int(programs.kind.shape[0]), int(worlds.present.shape[0])
    cap = capacity_bucket(task.capacity)
    progs = _pad_programs(programs, int(programs.kind.shape[-1]), pow2(s, 8))
    worlds = pad_state(worlds, cap)
    tables = flow_tables(programs) if path != "general" else [None] * s
    chosen = "flow" if path == "flow" or (path == "auto" and all(t is not None for t in tables)) else "general"
    fn, mesh = _runner(int(max_ticks), mode, devs, chosen)
    prefix = _prefix(progs, tables, worlds, chosen == "flow") + (make_context(task, profile, noise, cap),)
    r = jax.device_put(np.arange(rows, dtype=np.int32), jax.sharding.NamedSharding(mesh, P("rows")))
    args = jax.device_put(prefix, jax.sharding.NamedSharding(mesh, P())) + (jnp.asarray(key), r,
                                                                             jnp.asarray(s, jnp.int32),
                                                                             jnp.asarray(m, jnp.int32))
    return fn, args, chosen


def initial_goal(task, instances) -> tuple[np.ndarray, np.ndarray]:
    """(satisfied bool[M], terms bool[M, T]) of the untouched instances (the verdict of trees never run)."""
    worlds = pad_state(draw_instances(task, instances), capacity_bucket(task.capacity))
    return tuple(np.asarray(x) for x in _goal(task, capacity_bucket(task.capacity))(worlds))


# ------------------------------------------------------------------------------------------------ verdicts
def _detail_goal(task, terms) -> str:
    unmet = [t for t, ok in zip(task.goal_terms, terms) if not ok]
    return "unsatisfied: " + "; ".join(unmet) if unmet else ""


def row(v: Verdict, i: int, j: int) -> dict:
    """The (sample ``i``, instance ``j``) entries of a host :class:`Verdict` (NumPy scalars)."""
    return {k: x[i, j] for k, x in v.__dict__.items()}


def classify(sample, task, r: Mapping[str, Any], goal0: tuple[bool, np.ndarray]) -> dict:
    """The one classifier: the verdict dict of one (sample, instance) (architecture.md's replay contract).
    ``sample`` is an ``episodes.CompiledSample`` (its front-end verdict when it never runs), ``r`` that episode's
    :class:`Verdict` entries (:func:`row`), ``goal0`` the goal of the untouched instance."""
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
    bound = int(r["bound"])
    if sat:
        fail = dict(klass="none", primitive=None, detail="")
    elif bound == BOUND_WAKE:
        fail = dict(klass="tick_limit", primitive=None,
                    detail=f"wake-ups: root still RUNNING and woken after every allowed wake-up (at least {MAX_WAKE}) "
                           f"in tick {int(r['ticks'])}")
    elif bound == BOUND_EVENTS:
        fail = dict(klass="tick_limit", primitive=None,
                    detail=f"events within one tick: more than 16 x program size in tick {int(r['ticks'])}")
    elif bound == BOUND_TICKS:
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


def evaluate_samples(samples: Sequence, task, instances, key, *, profile: str = "omnigibson",
                     max_ticks: int = DEFAULT_MAX_TICKS, noise: NoiseConfig = NO_NOISE, bucket: int | None = None,
                     capacity: int | None = None, devices=None) -> tuple[Verdict, tuple[np.ndarray, np.ndarray]]:
    """Compiled ``episodes.CompiledSample`` s [S] on ``instances``: the :class:`Verdict` [S, M] (non-runnable samples
    run a placeholder; :func:`classify` gives them their front-end verdict) and the untouched instances' goal."""
    worlds = draw_instances(task, instances)
    v = evaluate(stack_samples(samples, bucket), task, worlds, key, profile=profile, max_ticks=max_ticks, noise=noise,
                 program_bucket=bucket, capacity=capacity, devices=devices)
    return v, initial_goal(task, worlds)


def verdict_dicts(samples: Sequence, task, v: Verdict, goal0) -> list[list[dict]]:
    """:func:`classify` of every (sample, instance): [S][M] verdict dicts."""
    return [[classify(smp, task, row(v, i, j), (goal0[0][j], goal0[1][j])) for j in range(v.status.shape[1])]
            for i, smp in enumerate(samples)]
