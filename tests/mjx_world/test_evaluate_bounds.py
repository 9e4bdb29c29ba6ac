"""The evaluator is bounded by construction: hostile trees end with a classified ``tick_limit`` verdict naming the
exhausted bound, in both profiles, each under a per-test time limit, and mixing them into a batch of normal trees
changes none of the normal verdicts.

Before the wake-up bound ended the episode, ``RetryUntilSuccessful num_attempts="-1"`` over a failing GRASP ran
1000 ticks x 65 micro-ticks of world steps (about an hour on a 2-core CPU: "a hang"). BehaviorTree.CPP itself never
returns from ``tickOnce`` on these trees (its wake-up loop has no bound), so there is no BT.CPP verdict to compare
with; the trees with a BT.CPP answer are the normal ones, covered by the differential tests.
"""
import jax
import numpy as np
import pytest

from mjx_world import episodes as E, evaluate as V
from mjx_world.task import load_task

ACTIVITY = "turning_on_radio"
NAV = '<Action ID="NAVIGATE_TO" obj="radio_receiver"/>'        # succeeds again and again
FAIL = '<Action ID="GRASP" obj="nothing_here"/>'                # fails (an unknown object)
ON = '<Action ID="TOGGLE_ON" obj="radio_receiver"/>'


def _xml(body: str) -> str:
    return f'<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">{body}</BehaviorTree></root>'


NORMAL = [_xml(f"<Sequence>{NAV}{ON}</Sequence>"),                                   # reaches the goal
          _xml(f"<Sequence>{NAV}</Sequence>"),                                       # goal unmet
          _xml(f'<RetryUntilSuccessful num_attempts="3">{FAIL}</RetryUntilSuccessful>')]   # precondition

# (id, tree, the bound it must exhaust). The omnigibson profile compiles the thesis executor's dialect (Sequence,
# Fallback, Parallel, RetryUntilSuccessful, Timeout): its verdict for the other trees is the front end's
# ``unsupported_node`` (classified, never run); the Retry trees run in both profiles.
HOSTILE = [
    ("retry_forever_failing", f'<RetryUntilSuccessful num_attempts="-1">{FAIL}</RetryUntilSuccessful>', "wake-ups"),
    ("retry_forever_fallback", f'<RetryUntilSuccessful num_attempts="-1"><Fallback>{FAIL}{FAIL}</Fallback>'
                               '</RetryUntilSuccessful>', "wake-ups"),
    ("retry_nested", '<RetryUntilSuccessful num_attempts="-1"><RetryUntilSuccessful num_attempts="-1"><Sequence>'
                     f'{NAV}{FAIL}</Sequence></RetryUntilSuccessful></RetryUntilSuccessful>', "wake-ups"),
    ("retry_huge", f'<RetryUntilSuccessful num_attempts="2000000000">{FAIL}</RetryUntilSuccessful>', "wake-ups"),
    ("retry_forever_running", '<RetryUntilSuccessful num_attempts="-1"><Timeout msec="80"><KeepRunningUntilFailure>'
                              f'{NAV}</KeepRunningUntilFailure></Timeout></RetryUntilSuccessful>', "ticks"),
    ("repeat_forever", f'<Repeat num_cycles="-1">{NAV}</Repeat>', "wake-ups"),
    ("keep_running_forever", f"<KeepRunningUntilFailure>{NAV}</KeepRunningUntilFailure>", "ticks"),
    ("nested_loops", '<Repeat num_cycles="-1"><RetryUntilSuccessful num_attempts="-1"><Fallback>'
                     f'{FAIL}<AlwaysSuccess/></Fallback></RetryUntilSuccessful></Repeat>', "wake-ups"),
    ("parallel_negative_thresholds", '<Parallel success_count="-1" failure_count="-1"><KeepRunningUntilFailure>'
                                     f'{NAV}</KeepRunningUntilFailure>{NAV}</Parallel>', "ticks"),
    ("while_do_else_loop", f'<KeepRunningUntilFailure><WhileDoElse><AlwaysSuccess/>{NAV}<AlwaysFailure/>'
                           '</WhileDoElse></KeepRunningUntilFailure>', "ticks"),
    ("repeat_while_do_else", f'<Repeat num_cycles="-1"><WhileDoElse><AlwaysSuccess/>{NAV}<AlwaysFailure/>'
                             '</WhileDoElse></Repeat>', "wake-ups"),
    ("huge_num_cycles", f'<Repeat num_cycles="2000000000">{NAV}</Repeat>', "wake-ups"),
]
BOTH_PROFILES = {"retry_forever_failing", "retry_forever_fallback", "retry_nested", "retry_huge"}
S_BATCH = 8     # every batch of this file has this many samples: one executable for all of them


@pytest.fixture(scope="module")
def task():
    return load_task(ACTIVITY)


def _run(task, xmls, profile):
    smp = [E.compile_sample(x, task, profile=profile, is_xml=True, id=str(i)) for i, x in enumerate(xmls)]
    v, goal0 = V.evaluate_samples(smp, task, E.canonical_instances(task, 1), jax.random.PRNGKey(0), profile=profile,
                                  bucket=V.MIN_BUCKET)
    return smp, v, V.verdict_dicts(smp, task, v, goal0)


@pytest.fixture(scope="module", params=["omnigibson", "strict"])
def normal(request, task):
    """The normal trees alone (cycled to S_BATCH): their verdicts, the reference for the mixed batches."""
    xmls = [NORMAL[i % len(NORMAL)] for i in range(S_BATCH)]
    return request.param, _run(task, xmls, request.param)[2][:len(NORMAL)]


@pytest.mark.timeout(600)   # the first test of a profile also compiles the runner (about a minute on 2 busy cores)
@pytest.mark.parametrize("name,body,bound", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_tree_ends_with_tick_limit_naming_its_bound(task, normal, name, body, bound):
    profile, want = normal
    xmls = [_xml(body)] + [NORMAL[i % len(NORMAL)] for i in range(S_BATCH - 1)]
    smp, v, verdicts = _run(task, xmls, profile)
    hostile = verdicts[0][0]
    if profile == "omnigibson" and name not in BOTH_PROFILES:   # not the thesis executor's dialect
        assert not smp[0].runnable and hostile["failure"]["klass"] == "unsupported_node", (name, hostile)
        bound = None
    else:
        assert smp[0].runnable, (name, profile, smp[0].compiled.failure_class, smp[0].compiled.diagnostics)
    if bound is not None:
        assert hostile["failure"]["klass"] == "tick_limit", (name, profile, hostile)
        assert V.BOUND_NAMES[int(v.bound[0, 0])] == bound, (name, profile, hostile)
        detail = hostile["failure"]["detail"]
        assert detail.startswith(bound if bound != "ticks" else "root RUNNING after 1000 ticks"), detail
        assert not hostile["success"] and hostile["ticks"] >= 1
    # the normal trees of the same batch keep their verdicts
    for k in range(len(NORMAL)):
        assert verdicts[1 + k][0] == want[k][0], (name, profile, k)


def test_normal_trees_exhaust_no_bound(normal):
    profile, want = normal
    assert [w[0]["failure"]["klass"] for w in want] == ["none", "goal_unmet", "unknown_object"], (profile, want)


@pytest.mark.timeout(600)
def test_bounds_are_arguments_not_hangs(task):
    """A small max_ticks is exhausted as ticks (the bound is the caller's, the verdict still classified)."""
    smp = [E.compile_sample(_xml(f"<KeepRunningUntilFailure>{NAV}</KeepRunningUntilFailure>"), task, is_xml=True,
                            profile="strict")]
    v, goal0 = V.evaluate_samples(smp * S_BATCH, task, E.canonical_instances(task, 1), jax.random.PRNGKey(0),
                                  bucket=V.MIN_BUCKET, max_ticks=7, profile="strict")
    d = V.verdict_dicts(smp, task, v, goal0)[0][0]
    assert d["failure"] == {"klass": "tick_limit", "primitive": None, "detail": "root RUNNING after 7 ticks"}
    assert int(v.ticks[0, 0]) == 7 and int(v.n_actions[0, 0]) == 7 and np.all(v.bound == V.BOUND_TICKS)
