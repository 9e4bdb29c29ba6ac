"""bench.planner: plans are valid thesis-executor XML, name objects resolvably, and solve tasks when executed
through the real pipeline (bt_compile -> mjx_world.evaluate.evaluate)."""
from __future__ import annotations

import jax
import numpy as np
import pytest

from bench import planner
from bench.planner import candidates, cli, expand, heuristic, verify
from bench.planner import view as pview
from bt_compile.parse import parse
from mjx_world import names
from mjx_world.generator import canonical_state
from mjx_world.goal import compile_goal
from mjx_world.bddl_io import Atom, Const, Not, Pairs
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.task import load_task
from bench.thesis.tasks import THESIS15_ACTIVITIES
from tests.conftest import GROCERIES_PLAN

THESIS_EXECUTOR_TAGS = {"Sequence", "Fallback", "RetryUntilSuccessful", "Action"}


def _tags(xml: str) -> list[str]:
    doc = parse(xml).doc
    assert doc is not None, xml
    return [n.tag for n in doc.tree("MainTree").root.walk()]


def _run_canonical(task, xmls, profile="omnigibson"):
    """Execute XML plans through the real pipeline on the canonical instance: (goal bool[S], status int[S])."""
    return verify.pipeline(task, xmls, profile)


def _run_reference(task, res, profile="omnigibson"):
    """The plan's primitives stepped one by one in the reference world (mjx_world.reference, its own code)
    from the canonical instance: (every step succeeded, the goal holds at the end)."""
    return verify.reference(task, res, profile)


@pytest.fixture(scope="module", autouse=True)
def _one_step_width():
    """One call width of the planner's batched step in this module (``expand.CHUNK`` = ``SMALL_CHUNK``): one
    compile of the step per task signature instead of two, the most of this module's time. The two widths'
    split is tested with explicit arguments (test_expander_calls_pad_...), and the workers of
    test_solve_with_workers_... (spawned processes) plan with the defaults."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(expand, "CHUNK", 16)
        mp.setattr(expand, "SMALL_CHUNK", 16)
        yield


@pytest.fixture(scope="module")
def groceries():
    return load_task("carrying_in_groceries")


def test_to_xml_variants_use_only_thesis_executor_nodes():
    named = [("NAVIGATE_TO", "sack"), ("GRASP", "sack"), ("NAVIGATE_TO", "car"), ("PLACE_INSIDE", "car"),
             ("RELEASE", None)]
    plain, retry, fallback = (planner.to_xml(named, v) for v in planner.VARIANTS)
    for xml in (plain, retry, fallback):
        assert xml.startswith('<root BTCPP_format="4" main_tree_to_execute="MainTree">')
        assert set(_tags(xml)) <= THESIS_EXECUTOR_TAGS
    assert _tags(plain) == ["Sequence"] + ["Action"] * 5
    root = parse(retry).doc.tree("MainTree").root
    retries = [n for n in root.walk() if n.tag == "RetryUntilSuccessful"]
    assert [(r.attr("num_attempts"), r.children[0].id, r.children[0].attr("obj")) for r in retries] == [
        ("3", "GRASP", "sack")]
    fb = [n for n in parse(fallback).doc.tree("MainTree").root.walk() if n.tag == "Fallback"]
    place = next(f for f in fb if f.children[0].id == "PLACE_INSIDE")
    # the alternative of a placement re-grasps what the plan holds, then places again
    assert [(c.id, c.attr("obj")) for c in place.children[1].children] == [
        ("NAVIGATE_TO", "sack"), ("GRASP", "sack"), ("NAVIGATE_TO", "car"), ("PLACE_INSIDE", "car")]
    assert '<Action ID="RELEASE"/>' in plain
    with pytest.raises(ValueError):
        planner.to_xml(named, "bogus")


@pytest.mark.parametrize("profile", ["omnigibson", "strict"])
def test_object_names_resolve_back_to_their_slot(profile):
    for activity in ("carrying_in_groceries", "picking_up_trash", "putting_away_Halloween_decorations"):
        task = load_task(activity)
        for slot in range(task.n_objects):
            if task.is_agent[slot]:
                continue
            name = planner.object_name(task, slot, profile)
            assert names.resolve_name(task, name, profile=profile) == slot, (activity, slot, name)
    trash = load_task("picking_up_trash")
    assert planner.object_name(trash, trash.slot("can__of__soda.n.01_2")) == "can_of_soda_2"
    assert planner.object_name(trash, trash.slot("ashcan.n.01_1")) == "ashcan"
    groceries = load_task("carrying_in_groceries")
    assert planner.object_name(groceries, groceries.slot("carton__of__milk.n.01_1")) == "carton_of_milk"


def test_goal_distance_is_zero_exactly_when_the_goal_holds():
    task = load_task("turning_on_radio")
    state = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    radio = task.slot("radio_receiver.n.01_1")
    assert planner.goal_distance(task, pview.as_view(state)) == 1.0
    unary = state.unary.copy()
    unary[UNARY_SLOT["toggled_on"], radio] = True
    done = state.replace(unary=unary)
    assert planner.goal_distance(task, pview.as_view(done)) == 0.0
    assert bool(compile_goal(task)(done)[0])
    # a placement goal costs grasp + place per object still to move
    trash = load_task("picking_up_trash")
    view = pview.as_view(jax.tree_util.tree_map(np.asarray, canonical_state(trash)))
    assert planner.goal_distance(trash, view) == 6.0


def _with_open(state, slot: int, value: bool):
    """``state`` (host arrays) with ``open`` of ``slot`` set to ``value``."""
    unary = state.unary.copy()
    unary[UNARY_SLOT["open"], slot] = value
    return state.replace(unary=unary)


def test_strict_heuristic_charges_for_a_closed_destination():
    """Under strict, inside(x, c) with c closed costs one OPEN more; the omnigibson view does not."""
    task = load_task("outfit_a_basic_toolbox")
    state = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    box = task.slot("toolbox.n.01_1")
    shut = _with_open(state, box, False)
    openable = np.zeros(task.capacity, bool)
    openable[box] = True
    plain = planner.goal_distance(task, pview.as_view(shut))
    strict = planner.goal_distance(task, pview.as_view(shut, openable))
    assert strict - plain == 5.0  # five tools go inside the toolbox
    opened = _with_open(state, box, True)
    # open: no surcharge, but the goal wants it closed again (one CLOSE)
    assert planner.goal_distance(task, pview.as_view(opened, openable)) == plain + 1.0


def _view(task, state, profile="omnigibson"):
    return pview.as_view(jax.tree_util.tree_map(np.asarray, state), carry=pview.grasp_carries(profile))


def _apply(task, state, steps):
    """``state`` after the macro steps ``steps`` ((primitive, instance id), ...), each through the world's step."""
    cands = [(p, task.slot(o)) for p, o in steps]
    expander = expand.Expander(task, "omnigibson", cands)
    state = jax.tree_util.tree_map(np.asarray, state)
    for k in range(len(cands)):
        idx, succ, ok = expander(state)
        j = int(np.flatnonzero(idx == k)[0]) if k in idx else None
        assert j is not None and ok[j], steps[k]
        state = jax.tree_util.tree_map(lambda x, j=j: x[j], succ)
    return state


def test_expander_calls_pad_the_last_chunk_only_where_the_rest_fits_a_small_call():
    """Lanes go through calls of ``chunk`` lanes, the last of ``small_chunk`` where the rest fits: every lane
    is covered once, in order, and never by more calls than ``chunk`` alone."""
    task = load_task("carrying_in_groceries")
    expander = expand.Expander(task, "strict", [], chunk=32, small_chunk=8)
    for n in range(0, 100):
        calls = expander.chunks(n)
        lanes = [i for start, width in calls for i in range(start, min(start + width, n))]
        assert lanes == list(range(n)) and len(calls) == -(-n // 32), n
        assert [w for _s, w in calls] == [32] * (len(calls) - 1) + [8 if 0 < n % 32 <= 8 else 32] * bool(calls)


@pytest.mark.parametrize("profile", ["omnigibson", "strict"])
def test_expander_agrees_with_the_reference_world_step_by_step(profile):
    """Every candidate macro step of a state, hand-pruned or not: the expander calls it a success exactly when
    the reference world's NAVIGATE_TO (unless already near) then PRIMITIVE both succeed, and its successor
    has the reference world's relations and hand (empty hand, then holding, then near a target)."""
    from bt_compile import status as S
    from mjx_world.reference import ReferenceWorld
    task = load_task("carrying_in_groceries")
    state = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    cands = candidates.candidate_steps(task, profile, state)
    expander = expand.Expander(task, profile, cands)
    world = ReferenceWorld(task, profile, state)
    checked = pruned = 0
    for _ in range(3):
        idx, succ, ok = expander(state)
        nav = expander.navigates(state)
        pruned += len(cands) - len(idx)
        mirror = expander.mirrors(state)
        for k, (prim, obj) in enumerate(cands):
            world.reset(state)
            good = (not nav[k] or world.step("NAVIGATE_TO", [obj])[0] == S.SUCCESS) and \
                world.step(prim, [obj] if obj >= 0 else [])[0] == S.SUCCESS
            if mirror[k]:       # a mirror image of its representative's step (test_interchangeable_objects_...)
                continue
            if expander.no_wait and prim == "GRASP" and obj == int(state.held):
                # left out on purpose (tables.lapse_helps): it succeeds and changes nothing but the clock
                ref = world.state()
                assert good and (ref.binary == state.binary).all() and (ref.unary == state.unary).all()
                continue
            mine = k in idx and bool(ok[list(idx).index(k)])
            assert mine == good, (profile, int(state.held), prim, task.object_names[obj] if obj >= 0 else None)
            if good:
                j = list(idx).index(k)
                ref = world.state()
                assert (succ.binary[j] == ref.binary).all() and (succ.unary[j] == ref.unary).all(), (prim, obj)
                assert int(succ.held[j]) == ref.held and int(succ.agent_near[j]) == ref.agent_near, (prim, obj)
                checked += 1
        # next: the first successful GRASP (then the hand is full), then a navigation-free successor
        j = next(j for j in np.flatnonzero(ok) if cands[idx[j]][0] == ("GRASP" if _ == 0 else cands[idx[j]][0]))
        state = jax.tree_util.tree_map(lambda x, j=j: x[j], succ)
    assert checked > 10 and pruned > 0


def test_thermal_atoms_cost_the_detour_through_a_source():
    """frozen(x) costs what exposes x to the fridge (grasp + place inside it), not one action; nothing extra
    once the placement the goal asks for anyway (the steak into a box) exposes it, or once it is frozen."""
    task = load_task("freeze_meat")
    canon = canonical_state(task)
    steak = task.slot("steak.n.01_1")
    frozen = Atom("frozen", (Const(steak, "steak.n.01_1"),))
    assert planner.cost(frozen, _view(task, canon), task) == 2.0
    held = _apply(task, canon, [("GRASP", "steak.n.01_1")])
    assert planner.cost(frozen, _view(task, held), task) == 1.0           # in hand: one placement
    box_in_fridge = _apply(task, canon, [("GRASP", "tupperware.n.01_1"),
                                         ("PLACE_INSIDE", "electric_refrigerator.n.01_1")])
    assert planner.cost(frozen, _view(task, box_in_fridge), task) == 0.0  # the steak's box: on the way
    done = _apply(task, box_in_fridge, [("GRASP", "steak.n.01_1"), ("PLACE_INSIDE", "tupperware.n.01_1")])
    assert bool(done.unary[UNARY_SLOT["frozen"], steak]) and planner.cost(frozen, _view(task, done), task) == 0.0
    assert planner.goal_distance(task, _view(task, done)) == planner.goal_distance(task, _view(task, box_in_fridge)) - 2


def test_particle_atoms_cost_their_tool_detour():
    """clean_decking: the mud comes off with the scrub brush once it is grasped and soaked (three steps, one
    less once it is in hand), the bleach goes on from its atomizer (grasp + POUR); the plain view counts one
    action each (the second queue of the search)."""
    task = load_task("clean_decking")
    canon = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    leaves, bleach, mud, board = task.goal.children
    refined, plain = pview.as_view(canon), pview.as_view(canon, refined=False)
    assert [planner.cost(c, refined, task) for c in (bleach, mud)] == [2.0, 3.0]
    assert [planner.cost(c, plain, task) for c in (bleach, mud)] == [1.0, 1.0]
    brush = task.slot("scrub_brush.n.01_1")
    held = pview.as_view(canon.replace(held=np.int32(brush)))
    assert planner.cost(mud, held, task) == 2.0


def test_relations_that_must_be_redone_do_not_count():
    """A steak put into a box in the cabinet must still go to the fridge (and, under omnigibson, a box taken
    to the fridge leaves its contents behind): the relaxed cost does not drop for that placement."""
    task = load_task("freeze_meat")
    canon = canonical_state(task)
    boxed = _apply(task, canon, [("GRASP", "steak.n.01_1"), ("PLACE_INSIDE", "tupperware.n.01_1")])
    steak = task.slot("steak.n.01_1")
    assert steak in heuristic.pending(task, _view(task, boxed))
    assert planner.goal_distance(task, _view(task, boxed)) == planner.goal_distance(task, _view(task, canon))
    # the world agrees: under omnigibson the steak stays behind when the box is taken
    moved = _apply(task, boxed, [("GRASP", "tupperware.n.01_1")])
    assert not moved.binary[BINARY_SLOT["inside"], steak, task.slot("tupperware.n.01_1")]
    # where a grasp carries the contents (strict) the steak still has its thermal detour to make
    assert steak in heuristic.pending(task, _view(task, boxed, "strict"))


def test_forpairs_cost_is_an_assignment():
    """forpairs needs distinct partners: two apples in one tupperware leave the other box's pair to do."""
    task = load_task("freeze_fruit")
    fridge = "electric_refrigerator.n.01_1"
    both = _apply(task, canonical_state(task), [
        ("GRASP", "tupperware.n.01_1"), ("PLACE_INSIDE", fridge), ("GRASP", "tupperware.n.01_2"),
        ("PLACE_INSIDE", fridge), ("GRASP", "apple.n.01_1"), ("PLACE_INSIDE", "tupperware.n.01_1"),
        ("GRASP", "apple.n.01_2"), ("PLACE_INSIDE", "tupperware.n.01_1")])
    pairs = task.goal.children[0]
    assert isinstance(pairs, Pairs) and pairs.type1 == "apple.n.01"
    assert planner.cost(pairs, _view(task, both), task) == 2.0
    apart = _apply(task, both, [("GRASP", "apple.n.01_2"), ("PLACE_INSIDE", "tupperware.n.01_2")])
    assert planner.cost(pairs, _view(task, apart), task) == 0.0
    assert heuristic.assignment_cost(np.array([[0.0, 2.0], [0.0, 2.0]]), 2) == 2.0
    assert heuristic.assignment_cost(np.array([[np.inf, np.inf], [0.0, 1.0]]), 2) == float("inf")


def test_plan_carrying_in_groceries_solves_it_through_the_pipeline(groceries):
    results = [planner.plan(groceries, variant=v) for v in planner.VARIANTS]
    assert all(r.solved and r.xml for r in results)
    plain = results[0]
    assert tuple(map(tuple, plain.actions)) == GROCERIES_PLAN      # the other tests' copy of this plan (tests/conftest.py)
    assert plain.actions[-1] == ("CLOSE", "car")
    assert {n for _, n in plain.actions} >= {"beefsteak_tomato", "carton_of_milk", "electric_refrigerator"}
    # NAVIGATE_TO precedes every manipulation of a new object, as the thesis' trees are written
    for (p0, n0), (p1, n1) in zip(plain.actions, plain.actions[1:]):
        if p1 not in ("NAVIGATE_TO", "RELEASE"):
            assert p0 == "NAVIGATE_TO" and n0 == n1
    goal, status = _run_canonical(groceries, [r.xml for r in results])
    assert goal.tolist() == [True, True, True]
    assert status.tolist() == [2, 2, 2]


def test_plan_fails_honestly_within_a_too_small_depth(groceries):
    res = planner.plan(groceries, max_depth=6)
    assert not res.solved and res.xml is None and res.actions == ()
    assert res.expanded_states > 0


#: The world has no way to put an egg both next to a tree and on the lawn: PLACE_NEXT_TO sets ontop(floor of
#: the room), and mjx_world.primitives.statics_from_task counts only ``floor.n.*`` as floors, not ``lawn.n.01``
#: (OmniGibson's garden ground). Remove the mark once the world treats the lawn as the garden's floor.
_WORLD_GAPS: dict[str, str] = {}   # activity -> why the world cannot reach its goal yet (none left)
_BUDGET = 120  # expanded states; every solvable Table 9 task needs at most 20


@pytest.fixture(scope="module")
def thesis_plans():
    """Each Table 9 task planned once on its canonical instance (omnigibson), and all plans executed through
    the real pipeline (compile -> evaluate), every task on one shared compiled runner."""
    out = {}
    for activity in THESIS15_ACTIVITIES:
        task = load_task(activity)
        res = planner.plan(task, max_expansions=_BUDGET)
        goal = status = ref = None
        if res.solved:
            g, st = _run_canonical(task, [res.xml])
            goal, status = bool(g[0]), int(st[0])
            ref = _run_reference(task, res)
        out[activity] = (res, goal, status, ref)
    return out


@pytest.mark.parametrize("activity", [pytest.param(a, marks=pytest.mark.xfail(reason=_WORLD_GAPS[a], strict=False))
                                      if a in _WORLD_GAPS else a for a in THESIS15_ACTIVITIES])
def test_planner_solves_every_thesis15_task_on_the_canonical_instance(thesis_plans, activity):
    """Acceptance (issue #4): the plan reaches the BDDL goal with SUCCESS when the JAX pipeline executes it."""
    res, goal, status, ref = thesis_plans[activity]
    assert res.solved, (activity, res.expanded_states)
    assert set(_tags(res.xml)) <= THESIS_EXECUTOR_TAGS
    assert (goal, status) == (True, 2), (activity, res.actions)
    assert ref == (True, True), (activity, res.actions)     # the reference world agrees, step by step


#: runnable (mjx_world.coverage) activities outside the thesis, with containers, toggles and doors
NON_THESIS = ("collecting_berries", "installing_a_printer", "lighting_fireplace", "opening_doors",
              # cleaning (WIPE / SOAK_*): soak the sponge in the detergent bottle first; wipe a crumb, soak the
              # rag in liquid soap, wipe the stain; switch the vacuum on before taking it
              "clean_a_dirty_tent", "clean_a_baking_stone", "clean_a_rug",
              # heating / cooling (mjx_world.thermal): a pie into the oven, which is then switched on; a frozen
              # fish warmed through
              "cook_a_frozen_pie", "thaw_frozen_fish",
              # thermal detours the relaxed cost used to hide (unsolved at budget 2000 before): the tupperware
              # goes into the fridge before the pies go into it, one pie per box (forpairs); fries and burger go
              # through the microwave before they go onto the platter
              "freeze_pies", "preparing_food_or_drink_for_sale")


@pytest.mark.parametrize("activity", NON_THESIS)
def test_planner_solves_non_thesis_runnable_activities(activity):
    from mjx_world.coverage import classify
    assert classify(activity, trace=False).runnable
    task = load_task(activity)
    res = planner.plan(task, max_expansions=_BUDGET)
    assert res.solved, (activity, res.expanded_states)
    goal, status = _run_canonical(task, [res.xml])
    assert goal.tolist() == [True] and status.tolist() == [2], (activity, res.actions)
    assert _run_reference(task, res) == (True, True), (activity, res.actions)


#: strict-profile activities: POUR (wine from the bucket into four bottles, corked: attached; fertilizer and
#: herbicide sprayed on a lawn; beans ladled into canisters), FOLD, and the contact relations a placement makes
#: (a fitted sheet overlaid on the bed; a quilt draped over a rail); a rag soaked in front of a rubbing-alcohol
#: sprayer before it lifts the stain; a bird cage whose goal only forbids what nothing puts there; a sponge taken
#: out of a closed cabinet (opened first), soaked under the sink once it is on
STRICT = ("adding_chemicals_to_lawn", "can_beans", "fold_bandanas", "changing_sheets", "clean_a_quilt",
          "clean_a_flat_panel_monitor", "set_up_a_bird_cage", "clean_a_longboard",
          # exhausted before: the turfs go onto the garden's floor (RELEASE drops them back on the lawn); the jar
          # filled with coffee it does not yet contain pours it out and back (a splitter vessel)
          "remove_sod", "cold_brew_coffee",
          # exhausted or timed out before: the fixed pot plants soaked by POUR from the held watering can; the
          # disinfectant poured only after the mud is wiped off, a wipe taking it along; the trousers washed
          # then dried (a washer's and a dryer's way); the cloves touching the lamb only once the lamb is on
          # the grill
          "watering_outdoor_flowers", "clean_a_baseball_glove", "clean_raw_denim", "cook_lamb")
#: as STRICT, 10-16 s each on the 2-core CPU (their own compiles): the polish poured after the stain is wiped
#: off (a wipe takes it along); the sponge covered from a cup filled in the running sink
STRICT_SLOW = ("polish_cymbals", "cleaning_up_after_an_event")


@pytest.mark.parametrize("activity,profile", [
    ("halve_an_egg", "omnigibson"), ("halve_an_egg", "strict"),
    # its world is the only one of this module with quantities (mjx_world.quantity) at 24 slots: a compile of the
    # planner's step and of the episode runner of its own, 30-80 s of the default run
    pytest.param("slicing_vegetables", "strict", marks=pytest.mark.slow)])
def test_planner_uses_transition_rules(activity, profile):
    """real(...) goals (mjx_world.transitions): take the knife, cut the egg into its halves; dice three
    vegetables (the rule composed through halves the task does not declare)."""
    task = load_task(activity)
    res = planner.plan(task, profile=profile, max_expansions=2000)
    assert res.solved and ("CUT", res.actions[-1][1]) in res.actions, (activity, res.expanded_states)
    goal, status = _run_canonical(task, [res.xml], profile=profile)
    assert goal.tolist() == [True] and status.tolist() == [2], (activity, res.actions)
    assert _run_reference(task, res, profile) == (True, True), (activity, res.actions)


@pytest.mark.parametrize("activity", STRICT + tuple(pytest.param(a, marks=pytest.mark.slow) for a in STRICT_SLOW))
def test_planner_solves_pouring_folding_and_contact_activities_in_strict(activity):
    from mjx_world.coverage import classify
    v = classify(activity, trace=False)
    assert v.runnable, v.reasons
    task = load_task(activity)
    res = planner.plan(task, profile="strict", max_expansions=2000)
    assert res.solved, (activity, res.expanded_states)
    goal, status = _run_canonical(task, [res.xml], profile="strict")
    assert goal.tolist() == [True] and status.tolist() == [2], (activity, res.actions)
    assert _run_reference(task, res, "strict") == (True, True), (activity, res.actions)
    if not v.runnable_omnigibson:      # the same plan fails under the thesis' bridge (a ghost primitive)
        goal, status = _run_canonical(task, [res.xml], profile="omnigibson")
        assert goal.tolist() == [False], activity


def test_thesis15_plans_are_short_and_navigate_before_acting(thesis_plans):
    """Plans are the thesis' shape: NAVIGATE_TO before each manipulation of a new object, no wasted steps
    beyond one navigation + action per goal atom changed (the relaxed goal distance bounds the length)."""
    for activity, (res, _g, _s, _r) in thesis_plans.items():
        if not res.solved:
            continue
        task = load_task(activity)
        h0 = planner.goal_distance(task, pview.as_view(jax.tree_util.tree_map(np.asarray, canonical_state(task))))
        manipulations = [a for a in res.actions if a[0] != "NAVIGATE_TO"]
        assert len(manipulations) <= 2 * h0, (activity, res.actions)
        near = None
        for prim, name in res.actions:
            if prim == "NAVIGATE_TO":
                near = name
            elif prim != "RELEASE" and not prim.startswith("PLACE_"):
                assert near == name, (activity, res.actions)


@pytest.mark.slow  # the strict profile's tables have another shape: a second compile of the episode runner
@pytest.mark.parametrize("activity", ["carrying_in_groceries", "picking_up_trash"])
def test_strict_profile_plans_solve_under_strict(activity):
    """Under ``strict`` (reachability, open containers) the plan differs and still works when executed there."""
    task = load_task(activity)
    res = planner.plan(task, profile="strict", max_expansions=_BUDGET)
    assert res.solved
    goal, status = _run_canonical(task, [res.xml], profile="strict")
    assert goal.tolist() == [True] and status.tolist() == [2]


def test_solve_keeps_a_row_per_activity_resumes_and_times_out(tmp_path, monkeypatch):
    """``--out``: a JSON line per activity as it finishes; a rerun (after a kill cut the last line off) plans
    only what is missing; ``--seconds`` stops a search and says so."""
    import json
    out = tmp_path / "rows.jsonl"
    rep = planner.solve(["turning_on_radio"], budget=200, out=str(out))
    assert rep["solved"] == 1 and rep["timed_out"] == []
    rows = [json.loads(x) for x in out.read_text().splitlines()]
    assert [(r["activity"], r["solved"], r["budget"]) for r in rows] == [("turning_on_radio", True, 200)]
    out.write_text(out.read_text() + '{"activity": "picking_up_tr')
    monkeypatch.setattr(cli, "plan", lambda *a, **k: (_ for _ in ()).throw(AssertionError("planned again")))
    rep = planner.solve(["turning_on_radio", "no_such_activity_xyz"], budget=200, out=str(out))
    assert rep["per_activity"]["turning_on_radio"]["solved"], "kept from the file, not planned again"
    assert "error" in rep["per_activity"]["no_such_activity_xyz"] and rep["activities"] == 2
    monkeypatch.undo()
    rep = planner.solve(["turning_on_radio"], budget=200, max_seconds=0.0)
    assert rep["solved"] == 0 and rep["timed_out"] == ["turning_on_radio"]


def test_solve_verify_checks_solved_plans_in_the_pipeline_and_the_reference_world(tmp_path, monkeypatch):
    """``--verify``: a solved row gets ``verified`` (pipeline and reference world both reach the goal) and the
    report counts it; a plan whose steps do not reach the goal fails the check and is named; a stored solved
    row without ``verified`` is planned again, one with it is kept."""
    import json
    out = tmp_path / "rows.jsonl"
    rep = planner.solve(["turning_on_radio"], budget=200, out=str(out))
    assert "verified" not in rep["per_activity"]["turning_on_radio"] and rep["checked"] == 0
    rep = planner.solve(["turning_on_radio"], budget=200, out=str(out), check=True)
    row = rep["per_activity"]["turning_on_radio"]
    assert row["verified"] == {"pipeline": True, "reference": True} and row["verify_seconds"] >= 0
    assert (rep["checked"], rep["verified"], rep["failed_checks"]) == (1, 1, [])
    assert json.loads(out.read_text().splitlines()[-1])["verified"]["reference"]
    # a plan cut short (its last step dropped) does not reach the goal: both checks fail
    real = cli.plan

    def short(*a, **k):
        res = real(*a, **k)
        return type(res)(xml=planner.to_xml(list(res.actions[:-1])), actions=res.actions[:-1],
                         expanded_states=res.expanded_states, solved=True, slots=res.slots[:-1])
    monkeypatch.setattr(cli, "plan", short)
    rep = planner.solve(["turning_on_radio"], budget=200, check=True)
    assert rep["per_activity"]["turning_on_radio"]["verified"] == {"pipeline": False, "reference": False}
    assert rep["failed_checks"] == ["turning_on_radio"] and rep["verified"] == 0


@pytest.mark.parametrize("activity,profile,holds", [("clean_a_stainless_steel_dishwasher", "strict", True),
                                                    ("turning_on_radio", "omnigibson", False)])
def test_verify_an_empty_plan_by_the_start_goal(activity, profile, holds):
    """A plan of no steps (the goal holds at the start: the full run's clean_a_stainless_steel_dishwasher under
    strict) is no BT.CPP tree (an empty Sequence): both checks read the goal of the untouched canonical
    instance, and an empty plan where the goal does not hold fails both."""
    empty = planner.PlanResult(xml=planner.to_xml([]), actions=(), expanded_states=0, solved=True, slots=())
    assert verify.check(load_task(activity), empty, profile) == {"pipeline": holds, "reference": holds}


def test_solve_with_workers_gives_the_rows_of_one_process(tmp_path):
    """``--workers 2``: spawned one-thread processes plan the activities; each row (solved, plan length,
    expansions) is the single process's, one JSON line per activity reaches ``out``, a crash stays a row."""
    import json
    # the smallest world of the module (8 slots, no dynamics): each worker compiles the step for what it plans
    acts = ["opening_doors", "no_such_activity_xyz"]
    out = tmp_path / "rows.jsonl"
    rep = planner.solve(acts, profile="strict", budget=200, out=str(out), workers=2)
    one = planner.solve(acts[:1], profile="strict", budget=200)
    for a in acts[:1]:
        got, want = rep["per_activity"][a], one["per_activity"][a]
        assert (got["solved"], got["actions"], got["expanded"]) == (want["solved"], want["actions"], want["expanded"])
    assert "error" in rep["per_activity"]["no_such_activity_xyz"]
    assert sorted(json.loads(x)["activity"] for x in out.read_text().splitlines()) == sorted(acts)


@pytest.mark.parametrize("activity", ["make_jamaican_jerk_seasoning", "clean_a_dirty_tent"])
def test_statically_pruned_candidates_fail_in_the_reference_world(activity):
    """A candidate the expander never evaluates because its target lacks an ability its primitive's checks read
    (expand.static_feasible), or because of what the hand holds (a CUT without a slicer, a POUR with nothing
    to pour), fails in the reference world, with the hand empty and holding each movable candidate object; the
    pruning is not empty on a recipe task."""
    from bt_compile import status as S
    from mjx_world.reference import ReferenceWorld
    task = load_task(activity)
    state = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    cands = candidates.candidate_steps(task, "strict", state)
    expander = expand.Expander(task, "strict", cands)
    pruned = [c for c, ok in zip(cands, expander.static_ok) if not ok]
    assert pruned or activity != "make_jamaican_jerk_seasoning"
    world = ReferenceWorld(task, "strict", state)
    grasps = [None] + [o for p, o in cands if p == "GRASP"]
    tool_pruned = 0
    for held in grasps:
        world.reset(state)
        if held is not None:
            assert world.step("NAVIGATE_TO", [held])[0] == S.SUCCESS
            if world.step("GRASP", [held])[0] != S.SUCCESS:
                continue
        start = world.state()
        # and those the held object rules out: a CUT / WIPE without the tool's ability (expand.held_rules), a
        # POUR with nothing to pour (Expander.gives_nothing)
        by_hand = [c for k, c in enumerate(cands) if held is not None and not expander.held_ok[k, held]]
        if expander.gives_nothing(start):
            by_hand += [c for k, c in enumerate(cands) if expander.pours[k]]
        tool_pruned += len(by_hand)
        for prim, obj in pruned + by_hand:
            world.reset(start)
            world.step("NAVIGATE_TO", [obj])
            assert world.step(prim, [obj])[0] == S.FAILURE, (held, prim, task.object_names[obj])
    assert tool_pruned or activity != "make_jamaican_jerk_seasoning"


def test_planner_solves_a_blender_recipe_through_the_pipeline():
    """make_jamaican_jerk_seasoning (strict): chili and two cloves from the closed fridge into the blender,
    brown sugar and cayenne poured in, the blender switched on, the seasoning poured into the bowl; the plan
    reaches the goal through mjx_world.evaluate on the canonical instance and in the reference world."""
    task = load_task("make_jamaican_jerk_seasoning")
    res = planner.plan(task, profile="strict", max_expansions=2000)
    assert res.solved, res.expanded_states
    assert ("OPEN", "electric_refrigerator") in res.actions and ("TOGGLE_ON", "blender") in res.actions
    goal, status = _run_canonical(task, [res.xml], profile="strict")
    assert goal.tolist() == [True] and status.tolist() == [2], res.actions
    assert _run_reference(task, res, "strict") == (True, True), res.actions


def test_planner_solves_a_stove_recipe_whose_inputs_must_be_uncooked():
    """make_applesauce (strict): bddl's rule wants the apples ``cooked`` false, and the stove that heats the
    saucepan cooks them in the same step; the rule fires on the states the apples had before heat acted
    (mjx_world.transitions.fire's ``unary_start``), as OmniGibson checks rules every simulation step. Before
    that, the stove cooked the apples first and the recipe could never fire."""
    _solves_strict_recipe("make_applesauce", [("TOGGLE_ON", "stove")], max_expansions=2000)


def _solves_strict_recipe(act: str, steps, max_expansions: int = 1000):
    """Plan ``act`` under strict: solved, the plan has ``steps``, and it reaches the goal through the episode
    pipeline on the canonical instance and in the reference world."""
    task = load_task(act)
    res = planner.plan(task, profile="strict", max_expansions=max_expansions)
    assert res.solved, res.expanded_states
    assert all(s in res.actions for s in steps), res.actions
    goal, status = _run_canonical(task, [res.xml], profile="strict")
    assert goal.tolist() == [True] and status.tolist() == [2], res.actions
    assert _run_reference(task, res, "strict") == (True, True), res.actions


@pytest.mark.slow  # the module's only 32-slot recipe world (its own compiles) and a search of ~1000 states
def test_planner_solves_a_soup_whose_vegetables_are_diced_in_the_pot_and_whose_chicken_must_stay_raw():
    """make_soup (strict): the diced carrot and celery come from cutting them inside the stockpot (a cut
    object's pieces land in what holds it; cut in the fridge they are lost), and the raw chicken goes in
    before the stove heats the pot (once cooked it can never be the rule's input). The heuristic charges the
    cut (input into the pot, a knife, CUT) and a stove already on before the chicken is in."""
    _solves_strict_recipe("make_soup", [("CUT", "carrot"), ("CUT", "celery")])


@pytest.mark.slow  # ~20 s of search alone (309 expansions at 40 slots), ~55 s on a shared machine
def test_planner_solves_a_chained_recipe_through_its_hidden_intermediate():
    """make_cookies (strict): the mixer makes the dough (an intermediate slot, ``future`` at the start) and the
    oven bakes it into six cookies; the heuristic counts what the dough still needs (its own rule) instead of
    one placement, so the search mixes before it bakes."""
    _solves_strict_recipe("make_cookies", [("TOGGLE_ON", "electric_mixer")])


@pytest.mark.slow  # a 24-slot recipe world of its own (compiles)
def test_planner_cuts_a_goal_system_inside_the_vessel_that_must_contain_it():
    """cook_peppers (strict): the goal wants the frying pan to contain the diced pepper, which a CUT makes
    where the pepper is. A ``contains`` atom costs its system's way into the pan (as a rule's system input:
    the pepper into the pan, a knife, CUT), not one step: cut in the fridge, the pieces can never be poured
    from there, and the search used to spend its time on that dead end (h = 1)."""
    task = load_task("cook_peppers")
    pan = next(o for o in range(task.n_objects) if planner.object_name(task, o, "strict") == "frying_pan")
    res = planner.plan(task, profile="strict", max_expansions=300)
    assert res.solved, res.expanded_states
    cuts = [i for i, (p, _o) in enumerate(res.slots) if p == "CUT"]
    assert cuts and any(p == "PLACE_INSIDE" and o == pan for p, o in res.slots[:cuts[0]]), res.actions
    goal, status = _run_canonical(task, [res.xml], profile="strict")
    assert goal.tolist() == [True] and status.tolist() == [2], res.actions
    assert _run_reference(task, res, "strict") == (True, True), res.actions


def test_planner_flips_breadcrumbs_off_under_strict():
    """rinsing_dishes (strict): breadcrumbs are a physical non-liquid system, which a FLIP sheds
    (mjx_world.particles.shedding); the planner tries FLIP on the goal's movable objects where a negative
    ``covered`` goal has such a system, and the heuristic charges it (an empty hand, FLIP)."""
    task = load_task("rinsing_dishes")
    res = planner.plan(task, profile="strict", max_expansions=200)
    assert res.solved, res.expanded_states
    assert sum(p == "FLIP" for p, _o in res.actions) == 3, res.actions
    goal, status = _run_canonical(task, [res.xml], profile="strict")
    assert goal.tolist() == [True] and status.tolist() == [2], res.actions
    assert _run_reference(task, res, "strict") == (True, True), res.actions


def test_a_timed_run_is_limited_by_the_clock_not_the_default_budget(monkeypatch):
    """``--seconds`` without ``--budget`` (the issue's ``--tasks all --seconds 60`` run) gets
    ``cli.TIMED_BUDGET`` expansions; an untimed run keeps 2000, and a given ``--budget`` wins."""
    seen = []
    monkeypatch.setattr(cli, "solve", lambda acts, **k: seen.append(k["budget"]) or cli.report({}, **k))
    for argv in (["--tasks", "turning_on_radio", "--seconds", "60"], ["--tasks", "turning_on_radio"],
                 ["--tasks", "turning_on_radio", "--seconds", "60", "--budget", "50"]):
        assert cli.main(argv) == 0
    assert seen == [cli.TIMED_BUDGET, 2000, 50]


def test_interchangeable_objects_are_stepped_once_and_mirror_each_other():
    """picking_up_trash's three soda cans are interchangeable (bench.planner.symmetry): the expander grasps
    one, and for every step it leaves out as a mirror image, the reference world's successor is its
    representative's successor with the two objects swapped; once one can is held, the other two still are
    interchangeable but not with the held one."""
    from bt_compile import status as S
    from mjx_world.reference import ReferenceWorld
    from bench.planner import symmetry
    task = load_task("picking_up_trash")
    state = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    cands = candidates.candidate_steps(task, "strict", state)
    expander = expand.Expander(task, "strict", cands)
    cans = [task.slot(f"can__of__soda.n.01_{i}") for i in (1, 2, 3)]
    assert any(set(cans) <= set(g) for g in expander.classes)
    world = ReferenceWorld(task, "strict", state)
    for step in range(2):
        rep = symmetry.representatives(expander.classes, state, task.capacity)
        mirror = expander.mirrors(state)
        assert mirror.any()
        for k in np.flatnonzero(mirror):
            prim, obj = cands[k]
            r = int(rep[obj])
            perm = np.arange(task.capacity)
            perm[[obj, r]] = [r, obj]
            outs = []
            for o in (obj, r):
                world.reset(state)
                ok = world.step("NAVIGATE_TO", [o])[0] == S.SUCCESS and world.step(prim, [o])[0] == S.SUCCESS
                outs.append((ok, world.state()))
            (ok_m, m), (ok_r, s_r) = outs
            assert ok_m == ok_r, (prim, obj)
            if ok_m:
                assert (np.asarray(m.binary) == np.asarray(s_r.binary)[:, perm][:, :, perm]).all(), (prim, obj)
                assert (np.asarray(m.unary) == np.asarray(s_r.unary)[:, perm]).all(), (prim, obj)
                assert int(m.held) == int(perm[int(s_r.held)]) if int(s_r.held) >= 0 else int(m.held) < 0
        idx, succ, ok = expander(state)
        grasped = [j for j in np.flatnonzero(ok) if cands[idx[j]] == ("GRASP", cans[0])]
        assert [cands[i] for i in idx if cands[i][0] == "GRASP" and cands[i][1] in cans] == [("GRASP", cans[0])] \
            if step == 0 else True
        if step == 0:
            state = jax.tree_util.tree_map(lambda x, j=grasped[0]: x[j], succ)
            rep = symmetry.representatives(expander.classes, state, task.capacity)
            assert rep[cans[0]] == cans[0] and rep[cans[1]] == rep[cans[2]] == cans[1]


def test_plan_supports_leave_out_what_nothing_stands_on():
    """cook_seafood_paella: PLACE_ON_TOP goes onto the stove, the pans, the counter, never onto a prawn or the
    knife (candidates.supports_for); every goal destination stays a support."""
    task = load_task("cook_seafood_paella")
    state = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    cands = candidates.candidate_steps(task, "strict", state)
    onto = {task.object_names[o] for p, o in cands if p == "PLACE_ON_TOP"}
    assert "stove.n.01_1" in onto and "frying_pan.n.01_1" in onto
    assert not {"prawn.n.01_1", "carving_knife.n.01_1", "clam.n.03_1"} & onto


def test_the_clock_is_part_of_a_state_only_where_something_reads_it():
    """preserving_meat's chicken thaws once out of the fridge, which neither its goal nor any rule reads: the
    search's states leave the ambient clock out (else each step is a new state and the plateau is endless);
    freeze_meat's goal reads frozen, so there the clock stays."""
    from bench.planner import tables
    meat = load_task("preserving_meat")
    assert not tables.clock_matters(meat) and tables.clock_matters(load_task("freeze_meat"))
    canon = jax.tree_util.tree_map(np.asarray, canonical_state(meat))
    later = canon.replace(clock=np.asarray(canon.clock) + 1)
    assert pview.state_key(canon, False) == pview.state_key(later, False)
    assert pview.state_key(canon) != pview.state_key(later)


def test_a_pour_into_a_closed_holder_costs_its_open_under_strict():
    """preserving_meat (strict): the jar the goal wants closed must be open for the chicken and the salt to be
    poured in, so closing it first is no progress (it used to be, and the search stalled behind it); the
    plan works through the pipeline and in the reference world."""
    from bench.planner.search import _openable
    task = load_task("preserving_meat")
    canon = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    jar = task.slot("hinged_jar.n.01_1")
    closed = _with_open(canon, jar, False)
    op = _openable(task, "strict")
    h0 = planner.goal_distance(task, pview.as_view(canon, op))
    assert planner.goal_distance(task, pview.as_view(closed, op)) > h0
    _solves_strict_recipe("preserving_meat", [("CLOSE", "hinged_jar")])


def test_worker_xla_flags_merge_with_the_users():
    """bench.planner's workers keep a user's XLA_FLAGS (a dump directory, their own thread setting) and add the
    one-thread flags the user did not set; with none set they get the planner's."""
    ours = cli._WORKER_ENV["XLA_FLAGS"]
    assert cli.merge_xla_flags(None, ours) == ours
    merged = cli.merge_xla_flags("--xla_dump_to=/tmp/d --xla_cpu_multi_thread_eigen=true", ours)
    assert merged.split() == ["--xla_dump_to=/tmp/d", "--xla_cpu_multi_thread_eigen=true",
                              "intra_op_parallelism_threads=1"]
    env = cli._worker_env({"XLA_FLAGS": "--xla_dump_to=/tmp/d"})
    assert env["XLA_FLAGS"].startswith("--xla_dump_to=/tmp/d ") and env["JAX_PLATFORMS"] == "cpu"


def test_stratified_sample_keeps_each_goal_category():
    """``--limit K --stratify``: each goal category in proportion, at least three (or all it has), seeded."""
    acts = ["turning_on_radio", "picking_up_trash", "carrying_in_groceries", "clean_a_rug", "clean_a_dirty_tent",
            "clean_a_baking_stone", "clean_a_quilt", "halve_an_egg"]
    cats = {a: planner.goal_category(load_task(a)) for a in acts}
    got = cli.stratified_sample(acts, 4, seed=0)
    assert got == sorted(got) and got == cli.stratified_sample(acts, 4, seed=0)
    for c in set(cats.values()):
        n = sum(v == c for v in cats.values())
        assert sum(cats[a] == c for a in got) == min(n, 3) or sum(cats[a] == c for a in got) >= 3


def _canon(activity):
    task = load_task(activity)
    return task, jax.tree_util.tree_map(np.asarray, canonical_state(task))


def test_a_goal_that_takes_objects_off_the_ground_may_put_them_on_other_ground():
    """remove_sod: RELEASE drops a turf on the garden's first ground, the lawn it must leave; PLACE_ON_TOP onto
    the garden's floor is a candidate. moving_stuff_to_storage negates only ``inside`` (RELEASE takes the
    textbook out of the carton): no extra ground there."""
    task, state = _canon("remove_sod")
    onto = {task.object_names[o] for p, o in candidates.candidate_steps(task, "strict", state) if p == "PLACE_ON_TOP"}
    assert {"lawn.n.01_1", "floor.n.01_1"} <= onto
    task, state = _canon("moving_stuff_to_storage")
    rel, _ = candidates._relevant(task, state)
    assert candidates._elsewhere(task, state, rel) == set()


def test_a_system_short_of_holders_gets_one_splitter_vessel():
    """fertilize_plants: one bucket of fertilizer (it empties into the first pot plant) for three plants: one
    beaker joins the candidates to pour into (the bucket keeps its filling) and out of again.
    passing_out_drinks has a holder per glass: no splitter."""
    task, state = _canon("fertilize_plants")
    rel, _ = candidates._relevant(task, state)
    assert [task.object_names[o] for o in candidates._splitters(task, state, rel)] == ["beaker.n.02_1"]
    cands = candidates.candidate_steps(task, "strict", state)
    assert ("POUR", task.slot("beaker.n.02_1")) in cands and ("GRASP", task.slot("beaker.n.02_1")) in cands
    task, state = _canon("passing_out_drinks")
    rel, _ = candidates._relevant(task, state)
    assert candidates._splitters(task, state, rel) == []


def test_contains_of_a_system_only_its_target_holds_costs_pouring_it_out_and_back():
    """cold_brew_coffee: the jar is filled with the coffee it must contain and nothing else holds it: grasp,
    pour out, grasp the other, pour back (4); poured into the sink (fixed, no source), it is lost (inf)."""
    task, state = _canon("cold_brew_coffee")
    jar, coffee, sink = (task.slot(n) for n in ("mason_jar.n.01_1", "ground_coffee.n.01_1", "sink.n.01_1"))
    assert heuristic._self_held_cost(task, jar, coffee, pview.as_view(state)) == 4.0
    b = np.array(state.binary)
    for rel in ("filled", "contains"):
        b[BINARY_SLOT[rel], jar, coffee] = False
        b[BINARY_SLOT[rel], sink, coffee] = True
    assert heuristic._self_held_cost(task, jar, coffee, pview.as_view(state.replace(binary=b))) == float("inf")


def test_a_nextto_whose_partner_must_still_move_counts_as_undone():
    """buy_school_supplies: the pencil next to the pencil box while the box is not yet on the checkout is no
    progress (moving the box clears it); with the box there it is."""
    task, state = _canon("buy_school_supplies")
    pencil, box, checkout = (task.slot(n) for n in ("pencil.n.01_1", "pencil_box.n.01_1", "checkout.n.03_1"))

    def h(on_checkout, nextto):
        b = np.array(state.binary)
        if on_checkout:
            b[BINARY_SLOT["ontop"], box, :] = False
            b[BINARY_SLOT["ontop"], box, checkout] = True
        b[BINARY_SLOT["nextto"], pencil, box] = b[BINARY_SLOT["nextto"], box, pencil] = nextto
        return planner.goal_distance(task, pview.as_view(state.replace(binary=b)))

    assert h(False, True) == h(False, False)
    assert h(True, True) < h(True, False)


def test_a_nextto_counts_as_undone_only_where_its_side_must_move_itself():
    """A nextto-only requirement moves its object only where no partner can come instead: the bowls (their goal
    is only to be filled) can be put next to the plates, so no plate is a mover and a water bottle next to a
    plate not yet next to a bowl is progress (serving_food_at_a_homeless_shelter lost its plan to it); the fork
    must go to the plate, which has the place mat to reach, so the fork is a mover, the teaspoon (next to the
    fork, which can come to it) is not."""
    task, state = _canon("serving_food_at_a_homeless_shelter")
    assert heuristic.movers(task, pview.as_view(state)) == frozenset()
    plate, bottle = (int(np.flatnonzero(task.domain(t))[0]) for t in ("plate.n.04", "water_bottle.n.01"))

    def h(nextto):
        b = np.array(state.binary)
        b[BINARY_SLOT["nextto"], plate, bottle] = b[BINARY_SLOT["nextto"], bottle, plate] = nextto
        return planner.goal_distance(task, pview.as_view(state.replace(binary=b)))

    assert h(True) < h(False)
    task, state = _canon("set_a_table_for_a_tea_party")
    moving = heuristic.movers(task, pview.as_view(state))
    assert task.slot("tablefork.n.01_1") in moving and task.slot("teaspoon.n.02_1") not in moving
    assert task.slot("plate.n.04_1") in heuristic._anchored(task)


def test_a_recipe_cuts_only_what_a_rule_takes():
    """make_seafood_stew reads no sliced / diced: CUT goes to the pepper, cloves and tomato its dicing rules take,
    never to the prawns (cut in their box they are only marked sliced, a new state of equal cost); a goal that
    reads sliced keeps CUT for what it needs (halve_an_egg)."""
    task, state = _canon("make_seafood_stew")
    cut = {task.object_names[o] for p, o in candidates.candidate_steps(task, "strict", state) if p == "CUT"}
    assert {"bell_pepper.n.02_1", "clove.n.03_1", "beefsteak_tomato.n.01_1"} <= cut
    assert not any(n.startswith(("prawn", "clam", "scallop")) for n in cut), cut
    task, state = _canon("halve_an_egg")
    assert ("CUT", task.slot("hard-boiled_egg.n.01_1")) in candidates.candidate_steps(task, "strict", state)


def test_a_heat_source_is_no_vessel_of_its_own_heat_rule():
    """making_a_snack: the microwave is among the melted cheese rule's vessels, but a source acts on what is in
    or on it, never on itself: starting the rule there is a dead end (inf), in a tupperware it is a way to the
    microwave and its switch."""
    from mjx_world.predicates import UNARY_SLOT as U
    task, state = _canon("making_a_snack")
    ts = heuristic.tables.transitions(task)
    melted = task.slot("melted__grated_cheese.n.01_1")
    r = int(np.flatnonzero(np.asarray(ts.out_sys)[:, melted])[0])
    v = pview.as_view(state)
    exists = v.present & ~v.unary[U["future"]]
    vessels = np.array([task.slot("microwave.n.02_1"), task.slot("tupperware.n.01_2")])
    none = np.zeros(2, bool)
    starts = heuristic._rule_starts(task, ts, r, vessels, v, exists, none, none)
    assert starts[0] == float("inf") and np.isfinite(starts[1]) and starts[1] > 1, starts


def test_a_placement_of_what_is_in_a_closed_container_costs_its_open_under_strict():
    """putting_meal_on_plate: the porkchop in the closed oven costs OPEN, grasp, place (3) to put on its plate,
    two once the oven is open, so opening the oven (which the goal wants closed again) is no step away from the
    goal; the omnigibson view (no closed containers to open) keeps grasp + place."""
    task, state = _canon("putting_meal_on_plate")
    oven = task.slot("oven.n.01_1")
    atom = task.goal.children[1]
    assert atom.pred == "ontop" and atom.args[0].slot == task.slot("porkchop.n.01_2")
    openable = np.asarray(task.abilities["openable"], bool)[: task.capacity]
    u = np.array(state.unary)
    u[UNARY_SLOT["open"], oven] = False
    shut = state.replace(unary=u)
    assert heuristic.cost(atom, pview.as_view(shut, openable=openable), task) == 3.0
    assert heuristic.cost(atom, pview.as_view(state, openable=openable), task) == 2.0
    assert heuristic.cost(atom, pview.as_view(shut), task) == 2.0


def test_no_regrasp_where_waiting_cannot_help_and_a_closed_outer_container_costs_its_open():
    """freeze_pies wants its pies frozen, never thawed: the ambient clock can only clear frozen, so GRASP of the
    pie already in hand (a step that changes only the clock, a new state each time) is no candidate; and the
    pie put inside a tupperware in the closed fridge costs the fridge's OPEN (strict's PLACE_INSIDE needs its
    target in no closed container)."""
    task, state = _canon("freeze_pies")
    assert not heuristic.tables.lapse_helps(task)
    pie, box, fridge = (task.slot(n) for n in ("apple_pie.n.01_1", "tupperware.n.01_1", "electric_refrigerator.n.01_1"))
    cands = candidates.candidate_steps(task, "strict", state)
    ex = expand.Expander(task, "strict", cands)
    grasp = cands.index(("GRASP", pie))
    assert ex.pruned(state)[grasp] and not ex.pruned(state.replace(held=np.int32(pie)))[grasp]
    b = np.array(state.binary)
    b[BINARY_SLOT["inside"], box, :] = False
    b[BINARY_SLOT["inside"], box, fridge] = True
    atom = Atom("inside", (Const(pie, "apple_pie.n.01_1"), Const(box, "tupperware.n.01_1")))
    openable = np.asarray(task.abilities["openable"], bool)[: task.capacity]
    u = np.array(state.unary)
    view = lambda is_open: pview.as_view(state.replace(binary=b, unary=u.copy() if not is_open else _opened(u, fridge),
                                                       held=np.int32(pie)), openable=openable)
    assert heuristic.cost(atom, view(False), task) == 2.0 and heuristic.cost(atom, view(True), task) == 1.0


def _opened(u, o):
    u = u.copy()
    u[UNARY_SLOT["open"], o] = True
    return u


def test_a_fixed_plant_whose_goal_wants_it_saturated_is_a_pour_target():
    """watering_outdoor_flowers: the pot plants are fixed (only a held tool is ever soaked by SOAK_*), but a POUR
    onto a particle remover of the poured system saturates it; POUR onto each plant and the can's GRASP are
    candidates."""
    task, state = _canon("watering_outdoor_flowers")
    plants = [task.slot(f"pot_plant.n.01_{i}") for i in (1, 2)]
    assert candidates._soaked_by_pour(task, state) == plants
    cands = candidates.candidate_steps(task, "strict", state)
    assert all(("POUR", p) in cands for p in plants) and ("GRASP", task.slot("watering_can.n.01_1")) in cands


def test_a_cover_a_wipe_still_due_takes_along_is_undone_and_nothing_wipes_itself_under_strict():
    """clean_a_baseball_glove: the rag that wipes the mud off removes the disinfectant too, so the disinfectant
    poured first is no progress (its cover cost while the mud is on; inf once the bottle is empty); under
    strict the glove, a remover of mud, is no tool for its own mud (omnigibson's WIPE lets a tool wipe itself)."""
    task, state = _canon("clean_a_baseball_glove")
    glove, dis, mud, bottle = (task.slot(n) for n in ("baseball_glove.n.01_1", "disinfectant.n.01_1", "mud.n.03_1",
                                                      "disinfectant__bottle.n.01_1"))
    atom = Atom("covered", (Const(glove, "baseball_glove.n.01_1"), Const(dis, "disinfectant.n.01_1")))
    b = np.array(state.binary)
    b[BINARY_SLOT["covered"], glove, dis] = True
    assert heuristic.cost(atom, pview.as_view(state.replace(binary=b)), task) == 2.0     # grasp the bottle, POUR
    b[BINARY_SLOT["filled"], bottle, dis] = False
    assert heuristic.cost(atom, pview.as_view(state.replace(binary=b)), task) == float("inf")
    b[BINARY_SLOT["covered"], glove, mud] = False                                        # the mud is off: done
    assert heuristic.cost(atom, pview.as_view(state.replace(binary=b)), task) == 0.0
    held = state.replace(held=np.int32(glove))
    # the rag: grasp, soak (the sink's water), WIPE; the glove in hand would be 1 step (already soaked aside)
    assert heuristic._uncover_cost(task, mud, pview.as_view(held, wipes_self=False), glove) == 3.0
    assert pview.tool_wipes_itself("omnigibson") and not pview.tool_wipes_itself("strict")


def test_a_washer_cleans_and_a_dryer_dries():
    """clean_raw_denim: no tool removes the dirt, a running washer does (the trousers into it, TOGGLE_ON; under
    strict its OPEN first) and leaves them saturated with water, which a running dryer dries: the water not on
    them yet costs the dryer's way already (OPEN, grasp, place, TOGGLE_ON)."""
    task, state = _canon("clean_raw_denim")
    jeans, dirt, water = (task.slot(n) for n in ("long_trousers.n.01_1", "dirt.n.02_1", "water.n.06_1"))
    openable = np.asarray(task.abilities["openable"], bool)[: task.capacity]
    view = pview.as_view(state, openable=openable)
    assert heuristic._uncover_cost(task, dirt, view, jeans) == 4.0
    wet = Atom("saturated", (Const(jeans, "long_trousers.n.01_1"), Const(water, "water.n.06_1")))
    assert heuristic.cost(Not(wet), view, task) == 4.0
