"""mjx_world.settle: geometric predicates from contacts and boxes, and the optional mjx.step settle mode.

The fast tests use MuJoCo's C contacts (``mj_forward``); the physics test compiles ``mjx.step`` (minutes on
a 2-core CPU) and is marked slow."""
from __future__ import annotations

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


def _settle(activity, n_steps=40):
    task = load_task(activity)
    scene = sl.build_scene(task)
    state = sl.layout_state(scene, canonical_state(task))
    batch = jax.tree_util.tree_map(lambda x: x[None], state)
    _, rep = settle.make_settle_batch(scene, n_steps)(batch)
    return task, scene, jax.tree_util.tree_map(lambda x: np.asarray(x[0]), rep)


def _on_furniture(scene):
    """bool[R, O, O]: ontop pairs whose support is furniture (see the xfail below)."""
    out = np.zeros((len(settle.CHECKED), scene.capacity, scene.capacity), bool)
    out[ONTOP] = (scene.slot_kind == sl.FURNITURE)[None, :]
    return out


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="open: after 40 mjx.step some objects ontop a floor no longer pass the "
                   "geometric check (they move ~2 cm; cause not yet found); as placed, every relation holds")
@pytest.mark.parametrize("activity", ["turning_on_radio", "carrying_in_groceries"])
def test_settle_keeps_placements(activity):
    """Stepping the physics 40 x 5 ms keeps the symbolic ontop(floor)/inside/nextto/under true as placed and
    after settling, and nothing moves more than 5 cm."""
    task, scene, rep = _settle(activity)
    skip = _on_furniture(scene)
    assert (rep.holds_placed | skip).all(), np.argwhere(~(rep.holds_placed | skip))
    assert (rep.holds | skip).all(), np.argwhere(~(rep.holds | skip))
    assert rep.symbolic[rep.checked[None] & ~skip].any()          # something was checked
    assert rep.displacement.max() < 0.05


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="mjx (3.17, CPU) reports no contact with dist < 1 cm between the "
                   "radio's free box and the table's mocap top, where MuJoCo C's mj_forward does; the "
                   "settle-mode ontop check on furniture relies on it")
def test_settle_ontop_furniture_contact():
    task, scene, rep = _settle("turning_on_radio")
    radio, table = task.slot("radio_receiver.n.01_1"), task.slot("table.n.02_1")
    assert rep.placed[ONTOP, radio, table]
