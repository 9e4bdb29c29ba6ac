"""What a node handler sees (``Ctx``: scalars of the current event) and decides (``Decision``).

Handlers only compute scalars (what to do next, the node's new memory, which children to reset); the array
work happens once per event in :mod:`bt_compile.machine.events`, so ``vmap`` over programs stays cheap.
"""
from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from bt_compile.machine.state import _MEM, ERR_NONE
from bt_compile.status import RUNNING

_TICK, _RETURN = 0, 1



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
