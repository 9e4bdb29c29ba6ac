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

:func:`wake_cap` is the bound the interpreters use: ``0`` stays ``0`` (``exactly_once``), otherwise
``max(max_wake, min(W, WAKE_CEIL))`` for a bounded program and ``max_wake`` for an unbounded one.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from bt_compile.nodes import Kind
from bt_compile.program import TickProgram

#: The most wake-ups one tick may take however large a finite loop is (beyond it: ``ERR_WAKE_LIMIT``): an episode
#: that exhausts it has made about as many leaf calls as one that exhausts the default 1000 ticks.
WAKE_CEIL = 1 << 10

_LOOPS = (Kind.RETRY, Kind.REPEAT)
_SEQ_YIELDS = (Kind.SEQUENCE_WITH_MEMORY, Kind.ASYNC_SEQUENCE, Kind.ASYNC_FALLBACK)
_RETICK = (Kind.REACTIVE_SEQUENCE, Kind.REACTIVE_FALLBACK, Kind.WHILE_DO_ELSE, Kind.KEEP_RUNNING_UNTIL_FAILURE)


def _any_kind(kind, kinds):
    out = jnp.zeros(kind.shape, bool)
    for k in kinds:
        out = out | (kind == int(k))
    return out


def wake_bound(program: TickProgram, anc: jax.Array) -> jax.Array:
    """int32[]: ``W`` of the module docstring, capped at ``WAKE_CEIL``, or -1 for an unbounded program.
    ``anc`` (bool[N, N], ``anc[i, a]``: a is i or an ancestor of i) is ``halt._topo(program).anc``."""
    kind = program.kind
    lim = program.param[:, 0]
    real = jnp.arange(kind.shape[-1]) < program.n_nodes
    loop = _any_kind(kind, _LOOPS) & real
    seq = _any_kind(kind, _SEQ_YIELDS) & real
    yields = jnp.where(loop, jnp.maximum(lim - 1, 0), jnp.where(seq, jnp.maximum(program.n_children - 1, 0), 0))
    strict = anc & ~jnp.eye(kind.shape[-1], dtype=bool)  # strict[i, a]: a is an ancestor of i
    mult = jnp.prod(jnp.where(strict & loop[None, :], jnp.maximum(lim, 0)[None, :], 1).astype(jnp.float32), axis=1)
    total = 1.0 + jnp.sum(yields.astype(jnp.float32) * mult)
    endless = jnp.any(loop & (lim < 0))
    reticked = jnp.any((yields > 0)[:, None] & strict & _any_kind(kind, _RETICK)[None, :])
    w = jnp.minimum(total, float(WAKE_CEIL)).astype(jnp.int32)
    return jnp.where(endless | reticked, -1, w)


def wake_cap(program: TickProgram, anc: jax.Array, max_wake) -> jax.Array:
    """int32[]: the wake-ups one tick may take: 0 for ``max_wake = 0`` (``exactly_once``), else
    ``max(max_wake, W)`` where the program is bounded and ``max_wake`` where it is not."""
    max_wake = jnp.asarray(max_wake, jnp.int32)
    w = wake_bound(program, anc)
    return jnp.where(max_wake > 0, jnp.maximum(max_wake, w), 0)
