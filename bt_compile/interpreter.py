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
``max_wake`` extra micro-ticks within one outer tick (root RUNNING, ``ERR_WAKE_LIMIT``: BT.CPP's ``tickOnce``
would keep looping, e.g. ``RetryUntilSuccessful num_attempts="-1"`` over a failing leaf, so the tick never
returns). Callers classify both codes with the tick limit (``mjx_world.evaluate.classify``).
"""
from __future__ import annotations

import functools
import math
from typing import Any, Callable, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from bt_compile.nodes import Kind
from bt_compile.program import DECORATOR_KINDS, LEAF_KINDS, TickProgram, ticks_for_msec
from bt_compile.pytree import pytree_dataclass
from bt_compile.status import ERROR, FAILURE, IDLE, RUNNING, SKIPPED, SUCCESS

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
ERR_WAKE_LIMIT = 10  # tick_once: the root still RUNNING and woken after max_wake extra micro-ticks (BT.CPP loops on)
ERROR_NAMES = ("none", "sync_running", "leaf_idle", "child_idle", "parallel_threshold", "child_count",
               "skipped_condition", "missing_param", "event_limit", "padding", "wake_limit")

DEFAULT_TICK_MS = 40
MODES = ("exactly_once", "tick_once")

_TICK, _RETURN = 0, 1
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


# ------------------------------------------------------------------------------------------------
# exact BT.CPP reset / halt


def _when(pred, fn, x):
    """``fn(x)`` where ``pred`` holds, else ``x``: a while loop of at most one iteration, so under ``vmap`` (where
    ``lax.cond`` becomes a select that always runs both sides) ``fn`` runs only when some lane needs it."""
    return lax.while_loop(lambda c: c[1], lambda c: (fn(c[0]), jnp.zeros((), bool)), (x, jnp.asarray(pred, bool)))[0]


class _Topo(NamedTuple):
    """Loop-invariant tables of a program used by ``_reset`` (computed once per ``run``)."""

    anc: jax.Array  # bool[N, N]  anc[i, a]: a is i or an ancestor of i
    dep1: jax.Array  # int32[N]   depth + 1
    par: jax.Array  # bool[N, N]  par[i, a]: a is the parent of i
    clear: jax.Array  # bool[N, 4]  _HALT_CLEAR[kind]
    default: jax.Array  # int32[N, 4] _DEFAULT_MEM[kind]


def _topo(program: TickProgram) -> _Topo:
    n = program.size
    idx = jnp.arange(n)
    par = program.parent[:, None] == idx[None, :]  # parent -1 matches nothing
    # pointer doubling with row gathers (O(N^2 log N), no matmul): anc = ancestors within distance k and
    # up = the ancestor at distance exactly k (-1 none), for k = 1, 2, 4, ...
    anc = par | (idx[:, None] == idx[None, :])
    up = program.parent
    for _ in range(max(1, math.ceil(math.log2(max(n, 2))))):
        has = up >= 0
        upc = jnp.clip(up, 0)
        anc = anc | (has[:, None] & anc[upc])
        up = jnp.where(has, up[upc], -1)
    dep1 = jnp.sum(anc, axis=1).astype(jnp.int32)
    return _Topo(anc=anc, dep1=dep1, par=par, clear=jnp.asarray(_HALT_CLEAR)[program.kind],
                 default=jnp.asarray(_DEFAULT_MEM)[program.kind])


def _reset(program: TickProgram, tree: TreeState, roots: jax.Array, topo: _Topo | None = None) -> TreeState:
    """``resetChild`` on every node of the mask ``roots`` (bool[N]), as BT.CPP does it.

    A root that is RUNNING is halted: halted nodes get their halt-resettable memory reset, and each of
    their children is reset by the same rule. Every root and every child of a halted node ends IDLE.

    The halted set is every RUNNING node with a RUNNING root among its ancestors-or-self such that all
    nodes between are RUNNING: the deepest such root is deeper than the deepest non-RUNNING
    ancestor-or-self (masked maxima over the ancestor matrix of ``_topo``).
    """
    topo = _topo(program) if topo is None else topo
    good = tree.status == RUNNING
    r = roots & good
    rd = jnp.max(jnp.where(topo.anc & r[None, :], topo.dep1[None, :], 0), axis=1)
    bd = jnp.max(jnp.where(topo.anc & ~good[None, :], topo.dep1[None, :], 0), axis=1)
    halted = good & (rd > bd)
    parent_halted = jnp.any(topo.par & halted[None, :], axis=1)
    to_idle = roots | halted | parent_halted
    clear = topo.clear & halted[:, None]
    mem = jnp.where(clear, topo.default, tree.mem)
    return tree.replace(status=jnp.where(to_idle, IDLE, tree.status), mem=mem,
                        completed=jnp.where(parent_halted, 0, tree.completed))


def _expire_timers(program: TickProgram, tree: TreeState, topo: _Topo | None = None) -> TreeState:
    """Fire every timer whose deadline has come (they run "between ticks" in BT.CPP)."""
    tree, roots = _expire_marks(program, tree)
    return _reset(program, tree, roots, topo)


def _expire_marks(program: TickProgram, tree: TreeState):
    """``_expire_timers`` without its final ``_reset``: returns ``(tree, roots to reset)``."""
    kind = program.kind
    dl = tree.mem[:, 1]
    is_timer = jnp.asarray(_KIND_FLAGS)[kind, 2]
    expired = is_timer & (dl >= 0) & (dl <= tree.clock)
    child_running = jnp.concatenate([tree.status[1:], jnp.zeros(1, jnp.int32)]) == RUNNING
    fire_halt = expired & (kind == Kind.TIMEOUT) & child_running
    col2 = tree.mem[:, 2]
    col2 = jnp.where(fire_halt, 1, col2)
    col2 = jnp.where(expired & (kind == Kind.DELAY), 1, col2)
    col2 = jnp.where(expired & (kind == Kind.SLEEP), 0, col2)
    mem = jnp.stack([tree.mem[:, 0], jnp.where(expired, -1, dl), col2, tree.mem[:, 3]], axis=1)
    tree = tree.replace(mem=mem, wake=tree.wake | jnp.any(expired))
    roots = jnp.concatenate([jnp.zeros(1, bool), fire_halt[:-1]])  # a decorator's child is n + 1
    return tree, roots


# ------------------------------------------------------------------------------------------------
# node handlers: scalars in, a Decision out


class Ctx(NamedTuple):
    """What a handler sees of the current event (all scalars except ``m``)."""

    kind: jax.Array  # nodes.Kind of the node
    enter: jax.Array  # bool: entering the node (else resuming it with a child's result)
    ret: jax.Array  # child's result (resume)
    rpos: jax.Array  # position of the child that returned
    rentry: jax.Array  # that child's stored status before its tick
    own: jax.Array  # this node's stored status before this event
    m: jax.Array  # int32[4] this node's memory
    nch: jax.Array
    p0: jax.Array
    p1: jax.Array
    ticks: jax.Array  # K(p0) for time-based nodes
    clock: jax.Array
    leaf: jax.Array  # leaf function result (user leaves, enter)
    next_open: jax.Array  # first child position > cursor not in the completed list (nch if none)
    n_completed: jax.Array  # number of children in the completed list


class Decision(NamedTuple):
    act: jax.Array  # _TICK a child or _RETURN a status
    tpos: jax.Array  # position of the child to tick
    rstat: jax.Array  # status to return
    set_running: jax.Array  # bool: setStatus(RUNNING) at tick start
    m: jax.Array  # int32[4] new memory of this node
    lo: jax.Array  # reset children with lo <= position < hi, position != exc (before ticking/returning)
    hi: jax.Array
    exc: jax.Array
    wake: jax.Array  # bool: emitWakeUpSignal
    err: jax.Array  # ERR_* (0 none)
    mark: jax.Array  # bool: put the returning child into the completed list
    clear: jax.Array  # bool: clear this node's completed list


_BOOL_FIELDS = ("set_running", "wake", "mark", "clear")


def _d(c: Ctx, **kw) -> Decision:
    base = dict(act=_RETURN, tpos=0, rstat=RUNNING, set_running=False, m=c.m, lo=0, hi=0, exc=-1,
                wake=False, err=ERR_NONE, mark=False, clear=False)
    base.update(kw)
    return Decision(**{k: jnp.asarray(v, bool if k in _BOOL_FIELDS else jnp.int32) for k, v in base.items()})


def _sel(cond, a: Decision, b: Decision) -> Decision:
    return jax.tree_util.tree_map(lambda x, y: jnp.where(cond, x, y), a, b)


def _pick(cases, default: Decision) -> Decision:
    """The decision of the first true condition, else ``default``."""
    out = default
    for cond, dec in reversed(cases):
        out = _sel(cond, dec, out)
    return out


def _setm(m, **cols):
    """``m`` with columns replaced, e.g. ``_setm(m, c0=0, c2=x)`` (built with stack, not scatter)."""
    vals = [m[i] for i in range(_MEM)]
    for k, v in cols.items():
        vals[int(k[1:])] = jnp.asarray(v, jnp.int32)
    return jnp.stack(vals)


def _is(kind, *kinds):
    out = kind == int(kinds[0])
    for k in kinds[1:]:
        out = out | (kind == int(k))
    return out


def _leaf(c: Ctx) -> Decision:
    """Leaves: SyncAction, Condition, StatefulAction (user leaves), AlwaysSuccess/Failure, Sleep, padding."""
    k, own, leaf = c.kind, c.own, c.leaf
    stored = (own == SUCCESS) | (own == FAILURE)
    user = _is(k, Kind.ACTION, Kind.CONDITION) | (_is(k, Kind.STATEFUL_ACTION) & ~stored)
    known = _is(k, Kind.ACTION, Kind.CONDITION, Kind.STATEFUL_ACTION, Kind.ALWAYS_SUCCESS, Kind.ALWAYS_FAILURE,
                Kind.SLEEP)
    err = jnp.where(~known, ERR_PADDING,
                    jnp.where((k == Kind.ACTION) & (leaf == RUNNING), ERR_SYNC_RUNNING,
                              jnp.where(user & (leaf == IDLE), ERR_LEAF_IDLE, ERR_NONE)))
    sleep_start = (own == IDLE) & (c.p0 > 0)
    sleep = jnp.where(own == IDLE, jnp.where(c.p0 > 0, RUNNING, SUCCESS),
                      jnp.where(own == RUNNING, jnp.where(c.m[2] == 1, RUNNING, SUCCESS), own))
    rstat = jnp.where(user, leaf, jnp.where(k == Kind.STATEFUL_ACTION, own,
                      jnp.where(k == Kind.ALWAYS_SUCCESS, SUCCESS,
                                jnp.where(k == Kind.ALWAYS_FAILURE, FAILURE, sleep))))
    m = jnp.where((k == Kind.SLEEP) & sleep_start, _setm(c.m, c1=c.clock + c.ticks, c2=1), c.m)
    return _d(c, rstat=rstat, m=m, err=err)


def _seq_like(c: Ctx) -> Decision:
    """Sequence / SequenceWithMemory / AsyncSequence and Fallback / AsyncFallback (mirror images)."""
    fallback = _is(c.kind, Kind.FALLBACK, Kind.ASYNC_FALLBACK)
    win = jnp.where(fallback, SUCCESS, FAILURE)  # ends the node at once
    cont = jnp.where(fallback, FAILURE, SUCCESS)  # moves to the next child
    yields = _is(c.kind, Kind.SEQUENCE_WITH_MEMORY, Kind.ASYNC_SEQUENCE, Kind.ASYNC_FALLBACK)
    memory = c.kind == Kind.SEQUENCE_WITH_MEMORY
    idx, skipped = c.m[0], c.m[1]
    active = (c.own != IDLE) & (c.own != SKIPPED)
    enter = _d(c, act=_TICK, tpos=idx, set_running=True, m=_setm(c.m, c1=jnp.where(active, skipped, 0)))
    r = c.ret
    nxt = idx + 1
    s_new = skipped + (r == SKIPPED)
    m_adv = _setm(c.m, c0=nxt, c1=s_new)
    do_yield = (r == cont) & yields & (c.rentry == IDLE) & (nxt < c.nch)
    end = _d(c, rstat=jnp.where(s_new == c.nch, SKIPPED, cont), m=_setm(c.m, c0=0, c1=0), hi=c.nch)
    advance = _pick([(do_yield, _d(c, wake=True, m=m_adv)),
                     (nxt < c.nch, _d(c, act=_TICK, tpos=nxt, m=m_adv))], end)
    # SequenceWithMemory: halt children idx..N-1 only and keep idx; others reset all, idx = 0
    on_win = _d(c, rstat=win, lo=jnp.where(memory, idx, 0), hi=c.nch, m=jnp.where(memory, c.m, _setm(c.m, c0=0)))
    res = _pick([(r == RUNNING, _d(c)), (r == win, on_win), ((r == cont) | (r == SKIPPED), advance)],
                _d(c, err=ERR_CHILD_IDLE))
    return _sel(c.enter, enter, res)


def _reactive(c: Ctx) -> Decision:
    """ReactiveSequence / ReactiveFallback: restart at child 0 every tick, halt the others on RUNNING."""
    fallback = c.kind == Kind.REACTIVE_FALLBACK
    win = jnp.where(fallback, SUCCESS, FAILURE)
    cont = jnp.where(fallback, FAILURE, SUCCESS)
    enter = _d(c, act=_TICK, tpos=0, set_running=True, m=_setm(c.m, c1=1))
    r, i = c.ret, c.rpos
    allsk = c.m[1] & (r == SKIPPED).astype(jnp.int32)
    m = _setm(c.m, c1=allsk)
    skip = r == SKIPPED
    nxt = _d(c, act=_TICK, tpos=i + 1, m=m, lo=jnp.where(skip, i, 0), hi=jnp.where(skip, i + 1, 0))
    end = _d(c, rstat=jnp.where(allsk == 1, SKIPPED, cont), hi=c.nch, m=m)
    res = _pick([(r == RUNNING, _d(c, hi=c.nch, exc=i, m=m)), (r == win, _d(c, rstat=win, hi=c.nch, m=m)),
                 (((r == cont) | skip) & (i + 1 < c.nch), nxt), ((r == cont) | skip, end)],
                _d(c, err=ERR_CHILD_IDLE))
    return _sel(c.enter, enter, res)


def _threshold(n, t):
    return jnp.where(t < 0, jnp.maximum(n + t + 1, 0), t)


def _parallel(c: Ctx) -> Decision:
    n = c.nch
    sthr, fthr = _threshold(n, c.p0), _threshold(n, c.p1)
    bad = (n < sthr) | (n < fthr)
    m0 = _setm(c.m, c3=0)
    enter = _pick([(bad, _d(c, err=ERR_PARALLEL_THRESHOLD)),
                   (c.next_open < n, _d(c, act=_TICK, tpos=c.next_open, set_running=True, m=m0))],
                  _d(c, set_running=True, m=m0))
    r = c.ret
    succ = c.m[0] + (r == SUCCESS)
    fail = c.m[1] + (r == FAILURE)
    skipped = c.m[3] + (r == SKIPPED)
    mark = (r == SUCCESS) | (r == FAILURE)
    m = _setm(c.m, c0=succ, c1=fail, c3=skipped)
    ok_s = (succ >= sthr) | ((c.p0 < 0) & (succ + skipped >= sthr))
    ok_f = ((n - fail) < sthr) | (fail == fthr)
    res = _pick([(r == IDLE, _d(c, err=ERR_CHILD_IDLE)),
                 (ok_s | ok_f, _d(c, rstat=jnp.where(ok_s, SUCCESS, FAILURE), m=_setm(c.m, c0=0, c1=0, c3=skipped),
                                  hi=n, mark=mark, clear=True)),
                 (c.next_open < n, _d(c, act=_TICK, tpos=c.next_open, m=m, mark=mark))],
                _d(c, rstat=jnp.where(skipped == n, SKIPPED, RUNNING), m=m, mark=mark))
    return _sel(c.enter, enter, res)


def _parallel_all(c: Ctx) -> Decision:
    n = c.nch
    fthr = _threshold(n, c.p0)
    r = jnp.where(c.enter, RUNNING, c.ret)
    fail = c.m[1] + (r == FAILURE)
    skipped = jnp.where(c.enter, 0, c.m[3] + (r == SKIPPED))
    mark = (r == SUCCESS) | (r == FAILURE)
    ncomp = c.n_completed + mark
    m = _setm(c.m, c1=fail, c3=skipped)
    finish = (skipped != n) & (ncomp + skipped >= n)
    res = _pick([(c.enter & (n < fthr), _d(c, err=ERR_PARALLEL_THRESHOLD)),
                 (~c.enter & (c.ret == IDLE), _d(c, err=ERR_CHILD_IDLE)),
                 (c.next_open < n, _d(c, act=_TICK, tpos=c.next_open, m=m, mark=mark, set_running=c.enter)),
                 (finish, _d(c, rstat=jnp.where(fail >= fthr, FAILURE, SUCCESS), m=_setm(m, c1=0), hi=n, mark=mark,
                             clear=True, set_running=c.enter))],
                _d(c, rstat=jnp.where(skipped == n, SKIPPED, RUNNING), m=m, mark=mark, set_running=c.enter))
    return res


def _conditional(c: Ctx) -> Decision:
    """IfThenElse (remembers the branch) / WhileDoElse (re-checks the condition every tick)."""
    ite = c.kind == Kind.IF_THEN_ELSE
    n, branch, r = c.nch, c.m[0], c.ret
    enter = _pick([((n != 2) & (n != 3), _d(c, err=ERR_CHILD_COUNT))],
                  _d(c, act=_TICK, tpos=jnp.where(ite, branch, 0), set_running=True))
    # WhileDoElse halts the other branch before ticking one
    on_cond = _pick([(r == RUNNING, _d(c)),
                     (r == SUCCESS, _d(c, act=_TICK, tpos=1, m=jnp.where(ite, _setm(c.m, c0=1), c.m),
                                       lo=jnp.where(ite, 0, 2), hi=jnp.where(ite, 0, 3))),
                     ((r == FAILURE) & (n == 3), _d(c, act=_TICK, tpos=2, m=jnp.where(ite, _setm(c.m, c0=2), c.m),
                                                   lo=jnp.where(ite, 0, 1), hi=jnp.where(ite, 0, 2))),
                     (r == FAILURE, _d(c, rstat=FAILURE, hi=jnp.where(ite, 0, n))),  # IfThenElse: no reset
                     (r == SKIPPED, _d(c, err=ERR_SKIPPED_CONDITION))], _d(c, err=ERR_CHILD_IDLE))
    on_branch = _pick([(r == RUNNING, _d(c)), (r == IDLE, _d(c, err=ERR_CHILD_IDLE))],
                      _d(c, rstat=r, hi=n, m=jnp.where(ite, _setm(c.m, c0=0), c.m)))
    return _sel(c.enter, enter, _sel(c.rpos == 0, on_cond, on_branch))


# Inverter / ForceSuccess / ForceFailure / KeepRunningUntilFailure: result on child S, F, K
_SIMPLE = np.zeros((_NKIND, 3), np.int32)
_SIMPLE[Kind.INVERTER] = (FAILURE, SUCCESS, SKIPPED)
_SIMPLE[Kind.FORCE_SUCCESS] = (SUCCESS, SUCCESS, SKIPPED)
_SIMPLE[Kind.FORCE_FAILURE] = (FAILURE, FAILURE, SKIPPED)
_SIMPLE[Kind.KEEP_RUNNING_UNTIL_FAILURE] = (RUNNING, FAILURE, RUNNING)


def _simple_decorator(c: Ctx) -> Decision:
    row = jnp.asarray(_SIMPLE)[c.kind]
    r = c.ret
    krunning = c.kind == Kind.KEEP_RUNNING_UNTIL_FAILURE  # returns status() (RUNNING) on K and IDLE
    res = _pick([(r == RUNNING, _d(c)),
                 (r == SUCCESS, _d(c, rstat=row[0], hi=1)),
                 (r == FAILURE, _d(c, rstat=row[1], hi=1)),
                 (r == SKIPPED, _d(c, rstat=row[2])),
                 (krunning, _d(c))], _d(c, err=ERR_CHILD_IDLE))
    return _sel(c.enter, _d(c, act=_TICK, tpos=0, set_running=True), res)


def _loop_decorator(c: Ctx) -> Decision:
    """RetryUntilSuccessful (loops on F) / Repeat (loops on S); -1 = forever; yields after a fresh child."""
    retry = c.kind == Kind.RETRY
    loop_on = jnp.where(retry, FAILURE, SUCCESS)
    stop_on = jnp.where(retry, SUCCESS, FAILURE)
    exhausted = loop_on  # F for Retry, S for Repeat
    count, limit, r = c.m[0], c.p0, c.ret
    do_loop = (count < limit) | (limit == -1)
    enter = _pick([(do_loop, _d(c, act=_TICK, tpos=0, set_running=True))],
                  _d(c, rstat=exhausted, set_running=True, m=_setm(c.m, c0=0)))
    count2 = count + 1
    again = (count2 < limit) | (limit == -1)
    m2 = _setm(c.m, c0=count2)
    res = _pick([(r == RUNNING, _d(c)),
                 (r == stop_on, _d(c, rstat=stop_on, m=_setm(c.m, c0=0), hi=1)),
                 ((r == loop_on) & (c.rentry == IDLE) & again, _d(c, wake=True, m=m2, hi=1)),
                 ((r == loop_on) & again, _d(c, act=_TICK, tpos=0, m=m2, hi=1)),
                 (r == loop_on, _d(c, rstat=exhausted, m=_setm(c.m, c0=0), hi=1)),
                 (r == SKIPPED, _d(c, rstat=SKIPPED, hi=1))], _d(c, err=ERR_CHILD_IDLE))
    return _sel(c.enter, enter, res)


def _once_and_timers(c: Ctx) -> Decision:
    """RunOnce, Timeout and Delay: pass the child's result through, with per-node start logic."""
    k = c.kind
    run_once, timeout = k == Kind.RUN_ONCE, k == Kind.TIMEOUT
    # enter
    start = c.m[0] == 0
    t_mem = _setm(c.m, c0=1, c1=jnp.where(timeout, jnp.where(c.p0 > 0, c.clock + c.ticks, -1),
                                           c.clock + jnp.maximum(c.ticks, 1)), c2=0)
    m = jnp.where(start & ~run_once, t_mem, c.m)
    once_done = run_once & (c.m[0] == 1)
    timed_out = timeout & (m[2] == 1)
    waiting = (k == Kind.DELAY) & (m[2] == 0)
    set_running = jnp.where(run_once, ~once_done, start)
    enter = _pick([(once_done, _d(c, rstat=jnp.where(c.p0 == 1, SKIPPED, c.m[1]))),
                   (timed_out, _d(c, rstat=FAILURE, set_running=set_running, m=_setm(m, c0=0))),
                   (waiting, _d(c, set_running=set_running, m=m))],
                  _d(c, act=_TICK, tpos=0, set_running=set_running, m=m))
    # resume
    r = c.ret
    completed = (r == SUCCESS) | (r == FAILURE)
    done_mem = jnp.where(run_once, _setm(c.m, c0=1, c1=r), jnp.where(timeout, _setm(c.m, c0=0, c1=-1),
                                                                      _setm(c.m, c0=0)))
    res = _pick([(completed, _d(c, rstat=r, m=done_mem, hi=1)),
                 (r == IDLE, _d(c, err=ERR_CHILD_IDLE))], _d(c, rstat=r))
    return _sel(c.enter, enter, res)


_GROUPS = (
    (_leaf, (Kind.NONE, Kind.ACTION, Kind.CONDITION, Kind.STATEFUL_ACTION, Kind.ALWAYS_SUCCESS,
             Kind.ALWAYS_FAILURE, Kind.SLEEP)),
    (_seq_like, (Kind.SEQUENCE, Kind.SEQUENCE_WITH_MEMORY, Kind.ASYNC_SEQUENCE, Kind.FALLBACK,
                 Kind.ASYNC_FALLBACK)),
    (_reactive, (Kind.REACTIVE_SEQUENCE, Kind.REACTIVE_FALLBACK)),
    (_parallel, (Kind.PARALLEL,)),
    (_parallel_all, (Kind.PARALLEL_ALL,)),
    (_conditional, (Kind.IF_THEN_ELSE, Kind.WHILE_DO_ELSE)),
    (_simple_decorator, (Kind.INVERTER, Kind.FORCE_SUCCESS, Kind.FORCE_FAILURE, Kind.KEEP_RUNNING_UNTIL_FAILURE)),
    (_loop_decorator, (Kind.RETRY, Kind.REPEAT)),
    (_once_and_timers, (Kind.RUN_ONCE, Kind.TIMEOUT, Kind.DELAY)),
)
_BRANCHES = [h for h, _ in _GROUPS]
_BRANCH_OF_KIND = np.zeros(_NKIND, np.int32)  # unknown kinds -> the leaf group, which errors on NONE
for _i, (_h, _ks) in enumerate(_GROUPS):
    for _k in _ks:
        _BRANCH_OF_KIND[_k] = _i


# ------------------------------------------------------------------------------------------------
# the event loop


class _Loop(NamedTuple):
    tree: TreeState
    leaf_state: Any
    cur: jax.Array  # int32: node of this event
    enter: jax.Array  # bool
    ret: jax.Array  # int32: result being returned to ``cur``
    ret_from: jax.Array  # int32: the child that returned it
    done: jax.Array  # bool: the root returned
    root: jax.Array  # int32: the root's result
    events: jax.Array  # int32
    ticked: jax.Array  # int32[L] leaf node indices called, in order
    n_ticked: jax.Array  # int32 (may exceed L: overflow)


def _calls(program: TickProgram, cur, enter, status):
    """bool[]: whether the event at node ``cur`` (``status``: the stored statuses) calls the leaf function:
    entering a user leaf that is not a StatefulAction with a stored SUCCESS/FAILURE."""
    kind = program.kind[cur]
    own = status[cur]
    stored_done = (own == SUCCESS) | (own == FAILURE)
    return jnp.asarray(_KIND_FLAGS)[kind, 0] & enter & ~((kind == Kind.STATEFUL_ACTION) & stored_done)


def _leaf_call(program: TickProgram, leaf_fn, key, s: _Loop, call):
    """The leaf function on the event ``s``: ``(leaf_state, status)``, the state kept where ``~call``."""
    cur = s.cur
    new_leaf_state, leaf_status = leaf_fn(s.leaf_state, cur, program.leaf_id[cur], program.args[cur],
                                          jax.random.fold_in(key, s.events))
    leaf_state = jax.tree_util.tree_map(lambda a, b: jnp.where(call, a, b), new_leaf_state, s.leaf_state)
    return leaf_state, jnp.asarray(leaf_status, jnp.int32)


def _event_core(program: TickProgram, tick_ms: int, s: _Loop, leaf_status, topo: _Topo | None = None,
                extra_roots=None):
    """One event given the leaf function's result ``leaf_status`` (only read when the event calls the leaf,
    see ``_calls``): returns ``(loop, call)``; ``loop.leaf_state`` and ``loop.ticked`` are ``s``'s.

    ``extra_roots`` (bool[N]) are reset together with the node's own child resets. ``run`` passes the
    timer-expiry resets of a tick start there: the first event of a tick enters the root, which reads
    nothing those resets touch (they never reach node 0 or its children's completed flags), and the
    halted set of one reset over the union equals that of the two resets in sequence (a reset only
    turns nodes IDLE, and every RUNNING node it turns IDLE is in its own halted set)."""
    tree, cur = s.tree, s.cur
    n = program.size
    kind = program.kind[cur]
    own = tree.status[cur]
    is_child = program.parent == cur
    pos = program.position
    nch = program.n_children[cur]
    rpos = pos[s.ret_from]
    cursor = jnp.where(s.enter, -1, rpos)
    open_ = is_child & (pos > cursor) & (tree.completed == 0)
    next_open = jnp.min(jnp.where(open_, pos, nch))
    n_completed = jnp.sum(is_child & (tree.completed == 1))

    flags = jnp.asarray(_KIND_FLAGS)[kind]
    call = _calls(program, cur, s.enter, tree.status)

    ctx = Ctx(kind=kind, enter=s.enter, ret=s.ret, rpos=rpos, rentry=tree.entry[s.ret_from], own=own, m=tree.mem[cur],
              nch=nch, p0=program.param[cur, 0], p1=program.param[cur, 1],
              ticks=ticks_for_msec(program.param[cur, 0], tick_ms), clock=tree.clock,
              leaf=jnp.asarray(leaf_status, jnp.int32), next_open=next_open, n_completed=n_completed)
    d = lax.switch(jnp.asarray(_BRANCH_OF_KIND)[kind], _BRANCHES, ctx)
    err = jnp.where(s.enter & (program.param_error[cur] != 0), ERR_MISSING_PARAM, d.err)

    # children resets requested by the node, then its own memory and status
    roots = is_child & (pos >= d.lo) & (pos < d.hi) & (pos != d.exc)
    if extra_roots is not None:
        roots = roots | extra_roots
    tree = _when(jnp.any(roots), lambda t: _reset(program, t, roots, topo), tree)  # most events reset nothing
    idx = jnp.arange(n)
    completed = jnp.where(d.mark & (idx == s.ret_from) & ~s.enter, 1, tree.completed)
    completed = jnp.where(d.clear & is_child, 0, completed)
    own_new = jnp.where(d.set_running, RUNNING, own)
    returning = d.act == _RETURN
    own_new = jnp.where(returning & (d.rstat != SKIPPED), d.rstat, own_new)
    is_cur = idx == cur
    status = jnp.where(is_cur, own_new, tree.status)
    # DecoratorNode::executeTick: a completed child is reset to IDLE after the decorator's tick
    post = returning & flags[1] & (idx == cur + 1) & ((status == SUCCESS) | (status == FAILURE))
    status = jnp.where(post, IDLE, status)
    is_target = is_child & (pos == d.tpos)
    child = jnp.argmax(is_target)
    entry = jnp.where(is_target & ~returning, status, tree.entry)
    mem = jnp.where(is_cur[:, None], d.m[None, :], tree.mem)
    tree = tree.replace(status=status, entry=entry, mem=mem, completed=completed,
                        wake=tree.wake | d.wake, error=jnp.where(tree.error == 0, err, tree.error))

    root_done = returning & (cur == 0)
    parent = program.parent[cur]
    return _Loop(tree=tree, leaf_state=s.leaf_state,
                 cur=jnp.where(returning, jnp.where(root_done, cur, parent), child),
                 enter=~returning, ret=d.rstat, ret_from=cur,
                 done=root_done | (err != 0), root=jnp.where(err != 0, ERROR, d.rstat), events=s.events + 1,
                 ticked=s.ticked, n_ticked=s.n_ticked + call.astype(jnp.int32)), call


def _max_wake(mode: str, max_wake: int) -> int:
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, not {mode!r}")
    return 0 if mode == "exactly_once" else int(max_wake)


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

    def step(c: _Flat, leaf_status) -> _Flat:
        """One event of ``c`` (``leaf_status``: the leaf function's result, read only if the event calls it)."""
        c, s, k_micro, extra, _ = prelude(c)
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

    def leaf(c: _Flat, leaf_state):
        """The leaf call of ``c``'s next event, if it has one: ``(leaf_state, status)`` (under ``vmap``, run
        only when some lane calls)."""
        _, s, k_micro, _, call = prelude(c)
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
            leaf_state, status = leaf(c, leaf_state)
            return step(c, status), leaf_state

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
