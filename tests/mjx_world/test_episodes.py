"""mjx_world.evaluate (the task-independent, device-gathering runner, the device goal) and the host (NumPy) goal.

References not written here: bddl's own goal evaluation (``bddl_evaluate`` of test_goal_vs_bddl, over bddl's
trivial backend) for the host goal and for the goal of every final state of real episodes; the recorded
OmniGibson verdicts are the calibration's business (bench.calibration), not this file's.
"""
import sys
from pathlib import Path

import jax
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[1]))
from test_goal_vs_bddl import bddl_evaluate, random_states  # noqa: E402

from mjx_world import episodes as E, evaluate as V  # noqa: E402
from mjx_world.generator import sample_instances  # noqa: E402
from mjx_world.goal import compile_goal_host  # noqa: E402
from mjx_world.state import empty_state  # noqa: E402
from mjx_world.task import load_task  # noqa: E402
from bench.thesis.tasks import ACTIVITY_OF, THESIS15  # noqa: E402

# thesis activities plus one activity per connective / quantifier the thesis tasks do not use
GOAL_ACTIVITIES = sorted({ACTIVITY_OF[t] for t in THESIS15}) + [
    "assembling_gift_baskets", "buying_groceries", "buy_meat_from_a_butcher", "boxing_food_after_dinner"]

PLANS = {   # hand-written trees (inputs, not expected results): one reaches the goal, one does not
    "turning_on_radio": (
        '<root BTCPP_format="4"><BehaviorTree ID="MainTree"><Sequence>'
        '<Action ID="NAVIGATE_TO" obj="radio_receiver"/><Action ID="TOGGLE_ON" obj="radio_receiver"/>'
        '</Sequence></BehaviorTree></root>',
        '<root BTCPP_format="4"><BehaviorTree ID="MainTree"><Sequence>'
        '<Action ID="NAVIGATE_TO" obj="radio_receiver"/></Sequence></BehaviorTree></root>'),
    "putting_away_Halloween_decorations": (   # 24 slots: a different capacity from the radio's 16
        '<root BTCPP_format="4"><BehaviorTree ID="MainTree"><Sequence>'
        '<Action ID="NAVIGATE_TO" obj="cabinet"/><Action ID="OPEN" obj="cabinet"/></Sequence></BehaviorTree></root>',
        '<root BTCPP_format="4"><BehaviorTree ID="MainTree"><Sequence>'
        '<Action ID="NAVIGATE_TO" obj="nowhere_object"/></Sequence></BehaviorTree></root>'),
}


def _batch(task, states):
    base = empty_state(task.capacity)
    b = jax.tree_util.tree_map(lambda x: np.broadcast_to(np.asarray(x), (len(states),) + x.shape), base)
    return b.replace(present=np.stack([s[0] for s in states]), unary=np.stack([s[1] for s in states]),
                     binary=np.stack([s[2] for s in states]))


@pytest.mark.parametrize("activity", GOAL_ACTIVITIES)
def test_host_goal_agrees_with_bddl_on_random_states(activity):
    task = load_task(activity)
    states = random_states(task, 12, seed=7)
    sat, terms = compile_goal_host(task)(_batch(task, states))
    assert sat.shape == (12,) and terms.shape == (12, len(task.goal_terms))
    for k, (present, unary, binary) in enumerate(states):
        ok, sat_idx = bddl_evaluate(task, present, unary, binary)
        assert [i for i in range(len(task.goal_terms)) if terms[k, i]] == sat_idx, (activity, k)
        assert bool(sat[k]) == ok, (activity, k)
    # leading batch axes of any rank: [2, 6] gives the same verdicts reshaped
    sat2, _ = compile_goal_host(task)(jax.tree_util.tree_map(lambda x: x.reshape((2, 6) + x.shape[1:]),
                                                             _batch(task, states)))
    assert sat2.reshape(-1).tolist() == sat.tolist()
    # the device form (goal.compile_goal, as the evaluator runs it on padded final states) equals the host form
    cap = V.capacity_bucket(task.capacity)
    dsat, dterms = V._goal(task, cap)(V.pad_state(jax.tree_util.tree_map(np.asarray, _batch(task, states)), cap))
    assert np.array_equal(np.asarray(dsat), sat) and np.array_equal(np.asarray(dterms), terms), activity


def _samples(task, activity):
    return [E.compile_sample(x, task, is_xml=True, id=f"{activity}/{i}") for i, x in enumerate(PLANS[activity])]


@pytest.fixture(scope="module")
def two_tasks():
    """Two tasks of different capacity and S, run with the same buckets: (task, samples, instances, result)."""
    out = {}
    for activity in PLANS:
        task = load_task(activity)
        smp = _samples(task, activity)
        assert all(s.runnable for s in smp), [s.compiled.diagnostics for s in smp]
        inst = sample_instances(task, jax.random.PRNGKey(3), 5)
        progs = E.stack_samples(smp, 16)
        out[activity] = (task, smp, inst, progs)
    before = V.TRACE_COUNT["batched"]
    for activity, (task, smp, inst, progs) in out.items():
        res = V.evaluate(progs, task, inst, jax.random.PRNGKey(0), program_bucket=16, capacity=32, final=True)
        out[activity] = (task, smp, inst, progs, res)
    return out, V.TRACE_COUNT["batched"] - before


def test_one_compiled_runner_serves_both_tasks(two_tasks):
    out, traces = two_tasks
    assert traces <= 1          # 0 when another test of this process compiled the same buckets first
    caps = {a: v[0].capacity for a, v in out.items()}
    assert len(set(caps.values())) == 2, caps   # the two tasks really differ in capacity


def test_final_states_goal_matches_bddl_and_flattening_keeps_sample_instance_order(two_tasks):
    out, _ = two_tasks
    for activity, (task, smp, inst, progs, (res, final)) in out.items():
        assert res.status.shape == (2, 5) and res.goal_terms.shape == (2, 5, len(task.goal_terms))
        assert final.present.shape == (2, 5, task.capacity)
        for i in range(2):
            for j in range(5):
                ok, sat_idx = bddl_evaluate(task, final.present[i, j], final.unary[i, j], final.binary[i, j])
                assert bool(res.goal_satisfied[i, j]) == ok, (activity, i, j)
        # as written: only the radio's first plan reaches its goal (canonical instance)
        assert res.goal_satisfied[:, 0].tolist() == [activity == "turning_on_radio", False], activity
        # one sample alone (other row indices, another padding of the chunk) gives the same episodes
        for i in range(2):
            one = V.evaluate(E.stack_samples([smp[i]], 16), task, inst, jax.random.PRNGKey(0),
                             program_bucket=16, capacity=32)
            assert np.array_equal(np.asarray(one.status)[0], np.asarray(res.status)[i])
            assert np.array_equal(np.asarray(one.goal_terms)[0], np.asarray(res.goal_terms)[i])
            assert np.array_equal(np.asarray(one.n_actions)[0], np.asarray(res.n_actions)[i])


def test_verdicts_of_evaluate_samples_follow_the_episodes(two_tasks):
    out, _ = two_tasks
    task, smp, inst, _progs, (res, _final) = out["putting_away_Halloween_decorations"]
    verdict, goal0 = V.evaluate_samples(smp, task, inst, jax.random.PRNGKey(0), bucket=16)
    v = V.verdict_dicts(smp, task, verdict, goal0)
    assert len(v) == 2 and all(len(r) == 5 for r in v)
    assert [x["success"] for x in v[0]] == np.asarray(res.goal_satisfied)[0].tolist()
    assert v[1][0]["failure"]["klass"] == "unknown_object"      # an unresolvable name fails NAVIGATE_TO
