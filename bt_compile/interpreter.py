"""The jitted BehaviorTree.CPP v4 interpreter over ``TickProgram`` arrays.

One *micro-tick* (BT.CPP ``tickExactlyOnce``) is an event machine inside ``lax.while_loop``: each
iteration handles one event, *enter node n* or *resume node n with its child's result*, through
``lax.switch`` on the node kind. Since there is no recursion, the call stack is the parent chain, so
returning a status simply moves to ``parent[n]``. Node handlers only compute scalars (what to do next,
the node's new memory, which children to reset); the array work (resetting/halting children, writing
statuses, calling the leaf function) happens once per event outside the switch, so ``vmap`` over
programs stays cheap. Under ``vmap`` a ``lax.cond`` is a select that computes both sides, so work that most
events skip (the leaf call, child resets, tick and micro-tick starts) goes through ``_when``, a while loop of
at most one iteration, which runs only when some lane needs it. ``run`` is the only entry point (one
flattened event loop, see its docstring); trees of synchronous control flow can also run on the table-driven
``bt_compile.flow``, which reproduces its results.

Halting follows BT.CPP exactly (control_node.cpp / decorator_node.cpp): resetting a child halts it
recursively only if it is RUNNING (its node-specific memory is reset and its own children are reset the
same way); a non-running child only gets its status set to IDLE. The recursive halt is vectorised with
pointer doubling over the parent array (``_reset``). Memories that BT.CPP never resets on halt
(SequenceWithMemory's index, RunOnce's flag) are untouched.

Time-based nodes use the deterministic tick-clock model of btcpp-semantics.md §6: ``K(m) =
ceil(m / tick_ms)``; timers expire *between* outer ticks (``_expire_timers``), raising the wake flag and,
for Timeout, halting a running child.

Leaf protocol: ``leaf_fn(leaf_state, node, primitive, args, key) -> (leaf_state, status)``.
Broken contracts (a SyncAction returning RUNNING, IDLE results, bad Parallel thresholds, wrong child
counts, a missing required parameter) give root status ``ERROR`` and an error code; nothing raises.

Every loop is bounded, and an exhausted bound ends the episode: ``max_ticks`` outer ticks (root still
RUNNING), ``max_events`` events within one micro-tick (root ERROR, ``ERR_EVENT_LIMIT``) and, in ``tick_once``,
a number of extra micro-ticks within one outer tick (root RUNNING, ``ERR_WAKE_LIMIT``). That number is
``bt_compile.machine.wake.wake_cap``: every wake-up a program of finite loops can need in one tick (up to
``WAKE_CEIL``), so ``RetryUntilSuccessful num_attempts="100"`` runs its 100 attempts in one tick as BT.CPP does,
and ``max_wake`` where BT.CPP's ``tickOnce`` may loop forever (``num_attempts="-1"`` over a failing leaf, a
yielding node under a reactive node). Callers classify both codes with the tick limit
(``mjx_world.evaluate.classify``).
"""
from __future__ import annotations

import functools
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from bt_compile.machine.events import _calls, _event_core, _leaf_call, _Loop, _max_wake
from bt_compile.machine.halt import _expire_marks, _expire_timers, _topo, _when
from bt_compile.machine.wake import wake_cap
from bt_compile.machine.state import (DEFAULT_TICK_MS, ERR_CHILD_COUNT, ERR_CHILD_IDLE, ERR_EVENT_LIMIT,
                                      ERR_LEAF_IDLE, ERR_MISSING_PARAM, ERR_NONE, ERR_PADDING, ERR_PARALLEL_THRESHOLD,
                                      ERR_SKIPPED_CONDITION, ERR_SYNC_RUNNING, ERR_WAKE_LIMIT, ERROR_NAMES, MODES,
                                      TreeState, init_state)
from bt_compile.program import TickProgram
from bt_compile.pytree import pytree_dataclass
from bt_compile.status import ERROR, FAILURE, IDLE, RUNNING, SUCCESS

__all__ = ["run", "runner", "mode_wake", "RunResult", "TreeState", "init_state", "TRACE_COUNT", "DEFAULT_TICK_MS",
           "MODES", "ERROR_NAMES", "ERR_NONE", "ERR_SYNC_RUNNING", "ERR_LEAF_IDLE", "ERR_CHILD_IDLE",
           "ERR_PARALLEL_THRESHOLD", "ERR_CHILD_COUNT", "ERR_SKIPPED_CONDITION", "ERR_MISSING_PARAM", "ERR_EVENT_LIMIT",
           "ERR_PADDING", "ERR_WAKE_LIMIT"]

# ------------------------------------------------------------------------------------------------
# episodes


@pytree_dataclass
class RunResult:
    """Outcome of ``run`` (T = trace rows, L = trace_len; trace fields have T = L = 1 when not recorded)."""

    status: jax.Array  # int32[]  last root status (RUNNING = tick limit reached, ERROR = broken contract)
    ticks: jax.Array  # int32[]  outer ticks executed
    micro_ticks: jax.Array  # int32[]  micro-ticks executed (== ticks in exactly_once mode)
    leaf_calls: jax.Array  # int32[]  leaf function calls
    error: jax.Array  # int32[]  ERR_* code
    leaf_state: Any
    tree: TreeState
    trace_status: jax.Array  # int32[T]    root status per outer tick, -1 after the end
    trace_ticked: jax.Array  # int32[T, L] leaf node indices called per outer tick, -1 padded
    trace_count: jax.Array  # int32[T]    leaf calls per outer tick (> L: overflow, truncated)


_PH_TICK, _PH_MICRO, _PH_EVENT, _PH_DONE = 0, 1, 2, 3


class _Flat(NamedTuple):
    """The tree side of the episode loop's carry (everything but the leaf state)."""

    phase: jax.Array  # _PH_*: start an outer tick / start a micro-tick / within events / finished
    tree: TreeState
    key: jax.Array  # the episode key (split once per outer tick)
    k_tick: jax.Array  # this outer tick's key
    k_micro: jax.Array  # this micro-tick's key (fold_in(k_tick, i))
    cur: jax.Array
    enter: jax.Array
    ret: jax.Array
    ret_from: jax.Array
    events: jax.Array  # events in this micro-tick
    i: jax.Array  # micro-ticks started in this outer tick
    cnt: jax.Array  # leaf calls in this outer tick
    root: jax.Array  # last outer tick's root status
    t: jax.Array
    micro: jax.Array
    calls: jax.Array
    ts: jax.Array
    tt: jax.Array
    tc: jax.Array


def _tsel(cond, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(cond, x, y), a, b)


def run(program: TickProgram, leaf_state, key, *, leaf_fn, max_ticks, mode: str = "exactly_once",
        record_trace: bool = False, tick_ms: int = DEFAULT_TICK_MS, trace_len: int | None = None,
        trace_ticks: int | None = None, max_events: int | None = None, max_wake=64,
        continue_after_done=False, sync_leaves: bool = False) -> RunResult:
    """Tick one program from a fresh state until the root is not RUNNING or ``max_ticks`` outer ticks.

    Pure and traceable: use under ``jit`` and ``vmap`` (over programs and/or leaf states). Finished
    episodes are absorbing. ``continue_after_done=True`` keeps ticking for all ``max_ticks`` (as a BT.CPP
    user calling tick after tick would; the tree is not halted between completions) until an ERROR.
    ``max_ticks``, ``max_wake`` and ``continue_after_done`` may be traced scalars; ``mode`` then only
    says whether ``max_wake`` applies. The trace has ``trace_ticks`` rows (default ``max_ticks``, which
    must then be a Python int). See ``runner`` for a cached jitted version.

    Implementation: BT.CPP's nested loops (outer ticks: timer expiry, then ``tickOnce``'s micro-ticks while
    the root is RUNNING and the wake flag is set, at most ``max_wake`` extra; micro-ticks: events until the
    root returns) are flattened into one event loop whose carry holds each lane's phase, so lanes never wait
    for each other at tick boundaries. Tick-boundary work (timer expiry, micro-tick start and end, clock
    advance, trace rows) is done by masked updates of the event's iteration. The leaf state is carried apart from the tree state and is only touched by the leaf
    call. ``sync_leaves`` (static) picks the loop shape, which matters under ``vmap`` only:

    * ``False``: ONE ``lax.while_loop``, one event of every live lane per iteration; the leaf function runs
      (through ``_when``) in iterations where some lane calls it. Best for cheap leaves and lanes that
      diverge (different trees in one batch), e.g. scripted leaves.
    * ``True``: an outer loop whose iteration makes the pending leaf call of every lane at once and then
      runs an inner loop over the events up to each lane's next leaf call; the inner loop does not carry
      the leaf state, so control-node events never copy or select it. Best when the leaf function is
      expensive (a world step): it runs once per leaf call of the slowest lane. Lanes that diverge wait
      for each other at every leaf call, which makes cheap-leaf batches slower (about 2x on
      ``bt_compile.bench``).
    """
    wake = jnp.asarray(0 if mode == "exactly_once" else max_wake, jnp.int32) if mode in MODES else _max_wake(mode, 0)
    n = program.size
    L = (4 * n if trace_len is None else trace_len) if record_trace else 1
    T = (int(max_ticks) if trace_ticks is None else trace_ticks) if record_trace else 1
    max_ticks = jnp.asarray(max_ticks, jnp.int32)
    until_error = jnp.asarray(continue_after_done, bool)
    max_ev = 16 * n if max_events is None else max_events
    static_ev = isinstance(max_ev, (int, np.integer)) and int(max_ev) >= 1
    first = jnp.arange(n) == 0
    topo = _topo(program)
    wake = wake_cap(program, wake)  # finite loops: every wake-up they need (machine/wake.py)

    def live(root, t):
        return jnp.where(until_error, root != ERROR, root == RUNNING) & (t < max_ticks)

    def prelude(c: _Flat):
        """Tick and micro-tick start of ``c``'s next event: ``(c, s, k_micro, extra, call)`` (``s`` is the
        event, ``call`` whether it calls the leaf function)."""
        tree = c.tree
        # --- outer tick start: split the key, fire due timers
        # (tick and micro-tick starts are rare events: _when skips their work unless some lane has one)
        start_tick = c.phase == _PH_TICK
        key, k_tick = _when(start_tick, lambda kk: tuple(jax.random.split(kk[0])), (c.key, c.k_tick))
        if static_ev:  # the expiry's reset joins the first event's reset (see _event_core)
            tree, extra = _when(start_tick, lambda x: _expire_marks(program, x[0]), (tree, jnp.zeros(n, bool)))
        else:
            tree = _when(start_tick, lambda t: _expire_timers(program, t, topo), tree)
            extra = None
        i = jnp.where(start_tick, 0, c.i)
        cnt = jnp.where(start_tick, 0, c.cnt)
        # --- micro-tick start (reading the wake flag clears it, except before the first micro-tick)
        start_micro = c.phase <= _PH_MICRO
        k_micro = _when(start_micro, lambda _: jax.random.fold_in(k_tick, i), c.k_micro)
        tree = tree.replace(wake=tree.wake & ~(start_micro & (i != 0)),
                            entry=jnp.where(start_micro & first, tree.status, tree.entry))
        s = _Loop(tree=tree, leaf_state=None, cur=jnp.where(start_micro, 0, c.cur),
                  enter=start_micro | c.enter, ret=jnp.where(start_micro, RUNNING, c.ret),
                  ret_from=jnp.where(start_micro, 0, c.ret_from), done=jnp.zeros((), bool),
                  root=jnp.asarray(RUNNING, jnp.int32), events=jnp.where(start_micro, 0, c.events),
                  ticked=jnp.zeros(1, jnp.int32), n_ticked=cnt)
        return c._replace(key=key, k_tick=k_tick, i=i, cnt=cnt), s, k_micro, extra, calls(c)

    def calls(c: _Flat):
        """Whether ``c``'s next event calls the leaf function (tick starts change no status that it reads:
        timer expiry never resets node 0, the event of a (micro-)tick start)."""
        start = c.phase <= _PH_MICRO
        call = _calls(program, jnp.where(start, 0, c.cur), start | c.enter, c.tree.status) & (c.phase != _PH_DONE)
        if not static_ev:  # max_events may be traced or < 1: an exhausted micro-tick skips its event
            call = call & (jnp.where(start, 0, c.events) < max_ev)
        return call

    def step(c: _Flat, leaf_status, pre=None) -> _Flat:
        """One event of ``c`` (``leaf_status``: the leaf function's result, read only if the event calls it;
        ``pre``: ``prelude(c)`` where the caller has it)."""
        c, s, k_micro, extra, _ = prelude(c) if pre is None else pre
        i, cnt = c.i, c.cnt
        # --- one event
        if static_ev:
            e, call = _event_core(program, tick_ms, s, leaf_status, topo, extra)
        else:
            ok = s.events < max_ev
            e, call = _event_core(program, tick_ms, s, leaf_status, topo)
            e = _tsel(ok, e, s._replace(events=s.events))
            call = call & ok
        if record_trace:
            row = jnp.where(call & (cnt < L) & (c.t < T), c.t, T)
            tt = c.tt.at[row, jnp.clip(cnt, 0, L - 1)].set(s.cur, mode="drop")
        else:
            tt = c.tt
        cnt = cnt + call.astype(jnp.int32)
        events = e.events
        tree = e.tree
        # --- micro-tick end
        mdone = e.done | (events >= max_ev)
        overflow = ~e.done
        err_now = jnp.where(overflow & (tree.error == 0), ERR_EVENT_LIMIT, tree.error)
        mroot = jnp.where(overflow | (err_now != 0), ERROR, e.root)
        completed = (mroot == SUCCESS) | (mroot == FAILURE)
        tree = tree.replace(error=jnp.where(mdone, err_now, tree.error),
                            status=jnp.where(mdone & completed & first, IDLE, tree.status))
        i = i + mdone.astype(jnp.int32)
        more = (mroot == RUNNING) & tree.wake & (i <= wake)
        # wake-ups exhausted (tick_once): BT.CPP's tickOnce would loop on, so the episode ends here
        woken_out = mdone & (mroot == RUNNING) & tree.wake & (i > wake) & (wake > 0)
        tree = tree.replace(error=jnp.where(woken_out & (tree.error == 0), ERR_WAKE_LIMIT, tree.error))
        # --- outer tick end
        tend = mdone & ~more
        tree = tree.replace(clock=tree.clock + tend.astype(jnp.int32))
        root = jnp.where(tend, mroot, c.root)
        if record_trace:
            rowm = tend & (jnp.arange(T) == c.t)
            ts, tc = jnp.where(rowm, mroot, c.ts), jnp.where(rowm, cnt, c.tc)
        else:
            ts, tc = c.ts, c.tc
        t = c.t + tend.astype(jnp.int32)
        micro = c.micro + jnp.where(tend, i, 0)
        calls_ = c.calls + jnp.where(tend, cnt, 0)
        phase = jnp.where(mdone, jnp.where(more, _PH_MICRO,
                                           jnp.where(live(root, t) & ~woken_out, _PH_TICK, _PH_DONE)), _PH_EVENT)
        return _Flat(phase=phase.astype(jnp.int32), tree=tree, key=c.key, k_tick=c.k_tick,
                     k_micro=k_micro, cur=e.cur, enter=e.enter, ret=e.ret, ret_from=e.ret_from, events=events,
                     i=i, cnt=cnt, root=root, t=t, micro=micro, calls=calls_, ts=ts, tt=tt, tc=tc)

    no_leaf = jnp.asarray(SUCCESS, jnp.int32)  # a status never read (see _event_core)

    def leaf(c: _Flat, leaf_state, pre=None):
        """The leaf call of ``c``'s next event, if it has one: ``(leaf_state, status)`` (under ``vmap``, run
        only when some lane calls; ``pre`` as in ``step``)."""
        _, s, k_micro, _, call = prelude(c) if pre is None else pre
        return _when(call, lambda x: _leaf_call(program, leaf_fn, k_micro, s._replace(leaf_state=x[0]), call),
                     (leaf_state, no_leaf))

    if sync_leaves:
        def body(carry):
            """The pending leaf call, then that event and every event up to the next leaf call."""
            c, leaf_state = carry
            leaf_state, status = leaf(c, leaf_state)
            c, _ = lax.while_loop(lambda cf: (cf[0].phase != _PH_DONE) & (cf[1] | ~calls(cf[0])),
                                  lambda cf: (step(cf[0], status), jnp.zeros((), bool)), (c, jnp.ones((), bool)))
            return c, leaf_state
    else:
        def body(carry):
            """One event (with its leaf call, if any)."""
            c, leaf_state = carry
            pre = prelude(c)  # once for both (XLA does not merge the while loops of two copies)
            leaf_state, status = leaf(c, leaf_state, pre)
            return step(c, status, pre), leaf_state

    z = jnp.zeros((), jnp.int32)
    running = jnp.asarray(RUNNING, jnp.int32)
    k0, k1 = jax.random.split(key)  # placeholders with the key's type (overwritten before use)
    init = _Flat(phase=jnp.where(live(running, z), _PH_TICK, _PH_DONE).astype(jnp.int32), tree=init_state(program),
                 key=key, k_tick=k0, k_micro=k1, cur=z, enter=jnp.ones((), bool), ret=running,
                 ret_from=z, events=z, i=z, cnt=z, root=running, t=z, micro=z, calls=z,
                 ts=jnp.full(T, -1, jnp.int32), tt=jnp.full((T, L), -1, jnp.int32), tc=jnp.zeros(T, jnp.int32))
    out, leaf_state = lax.while_loop(lambda c: c[0].phase != _PH_DONE, body, (init, leaf_state))
    return RunResult(status=out.root, ticks=out.t, micro_ticks=out.micro, leaf_calls=out.calls, error=out.tree.error,
                     leaf_state=leaf_state, tree=out.tree, trace_status=out.ts, trace_ticked=out.tt,
                     trace_count=out.tc)


#: Number of times a cached runner has been traced (tests use it to prove "no retrace per tree").
TRACE_COUNT = {"run": 0}


@functools.lru_cache(maxsize=None)
def runner(leaf_fn, *, trace_ticks: int = 8, record_trace: bool = False, tick_ms: int = DEFAULT_TICK_MS,
           trace_len: int | None = None, max_events: int | None = None, batch: str = "", sync_leaves: bool = False):
    """A cached, jitted ``fn(program, leaf_state, key, max_ticks, mode_wake, continue_after_done)``.

    The last three are runtime scalars (no recompilation when they change): ``mode_wake`` is the
    ``tick_once`` wake cap (0 = ``exactly_once``; see ``mode_wake``). Static: the leaf function, the trace
    buffer (``trace_ticks`` rows of ``trace_len`` leaf calls), the timer model ``tick_ms`` and the event cap.
    ``batch`` adds vmaps: ``""`` none, ``"p"`` programs, leaf states and keys batched together (one
    axis), ``"pm"`` programs [S] x instances [M] (leaf states and keys [S, M]). ``sync_leaves``: see ``run``.
    """

    def one(program, leaf_state, key, max_ticks, max_wake, continue_after_done):
        TRACE_COUNT["run"] += 1
        return run(program, leaf_state, key, leaf_fn=leaf_fn, max_ticks=max_ticks, mode="tick_once",
                   record_trace=record_trace, tick_ms=tick_ms, trace_len=trace_len, trace_ticks=trace_ticks,
                   max_events=max_events, max_wake=max_wake, continue_after_done=continue_after_done,
                   sync_leaves=sync_leaves)

    fn = one
    knobs = (None, None, None)
    if batch == "p":
        fn = jax.vmap(one, in_axes=(0, 0, 0) + knobs)
    elif batch == "pm":
        fn = jax.vmap(jax.vmap(one, in_axes=(None, 0, 0) + knobs), in_axes=(0, 0, 0) + knobs)
    elif batch:
        raise ValueError(f"unknown batch spec {batch!r}")
    return jax.jit(fn)


def mode_wake(mode: str, max_wake: int = 64) -> int:
    """The ``mode_wake`` runner argument of a mode: 0 for ``exactly_once``, ``max_wake`` for ``tick_once``."""
    return _max_wake(mode, max_wake)
