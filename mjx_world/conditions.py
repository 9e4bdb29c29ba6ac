"""Condition leaves over the world state: IS_OPEN, IS_HOLDING, IS_INSIDE, ... (leaf ids 100 + index).

A condition never changes the state. ``args[0]`` is the object, ``args[1]`` the second object of the relational
ones (IS_INSIDE, IS_ON_TOP, IS_NEXT_TO, IS_NEAR, IS_UNDER); an absent second object (-1) means "any object"
(IS_NEAR without one: the agent is near ``args[0]``). An unresolvable argument (-2) makes the condition FAILURE.
The order is ``bt_compile.library.CONDITIONS``.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from bt_compile import status as S
from bt_compile.library import CONDITION_BASE, CONDITIONS
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.state import WorldState, in_scene, row as state_row

CONDITION_ID = {c: CONDITION_BASE + i for i, c in enumerate(CONDITIONS)}


_valid = in_scene


def _relation(state: WorldState, pred: str, a, b):
    row = state_row(state, BINARY_SLOT[pred], a)          # bool[O]
    specific = row[jnp.clip(b, 0, state.capacity - 1)] & _valid(state, b)
    return _valid(state, a) & jnp.where(b == -1, jnp.any(row & state.present), specific)


def evaluate_condition(name: str, state: WorldState, args) -> jax.Array:
    """bool[]: whether condition ``name`` holds in ``state`` for ``args: int32[A]``."""
    args = jnp.asarray(args, jnp.int32)
    a, b = args[0], args[1] if args.shape[0] > 1 else jnp.asarray(-1, jnp.int32)
    o = state.capacity
    ac = jnp.clip(a, 0, o - 1)
    if name == "IS_OPEN":
        return _valid(state, a) & state.unary[UNARY_SLOT["open"], ac]
    if name == "IS_CLOSED":
        return _valid(state, a) & ~state.unary[UNARY_SLOT["open"], ac]
    if name == "IS_TOGGLED_ON":
        return _valid(state, a) & state.unary[UNARY_SLOT["toggled_on"], ac]
    if name == "IS_HOLDING":
        return _valid(state, a) & (state.held == a)
    if name == "IS_HAND_EMPTY":
        return state.held < 0
    if name == "IS_NEAR":
        target = jnp.where(b == -1, a, b)
        return _valid(state, target) & (state.agent_near == target)
    rel = {"IS_INSIDE": "inside", "IS_ON_TOP": "ontop", "IS_NEXT_TO": "nextto", "IS_UNDER": "under"}[name]
    return _relation(state, rel, a, b)


def condition_status(state: WorldState, condition_id, args) -> jax.Array:
    """int32[]: SUCCESS/FAILURE of the condition with leaf id ``condition_id`` (traced), unknown ids FAILURE."""
    idx = jnp.asarray(condition_id, jnp.int32) - CONDITION_BASE
    vals = jnp.stack([evaluate_condition(c, state, args) for c in CONDITIONS])   # bool[C]
    ok = jnp.where((idx >= 0) & (idx < len(CONDITIONS)), vals[jnp.clip(idx, 0, len(CONDITIONS) - 1)], False)
    return jnp.where(ok, S.SUCCESS, S.FAILURE).astype(jnp.int32)
