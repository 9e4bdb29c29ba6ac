"""Activities coverage counted runnable that the world could not reach (issue #15, the full planner run), each
against both worlds step by step:

- remove_a_wall_mirror: a sceneObject the init *attaches* (no inroom) is movable, as one it places is
  (OmniGibson's AttachedTo is a breakable joint); GRASP pulls it off its nail;
- make_ice: a heat source / sink that acts on what is inside it (bddl ``requires_inside``: a deep freeze) has an
  interior, so strict's PLACE_INSIDE puts the ice tray in it;
- watering_outdoor_flowers: a particle remover that something is poured on soaks it up (OmniGibson's
  ParticleRemover absorbs the particles it touches, held or not), so the fixed pot plants are watered;
- sorting_books_on_shelf, setting_the_fire: strict's PLACE_ON_TOP onto an object inside a container puts the
  placed object inside that container too (OmniGibson's Inside is geometric);

cook_corn's goal needs more pours of melted butter than the task gives (one butter, melted in the pot, is
contained: one pour empties it; four ears to coat), and the goals that need more ``nextto`` partners than placements give (organizing_school_stuff,
setting_up_garden_furniture, set_a_dinner_table, getting_organized_for_work) are world limits by general rules
(coverage_reasons.amount_reasons, coverage.nextto_partner_reasons) that flag no activity the last full planner
run solved."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mjx_world import coverage
from mjx_world.goal import compile_goal
from mjx_world.predicates import BINARY_SLOT
from mjx_world.task import load_task

SOLVED = Path(__file__).parents[1] / "data" / "planner_solved_strict.txt"
_INSIDE, _ONTOP, _SAT = BINARY_SLOT["inside"], BINARY_SLOT["ontop"], BINARY_SLOT["saturated"]


def _plan(activity, steps):
    task = load_task(activity)
    return [(p, task.slot(x) if x else -1) for p, x in steps]


def _reaches(both_worlds, activity, steps, profile="strict"):
    task, states, w = both_worlds(activity, _plan(activity, steps), profile)
    assert bool(compile_goal(task)(states[-1])[0]) and w.goal_satisfied(), activity
    return task, states, w


def test_an_attached_mirror_is_pulled_off_its_nail(both_worlds):
    task = load_task("remove_a_wall_mirror")
    mirror, nail = task.slot("mirror.n.01_1"), task.slot("wall_nail.n.01_1")
    assert not task.is_fixed[mirror] and task.is_fixed[nail]     # a sceneObject, but the init attaches it
    task, states, w = _reaches(both_worlds, "remove_a_wall_mirror",
                               [("NAVIGATE_TO", "mirror.n.01_1"), ("GRASP", "mirror.n.01_1"), ("RELEASE", None)])
    assert not np.asarray(states[-1].binary)[BINARY_SLOT["attached"], mirror, nail]
    v = coverage.classify("remove_a_wall_mirror", trace=False)
    assert v.runnable and v.runnable_omnigibson


def test_the_ice_tray_goes_into_the_deep_freeze(both_worlds):
    from mjx_world.statics import statics_from_task
    task = load_task("make_ice")
    st = statics_from_task(task)
    freeze = task.slot("deep-freeze.n.02_1")
    assert st.receptacle[freeze] and not task.abilities["fillable"][freeze]
    task, states, _ = _reaches(both_worlds, "make_ice", [
        ("NAVIGATE_TO", "sink.n.01_1"), ("GRASP", "icetray.n.02_1"), ("PLACE_INSIDE", "sink.n.01_1"),
        ("TOGGLE_ON", "sink.n.01_1"), ("GRASP", "icetray.n.02_1"), ("PLACE_INSIDE", "deep-freeze.n.02_1"),
        ("NAVIGATE_TO", "floor.n.01_1")])
    # a toaster (bddl: heats what is inside it, not fillable) has an interior too; a stove does not
    t2 = load_task("make_toast")
    st2 = statics_from_task(t2)
    toaster = next(i for i, s in enumerate(t2.synsets) if s == "toaster.n.02")
    assert st2.receptacle[toaster]
    stove = load_task("cook_corn")
    assert not statics_from_task(stove).receptacle[stove.slot("stove.n.01_1")]


def test_pouring_water_on_fixed_pot_plants_waters_them(both_worlds):
    task, states, w = _reaches(both_worlds, "watering_outdoor_flowers", [
        ("GRASP", "watering_can.n.01_1"), ("NAVIGATE_TO", "pot_plant.n.01_1"), ("POUR", "pot_plant.n.01_1"),
        ("NAVIGATE_TO", "pot_plant.n.01_2"), ("POUR", "pot_plant.n.01_2")])
    water, can = task.slot("water.n.06_1"), task.slot("watering_can.n.01_1")
    assert task.is_fixed[task.slot("pot_plant.n.01_1")]
    b = np.asarray(states[-1].binary)
    assert not b[_SAT, can, water]                        # the can pours, it soaks up nothing
    # a target that is no particle remover of the system (the floor) is wetted, not saturated
    _, states, _ = both_worlds("watering_outdoor_flowers", _plan("watering_outdoor_flowers", [
        ("GRASP", "watering_can.n.01_1"), ("NAVIGATE_TO", "floor.n.01_1"), ("POUR", "floor.n.01_1")]))
    floor = task.slot("floor.n.01_1")
    b = np.asarray(states[-1].binary)
    assert b[BINARY_SLOT["covered"], floor, water] and not b[_SAT, floor, water]


def test_a_book_put_on_a_book_in_the_bookcase_is_in_the_bookcase(both_worlds):
    task, states, _ = _reaches(both_worlds, "sorting_books_on_shelf", [
        ("GRASP", "notebook.n.01_2"), ("PLACE_ON_TOP", "notebook.n.01_1"),
        ("GRASP", "comic_book.n.01_2"), ("PLACE_ON_TOP", "comic_book.n.01_1"),
        ("GRASP", "textbook.n.01_2"), ("PLACE_ON_TOP", "textbook.n.01_1"),
        ("GRASP", "comic_book.n.01_3"), ("PLACE_ON_TOP", "comic_book.n.01_1")])
    b = np.asarray(states[-1].binary)
    nb2, nb1, case = (task.slot(n) for n in ("notebook.n.01_2", "notebook.n.01_1", "bookcase.n.01_1"))
    assert b[_ONTOP, nb2, nb1] and b[_INSIDE, nb2, case]
    # the bottom book taken out (strict GRASP: what is on it comes along): the top one leaves the bookcase too
    _, states, _ = both_worlds("sorting_books_on_shelf", _plan("sorting_books_on_shelf", [
        ("GRASP", "notebook.n.01_2"), ("PLACE_ON_TOP", "notebook.n.01_1"), ("GRASP", "notebook.n.01_1")]))
    b = np.asarray(states[-1].binary)
    assert b[_ONTOP, nb2, nb1] and not b[_INSIDE, nb2, case] and not b[_INSIDE, nb1, case]
    # omnigibson keeps the bridge's placement: on the book, and nothing else
    task, states, w = both_worlds("sorting_books_on_shelf", _plan("sorting_books_on_shelf", [
        ("GRASP", "notebook.n.01_2"), ("PLACE_ON_TOP", "notebook.n.01_1")]), "omnigibson")
    b = np.asarray(states[-1].binary)
    assert b[_ONTOP, nb2, nb1] and not b[_INSIDE, nb2, case]


def test_firewood_on_the_burning_newspaper_in_the_fireplace(both_worlds):
    _reaches(both_worlds, "setting_the_fire", [
        ("GRASP", "newspaper.n.03_1"), ("NAVIGATE_TO", "cigar_lighter.n.01_1"),
        ("PLACE_NEAR_HEATING_ELEMENT", "cigar_lighter.n.01_1"), ("TOGGLE_ON", "cigar_lighter.n.01_1"),
        ("TOGGLE_OFF", "cigar_lighter.n.01_1"), ("GRASP", "newspaper.n.03_1"),
        ("NAVIGATE_TO", "wood_fireplace.n.01_1"), ("PLACE_INSIDE", "wood_fireplace.n.01_1"),
        ("GRASP", "firewood.n.01_1"), ("PLACE_ON_TOP", "newspaper.n.03_1"),
        ("GRASP", "firewood.n.01_2"), ("PLACE_ON_TOP", "newspaper.n.03_1")])


WASHING_FABRICS = [("NAVIGATE_TO", "garment.n.01_1"), ("GRASP", "garment.n.01_1"),
                   ("NAVIGATE_TO", "detergent__bottle.n.01_1"), ("SOAK_INSIDE", "detergent__bottle.n.01_1"),
                   ("NAVIGATE_TO", "garment.n.01_2"), ("WIPE", "garment.n.01_2"), ("RELEASE", None),
                   ("GRASP", "garment.n.01_2"), ("NAVIGATE_TO", "detergent__bottle.n.01_1"),
                   ("SOAK_INSIDE", "detergent__bottle.n.01_1"), ("NAVIGATE_TO", "garment.n.01_1"),
                   ("WIPE", "garment.n.01_1")]


@pytest.mark.parametrize("profile", ["strict", "omnigibson"])
def test_garments_instantiated_as_boxers_wash_each_other(both_worlds, profile):
    """washing_fabrics (branch leaf10): each garment.n.01 is instantiated as boxers (bddl's drawers.n.01, a
    particleRemover its node lacks; mjx_world.task.objects.instantiate_removers): one soaked in the bottle's
    detergent wipes the other's stain, and back. Both worlds, every step compared (the plan
    ``python -m bench.planner washing_fabrics --profile strict`` finds)."""
    task, states, _ = _reaches(both_worlds, "washing_fabrics", WASHING_FABRICS, profile)
    g1, g2, stain, det = (task.slot(n) for n in ("garment.n.01_1", "garment.n.01_2", "stain.n.01_1",
                                                 "detergent.n.02_1"))
    b = np.asarray(states[3].binary)
    assert b[_SAT, g1, det] and b[BINARY_SLOT["covered"], g1, stain]      # soaked, still stained
    b = np.asarray(states[-1].binary)
    assert not b[BINARY_SLOT["covered"], g1, stain] and not b[BINARY_SLOT["covered"], g2, stain]


def test_the_reference_world_reads_the_instantiated_garments_itself():
    """The reference world derives an instantiated slot's remover rows from ``task.instantiated`` with its own
    code (knowledge.remover_requirement of the leaf), whatever statics it is given: from statics of the node's
    abilities it builds the tables the JAX statics have. With no instantiation (the node's abilities, as
    before leaf10) the garment is no tool, and SOAK_INSIDE fails in both worlds alike."""
    import dataclasses

    import jax
    import jax.numpy as jnp
    from mjx_world import failures as F
    from mjx_world.generator import canonical_state
    from mjx_world.primitives import PRIMITIVES, compile_tables, statics_from_task, step_with
    from mjx_world.reference import ReferenceWorld
    from mjx_world.task.objects import ability_masks

    task = load_task("washing_fabrics")
    g1 = task.slot("garment.n.01_1")
    st = statics_from_task(task)
    bare = dataclasses.replace(task, instantiated={}, abilities=ability_masks(task.synsets))
    node = statics_from_task(bare)
    assert not node.particle_remover[g1] and not node.particles.support[g1].any() and st.particle_remover[g1]
    w = ReferenceWorld(task, "strict", canonical_state(task), statics=node)
    assert np.array_equal(w._remover, np.asarray(st.particle_remover))
    for k in ("support", "needs_toggle", "needs_sat", "sat_with"):
        assert np.array_equal(getattr(w._pt, k), np.asarray(getattr(st.particles, k))), k
    # the bare task: the garment soaks in nothing, the same failure in both worlds
    plan = _plan("washing_fabrics", WASHING_FABRICS[:4])
    w, s = ReferenceWorld(bare, "strict", canonical_state(bare)), canonical_state(bare)
    tb = compile_tables("strict")
    for name, obj in plan:
        s, status, code = step_with(s, jnp.int32(PRIMITIVES.index(name)), jnp.array([obj, -1], jnp.int32),
                                    jax.random.PRNGKey(0), node, tb, jnp.zeros(len(PRIMITIVES)))
        assert (int(status), int(code)) == w.step(name, (obj, -1)), name
    assert int(code) == F.TOOL_REQUIRED                      # profiles: tool_remover, the held object is none


NEXTTO_LIMITED = ("getting_organized_for_work", "organizing_school_stuff", "set_a_dinner_table",
                  "setting_up_for_an_event", "setting_up_garden_furniture")


def test_goals_that_need_more_nextto_partners_than_placements_give_are_world_limits():
    for a in NEXTTO_LIMITED:
        v = coverage.classify(a, trace=False)
        assert not v.runnable and not v.runnable_omnigibson, a
        assert any(r.startswith("the goal needs more nextto partners") for r in v.reasons), v.reasons
        assert not any(coverage.bddl_definition(r) for r in v.reasons)
    # goals whose pairs form a forest with at most one immovable object per tree are not flagged
    for a in ("store_vodka", "setting_the_table", "buy_school_supplies", "set_a_table_for_a_tea_party"):
        assert coverage.nextto_partner_reasons(load_task(a)) == [], a


def test_the_nextto_rule_on_its_clauses():
    """The clauses the rule reads (and / forall: each; or / exists: one of): organizing_school_stuff's three
    pairs form a triangle (the object of it placed last keeps one pair); getting_organized_for_work's chair and
    desk are both bound to the bedroom (inroom), so no placement makes that pair."""
    t = load_task("organizing_school_stuff")
    s = {n: t.slot(n) for n in ("folder.n.02_1", "book.n.02_1", "backpack.n.01_1")}
    clauses = coverage._nextto_clauses(t.goal, {}, t)
    assert sorted(tuple(sorted(c)) for c in clauses) == sorted([
        ((s["folder.n.02_1"], s["book.n.02_1"]),), ((s["folder.n.02_1"], s["backpack.n.01_1"]),),
        ((s["book.n.02_1"], s["backpack.n.01_1"]),)])
    g = load_task("getting_organized_for_work")
    assert g.is_fixed[g.slot("swivel_chair.n.01_1")] and g.is_fixed[g.slot("desk.n.01_1")]
    # setting_up_garden_furniture: each chair next to the table and to one other chair (an or): 3 + 2 pairs
    # over 4 objects at least, so a cycle whatever the choice
    gf = load_task("setting_up_garden_furniture")
    cl = coverage._nextto_clauses(gf.goal, {}, gf)
    assert sum(len(c) == 1 for c in cl) == 3 and sum(len(c) == 2 for c in cl) == 3


def test_the_rules_exclude_no_activity_the_planner_solved():
    """Over every activity of bddl 3.6 the nextto rule flags exactly the five (setting_up_for_an_event since
    branch cov9: forpairs) and the amount rule the four whose melted butter must coat several objects, none of
    which the full planner run (bench.planner --tasks all --profile strict, 862 solved:
    tests/data/planner_solved_strict.txt) solved (the later run's 911: tests/mjx_world/test_coverage_impossible.py)."""
    from bddl.activity import get_all_activities
    from mjx_world import coverage_reasons as CR
    solved = {x for x in SOLVED.read_text().splitlines() if x and not x.startswith("#")}
    assert len(solved) == 862
    nextto, amount = [], []
    for a in sorted(get_all_activities()):
        try:
            t = load_task(a)
        except Exception:  # noqa: BLE001 - activities that do not load have their own reasons
            continue
        if coverage.nextto_partner_reasons(t):
            nextto.append(a)
        if CR.amount_reasons(t):
            amount.append(a)
    assert tuple(nextto) == NEXTTO_LIMITED
    assert tuple(amount) == AMOUNT_LIMITED
    assert not set(nextto + amount) & solved


AMOUNT_LIMITED = ("cook_corn", "cooking_breakfast", "make_chicken_and_waffles", "saute_vegetables")


def test_one_melted_butter_coats_one_ear(both_worlds):
    """cook_corn: the butter melts in the pot on the stove (contained: under 20 % of the pot), the ears cook in
    it; the first POUR coats one ear and empties the pot, the second has nothing to pour (no_particles)."""
    from bt_compile import status as S
    from mjx_world import failures as F
    steps = [("NAVIGATE_TO", "electric_refrigerator.n.01_1"), ("OPEN", "electric_refrigerator.n.01_1"),
             ("GRASP", "tupperware.n.01_1"), ("NAVIGATE_TO", "stove.n.01_1"), ("RELEASE", None),
             ("GRASP", "butter.n.01_1"), ("PLACE_INSIDE", "stockpot.n.01_1"), ("NAVIGATE_TO", "stove.n.01_1"),
             ("TOGGLE_ON", "stove.n.01_1")]
    steps += [p for i in range(1, 5) for p in (("GRASP", f"sweet_corn.n.02_{i}"), ("PLACE_INSIDE", "stockpot.n.01_1"))]
    steps += [("NAVIGATE_TO", "stove.n.01_1"), ("NAVIGATE_TO", "stove.n.01_1"), ("GRASP", "sweet_corn.n.02_1"),
              ("RELEASE", None), ("GRASP", "stockpot.n.01_1"),
              ("NAVIGATE_TO", "sweet_corn.n.02_1"), ("POUR", "sweet_corn.n.02_1")]
    task, states, w = both_worlds("cook_corn", _plan("cook_corn", steps))
    butter, pot = task.slot("melted__butter.n.01_1"), task.slot("stockpot.n.01_1")
    ears = [task.slot(f"sweet_corn.n.02_{i}") for i in range(1, 5)]
    b = np.asarray(states[-1].binary)
    assert b[BINARY_SLOT["covered"], ears[0], butter] and not b[BINARY_SLOT["contains"], pot, butter]
    assert w.step("POUR", (ears[1], -1)) == (S.FAILURE, F.NO_PARTICLES)
    v = coverage.classify("cook_corn", trace=False)
    assert not v.runnable and v.reasons == ("the goal needs melted__butter.n.01 on 4 objects, and the task's "
                                            "objects give it for 1 pour (contained, no source; amounts are not "
                                            "modelled)",)
    assert not coverage.bddl_definition(v.reasons[0])
