"""Coverage's world limits against the world itself: what coverage lists as a placement limit is a goal the
world's placements cannot give (sorting_clothes), what it counts runnable is (store_vodka: strict's
PLACE_NEXT_TO; make_pasta_sauce, make_macaroni_and_cheese: counted hidden intermediates), in both worlds step
by step and through the episode pipeline, and a sceneObject the activity places (not bound to a room) can be
carried."""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

from mjx_world import coverage
from mjx_world.goal import compile_goal
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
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


def test_store_vodka_a_bottle_placed_next_to_one_in_the_cabinet_stands_in_the_cabinet(both_worlds):
    """strict's PLACE_NEXT_TO puts the bottle where the other stands (inside the open cabinet), so the goal
    holds in both worlds; omnigibson keeps the bridge's reading (the floor of the target's room), and a
    closed cabinet stops strict's placement (container_closed) with the bottle still in hand."""
    from bt_compile import status as S
    from mjx_world import failures as F
    task = load_task("store_vodka")
    i = {n: k for k, n in enumerate(task.object_names)}
    b1, b2, cab = i["bottle__of__vodka.n.01_1"], i["bottle__of__vodka.n.01_2"], i["cabinet.n.01_1"]
    plan = [("NAVIGATE_TO", cab), ("OPEN", cab), ("GRASP", b1), ("PLACE_INSIDE", cab), ("GRASP", b2),
            ("PLACE_NEXT_TO", b1)]
    task, states, w = both_worlds("store_vodka", plan)
    b = np.asarray(states[-1].binary)
    assert b[_INSIDE, b2, cab] and b[_INSIDE, b1, cab] and b[_NEXTTO, b2, b1] and b[_NEXTTO, b1, b2]
    assert not b[BINARY_SLOT["ontop"], b2].any()                 # in the cabinet, not on the floor
    assert bool(compile_goal(task)(states[-1])[0]) and w.goal()[0]
    task, states, w = both_worlds("store_vodka", plan, "omnigibson")
    b = np.asarray(states[-1].binary)
    assert b[_NEXTTO, b2, b1] and not b[_INSIDE, b2, cab] and not w.goal()[0]
    closed = plan[:4] + [("CLOSE", cab), ("GRASP", b2), ("PLACE_NEXT_TO", b1)]
    task, states, w = both_worlds("store_vodka", closed, succeed=False)
    assert int(states[-1].held) == b2 and w.held == b2
    assert [int(x) for x in w.step("PLACE_NEXT_TO", (b1, -1))] == [S.FAILURE, F.CONTAINER_CLOSED]
    v = coverage.classify("store_vodka", trace=False)
    assert v.runnable and v.omnigibson_reasons == (coverage.PROFILE_PLACEMENT_LIMITS["omnigibson"]["store_vodka"],)


def test_a_placement_next_to_an_object_on_a_table_stands_on_the_table(both_worlds):
    """strict: next to a plate on the table is on (and touching) the table, not on the floor."""
    task = load_task("setting_the_table")
    i = {n: k for k, n in enumerate(task.object_names)}
    plate, fork, table, cab = (i[n] for n in ("plate.n.04_1", "tablefork.n.01_1", "breakfast_table.n.01_1",
                                               "cabinet.n.01_1"))
    plate_on_table = [("NAVIGATE_TO", cab), ("OPEN", cab), ("GRASP", plate), ("PLACE_ON_TOP", table)]
    _, states, _ = both_worlds("setting_the_table", plate_on_table + [("GRASP", fork), ("PLACE_NEXT_TO", plate)])
    t0 = states[len(plate_on_table) - 1]
    b = np.asarray(states[-1].binary)
    on, touch = BINARY_SLOT["ontop"], BINARY_SLOT["touching"]
    assert b[on, fork, table] and b[touch, fork, table] and b[touch, table, fork] and b[_NEXTTO, fork, plate]
    assert np.flatnonzero(b[on, fork]).tolist() == np.flatnonzero(np.asarray(t0.binary)[on, plate]).tolist()


def test_sorting_clothes_needs_a_nextto_across_two_wardrobes():
    """The goal, by bddl's own quantifiers: blouse_1 and trouser_1 in different wardrobes, a folded blouse and
    a folded trouser in wardrobe_2, each pair next to each other. Over every placement of the four clothes
    (each wardrobe or the bed) with nextto only between clothes that stand in the same place (what the world's
    placements give: beside puts the placed one where the other stands), the goal is false; allowing one
    nextto across the wardrobes makes it true, so only the furniture layout (not bddl) keeps it out."""
    import itertools
    task = load_task("sorting_clothes")
    i = {n: k for k, n in enumerate(task.object_names)}
    clothes = [i[n] for n in ("blouse.n.01_1", "blouse.n.01_2", "trouser.n.01_1", "trouser.n.01_2")]
    places = [i["wardrobe.n.01_1"], i["wardrobe.n.01_2"], i["bed.n.01_1"]]
    goal = compile_goal(task)
    from mjx_world.generator import canonical_state
    s0 = canonical_state(task)
    folded = UNARY_SLOT["folded"]
    u = np.asarray(s0.unary).copy()
    u[folded, clothes] = True
    u[UNARY_SLOT["unfolded"], clothes] = False

    def holds(where, across):
        b = np.asarray(s0.binary).copy()
        for slot in (_INSIDE, BINARY_SLOT["ontop"], _NEXTTO):
            b[slot, clothes] = False
        for c, p in zip(clothes, where):
            b[_INSIDE if p != places[2] else BINARY_SLOT["ontop"], c, p] = True
        for (c, p), (d, q) in itertools.combinations(zip(clothes, where), 2):
            if p == q or across:
                b[_NEXTTO, c, d] = b[_NEXTTO, d, c] = True
        return bool(goal(s0.replace(binary=jnp.asarray(b), unary=jnp.asarray(u)))[0])

    wheres = list(itertools.product(places, repeat=4))
    assert not any(holds(w, False) for w in wheres)
    assert any(holds(w, True) for w in wheres)
    v = coverage.classify("sorting_clothes", trace=False)
    assert not v.runnable and v.reasons == (coverage.PLACEMENT_LIMITS["sorting_clothes"],)
    assert coverage.bddl_definition(v.reasons[0]) is None          # a world limit, not bddl's
    assert set(coverage.PLACEMENT_LIMITS) == {"sorting_clothes"}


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


def _slots(task, plan):
    n = {x: k for k, x in enumerate(task.object_names)}
    return [(p, n[x] if x else -1) for p, x in plan]


def pasta_sauce_plan():
    """bddl's marinara in a stockpot in the oven: three tomatoes cut into six halves and an onion diced in the
    pot, five cloves, four basil leaves, marjoram, sugar and salt."""
    fr, pot, ctr, cab1, cab2, oven = ("electric_refrigerator.n.01_1", "stockpot.n.01_1", "countertop.n.01_1",
                                      "cabinet.n.01_1", "cabinet.n.01_2", "oven.n.01_1")
    tomatoes = [f"beefsteak_tomato.n.01_{k}" for k in (1, 2, 3)]
    items = tomatoes + [f"clove.n.03_{k}" for k in range(1, 6)] + [f"basil.n.03_{k}" for k in range(1, 5)]
    plan = [("NAVIGATE_TO", cab2), ("OPEN", cab2), ("GRASP", pot), ("PLACE_ON_TOP", ctr), ("NAVIGATE_TO", fr),
            ("OPEN", fr)]
    plan += [p for x in (*items, "vidalia_onion.n.01_1") for p in (("GRASP", x), ("PLACE_INSIDE", pot))]
    plan += [("GRASP", "carving_knife.n.01_1")]
    plan += [p for x in (*tomatoes, "vidalia_onion.n.01_1") for p in (("NAVIGATE_TO", x), ("CUT", x))]
    plan += [("PLACE_ON_TOP", ctr), ("NAVIGATE_TO", cab1), ("OPEN", cab1)]
    plan += [p for x in ("marjoram__shaker.n.01_1", "sugar__sack.n.01_1", "salt__shaker.n.01_1")
             for p in (("GRASP", x), ("NAVIGATE_TO", pot), ("POUR", pot), ("PLACE_ON_TOP", ctr))]
    return plan + [("NAVIGATE_TO", oven), ("OPEN", oven), ("GRASP", pot), ("PLACE_INSIDE", oven), ("CLOSE", oven),
                   ("TOGGLE_ON", oven)]


def test_make_pasta_sauce_six_hidden_halves_from_three_tomatoes(both_worlds):
    """bddl's marinara needs six tomato halves (three tomatoes, two halves each) and a diced onion, which the
    activity does not declare: the loader gives the halves six hidden slots (bddl's count) and the diced onion
    one. Each cut makes the next two halves real in the stockpot, the oven cooks them with the rest into the
    marinara, using the halves up (future again). Both worlds, every step."""
    import json
    import pathlib

    import bddl
    from mjx_world import transitions as TR
    task = load_task("make_pasta_sauce")
    tm = pathlib.Path(bddl.__file__).parent / "generated_data" / "transition_map" / "tm_jsons"
    marinara = next(r for r in json.loads((tm / "heat_cook.json").read_text()) if r.get("rule_name") == "marinara")
    hidden = [task.object_names[k] for k in np.flatnonzero(task.is_hidden)]
    assert hidden == [f"half__beefsteak_tomato.n.01_{k}" for k in range(1, 7)] + ["diced__vidalia_onion.n.01_1"]
    assert len(hidden) - 1 == marinara["input_synsets"]["half__beefsteak_tomato.n.01"]
    assert dict(TR.hidden_slots([x for x, h in zip(task.synsets, task.is_hidden) if not h],
                                    ("cooked__marinara.n.01",))) == {
        "half__beefsteak_tomato.n.01": 6, "diced__vidalia_onion.n.01": 1}
    plan = _slots(task, pasta_sauce_plan())
    cuts = [k for k, (p, _) in enumerate(plan) if p == "CUT"]
    task, states, w = both_worlds("make_pasta_sauce", plan)
    real, future = UNARY_SLOT["real"], UNARY_SLOT["future"]
    halves = np.flatnonzero(task.is_hidden)[:6]
    for k, c in enumerate(cuts[:3]):       # the k-th cut makes halves 2k, 2k+1 real, in the stockpot
        u = np.asarray(states[c].unary)
        assert u[real, halves].sum() == 2 * (k + 1) and not u[future, halves[: 2 * (k + 1)]].any()
    pot = task.object_names.index("stockpot.n.01_1")
    assert np.asarray(states[cuts[2]].binary)[_INSIDE, halves, pot].all()
    end = states[-1]
    assert bool(compile_goal(task)(end)[0]) and w.goal()[0]
    assert np.asarray(end.unary)[future, halves].all(), "the halves are used up"
    assert coverage.classify("make_pasta_sauce", trace=False).runnable


def macaroni_plan():
    """Water from the sink boiled with the noodles in the stockpot on the stove (cooked noodles: a hidden
    intermediate, from an intermediate of the same kind, boiled water, composed away), poured into the
    casserole with the cheese sauce's inputs and the breadcrumbs, baked in the oven."""
    pot, cas, oven, stove, sink, ctr, fr = ("stockpot.n.01_1", "casserole.n.02_1", "oven.n.01_1", "stove.n.01_1",
                                            "sink.n.01_1", "countertop.n.01_1", "electric_refrigerator.n.01_1")
    plan = [("GRASP", pot), ("PLACE_INSIDE", sink), ("TOGGLE_ON", sink), ("TOGGLE_OFF", sink), ("GRASP", pot),
            ("PLACE_ON_TOP", stove), ("GRASP", "noodle__jar.n.01_1"), ("NAVIGATE_TO", pot), ("POUR", pot),
            ("PLACE_ON_TOP", ctr), ("NAVIGATE_TO", stove), ("TOGGLE_ON", stove), ("TOGGLE_OFF", stove),
            ("GRASP", pot), ("NAVIGATE_TO", cas), ("POUR", cas), ("PLACE_ON_TOP", ctr), ("NAVIGATE_TO", fr),
            ("OPEN", fr)]
    for holder in ("cream_cheese__box.n.01_1", "milk__carton.n.01_1", "bowl.n.01_2", "bowl.n.01_3", "cup.n.01_1",
                   "salt__shaker.n.01_1"):
        plan += [("GRASP", holder), ("NAVIGATE_TO", cas), ("POUR", cas), ("PLACE_ON_TOP", ctr)]
    return plan + [("GRASP", "butter.n.01_1"), ("PLACE_INSIDE", cas), ("NAVIGATE_TO", oven), ("OPEN", oven),
                   ("GRASP", cas), ("PLACE_INSIDE", oven), ("CLOSE", oven), ("TOGGLE_ON", oven)]


def test_make_macaroni_and_cheese_cooked_noodles_are_a_hidden_intermediate(both_worlds):
    """bddl's macaroni_and_cheese needs cooked noodles, which bddl makes from noodles and *boiled* water (two
    recipes of one kind): one level cannot be composed away, so the noodles get a hidden slot and their recipe
    composes the boiling. The cheese sauce (one recipe from the activity's own objects) is composed into the
    casserole's recipe, as every same-kind intermediate is. Both worlds, every step."""
    from mjx_world import transitions as TR
    task = load_task("make_macaroni_and_cheese")
    assert [task.object_names[k] for k in np.flatnonzero(task.is_hidden)] == ["cooked__noodle.n.01_1"]
    names = {r.name for r in TR.select_rules(task)}
    assert names == {"cheese_sauce+macaroni_and_cheese", "water.n.06-cooking+noodle.n.01-cooking"}
    task, states, w = both_worlds("make_macaroni_and_cheese", _slots(task, macaroni_plan()))
    assert bool(compile_goal(task)(states[-1])[0]) and w.goal()[0]
    assert coverage.classify("make_macaroni_and_cheese", trace=False).runnable
    assert not coverage.bddl_makes(load_task("make_popsicles"), "ice_lolly.n.01")   # 2 of 6 raspberries


def _xml(plan) -> str:
    """``plan`` ((primitive, bddl name or None), ...) as BT.CPP XML."""
    acts = "".join(f'<Action ID="{p}" obj="{x}"/>' if x else f'<Action ID="{p}"/>' for p, x in plan)
    return (f'<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>{acts}'
            '</Sequence></BehaviorTree></root>')


def _evaluate(task, xml, profile="strict"):
    """(goal, status) of the plan ``xml`` through the episode pipeline (bt_compile -> mjx_world.evaluate) on
    the canonical instance."""
    import jax
    from mjx_world.episodes import canonical_instances, compile_sample
    from mjx_world.evaluate import evaluate
    c = compile_sample(xml, task, profile=profile, is_xml=True).compiled
    assert c.program is not None, c.failure_class
    res = evaluate(jax.tree_util.tree_map(lambda a: a[None], c.program), task, canonical_instances(task, 1),
                   jax.random.PRNGKey(0), profile=profile)
    return bool(np.asarray(res.goal_satisfied)[0, 0]), int(np.asarray(res.status)[0, 0])


@pytest.mark.slow
def test_the_recipes_and_the_planners_store_vodka_plan_reach_the_goal_through_the_pipeline():
    """The plans above through mjx_world.evaluate (BT.CPP XML, canonical instance), and the planner's own plan
    for store_vodka (strict) there and in the reference world."""
    from bench import planner
    from bt_compile import status as S
    from mjx_world.generator import canonical_state
    from mjx_world.reference import ReferenceWorld
    for activity, plan in (("make_pasta_sauce", pasta_sauce_plan()), ("make_macaroni_and_cheese", macaroni_plan())):
        assert _evaluate(load_task(activity), _xml(plan)) == (True, S.SUCCESS), activity
    task = load_task("store_vodka")
    res = planner.plan(task, profile="strict", max_expansions=2000)
    assert res.solved and "PLACE_NEXT_TO" in res.xml
    assert _evaluate(task, res.xml) == (True, S.SUCCESS)
    w = ReferenceWorld(task, "strict", canonical_state(task))
    assert all(w.step(p, [k] if k >= 0 else [])[0] == S.SUCCESS for p, k in res.slots) and w.goal_satisfied()
