"""How many wake-ups one outer tick of a program can need: the ``tick_once`` bound made exact for finite loops.

BT.CPP's ``tickOnce`` runs micro-ticks while the root is RUNNING and the wake flag is set. The flag is raised
by a node that yields after a fresh child: RetryUntilSuccessful / Repeat (at most ``limit - 1`` times per run
of the node) and SequenceWithMemory / AsyncSequence / AsyncFallback (at most ``children - 1`` times per run),
plus at most once at a tick's start (a timer expired, or a flag left from the tick before). Within one tick a
node runs afresh again only when a loop decorator above it ticks its child again (at most ``limit`` times per
run of that loop), so, for a program without unbounded parts,

    W = 1 + sum over yielding nodes y of  yields(y) * prod over loop decorators strictly above y of limit

bounds the wake-ups of every tick. Unbounded parts: a loop with ``limit = -1`` anywhere, and a yielding node
below a node that ticks a finished child again on every micro-tick (ReactiveSequence / ReactiveFallback /
WhileDoElse re-tick their earlier children, KeepRunningUntilFailure its child). There BT.CPP may loop
without end, and the caller's ``max_wake`` stays the bound (``ERR_WAKE_LIMIT``, classified as a tick limit).

:func:`wake_bound` computes ``W`` on the host when a program is compiled (``TickProgram.wake_bound``);
:func:`wake_cap` is the bound the interpreters use: ``0`` stays ``0`` (``exactly_once``), otherwise
``max(max_wake, min(W, WAKE_CEIL))`` for a bounded program and ``max_wake`` for an unbounded one.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile.nodes import Kind

#: The most wake-ups one tick may take however large a finite loop is (beyond it: ``ERR_WAKE_LIMIT``): an episode
#: that exhausts it has made about as many leaf calls as one that exhausts the default 1000 ticks.
WAKE_CEIL = 1 << 10

_LOOPS = (Kind.RETRY, Kind.REPEAT)
_SEQ_YIELDS = (Kind.SEQUENCE_WITH_MEMORY, Kind.ASYNC_SEQUENCE, Kind.ASYNC_FALLBACK)
_RETICK = (Kind.REACTIVE_SEQUENCE, Kind.REACTIVE_FALLBACK, Kind.WHILE_DO_ELSE, Kind.KEEP_RUNNING_UNTIL_FAILURE)


def wake_bound(kind, parent, param, n_children, n_nodes) -> int:
    """``W`` of the module docstring, capped at ``WAKE_CEIL``, or -1 for an unbounded program: computed on the host
    from one program's tables (numpy, pre-order: a parent precedes its children), once per program at compile time
    (``TickProgram.wake_bound``), so the interpreters read one scalar instead of an ancestor product per lane."""
    kind, parent = np.asarray(kind), np.asarray(parent)
    lim, nch, n = np.asarray(param)[:, 0], np.asarray(n_children), int(n_nodes)
    loops, seqs, reticks = (frozenset(int(k) for k in ks) for ks in (_LOOPS, _SEQ_YIELDS, _RETICK))
    total, endless, reticked = 1, False, False
    mult = [1] * n  # product of the loop limits strictly above each node (pre-order: the parent's is known)
    retick_above = [False] * n  # a re-ticking node strictly above
    for i in range(n):
        k, p = int(kind[i]), int(parent[i])
        if p >= 0:
            kp = int(kind[p])
            mult[i] = min(mult[p] * (max(int(lim[p]), 0) if kp in loops else 1), 1 << 40)
            retick_above[i] = retick_above[p] or kp in reticks
        if k in loops:
            yields = max(int(lim[i]) - 1, 0)
            endless = endless or int(lim[i]) < 0
        elif k in seqs:
            yields = max(int(nch[i]) - 1, 0)
        else:
            yields = 0
        total = min(total + yields * mult[i], 1 << 40)
        reticked = reticked or (yields > 0 and retick_above[i])
    return -1 if endless or reticked else int(min(total, WAKE_CEIL))


def wake_cap(program, max_wake) -> jax.Array:
    """int32[]: the wake-ups one tick may take: 0 for ``max_wake = 0`` (``exactly_once``), else
    ``max(max_wake, W)`` where the program is bounded (``W = program.wake_bound``) and ``max_wake`` where it is
    not (``W = -1``)."""
    max_wake = jnp.asarray(max_wake, jnp.int32)
    return jnp.where(max_wake > 0, jnp.maximum(max_wake, program.wake_bound), 0)
