"""The effects of the primitives (:data:`mjx_world.profiles.EFFECTS`) as one traced computation.

Every effect is one row of :data:`EFFECT_PARAMS` (optional navigation first, then one operation: grasp,
release, place, a unary change, a particle operation, flip), so one computation serves all primitives:
:func:`_effect_parts` gives the state with every small field updated and the :class:`mjx_world.relations._Edit`
of the relations, for the one row it is given (:func:`_op_parts`: every op on one code path, its parts gathered
from the op's flags, so no op's outcome is computed only to be selected away under ``vmap``). The hot loop splits
it: :func:`_effect_delta` (the navigation and the op as per-lane values: scalars, bool[O] masks, the edit; small,
computed inside a fusion boundary) and :func:`_apply_delta` (pose, room and unary written elementwise from them,
so no per-lane chain is evaluated again for each of their elements). Effects keep the
relations consistent (placing A clears A's previous support relations, GRASP clears them too; a placement on
top also makes the contact relations OmniGibson reports) and keep poses roughly consistent with them (a placed
object takes a pose relative to its support) so the MJX scene can be rendered. :func:`particle_sets`: the particle systems a particle operation acts on (also read by the checks).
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
from mjx_world.state import NO_OBJECT, WorldState, bit, flag, pack, row as rel_row, set_flag, unpack
from mjx_world.statics import WorldStatics

APPROACH_M = 1.0      # NAVIGATE_TO stops this far short of the object (the bridge's default approach distance)
HAND_OFFSET = np.array([0.0, 0.0, 1.0], np.float32)   # held object relative to the agent base
ONTOP_DZ, NEXTTO_DX, UNDER_DZ = 0.5, 0.6, -0.3        # placement offsets relative to the support's pose


def floor_of_room(state: WorldState, st: WorldStatics, room):
    """int32[]: the first present floor in ``room``, else the first present floor, else NO_OBJECT."""
    floors = jnp.asarray(st.floor) & state.present
    in_room = floors & (state.room == room)
    # one min-reduce instead of two argmax (a variadic reduce, slow on CPU) and two any: a floor in the room
    # ranks by its slot, any other floor after all of those
    o = state.capacity
    i = jnp.arange(o, dtype=jnp.int32)
    k = jnp.min(jnp.where(in_room, i, jnp.where(floors, i + o, 2 * o)))
    return jnp.where(k < o, k, jnp.where(k < 2 * o, k - o, NO_OBJECT)).astype(jnp.int32)


def _hand_pos(state: WorldState):
    return state.agent_pos + jnp.asarray(HAND_OFFSET)

# Every effect of profiles.EFFECTS is one row of these parameters, so one traced computation serves all
# primitives: optional navigation first, then one operation.
OP_NONE, OP_GRASP, OP_RELEASE, OP_PLACE, OP_UNARY, OP_WIPE, OP_SOAK_UNDER, OP_SOAK_INSIDE, OP_POUR, OP_FLIP = range(10)
REL_ONTOP, REL_INSIDE, REL_NEXTTO, REL_UNDER, REL_ATTACHED, REL_BESIDE, REL_ONTOP_IN = range(7)

#: effect -> (navigate first, navigation sets agent_near, op, relation, carry contents, unary slot, value)
EFFECT_PARAMS: dict[str, tuple[int, int, int, int, int, int, int]] = {
    "none": (0, 0, OP_NONE, 0, 0, 0, 0),
    "navigate": (1, 1, OP_NONE, 0, 0, 0, 0),
    "grasp": (1, 0, OP_GRASP, 0, 0, 0, 0),
    "grasp_carry": (1, 1, OP_GRASP, 0, 1, 0, 0),
    "release": (0, 0, OP_RELEASE, 0, 0, 0, 0),
    "release_if_held": (0, 0, OP_RELEASE, 0, 0, 0, 0),
    "place_ontop": (0, 0, OP_PLACE, REL_ONTOP, 0, 0, 0),
    "place_ontop_nav": (1, 1, OP_PLACE, REL_ONTOP_IN, 1, 0, 0),
    "place_inside": (0, 0, OP_PLACE, REL_INSIDE, 0, 0, 0),
    "place_inside_nav": (1, 1, OP_PLACE, REL_INSIDE, 1, 0, 0),
    "place_nextto": (0, 0, OP_PLACE, REL_NEXTTO, 0, 0, 0),
    "place_nextto_nav": (1, 1, OP_PLACE, REL_NEXTTO, 1, 0, 0),
    "place_beside_nav": (1, 1, OP_PLACE, REL_BESIDE, 1, 0, 0),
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


def _navigate(state: WorldState, t, set_near, on):
    """Where ``on`` (traced bool): the agent teleports APPROACH_M short of ``t`` on the line from its position;
    the held object (and its contents) follow the hand. ``set_near`` (traced bool): record ``t`` as the agent's
    navigation target. The relations are unchanged. Returns the per-lane description of the move (a dict of
    scalars and the bool[O] ``carry``; :func:`_apply_nav` makes the moved pose and room of it)."""
    o = state.capacity
    tc = jnp.clip(t, 0, o - 1)
    d = (state.pose[tc] - state.agent_pos) * jnp.array([1.0, 1.0, 0.0])
    dist = jnp.linalg.norm(d)
    step = jnp.where(dist > APPROACH_M, (dist - APPROACH_M) / jnp.maximum(dist, 1e-6), 0.0)
    agent_pos = state.agent_pos + d * step
    h = state.held
    hand = agent_pos + jnp.asarray(HAND_OFFSET)
    return dict(agent_pos=jnp.where(on, agent_pos, state.agent_pos),
                agent_room=jnp.where(on, state.room[tc], state.agent_room),
                agent_near=jnp.where(on & set_near, t, state.agent_near).astype(jnp.int32),
                moves=on & (h >= 0), h=h, hand=hand, delta=hand - state.pose[jnp.clip(h, 0, o - 1)],
                carry=_contents(state, h) & (h >= 0))


def _apply_nav(state: WorldState, nv):
    """(pose, room) after the navigation ``nv`` (:func:`_navigate`): elementwise, from its per-lane values."""
    o = state.capacity
    moved = jnp.where(_onehot(nv["h"], o)[:, None], nv["hand"][None, :],
                      state.pose + jnp.where(nv["carry"][:, None], nv["delta"][None, :], 0.0))
    pose = jnp.where(nv["moves"], moved, state.pose)
    room = jnp.where(nv["moves"] & (_onehot(nv["h"], o) | nv["carry"]), nv["agent_room"], state.room)
    return pose, room


def _navigated(state: WorldState, nv) -> WorldState:
    pose, room = _apply_nav(state, nv)
    return state.replace(pose=pose, room=room, agent_pos=nv["agent_pos"], agent_room=nv["agent_room"],
                         agent_near=nv["agent_near"])


def _apply_delta(state: WorldState, nv, od) -> WorldState:
    """``state`` (every field but ``rel``) after navigation ``nv`` and op ``od`` (their per-lane descriptions,
    :func:`_effect_delta`): the wide fields (pose, room, the unary bit rows) are written elementwise from per-lane values, so
    no per-lane chain of the step is recomputed for each of their elements."""
    o = state.capacity
    s = _navigated(state, nv)
    moved = jnp.where(_onehot(od["x"], o)[:, None], od["dest"][None, :],
                      s.pose + jnp.where(od["along"][:, None], od["delta"][None, :], 0.0))
    f = state.flags
    for k in ("u", "m"):     # the slot, then its mirror (one bit each)
        f = set_flag(f, od[k + "_slot"], od["u_col"], od[k + "_val"], od[k + "_on"])
    return s.replace(pose=jnp.where(od["moves"], moved, s.pose), room=jnp.where(od["new_room"], od["room_to"], s.room),
                     held=od["held"], flags=f)


def _support_template(state: WorldState, t):
    """uint32[NB, W]: ``t``'s support relations (to others), the rows its contents take over when they stay
    behind (only the support slots 0 .. len(SUPPORT)-1 are used)."""
    o = state.capacity
    sup = state.rel[:_NSUP, jnp.clip(t, 0, o - 1)] & ~bit(t, o)[None, :]
    return jnp.pad(sup, ((0, _NB - _NSUP), (0, 0)))


_REL_SLOT = np.array([_ONTOP, _INSIDE, _NEXTTO, _UNDER, _ATTACHED, _NEXTTO, _ONTOP], np.int32)
_REL_OFFSET = np.array([[0, 0, ONTOP_DZ], [0, 0, 0], [NEXTTO_DX, 0, 0], [0, 0, 0], [0, 0, 0], [NEXTTO_DX, 0, 0],
                        [0, 0, ONTOP_DZ]],
                       np.float32)
# nextto/under: at floor level, and ontop the room's floor; beside: so only where the target stands on nothing
_REL_FLAT = np.array([0, 0, 1, 1, 0, 0, 0], bool)

# Per-op flags (indexed by OP_*): the op moves an object (GRASP: the target into the hand; RELEASE / PLACE: the
# held one); the op's contents and support rows are the target's (GRASP, FLIP), else the held object's.
_OPS = np.arange(OP_FLIP + 1)
_MOVES = np.isin(_OPS, (OP_GRASP, OP_RELEASE, OP_PLACE))
_OF_TARGET = np.isin(_OPS, (OP_GRASP, OP_FLIP))        # acts on the target's contents (else the held one's)


def _slots(*pairs):
    """bool[NB]: slot ``s`` where its condition ``c`` (traced bool) holds, for each ``(s, c)``."""
    out = jnp.zeros(_NB, bool)
    for s, c in pairs:
        out = out | ((jnp.arange(_NB) == s) & c)
    return out


def _rows(slots, bits):
    """uint32[NB, W]: the bit row ``bits`` (uint32[W]) in the slots ``slots`` (bool[NB]), nothing elsewhere."""
    return _if(slots[:, None], bits[None, :])


def _op_parts(state: WorldState, st: WorldStatics, t, op, rel, carry, uslot, uval, psets):
    """One op (OP_*, traced) on ``state`` (already navigated): the state with every field but ``rel`` updated
    and the :class:`mjx_world.relations._Edit` of ``rel``. One code path for every op: each part of the change
    (which object moves where with what, which rows are cleared, set or copied) is gathered from the op's
    flags, so nothing is computed per op and selected.

    GRASP takes ``t`` into the hand (``carry``: its contents come along, else they stay and take over ``t``'s
    support relations); RELEASE drops the held object (if any) onto the floor of the agent's room; PLACE puts
    it ``rel`` (REL_*) ``t`` (an object put on another touches it, cloth overlays it, a drapeable drapes over it,
    two attachables attach; at floor level it is on the room's floor; REL_BESIDE: next to ``t`` where ``t``
    stands, inside what ``t`` is inside and on (touching) what it is on, at floor level when it stands on
    nothing); UNARY sets slot ``uslot`` of ``t`` to
    ``uval`` (and its mirror to the opposite); WIPE / SOAK_* / POUR move particle systems (``psets``); FLIP
    turns ``t`` over (its contents take over its support relations, its systems spill)."""
    o = state.capacity
    is_ = lambda code: op == code
    grasp, release, place, flip = is_(OP_GRASP), is_(OP_RELEASE), is_(OP_PLACE), is_(OP_FLIP)
    h = state.held
    held = h >= 0
    tc = jnp.clip(t, 0, o - 1)
    tx, hx = _at_index(t, o), _at_index(h, o)
    # the object whose contents and support relations the op changes, and its contents
    x = jnp.where(jnp.asarray(_OF_TARGET)[op], t, h)
    contents = _contents(state, x)
    # --- where things go: the moved object, its destination, what comes along, the new room
    moves = jnp.asarray(_MOVES)[op] & (held | grasp)
    room_t = state.room[tc]
    f = floor_of_room(state, st, jnp.where(release, state.agent_room, room_t))
    # beside (strict PLACE_NEXT_TO): the held object also takes t's containers and supports
    beside = place & (rel == REL_BESIDE)
    # ontop, in (strict PLACE_ON_TOP): the held object is also inside what t is inside (a book on a book in
    # the bookcase is in the bookcase: OmniGibson's Inside is geometric)
    t_in = _if(beside | (place & (rel == REL_ONTOP_IN)), state.rel[_INSIDE, tc] & ~bit(h, o))
    t_on = _if(beside, state.rel[_ONTOP, tc] & ~bit(h, o))
    flat = jnp.asarray(_REL_FLAT)[rel] | (beside & ~jnp.any((t_in | t_on) != 0))
    base = jnp.where(flat, state.pose[tc] * jnp.array([1.0, 1.0, 0.0]), state.pose[tc])
    dest = jnp.where(grasp, _hand_pos(state),
                     jnp.where(release, jnp.concatenate([state.agent_pos[:2], jnp.zeros((1,))]),
                               base + jnp.asarray(_REL_OFFSET)[rel]))
    along = contents & (carry | release)
    new_room = (grasp | place) & (_onehot(x, o) | along)
    held_after = jnp.where(grasp, t, jnp.where(place | (release & held), NO_OBJECT, h)).astype(jnp.int32)
    # --- unary: slot uslot of t, then its mirror the opposite (two one-element writes, _apply_delta)
    nu = state.flags.shape[0]
    slot, mirror = _at_index(uslot, nu), jnp.asarray(_MIRROR)[jnp.clip(uslot, 0, nu - 1)]
    unary = is_(OP_UNARY)
    op_d = dict(moves=moves, x=x, dest=dest, delta=dest - state.pose[jnp.clip(x, 0, o - 1)], along=along,
                new_room=new_room, room_to=jnp.where(grasp, state.agent_room, room_t), held=held_after,
                u_slot=jnp.clip(slot, 0, nu - 1), u_col=tc, u_on=unary & (slot >= 0) & (slot < nu), u_val=uval,
                m_slot=jnp.clip(mirror, 0, nu - 1), m_on=unary & (mirror >= 0) & (mirror < nu), m_val=~uval)
    # --- the relations: contacts and supports of a placement (on t, on the floor f)
    ontop = place & ((rel == REL_ONTOP) | (rel == REL_ONTOP_IN))
    on_floor = (place & flat & (f >= 0) & (f != t)) | (release & held & (f >= 0))
    touches = ontop | (place & (rel == REL_ATTACHED))
    on_t = _slots((jnp.asarray(_REL_SLOT)[rel], place), (_TOUCHING, touches),
                  (_OVERLAID, ontop & _take(st.cloth, h)), (_DRAPED, ontop & _take(st.drapeable, h)),
                  (_ATTACHED, ontop & _take(st.attachable, h) & _take(st.attachable, t)))
    on_f = _slots((_ONTOP, on_floor), (_TOUCHING, on_floor))
    col_t = _slots((_NEXTTO, place & (jnp.asarray(_REL_SLOT)[rel] == _NEXTTO)), (_TOUCHING, touches))
    # particle systems (WIPE / SOAK_* / POUR), and what FLIP spills
    cand, fills, rem = psets
    soak, pour = is_(OP_SOAK_UNDER) | is_(OP_SOAK_INSIDE), is_(OP_POUR)
    into = _take(st.fillable, t)
    systems = (_slot_mask(_SATURATED, rem & (soak | pour)) | _slot_mask(_CONTAINS, cand & into & pour)
               | _slot_mask(_FILLED, fills & into & pour) | _slot_mask(_COVERED, cand & _take(st.particles.coverable, t) & pour))
    out = _poured_out(state, st, t, cand) & pour   # hook (cover): what leaves the source (mjx_world.quantity)
    spilled = _slots((_CONTAINS, flip), (_FILLED, flip))
    rows, cols = _support_clear(x, o)
    clears = grasp | place | (release & held)
    lift = grasp & carry
    set_x = jnp.where(place | soak | (release & held), hx, jnp.where(pour, tx, -1))
    edit = _edit(o, copy_rows=pack(contents & (flip | (grasp & ~carry))), template=_support_template(state, t),
                 clear_rows=_if(clears, rows), clear_cols=_if(clears, cols), set_x=set_x,
                 set_row=_rows(on_t, bit(tx, o)) | _rows(on_f, bit(f, o)) | systems | _rows(_slots((_INSIDE, True)), t_in)
                 | _rows(_slots((_ONTOP, True), (_TOUCHING, True)), t_on),
                 set_y=jnp.where(place | (release & held), hx, -1),
                 set_col=_rows(col_t, bit(tx, o)) | _rows(on_f & _slots((_TOUCHING, True)), bit(f, o))
                 | _rows(_slots((_TOUCHING, True)), t_on),
                 unset_x=jnp.where(flip | is_(OP_WIPE), tx, jnp.where(pour, hx, -1)),
                 unset_row=_rows(spilled, pack(jnp.ones(o, bool)))
                 # what WIPE removes, and what falls off a flipped object (hook (cover3): particles.shedding)
                 | _slot_mask(_COVERED, (rem & is_(OP_WIPE)) | (jnp.asarray(st.particles.sheds) & flip))
                 | _slot_mask(_CONTAINS, out) | _slot_mask(_FILLED, out)
                 # what comes along leaves the containers t leaves (a book put on a book in the bookcase)
                 | _if((jnp.arange(_NB) == _INSIDE)[:, None] & lift, state.rel[_INSIDE, tc][None, :]),
                 unset_rows=_if(lift, pack(contents)))
    return op_d, edit


def _effect_delta(state: WorldState, st: WorldStatics, t, params, psets=None):
    """Effect row ``params`` (int32[7], traced; see EFFECT_PARAMS) with target ``t``: ((the navigation, the op)
    as per-lane descriptions for :func:`_apply_delta`, the :class:`mjx_world.relations._Edit` of ``rel``).
    Navigation first (if the row navigates), then the op (:func:`_op_parts`). A GRASP of what is already held
    does nothing (no navigation). What it returns is small (scalars, bool[O] masks, bit rows): the step
    computes it inside one fusion boundary and writes the wide fields outside."""
    nav, set_near, op, rel, carry, uslot, uval = (params[i] for i in range(7))
    regrasp = (op == OP_GRASP) & (state.held == t)
    op = jnp.where(regrasp, OP_NONE, jnp.clip(op, 0, OP_FLIP))
    nv = _navigate(state, t, set_near.astype(bool), nav.astype(bool) & ~regrasp)
    moved = _navigated(state, nv)
    # particle ops never navigate, so the sets of the unmoved state (computed once in step_with) apply
    psets = particle_sets(moved, st, t, op) if psets is None else psets
    od, edit = _op_parts(moved, st, t, op, jnp.clip(rel, 0, len(_REL_SLOT) - 1), carry.astype(bool), uslot,
                         uval.astype(bool), psets)
    return (nv, od), edit


def _effect_parts(state: WorldState, st: WorldStatics, t, params, psets=None):
    """(the state with every field but ``rel`` updated, the :class:`mjx_world.relations._Edit` of ``rel``) for
    effect row ``params`` with target ``t`` (:func:`_effect_delta`, applied)."""
    (nv, od), edit = _effect_delta(state, st, t, params, psets)
    return _apply_delta(state, nv, od), edit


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
    # vmap, so such tasks skip the work below. The branch gets the few bit rows it reads (gathered here), not
    # the world: a conditional that takes the loop's world as an operand makes XLA copy the whole relation
    # array (and unary) every step before writing it in place.
    o = state.capacity
    tc, hc = jnp.clip(t, 0, o - 1), jnp.clip(state.held, 0, o - 1)
    rows = state.rel[jnp.asarray(_PSET_SLOTS)][:, jnp.stack([tc, hc])]      # uint32[len(_PSET_SLOTS), 2, W]
    view = (rows, flag(state, _TOGGLED, jnp.stack([tc, hc])), state.present & _valid(state, t), state.held)
    return jax.lax.cond(jnp.any(jnp.asarray(st.particles.systems)), lambda v: _particle_sets(v, o, st, t, op),
                        lambda v: (none, none, none), view)


#: The bit rows :func:`_particle_sets` reads, at the target and at the held object.
_PSET_SLOTS = (_INSOURCE, _CONTAINS, _FILLED, _COVERED, _SATURATED)


def _particle_sets(view, o, st: WorldStatics, t, op):
    rows, toggled2, present_valid, h = view
    pt = st.particles
    tc, hc = jnp.clip(t, 0, o - 1), jnp.clip(h, 0, o - 1)
    row = lambda a, i: jnp.asarray(a)[i]
    at = {"t": 0, "h": 1}
    b = lambda slot, who: unpack(rows[_PSET_SLOTS.index(slot), at[who]], o)   # bool[O]: one bit row unpacked
    tog_t, tog_h = toggled2[0], toggled2[1]
    none = jnp.zeros(o, bool)
    # the per-task tables only matter when the task has a remover or a source; ``lax.cond`` on static data
    # stays a branch under vmap, so tasks without particles skip them
    src = jax.lax.cond(jnp.any(jnp.asarray(pt.makes)),
                       lambda: P.produced(row(pt.makes, tc), row(pt.makes_needs_toggle, tc), tog_t, b(_INSOURCE, "t")),
                       lambda: b(_INSOURCE, "t"))
    src = jnp.where(row(pt.applier, tc),
                    P.sprayed(row(pt.applies, tc), row(pt.applier_needs_toggle, tc), tog_t, b(_INSOURCE, "t")),
                    src)
    inside = b(_CONTAINS, "t") | b(_FILLED, "t")
    pours, fills = P.pourable(b(_CONTAINS, "h"), b(_FILLED, "h"), b(_INSOURCE, "h"), row(pt.makes, hc),
                              row(pt.applies, hc))
    cand = jnp.where(op == OP_SOAK_UNDER, src, jnp.where(op == OP_SOAK_INSIDE, inside, b(_COVERED, "t")))
    tool = (h >= 0)
    pouring = (op == OP_POUR) & tool
    cand = jnp.where(op == OP_POUR, pours & tool, cand) & present_valid

    def with_tool():
        support = row(pt.support, hc)
        # the remover: the held tool, or for POUR the target (a remover takes up what is poured on it as a held
        # tool would, from its own rows); POUR needs a held object, so ``& tool`` holds for both
        rc = jnp.where(pouring, tc, hc)
        rem = P.removable(jnp, row(pt.support, rc), row(pt.needs_toggle, rc), row(pt.needs_sat, rc),
                          jnp.asarray(pt.sat_with), jnp.where(pouring, tog_t, tog_h),
                          jnp.where(pouring, b(_SATURATED, "t"), b(_SATURATED, "h")), cand)
        return cand & support & tool, rem & tool

    supported, rem = jax.lax.cond(jnp.any(jnp.asarray(pt.support)), with_tool, lambda: (none, none))
    # POUR has no tool conditions: its second set is the systems that fill a fillable target, its third those a
    # remover target soaks up (a pot plant watered)
    return cand, jnp.where(pouring, cand & fills, supported), rem
