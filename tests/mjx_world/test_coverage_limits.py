"""Coverage's world limits against the world itself: what coverage lists as a placement limit is a goal the
world's placements cannot give, and a sceneObject the activity places (not bound to a room) can be carried."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from mjx_world import coverage
from mjx_world.goal import compile_goal
from mjx_world.predicates import BINARY_SLOT
from mjx_world.task import load_task

_INSIDE, _NEXTTO = BINARY_SLOT["inside"], BINARY_SLOT["nextto"]


def test_lawn_chairs_the_activity_places_can_be_carried_to_the_lawn(both_worlds):
    """lawn_chair is a bddl sceneObject, but carrying_out_garden_furniture places its chairs on the floor
    (no inroom): objects the activity's sampler imports, which its goal moves to the lawn."""
    task = load_task("carrying_out_garden_furniture")
    i = {n: k for k, n in enumerate(task.object_names)}
    chairs, barrow, lawn = [i["lawn_chair.n.01_1"], i["lawn_chair.n.01_2"]], i["barrow.n.03_1"], i["lawn.n.01_1"]
    assert not task.is_fixed[chairs].any() and task.is_fixed[lawn]
    plan = [p for x in (*chairs, barrow) for p in (("NAVIGATE_TO", x), ("GRASP", x), ("NAVIGATE_TO", lawn),
                                                   ("PLACE_ON_TOP", lawn))]
    for profile in ("strict", "omnigibson"):
        task, states, w = both_worlds("carrying_out_garden_furniture", plan, profile)
        assert bool(compile_goal(task)(states[-1])[0]) and w.goal()[0], profile
    assert coverage.classify("carrying_out_garden_furniture", trace=False).runnable


def test_store_vodka_needs_two_placements_of_one_bottle(both_worlds):
    """Both bottles in the cabinet satisfy every term but nextto; placing one next to the other takes it out
    of the cabinet (the world's placement clears the placed object's supports), so coverage lists the activity
    as a world limit. The goal does hold where both relations stand (the goal is not the obstacle)."""
    task = load_task("store_vodka")
    i = {n: k for k, n in enumerate(task.object_names)}
    b1, b2, cab = i["bottle__of__vodka.n.01_1"], i["bottle__of__vodka.n.01_2"], i["cabinet.n.01_1"]
    ins = [("NAVIGATE_TO", cab), ("OPEN", cab)] + [p for b in (b1, b2) for p in (
        ("NAVIGATE_TO", b), ("GRASP", b), ("NAVIGATE_TO", cab), ("PLACE_INSIDE", cab))]
    task, states, _ = both_worlds("store_vodka", ins)
    goal = compile_goal(task)
    assert not bool(goal(states[-1])[0])
    task, states, _ = both_worlds("store_vodka", ins + [("GRASP", b2), ("NAVIGATE_TO", b1), ("PLACE_NEXT_TO", b1)])
    s2 = states[-1]
    b = np.asarray(s2.binary)
    assert b[_NEXTTO, b2, b1] and b[_NEXTTO, b1, b2] and b[_INSIDE, b1, cab] and not b[_INSIDE, b2, cab]
    assert not bool(goal(s2)[0])
    both = b.copy()
    both[_INSIDE, b2, cab] = True
    assert bool(goal(s2.replace(binary=jnp.asarray(both)))[0])
    v = coverage.classify("store_vodka", trace=False)
    assert not v.runnable and v.reasons == (coverage.PLACEMENT_LIMITS["store_vodka"],)
    assert coverage.bddl_definition(v.reasons[0]) is None          # a world limit, not bddl's


def test_sorting_clothes_is_a_placement_limit():
    v = coverage.classify("sorting_clothes", trace=False)
    assert not v.runnable and coverage.PLACEMENT_LIMITS["sorting_clothes"] in v.reasons
    assert set(coverage.PLACEMENT_LIMITS) <= {"store_vodka", "sorting_clothes"}


def test_preserving_vegetables_is_ruled_out_by_bddls_sizes():
    """Both carrots diced into the mason jar are, by bddl's bounding boxes, under OmniGibson's 20 % of it."""
    from mjx_world import sizes
    task = load_task("preserving_vegetables")
    ext, _ = sizes.slot_extents(task)
    vol = np.prod(np.asarray(ext, np.float64), axis=-1)
    carrots = [k for k, s in enumerate(task.synsets) if s == "carrot.n.03"]
    jar = task.synsets.index("mason_jar.n.01")
    assert len(carrots) == 2 and vol[carrots].sum() < 0.2 * vol[jar]
    v = coverage.classify("preserving_vegetables", trace=False)
    assert v.reasons and all(coverage.bddl_definition(r) for r in v.reasons), v.reasons


def test_make_pasta_sauce_is_a_world_limit_not_bddls():
    """bddl's marinara recipe needs six tomato halves, five cloves, a diced onion, four basil leaves, marjoram,
    sugar and salt in a stockpot in the oven: the activity has three tomatoes and a knife (slicing gives two
    halves each), an onion to halve and dice, and the rest. The world's rules cannot count six halves in one
    hidden slot, so coverage lists it as a world limit, not as ruled out by bddl."""
    import json
    import pathlib

    import bddl
    from bddl.activity import Conditions
    tm = pathlib.Path(bddl.__file__).parent / "generated_data" / "transition_map" / "tm_jsons"
    marinara = next(r for r in json.loads((tm / "heat_cook.json").read_text()) if r.get("rule_name") == "marinara")
    objs = [s for s, names in Conditions("make_pasta_sauce", 0, "omnigibson").parsed_objects.items() for _ in names]
    halves = next(r for r in json.loads((tm / "slicing.json").read_text())
                  if "beefsteak_tomato.n.01" in r["input_synsets"])["output_synsets"]["half__beefsteak_tomato.n.01"]
    assert objs.count("beefsteak_tomato.n.01") * halves >= marinara["input_synsets"]["half__beefsteak_tomato.n.01"]
    assert objs.count("clove.n.03") >= 5 and objs.count("basil.n.03") >= 4 and "vidalia_onion.n.01" in objs
    assert {"carving_knife.n.01", "stockpot.n.01", "oven.n.01"} <= set(objs)
    rep = coverage.classify("make_pasta_sauce", trace=False)
    assert not rep.runnable and not any(coverage.bddl_definition(r) for r in rep.reasons), rep.reasons
    assert coverage.bddl_makes(load_task("make_pasta_sauce"), "cooked__marinara.n.01")
    assert not coverage.bddl_makes(load_task("make_popsicles"), "ice_lolly.n.01")   # 2 of 6 raspberries
