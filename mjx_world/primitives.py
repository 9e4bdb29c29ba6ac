"""The world's dynamics in JAX: one pure function per primitive, driven by :data:`mjx_world.profiles.TABLE`.

Each primitive is ``fn(state, args, key) -> (state, status, failure_code)`` over a :class:`WorldState`
(``args: int32[A]``, the object is ``args[0]``; -1 = absent, -2 = unresolvable name). Preconditions are the
row's ``checks`` in order (first failing one gives the code); effects are pure array updates that keep the
relations consistent (placing A clears A's previous support relations, GRASP clears them too) and keep poses
roughly consistent with them (a placed object takes a pose relative to its support) so the MJX scene can be
rendered. Static per-task data (abilities, fixedness, floors) is a :class:`WorldStatics`, closed over.

Shapes: O objects, NB binary predicates, NU unary predicates (see :mod:`mjx_world.state`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile import status as S
from bt_compile.library import PRIMITIVES as LIBRARY_PRIMITIVES
from bt_compile.pytree import pytree_dataclass, static_field
from mjx_world import attach as AT
from mjx_world import failures as F
from mjx_world import knowledge
from mjx_world import particles as P
from mjx_world import profiles
from mjx_world import fire as FI   # hook (cover): on_fire, mjx_world/fire.py
from mjx_world import quantity as QU   # hook (cover): a diced object fills its vessel
from mjx_world import thermal as TH
from mjx_world import transitions as TR
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.state import NO_OBJECT, WorldState, in_scene

#: Primitive names; index = primitive id (bt_compile.library order).
PRIMITIVES: tuple[str, ...] = tuple(LIBRARY_PRIMITIVES)
PRIMITIVE_ID: dict[str, int] = {p: i for i, p in enumerate(PRIMITIVES)}

#: Support and contact relations of an object (cleared when it is grasped or placed elsewhere).
SUPPORT = ("inside", "ontop", "nextto", "under", "touching", "overlaid", "attached", "draped")
_SUPPORT_SLOTS = np.array([BINARY_SLOT[p] for p in SUPPORT])
_CONTAIN_SLOTS = np.array([BINARY_SLOT["inside"], BINARY_SLOT["ontop"]])
_INSIDE, _ONTOP, _NEXTTO, _UNDER = (BINARY_SLOT[p] for p in ("inside", "ontop", "nextto", "under"))
_TOUCHING, _OVERLAID, _ATTACHED, _DRAPED = (BINARY_SLOT[p] for p in ("touching", "overlaid", "attached", "draped"))
_COVERED, _SATURATED = BINARY_SLOT["covered"], BINARY_SLOT["saturated"]
_CONTAINS, _FILLED, _INSOURCE = BINARY_SLOT["contains"], BINARY_SLOT["filled"], BINARY_SLOT["insource"]
_OPEN, _CLOSED, _TOGGLED, _SLICED = (UNARY_SLOT[p] for p in ("open", "closed", "toggled_on", "sliced"))
_FOLDED, _UNFOLDED, _FUTURE = UNARY_SLOT["folded"], UNARY_SLOT["unfolded"], UNARY_SLOT["future"]
#: unary slot -> the slot a unary effect sets to the opposite value (open/closed, folded/unfolded), -1: none
_MIRROR = np.full(len(UNARY_SLOT), -1, np.int32)
_MIRROR[[_OPEN, _FOLDED, _UNFOLDED]] = [_CLOSED, _UNFOLDED, _FOLDED]

APPROACH_M = 1.0      # NAVIGATE_TO stops this far short of the object (the bridge's default approach distance)
HAND_OFFSET = np.array([0.0, 0.0, 1.0], np.float32)   # held object relative to the agent base
ONTOP_DZ, NEXTTO_DX, UNDER_DZ = 0.5, 0.6, -0.3        # placement offsets relative to the support's pose


#: Synset heads of walkable ground: what a released or floor-placed object lands on. Outdoor rooms (garden,
#: yard) have a lawn or driveway instead of a floor (e.g. hiding_Easter_eggs: ``ontop ?egg ?lawn``).
GROUND_CATEGORIES = ("floor", "lawn", "driveway")
#: bddl's taxonomy root of containers: with ``fillable``, what has an interior. Every ``inside`` target of
#: bddl 3.6's init and goal literals (2,672) is one or the other (box.n.01 and container.n.01 themselves, as
#: loading_the_car uses them, are not fillable); ``openable`` is not enough (doors, laptops)
CONTAINER_SYNSET = "container.n.01"


@pytree_dataclass
class WorldStatics:
    """Per-task object data (bool[O] each): bddl abilities and object roles. Built as numpy arrays; a pytree,
    so a compiled episode runner takes it as an argument and serves every task of the same capacity."""

    openable: np.ndarray
    toggleable: np.ndarray
    fixed: np.ndarray
    agent: np.ndarray
    floor: np.ndarray
    slicer: np.ndarray
    sliceable: np.ndarray
    particle_remover: np.ndarray
    particle_source: np.ndarray
    fillable: np.ndarray
    cloth: np.ndarray              # bddl ``cloth``: has Folded / Unfolded states; overlays what it is put on
    drapeable: np.ndarray          # bddl ``drapeable``: drapes over what it is put on
    attachable: np.ndarray         # bddl ``attachable``: attaches to an attachable it is put on
    hook: np.ndarray               # something to hang from by bddl's taxonomy (a hook, rod, rack; mjx_world.attach)
    screwable: np.ndarray          # a part that screws on or in (a bulb, lid, lens; mjx_world.attach)
    receptacle: np.ndarray         # has an interior: bddl ``fillable``, or a container in bddl's taxonomy (a
                                   # box, a bag); strict places inside these only
    particles: P.ParticleStatics   # what tools can do with particle systems (WIPE, SOAK_*)
    thermal: TH.ThermalStatics     # heat sources / sinks and what they heat, cook or freeze
    transitions: TR.TransitionStatics  # the task's recipes (slicing, cooking, blending, ...)
    fire: FI.FireStatics           # hook (cover): what burns and at what temperature (mjx_world.fire)
    quantity: QU.QuantityStatics   # hook (cover): what a cut object fills (mjx_world.quantity)
    #: static: the task has something that acts after every primitive (a heat source, a particle source, a
    #: washer or dryer, a transition rule). Part of the treedef, so a runner for tasks without any is compiled
    #: without those passes (a skipped ``lax.cond`` inside the interpreter loop still cost ~30 %).
    dynamic: bool = static_field(default=True)

    @property
    def capacity(self) -> int:
        return int(self.openable.shape[-1])

    def padded(self, capacity: int) -> "WorldStatics":
        """The same statics with False padding slots up to ``capacity`` (every object axis)."""
        extra = capacity - self.capacity
        rest = jax.tree_util.tree_map(lambda a: np.pad(np.asarray(a), [(0, extra)] * np.ndim(a)),
                                      self.replace(transitions=None))
        return rest.replace(transitions=TR.padded(self.transitions, capacity))   # only its object axes


def make_statics(capacity: int, particles: P.ParticleStatics | None = None,
                 thermal: TH.ThermalStatics | None = None, transitions: TR.TransitionStatics | None = None,
                 **masks) -> WorldStatics:
    """Statics with every mask False except those given (index lists or bool arrays); for hand-built worlds.
    ``particles`` / ``thermal`` / ``transitions``: the particle, thermal and rule tables (default: none)."""
    def arr(v):
        a = np.zeros(capacity, bool)
        if v is not None:
            v = np.asarray(v)
            if v.dtype == bool:
                a[: v.shape[0]] = v
            else:
                a[v.astype(int)] = True
        return a
    names = [f for f in WorldStatics.__dataclass_fields__ if f not in ("particles", "thermal", "transitions", "fire", "quantity", "dynamic")]
    unknown = set(masks) - set(names)
    if unknown:
        raise TypeError(f"unknown statics {sorted(unknown)}")
    if "receptacle" not in masks:      # hand-built worlds: what can be filled or opened has an interior
        masks = {**masks, "receptacle": arr(masks.get("fillable")) | arr(masks.get("openable"))}
    st = WorldStatics(**{n: arr(masks.get(n)) for n in names},
                      particles=P.empty_tables(capacity) if particles is None else particles,
                      thermal=TH.empty_thermal(capacity) if thermal is None else thermal,
                      transitions=TR.empty_transitions(capacity) if transitions is None else transitions,
                      fire=FI.empty_fire(capacity), quantity=QU.empty_quantity(capacity))
    return st.replace(dynamic=has_dynamics(st))


def has_dynamics(st: WorldStatics) -> bool:
    """Does anything act after a primitive in this task (see ``WorldStatics.dynamic``)? Concrete tables only."""
    pt = st.particles
    return bool(np.any(st.thermal.source) or np.any(pt.makes) or np.any(pt.washer) or np.any(pt.dryer)
                or st.transitions.active or st.fire.active)


def statics_from_task(task) -> WorldStatics:
    """Statics of a ``mjx_world.task.TaskSpec``: abilities from bddl (``task.abilities``), never a hand table."""
    o = int(task.capacity)
    ab = getattr(task, "abilities", {}) or {}

    def ability(*names):
        out = np.zeros(o, bool)
        for n in names:
            if n in ab:
                v = np.asarray(ab[n], bool)
                out[: v.shape[0]] |= v
        return out

    synsets = list(getattr(task, "synsets", ()))
    floor, container = np.zeros(o, bool), np.zeros(o, bool)
    hook, screwable = AT.masks(synsets, o)
    for i, s in enumerate(synsets[:o]):
        floor[i] = bool(s) and s.split(".")[0] in GROUND_CATEGORIES
        container[i] = bool(s) and knowledge.is_a(s, CONTAINER_SYNSET)
    ts = TR.tables_from_task(task)
    st = WorldStatics(
        openable=ability("openable"), toggleable=ability("toggleable"),
        fixed=np.asarray(task.is_fixed, bool)[:o] | floor, agent=np.asarray(task.is_agent, bool)[:o],
        floor=floor, slicer=ability("slicer"), sliceable=ability("sliceable", "diceable"),
        particle_remover=ability("particleRemover"), particle_source=ability("particleSource"),
        fillable=ability("fillable"), cloth=ability("cloth"), drapeable=ability("drapeable"),
        attachable=ability("attachable"), hook=hook, screwable=screwable, receptacle=ability("fillable") | container,
        particles=P.tables_from_task(task), thermal=TH.tables_from_task(task),
        transitions=ts, fire=FI.tables_from_task(task), quantity=QU.tables_from_task(task, ts),
    )
    return st.replace(dynamic=has_dynamics(st))


@dataclass(frozen=True)
class NoiseConfig:
    """Action-failure noise: each executed primitive fails with probability ``per_primitive.get(name, prob)``
    once its preconditions hold (code ``noise``; PLACE_* in the ``omnigibson`` profile then drop the object)."""

    prob: float = 0.0
    per_primitive: tuple[tuple[str, float], ...] = field(default=())

    def table(self) -> np.ndarray:
        """float32[P + 1]: failure probability per primitive id (last entry: unknown leaves, 0)."""
        p = np.full(len(PRIMITIVES) + 1, float(self.prob), np.float32)
        for name, q in self.per_primitive:
            p[PRIMITIVE_ID[name]] = q
        p[-1] = 0.0
        return p

    @property
    def active(self) -> bool:
        return self.prob > 0 or any(q > 0 for _, q in self.per_primitive)


NO_NOISE = NoiseConfig()


# ---------------------------------------------------------------------------------------------- helpers
def _onehot(i, o):
    """bool[O]: slot ``i`` (no slot when ``i`` is out of range)."""
    return jnp.arange(o) == i


def _take(mask: np.ndarray, i):
    """``mask[i]`` for a traced ``i``; False when out of range."""
    m = jnp.asarray(mask)
    return jnp.where((i >= 0) & (i < m.shape[0]), m[jnp.clip(i, 0, m.shape[0] - 1)], False)


_valid = in_scene


def _contents(state: WorldState, a):
    """bool[O]: objects directly inside / on top of ``a``."""
    ac = jnp.clip(a, 0, state.capacity - 1)
    return (state.binary[_INSIDE, :, ac] | state.binary[_ONTOP, :, ac]) & _valid(state, a)


def _closed_container_of(state: WorldState, st: WorldStatics, a):
    """bool[]: ``a`` is inside some openable container that is not open."""
    inside = state.binary[_INSIDE, jnp.clip(a, 0, state.capacity - 1)]
    closed = jnp.asarray(st.openable) & ~state.unary[_OPEN] & state.present
    return jnp.any(inside & closed) & _valid(state, a)


def floor_of_room(state: WorldState, st: WorldStatics, room):
    """int32[]: the first present floor in ``room``, else the first present floor, else NO_OBJECT."""
    floors = jnp.asarray(st.floor) & state.present
    in_room = floors & (state.room == room)
    first = lambda m: jnp.where(jnp.any(m), jnp.argmax(m), NO_OBJECT).astype(jnp.int32)
    return jnp.where(jnp.any(in_room), first(in_room), first(floors)).astype(jnp.int32)


def _at_index(i, o):
    """The slot a ``.at[i]`` scatter writes for a traced ``i`` (negative indices wrap once; a result outside
    [0, O) writes nothing, i.e. matches no :func:`_onehot` slot)."""
    return jnp.where(i < 0, i + o, i)


def _move(state: WorldState, a, new_pos, carry_mask):
    """Move ``a`` to ``new_pos``; objects in ``carry_mask`` move by the same offset."""
    o = state.capacity
    delta = new_pos - state.pose[jnp.clip(a, 0, o - 1)]
    moved = state.pose + jnp.where(carry_mask[:, None], delta[None, :], 0.0)
    return jnp.where(_onehot(a, o)[:, None], new_pos[None, :], moved)


def _hand_pos(state: WorldState):
    return state.agent_pos + jnp.asarray(HAND_OFFSET)


# ---------------------------------------------------------------------------------------------- binary edits
# An effect changes the relation tensor bool[NB, O, O] only in a few rows and columns, so it is described by
# a small :class:`_Edit` (arrays of NB x O at most); a step selects among the edits of its possible outcomes
# (effect / release on failure / nothing) and applies the chosen one in a single fused elementwise pass.
_NB = len(BINARY_SLOT)
_SUP = np.zeros(_NB, bool)
_SUP[_SUPPORT_SLOTS] = True
_NSUP = len(SUPPORT)
assert list(_SUPPORT_SLOTS) == list(range(_NSUP))   # the support slots lead the binary axis
_SYM = np.zeros(_NB, bool)
_SYM[[BINARY_SLOT["nextto"], BINARY_SLOT["touching"]]] = True


@pytree_dataclass
class _Edit:
    """``binary'[s, x, y]``: ((sup[s] & copy_rows[x]) ? template[s, y] : binary[s, x, y]) with
    ``clear_rows[s, x]`` / ``clear_cols[s, y]`` cleared, then ``set_row[s, y]`` set in row ``set_x`` and
    ``set_col[s, x]`` set in column ``set_y`` (``sup`` = the support slots :data:`SUPPORT`)."""

    copy_rows: jax.Array   # bool[O]
    template: jax.Array    # bool[NB, O]
    clear_rows: jax.Array  # bool[NB, O]
    clear_cols: jax.Array  # bool[NB, O]
    set_x: jax.Array       # int32[]  (no slot when outside [0, O))
    set_row: jax.Array     # bool[NB, O]
    set_y: jax.Array       # int32[]
    set_col: jax.Array     # bool[NB, O]
    unset_x: jax.Array     # int32[]  row whose entries ``unset_row[s, y]`` are cleared
    unset_row: jax.Array   # bool[NB, O]


def _edit(o, *, copy_rows=None, template=None, clear_rows=None, clear_cols=None, set_x=-1, set_row=None,
          set_y=-1, set_col=None, unset_x=-1, unset_row=None) -> _Edit:
    z = jnp.zeros((_NB, o), bool)
    pick = lambda v: z if v is None else jnp.broadcast_to(jnp.asarray(v, bool), (_NB, o))
    return _Edit(jnp.zeros(o, bool) if copy_rows is None else copy_rows, pick(template), pick(clear_rows),
                 pick(clear_cols), jnp.asarray(set_x, jnp.int32), pick(set_row), jnp.asarray(set_y, jnp.int32),
                 pick(set_col), jnp.asarray(unset_x, jnp.int32), pick(unset_row))


def _apply_edit(binary, e: _Edit):
    """The edited relation tensor: one elementwise pass over bool[NB, O, O]."""
    o = binary.shape[-1]
    copy = jnp.asarray(_SUP)[:, None, None] & e.copy_rows[None, :, None]
    b = jnp.where(copy, e.template[:, None, :], binary)
    b = b & ~e.clear_rows[:, :, None] & ~e.clear_cols[:, None, :]
    b = b & ~(_onehot(e.unset_x, o)[None, :, None] & e.unset_row[:, None, :])
    return (b | (_onehot(e.set_x, o)[None, :, None] & e.set_row[:, None, :])
            | (_onehot(e.set_y, o)[None, None, :] & e.set_col[:, :, None]))


def _support_clear(a, o):
    """(clear_rows, clear_cols) removing ``a``'s support relations: a inside/ontop/nextto/under/touching *, and
    * nextto/touching a."""
    row = _onehot(a, o)[None, :]
    return jnp.asarray(_SUP)[:, None] & row, jnp.asarray(_SYM)[:, None] & row


def _slot_mask(slot, mask):
    """bool[NB, O]: ``mask`` (bool[O]) in row ``slot``, nothing elsewhere."""
    return (jnp.arange(_NB) == slot)[:, None] & mask[None, :]


def _slot_row(slot, i, o):
    """bool[NB, O]: only (slot, i) (nothing when ``i`` is outside [0, O))."""
    return _slot_mask(slot, _onehot(i, o))


# ---------------------------------------------------------------------------------------------- effects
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


def _select(c, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(c, x, y), a, b)


def _select_small(c, a: WorldState, b: WorldState) -> WorldState:
    """``_select`` of every field but ``binary``, which must be the same array in ``a`` and ``b`` (the
    relations are edited separately, see :class:`_Edit`); the result keeps ``a.binary``."""
    assert a.binary is b.binary
    return _select(c, a.replace(binary=None), b.replace(binary=None)).replace(binary=a.binary)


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
    """bool[NB, O]: ``t``'s support relations (to others), the rows its contents take over when they stay
    behind (only the support slots 0 .. len(SUPPORT)-1 are used)."""
    o = state.capacity
    sup = jax.lax.dynamic_slice(state.binary, (0, jnp.clip(t, 0, o - 1), 0), (_NSUP, 1, o))[:, 0, :]
    return jnp.pad(sup, ((0, _NB - _NSUP), (0, 0))) & ~_onehot(t, o)[None, :]


def _flip(state: WorldState, t):
    """Turn ``t`` over: its contents take over its support relations, its systems spill (contains / filled
    cleared). The relation edit only."""
    o = state.capacity
    every = jnp.ones(o, bool)
    return _edit(o, copy_rows=_contents(state, t), template=_support_template(state, t), unset_x=_at_index(t, o),
                 unset_row=_slot_mask(_CONTAINS, every) | _slot_mask(_FILLED, every))


def _grasp(state: WorldState, t, carry):
    """Take ``t`` into the hand. ``carry`` (traced bool): its contents come along; else they stay where they
    were and take over ``t``'s former support relations. -> (state without the relation change, edit)."""
    o = state.capacity
    contents = _contents(state, t)
    trow = _onehot(t, o)
    rows, cols = _support_clear(t, o)
    edit = _edit(o, copy_rows=contents & ~carry, template=_support_template(state, t), clear_rows=rows,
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
    on_floor = (_slot_row(_ONTOP, f, o) | _slot_row(_TOUCHING, f, o)) & (f >= 0)
    edit = _edit(o, clear_rows=rows & held, clear_cols=cols & held, set_x=jnp.where(held, h, -1), set_row=on_floor,
                 set_y=jnp.where(held, h, -1), set_col=_slot_row(_TOUCHING, f, o) & (f >= 0))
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
    contact = ((_slot_row(_TOUCHING, tx, o) & (ontop | (rel == REL_ATTACHED)))
               | (_slot_row(_TOUCHING, f, o) & on_floor))
    set_row = (_slot_row(jnp.asarray(_REL_SLOT)[rel], tx, o) | (_slot_row(_ONTOP, f, o) & on_floor) | contact
               | (_slot_row(_OVERLAID, tx, o) & ontop & _take(st.cloth, h))
               | (_slot_row(_DRAPED, tx, o) & ontop & _take(st.drapeable, h))
               | (_slot_row(_ATTACHED, tx, o) & ontop & _take(st.attachable, h) & _take(st.attachable, t)))
    edit = _edit(o, clear_rows=rows, clear_cols=cols, set_x=hx, set_row=set_row, set_y=hx,
                 set_col=(_slot_row(_NEXTTO, tx, o) & (rel == REL_NEXTTO)) | contact)
    base = jnp.where(flat, state.pose[tc] * jnp.array([1.0, 1.0, 0.0]), state.pose[tc])
    pose = _move(state, h, base + jnp.asarray(_REL_OFFSET)[rel], contents)
    room = jnp.where(_onehot(h, o) | contents, room_t, state.room)
    return state.replace(pose=pose, room=room, held=jnp.asarray(NO_OBJECT, jnp.int32)), edit


def _effect_parts(state: WorldState, st: WorldStatics, t, params, psets=None):
    """Effect row ``params`` (int32[7], traced; see EFFECT_PARAMS) with target ``t``: (the state with every
    field but ``binary`` updated, the :class:`_Edit` of ``binary``)."""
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
    poured = (moved, _edit(o, set_x=_at_index(t, o), set_row=(_slot_mask(_CONTAINS, cand & into)
                                                              | _slot_mask(_FILLED, fills & into)
                                                              | _slot_mask(_COVERED, cand & _take(st.particles.coverable, t)))))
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
    return s.replace(binary=_apply_edit(state.binary, e))


def apply_effect(name: str, state: WorldState, st: WorldStatics, t):
    """Apply effect ``name`` (:data:`profiles.EFFECTS`) to ``state`` with target ``t`` (preconditions hold)."""
    return _effect(state, st, jnp.asarray(t, jnp.int32), jnp.asarray(EFFECT_PARAMS[name], jnp.int32))


# ---------------------------------------------------------------------------------------------- checks
CHECK_NAMES: tuple[str, ...] = tuple(profiles.CHECKS)
CHECK_INDEX = {n: i for i, n in enumerate(CHECK_NAMES)}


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
    b = state.binary
    none = jnp.zeros(o, bool)
    # the per-task tables only matter when the task has a remover or a source; ``lax.cond`` on static data
    # stays a branch under vmap, so tasks without particles skip them
    src = jax.lax.cond(jnp.any(jnp.asarray(pt.makes)),
                       lambda: P.produced(row(pt.makes, tc), row(pt.makes_needs_toggle, tc), toggled[tc], b[_INSOURCE, tc]),
                       lambda: b[_INSOURCE, tc])
    src = jnp.where(row(pt.applier, tc),
                    P.sprayed(row(pt.applies, tc), row(pt.applier_needs_toggle, tc), toggled[tc], b[_INSOURCE, tc]),
                    src)
    inside = b[_CONTAINS, tc] | b[_FILLED, tc]
    pours, fills = P.pourable(b[_CONTAINS, hc], b[_FILLED, hc], b[_INSOURCE, hc], row(pt.makes, hc),
                              row(pt.applies, hc))
    cand = jnp.where(op == OP_SOAK_UNDER, src, jnp.where(op == OP_SOAK_INSIDE, inside, b[_COVERED, tc]))
    tool = (h >= 0)
    pouring = (op == OP_POUR) & tool
    cand = jnp.where(op == OP_POUR, pours & tool, cand) & state.present & _valid(state, t)

    def with_tool():
        support = row(pt.support, hc)
        rem = P.removable(jnp, support, row(pt.needs_toggle, hc), row(pt.needs_sat, hc), jnp.asarray(pt.sat_with),
                          toggled[hc], b[_SATURATED, hc], cand)
        return cand & support & tool, rem & tool

    supported, rem = jax.lax.cond(jnp.any(jnp.asarray(pt.support)), with_tool, lambda: (none, none))
    # POUR has no tool conditions: its second set is the systems that fill a fillable target
    return cand, jnp.where(pouring, cand & fills, supported), jnp.where(pouring, none, rem)


def _all_checks(state: WorldState, st: WorldStatics, t, arg, op=OP_NONE, psets=None):
    """bool[NC]: every precondition of :data:`profiles.CHECKS` for target ``t`` (raw argument ``arg``);
    ``op`` (the row's effect op) selects which particles the particle checks look at (``psets``: those sets
    if already computed)."""
    h = state.held
    tc = jnp.clip(t, 0, state.capacity - 1)
    cand, supported, rem = particle_sets(state, st, t, op) if psets is None else psets
    vals = {
        "known": jnp.asarray(False), "implemented": jnp.asarray(False),
        "has_argument": arg != -1, "resolved": _valid(state, t), "holding": h >= 0,
        "hand_free_or_same": (h < 0) | (h == t), "hand_free": h < 0,
        "openable": _take(st.openable, t), "toggleable": _take(st.toggleable, t),
        "graspable": ~_take(st.fixed, t) & ~_take(st.agent, t),
        "not_in_closed": ~_closed_container_of(state, st, t),
        "target_open": ~_take(st.openable, t) | state.unary[_OPEN, tc],
        "near": state.agent_near == t, "target_not_held": t != h, "tool_not_target": t != h,
        "tool_slicer": _take(st.slicer, h), "tool_remover": _take(st.particle_remover, h),
        "sliceable": _take(st.sliceable, t), "particle_source": _take(st.particle_source, t),
        "source_or_applier": _take(st.particle_source, t) | _take(st.particles.applier, t),
        "receptacle": _take(st.receptacle, t),
        "fillable": _take(st.fillable, t), "heat_source": _take(st.thermal.source, t),
        "heat_element": ~_take(st.thermal.needs_inside, t),
        "coverable": _take(st.particles.coverable, t), "has_particles": jnp.any(cand),
        "pour_target": _take(st.fillable, t) | _take(st.particles.coverable, t), "cloth": _take(st.cloth, t),
        "tool_supports": jnp.any(supported), "tool_ready": jnp.any(rem),
        "attachable": _take(st.attachable, h) & _take(st.attachable, t),
        "hang_support": _take(st.fixed, t) | _take(st.hook, t), "screwable": _take(st.screwable, h),
    }
    return jnp.stack([jnp.asarray(vals[n], bool) for n in CHECK_NAMES])


def evaluate_check(name: str, state: WorldState, st: WorldStatics, t, arg, effect: str = "none"):
    """bool[]: does precondition ``name`` (:data:`profiles.CHECKS`) hold for target ``t``? ``effect``: the
    row's effect (:data:`profiles.EFFECTS`), which the particle checks depend on."""
    op = jnp.asarray(EFFECT_PARAMS[effect][2], jnp.int32)
    return _all_checks(state, st, jnp.asarray(t, jnp.int32), jnp.asarray(arg, jnp.int32), op)[CHECK_INDEX[name]]


# ---------------------------------------------------------------------------------------------- dispatch
@pytree_dataclass
class ProfileTables:
    """The table of one profile compiled to arrays over primitive ids (row P = unknown leaf)."""

    checks: np.ndarray     # int32[P+1, K] check index per position, -1 padding
    codes: np.ndarray      # int32[P+1, K] failure code per position
    release: np.ndarray    # bool[P+1, K]  the object is already released when that check fails
    effect: np.ndarray     # int32[P+1, 7] EFFECT_PARAMS row
    retarget: np.ndarray   # bool[P+1]
    noise_release: np.ndarray  # bool[P+1]


def compile_tables(profile: str, names: tuple[str, ...] = PRIMITIVES) -> ProfileTables:
    """The rows of ``profile`` as arrays. The check axis has the width of the longest row of *every* profile,
    so the tables of all profiles have one shape and one compiled runner serves them all."""
    rows = [profiles.semantics(profile, p) for p in names] + [profiles.UNKNOWN]
    k = max(1, max(len(profiles.semantics(q, p).checks) for q in profiles.PROFILES for p in names))
    checks = np.full((len(rows), k), -1, np.int32)
    codes = np.zeros((len(rows), k), np.int32)
    release = np.zeros((len(rows), k), bool)
    for i, r in enumerate(rows):
        for j, (c, on_fail) in enumerate(r.checks):
            checks[i, j], codes[i, j], release[i, j] = CHECK_INDEX[c], profiles.CHECKS[c][0], on_fail == "release"
    effect = np.array([EFFECT_PARAMS[r.effect] for r in rows], np.int32)
    return ProfileTables(checks, codes, release, effect, np.array([r.retarget_held for r in rows]),
                         np.array([r.on_noise == "release" for r in rows]))


def _materialize(fn):
    """``fn()`` computed as the body of a one-iteration while loop: a fusion boundary. The :class:`_Edit` arrays
    (bool[NB, O]) come out of long select chains; fused into the pass over bool[NB, O, O] that applies them,
    XLA recomputes those chains for every element of the relation tensor (about 400 operations per element,
    ~100x the cost of the pass itself on CPU)."""
    init = jax.eval_shape(fn)
    init = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), init)
    return jax.lax.while_loop(lambda c: c[1], lambda c: (fn(), jnp.zeros((), bool)), (init, jnp.ones((), bool)))[0]


def step_with(state: WorldState, primitive, args, key, st: WorldStatics, tb: ProfileTables, probs):
    """One primitive execution with every table a (possibly traced) argument, so one compiled program
    serves every task and profile: ``-> (state, status, code)``. ``probs``: float32[P+1] noise per row, or an
    outcome model's table (:class:`mjx_world.outcomes.OutcomeTable`: per-step probabilities from the target's
    properties and the state; a *silent* row reports SUCCESS and leaves the object released: drift).

    The outcomes (effect / release on failure / unchanged) are chosen on the small fields and on the
    :class:`_Edit` of the relations; the relation tensor is written once."""
    n = tb.retarget.shape[0] - 1
    row = jnp.where((primitive >= 0) & (primitive < n), primitive, n)
    arg = jnp.asarray(args, jnp.int32)[0]
    t = jnp.where(jnp.asarray(tb.retarget)[row] & (arg == state.held) & (arg >= 0) & (state.agent_near >= 0),
                  state.agent_near, arg)
    psets = particle_sets(state, st, t, jnp.asarray(tb.effect)[row, 2])          # once for checks and effect
    oks_all = _all_checks(state, st, t, arg, psets=psets)                          # bool[NC]
    idx = jnp.asarray(tb.checks)[row]                                              # int32[K]
    oks = jnp.where(idx >= 0, oks_all[jnp.clip(idx, 0)], True)                     # bool[K]
    ok = jnp.all(oks)
    first = jnp.argmin(oks)
    if hasattr(probs, "prob"):      # an outcome model's table (mjx_world.outcomes.OutcomeTable)
        active, p, silent = probs.active, lambda: probs.prob(state, st, row, t), probs.silent_row(row)
    else:                           # uniform noise: float32[P+1]
        probs = jnp.asarray(probs)
        active, p, silent = jnp.any(probs > 0), lambda: probs[row], jnp.zeros((), bool)
    # without noise (all probabilities 0, uniform < 0 never holds) skip the draw; a real branch whenever the
    # table is not batched (the episode runner), else both sides are computed and selected
    noisy = jax.lax.cond(active, lambda k: jax.random.uniform(k) < p(), lambda k: jnp.zeros((), bool), key)
    # a silent modelled failure (drift) reports success and leaves the object released where it fell
    drift = noisy & silent
    done_s, done_e = _effect_parts(state, st, t, jnp.asarray(tb.effect)[row], psets)
    rel_s, rel_e = _release(state, st)
    fail_release = jnp.where(ok, noisy & (jnp.asarray(tb.noise_release)[row] | drift),
                             jnp.asarray(tb.release)[row, first])
    apply = ok & ~noisy
    small = _select_small(apply, done_s, _select_small(fail_release, rel_s, state))
    edit = _materialize(lambda: _select(apply, done_e, _select(fail_release, rel_e, _edit(state.capacity))))
    out = small.replace(binary=_apply_edit(state.binary, edit))
    b, u, pose = _after_step(st, out.present, out.binary, out.unary, out.pose)    # sources, washers, recipes
    out = out.replace(binary=b, unary=u, pose=pose)
    code = jnp.where(ok, jnp.where(noisy & ~drift, F.NOISE, F.NONE),
                     jnp.asarray(tb.codes)[row, first]).astype(jnp.int32)
    status = jnp.where(code == F.NONE, S.SUCCESS, S.FAILURE).astype(jnp.int32)
    return out, status, code


def _after_step(st: WorldStatics, present, binary, unary, pose):
    """What the world does by itself after a primitive: heat sources and sinks act (:mod:`mjx_world.thermal`),
    running particle sources fill what is in them, washers and dryers run (:mod:`mjx_world.particles`), and
    the task's transition rules fire (:mod:`mjx_world.transitions`). Skipped at trace time for a task without
    any (``st.dynamic``, static); otherwise each pass skips itself when its own tables are empty."""
    if not st.dynamic:
        return binary, unary, pose
    pt = st.particles
    u = TH.settle(st.thermal, present, binary, unary)
    u = FI.ignite(st.fire, st.thermal, present, binary, u)      # hook (cover): fires start and spread
    b = P.fill_from_sources(pt, st.fillable, present, binary, u, _INSIDE, _FILLED, _CONTAINS, _TOGGLED)
    b, u = P.launder(pt, present, b, u, _TOGGLED, st.particle_remover, UNARY_SLOT["real"], _FUTURE)
    b1, u1, pose = TR.fire(st.transitions, st.thermal, present, b, u, pose)
    return QU.fill_by_cut(st.quantity, present, b, u, b1, u1), u1, pose   # hook (cover)


def make_step(st: WorldStatics, profile: str = "omnigibson", noise: NoiseConfig = NO_NOISE):
    """``step(state, primitive_id, args, key) -> (state, status, code)`` for a traced primitive id (ids outside
    the library, e.g. ``UNKNOWN_LEAF``, fail as ``unknown_primitive``). One fused computation for all rows."""
    tb = compile_tables(profile)
    probs = noise.table()
    return lambda state, primitive, args, key: step_with(state, primitive, args, key, st, tb, probs)


def primitive_fn(name: str, st: WorldStatics, profile: str = "omnigibson", noise: NoiseConfig = NO_NOISE):
    """The pure function of primitive ``name`` under ``profile``: ``(state, args, key) -> (state, status, code)``."""
    step = make_step(st, profile, noise)
    pid = PRIMITIVE_ID.get(name, -1)
    return lambda state, args, key: step(state, jnp.asarray(pid, jnp.int32), args, key)
