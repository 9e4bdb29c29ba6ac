"""The dynamic state of one world instance: a frozen pytree of fixed-capacity arrays.

O is the object capacity of the activity (its BDDL objects plus distractors, padded); every array is
indexed by object slot, and ``present`` masks the slots this instance uses. Static per-activity data
(names, categories, abilities) lives in ``mjx_world.task.TaskSpec``, never here.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from bt_compile.pytree import pytree_dataclass
from mjx_world import predicates

NO_OBJECT = -1


@pytree_dataclass
class WorldState:
    present: jax.Array   # bool[O]          slot holds an object in this instance
    binary: jax.Array    # bool[NB, O, O]   binary[p, a, b]: "(pred a b)" holds, p in predicates.BINARY
    unary: jax.Array     # bool[NU, O]      unary[p, a], p in predicates.UNARY
    room: jax.Array      # int32[O]         room index of each object (-1: none / not a room-bound object)
    pose: jax.Array      # float32[O, 3]    object positions (MJX body poses; kept consistent with relations)
    held: jax.Array      # int32[]          object in the agent's hand, NO_OBJECT if empty
    agent_near: jax.Array  # int32[]        object the agent last navigated to, NO_OBJECT at start
    agent_pos: jax.Array   # float32[3]     agent base position
    agent_room: jax.Array  # int32[]        room the agent is in

    @property
    def capacity(self) -> int:
        return self.present.shape[-1]


def in_scene(state: WorldState, i):
    """bool[]: slot ``i`` (traced) holds an object that is in the scene now: in range, present, and not
    ``future`` (not made yet by a transition rule, or used up by one; ``mjx_world.transitions``)."""
    o = state.capacity
    ic = jnp.clip(i, 0, o - 1)
    return (i >= 0) & (i < o) & state.present[ic] & ~state.unary[predicates.UNARY_SLOT["future"], ic]


def empty_state(capacity: int) -> WorldState:
    """A state with no objects, no relations and an empty hand."""
    o = capacity
    return WorldState(
        present=jnp.zeros((o,), bool),
        binary=jnp.zeros((len(predicates.BINARY), o, o), bool),
        unary=jnp.zeros((len(predicates.UNARY), o), bool),
        room=jnp.full((o,), -1, jnp.int32),
        pose=jnp.zeros((o, 3), jnp.float32),
        held=jnp.asarray(NO_OBJECT, jnp.int32),
        agent_near=jnp.asarray(NO_OBJECT, jnp.int32),
        agent_pos=jnp.zeros((3,), jnp.float32),
        agent_room=jnp.asarray(-1, jnp.int32),
    )
