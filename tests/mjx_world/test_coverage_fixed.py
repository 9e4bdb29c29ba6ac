"""mjx_world.coverage.fixed_placement_reasons: a goal that places fixed furniture is a world limit.

packing_moving_van's two chairs are bound to the garden by ``inroom`` (bddl sceneObjects, fixed in the world)
and the goal puts them onto the pickup; vacuuming_vehicles' car (``inroom`` the garden) must stand on the
garage's floor. Only a grasped object is ever placed, and strict's GRASP fails on fixed furniture, so no plan
reaches either goal there: coverage keeps them out of strict with that reason (not a bddl definition). The
thesis' bridge (omnigibson) grasps anything, so there they stay runnable."""
from __future__ import annotations

import jax
import numpy as np

from bt_compile import status as S
from mjx_world import coverage
from mjx_world.generator import canonical_state
from mjx_world.reference import ReferenceWorld
from mjx_world.task import load_task


def test_a_goal_that_places_inroom_furniture_is_a_world_limit():
    for act in ("packing_moving_van", "vacuuming_vehicles"):
        v = coverage.classify(act, trace=False)
        assert not v.runnable and v.runnable_omnigibson, act
        assert v.reasons and all(r.startswith("the goal places fixed furniture") for r in v.reasons), v.reasons
        assert not any(coverage.bddl_definition(r) for r in v.reasons)       # a limit of the world, not bddl's
    reasons = coverage.classify("packing_moving_van", trace=False).reasons
    assert [r.split(":")[1].split("(")[0].strip() for r in reasons] == [
        "ontop chair.n.01_1 pickup.n.01_1", "ontop chair.n.01_2 pickup.n.01_1"]


def test_the_fixed_furniture_cannot_be_grasped_and_placed_furniture_stays_movable():
    """The reason is true of the world: under strict GRASP of the chair fails in the reference world, so its
    placement never happens (the omnigibson profile grasps it). A sceneObject the init places itself (carrying_out_garden_furniture's lawn
    chairs) is movable and its activity stays runnable; a goal whose fixed furniture already stands where it
    must (an ``ontop`` on its room's floor) is not flagged."""
    task = load_task("packing_moving_van")
    chair = task.slot("chair.n.01_1")
    assert task.is_fixed[chair]
    for profile, status in (("strict", S.FAILURE), ("omnigibson", S.SUCCESS)):
        world = ReferenceWorld(task, profile, jax.tree_util.tree_map(np.asarray, canonical_state(task)))
        world.step("NAVIGATE_TO", [chair])
        assert world.step("GRASP", [chair])[0] == status, profile
    assert coverage.classify("carrying_out_garden_furniture", trace=False).runnable
    assert coverage.fixed_placement_reasons(load_task("carrying_out_garden_furniture")) == []
    # packing_cleaning_suppies_into_car: (ontop ?car ?driveway) already holds for the inroom car
    assert coverage.fixed_placement_reasons(load_task("packing_cleaning_suppies_into_car")) == []
