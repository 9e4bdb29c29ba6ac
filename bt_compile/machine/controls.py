"""Node handlers of leaves and control nodes (Sequence / Fallback families, Reactive*, Parallel*,
IfThenElse / WhileDoElse): a ``Ctx`` in, a ``Decision`` out (BT.CPP v4 semantics, btcpp-semantics.md)."""
from __future__ import annotations

import jax.numpy as jnp

from bt_compile.machine.decision import _TICK, Ctx, Decision, _d, _is, _pick, _sel, _setm
from bt_compile.machine.state import (ERR_CHILD_COUNT, ERR_CHILD_IDLE, ERR_LEAF_IDLE, ERR_NONE, ERR_PADDING,
                                      ERR_PARALLEL_THRESHOLD, ERR_SKIPPED_CONDITION, ERR_SYNC_RUNNING)
from bt_compile.nodes import Kind
from bt_compile.status import FAILURE, IDLE, RUNNING, SKIPPED, SUCCESS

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
