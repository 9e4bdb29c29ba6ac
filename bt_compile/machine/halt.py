"""Exact BT.CPP reset / halt (control_node.cpp / decorator_node.cpp) and timer expiry, vectorised.

Resetting a child halts it recursively only if it is RUNNING (its node-specific memory is reset and its own
children are reset the same way); a non-running child only gets its status set to IDLE. The recursive halt
is vectorised with pointer doubling over the parent array (``_reset``). Timers expire *between* outer
ticks (``_expire_timers``, btcpp-semantics.md §6), raising the wake flag and, for Timeout, halting a
running child.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
from jax import lax

from bt_compile.machine.state import _DEFAULT_MEM, _HALT_CLEAR, _KIND_FLAGS, TreeState
from bt_compile.nodes import Kind
from bt_compile.program import TickProgram
from bt_compile.status import IDLE, RUNNING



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
    ancestor-or-self (one masked maximum over the ancestor matrix of ``_topo``).
    """
    topo = _topo(program) if topo is None else topo
    good = tree.status == RUNNING
    r = roots & good
    # r and ~good are disjoint and depths along a root path distinct: the deepest marked ancestor-or-self
    # (2 * depth + 1 for a root, 2 * depth for a non-RUNNING node) is a root iff rd > bd
    mark = jnp.where(r, 2 * topo.dep1 + 1, jnp.where(good, 0, 2 * topo.dep1))
    deepest = jnp.max(jnp.where(topo.anc, mark[None, :], 0), axis=1)
    halted = good & (deepest % 2 == 1)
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
