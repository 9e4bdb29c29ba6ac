"""bench.throughput: the CLI prints the contract's JSON object, and the baselines it times (BT.CPP and
py_trees on the reference world) give the JAX path's verdicts episode by episode on the same compiled trees
and instances, so that the ratio compares like with like.

Every JAX run here uses one instance, the groceries planner trees (bucket of S = 8 rows) and the default tick
limit, the shapes tests/bench/test_planner.py also runs, so the whole session compiles the batched runner once."""
from __future__ import annotations

import json

import jax
import numpy as np
import pytest

from bench import baselines, throughput
from bench.planner import VARIANTS, plan, to_xml
from mjx_world.task import load_task
from test_baselines import HALLUCINATED, WRONG_ORDER

ACTIVITY = "carrying_in_groceries"
N_INSTANCES = 6           # instance 0 is the canonical one; each runs alone (M = 1 keeps the compiled shape shared)
RECOVERING = """<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
  <Fallback><Action ID="OPEN" obj="car"/><Sequence><Action ID="RELEASE"/><Action ID="OPEN" obj="car"/></Sequence>
  </Fallback><RetryUntilSuccessful num_attempts="3"><Action ID="GRASP" obj="sack"/></RetryUntilSuccessful>
  <Action ID="PLACE_INSIDE" obj="car"/><Action ID="CLOSE" obj="car"/>
</Sequence></BehaviorTree></root>"""
#: BT.CPP-only nodes (condition leaves, reactive control, decorators): the strict profile's dialect
CONDITIONAL = """<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
  <Fallback><Condition ID="IS_HOLDING" obj="sack"/><Action ID="GRASP" obj="sack"/></Fallback>
  <ReactiveSequence><IS_HOLDING obj="sack"/><NAVIGATE_TO obj="car"/></ReactiveSequence>
  <Inverter><Action ID="PLACE_INSIDE" obj="car"/></Inverter>
  <ForceSuccess><Action ID="OPEN" obj="car"/></ForceSuccess><Action ID="PLACE_INSIDE" obj="car"/>
</Sequence></BehaviorTree></root>"""
PROFILE_TREES = {"omnigibson": (WRONG_ORDER, HALLUCINATED, RECOVERING),
                 "strict": (WRONG_ORDER, HALLUCINATED, RECOVERING, CONDITIONAL)}


@pytest.fixture(scope="module")
def task():
    return load_task(ACTIVITY)


@pytest.fixture(scope="module")
def planner_xmls(task):
    res = plan(task)
    assert res.solved
    return [to_xml(list(res.actions), v) for v in VARIANTS]


def _agreement(task, planner_xmls, profile):
    """JAX and both baselines on each of N_INSTANCES randomized instances, one instance per batched call."""
    from mjx_world.generator import sample_instances
    programs, _ = throughput.compile_trees(planner_xmls + list(PROFILE_TREES[profile]), task, profile)
    inst = sample_instances(task, jax.random.PRNGKey(5), N_INSTANCES)
    figs = []
    for i in range(N_INSTANCES):
        one = jax.tree_util.tree_map(lambda x, i=i: x[i:i + 1], inst)
        fig = throughput.time_jax(programs, one, task, profile=profile, max_ticks=1000, repeats=1, seed=i)
        result = fig.pop("result")
        fig.update(profile=profile, samples=len(programs),
                   baselines=throughput.time_baselines(programs, one, task, result, profile=profile, max_ticks=1000,
                                                       m=1))
        figs.append(fig)
    return figs


def _assert_agreement(figs):
    for fig in figs:
        for driver in baselines.DRIVERS:
            b = fig["baselines"][driver]
            assert b["episodes"] == fig["samples"]
            assert b["agreement"] == 1.0, (driver, fig["profile"], b)
            assert b["leaf_executions"] == fig["leaf_executions"]      # same primitive executions in total


def test_baselines_give_the_jax_verdicts_episode_by_episode(task, planner_xmls):
    figs = _agreement(task, planner_xmls, "omnigibson")
    _assert_agreement(figs)
    # not vacuous: the planner trees succeed on the canonical instance, the broken ones fail
    assert 0.0 < figs[0]["success_rate"] < 1.0


def test_baselines_give_the_jax_verdicts_under_strict_with_condition_leaves(task, planner_xmls):
    figs = _agreement(task, planner_xmls, "strict")
    _assert_agreement(figs)
    assert any(fig["success_rate"] < 1 for fig in figs)


def test_cli_prints_the_contract_json(capsys, planner_xmls, tmp_path):
    tree = tmp_path / "tree.xml"
    tree.write_text(planner_xmls[2])
    argv = ["--json", "--tree", str(tree), "--activity", ACTIVITY, "--instances", "1", "--samples", "2",
            "--repeats", "1"]
    assert throughput.main(argv) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("episodes_per_s", "leaf_executions_per_s", "compile_s", "instances", "samples", "device",
                "devices", "baselines", "ratios", "baseline_note"):
        assert key in out, key
    assert out["devices"] == len(jax.local_devices())
    assert (out["instances"], out["samples"], out["activity"]) == (1, 2, ACTIVITY)
    assert out["success_rate"] == 1.0                    # the planner's fallback tree solves the task
    assert out["episodes_per_s"] > 0 and out["leaf_executions_per_s"] > 0
    for d in baselines.DRIVERS:
        b = out["baselines"][d]
        assert b["agreement"] == 1.0 and b["episodes"] == 2
        assert out["ratios"][f"jax_over_{d}"] == pytest.approx(out["episodes_per_s"] / b["episodes_per_s"])
        assert out["ratios"][f"jax_over_{d}_leaf_executions"] == pytest.approx(
            out["leaf_executions_per_s"] / b["leaf_executions_per_s"])
    dev = jax.devices()[0]
    assert out["device"].startswith(f"{dev.platform}:{dev.device_kind}")


def test_no_baselines_flag_skips_them():
    args = throughput.parser().parse_args(["--json", "--no-baselines"])
    assert args.baselines is False
    assert throughput.parser().parse_args(["--json"]).baselines is True


def _task_fig(instances, samples, run_s, leaves, b_eps, b_secs, b_leaves, agree):
    base = {"episodes": b_eps, "seconds": b_secs, "leaf_executions": b_leaves, "agreement": agree,
            "episodes_per_s": b_eps / b_secs, "leaf_executions_per_s": b_leaves / b_secs}
    return {"instances": instances, "samples": samples, "profile": "omnigibson", "run_s_median": run_s,
            "leaf_executions": leaves, "compile_s": 2.0, "baselines": {"btcpp": base},
            "baseline_instances": 4, "baseline_note": "n"}


def test_suite_aggregate_sums_episodes_and_seconds():
    per = {"a": _task_fig(100, 2, 0.5, 1000, 8, 2.0, 40, 1.0), "b": _task_fig(100, 2, 1.5, 3000, 8, 6.0, 80, 0.5)}
    out = throughput._aggregate(per)
    assert out["episodes_per_s"] == pytest.approx(400 / 2.0)          # 2 x 100 x 2 episodes in 2 s
    assert out["leaf_executions_per_s"] == pytest.approx(4000 / 2.0)
    assert out["compile_s"] == pytest.approx(4.0)
    b = out["baselines"]["btcpp"]
    assert b["episodes_per_s"] == pytest.approx(16 / 8.0) and b["leaf_executions_per_s"] == pytest.approx(120 / 8.0)
    assert b["agreement"] == pytest.approx(0.75)
    assert out["ratios"]["jax_over_btcpp"] == pytest.approx(200 / 2.0)
    assert out["ratios"]["jax_over_btcpp_leaf_executions"] == pytest.approx(2000 / 15.0)


def test_instance_states_are_the_batch_rows():
    from mjx_world.generator import sample_instances
    task = load_task(ACTIVITY)
    inst = sample_instances(task, jax.random.PRNGKey(3), 1)
    (state,) = throughput.instance_states(inst, 1)
    assert np.array_equal(state.binary, np.asarray(inst.binary[0])) and state.binary.ndim == 3
    assert isinstance(state.present, np.ndarray) and int(state.held) == int(inst.held[0])
