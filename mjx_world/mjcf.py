"""The MJCF text of an activity's scene (:func:`mjx_world.scene.build_scene` compiles it): slot and geometry
kinds, the house's dimensions, boxes, hollow containers, tables, walls with door gaps, the agent body.
"""
from __future__ import annotations

import math

import numpy as np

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

# Collision bits: free objects collide with everything; furniture and ground only with free objects.
_FREE_BITS = 'contype="1" conaffinity="1"'
_STATIC_BITS = 'contype="2" conaffinity="1"'
_VISUAL_BITS = 'contype="0" conaffinity="0"'

_ROOM_COLOURS = ((0.78, 0.72, 0.62), (0.62, 0.70, 0.78), (0.70, 0.78, 0.64), (0.80, 0.66, 0.66),
                 (0.72, 0.68, 0.80), (0.80, 0.78, 0.60))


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
