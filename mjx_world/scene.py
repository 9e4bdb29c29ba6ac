"""The MJCF scene of an activity ("MJX is the world's body") and the map from a ``WorldState`` to MJX data.

``build_scene(task) -> Scene`` lays the activity's rooms out in a row along +x (one floor tile, four walls
with door gaps each), puts its furniture (``task.is_fixed``) on a grid in its ``inroom`` room, and gives every
other rigid object a free body, all with bddl's bounding-box sizes (:mod:`mjx_world.sizes`). As in MJX, the
``Scene`` is static (Python/numpy, built once per task) and the ``mjx.Data`` is dynamic:

* furniture and the agent are **mocap** bodies, so an instance can move them without a new model;
* movable objects are **free** bodies (``qpos`` = position + quaternion), the physics ``settle`` steps;
* floors are static geoms; one infinite ground plane (collision only, geom group 3) carries everything;
* containers (objects something can be ``inside``: openable/fillable, or named so in init/goal) are
  hollow boxes open at the top, or at the front (-y) for openable furniture; openable ones have a door/lid
  (a visual-only mocap body) shown while the container is not ``open``;
* tables/desks are a top slab on four legs, so ``under`` has room;
* the agent carries the ``robot`` camera (1.5 m high, 35 degrees down, turned to face its target as the
  thesis' R1 base does); ``overview`` looks down on the whole house.

Contact margin: the MJCF's geoms have ``margin`` 1 cm so that MuJoCo C's ``mj_forward`` (``Scene.model``)
reports near contacts (a pair up to 2 cm apart, with its exact distance) for the host-side geometric checks.
The stepped model ``Scene.mjx_model`` is :func:`physics_model` of it, with margin 0: in this MuJoCo (4.0.1)
and MJX (3.17) a contact's ``includemargin`` is the *sum* of its geoms' margins and ``gap`` is not
subtracted (MJX never reads ``geom_gap``; C's ``mj_forward`` gives the same), so with 1 cm margins every
contact within 2 cm is active and the solver drives its distance to 2 cm: resting bodies would float 2 cm
above their supports, and a box-box contact (which MJX only reports once the boxes overlap) would launch
the upper box. MJX computes every candidate pair's distance whatever the margin, so margin 0 loses it nothing.

Pose convention: ``WorldState.pose[i]`` is the centre of object i's bounding box (world frame, metres,
z up, floor top at z = 0); objects stay axis aligned. :func:`layout_state` derives such poses from the
symbolic relations (jittable), :func:`poses_to_data` writes them into ``mjx.Data`` (jittable).
"""
from __future__ import annotations

import copy
import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from mjx_world import bddl_io, sizes
from mjx_world import generator as gen
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.state import WorldState
from mjx_world.quiet import import_mjx

mjx = import_mjx()   # mujoco.mjx, without its warp notice

# Slot kinds.
NONE, FREE, FURNITURE, FLOOR, AGENT = 0, 1, 2, 3, 4
# Geometry kinds.
SOLID, HOLLOW, TABLE = 0, 1, 2

WALL_HEIGHT = 2.5        # m
WALL_THICKNESS = 0.1     # m
FLOOR_THICKNESS = 0.05   # m (visual tile; the collision floor is the ground plane at z = 0)
DOOR_GAP = 1.2           # m, doorway between neighbouring rooms
AISLE = 1.4              # m of free floor around each piece of furniture
MIN_ROOM = 5.0           # m, smallest room side
CAMERA_HEIGHT = 1.5      # m above the floor
CAMERA_PITCH = 35.0      # degrees below horizontal
HAND_OFFSET = (0.45, 0.0, 0.9)   # held object relative to the agent base, in the agent's heading frame
APPROACH = 0.9           # m between the agent's base and the face of its target (layout_state)
HIDDEN_X = -200.0        # absent objects are parked on the ground plane far out of view
FLOOR_GAP = 0.4          # m between loose objects standing in a row on a room's floor
FLOOR_ROW = 1.0          # m between such rows

# Layout relations, highest priority first: an object takes its pose from the first one that holds.
LAYOUT_RELATIONS = ("inside", "ontop", "overlaid", "draped", "under", "nextto", "attached", "touching")
_REL_SLOTS = np.array([BINARY_SLOT[r] for r in LAYOUT_RELATIONS])
_R_INSIDE, _R_ONTOP, _R_UNDER, _R_NEXTTO = 0, 1, 4, 5
_OPEN = UNARY_SLOT["open"]

# Collision bits: free objects collide with everything; furniture and ground only with free objects.
_FREE_BITS = 'contype="1" conaffinity="1"'
_STATIC_BITS = 'contype="2" conaffinity="1"'
_VISUAL_BITS = 'contype="0" conaffinity="0"'

_ROOM_COLOURS = ((0.78, 0.72, 0.62), (0.62, 0.70, 0.78), (0.70, 0.78, 0.64), (0.80, 0.66, 0.66),
                 (0.72, 0.68, 0.80), (0.80, 0.78, 0.60))


@dataclasses.dataclass(frozen=True, eq=False)
class Scene:
    """Static scene of one task (never traced). Per-slot arrays have length O = ``task.capacity``.

    Equality/hash are by identity, so a Scene can be a static argument or a closure constant.
    """
    task: object                 # the TaskSpec it was built from
    mjcf_xml: str
    model: mujoco.MjModel        # MuJoCo C model (1 cm geom margins: near contacts for host-side checks)
    mjx_model: mjx.Model         # the stepped MJX model: physics_model(model) (margins 0)
    body_of_slot: np.ndarray     # int32[O]  body id of each slot (-1: no body: substance / padding)
    slot_kind: np.ndarray        # int32[O]  NONE / FREE / FURNITURE / FLOOR / AGENT
    geom_kind: np.ndarray        # int32[O]  SOLID / HOLLOW / TABLE
    size: np.ndarray             # float32[O, 3] full bounding-box extents (m)
    wall: np.ndarray             # float32[O] panel thickness of hollow containers / table tops (m)
    home: np.ndarray             # float32[O, 3] build-time centre of furniture and floors
    room_of_slot: np.ndarray     # int32[O]  build-time room of each slot (-1: none)
    room_centre: np.ndarray      # float32[R, 3]
    room_half: np.ndarray        # float32[R, 2] half extents (x, y) of each room's floor
    floor_of_room: np.ndarray    # int32[R]  the floor slot of each room (-1: none)
    qpos_adr: np.ndarray         # int32[O]  free joint qpos address (-1 unless FREE)
    mocap_of_slot: np.ndarray    # int32[O]  mocap index of furniture / agent (-1 otherwise)
    door_mocap: np.ndarray       # int32[O]  mocap index of a container's door/lid (-1: none)
    door_offset: np.ndarray      # float32[O, 3] door/lid centre relative to the container centre
    hidden: np.ndarray           # float32[O, 3] parking spot of each slot when absent
    geom_slot: np.ndarray        # int32[ngeom] slot owning each geom (-1: world / walls / doors)
    ground_geom: int             # geom id of the ground plane
    agent_slot: int              # slot of the agent (-1 if the task has none)
    agent_mocap: int             # mocap index of the agent body
    data0: mjx.Data = dataclasses.field(repr=False, default=None)   # mjx.make_data(mjx_model)

    __hash__ = object.__hash__

    @property
    def capacity(self) -> int:
        return int(self.size.shape[0])

    @property
    def open_top(self) -> np.ndarray:
        """bool[O]: hollow containers open at the top (openable furniture opens at the front instead)."""
        openable = np.asarray(self.task.abilities.get("openable", np.zeros(self.capacity, bool)), bool)
        return (self.geom_kind == HOLLOW) & ~((self.slot_kind == FURNITURE) & openable)

    def slots(self, kind: int) -> np.ndarray:
        """int[k]: the slots of one slot kind."""
        return np.flatnonzero(self.slot_kind == kind)


# ------------------------------------------------------------------------------------------- task analysis
def _init_room(task) -> np.ndarray:
    """int32[O]: the first ``inroom`` room of each slot in the init (-1 if none)."""
    room = np.full(task.capacity, -1, np.int32)
    for lit in task.init:
        if lit.pred == "inroom" and lit.positive and room[lit.args[0]] < 0:
            room[lit.args[0]] = lit.args[1]
    return room


def _atoms(expr):
    """Yield (atom, {var: type}) for every atom of a goal expression."""
    def walk(e, env):
        if isinstance(e, bddl_io.Atom):
            yield e, env
        elif isinstance(e, (bddl_io.And, bddl_io.Or)):
            for c in e.children:
                yield from walk(c, env)
        elif isinstance(e, bddl_io.Not):
            yield from walk(e.child, env)
        elif isinstance(e, bddl_io.Imply):
            yield from walk(e.antecedent, env)
            yield from walk(e.consequent, env)
        elif isinstance(e, bddl_io.Quant):
            yield from walk(e.body, {**env, e.var: e.type})
        elif isinstance(e, bddl_io.Pairs):
            yield from walk(e.body, {**env, e.var1: e.type1, e.var2: e.type2})
    yield from walk(expr, {})


def container_mask(task) -> np.ndarray:
    """bool[O]: slots that must be hollow: openable/fillable by bddl, or the container of an ``inside``
    literal of the init or an ``inside``/``filled``/``contains`` atom of the goal."""
    o = task.capacity
    mask = np.zeros(o, bool)
    for ab in ("openable", "fillable"):
        if ab in task.abilities:
            mask |= np.asarray(task.abilities[ab], bool)
    for lit in task.init:
        if lit.pred == "inside" and lit.positive:
            mask[lit.args[1]] = True
    for atom, env in _atoms(task.goal):
        if atom.pred == "inside" and len(atom.args) == 2:
            arg = atom.args[1]
            if isinstance(arg, bddl_io.Const):
                mask[arg.slot] = True
            elif arg.name in env:
                mask |= task.domain(env[arg.name])
    used = np.array([bool(n) for n in task.object_names])
    return mask & used & ~np.asarray(task.is_substance, bool) & ~np.asarray(task.is_agent, bool)


def _is_floor(task) -> np.ndarray:
    return np.array([bool(s) and s.split(".")[0] == "floor" for s in task.synsets], bool)


def _is_table(category: str) -> bool:
    return "table" in category or "desk" in category


# ------------------------------------------------------------------------------------------- MJCF pieces
def _f(*v) -> str:
    return " ".join(f"{x:.4f}" for x in v)


def _box(name, pos, half, rgba, bits, group=0) -> str:
    return (f'<geom name="{name}" type="box" pos="{_f(*pos)}" size="{_f(*half)}" rgba="{_f(*rgba)}" '
            f'{bits} group="{group}"/>')


def _panel_geoms(prefix, ext, t, open_face, rgba, bits) -> list[str]:
    """Geoms of a hollow box of full extents ``ext`` with panel thickness ``t``, open at ``open_face``."""
    x, y, z = (e / 2 for e in ext)
    panels = {
        "bottom": ((0, 0, -z + t / 2), (x, y, t / 2)),
        "top": ((0, 0, z - t / 2), (x, y, t / 2)),
        "back": ((0, y - t / 2, 0), (x, t / 2, z)),
        "front": ((0, -y + t / 2, 0), (x, t / 2, z)),
        "left": ((-x + t / 2, 0, 0), (t / 2, y, z)),
        "right": ((x - t / 2, 0, 0), (t / 2, y, z)),
    }
    return [_box(f"{prefix}_{k}", p, h, rgba, bits) for k, (p, h) in panels.items() if k != open_face]


def _table_geoms(prefix, ext, t, rgba, bits) -> list[str]:
    x, y, z = (e / 2 for e in ext)
    leg = min(0.03, x / 4, y / 4)
    out = [_box(f"{prefix}_top", (0, 0, z - t / 2), (x, y, t / 2), rgba, bits)]
    for k, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        out.append(_box(f"{prefix}_leg{k}", (sx * (x - leg), sy * (y - leg), -t / 2), (leg, leg, z - t / 2),
                        rgba, bits))
    return out


def _colour(i: int, fixed: bool) -> tuple:
    """A stable, distinguishable colour per slot (golden-ratio hues; furniture darker and greyer)."""
    h = (i * 0.618033988749895) % 1.0
    s, v = (0.35, 0.55) if fixed else (0.75, 0.9)
    k = int(h * 6)
    f = h * 6 - k
    p, q, tt = v * (1 - s), v * (1 - f * s), v * (1 - (1 - f) * s)
    r, g, b = [(v, tt, p), (q, v, p), (p, v, tt), (p, q, v), (tt, p, v), (v, p, q)][k % 6]
    return (r, g, b, 1.0)


def _grid_layout(extents: list[np.ndarray]) -> tuple[list[tuple[float, float]], float, float]:
    """Centres (x, y) of furniture on a grid in a room with origin at its min corner, and the room size."""
    n = len(extents)
    if n == 0:
        return [], MIN_ROOM, MIN_ROOM
    cell = max(max(float(e[0]), float(e[1])) for e in extents) + AISLE
    cols = math.ceil(math.sqrt(n))
    rows = math.ceil(n / cols)
    width, depth = max(MIN_ROOM, cols * cell), max(MIN_ROOM, rows * cell + AISLE)
    # furniture stands toward the back (+y) of its cell row; the front aisle is where the agent walks
    ox, oy = (width - cols * cell) / 2, depth - rows * cell
    return [(ox + (k % cols + 0.5) * cell, oy + (k // cols + 0.5) * cell) for k in range(n)], width, depth


# ------------------------------------------------------------------------------------------- build
@functools.lru_cache(maxsize=32)
@functools.lru_cache(maxsize=32)
def build_scene(task) -> Scene:
    """The MJCF scene of ``task`` (a ``TaskSpec``), compiled to ``mujoco.MjModel`` and ``mjx.Model`` (cached
    per task: a Scene is static)."""
    o = task.capacity
    ext, _ = sizes.slot_extents(task)
    used = np.array([bool(n) for n in task.object_names])
    is_agent = np.asarray(task.is_agent, bool)
    is_floor = _is_floor(task) & used
    is_fixed = np.asarray(task.is_fixed, bool) & used & ~is_floor & ~is_agent
    is_sub = np.asarray(task.is_substance, bool)
    container = container_mask(task)
    openable = np.asarray(task.abilities.get("openable", np.zeros(o, bool)), bool)
    init_room = _init_room(task)
    n_rooms = max(1, len(task.rooms))

    kind = np.full(o, NONE, np.int32)
    kind[used & ~is_sub] = FREE
    kind[is_fixed & ~is_sub] = FURNITURE
    kind[is_floor] = FLOOR
    kind[is_agent] = AGENT
    gkind = np.full(o, SOLID, np.int32)
    gkind[container & (kind != FLOOR)] = HOLLOW
    for i in range(o):
        if kind[i] == FURNITURE and gkind[i] == SOLID and _is_table(task.categories[i]):
            gkind[i] = TABLE
    wall = np.where(gkind == HOLLOW, np.clip(0.08 * ext.min(axis=1), 0.006, 0.04),
                    np.where(gkind == TABLE, np.clip(0.08 * ext[:, 2], 0.02, 0.05), 0.0)).astype(np.float32)
    room_of = np.where(init_room >= 0, init_room, 0).astype(np.int32)
    room_of[kind == NONE] = -1

    # rooms in a row along +x, furniture on a grid in each
    home = np.zeros((o, 3), np.float32)
    room_min = np.zeros((n_rooms, 2), np.float32)
    room_size = np.zeros((n_rooms, 2), np.float32)
    x0 = 0.0
    for r in range(n_rooms):
        members = [i for i in range(o) if kind[i] == FURNITURE and room_of[i] == r]
        centres, width, depth = _grid_layout([ext[i] for i in members])
        for i, (cx, cy) in zip(members, centres):
            home[i] = (x0 + cx, cy, ext[i, 2] / 2)
        room_min[r], room_size[r] = (x0, 0.0), (width, depth)
        x0 += width
    room_centre = np.concatenate([room_min + room_size / 2, np.zeros((n_rooms, 1), np.float32)], axis=1)
    floor_of_room = np.full(n_rooms, -1, np.int32)
    for i in np.flatnonzero(kind == FLOOR):
        r = room_of[i]
        if floor_of_room[r] < 0:
            floor_of_room[r] = i
        ext[i] = (room_size[r, 0], room_size[r, 1], FLOOR_THICKNESS)
        home[i] = (room_centre[r, 0], room_centre[r, 1], -FLOOR_THICKNESS / 2)
    hidden = np.stack([HIDDEN_X - 3.0 * np.arange(o), np.full(o, -200.0), ext[:, 2] / 2 + 0.001],
                      axis=1).astype(np.float32)
    house_w, house_d = float(x0), float(room_size[:, 1].max())

    xml, names = _mjcf(task, kind, gkind, ext, wall, home, hidden, openable, room_min, room_size,
                       house_w, house_d)
    model = mujoco.MjModel.from_xml_string(xml)
    body_of_slot = np.full(o, -1, np.int32)
    qpos_adr = np.full(o, -1, np.int32)
    mocap_of_slot = np.full(o, -1, np.int32)
    door_mocap = np.full(o, -1, np.int32)
    door_offset = np.zeros((o, 3), np.float32)
    geom_slot = np.full(model.ngeom, -1, np.int32)
    for i in range(o):
        if kind[i] == NONE:
            continue
        body_name = {FLOOR: f"floor_room{room_of[i]}", AGENT: "agent"}.get(int(kind[i]), names[i])
        b = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name)
        body_of_slot[i] = b
        geom_slot[model.geom_bodyid == b] = i
        if kind[i] == FREE:
            qpos_adr[i] = model.jnt_qposadr[model.body_jntadr[b]]
        elif kind[i] in (FURNITURE, AGENT):
            mocap_of_slot[i] = model.body_mocapid[b]
        d = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"door{i}")
        if d >= 0:
            door_mocap[i] = model.body_mocapid[d]
            door_offset[i] = _door_offset(kind[i], ext[i], wall[i])
    agent_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "agent")
    agent_slots = np.flatnonzero(kind == AGENT)
    mjx_model = mjx.put_model(physics_model(model))
    return Scene(
        task=task, mjcf_xml=xml, model=model, mjx_model=mjx_model, body_of_slot=body_of_slot, slot_kind=kind,
        geom_kind=gkind, size=ext.astype(np.float32), wall=wall, home=home, room_of_slot=room_of,
        room_centre=room_centre.astype(np.float32), room_half=(room_size / 2).astype(np.float32),
        floor_of_room=floor_of_room, qpos_adr=qpos_adr, mocap_of_slot=mocap_of_slot, door_mocap=door_mocap,
        door_offset=door_offset, hidden=hidden, geom_slot=geom_slot,
        ground_geom=mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ground"),
        agent_slot=int(agent_slots[0]) if agent_slots.size else -1,
        agent_mocap=int(model.body_mocapid[agent_body]), data0=mjx.make_data(mjx_model),
    )


def physics_model(model: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of ``model`` for stepping: every geom's contact margin 0, so contacts act only on touching or
    overlapping geoms (a margin makes MuJoCo/MJX hold bodies that far off their supports; module docstring)."""
    phys = copy.copy(model)
    phys.geom_margin[:] = 0.0
    return phys


def _door_offset(kind: int, ext: np.ndarray, t: float) -> tuple:
    if kind == FURNITURE:
        return (0.0, -(ext[1] / 2 - t / 2), 0.0)     # a front door
    return (0.0, 0.0, ext[2] / 2 - t / 2)            # a lid


def _mjcf(task, kind, gkind, ext, wall, home, hidden, openable, room_min, room_size, house_w, house_d):
    """The MJCF text and the body name of each slot."""
    o = task.capacity
    names = [f"s{i}" for i in range(o)]
    world: list[str] = []
    rooms = task.rooms or ("room",)
    world.append(f'<geom name="ground" type="plane" size="0 0 1" {_STATIC_BITS} group="3" rgba="0 0 0 0"/>')
    for r, (mn, sz) in enumerate(zip(room_min, room_size)):
        c = _ROOM_COLOURS[r % len(_ROOM_COLOURS)]
        cx, cy = mn + sz / 2
        world.append(f'<body name="floor_room{r}" pos="{_f(cx, cy, -FLOOR_THICKNESS / 2)}">'
                     + _box(f"floor{r}", (0, 0, 0), (sz[0] / 2, sz[1] / 2, FLOOR_THICKNESS / 2),
                            (*c, 1), _VISUAL_BITS) + "</body>")
        world.extend(_walls(r, mn, sz, len(room_min)))
        world.append(f'<!-- room {r}: {rooms[r] if r < len(rooms) else "room"} -->')
    for i in range(o):
        if kind[i] in (NONE, FLOOR, AGENT):
            continue
        rgba = _colour(i, kind[i] == FURNITURE)
        bits = _FREE_BITS if kind[i] == FREE else _STATIC_BITS
        t = float(wall[i])
        if gkind[i] == HOLLOW:
            open_face = "front" if (kind[i] == FURNITURE and openable[i]) else "top"
            geoms = _panel_geoms(names[i], ext[i], t, open_face, rgba, bits)
        elif gkind[i] == TABLE:
            geoms = _table_geoms(names[i], ext[i], t, rgba, bits)
        else:
            geoms = [_box(f"{names[i]}_box", (0, 0, 0), ext[i] / 2, rgba, bits)]
        pos = home[i] if kind[i] == FURNITURE else hidden[i]
        head = (f'<body name="{names[i]}" pos="{_f(*pos)}"' + (' mocap="true">' if kind[i] == FURNITURE else ">")
                + (f'<freejoint name="{names[i]}_joint"/>' if kind[i] == FREE else ""))
        world.append(f"<!-- slot {i}: {task.object_names[i]} ({task.categories[i]}) -->")
        world.append(head + "".join(geoms) + "</body>")
        if gkind[i] == HOLLOW and openable[i]:
            off = np.asarray(_door_offset(kind[i], ext[i], t))
            half = (ext[i, 0] / 2, t / 2, ext[i, 2] / 2) if kind[i] == FURNITURE else \
                (ext[i, 0] / 2, ext[i, 1] / 2, t / 2)
            door_rgba = tuple(0.85 * c for c in rgba[:3]) + (1.0,)
            world.append(f'<body name="door{i}" mocap="true" pos="{_f(*(hidden[i] + off))}">'
                         + _box(f"door{i}_panel", (0, 0, 0), half, door_rgba, _VISUAL_BITS) + "</body>")
    world.append(_agent_body())
    cx, cy = house_w / 2, house_d / 2
    span = max(house_w, house_d)
    world.append(f'<camera name="overview" pos="{_f(cx, cy - 0.55 * span, 0.95 * span)}" '
                 f'xyaxes="1 0 0 0 0.8660 0.5"/>')
    body = "\n    ".join(world)
    xml = f"""<mujoco model="{task.activity}">
  <compiler angle="degree"/>
  <option timestep="0.005" iterations="6" ls_iterations="6" cone="pyramidal"/>
  <statistic extent="{max(10.0, span):.2f}" center="{_f(cx, cy, 1.0)}"/>
  <visual>
    <global offwidth="1280" offheight="960" fovy="60"/>
    <map znear="0.02" zfar="3"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5" specular="0.1 0.1 0.1"/>
  </visual>
  <default><geom density="300" friction="1 0.01 0.001" solref="0.01 1" margin="0.01"/></default>
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.75 0.82 0.9" rgb2="0.35 0.4 0.5"
             width="64" height="64"/>
  </asset>
  <worldbody>
    <light name="sun" directional="true" pos="{_f(cx, cy, 10)}" dir="0.2 0.3 -1" diffuse="0.6 0.6 0.6"
           castshadow="false"/>
    {body}
  </worldbody>
</mujoco>
"""
    return xml, names


def _walls(r, mn, sz, n_rooms) -> list[str]:
    """Four walls of room r (visual only); shared walls (x sides) have a doorway in the middle."""
    x0, y0 = float(mn[0]), float(mn[1])
    w, d = float(sz[0]), float(sz[1])
    h, t = WALL_HEIGHT / 2, WALL_THICKNESS / 2
    rgba = (0.92, 0.91, 0.88, 1.0)
    out = [_box(f"wall{r}_back", (x0 + w / 2, y0 + d, h), (w / 2, t, h), rgba, _VISUAL_BITS)]
    # the front wall (-y) is low so the overview camera sees in
    out.append(_box(f"wall{r}_front", (x0 + w / 2, y0, 0.15), (w / 2, t, 0.15), rgba, _VISUAL_BITS))
    for side, x in (("left", x0), ("right", x0 + w)):
        inner = (side == "left" and r > 0) or (side == "right" and r < n_rooms - 1)
        if inner:
            seg = (d - DOOR_GAP) / 2
            out.append(_box(f"wall{r}_{side}_a", (x, y0 + seg / 2, h), (t, seg / 2, h), rgba, _VISUAL_BITS))
            out.append(_box(f"wall{r}_{side}_b", (x, y0 + d - seg / 2, h), (t, seg / 2, h), rgba, _VISUAL_BITS))
        else:
            out.append(_box(f"wall{r}_{side}", (x, y0 + d / 2, h), (t, d / 2, h), rgba, _VISUAL_BITS))
    return out


def _agent_body() -> str:
    a = math.radians(CAMERA_PITCH)
    # camera -z looks along the body's +x, pitched down by CAMERA_PITCH
    cam = f'xyaxes="0 -1 0 {math.sin(a):.4f} 0 {math.cos(a):.4f}"'
    return (f'<body name="agent" mocap="true" pos="0 0 0">'
            f'<geom name="agent_base" type="cylinder" size="0.25 0.2" pos="0 0 0.2" rgba="0.25 0.25 0.3 1" '
            f'{_VISUAL_BITS}/>'
            f'<geom name="agent_torso" type="box" size="0.1 0.15 0.5" pos="0 0 0.9" rgba="0.85 0.85 0.9 1" '
            f'{_VISUAL_BITS} group="1"/>'
            f'<camera name="robot" pos="0.15 0 {CAMERA_HEIGHT}" {cam}/></body>')


# ------------------------------------------------------------------------------------------- poses
def _agent_yaw(scene: Scene, state: WorldState, pose):
    """float32[]: heading of the agent, facing ``agent_near`` (or its room's centre when it has none)."""
    o = scene.capacity
    near = state.agent_near
    room = jnp.clip(state.agent_room, 0, scene.room_centre.shape[0] - 1)
    target = jnp.where(near >= 0, pose[jnp.clip(near, 0, o - 1)], jnp.asarray(scene.room_centre)[room])
    d = target[:2] - state.agent_pos[:2]
    return jnp.where(jnp.sum(d * d) > 1e-8, jnp.arctan2(d[1], d[0]), jnp.pi / 2)


def hand_position(scene: Scene, state: WorldState, pose=None):
    """float32[3]: where a held object's centre is (in front of the agent at hand height)."""
    yaw = _agent_yaw(scene, state, state.pose if pose is None else pose)
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    dx, dy, dz = HAND_OFFSET
    return jnp.stack([state.agent_pos[0] + c * dx - s * dy, state.agent_pos[1] + s * dx + c * dy,
                      jnp.asarray(dz, jnp.float32)])


def _relation_parent(scene: Scene, state: WorldState):
    """Per slot: (has a layout relation, relation index in LAYOUT_RELATIONS, parent slot)."""
    o = scene.capacity
    present = state.present
    rel = state.binary[_REL_SLOTS] & present[None, None, :] & ~jnp.eye(o, dtype=bool)[None]   # [K, O, O]
    has_k = jnp.any(rel, axis=2)                       # [K, O]
    has = jnp.any(has_k, axis=0)                       # [O]
    k = jnp.argmax(has_k, axis=0)                      # first (highest-priority) relation
    parent = jnp.argmax(rel[k, jnp.arange(o)], axis=1)  # first parent of that relation
    return has, k, parent


def layout_state(scene: Scene, state: WorldState, *, place_agent: bool = True, passes: int = 4) -> WorldState:
    """A copy of ``state`` whose poses realise its symbolic relations in ``scene`` (pure, jittable).

    Furniture and floors sit at their build-time homes. A movable object takes its pose from its first
    relation in :data:`LAYOUT_RELATIONS` order: ``inside`` -> on the container's inner bottom, ``ontop``
    (/overlaid/draped) -> on the support's top (on the back rim of an open-top container), ``under`` -> on the floor below the parent, ``nextto``
    (/attached/touching) -> beside the parent; siblings of one parent spread on a grid over its footprint.
    Loose objects and those ``ontop`` a floor stand in rows along the front of their room; the held object
    is at :func:`hand_position`. Stacks resolve within ``passes`` iterations. ``place_agent`` also moves the
    agent to stand ``APPROACH`` m in front (-y) of ``agent_near`` (or the front of its room).
    """
    o = scene.capacity
    size = jnp.asarray(scene.size)
    half = size / 2
    wall = jnp.asarray(scene.wall)
    kind = jnp.asarray(scene.slot_kind)
    movable = (kind == FREE) & state.present
    static = (kind == FURNITURE) | (kind == FLOOR)
    open_top = jnp.asarray(scene.open_top)
    has, k, parent = _relation_parent(scene, state)
    on_floor = (k == _R_ONTOP) & (kind[parent] == FLOOR)
    has = has & movable & ~on_floor
    loose = movable & ~has

    # sibling grid: rank of each object among those with the same (parent, relation)
    key = parent * len(LAYOUT_RELATIONS) + k
    earlier = jnp.tril(jnp.ones((o, o), bool), -1)
    same = (key[:, None] == key[None, :]) & has[:, None] & has[None, :]
    rank = jnp.sum(same & earlier, axis=1)
    count = jnp.maximum(jnp.sum(same, axis=1), 1)
    cols = jnp.ceil(jnp.sqrt(count.astype(jnp.float32)))
    rows = jnp.ceil(count / cols)
    col, row = jnp.mod(rank, cols), jnp.floor_divide(rank, cols)
    inner = size[parent, :2] - 2 * wall[parent, None]
    cell = jnp.stack([((col + 0.5) / cols - 0.5), ((row + 0.5) / rows - 0.5)], axis=1) * inner * 0.9

    # loose objects: a row along the front of their room
    n_rooms = scene.room_centre.shape[0]
    floor_room = jnp.asarray(scene.room_of_slot)[parent]
    room = jnp.where(on_floor, floor_room, jnp.where(state.room >= 0, state.room, state.agent_room))
    room = jnp.clip(room, 0, n_rooms - 1)
    same_room = (room[:, None] == room[None, :]) & loose[:, None] & loose[None, :]
    centre, rhalf = jnp.asarray(scene.room_centre), jnp.asarray(scene.room_half)
    # cumulative width of the earlier loose objects of the room, wrapped into rows of the room's width
    run = jnp.sum(jnp.where(same_room & earlier, size[None, :, 0] + FLOOR_GAP, 0.0), axis=1)
    usable = jnp.maximum(2 * rhalf[room, 0] - 2 * FLOOR_GAP, 1.0)
    row_idx = jnp.floor(run / usable)
    floor_xy = jnp.stack([centre[room, 0] - rhalf[room, 0] + FLOOR_GAP + jnp.mod(run, usable) + half[:, 0],
                          centre[room, 1] - rhalf[room, 1] + FLOOR_GAP + half[:, 1] + row_idx * FLOOR_ROW],
                         axis=1)
    floor_pos = jnp.concatenate([floor_xy, half[:, 2:3]], axis=1)

    def place(pose):
        p = pose[parent]                                # [O, 3] parent centres
        p_bottom = p[:, 2] - half[parent, 2]
        p_top = p[:, 2] + half[parent, 2]
        side = jnp.where(jnp.mod(rank, 2) == 0, 1.0, -1.0)
        beside_x = p[:, 0] + side * (half[parent, 0] + half[:, 0] + 0.1)
        beside_y = p[:, 1] + jnp.floor_divide(rank, 2) * (size[:, 1] + 0.1)
        beside_z = jnp.where(static[parent], half[:, 2], p_bottom + half[:, 2])
        z = jnp.select([k == _R_INSIDE, k < _R_UNDER, k == _R_UNDER],
                       [p_bottom + wall[parent] + half[:, 2] + 0.002, p_top + half[:, 2] + 0.002, half[:, 2]],
                       beside_z)
        # ontop an open-top container: rest on its back rim (there is no lid to stand on)
        rim_y = p[:, 1] + half[parent, 1] - wall[parent] / 2
        on_rim = ((k > _R_INSIDE) & (k < _R_UNDER) & open_top[parent])
        on_xy = jnp.where(on_rim[:, None], jnp.stack([p[:, 0] + cell[:, 0], rim_y], axis=1), p[:, :2] + cell)
        xy = jnp.where((k >= _R_NEXTTO)[:, None], jnp.stack([beside_x, beside_y], axis=1), on_xy)
        rel_pos = jnp.concatenate([xy, z[:, None]], axis=1)
        new = jnp.where(has[:, None], rel_pos, jnp.where(loose[:, None], floor_pos, pose))
        return jnp.where(static[:, None], jnp.asarray(scene.home), new)

    pose = state.pose.astype(jnp.float32)
    for _ in range(passes):
        pose = place(pose)
    agent_pos = state.agent_pos
    if place_agent:
        near = jnp.clip(state.agent_near, 0, o - 1)
        ar = jnp.clip(state.agent_room, 0, n_rooms - 1)
        front_of = pose[near] - jnp.array([0.0, 1.0, 0.0]) * (half[near, 1] + APPROACH)
        front_room = centre[ar] - jnp.array([0.0, 1.0, 0.0]) * (rhalf[ar, 1] - 1.0)
        agent_pos = jnp.where(state.agent_near >= 0, front_of, front_room) * jnp.array([1.0, 1.0, 0.0])
    agent_slot = jnp.arange(o) == scene.agent_slot
    pose = jnp.where(agent_slot[:, None], agent_pos + jnp.array([0.0, 0.0, 1.0]) * half[:, 2:3], pose)
    out = state.replace(pose=pose, agent_pos=agent_pos.astype(jnp.float32))
    held = state.held
    hand = hand_position(scene, out)
    is_held = (jnp.arange(o) == held) & (held >= 0)
    return out.replace(pose=jnp.where(is_held[:, None], hand[None, :], pose))


def visible(scene: Scene, state: WorldState):
    """bool[O]: slots that have a body and are present in this instance."""
    return state.present & jnp.asarray(scene.slot_kind != NONE)


def poses_to_data(scene: Scene, state: WorldState, data: mjx.Data | None = None, *,
                  kinematics: bool = True) -> mjx.Data:
    """``mjx.Data`` showing ``state``: free bodies and furniture at ``state.pose``, absent slots parked out
    of view, the held object in the hand, closed containers' doors shut, the agent at ``agent_pos`` facing
    its target. Velocities are zero. Pure and jittable (``scene`` is static); ``kinematics`` runs
    ``mjx.kinematics`` so body/geom poses are filled in."""
    d = scene.data0 if data is None else data
    o = scene.capacity
    show = visible(scene, state)
    is_held = (jnp.arange(o) == state.held) & (state.held >= 0)
    pose = jnp.where(is_held[:, None], hand_position(scene, state)[None, :], state.pose)
    pos = jnp.where(show[:, None], pose, jnp.asarray(scene.hidden)).astype(jnp.float32)

    qpos = d.qpos
    free = scene.slots(FREE)
    if free.size:
        adr = scene.qpos_adr[free]
        quat = jnp.tile(jnp.array([1.0, 0.0, 0.0, 0.0]), (free.size, 1))
        qpos = qpos.at[adr[:, None] + np.arange(3)].set(pos[free])
        qpos = qpos.at[adr[:, None] + np.arange(3, 7)].set(quat)
    mocap_pos, mocap_quat = d.mocap_pos, d.mocap_quat
    furn = scene.slots(FURNITURE)
    if furn.size:
        mocap_pos = mocap_pos.at[scene.mocap_of_slot[furn]].set(pos[furn])
    doors = np.flatnonzero(scene.door_mocap >= 0)
    if doors.size:
        closed = show[doors] & ~state.unary[_OPEN, doors]
        door_pos = jnp.where(closed[:, None], pos[doors] + scene.door_offset[doors],
                             jnp.asarray(scene.hidden[doors] + scene.door_offset[doors]))
        mocap_pos = mocap_pos.at[scene.door_mocap[doors]].set(door_pos)
    yaw = _agent_yaw(scene, state, state.pose)
    agent = state.agent_pos * jnp.array([1.0, 1.0, 0.0])
    mocap_pos = mocap_pos.at[scene.agent_mocap].set(agent)
    mocap_quat = mocap_quat.at[scene.agent_mocap].set(
        jnp.stack([jnp.cos(yaw / 2), 0.0 * yaw, 0.0 * yaw, jnp.sin(yaw / 2)]))
    d = d.replace(qpos=qpos, qvel=jnp.zeros_like(d.qvel), mocap_pos=mocap_pos, mocap_quat=mocap_quat)
    if kinematics:
        d = mjx.kinematics(scene.mjx_model, d)
    return d


def data_to_poses(scene: Scene, data: mjx.Data, state: WorldState) -> WorldState:
    """``state`` with free bodies' poses read back from ``data`` (present slots only; pure, jittable)."""
    free = scene.slots(FREE)
    if not free.size:
        return state
    adr = scene.qpos_adr[free]
    new = data.qpos[adr[:, None] + np.arange(3)]
    keep = ~state.present[free] | (jnp.arange(scene.capacity)[free] == state.held)
    return state.replace(pose=state.pose.at[free].set(jnp.where(keep[:, None], state.pose[free], new)))


# ------------------------------------------------------------------------------------------- instances
def initial_state(task, instance: int = 0, seed: int = 0) -> WorldState:
    """Instance ``instance`` of ``task``: ``mjx_world.generator.sample_instances(task, PRNGKey(seed), I + 1)[I]``
    (instance 0 = the canonical init)."""
    if instance == 0:
        return gen.canonical_state(task)
    batch = gen.sample_instances(task, jax.random.PRNGKey(seed), instance + 1)
    return jax.tree_util.tree_map(lambda x: x[instance], batch)


