"""The dynamic state of one world instance: a frozen pytree of fixed-capacity arrays.

O is the object capacity of the activity (its BDDL objects plus distractors, padded); every array is
indexed by object slot, and ``present`` masks the slots this instance uses. Static per-activity data
(names, categories, abilities) lives in ``mjx_world.task.TaskSpec``, never here.

The binary relations are stored as bit rows: ``rel[p, a]`` is a uint32[W] bitset over the second object
(W = ceil(O / 32) words; bit ``b % 32`` of word ``b // 32`` is "(pred a b)"). The hot loop reads and writes
them through :func:`row`, :func:`col`, :func:`test` and :func:`pack`; everything else may keep using the
unpacked view ``state.binary`` (bool[..., NB, O, O]) and ``state.replace(binary=...)``, which packs.
The unary predicates are bit rows too: ``flags[p]`` is a uint32[W] bitset over objects (:func:`flag` reads one
bit; ``state.unary`` (bool[..., NU, O]) and ``state.replace(unary=...)`` are the unpacked view).
"""
from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile.pytree import pytree_dataclass
from mjx_world import predicates

NO_OBJECT = -1
WORD = 32


def words(capacity: int) -> int:
    """W: uint32 words of one bit row over ``capacity`` objects."""
    return -(-int(capacity) // WORD)


def _xp(a):
    return np if isinstance(a, (np.ndarray, np.bool_, bool)) else jnp


def pack(mask):
    """bool[..., O] -> uint32[..., W]: the bit row of ``mask`` (NumPy in, NumPy out)."""
    xp = _xp(mask)
    mask = xp.asarray(mask, bool)
    o = mask.shape[-1]
    w = words(o)
    m = xp.pad(mask, [(0, 0)] * (mask.ndim - 1) + [(0, w * WORD - o)]).reshape(mask.shape[:-1] + (w, WORD))
    # the shifted bits OR-ed in halves (five elementwise steps), not summed by a reduction: under vmap a reduction
    # over 32 bits per lane made XLA's GPU emit the step's row-reduction fusion (several packs and the fields fused
    # with them) at a fraction of its bandwidth; the bits are disjoint, so the result is the sum's
    m = m.astype(xp.uint32) << xp.arange(WORD, dtype=xp.uint32)
    while m.shape[-1] > 1:
        h = m.shape[-1] // 2
        m = m[..., :h] | m[..., h:]
    return m[..., 0]


def unpack(bits, capacity: int):
    """uint32[..., W] -> bool[..., O]: the inverse of :func:`pack`."""
    xp = _xp(bits)
    b = (bits[..., :, None] >> xp.arange(WORD, dtype=xp.uint32)) & xp.uint32(1)
    return b.astype(bool).reshape(bits.shape[:-1] + (bits.shape[-1] * WORD,))[..., :capacity]


def bit(i, capacity: int):
    """uint32[W]: the row with only bit ``i`` set (no bit when ``i`` is outside [0, O))."""
    w = jnp.arange(words(capacity))
    one = jnp.left_shift(jnp.uint32(1), (jnp.asarray(i) % WORD).astype(jnp.uint32))
    return jnp.where((w == jnp.asarray(i) // WORD) & (i >= 0) & (i < capacity), one, jnp.uint32(0))


@pytree_dataclass
class WorldState:
    present: jax.Array   # bool[O]          slot holds an object in this instance
    rel: jax.Array       # uint32[NB, O, W] rel[p, a]: bit row over b of "(pred a b)", p in predicates.BINARY
    flags: jax.Array     # uint32[NU, W]    flags[p]: bit row over a of "(pred a)", p in predicates.UNARY
    room: jax.Array      # int32[O]         room index of each object (-1: none / not a room-bound object)
    pose: jax.Array      # float32[O, 3]    object positions (MJX body poses; kept consistent with relations)
    held: jax.Array      # int32[]          object in the agent's hand, NO_OBJECT if empty
    agent_near: jax.Array  # int32[]        object the agent last navigated to, NO_OBJECT at start
    agent_pos: jax.Array   # float32[3]     agent base position
    agent_room: jax.Array  # int32[]        room the agent is in
    clock: jax.Array     # uint8[O]         hook (cover): primitives the hot / frozen state still lasts away
                         #                  from a source (mjx_world.ambient; 0: none counted)

    @property
    def capacity(self) -> int:
        return self.present.shape[-1]

    @property
    def binary(self):
        """bool[..., NB, O, O]: the relations unpacked (``binary[p, a, b]``), for code outside the hot loop."""
        return unpack(self.rel, self.capacity)

    @property
    def unary(self):
        """bool[..., NU, O]: the unary predicates unpacked (``unary[p, a]``), for code outside the hot loop."""
        return unpack(self.flags, self.capacity)


def _replace(self, **changes):
    """``replace`` that also takes ``binary=`` (bool[..., NB, O, O]) and ``unary=`` (bool[..., NU, O]) and packs
    them into ``rel`` and ``flags``."""
    if "binary" in changes:
        changes["rel"] = pack(changes.pop("binary"))
    if "unary" in changes:
        changes["flags"] = pack(changes.pop("unary"))
    return dataclasses.replace(self, **changes)


WorldState.replace = _replace


def make_state(*, binary, unary, **fields) -> WorldState:
    """A :class:`WorldState` from the unpacked relations ``binary`` (bool[..., NB, O, O]) and unary predicates
    ``unary`` (bool[..., NU, O]) and the other fields (``clock`` defaults to zeros: no count)."""
    if "clock" not in fields:
        fields["clock"] = _xp(fields["present"]).zeros(fields["present"].shape, np.uint8)
    return WorldState(rel=pack(binary), flags=pack(unary), **fields)


def row(state: WorldState, slot, a):
    """bool[O]: ``binary[slot, clip(a)]`` (what ``a`` is related to by ``slot``), one row unpacked."""
    return unpack(state.rel[slot, jnp.clip(a, 0, state.capacity - 1)], state.capacity)


def col(state: WorldState, slot, b):
    """bool[O]: ``binary[slot, :, clip(b)]`` (what is related to ``b`` by ``slot``)."""
    bc = jnp.clip(b, 0, state.capacity - 1)
    return _bit_of(state.rel[slot, :, bc // WORD], bc)


def _index(i, n: int):
    """``i`` by array indexing's rules over ``n`` (a negative index counts from the end, one out of range is
    clamped)."""
    i = jnp.asarray(i)
    return jnp.clip(jnp.where(i < 0, i + n, i), 0, n - 1)


def _bit_of(w, b):
    """bool[...]: bit ``b`` (in [0, 32 W)) of its word ``w`` (``row[b // WORD]`` of a bit row)."""
    return ((w >> (b % WORD).astype(jnp.uint32)) & jnp.uint32(1)).astype(bool)


def test(state: WorldState, slot, a, b):
    """bool[...]: ``binary[slot, a, b]`` with array indexing's rules (a negative index counts from the end, one
    out of range is clamped); ``slot``, ``a``, ``b`` broadcast."""
    o = state.capacity
    bc = _index(b, o)
    return _bit_of(state.rel[slot, _index(a, o), bc // WORD], bc)


def flag(state: WorldState, slot, a):
    """bool[...]: ``unary[slot, a]`` with array indexing's rules (``slot`` and ``a``: a negative index counts
    from the end, one out of range is clamped); ``slot`` and ``a`` broadcast."""
    ac = _index(a, state.capacity)
    return _bit_of(state.flags[_index(slot, state.flags.shape[-2]), ac // WORD], ac)


def set_flag(flags, slot, a, value, on=True):
    """uint32[NU, W]: ``flags`` with bit ``(slot, a)`` set to ``value`` where ``on`` (bool[]; one elementwise
    pass, no scatter: ``slot`` outside [0, NU) or ``a`` outside [0, 32 W) writes nothing; callers pass ``a`` in
    [0, O))."""
    nu = flags.shape[-2]
    b = bit(a, flags.shape[-1] * WORD)                                        # uint32[W]
    rows = (jnp.arange(nu) == slot) & on                                      # bool[NU]
    return jnp.where(rows[:, None], jnp.where(value, flags | b, flags & ~b), flags)


def in_scene(state: WorldState, i):
    """bool[]: slot ``i`` (traced) holds an object that is in the scene now: in range, present, and not
    ``future`` (not made yet by a transition rule, or used up by one; ``mjx_world.transitions``)."""
    o = state.capacity
    ic = jnp.clip(i, 0, o - 1)
    return (i >= 0) & (i < o) & state.present[ic] & ~flag(state, predicates.UNARY_SLOT["future"], ic)


def empty_state(capacity: int) -> WorldState:
    """A state with no objects, no relations and an empty hand."""
    o = capacity
    return WorldState(
        present=jnp.zeros((o,), bool),
        rel=jnp.zeros((len(predicates.BINARY), o, words(o)), jnp.uint32),
        flags=jnp.zeros((len(predicates.UNARY), words(o)), jnp.uint32),
        room=jnp.full((o,), -1, jnp.int32),
        pose=jnp.zeros((o, 3), jnp.float32),
        held=jnp.asarray(NO_OBJECT, jnp.int32),
        agent_near=jnp.asarray(NO_OBJECT, jnp.int32),
        agent_pos=jnp.zeros((3,), jnp.float32),
        agent_room=jnp.asarray(-1, jnp.int32),
        clock=jnp.zeros((o,), jnp.uint8),
    )
