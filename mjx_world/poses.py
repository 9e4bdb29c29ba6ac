"""The map between a ``WorldState`` and the MJX scene's poses (:mod:`mjx_world.scene`).

Pose convention: ``WorldState.pose[i]`` is the centre of object i's bounding box (world frame, metres,
z up, floor top at z = 0); objects stay axis aligned. :func:`layout_state` derives such poses from the
symbolic relations (jittable), :func:`poses_to_data` writes them into ``mjx.Data`` (jittable),
:func:`data_to_poses` reads them back.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

import jax.numpy as jnp
import numpy as np

from mjx_world.mjcf import FLOOR, FREE, FURNITURE, NONE
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.state import WorldState
from mjx_world.quiet import import_mjx

mjx = import_mjx()   # mujoco.mjx, without its warp notice

if TYPE_CHECKING:     # the annotations only (mjx_world.scene imports this module)
    from mjx_world.scene import Scene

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
