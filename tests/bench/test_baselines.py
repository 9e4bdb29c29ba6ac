"""bench.baselines: the py_trees driver ticks like real BehaviorTree.CPP call for call, both drivers are
rebuilt faithfully from compiled programs, and an episode on the reference world gives OmniGibson's outcome.
(That both baselines give the JAX path's verdicts on the same trees and instances is tested with the
throughput CLI, tests/bench/test_throughput.py, which runs both paths.)"""
from __future__ import annotations

import jax
import numpy as np
import pytest

from bench import baselines
from bt_compile import library
from bt_compile import status as S
from bt_compile.nodes import Kind
from bt_compile.parse import parse
from bt_compile.program import compile_tree
from mjx_world import failures as F

ACTIVITY = "carrying_in_groceries"
M = 4


class ScriptedWorld:
    """Leaf outcomes by primitive name, consumed per call (last one repeats); records the calls."""

    def __init__(self, script: dict[str, list[int]], goal: bool = False):
        self.script = {k: list(v) for k, v in script.items()}
        self.calls: list[tuple[str, tuple[int, ...]]] = []
        self.goal = goal

    def execute(self, name, args):
        self.calls.append((name, tuple(args)))
        seq = self.script.get(name, [S.SUCCESS])
        return (seq.pop(0) if len(seq) > 1 else seq[0]), 0

    def goal_satisfied(self):
        return self.goal


def _program(body: str):
    xml = f'<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">{body}</BehaviorTree></root>'
    root = parse(xml).doc.tree("MainTree").root

    def resolve_leaf(node):
        lid = library.leaf_id(node.id)
        return (Kind.CONDITION if lid >= library.CONDITION_BASE else Kind.ACTION), lid

    objects = {"a": 0, "b": 1, "c": 2}
    return compile_tree(root, resolve_leaf=resolve_leaf, resolve_arg=lambda k, v: objects.get(v, -2))


TREES = [
    '<Sequence><Action ID="GRASP" obj="a"/><Action ID="PLACE_INSIDE" obj="b"/><Action ID="CLOSE" obj="b"/></Sequence>',
    '<Sequence><RetryUntilSuccessful num_attempts="3"><Action ID="GRASP" obj="a"/></RetryUntilSuccessful>'
    '<Action ID="PLACE_ON_TOP" obj="c"/></Sequence>',
    '<Fallback><Action ID="OPEN" obj="b"/><Sequence><Action ID="RELEASE"/><Action ID="OPEN" obj="b"/></Sequence></Fallback>',
    '<Sequence><Inverter><Condition ID="IS_OPEN" obj="b"/></Inverter><ForceSuccess><Action ID="TOGGLE_ON" obj="c"/>'
    '</ForceSuccess><Action ID="SET_ON" obj="c"/><Action ID="GRASP" obj="a"/></Sequence>',
    '<ReactiveSequence><Condition ID="IS_HAND_EMPTY"/><Action ID="GRASP" obj="zzz"/></ReactiveSequence>',
]
SCRIPTS = [
    {"GRASP": [S.SUCCESS]},
    {"GRASP": [S.FAILURE, S.FAILURE, S.SUCCESS]},
    {"GRASP": [S.FAILURE]},
    {"OPEN": [S.FAILURE, S.SUCCESS], "IS_OPEN": [S.FAILURE]},
    {"OPEN": [S.FAILURE], "IS_OPEN": [S.SUCCESS], "TOGGLE_ON": [S.FAILURE]},
    {"PLACE_INSIDE": [S.FAILURE], "GRASP": [S.FAILURE, S.FAILURE, S.FAILURE]},
]


@pytest.mark.parametrize("body", TREES)
@pytest.mark.parametrize("script", range(len(SCRIPTS)))
def test_py_trees_driver_matches_real_btcpp_call_for_call(body, script):
    prog = _program(body)
    runs = {}
    for driver in baselines.DRIVERS:
        world = ScriptedWorld(SCRIPTS[script])
        ep = baselines.make_driver(driver, prog).run(world, max_ticks=20)
        runs[driver] = (ep.bt_status, world.calls, ep.leaf_executions, ep.primitive_executions)
    assert runs["py_trees"] == runs["btcpp"]
    calls = runs["btcpp"][1]
    assert runs["btcpp"][2] == len(calls)
    assert runs["btcpp"][3] == sum(name not in library.CONDITIONS for name, _ in calls)


def test_btcpp_xml_carries_structure_and_parameters():
    prog = _program(TREES[1])
    xml = baselines.btcpp_xml(baselines.program_tree(prog))
    assert '<RetryUntilSuccessful num_attempts="3"><GRASP name="L2"/></RetryUntilSuccessful>' in xml
    leaves = baselines.leaves(baselines.program_tree(prog))
    assert [(n.primitive, n.args) for n in leaves] == [("GRASP", (0, -1)), ("PLACE_ON_TOP", (2, -1))]


def test_a_driver_is_reusable_across_episodes():
    prog = _program(TREES[0])
    for driver in baselines.DRIVERS:
        drv = baselines.make_driver(driver, prog)
        first = drv.run(ScriptedWorld({"PLACE_INSIDE": [S.FAILURE]}), 10)
        second = drv.run(ScriptedWorld({}, goal=True), 10)
        assert (first.bt_status, first.leaf_executions) == (S.FAILURE, 2)
        assert (second.bt_status, second.leaf_executions, second.goal_satisfied) == (S.SUCCESS, 3, True)


# ------------------------------------------------------------------------------------------ on the reference world
WRONG_ORDER = """<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
  <Action ID="NAVIGATE_TO" obj="beefsteak_tomato"/><Action ID="GRASP" obj="beefsteak_tomato"/>
  <Action ID="NAVIGATE_TO" obj="electric_refrigerator"/><Action ID="OPEN" obj="electric_refrigerator"/>
  <Action ID="PLACE_INSIDE" obj="electric_refrigerator"/>
</Sequence></BehaviorTree></root>"""
HALLUCINATED = """<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
  <Action ID="GRASP" obj="carton_of_milk"/><Action ID="PLACE_INSIDE" obj="electric_refrigerator"/>
  <Action ID="GRASP" obj="trunk"/><Action ID="CLOSE" obj="car"/>
</Sequence></BehaviorTree></root>"""


def test_reference_world_episode_of_the_wrong_order_tree_fails_like_omnigibson():
    from bench.throughput import compile_trees
    from mjx_world.generator import canonical_state
    from mjx_world.task import load_task
    task = load_task(ACTIVITY)
    (prog,), _ = compile_trees([WRONG_ORDER], task, "omnigibson")
    state = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    for driver in baselines.DRIVERS:
        run = baselines.run_baseline(driver, prog, [state], lambda s: baselines.reference_world(task, "omnigibson", s))
        (ep,) = run.episodes
        # OPEN while holding fails (OmniGibson: "cannot open while holding"): 4 leaves ran, goal unmet
        assert (ep.bt_status, ep.leaf_executions, ep.goal_satisfied) == (S.FAILURE, 4, False)
        assert (ep.primitive_executions, ep.fail_code) == (4, F.HOLDING_BLOCKS_ACTION)
        assert run.episodes_per_s > 0


def test_dict_world_under_btcpp_succeeds_every_leaf():
    """``btcpp_dict`` (bench.throughput): BehaviorTree.CPP over DictWorld, where every leaf succeeds and
    counts (primitive, first argument)."""
    prog = _program(TREES[0])
    run = baselines.run_baseline("btcpp", prog, [None, None], lambda _s: baselines.DictWorld(), max_ticks=10)
    assert [e.bt_status for e in run.episodes] == [S.SUCCESS, S.SUCCESS]
    assert [e.primitive_executions for e in run.episodes] == [3, 3]
    assert not any(e.goal_satisfied for e in run.episodes)
    w = baselines.DictWorld()
    assert w.execute("GRASP", [0, -1]) == (S.SUCCESS, 0) and w.execute("GRASP", [0, -1]) == (S.SUCCESS, 0)
    assert w.facts == {("GRASP", 0): 2}
