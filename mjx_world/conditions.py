"""Condition leaves over the world state: IS_OPEN, IS_HOLDING, IS_INSIDE, ... (leaf ids 100 + index).

A condition never changes the state. ``args[0]`` is the object, ``args[1]`` the second object of the relational
ones (IS_INSIDE, IS_ON_TOP, IS_NEXT_TO, IS_NEAR, IS_UNDER); an absent second object (-1) means "any object"
(IS_NEAR without one: the agent is near ``args[0]``). An unresolvable argument (-2) makes the condition FAILURE.
The order is ``bt_compile.library.CONDITIONS``.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile import status as S
from bt_compile.library import CONDITION_BASE, CONDITIONS
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.state import WorldState, flag, in_scene, row as state_row

CONDITION_ID = {c: CONDITION_BASE + i for i, c in enumerate(CONDITIONS)}


_valid = in_scene

# Every condition as data: what it reads (one unary bit, the hand, the agent's target, or one relation row)
# and the slot, so one computation serves all of them (no per-condition work selected under vmap).
K_UNARY, K_NOT_UNARY, K_HOLDING, K_HAND_EMPTY, K_NEAR, K_RELATION = range(6)
KIND_SLOT = {
    "IS_OPEN": (K_UNARY, UNARY_SLOT["open"]), "IS_CLOSED": (K_NOT_UNARY, UNARY_SLOT["open"]),
    "IS_TOGGLED_ON": (K_UNARY, UNARY_SLOT["toggled_on"]), "IS_HOLDING": (K_HOLDING, 0),
    "IS_HAND_EMPTY": (K_HAND_EMPTY, 0), "IS_NEAR": (K_NEAR, 0),
    "IS_INSIDE": (K_RELATION, BINARY_SLOT["inside"]), "IS_ON_TOP": (K_RELATION, BINARY_SLOT["ontop"]),
    "IS_NEXT_TO": (K_RELATION, BINARY_SLOT["nextto"]), "IS_UNDER": (K_RELATION, BINARY_SLOT["under"]),
}
#: int32[C + 1, 2]: (kind, slot) per condition id - CONDITION_BASE; the last row (unknown ids) is never true
_TABLE = np.array([KIND_SLOT[c] for c in CONDITIONS] + [(-1, 0)], np.int32)


def _holds(state: WorldState, kind, slot, a, b):
    """bool[]: the condition of ``kind`` (K_*) over ``slot`` holds for ``(a, b)`` (-1: no second object)."""
    o = state.capacity
    ac = jnp.clip(a, 0, o - 1)
    row = state_row(state, slot, a)                              # bool[O]: a relation row (K_RELATION)
    related = jnp.where(b == -1, jnp.any(row & state.present), row[jnp.clip(b, 0, o - 1)] & _valid(state, b))
    target = jnp.where(b == -1, a, b)                            # IS_NEAR without a second object: a itself
    u = flag(state, jnp.clip(slot, 0, state.flags.shape[0] - 1), ac)
    vals = jnp.stack([_valid(state, a) & u, _valid(state, a) & ~u, _valid(state, a) & (state.held == a),
                      state.held < 0, _valid(state, target) & (state.agent_near == target), _valid(state, a) & related])
    return jnp.where(kind >= 0, vals[jnp.clip(kind, 0, len(vals) - 1)], False)


def _args(args):
    args = jnp.asarray(args, jnp.int32)
    return args[0], args[1] if args.shape[0] > 1 else jnp.asarray(-1, jnp.int32)


def evaluate_condition(name: str, state: WorldState, args) -> jax.Array:
    """bool[]: whether condition ``name`` holds in ``state`` for ``args: int32[A]``."""
    kind, slot = KIND_SLOT[name]
    return _holds(state, jnp.int32(kind), jnp.int32(slot), *_args(args))


def condition_status(state: WorldState, condition_id, args) -> jax.Array:
    """int32[]: SUCCESS/FAILURE of the condition with leaf id ``condition_id`` (traced), unknown ids FAILURE."""
    idx = jnp.asarray(condition_id, jnp.int32) - CONDITION_BASE
    kind, slot = jnp.asarray(_TABLE)[jnp.where((idx >= 0) & (idx < len(CONDITIONS)), idx, len(CONDITIONS))]
    ok = _holds(state, kind, slot, *_args(args))
    return jnp.where(ok, S.SUCCESS, S.FAILURE).astype(jnp.int32)
