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
event's index in its micro-tick, ``k_tick`` split from the episode key once per tick; derived lazily, where a leaf
is called, and not at all for a leaf function that never reads its key). The per-node
``TreeState`` is not kept (``RunResult.tree`` is ``None``). Contract: leaves return SUCCESS or FAILURE; a
RUNNING or IDLE result gives ERROR (``ERR_SYNC_RUNNING`` / ``ERR_LEAF_IDLE``, what the general path gives
for a sync action), anything else ``ERR_LEAF_IDLE``.

:func:`run` is one episode (callers ``vmap`` it); :func:`run_lanes` runs a batch of episodes in one loop, either all
at once or through a queue of ``lanes`` slots that are refilled as episodes end, so that a few long episodes do not
make every lane of a batch pay for their iterations (``bt_compile.bench``, docs/performance.md).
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
from bt_compile.platform import by_platform, gpu_loop_options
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
    key: jax.Array  # the episode key, split once per tick (``pend`` splits not yet applied)
    k_tick: jax.Array  # this tick's key (once ``pend`` is 0)
    k_micro: jax.Array  # fold_in(k_tick, i) (once ``mstale`` is False)
    pend: jax.Array  # int32: ticks started whose key split is not yet applied
    mstale: jax.Array  # bool: k_micro is not yet this micro-tick's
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


class _Tabs(NamedTuple):
    """What the loop reads of one lane's program and flow table (loop invariants)."""

    up: jax.Array  # int32[N, 2, 4]
    restart: jax.Array  # int32[N, 4]
    again: jax.Array  # int32[N, 4]
    first: jax.Array  # int32[4]
    loop: jax.Array  # int32[N]
    limit: jax.Array  # int32[N]
    subtree_end: jax.Array  # int32[N]
    leaf_id: jax.Array  # int32[N]
    args: jax.Array  # int32[N, A]
    wake_cap: jax.Array  # int32[]


@jax.tree_util.register_pytree_node_class
class _Rows:
    """One lane's view of a per-node table that all programs of a batch share: ``view[i, ...]`` is
    ``flat[off + i', ...]`` with ``i'`` the node index as indexing one program's ``[N, ...]`` table gives it
    (negative once wrapped, then clamped to ``[0, N)``). Under ``vmap`` ``flat`` (int32[P * N, ...]) stays
    unbatched and only ``off`` (``program * N``) is per lane, so a batch's lanes read their tables from one small
    array instead of a copy per lane (:func:`run_lanes`)."""

    def __init__(self, flat, off, n: int):
        self.flat, self.off, self.n = flat, off, n

    def tree_flatten(self):
        return (self.flat, self.off), self.n

    @classmethod
    def tree_unflatten(cls, n, children):
        return cls(*children, n)

    def __getitem__(self, idx):
        i, rest = (idx[0], idx[1:]) if isinstance(idx, tuple) else (idx, ())
        i = jnp.asarray(i, jnp.int32)
        i = jnp.clip(jnp.where(i < 0, i + self.n, i), 0, self.n - 1)
        return self.flat[(self.off + i,) + rest]


#: the per-node fields of :class:`_Tabs` (the rest, ``first`` and ``wake_cap``, are per program)
_NODE_FIELDS = ("up", "restart", "again", "loop", "limit", "subtree_end", "leaf_id", "args")


def _shared_tabs(tbs: _Tabs, n: int):
    """``(tabs_of(prog), in_axes)``: per-lane :class:`_Tabs` whose node tables are :class:`_Rows` views into the
    batch's stacked tables ``tbs`` [P] (``prog`` int32[B] the lanes' programs), and the ``vmap`` axes of that."""
    p = int(tbs.up.shape[0])
    flat = {f: getattr(tbs, f).reshape((p * n,) + getattr(tbs, f).shape[2:]) for f in _NODE_FIELDS}

    def tabs_of(prog):
        return tbs._replace(first=tbs.first[prog], wake_cap=tbs.wake_cap[prog],
                            **{f: _Rows(flat[f], prog * n, n) for f in _NODE_FIELDS})

    axes = _Tabs(**{f: _Rows(None, 0, n) for f in _NODE_FIELDS}, first=0, wake_cap=0)
    return tabs_of, axes


def _uses_key(leaf_fn, *args) -> bool:
    """Whether ``leaf_fn(leaf_state, node, primitive, args, key)`` reads its key (its jaxpr, traced on the
    arguments' shapes, refers to it): a leaf that does not (scripted leaves) gets no key derived at all. A leaf
    may declare it (optional protocol: ``leaf_fn.reads_key``, a Python bool that must equal the traced answer),
    which spares a trace of the whole leaf."""
    declared = getattr(leaf_fn, "reads_key", None)
    if declared is not None:
        return bool(declared)
    sds = jax.tree_util.tree_map(lambda x: jax.ShapeDtypeStruct(jnp.shape(x), x.dtype), args)
    jx = jax.make_jaxpr(leaf_fn)(*sds).jaxpr
    k = jx.invars[-1]
    return any(v is k for e in jx.eqns for v in e.invars) or any(v is k for v in jx.outvars)


def _tabs(program, table: FlowTable, max_wake) -> _Tabs:
    return _Tabs(up=table.up, restart=table.restart, again=table.again, first=jnp.asarray(table.first, jnp.int32),
                 loop=table.loop, limit=table.limit, subtree_end=program.subtree_end, leaf_id=program.leaf_id,
                 args=program.args, wake_cap=wake_mod.wake_cap(program, max_wake))  # exact for finite loops


def _machine(n: int, *, leaf_fn, max_ticks, continue_after_done, record_trace, trace_len, trace_ticks, loop_steps):
    """The per-lane pieces of :func:`run` for programs of bucket ``n``: ``init(tb, key) -> carry``,
    ``body(tb, (carry, leaf_state)) -> (carry, leaf_state)`` (a finished lane is left as it is) and
    ``result(carry, leaf_state) -> (RunResult, iterations)``."""
    L = (4 * n if trace_len is None else trace_len) if record_trace else 1
    T = (int(max_ticks) if trace_ticks is None else trace_ticks) if record_trace else 1
    max_ticks = jnp.asarray(max_ticks, jnp.int32)
    until_error = jnp.asarray(continue_after_done, bool)
    idx = jnp.arange(n)
    i32 = lambda v: jnp.asarray(v, jnp.int32)

    def live(root, t):
        return jnp.where(until_error, root != ERROR, root == RUNNING) & (t < max_ticks)

    def start_tick(tb: _Tabs, c: _Carry, running):
        """A new tick: a key split due, micro-tick 0 (the wake flag is not cleared), walk from the root."""
        res = jnp.where(running, tb.restart[c.run_node], tb.first)
        return c._replace(pend=c.pend + 1, mstale=jnp.ones((), bool), i=i32(0), cnt=i32(0), res=res,
                          fresh=jnp.where(running, c.run_node, 0))

    def split_due(c: _Carry):
        do = c.pend > 0
        key, k_tick = jax.random.split(c.key)
        return c._replace(key=jnp.where(do, key, c.key), k_tick=jnp.where(do, k_tick, c.k_tick), pend=c.pend - do)

    def keys_due(c: _Carry, call, need):
        """The keys are only seen by leaf calls, so they are derived lazily: the splits of the ticks started since
        the last iteration (usually one, at most ``max(1, loop_steps)``: each iteration's loop decisions start at
        most one tick each), then ``k_micro`` where a leaf is called and the micro-tick changed (and the leaf needs
        a key now: ``need``).

        On CPU both are loops (a while loop that runs while any lane has a split due, a loop of at most one
        iteration for ``k_micro``), so that lanes that need nothing cost nothing. Elsewhere they are straight-line
        code (:func:`bt_compile.platform.by_platform`, resolved when the runner is lowered): a GPU runs a while loop's
        iterations from the host (a device-to-host copy of its predicate each), which these loops inside the
        interpreter's loop would pay on every event, while computing ``max(1, loop_steps)`` masked splits and
        one masked ``fold_in`` on every lane is a few integer operations. Both give the same keys."""
        def on_cpu(c):
            c = lax.while_loop(lambda x: jnp.any(x.pend > 0), split_due, c)
            upd = c.mstale & call
            return _when(jnp.any(upd) & need, lambda x: x._replace(
                k_micro=jnp.where(upd, jax.random.fold_in(x.k_tick, x.i), x.k_micro), mstale=x.mstale & ~upd), c)

        def straight(c):
            for _ in range(max(1, loop_steps)):   # split_due is the identity where none is due
                c = split_due(c)
            upd = c.mstale & call & need
            return c._replace(k_micro=jnp.where(upd, jax.random.fold_in(c.k_tick, c.i), c.k_micro),
                              mstale=c.mstale & ~upd)
        return by_platform(c, cpu=on_cpu, default=straight)

    def leaf_step(tb: _Tabs, c: _Carry, leaf_state):
        call = (c.res[0] == LEAF) & ~c.done
        node = c.res[1]
        keyed = _uses_key(leaf_fn, leaf_state, node, tb.leaf_id[node], tb.args[node], c.key)
        # a leaf may say at run time (an unbatched bool[], e.g. its noise table is all zeros) that it reads no key
        # now: then none is derived (a real branch under vmap), and it gets the episode key, unused
        need = jnp.asarray(leaf_fn.key_needed() if hasattr(leaf_fn, "key_needed") else True, bool)
        if keyed:
            c = keys_due(c, call, need)

        def leaf_key():
            return (lax.cond(need, lambda: jax.random.fold_in(c.k_micro, c.res[3]), lambda: c.key) if keyed
                    else c.key)  # a leaf that ignores its key

        def f(x):
            new, s = leaf_fn(x[0], node, tb.leaf_id[node], tb.args[node], leaf_key())
            return new, jnp.asarray(s, jnp.int32)

        if hasattr(leaf_fn, "masked"):
            # a leaf that can be told to change nothing (optional protocol: ``leaf_fn.masked(leaf_state, node,
            # primitive, args, key, skip) -> (leaf_state, status)``, ``leaf_state`` unchanged where ``skip``)
            # is called on every lane: no loop whose batched carry would be selected whole after the call
            leaf_state, s = leaf_fn.masked(leaf_state, node, tb.leaf_id[node], tb.args[node], leaf_key(), ~call)
            s = jnp.where(call, jnp.asarray(s, jnp.int32), i32(SUCCESS))
        else:
            # ``_when`` runs f only where ``call`` holds: unbatched a loop of at most one iteration, under
            # ``vmap`` a batched loop, which keeps the carry of each lane whose predicate is false
            leaf_state, s = _when(jnp.any(call), f, (leaf_state, i32(SUCCESS)))
        if record_trace:
            row = jnp.where(call & (c.cnt < L) & (c.t < T), c.t, T)
            tt = c.tt.at[row, jnp.clip(c.cnt, 0, L - 1)].set(node, mode="drop")
        else:
            tt = c.tt
        good = (s == SUCCESS) | (s == FAILURE)
        nxt = tb.up[node, jnp.where(s == SUCCESS, 0, 1)]
        nxt = nxt.at[3].add(c.res[3] + 1)
        err = jnp.where(s == RUNNING, ERR_SYNC_RUNNING, ERR_LEAF_IDLE)
        bad = call & ~good
        res = jnp.where(call, jnp.where(bad, jnp.stack([i32(ROOT), i32(0), i32(ERROR), c.res[3] + 1]), nxt), c.res)
        return c._replace(res=res, tt=tt, cnt=c.cnt + call, error=jnp.where(bad & (c.error == 0), err, c.error)), \
            leaf_state

    def loop_step(tb: _Tabs, c: _Carry):
        """A loop decorator's decision: return upwards, tick the child again, or yield (res becomes ROOT
        RUNNING, run_node set).

        Retry / Repeat yield only when their child started this attempt IDLE. A micro-tick that restarts at a
        suspended loop decorator R re-enters the RUNNING chain above R, so a loop decorator strictly above R
        (``stale``) sees its child's first result with a RUNNING entry status and ticks it again at once;
        after that decision its subtree was entered IDLE (``fresh`` moves up to it)."""
        act = (c.res[0] == LOOP) & ~c.done
        d, r, ev = c.res[1], c.res[2], c.res[3]
        lk, lim, cnt = tb.loop[d], tb.limit[d], c.count[d]
        stale = (d < c.fresh) & (c.fresh < tb.subtree_end[d])
        loop_on = jnp.where(lk == L_RETRY, FAILURE, SUCCESS)
        count2 = cnt + 1
        again = (lk == L_KRUF) | (count2 < lim) | (lim == -1)
        looping = (r == loop_on) & again
        inline = looping & stale & (lk != L_KRUF)
        yields = looping & ~inline
        # returning: stop status, exhausted status (= loop_on for Retry / Repeat), KRUF's FAILURE
        ret = tb.up[d, jnp.where(r == SUCCESS, 0, 1)]
        ret = ret.at[3].add(ev + 1)
        rerun = tb.again[d].at[3].add(ev + 1)
        run_res = jnp.stack([i32(ROOT), i32(0), i32(RUNNING), ev + 1])
        res = jnp.where(act, jnp.where(yields, run_res, jnp.where(inline, rerun, ret)), c.res)
        new_count = jnp.where(looping, count2, 0)
        count = jnp.where(act & (idx == d) & (lk != L_KRUF), new_count, c.count)
        return c._replace(res=res, count=count, run_node=jnp.where(act & yields, d, c.run_node),
                          wake=c.wake | (act & yields & (lk != L_KRUF)),
                          fresh=jnp.where(act & stale, d, c.fresh))

    def root_step(tb: _Tabs, c: _Carry):
        """The micro-tick ends at the root's result: another micro-tick, the tick's end, the episode's end."""
        act = (c.res[0] == ROOT) & ~c.done
        mroot = c.res[2]
        i = c.i + 1
        more = act & (mroot == RUNNING) & c.wake & (i <= tb.wake_cap)
        # wake-ups exhausted (tick_once): BT.CPP's tickOnce would loop on, so the episode ends here
        woken_out = act & (mroot == RUNNING) & c.wake & (i > tb.wake_cap) & (tb.wake_cap > 0)
        tend = act & ~more
        micro_res = tb.restart[c.run_node]
        c1 = c._replace(i=jnp.where(act, i, c.i), wake=c.wake & ~more,
                        mstale=c.mstale | more,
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
        nt = start_tick(tb, c1, root == RUNNING)
        c2 = jax.tree_util.tree_map(lambda a, b: jnp.where(go, a, b), nt, c1)
        return c2._replace(done=c.done | (tend & ~go))

    def body(tb: _Tabs, carry):
        c, leaf_state = carry
        was_live = ~c.done
        c, leaf_state = leaf_step(tb, c, leaf_state)
        for _ in range(max(1, loop_steps)):
            c = root_step(tb, loop_step(tb, c))
        return c._replace(iters=c.iters + was_live.astype(jnp.int32)), leaf_state

    def init(tb: _Tabs, key):
        z = i32(0)
        c = _Carry(res=tb.first, key=key, k_tick=key, k_micro=key, pend=z, mstale=jnp.zeros((), bool), i=z, wake=jnp.zeros((), bool), run_node=z, fresh=z,
                   count=jnp.zeros(n, jnp.int32), cnt=z, t=z, root=i32(RUNNING), micro=z, calls=z, error=z,
                   done=~live(i32(RUNNING), z), iters=z, ts=jnp.full(T, -1, jnp.int32),
                   tt=jnp.full((T, L), -1, jnp.int32), tc=jnp.zeros(T, jnp.int32))
        return jax.tree_util.tree_map(lambda a, b: jnp.where(c.done, a, b), c, start_tick(tb, c, jnp.zeros((), bool)))

    def result(c: _Carry, leaf_state):
        return RunResult(status=c.root, ticks=c.t, micro_ticks=c.micro, leaf_calls=c.calls, error=c.error,
                         leaf_state=leaf_state, tree=None, trace_status=c.ts, trace_ticked=c.tt,
                         trace_count=c.tc), c.iters

    return init, body, result


def run(program, table: FlowTable, leaf_state, key, *, leaf_fn, max_ticks, max_wake=0, continue_after_done=False,
        record_trace: bool = False, trace_len: int | None = None, trace_ticks: int | None = None,
        loop_steps: int = 2):
    """``interpreter.run`` for a program of the flow class (``table = compile_flow(program)``), ``mode_wake``
    ``max_wake`` (0 = exactly_once). One loop iteration per leaf call; ``loop_steps`` loop decisions are taken
    in the same iteration (more wait for the next one, which calls no leaf). Returns an
    ``interpreter.RunResult`` with ``tree=None``, plus the iteration count: ``(result, iterations)``."""
    init, body, result = _machine(program.kind.shape[-1], leaf_fn=leaf_fn, max_ticks=max_ticks,
                                  continue_after_done=continue_after_done, record_trace=record_trace,
                                  trace_len=trace_len, trace_ticks=trace_ticks, loop_steps=loop_steps)
    tb = _tabs(program, table, max_wake)
    out = lax.while_loop(lambda x: ~x[0].done, functools.partial(body, tb), (init(tb, key), leaf_state))
    return result(*out)


def _take(tree, i):
    return jax.tree_util.tree_map(lambda x: x[i], tree)


def auto_lanes(b: int) -> int:
    """Slots for :func:`run_lanes` over ``b`` episodes of very different lengths: about ``sqrt(32 b)`` (a power of
    two, at least 64, at most ``b``). With an iteration costing ``a + c * lanes``, ``s`` iterations in all and
    ``x`` for the longest episode, ``sqrt(s a / (x c))`` minimises ``(s / lanes + x) (a + c * lanes)``; on CPU
    ``a / c`` is some hundreds of lanes and the random trees of ``bt_compile.bench`` have ``s / x`` ~ ``b / 30``."""
    c = 1 << max(0, int(np.sqrt(32 * max(1, b))).bit_length() - 1)
    return int(min(b, max(64, c)))


def run_lanes(programs, tables: FlowTable, prog, leaf_states, keys, *, leaf_fn, max_ticks, max_wake=0,
              continue_after_done=False, record_trace: bool = False, trace_len: int | None = None,
              trace_ticks: int | None = None, loop_steps: int = 2, lanes: int | None = None, refill: int = 4):
    """:func:`run` for B episodes at once: lane ``b`` runs program ``prog[b]`` of the stacked ``programs`` /
    ``tables`` [P] on ``leaf_states[b]`` with ``keys[b]``. Returns ``(RunResult [B], iterations int32[B])``, each
    lane's exactly what :func:`run` gives it.

    Under ``vmap`` a while loop runs until its slowest lane is done, every lane paying each iteration. With
    ``lanes = C < B`` only C episodes run at a time, in C slots: whenever at least ``C // refill`` slots are done
    (or all of them), their results are written out and they take the next episodes of the queue. A batch whose
    episodes need very different iteration counts (a few loop to the tick limit, most end after a few leaf
    calls) then costs about ``sum(iterations) / C + max(iterations)`` iterations of C lanes instead of
    ``max(iterations)`` of B; a batch of equal episodes gains nothing (``lanes=None``: all B at once, no queue)."""
    b = int(keys.shape[0])
    n = programs.kind.shape[-1]
    tbs = jax.vmap(lambda p, t: _tabs(p, t, max_wake))(programs, tables)
    tabs_of, axes = _shared_tabs(tbs, n)
    c_lanes = b if lanes is None else max(1, min(int(lanes), b))
    init, body, result = _machine(n, leaf_fn=leaf_fn, max_ticks=max_ticks, continue_after_done=continue_after_done,
                                  record_trace=record_trace, trace_len=trace_len, trace_ticks=trace_ticks,
                                  loop_steps=loop_steps)
    v_init, v_body, v_result = jax.vmap(init, in_axes=(axes, 0)), jax.vmap(body, in_axes=(axes, 0)), jax.vmap(result)
    if c_lanes == b:
        tb = tabs_of(prog)
        out = lax.while_loop(lambda x: jnp.any(~x[0].done), lambda x: v_body(tb, x), (v_init(tb, keys), leaf_states))
        return v_result(*out)
    thresh = max(1, c_lanes // max(1, refill))
    slots = jnp.arange(c_lanes, dtype=jnp.int32)

    def load(lane, c, ls, ps, nxt, free):
        """Free slots take the next episodes of the queue; a slot left without one holds lane ``b`` (none)."""
        rank = jnp.cumsum(free) - 1
        new = nxt + rank
        take = free & (new < b)
        src = jnp.clip(new, 0, b - 1)
        c_new, ls_new = v_init(tabs_of(prog[src]), keys[src]), _take(leaf_states, src)
        sel = lambda a, o: jnp.where(take.reshape(take.shape + (1,) * (a.ndim - 1)), a, o)
        c = jax.tree_util.tree_map(sel, c_new, c)
        c = c._replace(done=jnp.where(free & ~take, True, c.done))
        lane = jnp.where(take, new, jnp.where(free, b, lane))
        return lane, c, jax.tree_util.tree_map(sel, ls_new, ls), jnp.where(take, prog[src], ps), \
            jnp.minimum(nxt + jnp.sum(free, dtype=jnp.int32), b)

    def flush(out, lane, c, ls):
        """The results of done slots, written to their lanes (each lane once: a flushed slot is reloaded)."""
        dst = jnp.where(c.done, lane, b)
        return jax.tree_util.tree_map(lambda o, x: o.at[dst].set(x, mode="drop"), out, v_result(c, ls))

    def inner(ps, nxt, x):
        tb = tabs_of(ps)

        def cond(y):
            c = y[0]
            return jnp.any(~c.done) & ((nxt >= b) | (jnp.sum(c.done, dtype=jnp.int32) < thresh))
        return lax.while_loop(cond, lambda y: v_body(tb, y), x)

    # slot j starts with lane j (C < B); the queue goes on at lane C
    ps0 = prog[:c_lanes]
    c0, ls0 = v_init(tabs_of(ps0), keys[:c_lanes]), _take(leaf_states, slots)
    out0 = jax.tree_util.tree_map(lambda x: jnp.zeros((b,) + x.shape[1:], x.dtype), v_result(c0, ls0))
    lane, nxt = slots, jnp.int32(c_lanes)

    def outer(x):
        out, lane, c, ls, ps, nxt = x
        c, ls = inner(ps, nxt, (c, ls))
        out = flush(out, lane, c, ls)
        lane, c, ls, ps, nxt = load(lane, c, ls, ps, nxt, c.done)
        return out, lane, c, ls, ps, nxt

    # until no slot holds an episode (an episode loaded by the last refill may be done at once: max_ticks 0)
    out = lax.while_loop(lambda x: jnp.any(x[1] < b), outer, (out0, lane, c0, ls0, ps0, nxt))[0]
    return out


#: Number of times a cached flow runner has been traced.
TRACE_COUNT = {"run": 0}


@functools.lru_cache(maxsize=None)
def runner(leaf_fn, *, trace_ticks: int = 8, record_trace: bool = False, trace_len: int | None = None,
           batch: str = "", lanes: int | None = None, refill: int = 4):
    """A cached, jitted ``fn(program, table, leaf_state, key, max_ticks, mode_wake, continue_after_done)``
    returning ``(RunResult, iterations)``: :func:`bt_compile.interpreter.runner`'s contract for flow programs
    (``batch``: ``""``, ``"p"`` or ``"pm"`` as there; tables are batched like programs). With ``lanes`` (``"p"`` /
    ``"pm"`` only) the batch's episodes run through :func:`run_lanes`' queue of ``lanes`` slots (same results)."""
    kw = dict(trace_ticks=trace_ticks, record_trace=record_trace, trace_len=trace_len)

    def one(program, table, leaf_state, key, max_ticks, max_wake, continue_after_done):
        TRACE_COUNT["run"] += 1
        return run(program, table, leaf_state, key, leaf_fn=leaf_fn, max_ticks=max_ticks, max_wake=max_wake,
                   continue_after_done=continue_after_done, **kw)

    def queued(programs, tables, states, keys, max_ticks, max_wake, continue_after_done):
        TRACE_COUNT["run"] += 1
        lead = keys.shape                  # [S] ("p") or [S, M] ("pm")
        b = int(np.prod(lead))
        prog = jnp.repeat(jnp.arange(lead[0], dtype=jnp.int32), b // lead[0])
        flat = lambda x: x.reshape((b,) + x.shape[len(lead):])
        r, it = run_lanes(programs, tables, prog, jax.tree_util.tree_map(flat, states), flat(keys), leaf_fn=leaf_fn,
                          max_ticks=max_ticks, max_wake=max_wake, continue_after_done=continue_after_done,
                          lanes=lanes, refill=refill, **kw)
        return jax.tree_util.tree_map(lambda x: x.reshape(lead + x.shape[1:]), (r, it))

    fn = one
    knobs = (None, None, None)
    if lanes is not None and batch in ("p", "pm"):
        fn = queued
    elif lanes is not None:
        raise ValueError("lanes needs batch 'p' or 'pm'")
    elif batch == "p":
        fn = jax.vmap(one, in_axes=(0, 0, 0, 0) + knobs)
    elif batch == "pm":
        fn = jax.vmap(jax.vmap(one, in_axes=(None, None, 0, 0) + knobs), in_axes=(0, 0, 0, 0) + knobs)
    elif batch:
        raise ValueError(f"unknown batch spec {batch!r}")
    return jax.jit(fn, compiler_options=gpu_loop_options())   # only the GPU reads them
