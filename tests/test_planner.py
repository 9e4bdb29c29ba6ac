"""bench.planner: plans are valid thesis-executor XML, name objects resolvably, and solve tasks when executed
through the real pipeline (bt_compile -> mjx_world.episodes.run_episodes)."""
from __future__ import annotations

import jax
import numpy as np
import pytest

from bench import planner
from bt_compile.parse import parse
from mjx_world import names
from mjx_world.generator import canonical_state
from mjx_world.goal import compile_goal
from mjx_world.predicates import UNARY_SLOT
from mjx_world.task import load_task
from mjx_world.thesis_tasks import THESIS15_ACTIVITIES

THESIS_EXECUTOR_TAGS = {"Sequence", "Fallback", "RetryUntilSuccessful", "Action"}


def _tags(xml: str) -> list[str]:
    doc = parse(xml).doc
    assert doc is not None, xml
    return [n.tag for n in doc.tree("MainTree").root.walk()]


def _run_canonical(task, xmls, profile="omnigibson"):
    """Execute XML plans through the real pipeline on the canonical instance: (goal bool[S], status int[S])."""
    from bt_compile.program import stack
    from mjx_world.episodes import canonical_instances, compile_sample, run_episodes
    compiled = [compile_sample(x, task, profile=profile, is_xml=True).compiled for x in xmls]
    assert all(c.program is not None for c in compiled), [c.failure_class for c in compiled]
    res = run_episodes(stack([c.program for c in compiled]), canonical_instances(task, 1), jax.random.PRNGKey(0),
                       task=task, profile=profile)
    return np.asarray(res.goal_satisfied)[:, 0], np.asarray(res.status)[:, 0]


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
    assert planner.goal_distance(task, planner._as_view(state)) == 1.0
    unary = state.unary.copy()
    unary[UNARY_SLOT["toggled_on"], radio] = True
    done = state.replace(unary=unary)
    assert planner.goal_distance(task, planner._as_view(done)) == 0.0
    assert bool(compile_goal(task)(done)[0])
    # a placement goal costs grasp + place per object still to move
    trash = load_task("picking_up_trash")
    view = planner._as_view(jax.tree_util.tree_map(np.asarray, canonical_state(trash)))
    assert planner.goal_distance(trash, view) == 6.0


def test_plan_carrying_in_groceries_solves_it_through_the_pipeline(groceries):
    results = [planner.plan(groceries, variant=v) for v in planner.VARIANTS]
    assert all(r.solved and r.xml for r in results)
    plain = results[0]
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


@pytest.mark.slow
@pytest.mark.parametrize("activity", THESIS15_ACTIVITIES)
def test_planner_solves_every_thesis15_task_on_the_canonical_instance(activity):
    """Acceptance: every Table 9 task, all three variants, verified by the JAX pipeline (omnigibson)."""
    task = load_task(activity)
    results = [planner.plan(task, variant=v) for v in planner.VARIANTS]
    assert all(r.solved for r in results), activity
    for xml in (r.xml for r in results):
        assert set(_tags(xml)) <= THESIS_EXECUTOR_TAGS
    goal, _status = _run_canonical(task, [r.xml for r in results])
    assert goal.all(), (activity, results[0].actions)
