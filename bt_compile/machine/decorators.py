"""Node handlers of decorators: Inverter / ForceSuccess / ForceFailure / KeepRunningUntilFailure,
RetryUntilSuccessful / Repeat, RunOnce / Timeout / Delay (time-based nodes on the tick clock,
btcpp-semantics.md §6: ``K(m) = ceil(m / tick_ms)``)."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from bt_compile.machine.decision import _TICK, Ctx, Decision, _d, _pick, _sel, _setm
from bt_compile.machine.state import _NKIND, ERR_CHILD_IDLE
from bt_compile.nodes import Kind
from bt_compile.status import FAILURE, IDLE, RUNNING, SKIPPED, SUCCESS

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
