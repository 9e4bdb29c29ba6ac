"""The effects of the primitives (:data:`mjx_world.profiles.EFFECTS`) as one traced computation.

Every effect is one row of :data:`EFFECT_PARAMS` (optional navigation first, then one operation: grasp,
release, place, a unary change, a particle operation, flip), so one computation serves all primitives:
:func:`_effect_parts` gives the state with every small field updated and the :class:`mjx_world.relations._Edit`
of the relations. Effects keep the relations consistent (placing A clears A's previous support relations,
GRASP clears them too; a placement on top also makes the contact relations OmniGibson reports) and keep poses
roughly consistent with them (a placed object takes a pose relative to its support) so the MJX scene can be
rendered. :func:`particle_sets`: the particle systems a particle operation acts on (also read by the checks).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjx_world import particles as P
from mjx_world import profiles
from mjx_world import quantity as QU   # hook (cover): what a POUR takes out of its source
from mjx_world.relations import (_ATTACHED, _CONTAINS, _COVERED, _DRAPED, _FILLED, _FOLDED, _INSIDE, _INSOURCE,
                                 _MIRROR, _NB, _NEXTTO, _NSUP, _ONTOP, _OPEN, _OVERLAID, _SATURATED, _SLICED,
                                 _TOGGLED, _TOUCHING, _UNDER, _UNFOLDED, _apply_edit, _at_index, _contents, _edit,
                                 _if, _onehot, _select, _select_small, _slot_mask, _slot_row, _support_clear,
                                 _take, _valid)
from mjx_world.state import NO_OBJECT, WorldState, bit, pack, row as rel_row
from mjx_world.statics import WorldStatics

APPROACH_M = 1.0      # NAVIGATE_TO stops this far short of the object (the bridge's default approach distance)
HAND_OFFSET = np.array([0.0, 0.0, 1.0], np.float32)   # held object relative to the agent base
ONTOP_DZ, NEXTTO_DX, UNDER_DZ = 0.5, 0.6, -0.3        # placement offsets relative to the support's pose


def floor_of_room(state: WorldState, st: WorldStatics, room):
    """int32[]: the first present floor in ``room``, else the first present floor, else NO_OBJECT."""
    floors = jnp.asarray(st.floor) & state.present
    in_room = floors & (state.room == room)
    first = lambda m: jnp.where(jnp.any(m), jnp.argmax(m), NO_OBJECT).astype(jnp.int32)
    return jnp.where(jnp.any(in_room), first(in_room), first(floors)).astype(jnp.int32)


def _move(state: WorldState, a, new_pos, carry_mask):
    """Move ``a`` to ``new_pos``; objects in ``carry_mask`` move by the same offset."""
    o = state.capacity
    delta = new_pos - state.pose[jnp.clip(a, 0, o - 1)]
    moved = state.pose + jnp.where(carry_mask[:, None], delta[None, :], 0.0)
    return jnp.where(_onehot(a, o)[:, None], new_pos[None, :], moved)


def _hand_pos(state: WorldState):
    return state.agent_pos + jnp.asarray(HAND_OFFSET)

# Every effect of profiles.EFFECTS is one row of these parameters, so one traced computation serves all
# primitives: optional navigation first, then one operation.
OP_NONE, OP_GRASP, OP_RELEASE, OP_PLACE, OP_UNARY, OP_WIPE, OP_SOAK_UNDER, OP_SOAK_INSIDE, OP_POUR, OP_FLIP = range(10)
REL_ONTOP, REL_INSIDE, REL_NEXTTO, REL_UNDER, REL_ATTACHED = range(5)

#: effect -> (navigate first, navigation sets agent_near, op, relation, carry contents, unary slot, value)
EFFECT_PARAMS: dict[str, tuple[int, int, int, int, int, int, int]] = {
    "none": (0, 0, OP_NONE, 0, 0, 0, 0),
    "navigate": (1, 1, OP_NONE, 0, 0, 0, 0),
    "grasp": (1, 0, OP_GRASP, 0, 0, 0, 0),
    "grasp_carry": (1, 1, OP_GRASP, 0, 1, 0, 0),
    "release": (0, 0, OP_RELEASE, 0, 0, 0, 0),
    "release_if_held": (0, 0, OP_RELEASE, 0, 0, 0, 0),
    "place_ontop": (0, 0, OP_PLACE, REL_ONTOP, 0, 0, 0),
    "place_ontop_nav": (1, 1, OP_PLACE, REL_ONTOP, 1, 0, 0),
    "place_inside": (0, 0, OP_PLACE, REL_INSIDE, 0, 0, 0),
    "place_inside_nav": (1, 1, OP_PLACE, REL_INSIDE, 1, 0, 0),
    "place_nextto": (0, 0, OP_PLACE, REL_NEXTTO, 0, 0, 0),
    "place_nextto_nav": (1, 1, OP_PLACE, REL_NEXTTO, 1, 0, 0),
    "place_under_nav": (1, 1, OP_PLACE, REL_UNDER, 1, 0, 0),
    "place_near_heat": (0, 0, OP_PLACE, REL_ONTOP, 0, 0, 0),
    "open": (0, 0, OP_UNARY, 0, 0, _OPEN, 1),
    "close": (0, 0, OP_UNARY, 0, 0, _OPEN, 0),
    "toggle_on": (0, 0, OP_UNARY, 0, 0, _TOGGLED, 1),
    "toggle_off": (0, 0, OP_UNARY, 0, 0, _TOGGLED, 0),
    "cut": (0, 0, OP_UNARY, 0, 0, _SLICED, 1),
    "wipe": (0, 0, OP_WIPE, 0, 0, 0, 0),
    "soak_under": (0, 0, OP_SOAK_UNDER, 0, 0, 0, 0),
    "soak_inside": (0, 0, OP_SOAK_INSIDE, 0, 0, 0, 0),
    "pour": (0, 0, OP_POUR, 0, 0, 0, 0),
    "fold": (0, 0, OP_UNARY, 0, 0, _FOLDED, 1),
    "unfold": (0, 0, OP_UNARY, 0, 0, _UNFOLDED, 1),
    "attach_nav": (1, 1, OP_PLACE, REL_ATTACHED, 1, 0, 0),
    "flip": (0, 0, OP_FLIP, 0, 0, 0, 0),
}
assert set(EFFECT_PARAMS) == set(profiles.EFFECTS)


def _navigate(state: WorldState, t, set_near):
    """Agent teleports APPROACH_M short of ``t`` on the line from its position; the held object (and its
    contents) follow the hand. ``set_near`` (traced bool): record ``t`` as the agent's navigation target.
    The relations are unchanged."""
    o = state.capacity
    tc = jnp.clip(t, 0, o - 1)
    d = (state.pose[tc] - state.agent_pos) * jnp.array([1.0, 1.0, 0.0])
    dist = jnp.linalg.norm(d)
    step = jnp.where(dist > APPROACH_M, (dist - APPROACH_M) / jnp.maximum(dist, 1e-6), 0.0)
    s = state.replace(agent_pos=state.agent_pos + d * step, agent_room=state.room[tc],
                      agent_near=jnp.where(set_near, t, state.agent_near).astype(jnp.int32))
    h = state.held
    carry = _contents(s, h) & (h >= 0)
    pose = _move(s, h, _hand_pos(s), carry)
    room = jnp.where((_onehot(h, o) | carry) & (h >= 0), s.agent_room, s.room)
    return s.replace(pose=jnp.where(h >= 0, pose, s.pose), room=room)


def _support_template(state: WorldState, t):
    """uint32[NB, W]: ``t``'s support relations (to others), the rows its contents take over when they stay
    behind (only the support slots 0 .. len(SUPPORT)-1 are used)."""
    o = state.capacity
    sup = state.rel[:_NSUP, jnp.clip(t, 0, o - 1)] & ~bit(t, o)[None, :]
    return jnp.pad(sup, ((0, _NB - _NSUP), (0, 0)))


def _flip(state: WorldState, t):
    """Turn ``t`` over: its contents take over its support relations, its systems spill (contains / filled
    cleared). The relation edit only."""
    o = state.capacity
    every = jnp.ones(o, bool)
    return _edit(o, copy_rows=pack(_contents(state, t)), template=_support_template(state, t), unset_x=_at_index(t, o),
                 unset_row=_slot_mask(_CONTAINS, every) | _slot_mask(_FILLED, every))


def _grasp(state: WorldState, t, carry):
    """Take ``t`` into the hand. ``carry`` (traced bool): its contents come along; else they stay where they
    were and take over ``t``'s former support relations. -> (state without the relation change, edit)."""
    o = state.capacity
    contents = _contents(state, t)
    trow = _onehot(t, o)
    rows, cols = _support_clear(t, o)
    edit = _edit(o, copy_rows=pack(contents & ~carry), template=_support_template(state, t), clear_rows=rows,
                 clear_cols=cols)
    carried = contents & carry
    pose = _move(state, t, _hand_pos(state), carried)
    room = jnp.where(trow | carried, state.agent_room, state.room)
    return state.replace(pose=pose, room=room, held=jnp.asarray(t, jnp.int32)), edit


def _release(state: WorldState, st: WorldStatics):
    """Let go of the held object: it drops onto the floor of the agent's room (if there is one).
    -> (state without the relation change, edit)."""
    o = state.capacity
    h = state.held
    f = floor_of_room(state, st, state.agent_room)
    rows, cols = _support_clear(h, o)
    held = h >= 0
    on_floor = _if(f >= 0, _slot_row(_ONTOP, f, o) | _slot_row(_TOUCHING, f, o))
    edit = _edit(o, clear_rows=_if(held, rows), clear_cols=_if(held, cols), set_x=jnp.where(held, h, -1),
                 set_row=on_floor, set_y=jnp.where(held, h, -1), set_col=_if(f >= 0, _slot_row(_TOUCHING, f, o)))
    floor_pos = jnp.concatenate([state.agent_pos[:2], jnp.zeros((1,))])
    pose = _move(state, h, floor_pos, _contents(state, h))
    s = state.replace(pose=pose, held=jnp.asarray(NO_OBJECT, jnp.int32))
    return _select_small(held, s, state), edit


_REL_SLOT = np.array([_ONTOP, _INSIDE, _NEXTTO, _UNDER, _ATTACHED], np.int32)
_REL_OFFSET = np.array([[0, 0, ONTOP_DZ], [0, 0, 0], [NEXTTO_DX, 0, 0], [0, 0, 0], [0, 0, 0]], np.float32)
_REL_FLAT = np.array([0, 0, 1, 1, 0], bool)   # nextto/under: at floor level, and ontop the room's floor


def _place(state: WorldState, st: WorldStatics, t, rel, carry):
    """Release the held object and put it ``rel`` (REL_*, traced) ``t``; ``carry``: contents come along.
    -> (state without the relation change, edit)."""
    o = state.capacity
    h = state.held
    tc = jnp.clip(t, 0, o - 1)
    contents = _contents(state, h) & carry
    hx, tx = _at_index(h, o), _at_index(t, o)
    flat = jnp.asarray(_REL_FLAT)[rel]
    room_t = state.room[tc]
    f = floor_of_room(state, st, room_t)
    rows, cols = _support_clear(h, o)
    on_floor = flat & (f >= 0) & (f != t)
    ontop = rel == REL_ONTOP
    # an object put on another touches it; cloth overlays it, a drapeable drapes over it, two attachables attach
    contact = (_if(ontop | (rel == REL_ATTACHED), _slot_row(_TOUCHING, tx, o))
               | _if(on_floor, _slot_row(_TOUCHING, f, o)))
    set_row = (_slot_row(jnp.asarray(_REL_SLOT)[rel], tx, o) | _if(on_floor, _slot_row(_ONTOP, f, o)) | contact
               | _if(ontop & _take(st.cloth, h), _slot_row(_OVERLAID, tx, o))
               | _if(ontop & _take(st.drapeable, h), _slot_row(_DRAPED, tx, o))
               | _if(ontop & _take(st.attachable, h) & _take(st.attachable, t), _slot_row(_ATTACHED, tx, o)))
    edit = _edit(o, clear_rows=rows, clear_cols=cols, set_x=hx, set_row=set_row, set_y=hx,
                 set_col=_if(rel == REL_NEXTTO, _slot_row(_NEXTTO, tx, o)) | contact)
    base = jnp.where(flat, state.pose[tc] * jnp.array([1.0, 1.0, 0.0]), state.pose[tc])
    pose = _move(state, h, base + jnp.asarray(_REL_OFFSET)[rel], contents)
    room = jnp.where(_onehot(h, o) | contents, room_t, state.room)
    return state.replace(pose=pose, room=room, held=jnp.asarray(NO_OBJECT, jnp.int32)), edit


def _effect_parts(state: WorldState, st: WorldStatics, t, params, psets=None):
    """Effect row ``params`` (int32[7], traced; see EFFECT_PARAMS) with target ``t``: (the state with every
    field but ``rel`` updated, the :class:`mjx_world.relations._Edit` of ``rel``)."""
    nav, set_near, op, rel, carry, uslot, uval = (params[i] for i in range(7))
    o = state.capacity
    carry = carry.astype(bool)
    moved = _select_small(nav.astype(bool), _navigate(state, t, set_near.astype(bool)), state)
    none = _edit(o)
    g_state, g_edit = _grasp(moved, t, carry)
    same = state.held == t
    grasped = (_select_small(same, state, g_state), _select(same, none, g_edit))
    released = _release(moved, st)
    placed = _place(moved, st, t, rel, carry)
    tc = jnp.clip(t, 0, o - 1)
    nu = moved.unary.shape[0]
    at_t = _onehot(tc, o)[None, :]
    u = jnp.where((jnp.arange(nu) == _at_index(uslot, nu))[:, None] & at_t, uval.astype(bool), moved.unary)
    mirror = jnp.asarray(_MIRROR)[jnp.clip(uslot, 0, nu - 1)]
    u = jnp.where((jnp.arange(nu) == mirror)[:, None] & at_t, ~uval.astype(bool), u)
    unaried = (moved.replace(unary=u), none)
    # particle ops never navigate, so the sets of the unmoved state (computed once in step_with) apply
    cand, fills, rem = particle_sets(moved, st, t, op) if psets is None else psets
    wiped = (moved, _edit(o, unset_x=_at_index(t, o), unset_row=_slot_mask(_COVERED, rem)))
    soaked = (moved, _edit(o, set_x=_at_index(moved.held, o), set_row=_slot_mask(_SATURATED, rem)))
    into = _take(st.fillable, t)
    out = _poured_out(moved, st, t, cand)       # hook (cover): what leaves the source (mjx_world.quantity)
    poured = (moved, _edit(o, set_x=_at_index(t, o), set_row=(_slot_mask(_CONTAINS, cand & into)
                                                              | _slot_mask(_FILLED, fills & into)
                                                              | _slot_mask(_COVERED, cand & _take(st.particles.coverable, t))),
                           unset_x=_at_index(moved.held, o),
                           unset_row=_slot_mask(_CONTAINS, out) | _slot_mask(_FILLED, out)))
    flipped = (moved, _flip(moved, t))
    out_s, out_e = moved, none
    for code, (res_s, res_e) in ((OP_GRASP, grasped), (OP_RELEASE, released), (OP_PLACE, placed),
                                 (OP_UNARY, unaried), (OP_WIPE, wiped), (OP_SOAK_UNDER, soaked),
                                 (OP_SOAK_INSIDE, soaked), (OP_POUR, poured), (OP_FLIP, flipped)):
        out_s, out_e = _select_small(op == code, res_s, out_s), _select(op == code, res_e, out_e)
    return out_s, out_e


def _effect(state: WorldState, st: WorldStatics, t, params):
    """Apply one effect row ``params`` (int32[7], traced; see EFFECT_PARAMS) with target ``t``."""
    s, e = _effect_parts(state, st, t, params)
    return s.replace(rel=_apply_edit(state.rel, e))


def apply_effect(name: str, state: WorldState, st: WorldStatics, t):
    """Apply effect ``name`` (:data:`profiles.EFFECTS`) to ``state`` with target ``t`` (preconditions hold)."""
    return _effect(state, st, jnp.asarray(t, jnp.int32), jnp.asarray(EFFECT_PARAMS[name], jnp.int32))


def _poured_out(state: WorldState, st: WorldStatics, t, poured):
    """bool[O]: the systems a POUR of ``poured`` at ``t`` takes out of the held object
    (:func:`mjx_world.quantity.poured_out`)."""
    h = state.held
    hc = jnp.clip(h, 0, state.capacity - 1)
    pt = st.particles
    keeps = rel_row(state, _INSOURCE, h) | jnp.asarray(pt.makes)[hc] | jnp.asarray(pt.applies)[hc]
    return QU.poured_out(st.quantity, h, t, poured, rel_row(state, _CONTAINS, h), rel_row(state, _FILLED, h), keeps)


def particle_sets(state: WorldState, st: WorldStatics, t, op):
    """(candidates, supported, removable) bool[O] each: the systems the particle op ``op`` (traced OP_*) could
    act on at target ``t`` (WIPE: those covering it; SOAK_UNDER: those it produces now; SOAK_INSIDE: those it
    contains or is filled with), those of them the held tool supports, and those it removes right now
    (:func:`mjx_world.particles.removable`). All False without a valid target; the last two also without a
    held tool. For POUR: (what the held object pours, what of it fills a fillable target, nothing)
    (:func:`mjx_world.particles.pourable`)."""
    none = jnp.zeros(state.capacity, bool)
    # a task without particle systems has only empty sets; ``lax.cond`` on static data stays a branch under
    # vmap, so such tasks skip the row gathers below (what this function costs)
    return jax.lax.cond(jnp.any(jnp.asarray(st.particles.systems)), lambda: _particle_sets(state, st, t, op),
                        lambda: (none, none, none))


def _particle_sets(state: WorldState, st: WorldStatics, t, op):
    o = state.capacity
    h = state.held
    pt = st.particles
    tc, hc = jnp.clip(t, 0, o - 1), jnp.clip(h, 0, o - 1)
    row = lambda a, i: jnp.asarray(a)[i]
    toggled = state.unary[_TOGGLED]
    b = lambda slot, i: rel_row(state, slot, i)     # bool[O]: one bit row unpacked
    none = jnp.zeros(o, bool)
    # the per-task tables only matter when the task has a remover or a source; ``lax.cond`` on static data
    # stays a branch under vmap, so tasks without particles skip them
    src = jax.lax.cond(jnp.any(jnp.asarray(pt.makes)),
                       lambda: P.produced(row(pt.makes, tc), row(pt.makes_needs_toggle, tc), toggled[tc], b(_INSOURCE, tc)),
                       lambda: b(_INSOURCE, tc))
    src = jnp.where(row(pt.applier, tc),
                    P.sprayed(row(pt.applies, tc), row(pt.applier_needs_toggle, tc), toggled[tc], b(_INSOURCE, tc)),
                    src)
    inside = b(_CONTAINS, tc) | b(_FILLED, tc)
    pours, fills = P.pourable(b(_CONTAINS, hc), b(_FILLED, hc), b(_INSOURCE, hc), row(pt.makes, hc),
                              row(pt.applies, hc))
    cand = jnp.where(op == OP_SOAK_UNDER, src, jnp.where(op == OP_SOAK_INSIDE, inside, b(_COVERED, tc)))
    tool = (h >= 0)
    pouring = (op == OP_POUR) & tool
    cand = jnp.where(op == OP_POUR, pours & tool, cand) & state.present & _valid(state, t)

    def with_tool():
        support = row(pt.support, hc)
        rem = P.removable(jnp, support, row(pt.needs_toggle, hc), row(pt.needs_sat, hc), jnp.asarray(pt.sat_with),
                          toggled[hc], b(_SATURATED, hc), cand)
        return cand & support & tool, rem & tool

    supported, rem = jax.lax.cond(jnp.any(jnp.asarray(pt.support)), with_tool, lambda: (none, none))
    # POUR has no tool conditions: its second set is the systems that fill a fillable target
    return cand, jnp.where(pouring, cand & fills, supported), jnp.where(pouring, none, rem)
