"""One event of the event machine: *enter node n* or *resume node n with its child's result*.

The handler of the node's kind group is chosen by ``lax.switch``; then the array work of the event (child
resets, the node's status and memory, the completed list of a Parallel, the leaf call) is done once,
outside the switch. Since there is no recursion, the call stack is the parent chain, so returning a
status simply moves to ``parent[n]``.
"""
from __future__ import annotations

from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from bt_compile.machine.controls import _conditional, _leaf, _parallel, _parallel_all, _reactive, _seq_like
from bt_compile.machine.decision import _RETURN, Ctx, Decision
from bt_compile.machine.decorators import _loop_decorator, _once_and_timers, _simple_decorator
from bt_compile.machine.halt import _reset, _Topo, _when
from bt_compile.machine.state import _KIND_FLAGS, _NKIND, ERR_MISSING_PARAM, MODES, TreeState
from bt_compile.nodes import Kind
from bt_compile.program import TickProgram, ticks_for_msec
from bt_compile.status import ERROR, FAILURE, IDLE, RUNNING, SKIPPED, SUCCESS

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
    d = _unpack(_materialize(lambda x: _pack(lax.switch(jnp.asarray(_BRANCH_OF_KIND)[x.kind], _BRANCHES, x)), ctx,
                             s.events >= 0))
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


def _pack(d: Decision):
    """A ``Decision`` as 3 int32 words and its memory row (one fused computation per word instead of one per field):
    ``a`` = act | set_running << 1 | wake << 2 | mark << 3 | clear << 4 | rstat << 5 | err << 8, ``b`` = (tpos + 1) |
    (lo + 1) << 16, ``c`` = (hi + 1) | (exc + 1) << 16 (positions lie in [-1, N], N <= 256)."""
    b32 = lambda x: jnp.asarray(x, jnp.int32)
    a = (b32(d.act) | b32(d.set_running) << 1 | b32(d.wake) << 2 | b32(d.mark) << 3 | b32(d.clear) << 4
         | b32(d.rstat) << 5 | b32(d.err) << 8)
    return a, (d.tpos + 1) | (d.lo + 1) << 16, (d.hi + 1) | (d.exc + 1) << 16, d.m


def _unpack(w) -> Decision:
    a, b, c, m = w
    bit = lambda i: ((a >> i) & 1) == 1
    lo16 = lambda x: (x & 0xFFFF) - 1
    return Decision(act=a & 1, tpos=lo16(b), rstat=(a >> 5) & 7, set_running=bit(1), m=m, lo=lo16(b >> 16),
                    hi=lo16(c), exc=lo16(c >> 16), wake=bit(2), err=(a >> 8) & 0xFF, mark=bit(3), clear=bit(4))


def _materialize(fn, x, always):
    """``fn(x)`` computed once inside a while loop of one iteration (``always`` is true at run time but not known to
    the compiler, so the loop stays): its outputs are the loop's buffers, so XLA cannot fuse (and so repeat) the
    scalar computation of ``fn`` into every element of the [N] and [N, 4] updates that read it."""
    out = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), jax.eval_shape(fn, x))
    return lax.while_loop(lambda c: c[2], lambda c: (c[0], fn(c[0]), jnp.zeros((), bool)),
                          (x, out, jnp.asarray(always, bool)))[1]


def _max_wake(mode: str, max_wake: int) -> int:
    if mode not in MODES:
        raise ValueError(f"mode must be one of {MODES}, not {mode!r}")
    return 0 if mode == "exactly_once" else int(max_wake)
