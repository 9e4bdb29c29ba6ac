"""The flow interpreter: a tree of synchronous leaves compiled on the host into transition tables.

When every leaf returns SUCCESS or FAILURE in the same tick (world primitives and conditions do), a tree made of
Sequence / Fallback / ReactiveSequence / ReactiveFallback / IfThenElse / WhileDoElse / Inverter / ForceSuccess /
ForceFailure / RetryUntilSuccessful / Repeat / KeepRunningUntilFailure / AlwaysSuccess / AlwaysFailure and
sync leaves runs BT.CPP's event machine along paths that are fixed by the leaf outcomes, except at the loop
decorators, whose counters decide. :func:`compile_flow` walks those paths once on the host (the same handler
rules as :mod:`bt_compile.interpreter`, for this node subset) and stores, per node and returned status, where
the walk ends: at the next leaf call (``LEAF``), at the root's result (``ROOT``) or at a loop decorator's
decision (``LOOP``), with the number of events on the way. :func:`run` then needs one gather per leaf call
instead of one ``lax.switch`` over every handler per event.

Loop decorators over sync children always yield (their child is reset, so it starts IDLE): Retry / Repeat
return RUNNING and raise the wake flag after each looping attempt, KeepRunningUntilFailure returns RUNNING
without it. The next micro-tick (or tick) walks from the root down the RUNNING chain to that decorator and
ticks its child again (``restart``); that walk is static as long as no ReactiveSequence / ReactiveFallback /
WhileDoElse is an ancestor of a loop decorator (they re-tick earlier children and may halt the chain), which
:func:`compile_flow` requires. Trees outside the class (Parallel, timers, stateful actions, memory and async
sequences, RunOnce, missing parameters, bad child counts) get ``None``: the general interpreter runs them.

Every observable of :func:`bt_compile.interpreter.run` is reproduced: root status, ticks, micro-ticks, leaf
calls, the leaf state, the trace and the leaf keys (``fold_in(fold_in(k_tick, micro_tick), event)`` with the
event's index in its micro-tick, ``k_tick`` split from the episode key once per tick). The per-node
``TreeState`` is not kept (``RunResult.tree`` is ``None``). Contract: leaves return SUCCESS or FAILURE; a
RUNNING or IDLE result gives ERROR (``ERR_SYNC_RUNNING`` / ``ERR_LEAF_IDLE``, what the general path gives
for a sync action), anything else ``ERR_LEAF_IDLE``.
"""
from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from bt_compile.interpreter import ERR_LEAF_IDLE, ERR_SYNC_RUNNING, ERR_WAKE_LIMIT, RunResult
from bt_compile.machine import wake as wake_mod
from bt_compile.machine.halt import _when
from bt_compile.nodes import Kind
from bt_compile.pytree import pytree_dataclass
from bt_compile.status import ERROR, FAILURE, RUNNING, SUCCESS

# resolution types
LEAF, ROOT, LOOP = 0, 1, 2
# loop kinds
L_NONE, L_RETRY, L_REPEAT, L_KRUF = 0, 1, 2, 3

_LEAVES = (Kind.ACTION, Kind.CONDITION)
_SEQ = (Kind.SEQUENCE, Kind.REACTIVE_SEQUENCE)
_FB = (Kind.FALLBACK, Kind.REACTIVE_FALLBACK)
_COND = (Kind.IF_THEN_ELSE, Kind.WHILE_DO_ELSE)
_SIMPLE = {Kind.INVERTER: {SUCCESS: FAILURE, FAILURE: SUCCESS}, Kind.FORCE_SUCCESS: {SUCCESS: SUCCESS, FAILURE: SUCCESS},
           Kind.FORCE_FAILURE: {SUCCESS: FAILURE, FAILURE: FAILURE}}
_LOOPS = {Kind.RETRY: L_RETRY, Kind.REPEAT: L_REPEAT, Kind.KEEP_RUNNING_UNTIL_FAILURE: L_KRUF}
_RESTARTS = (Kind.REACTIVE_SEQUENCE, Kind.REACTIVE_FALLBACK, Kind.WHILE_DO_ELSE)  # not above a loop decorator
FLOW_KINDS = frozenset(_LEAVES + _SEQ + _FB + _COND + tuple(_SIMPLE) + tuple(_LOOPS)
                       + (Kind.ALWAYS_SUCCESS, Kind.ALWAYS_FAILURE))
_SI = {SUCCESS: 0, FAILURE: 1}


@pytree_dataclass
class FlowTable:
    """Transition tables of one program (N = bucket; a leading batch axis when stacked). A resolution is
    ``(type, node, status, events)``: LEAF = the next leaf call is node's, ROOT = the root returns status,
    LOOP = loop decorator node decides on its child's status; events = events before that point (ROOT:
    including the root's return)."""

    up: jax.Array  # int32[N, 2, 4]  node returned SUCCESS (0) / FAILURE (1): the resolution after it
    restart: jax.Array  # int32[N, 4]  loop decorator node yielded: the resolution of the next micro-tick
    again: jax.Array  # int32[N, 4]  Retry / Repeat node ticks its child again in the same micro-tick
    first: jax.Array  # int32[4]     a tick that starts with the tree idle
    loop: jax.Array  # int32[N]     L_* kind of each node
    limit: jax.Array  # int32[N]     Retry num_attempts / Repeat num_cycles


def _walk(kind, parent, position, nch, param, n_of_child):
    """Host walkers ``descend(n)`` / ``up(n, s)`` -> (type, node, status, events)."""

    def descend(n, ev=0):
        k = kind[n]
        if k in _LEAVES:
            return (LEAF, n, 0, ev)
        if k in (Kind.ALWAYS_SUCCESS, Kind.ALWAYS_FAILURE):
            return up(n, SUCCESS if k == Kind.ALWAYS_SUCCESS else FAILURE, ev + 1)
        if k in (Kind.RETRY, Kind.REPEAT):
            lim = param[n]
            if not (0 < lim or lim == -1):  # count 0 < limit fails: exhausted without ticking the child
                return up(n, FAILURE if k == Kind.RETRY else SUCCESS, ev + 1)
        return descend(n_of_child(n, 0), ev + 1)

    def up(n, s, ev):
        """``n`` returned ``s`` in the event just counted in ``ev``."""
        p = parent[n]
        if p < 0:
            return (ROOT, 0, s, ev)
        k = kind[p]
        if k in _LOOPS:
            return (LOOP, p, s, ev)
        ev += 1  # p's resume event
        pos = position[n]
        if k in _SEQ or k in _FB:
            go_on = SUCCESS if k in _SEQ else FAILURE
            if s == go_on and pos + 1 < nch[p]:
                return descend(n_of_child(p, pos + 1), ev)
            return up(p, s, ev)
        if k in _SIMPLE:
            return up(p, _SIMPLE[k][s], ev)
        if k in _COND:
            if pos == 0:
                if s == SUCCESS:
                    return descend(n_of_child(p, 1), ev)
                if nch[p] == 3:
                    return descend(n_of_child(p, 2), ev)
                return up(p, FAILURE, ev)
            return up(p, s, ev)
        raise AssertionError(f"kind {k} outside the flow class")

    return descend, up


def flow_ok(program) -> bool:
    """Whether :func:`compile_flow` can compile the (unbatched, host) ``program``."""
    return _check(*_host(program)) is None


def _host(program):
    n = int(np.asarray(program.n_nodes))
    kind = [Kind(int(k)) if int(k) in Kind._value2member_map_ else None for k in np.asarray(program.kind)[:n]]
    return (n, kind, np.asarray(program.parent)[:n], np.asarray(program.position)[:n],
            np.asarray(program.n_children)[:n], np.asarray(program.param)[:n, 0], np.asarray(program.param_error)[:n])


def _check(n, kind, parent, position, nch, param, perr):
    """None if the program is in the flow class, else the reason."""
    if n < 1:
        return "empty"
    for i in range(n):
        if kind[i] not in FLOW_KINDS:
            return f"node {i}: kind {kind[i]!r}"
        if perr[i]:
            return f"node {i}: missing parameter"
        if kind[i] in _COND and nch[i] not in (2, 3):
            return f"node {i}: child count"
        if kind[i] in _LOOPS:
            a = parent[i]
            while a >= 0:
                if kind[a] in _RESTARTS:
                    return f"node {i}: loop decorator under {kind[a]!r}"
                a = parent[a]
    return None


def compile_flow(program) -> FlowTable | None:
    """The :class:`FlowTable` of an unbatched program (NumPy or JAX arrays), or ``None`` outside the class."""
    n, kind, parent, position, nch, param, perr = _host(program)
    if _check(n, kind, parent, position, nch, param, perr) is not None:
        return None
    size = int(np.asarray(program.kind).shape[-1])
    children = [[] for _ in range(n)]
    for i in range(1, n):
        children[parent[i]].append(i)
    descend, up = _walk(kind, parent, position, nch, param, lambda p, j: children[p][j])
    up_t = np.zeros((size, 2, 4), np.int32)
    up_t[:, :, 0] = ROOT  # unreachable rows
    restart = np.zeros((size, 4), np.int32)
    restart[:, 0] = ROOT
    again = restart.copy()
    loop = np.zeros(size, np.int32)
    limit = np.zeros(size, np.int32)
    for i in range(n):
        for s in (SUCCESS, FAILURE):
            up_t[i, _SI[s]] = up(i, s, 0)
        if kind[i] in _LOOPS:
            loop[i], limit[i] = _LOOPS[kind[i]], param[i]
            depth, a = 0, parent[i]
            while a >= 0:
                depth, a = depth + 1, parent[a]
            # events: enter root .. enter node i (depth + 1), then node i ticks its child
            restart[i] = descend(i + 1, depth + 1)
            again[i] = descend(i + 1, 0)
    return FlowTable(up=up_t, restart=restart, again=again, first=np.asarray(descend(0), np.int32), loop=loop, limit=limit)


def stack(tables) -> FlowTable:
    """Stack host tables along a new leading axis (all of one bucket)."""
    return jax.tree_util.tree_map(lambda *xs: np.stack(xs), *tables)


# ------------------------------------------------------------------------------------------------ run
class _Carry(NamedTuple):
    res: jax.Array  # int32[4] pending resolution (type, node, status, event index in the micro-tick)
    key: jax.Array
    k_tick: jax.Array
    k_micro: jax.Array
    i: jax.Array  # micro-ticks started in this tick
    wake: jax.Array  # bool
    run_node: jax.Array  # the loop decorator whose RUNNING suspended the tree
    fresh: jax.Array  # the node at the top of what this micro-tick entered IDLE (see loop_step)
    count: jax.Array  # int32[N] loop counters
    cnt: jax.Array  # leaf calls in this tick
    t: jax.Array
    root: jax.Array
    micro: jax.Array
    calls: jax.Array
    error: jax.Array
    done: jax.Array
    iters: jax.Array
    ts: jax.Array
    tt: jax.Array
    tc: jax.Array


def run(program, table: FlowTable, leaf_state, key, *, leaf_fn, max_ticks, max_wake=0, continue_after_done=False,
        record_trace: bool = False, trace_len: int | None = None, trace_ticks: int | None = None,
        loop_steps: int = 2):
    """``interpreter.run`` for a program of the flow class (``table = compile_flow(program)``), ``mode_wake``
    ``max_wake`` (0 = exactly_once). One loop iteration per leaf call; ``loop_steps`` loop decisions are taken
    in the same iteration (more wait for the next one, which calls no leaf). Returns an
    ``interpreter.RunResult`` with ``tree=None``, plus the iteration count: ``(result, iterations)``."""
    n = program.kind.shape[-1]
    L = (4 * n if trace_len is None else trace_len) if record_trace else 1
    T = (int(max_ticks) if trace_ticks is None else trace_ticks) if record_trace else 1
    max_ticks = jnp.asarray(max_ticks, jnp.int32)
    wake_cap = wake_mod.wake_cap(program, max_wake)  # exact for finite loops
    until_error = jnp.asarray(continue_after_done, bool)
    idx = jnp.arange(n)
    i32 = lambda v: jnp.asarray(v, jnp.int32)

    def live(root, t):
        return jnp.where(until_error, root != ERROR, root == RUNNING) & (t < max_ticks)

    def start_tick(c: _Carry, running):
        """A new tick: split the key, micro-tick 0 (the wake flag is not cleared), walk from the root."""
        key, k_tick = jax.random.split(c.key)
        res = jnp.where(running, table.restart[c.run_node], table.first)
        return c._replace(key=key, k_tick=k_tick, k_micro=jax.random.fold_in(k_tick, 0), i=i32(0), cnt=i32(0),
                          res=res, fresh=jnp.where(running, c.run_node, 0))

    def leaf_step(c: _Carry, leaf_state):
        call = (c.res[0] == LEAF) & ~c.done
        node = c.res[1]

        def f(x):
            new, s = leaf_fn(x[0], node, program.leaf_id[node], program.args[node],
                             jax.random.fold_in(c.k_micro, c.res[3]))
            return jax.tree_util.tree_map(lambda a, b: jnp.where(call, a, b), new, x[0]), jnp.asarray(s, jnp.int32)

        leaf_state, s = _when(jnp.any(call), f, (leaf_state, i32(SUCCESS)))
        if record_trace:
            row = jnp.where(call & (c.cnt < L) & (c.t < T), c.t, T)
            tt = c.tt.at[row, jnp.clip(c.cnt, 0, L - 1)].set(node, mode="drop")
        else:
            tt = c.tt
        good = (s == SUCCESS) | (s == FAILURE)
        nxt = table.up[node, jnp.where(s == SUCCESS, 0, 1)]
        nxt = nxt.at[3].add(c.res[3] + 1)
        err = jnp.where(s == RUNNING, ERR_SYNC_RUNNING, ERR_LEAF_IDLE)
        bad = call & ~good
        res = jnp.where(call, jnp.where(bad, jnp.stack([i32(ROOT), i32(0), i32(ERROR), c.res[3] + 1]), nxt), c.res)
        return c._replace(res=res, tt=tt, cnt=c.cnt + call, error=jnp.where(bad & (c.error == 0), err, c.error)), \
            leaf_state

    def loop_step(c: _Carry):
        """A loop decorator's decision: return upwards, tick the child again, or yield (res becomes ROOT
        RUNNING, run_node set).

        Retry / Repeat yield only when their child started this attempt IDLE. A micro-tick that restarts at a
        suspended loop decorator R re-enters the RUNNING chain above R, so a loop decorator strictly above R
        (``stale``) sees its child's first result with a RUNNING entry status and ticks it again at once;
        after that decision its subtree was entered IDLE (``fresh`` moves up to it)."""
        act = (c.res[0] == LOOP) & ~c.done
        d, r, ev = c.res[1], c.res[2], c.res[3]
        lk, lim, cnt = table.loop[d], table.limit[d], c.count[d]
        stale = (d < c.fresh) & (c.fresh < program.subtree_end[d])
        loop_on = jnp.where(lk == L_RETRY, FAILURE, SUCCESS)
        count2 = cnt + 1
        again = (lk == L_KRUF) | (count2 < lim) | (lim == -1)
        looping = (r == loop_on) & again
        inline = looping & stale & (lk != L_KRUF)
        yields = looping & ~inline
        # returning: stop status, exhausted status (= loop_on for Retry / Repeat), KRUF's FAILURE
        ret = table.up[d, jnp.where(r == SUCCESS, 0, 1)]
        ret = ret.at[3].add(ev + 1)
        rerun = table.again[d].at[3].add(ev + 1)
        run_res = jnp.stack([i32(ROOT), i32(0), i32(RUNNING), ev + 1])
        res = jnp.where(act, jnp.where(yields, run_res, jnp.where(inline, rerun, ret)), c.res)
        new_count = jnp.where(looping, count2, 0)
        count = jnp.where(act & (idx == d) & (lk != L_KRUF), new_count, c.count)
        return c._replace(res=res, count=count, run_node=jnp.where(act & yields, d, c.run_node),
                          wake=c.wake | (act & yields & (lk != L_KRUF)),
                          fresh=jnp.where(act & stale, d, c.fresh))

    def root_step(c: _Carry):
        """The micro-tick ends at the root's result: another micro-tick, the tick's end, the episode's end."""
        act = (c.res[0] == ROOT) & ~c.done
        mroot = c.res[2]
        i = c.i + 1
        more = act & (mroot == RUNNING) & c.wake & (i <= wake_cap)
        # wake-ups exhausted (tick_once): BT.CPP's tickOnce would loop on, so the episode ends here
        woken_out = act & (mroot == RUNNING) & c.wake & (i > wake_cap) & (wake_cap > 0)
        tend = act & ~more
        micro_res = table.restart[c.run_node]
        c1 = c._replace(i=jnp.where(act, i, c.i), wake=c.wake & ~more,
                        k_micro=jnp.where(more, jax.random.fold_in(c.k_tick, i), c.k_micro),
                        res=jnp.where(more, micro_res, c.res), fresh=jnp.where(more, c.run_node, c.fresh))
        if record_trace:
            rowm = tend & (jnp.arange(T) == c.t)
            ts, tc = jnp.where(rowm, mroot, c.ts), jnp.where(rowm, c.cnt, c.tc)
        else:
            ts, tc = c.ts, c.tc
        t = c.t + tend
        root = jnp.where(tend, mroot, c.root)
        c1 = c1._replace(t=t, root=root, ts=ts, tc=tc, micro=c1.micro + jnp.where(tend, i, 0),
                         calls=c1.calls + jnp.where(tend, c.cnt, 0))
        c1 = c1._replace(error=jnp.where(woken_out & (c1.error == 0), ERR_WAKE_LIMIT, c1.error))
        go = tend & live(root, t) & ~woken_out
        nt = start_tick(c1, root == RUNNING)
        c2 = jax.tree_util.tree_map(lambda a, b: jnp.where(go, a, b), nt, c1)
        return c2._replace(done=c.done | (tend & ~go))

    def body(carry):
        c, leaf_state = carry
        c, leaf_state = leaf_step(c, leaf_state)
        for _ in range(max(1, loop_steps)):
            c = root_step(loop_step(c))
        return c._replace(iters=c.iters + 1), leaf_state

    z = i32(0)
    k0, k1 = jax.random.split(key)  # placeholders with the key's type (overwritten before use)
    c = _Carry(res=jnp.asarray(table.first, jnp.int32), key=key, k_tick=k0, k_micro=k1, i=z, wake=jnp.zeros((), bool),
               run_node=z, fresh=z, count=jnp.zeros(n, jnp.int32), cnt=z, t=z, root=i32(RUNNING), micro=z, calls=z, error=z,
               done=~live(i32(RUNNING), z), iters=z, ts=jnp.full(T, -1, jnp.int32),
               tt=jnp.full((T, L), -1, jnp.int32), tc=jnp.zeros(T, jnp.int32))
    c = jax.tree_util.tree_map(lambda a, b: jnp.where(c.done, a, b), c, start_tick(c, jnp.zeros((), bool)))
    out, leaf_state = lax.while_loop(lambda x: ~x[0].done, body, (c, leaf_state))
    res = RunResult(status=out.root, ticks=out.t, micro_ticks=out.micro, leaf_calls=out.calls, error=out.error,
                    leaf_state=leaf_state, tree=None, trace_status=out.ts, trace_ticked=out.tt, trace_count=out.tc)
    return res, out.iters


#: Number of times a cached flow runner has been traced.
TRACE_COUNT = {"run": 0}


@functools.lru_cache(maxsize=None)
def runner(leaf_fn, *, trace_ticks: int = 8, record_trace: bool = False, trace_len: int | None = None,
           batch: str = ""):
    """A cached, jitted ``fn(program, table, leaf_state, key, max_ticks, mode_wake, continue_after_done)``
    returning ``(RunResult, iterations)``: :func:`bt_compile.interpreter.runner`'s contract for flow programs
    (``batch``: ``""``, ``"p"`` or ``"pm"`` as there; tables are batched like programs)."""

    def one(program, table, leaf_state, key, max_ticks, max_wake, continue_after_done):
        TRACE_COUNT["run"] += 1
        return run(program, table, leaf_state, key, leaf_fn=leaf_fn, max_ticks=max_ticks, max_wake=max_wake,
                   continue_after_done=continue_after_done, record_trace=record_trace, trace_len=trace_len,
                   trace_ticks=trace_ticks)

    fn = one
    knobs = (None, None, None)
    if batch == "p":
        fn = jax.vmap(one, in_axes=(0, 0, 0, 0) + knobs)
    elif batch == "pm":
        fn = jax.vmap(jax.vmap(one, in_axes=(None, None, 0, 0) + knobs), in_axes=(0, 0, 0, 0) + knobs)
    elif batch:
        raise ValueError(f"unknown batch spec {batch!r}")
    return jax.jit(fn)
