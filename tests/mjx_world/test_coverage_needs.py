"""What coverage asks a goal to change, against the world: a system no tool removes rules an activity out
only where the goal needs it gone (mjx_world.coverage_reasons.goal_may_hold, Kleene's three-valued logic
with the unchangeable atoms frozen), and strict's FLIP sheds physical, non-liquid systems (breadcrumbs off a
plate; mjx_world.particles.shedding), in both worlds step by step."""
from __future__ import annotations

import numpy as np
import pytest

from mjx_world import coverage, coverage_reasons as CR
from mjx_world import particles as P
from mjx_world.goal import compile_goal
from mjx_world.predicates import BINARY_SLOT
from mjx_world.task import load_task

_COVERED, _INSIDE = BINARY_SLOT["covered"], BINARY_SLOT["inside"]


def _ids(task):
    return {n: k for k, n in enumerate(task.object_names)}


def test_kleene_goal_check_follows_the_connectives():
    """goal_may_hold is false only where the frozen atoms decide the goal false: an imply's antecedent, an
    or's other branch and an exists' other object leave it open; a conjunct or a forall does not."""
    task = load_task("picking_fruit_and_vegetables")
    i = _ids(task)
    stain, egg2, zuc3 = i["stain.n.01_1"], i["eggplant.n.01_2"], i["zucchini.n.02_3"]
    # the stained eggplant and zucchini stay stained: the goal keeps them out of the basket, and may hold
    frozen = {("covered", egg2, stain): True, ("covered", zuc3, stain): True}
    assert CR.goal_may_hold(task, frozen)
    # a basket that can never hold the pineapple: the conjunct is false
    basket, pine = i["shopping_basket.n.01_1"], i["pineapple.n.02_1"]
    assert not CR.goal_may_hold(task, {**frozen, ("inside", pine, basket): False})
    # the forall over eggplants: both unstained and both kept out of the basket is false
    e1 = i["eggplant.n.01_1"]
    assert not CR.goal_may_hold(task, {("covered", e1, stain): False, ("inside", e1, basket): False})
    t = load_task("clean_a_purse")
    j = _ids(t)
    assert not CR.goal_may_hold(t, {("covered", j["bag.n.04_1"], j["stain.n.01_1"]): True})


def test_a_stain_the_goal_does_not_need_gone_rules_nothing_out():
    """picking_fruit_and_vegetables (a stained vegetable stays out of the basket), cleaning_garage (the floor's
    stain is not in the goal, the cabinet has dust only) and installing_a_fence (the floor is not painted in
    the init: the plan need not paint it) were counted as ruled out by bddl; they are runnable, and each
    goal holds, in both worlds, after a plan of the world's primitives."""
    for a in ("picking_fruit_and_vegetables", "cleaning_garage", "installing_a_fence"):
        v = coverage.classify(a, trace=False)
        assert v.runnable, (a, v.reasons)
    # a stain the goal does need gone still rules the activity out (bddl: no tool of the task removes it)
    for a in ("clean_a_purse", "cleaning_bathtub", "cleaning_shoes"):
        v = coverage.classify(a, trace=False)
        assert not v.runnable and "no tool of the task removes stain.n.01" in v.reasons, a
        assert coverage.bddl_definition(v.reasons[0])


def test_a_non_leaf_synset_whose_leaves_clean_is_instantiated_as_one():
    """washing_fabrics: garment.n.01 has no particleRemover in bddl's taxonomy node, but 19 of its 23 leaf
    categories are, and they remove a stain saturated with detergent, which the activity holds; nothing else of
    the activity removes the stain. OmniGibson's sampler imports a non-leaf synset as one of its leaf
    categories, so the world instantiates each garment as the first such category in the synset's order
    (boxers, bddl's drawers.n.01; mjx_world.task.objects.instantiate_removers): it takes that leaf's
    particleRemover, recorded in ``task.instantiated`` and ``task.categories``, and the activity is runnable in
    both profiles. cleaning_shoes' towel.n.01 stays ruled out: every leaf towel needs one of the eleven
    cleaners, and the activity holds none."""
    from mjx_world import knowledge
    from mjx_world.particles import tables_from_task
    task = load_task("washing_fabrics")
    g1, g2, stain = (task.slot(n) for n in ("garment.n.01_1", "garment.n.01_2", "stain.n.01_1"))
    assert dict(task.instantiated) == {g1: "drawers.n.01", g2: "drawers.n.01"}
    assert task.categories[g1] == task.categories[g2] == "boxers"
    choice = next(c for c in task.init_choices if c.kind == "category" and c.slots == (g1,))
    assert choice.options == ("boxers",) and len(task.category_options[g1]) == 25
    assert "particleRemover" not in knowledge.abilities("garment.n.01")          # bddl's node is unchanged
    assert "particleRemover" in knowledge.abilities("sweater.n.01")
    assert "detergent.n.02" in knowledge.remover_requirement("drawers.n.01", "stain.n.01")[1]
    assert task.abilities["particleRemover"][[g1, g2]].all() and not task.abilities["cloth"][g1]  # that ability only
    pt = tables_from_task(task)
    assert pt.support[[g1, g2], stain].all() and pt.needs_sat[g1, stain]
    assert pt.sat_with[stain, task.slot("detergent.n.02_1")]
    v = coverage.classify("washing_fabrics", trace=False)
    assert v.runnable and v.runnable_omnigibson, v.reasons
    # an activity with a tool of its own for the system is left as it was (hand_washing_clothing: a sweater
    # and a scrub brush; its trousers' leaves would remove the stain too)
    hand = load_task("hand_washing_clothing")
    assert not hand.instantiated
    v = coverage.classify("cleaning_shoes", trace=False)
    assert not v.runnable and "no tool of the task removes stain.n.01" in v.reasons
    assert not load_task("cleaning_shoes").instantiated


def test_picking_fruit_plan_leaves_the_stained_vegetables_out(both_worlds):
    task = load_task("picking_fruit_and_vegetables")
    i = _ids(task)
    basket, shelf = i["shopping_basket.n.01_1"], i["grocery_shelf.n.01_1"]
    half, mango1 = i["half__mango.n.01_1"], i["mango.n.02_1"]
    into = ["pineapple.n.02_1", "mango.n.02_1", "mango.n.02_2", "cantaloup.n.02_1", "zucchini.n.02_1",
            "zucchini.n.02_2", "eggplant.n.01_1"]
    plan = [("NAVIGATE_TO", half), ("GRASP", half), ("PLACE_ON_TOP", shelf)]
    for n in into:
        plan += [("NAVIGATE_TO", i[n]), ("GRASP", i[n]), ("NAVIGATE_TO", basket), ("PLACE_INSIDE", basket)]
    task, states, w = both_worlds("picking_fruit_and_vegetables", plan)
    b = np.asarray(states[-1].binary)
    stain = i["stain.n.01_1"]
    assert b[_COVERED, i["eggplant.n.01_2"], stain] and not b[_INSIDE, i["eggplant.n.01_2"], basket]
    assert not b[_INSIDE, half, basket] and b[_INSIDE, mango1, basket]
    assert bool(compile_goal(task)(states[-1])[0]) and w.goal()[0]


def test_installing_a_fence_sprays_the_fence_only(both_worlds):
    task = load_task("installing_a_fence")
    i = _ids(task)
    can, fence = i["spray_paint__can.n.01_1"], i["rail_fence.n.01_1"]
    plan = [("NAVIGATE_TO", can), ("GRASP", can), ("NAVIGATE_TO", fence), ("POUR", fence)]
    task, states, w = both_worlds("installing_a_fence", plan)
    b = np.asarray(states[-1].binary)
    assert b[_COVERED, fence, i["spray_paint.n.01_1"]] and not b[_COVERED, i["floor.n.01_1"]].any()
    assert bool(compile_goal(task)(states[-1])[0]) and w.goal()[0]


def test_shedding_is_bddls_physical_non_liquid_substances():
    syn = ["breadcrumb.n.01", "snow.n.01", "water.n.06", "olive_oil.n.01", "dust.n.01", "stain.n.01",
           "sand.n.04", "plate.n.04", ""]
    sub = [True] * 7 + [False, False]
    assert P.shedding(syn, sub).tolist() == [True, True, False, False, False, False, False, False, False]


def test_flip_sheds_breadcrumbs_in_both_worlds(both_worlds):
    """rinsing_dishes: the plate, bowl and fork are covered with breadcrumbs (a microPhysicalSubstance);
    turned over (strict FLIP), each is clean, then goes into the dishwasher: the goal holds in both worlds.
    Nothing of the activity is a particleRemover, so coverage counted it ruled out before."""
    task = load_task("rinsing_dishes")
    i = _ids(task)
    crumb, dw = i["breadcrumb.n.01_1"], i["dishwasher.n.01_1"]
    dishes = [i["plate.n.04_1"], i["bowl.n.01_1"], i["tablefork.n.01_1"]]
    plan = [("NAVIGATE_TO", dw), ("OPEN", dw)]
    for d in dishes:
        plan += [("NAVIGATE_TO", d), ("FLIP", d), ("GRASP", d), ("NAVIGATE_TO", dw), ("PLACE_INSIDE", dw)]
    task, states, w = both_worlds("rinsing_dishes", plan)
    b = np.asarray(states[-1].binary)
    assert not b[_COVERED, dishes, crumb].any() and b[_INSIDE, dishes, dw].all()
    assert bool(compile_goal(task)(states[-1])[0]) and w.goal()[0]
    first_flip = plan.index(("FLIP", dishes[0]))
    before = np.asarray(states[first_flip - 1].binary)
    assert before[_COVERED, dishes[0], crumb] and not np.asarray(states[first_flip].binary)[_COVERED, dishes[0], crumb]
    v = coverage.classify("rinsing_dishes", trace=False)
    assert v.runnable and v.omnigibson_reasons == ("no tool of the task removes breadcrumb.n.01",)


def test_flip_leaves_dust_stains_and_liquids(both_worlds):
    """A flipped object keeps a visual substance (dust, a stain) on it: only what falls off falls off."""
    task = load_task("cleaning_up_refrigerator")
    i = _ids(task)
    bowl, tray, fridge = i["bowl.n.01_1"], i["tray.n.01_1"], i["electric_refrigerator.n.01_1"]
    plan = [("NAVIGATE_TO", fridge), ("OPEN", fridge), ("NAVIGATE_TO", bowl), ("FLIP", bowl),
            ("NAVIGATE_TO", tray), ("FLIP", tray)]
    task, states, w = both_worlds("cleaning_up_refrigerator", plan)
    b = np.asarray(states[-1].binary)
    assert b[_COVERED, bowl, i["dust.n.01_1"]] and b[_COVERED, tray, i["stain.n.01_1"]]


def _raw_kleene(e, objs, frozen, env):
    """bddl's raw goal list ``e`` in Kleene's logic (0 false, 1 true, 2 unknown): an atom whose ground
    arguments are in ``frozen`` has that value; quantifiers range over bddl's object map (``objs``)."""
    F, T, U = 0, 1, 2
    head = e[0]
    if head == "not":
        v = _raw_kleene(e[1], objs, frozen, env)
        return U if v == U else 1 - v
    if head in ("and", "or"):
        vals = [_raw_kleene(c, objs, frozen, env) for c in e[1:]]
        absorb = F if head == "and" else T
        return absorb if absorb in vals else (U if U in vals else 1 - absorb)
    if head == "imply":
        return _raw_kleene(["or", ["not", e[1]], e[2]], objs, frozen, env)
    if head in ("forall", "exists", "forn"):
        n, (var, _, typ), body = (int(e[1][0]), e[2], e[3]) if head == "forn" else (0, e[1], e[2])
        vals = [_raw_kleene(body, objs, frozen, {**env, var: o}) for o in objs.get(typ, [])]
        if head == "forall":
            return F if F in vals else (U if U in vals else T)
        if head == "exists":
            return T if T in vals else (U if U in vals else F)
        yes, maybe = vals.count(T), vals.count(U)
        return F if yes > n or yes + maybe < n else (T if not maybe else U)
    if head in ("forpairs", "fornpairs"):
        return U                                     # none of the ruled-out goals needs them decided
    key = (head, *(env.get(a, a.lstrip("?")) for a in e[1:]))
    return frozen.get(key, U)


def test_ruled_out_stains_are_needed_by_bddls_goal():
    """For every activity still ruled out by "no tool of the task removes S", re-derived from bddl's raw
    parse: S stays on what it covers in the init (bddl's init literals; strict's FLIP sheds none of these,
    they are no physical non-liquid substance on a graspable object) and the goal, in Kleene's logic with
    those atoms true and every other atom unknown, is false: no placement, pour or other change satisfies it."""
    from bddl.activity import Conditions
    rep = coverage.report(0, trace=False)
    checked = 0
    for a, reasons in rep["ruled_out"].items():
        systems = {r.split()[-1] for r, _ in reasons if r.startswith("no tool of the task removes")}
        if not systems:
            continue
        cond = Conditions(a, 0, "omnigibson")
        frozen = {("covered", x[1], x[2]): 1 for x in cond.parsed_initial_conditions
                  if x[0] == "covered" and x[2].rsplit("_", 1)[0] in systems}
        assert frozen, a
        assert _raw_kleene(["and", *cond.parsed_goal_conditions], cond.parsed_objects, frozen, {}) == 0, a
        checked += 1
    assert checked >= 40
    # and the three made runnable: the same check leaves their goal open
    for a, system in (("picking_fruit_and_vegetables", "stain.n.01"), ("cleaning_garage", "stain.n.01"),
                      ("installing_a_fence", "spray_paint.n.01")):
        cond = Conditions(a, 0, "omnigibson")
        frozen = {("covered", x[1], x[2]): 1 for x in cond.parsed_initial_conditions
                  if x[0] == "covered" and x[2].rsplit("_", 1)[0] == system}
        assert _raw_kleene(["and", *cond.parsed_goal_conditions], cond.parsed_objects, frozen, {}) == 2, a
        assert a in rep["runnable_activities"]
