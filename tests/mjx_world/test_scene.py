"""mjx_world.scene: every activity's MJCF body, and poses that realise the symbolic relations.

Geometry is judged with MuJoCo's C library (``mj_forward`` contacts, box extents from bddl's inventory),
independently of the layout code that produced the poses."""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from mjx_world import generator as gen
from mjx_world import scene as sl
from mjx_world import settle, sizes
from mjx_world.predicates import BINARY_SLOT
from mjx_world.render import host_data
from mjx_world.task import load_task

# containers and sinks, a car and fridges over two rooms, a laptop under a desk
ACTIVITIES = ("setting_mousetraps", "carrying_in_groceries", "getting_organized_for_work")
N_INSTANCES = 2


@functools.lru_cache(maxsize=None)
def _laid_out(activity: str):
    task = load_task(activity)
    scene = sl.build_scene(task)
    batch = gen.sample_instances(task, jax.random.PRNGKey(2), N_INSTANCES)
    layout = jax.jit(jax.vmap(lambda s: sl.layout_state(scene, s)))
    laid = layout.lower(batch).compile(compiler_options=gen.FAST_COMPILE)(batch)
    return task, scene, jax.tree_util.tree_map(np.asarray, laid)


def _geometry(scene, state):
    """bool[R, O, O] geometric relations of ``state``'s poses with MuJoCo C contacts, and checked pairs."""
    touch, ground = settle.host_contacts(scene, host_data(scene, state))
    geo = np.asarray(settle.geometric_relations(scene, jnp.asarray(state.pose), touch, ground))
    return geo, np.asarray(settle.checked_pairs(scene, state))


def _violations(task, scene, state):
    geo, chk = _geometry(scene, state)
    sym = np.asarray(state.binary)[settle._CHECKED_SLOTS]
    return [(settle.CHECKED[r], task.object_names[a], task.object_names[b])
            for r, a, b in np.argwhere(sym & chk[None] & ~geo)]


@pytest.mark.parametrize("activity", ACTIVITIES)
def test_every_relation_matches_the_geometry(activity):
    """In sampled instances every symbolic ontop / inside / nextto / under between a free body and another
    body holds geometrically (touching support within 2-3 cm, centre in a hollow box, footprints <= 25 cm
    apart, below a table top)."""
    task, scene, laid = _laid_out(activity)
    n_checked = 0
    for k in range(N_INSTANCES):
        s = jax.tree_util.tree_map(lambda x: x[k], laid)
        assert _violations(task, scene, s) == [], (activity, k)
        n_checked += int((np.asarray(s.binary)[settle._CHECKED_SLOTS] & _geometry(scene, s)[1][None]).sum())
    assert n_checked >= 2 * N_INSTANCES


def test_moving_an_object_breaks_its_relations():
    """The geometric check can fail: lifting a placed object 0.5 m or sliding it 3 m voids its relation."""
    task, scene, laid = _laid_out("carrying_in_groceries")
    s = jax.tree_util.tree_map(lambda x: x[0], laid)
    milk = task.slot("carton__of__milk.n.01_1")
    rel = np.asarray(s.binary)[settle._CHECKED_SLOTS, milk]
    assert rel.any()
    for delta in ((0.0, 0.0, 0.5), (3.0, 0.0, 0.0)):
        moved = s.replace(pose=np.asarray(s.pose).copy())
        moved.pose[milk] += delta
        bad = _violations(task, scene, moved)
        assert any(a == "carton__of__milk.n.01_1" for _, a, _ in bad), delta


def test_under_is_below_the_table_top():
    task, scene, laid = _laid_out("getting_organized_for_work")
    s = jax.tree_util.tree_map(lambda x: x[0], laid)
    laptop, desk = task.slot("computer.n.01_1"), task.slot("desk.n.01_1")
    assert s.binary[BINARY_SLOT["under"], laptop, desk] and scene.geom_kind[desk] == sl.TABLE
    geo, _ = _geometry(scene, s)
    assert geo[settle.CHECKED.index("under"), laptop, desk]
    assert not geo[settle.CHECKED.index("ontop"), laptop, desk]
    assert not geo[settle.CHECKED.index("inside"), laptop, desk]


def test_scene_bodies_kinds_and_sizes():
    task, scene, _ = _laid_out("carrying_in_groceries")
    m = scene.model
    assert m.nmocap >= int((scene.slot_kind == sl.FURNITURE).sum()) + 1       # furniture + agent
    for i in range(task.n_objects):
        body = scene.body_of_slot[i]
        if scene.slot_kind[i] == sl.FREE:
            assert m.body_jntnum[body] == 1 and m.jnt_type[m.body_jntadr[body]] == mujoco.mjtJoint.mjJNT_FREE
        elif scene.slot_kind[i] == sl.FURNITURE:
            assert m.body_mocapid[body] >= 0 and m.body_jntnum[body] == 0
    car, milk = task.slot("car.n.01_1"), task.slot("carton__of__milk.n.01_1")
    assert scene.slot_kind[car] == sl.FURNITURE and scene.slot_kind[milk] == sl.FREE
    # bddl's inventory sizes: a car is metres long, a milk carton a few centimetres to decimetres
    np.testing.assert_allclose(scene.size[milk], sizes.object_extents(("carton_of_milk",))[0], rtol=1e-6)
    assert scene.size[car].max() > 3.0 and scene.size[milk].max() < 0.4
    assert scene.geom_kind[task.slot("electric_refrigerator.n.01_1")] == sl.HOLLOW   # openable: hollow
    assert len(scene.room_centre) == len(task.rooms) == 2


def test_mjx_kinematics_matches_mujoco_c():
    """poses_to_data (MJX kinematics) puts every body where MuJoCo's C mj_forward puts it."""
    task, scene, laid = _laid_out("setting_mousetraps")
    s = jax.tree_util.tree_map(lambda x: x[1], laid)
    d = jax.jit(lambda st: sl.poses_to_data(scene, st))(s)
    ref = host_data(scene, s)
    np.testing.assert_allclose(np.asarray(d.xpos), ref.xpos, atol=1e-4, err_msg="xpos")
    np.testing.assert_allclose(np.asarray(d.geom_xpos), ref.geom_xpos, atol=1e-4, err_msg="geom_xpos")
    shown = np.flatnonzero(np.asarray(sl.visible(scene, s)) & (scene.slot_kind == sl.FREE))
    np.testing.assert_allclose(ref.xpos[scene.body_of_slot[shown]], s.pose[shown], atol=1e-5)


@pytest.mark.slow
def test_every_thesis_scene_compiles():
    from bench.thesis.tasks import TASKS

    for activity in TASKS.values():
        task = load_task(activity)
        scene = sl.build_scene(task)
        assert scene.model.nbody >= int((scene.slot_kind != sl.NONE).sum()), activity
        used = np.array([bool(n) for n in task.object_names])
        assert ((scene.body_of_slot >= 0) | ~used | task.is_substance).all(), activity
