"""mjx_world.settle: geometric predicates from contacts and boxes, and the optional mjx.step settle mode.

The fast tests use MuJoCo's C contacts (``mj_forward``) as the reference, MJX's collision pass alone, and C's
``mj_step`` for the margin's effect on resting bodies; the physics tests compile ``mjx.step`` (about 20 s
per scene with ``generator.FAST_COMPILE`` on a 2-core CPU, minutes without) and are marked slow."""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_world import scene as sl
from mjx_world import settle
from mjx_world.generator import canonical_state
from mjx_world import render
from mjx_world.render import host_data
from mjx_world.task import load_task

ONTOP, INSIDE, NEXTTO, UNDER = (settle.CHECKED.index(r) for r in ("ontop", "inside", "nextto", "under"))


def _radio():
    task = load_task("turning_on_radio")
    scene = sl.build_scene(task)
    layout = render._jitted(scene)[0]          # jitted once per scene (op-by-op is slower)
    state = jax.tree_util.tree_map(np.asarray, layout(jax.tree_util.tree_map(np.asarray, canonical_state(task))))
    return task, scene, state


def _relations(scene, state):
    touch, ground = settle.host_contacts(scene, host_data(scene, state))
    return touch, ground, np.asarray(settle.geometric_relations(scene, jnp.asarray(state.pose), touch, ground))


def test_contacts_and_geometry_of_a_placed_radio():
    task, scene, state = _radio()
    radio, table = task.slot("radio_receiver.n.01_1"), task.slot("table.n.02_1")
    floor = task.slot("floor.n.01_1")
    touch, ground, geo = _relations(scene, state)
    assert touch[radio, table] and touch[table, radio] and not ground[radio]   # static geoms ignore the ground
    assert geo[ONTOP, radio, table] and not geo[ONTOP, table, radio] and not geo[ONTOP, radio, floor]
    assert not geo[INSIDE, radio, table] and not geo[UNDER, radio, table]
    lifted = state.replace(pose=state.pose.copy())
    lifted.pose[radio, 2] += 0.2
    touch, _, geo = _relations(scene, lifted)
    assert not touch[radio, table] and not geo[ONTOP, radio, table]
    slid = state.replace(pose=state.pose.copy())
    slid.pose[radio, 0] += scene.size[table, 0] / 2 + scene.size[radio, 0] / 2 + 0.1
    slid.pose[radio, 2] = scene.size[radio, 2] / 2
    _, _, geo = _relations(scene, slid)
    assert geo[NEXTTO, radio, table] and geo[ONTOP, radio, floor] and not geo[ONTOP, radio, table]


def test_checked_pairs_cover_free_bodies_only():
    task, scene, state = _radio()
    chk = np.asarray(settle.checked_pairs(scene, state))
    free = (scene.slot_kind == sl.FREE) & state.present
    assert (chk.any(axis=1) == free).all() and not chk.diagonal().any()
    held = state.replace(held=np.asarray(task.slot("radio_receiver.n.01_1"), np.int32))
    assert not np.asarray(settle.checked_pairs(scene, held))[task.slot("radio_receiver.n.01_1")].any()


@functools.lru_cache(maxsize=None)
def _settle(activity, n_steps=40):
    """(task, scene, GeometricCheck) of the canonical instance settled for ``n_steps`` (compiled once)."""
    task = load_task(activity)
    scene = sl.build_scene(task)
    state = sl.layout_state(scene, canonical_state(task))
    batch = jax.tree_util.tree_map(lambda x: x[None], state)
    _, rep = settle.make_settle_batch(scene, n_steps)(batch)
    return task, scene, jax.tree_util.tree_map(lambda x: np.asarray(x[0]), rep)


@pytest.mark.slow
@pytest.mark.parametrize("activity", ["turning_on_radio", "carrying_in_groceries"])
def test_settle_keeps_placements(activity):
    """Stepping the physics 40 x 5 ms keeps every symbolic ontop (floor and furniture)/inside/nextto/under
    true as placed and after settling, and nothing moves more than 5 cm."""
    task, scene, rep = _settle(activity)
    assert rep.holds_placed.all(), np.argwhere(~rep.holds_placed)
    assert rep.holds.all(), (np.argwhere(~rep.holds), rep.displacement)
    assert (rep.symbolic & rep.checked[None]).any()          # something was checked
    assert rep.displacement.max() < 0.05


@pytest.mark.slow
def test_settle_ontop_furniture_contact():
    """The radio placed 2 mm above the table's mocap top touches it as placed (a box-box gap MJX's collider
    does not report: :func:`settle.box_gaps`) and after settling (resting on it, not floating)."""
    task, scene, rep = _settle("turning_on_radio")
    radio, table = task.slot("radio_receiver.n.01_1"), task.slot("table.n.02_1")
    assert rep.symbolic[ONTOP, radio, table] and rep.checked[radio, table]
    assert rep.placed[ONTOP, radio, table] and rep.geometric[ONTOP, radio, table]
    assert rep.displacement[radio] < 0.005


def test_box_gaps_match_mujoco_c_contacts():
    """settle.box_gaps (the box-box part of the MJX-side touching) gives C's contact distance for every box
    pair C reports, and the same touching slots: the radio as placed (2 mm above the table top), lifted 5 mm
    more, and slid off to 5 mm beside the top."""
    task, scene, state = _radio()
    radio, table = task.slot("radio_receiver.n.01_1"), task.slot("table.n.02_1")
    g1, g2 = settle.box_pairs(scene)
    on_radio = (scene.geom_slot[g1] == radio) | (scene.geom_slot[g2] == radio)
    lifted, beside = state.replace(pose=state.pose.copy()), state.replace(pose=state.pose.copy())
    lifted.pose[radio, 2] += 0.005
    beside.pose[radio, 0] += (scene.size[table, 0] + scene.size[radio, 0]) / 2 + 0.005
    beside.pose[radio, 2] -= 0.02
    for s, nearest in ((state, 0.002), (lifted, 0.007), (beside, 0.005)):
        data = host_data(scene, s)
        gap = np.asarray(settle.box_gaps(scene, data.geom_xpos, data.geom_xmat))
        c_dist = {}
        for c in data.contact[: data.ncon]:
            key = (min(c.geom1, c.geom2), max(c.geom1, c.geom2))
            c_dist[key] = min(c_dist.get(key, np.inf), c.dist)
        reported = [k for k, (a, b) in enumerate(zip(g1, g2)) if (a, b) in c_dist]
        assert reported
        np.testing.assert_allclose(gap[reported], [c_dist[g1[k], g2[k]] for k in reported], atol=1e-5)
        assert gap[on_radio].min() == pytest.approx(nearest, abs=5e-4)
        touch, _ = settle.host_contacts(scene, data)
        mine = np.zeros_like(touch)
        np.logical_or.at(mine, (scene.geom_slot[g1], scene.geom_slot[g2]), gap < settle.CONTACT_TOL)
        np.testing.assert_array_equal(mine | mine.T, touch)
        assert touch[radio, table]


def test_mjx_contacts_match_mujoco_c():
    """MJX's box-box collider reports nothing for the radio 2 mm above the table (dist 1: only overlapping
    boxes get points), yet settle.contacts on MJX data agrees with C's mj_forward contacts."""
    from mujoco import mjx

    task, scene, state = _radio()
    radio, table = task.slot("radio_receiver.n.01_1"), task.slot("table.n.02_1")
    d = jax.jit(lambda s: mjx.collision(scene.mjx_model, sl.poses_to_data(scene, s)))(state)
    con = d._impl.contact
    slots = scene.geom_slot[np.asarray(con.geom)]
    pair = ((slots[:, 0] == radio) & (slots[:, 1] == table)) | ((slots[:, 0] == table) & (slots[:, 1] == radio))
    assert pair.any() and (np.asarray(con.dist)[pair] >= settle.CONTACT_TOL).all()
    touch, ground = settle.contacts(scene, d)
    ref_touch, ref_ground = settle.host_contacts(scene, host_data(scene, state))
    assert ref_touch[radio, table]
    np.testing.assert_array_equal(np.asarray(touch), ref_touch)
    np.testing.assert_array_equal(np.asarray(ground), ref_ground)


def test_stepped_model_has_no_contact_margin():
    """A contact's includemargin is the sum of its geoms' margins (there is no gap), and the solver holds a
    body that far off its support: with the MJCF's 1 cm margins the radio floats 2 cm above the table, with
    scene.physics_model (what scene.mjx_model is made from) it rests on it. MuJoCo C's mj_step stands in
    for mjx.step here (the same constraint model; mjx.step takes minutes to compile on CPU)."""
    import mujoco

    task, scene, state = _radio()
    radio, table = task.slot("radio_receiver.n.01_1"), task.slot("table.n.02_1")
    placed = host_data(scene, state)
    assert placed.ncon and placed.contact[0].includemargin == pytest.approx(2 * scene.model.geom_margin.max())
    assert not np.asarray(scene.mjx_model.geom_margin).any()
    top = scene.home[table, 2] + scene.size[table, 2] / 2

    def settled_gap(model):
        data = mujoco.MjData(model)
        data.qpos[:], data.mocap_pos[:], data.mocap_quat[:] = placed.qpos, placed.mocap_pos, placed.mocap_quat
        for _ in range(40):
            mujoco.mj_step(model, data)
        return data.qpos[scene.qpos_adr[radio] + 2] - scene.size[radio, 2] / 2 - top

    assert settled_gap(scene.model) > 0.015
    assert abs(settled_gap(sl.physics_model(scene.model))) < 0.001
