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
symbolic relations (jittable), :func:`poses_to_data` writes them into ``mjx.Data`` (jittable); both live in
:mod:`mjx_world.poses` (re-exported here), the MJCF text in :mod:`mjx_world.mjcf`.
"""
from __future__ import annotations

import copy
import dataclasses
import functools

import jax
import mujoco
import numpy as np

from mjx_world import bddl_io, sizes
from mjx_world import generator as gen
from mjx_world.mjcf import (AGENT, FLOOR, FLOOR_THICKNESS, FREE, FURNITURE, HOLLOW, NONE, SOLID, TABLE, _door_offset,
                            _grid_layout, _mjcf)
from mjx_world.poses import HIDDEN_X, data_to_poses, hand_position, layout_state, poses_to_data, visible
from mjx_world.quiet import import_mjx
from mjx_world.state import WorldState

__all__ = ["Scene", "build_scene", "physics_model", "container_mask", "initial_state", "NONE", "FREE", "FURNITURE",
           "FLOOR", "AGENT", "SOLID", "HOLLOW", "TABLE", "layout_state", "poses_to_data", "data_to_poses", "visible",
           "hand_position"]

mjx = import_mjx()   # mujoco.mjx, without its warp notice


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


def initial_state(task, instance: int = 0, seed: int = 0) -> WorldState:
    """Instance ``instance`` of ``task``: ``mjx_world.generator.sample_instances(task, PRNGKey(seed), I + 1)[I]``
    (instance 0 = the canonical init)."""
    if instance == 0:
        return gen.canonical_state(task)
    batch = gen.sample_instances(task, jax.random.PRNGKey(seed), instance + 1)
    return jax.tree_util.tree_map(lambda x: x[instance], batch)
