"""The interpreter's per-program state: error codes, node memory layout, ``TreeState``.

Memory columns (int32[N, 4]) per kind are listed at ``_MEM``; ``_HALT_CLEAR`` says which columns a halt
resets (BT.CPP never resets SequenceWithMemory's index or RunOnce's flag on halt).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile.nodes import Kind
from bt_compile.program import DECORATOR_KINDS, LEAF_KINDS, TickProgram
from bt_compile.pytree import pytree_dataclass

# ------------------------------------------------------------------------------------------------
# error codes (RunResult.error)
ERR_NONE = 0
ERR_SYNC_RUNNING = 1  # "SyncActionNode MUST never return RUNNING"
ERR_LEAF_IDLE = 2  # a leaf returned IDLE
ERR_CHILD_IDLE = 3  # a child returned IDLE / a node would store IDLE
ERR_PARALLEL_THRESHOLD = 4  # "Can never succeed" / "Can never fail"
ERR_CHILD_COUNT = 5  # IfThenElse / WhileDoElse need 2 or 3 children
ERR_SKIPPED_CONDITION = 6  # IfThenElse / WhileDoElse condition returned SKIPPED
ERR_MISSING_PARAM = 7  # "Missing parameter [...]" at first tick
ERR_EVENT_LIMIT = 8  # more events in one micro-tick than max_events (runaway loop)
ERR_PADDING = 9  # ticked a padding slot (corrupt program)
ERR_WAKE_LIMIT = 10  # tick_once: the root still RUNNING and woken after the wake-up bound (machine/wake.py)
ERROR_NAMES = ("none", "sync_running", "leaf_idle", "child_idle", "parallel_threshold", "child_count",
               "skipped_condition", "missing_param", "event_limit", "padding", "wake_limit")

DEFAULT_TICK_MS = 40
MODES = ("exactly_once", "tick_once")

_NKIND = 64
_TIMER_KINDS = (Kind.TIMEOUT, Kind.DELAY, Kind.SLEEP)

# Memory columns (int32[N, 4]) per kind:
#   Sequence/Fallback families: 0 = child index, 1 = skipped count
#   Reactive*: 1 = "all skipped so far" (per tick)
#   Parallel: 0 = success count, 1 = failure count, 3 = skipped count (per tick); ParallelAll: 1, 3
#   IfThenElse: 0 = branch; Retry/Repeat: 0 = count; RunOnce: 0 = done, 1 = remembered status
#   Timeout: 0 = started, 1 = deadline tick (-1 none), 2 = child halted by the timer
#   Delay: 0 = started, 1 = deadline, 2 = delay complete; Sleep: 1 = deadline, 2 = timer waiting
_MEM = 4


def _tables():
    default = np.zeros((_NKIND, _MEM), np.int32)
    clear = np.zeros((_NKIND, _MEM), bool)  # columns reset by halt()
    for k in _TIMER_KINDS:
        default[k, 1] = -1
    for k in (Kind.SEQUENCE, Kind.FALLBACK, Kind.ASYNC_SEQUENCE, Kind.ASYNC_FALLBACK):
        clear[k, :2] = True
    clear[Kind.PARALLEL, :2] = True
    clear[Kind.PARALLEL_ALL, 1] = True
    clear[Kind.IF_THEN_ELSE, 0] = True
    clear[Kind.RETRY, 0] = clear[Kind.REPEAT, 0] = True
    clear[Kind.TIMEOUT, :2] = True
    clear[Kind.DELAY, :2] = True
    clear[Kind.SLEEP, 1:3] = True
    flags = np.zeros((_NKIND, 3), bool)  # is_leaf, is_decorator, is_timer
    for k in LEAF_KINDS:
        flags[k, 0] = True
    for k in DECORATOR_KINDS:
        flags[k, 1] = True
    for k in _TIMER_KINDS:
        flags[k, 2] = True
    return default, clear, flags


_DEFAULT_MEM, _HALT_CLEAR, _KIND_FLAGS = _tables()


@pytree_dataclass
class TreeState:
    """Mutable-by-replacement execution state of one program (N = bucket)."""

    status: jax.Array  # int32[N]   stored BT.CPP status of each node (SKIPPED never stored)
    entry: jax.Array  # int32[N]   a node's stored status just before its latest tick began
    mem: jax.Array  # int32[N, 4] per-kind node memory (see _MEM columns)
    completed: jax.Array  # int32[N]   1: the node is in its Parallel parent's completed list
    wake: jax.Array  # bool[]     BT.CPP wake-up flag (emitWakeUpSignal)
    clock: jax.Array  # int32[]    outer ticks elapsed (the tick clock of time-based nodes)
    error: jax.Array  # int32[]    first error code (ERR_*), 0 = none


def init_state(program: TickProgram) -> TreeState:
    """Fresh state: every node IDLE, memories at their defaults, clock 0."""
    n = program.size
    return TreeState(status=jnp.zeros(n, jnp.int32), entry=jnp.zeros(n, jnp.int32),
                     mem=jnp.asarray(_DEFAULT_MEM)[program.kind], completed=jnp.zeros(n, jnp.int32),
                     wake=jnp.zeros((), bool), clock=jnp.zeros((), jnp.int32), error=jnp.zeros((), jnp.int32))
