"""Optional physics check: settle an instance's placements with ``mjx.step`` and re-check the predicates.

The symbolic relations are the hot path; this mode asks whether the poses that realise them are physically
plausible. ``settle_and_check(scene, state, n_steps)`` writes the instance into MJX data
(:func:`mjx_world.scene.poses_to_data`), evaluates the geometric predicates as placed, steps the physics
``n_steps`` (at least 1) times, reads the free bodies' poses back and evaluates them again. Everything is pure and
fixed-shape, so ``jax.jit(jax.vmap(...))`` runs many instances at once (:func:`make_settle_batch`).

Geometric predicates (axis-aligned boxes of the scene's sizes around the settled centres; rotation ignored):

* ``ontop(a, b)``: a's bottom is within [-PENETRATION_TOL, GAP_TOL] of b's top, their footprints overlap,
  and a geom of a touches a geom of b (for a floor: the ground plane, inside the floor's room);
* ``inside(a, b)``: b is a hollow container and a's centre lies within its box;
* ``nextto(a, b)``: their footprints are at most ``NEXTTO_GAP`` apart horizontally (and do not overlap),
  with overlapping height ranges;
* ``under(a, b)``: a's centre lies within b's footprint and a's top is below b's top surface (b's top minus
  its panel/slab thickness), with a not inside b.

Checked pairs: a is a present, not-held free body; b is a present body (furniture, floor or free); a != b.

Touching (:func:`contacts`): two geoms whose distance is below ``CONTACT_TOL``. MuJoCo C's ``mj_forward``
reports such contacts with their exact distance (:func:`host_contacts`; the scene's 1 cm margins make it
report pairs up to 2 cm apart). MJX's contact list is fixed-size (every candidate pair, inactive ones with a
large ``dist``) and its distances are exact for the ground plane against a box at any distance, but its
box-box collider (separating axes, then clipping the incident face) keeps only points behind the reference
face: boxes that are apart, even by 1 mm, get ``dist`` 1 whatever the margin, so a box placed 2 mm above a
table top has no MJX contact with it. Box-box pairs are therefore judged geometrically from the geoms' world
poses (:func:`box_gaps`, the largest separation along the 15 separating axes: exact for face-to-face
contact, a lower bound on the distance otherwise, <= 0 when the boxes overlap).
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from bt_compile.pytree import pytree_dataclass
from mjx_world import scene as scene_lib
from mjx_world.generator import FAST_COMPILE  # XLA options that cut mjx.step's compile time on CPU
from mjx_world.predicates import BINARY_SLOT
from mjx_world.state import WorldState
from mjx_world.quiet import import_mjx

mjx = import_mjx()   # mujoco.mjx, without its warp notice

CHECKED = ("ontop", "inside", "nextto", "under")
_CHECKED_SLOTS = np.array([BINARY_SLOT[r] for r in CHECKED])
PENETRATION_TOL = 0.02   # m an object may sink into its support and still be "on" it
GAP_TOL = 0.03           # m an object may hover above its support and still be "on" it
CONTACT_TOL = 0.01       # m: a contact with dist below this counts as touching
NEXTTO_GAP = 0.25        # m largest horizontal gap between footprints for "nextto"
DEFAULT_STEPS = 200      # 1 s at the scene's 5 ms timestep


@pytree_dataclass
class GeometricCheck:
    """Agreement of the symbolic relations with the geometry. Relation axis R = len(CHECKED) = 4."""
    geometric: jax.Array    # bool[R, O, O] predicates evaluated on the settled poses
    placed: jax.Array       # bool[R, O, O] the same on the poses as placed (before stepping)
    symbolic: jax.Array     # bool[R, O, O] state.binary of the CHECKED relations
    checked: jax.Array      # bool[O, O]    pairs the check applies to
    agree: jax.Array        # bool[R, O, O] geometric == symbolic on checked pairs (True elsewhere)
    holds: jax.Array        # bool[R, O, O] symbolic -> geometric after settling (a claim is realised)
    holds_placed: jax.Array  # bool[R, O, O] symbolic -> geometric as placed (floating / sunk placements fail)
    displacement: jax.Array  # float32[O]   how far each free body moved while settling (m)

    def relation(self, name: str) -> jax.Array:
        """bool[..., O, O] agreement of one relation."""
        return self.agree[..., CHECKED.index(name), :, :]


def contacts(scene: scene_lib.Scene, data: mjx.Data) -> tuple[jax.Array, jax.Array]:
    """(touching bool[O, O] between slots, on_ground bool[O]) of the geom poses in ``data``: MJX's contact
    list (the ground plane, and overlapping boxes) and :func:`box_gaps` for box-box pairs (module docstring)."""
    o = scene.capacity
    con = data._impl.contact
    geom_slot = jnp.asarray(np.append(scene.geom_slot, -1))
    g1, g2 = con.geom[:, 0], con.geom[:, 1]
    s1 = jnp.where(geom_slot[g1] >= 0, geom_slot[g1], o)
    s2 = jnp.where(geom_slot[g2] >= 0, geom_slot[g2], o)
    close = con.dist < CONTACT_TOL
    touch = jnp.zeros((o + 1, o + 1), bool).at[s1, s2].max(close)
    b1, b2 = box_pairs(scene)
    if b1.size:
        gap = box_gaps(scene, data.geom_xpos, data.geom_xmat)
        touch = touch.at[scene.geom_slot[b1], scene.geom_slot[b2]].max(gap < CONTACT_TOL)
    touch = (touch | touch.T)[:o, :o]
    ground = scene.ground_geom
    on_ground = jnp.zeros((o + 1,), bool)
    on_ground = on_ground.at[jnp.where(g1 == ground, s2, o)].max(close)
    on_ground = on_ground.at[jnp.where(g2 == ground, s1, o)].max(close)
    return touch, on_ground[:o]


@functools.lru_cache(maxsize=32)
def box_pairs(scene: scene_lib.Scene) -> tuple[np.ndarray, np.ndarray]:
    """(geom1 int[P], geom2 int[P]): the box geoms of different slots that can collide (their contype and
    conaffinity share a bit): the pairs :func:`box_gaps` measures. Static, per scene."""
    m = scene.model
    g = np.flatnonzero((m.geom_type == mujoco.mjtGeom.mjGEOM_BOX) & (scene.geom_slot >= 0))
    i, j = np.triu_indices(g.size, 1)
    g1, g2 = g[i], g[j]
    ct, ca = m.geom_contype, m.geom_conaffinity
    keep = (scene.geom_slot[g1] != scene.geom_slot[g2]) & (((ct[g1] & ca[g2]) | (ct[g2] & ca[g1])) != 0)
    return g1[keep], g2[keep]


def box_gaps(scene: scene_lib.Scene, geom_xpos, geom_xmat) -> jax.Array:
    """float[P]: separating-axis gap of each :func:`box_pairs` pair at the geom poses ``geom_xpos`` ([G, 3])
    and ``geom_xmat`` ([G, 3, 3] or [G, 9]): the largest separation of the two boxes' projections over their
    face normals and edge cross products. Exact for face-to-face contact (an object resting on a top), a
    lower bound on the distance otherwise; <= 0 when the boxes overlap. Pure, fixed shape."""
    g1, g2 = box_pairs(scene)
    half = jnp.asarray(scene.model.geom_size, jnp.float32)
    pos = jnp.asarray(geom_xpos)
    rot = jnp.asarray(geom_xmat).reshape(-1, 3, 3)
    a1, a2 = jnp.swapaxes(rot[g1], 1, 2), jnp.swapaxes(rot[g2], 1, 2)     # [P, 3, 3]: rows are box axes
    edge = jnp.cross(a1[:, :, None, :], a2[:, None, :, :]).reshape(-1, 9, 3)
    norm = jnp.linalg.norm(edge, axis=-1)
    valid = jnp.concatenate([jnp.ones((g1.size, 6), bool), norm > 1e-6], axis=1)   # parallel edges: no axis
    axes = jnp.concatenate([a1, a2, edge / jnp.maximum(norm, 1e-6)[..., None]], axis=1)   # [P, 15, 3]

    # elementwise products, not matmuls (which may run in reduced precision on accelerators)
    def radius(a, h):   # half extent of each box's projection on each axis: [P, 15]
        dots = jnp.sum(axes[:, :, None, :] * a[:, None, :, :], axis=-1)        # [P, 15, 3]
        return jnp.sum(h[:, None, :] * jnp.abs(dots), axis=-1)

    centre = jnp.abs(jnp.sum(axes * (pos[g2] - pos[g1])[:, None, :], axis=-1))
    sep = centre - radius(a1, half[g1]) - radius(a2, half[g2])
    return jnp.max(jnp.where(valid, sep, -jnp.inf), axis=1)


def host_contacts(scene: scene_lib.Scene, data) -> tuple[np.ndarray, np.ndarray]:
    """:func:`contacts` from MuJoCo's C ``MjData`` after ``mj_forward`` (the reference the MJX one is tested
    against, and the fast path for host-side checks)."""
    o = scene.capacity
    touch = np.zeros((o, o), bool)
    on_ground = np.zeros(o, bool)
    for c in data.contact[: data.ncon]:
        if c.dist >= CONTACT_TOL:
            continue
        g1, g2 = int(c.geom1), int(c.geom2)
        s1, s2 = scene.geom_slot[g1], scene.geom_slot[g2]
        if s1 >= 0 and s2 >= 0:
            touch[s1, s2] = touch[s2, s1] = True
        if g1 == scene.ground_geom and s2 >= 0:
            on_ground[s2] = True
        if g2 == scene.ground_geom and s1 >= 0:
            on_ground[s1] = True
    return touch, on_ground


def geometric_relations(scene: scene_lib.Scene, pose, touch, on_ground) -> jax.Array:
    """bool[4, O, O]: ontop / inside / nextto / under (:data:`CHECKED`) of the boxes centred at ``pose``
    (float32[O, 3])."""
    o = scene.capacity
    half = jnp.asarray(scene.size) / 2
    is_floor = jnp.asarray(scene.slot_kind == scene_lib.FLOOR)
    lo, hi = pose - half, pose + half
    a_bottom, b_top = lo[:, None, 2], hi[None, :, 2]
    d = jnp.abs(pose[:, None, :] - pose[None, :, :])            # [O, O, 3]
    reach = half[:, None, :] + half[None, :, :]
    overlap_xy = jnp.all(d[..., :2] < reach[..., :2], axis=-1)
    gap = a_bottom - b_top
    resting = (gap >= -PENETRATION_TOL) & (gap <= GAP_TOL)
    # floors: the ground plane at z = 0 inside the floor's room
    room = jnp.clip(jnp.asarray(scene.room_of_slot), 0, scene.room_centre.shape[0] - 1)
    centre, rhalf = jnp.asarray(scene.room_centre)[room], jnp.asarray(scene.room_half)[room]
    in_room = jnp.all(jnp.abs(pose[:, None, :2] - centre[None, :, :2]) <= rhalf[None, :, :], axis=-1)
    on_floor = (jnp.abs(lo[:, None, 2]) <= GAP_TOL) & in_room & on_ground[:, None]
    ontop = jnp.where(is_floor[None, :], on_floor, resting & overlap_xy & touch)
    hollow = jnp.asarray(scene.geom_kind == scene_lib.HOLLOW)
    inside = jnp.all(jnp.abs(pose[:, None, :] - pose[None, :, :]) <= half[None, :, :], axis=-1) & hollow[None]
    h_gap = jnp.max(d[..., :2] - reach[..., :2], axis=-1)
    z_overlap = d[..., 2] < reach[..., 2]
    nextto = (h_gap >= 0) & (h_gap <= NEXTTO_GAP) & z_overlap & ~is_floor[None] & ~is_floor[:, None]
    surface = b_top - jnp.asarray(scene.wall)[None, :]
    centred = jnp.all(d[..., :2] <= half[None, :, :2], axis=-1)
    under = centred & (hi[:, None, 2] <= surface + PENETRATION_TOL) & ~inside & ~is_floor[None]
    off_diag = ~jnp.eye(o, dtype=bool)
    return jnp.stack([ontop, inside, nextto, under]) & off_diag[None]


def checked_pairs(scene: scene_lib.Scene, state: WorldState) -> jax.Array:
    """bool[O, O]: pairs (a, b) the check covers (a a present, not-held free body; b a present body)."""
    o = scene.capacity
    kind = jnp.asarray(scene.slot_kind)
    shown = scene_lib.visible(scene, state)
    a_ok = shown & (kind == scene_lib.FREE) & (jnp.arange(o) != state.held)
    b_ok = shown & (kind != scene_lib.AGENT)
    return a_ok[:, None] & b_ok[None, :] & ~jnp.eye(o, dtype=bool)


def settle_and_check(scene: scene_lib.Scene, state: WorldState, n_steps: int = DEFAULT_STEPS
                     ) -> tuple[WorldState, GeometricCheck]:
    """Settle ``state``'s placements for ``n_steps`` MJX steps; return the state with the settled poses and
    the :class:`GeometricCheck` of its ontop/inside/nextto relations. Pure; jit/vmap it (``n_steps`` static)."""
    m = scene.mjx_model
    o = scene.capacity
    d = scene_lib.poses_to_data(scene, state, kinematics=False)
    placed_pose = _slot_positions(scene, d, state)

    # one mjx.step graph: step i's contacts are those of the poses before it, so step 0's contacts are the
    # placed poses' and the last step's are (one 5 ms step stale) the settled ones'
    def body(i, carry):
        x, touch0, ground0 = carry
        x = mjx.step(m, x)
        touch, ground = contacts(scene, x)
        first = i == 0
        return x, jnp.where(first, touch0 | touch, touch0), jnp.where(first, ground0 | ground, ground0)

    init = (d, jnp.zeros((o, o), bool), jnp.zeros((o,), bool))
    d, touch0, ground0 = jax.lax.fori_loop(0, max(n_steps, 1), body, init)
    placed = geometric_relations(scene, placed_pose, touch0, ground0)
    settled = scene_lib.data_to_poses(scene, d, state)
    geometric = geometric_relations(scene, settled.pose, *contacts(scene, d))
    symbolic = state.binary[_CHECKED_SLOTS]
    checked = checked_pairs(scene, state)
    agree = jnp.where(checked[None], geometric == symbolic, True)
    holds = jnp.where(checked[None], ~symbolic | geometric, True)
    holds_placed = jnp.where(checked[None], ~symbolic | placed, True)
    moved = jnp.linalg.norm(settled.pose - state.pose, axis=-1)
    free = jnp.asarray(scene.slot_kind == scene_lib.FREE) & state.present
    report = GeometricCheck(geometric=geometric, placed=placed, symbolic=symbolic, checked=checked, agree=agree,
                            holds=holds, holds_placed=holds_placed,
                            displacement=jnp.where(free, moved, 0.0).astype(jnp.float32))
    return settled, report


def _slot_positions(scene, data, state):
    """float32[O, 3] the poses the data shows (the held object at the hand, others at ``state.pose``)."""
    return scene_lib.data_to_poses(scene, data, state.replace(held=jnp.asarray(-1, jnp.int32))).pose


def make_settle_batch(scene: scene_lib.Scene, n_steps: int = DEFAULT_STEPS, *, fast_compile: bool = True):
    """``fn(states) -> (states, GeometricCheck)`` over a leading instance axis: ``jit(vmap(settle_and_check))``.

    ``fast_compile`` lowers XLA's CPU optimisation level (compiling ``mjx.step`` otherwise takes minutes on a
    small CPU); the function compiles on first call for a batch shape."""
    fn = jax.jit(jax.vmap(functools.partial(settle_and_check, scene, n_steps=n_steps)))
    if not fast_compile:
        return fn
    compiled = {}

    def run(states: WorldState):
        shapes = jax.tree_util.tree_map(lambda x: (x.shape, x.dtype), states)
        key = str(shapes)
        if key not in compiled:
            compiled[key] = fn.lower(states).compile(compiler_options=FAST_COMPILE)
        return compiled[key](states)

    return run
