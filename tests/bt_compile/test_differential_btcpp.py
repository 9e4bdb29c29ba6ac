"""Differential test: the JAX interpreter vs the real BT.CPP (behaviortreepy) on seeded random trees.

Identical root status and ordered list of called leaves at every tick (8 ticks, continuing through
root completions, since memories survive them). All cases of a bucket run in one vmapped call.
Default run: 2,048 seeded cases with tickExactlyOnce + 512 with tickOnce (Retry/Repeat -1 excluded there:
BT.CPP loops forever on them), and mutants (one node type's semantics swapped) that must be caught.
The slow marker adds 20,000 + 2,000 (buckets 16-64) + 5,000 (tickOnce) cases. Timeout/Delay/Sleep are
covered by golden traces (test_interpreter_golden.py): behaviortreepy runs them on wall-clock timers.
"""
import pytest

from bt_compile import randtree
from bt_compile.trace import Case, run_cases

from btcpp_harness import Harness

N_DEFAULT = 2048
TICKS = 8


def _ours(cases, mode, ticks):
    res = run_cases([Case(id=i, xml=c.xml, script=c.scripts, max_ticks=ticks, leaf_kinds=c.leaf_kinds)
                     for i, c in enumerate(cases)], mode=mode, by="name", stop_at_done=False)
    out = []
    for r in res:
        assert "error" not in r or r["error"]["class"] == "leaf_contract", r
        out.append([(row["status"], row["ticked"]) for row in r["trace"]])
    return out


def _compare(seeds, *, mode="exactly_once", ticks=TICKS, **kw):
    cases = [randtree.random_case(s, **kw) for s in seeds]
    harness = Harness(dict(randtree.LEAF_TYPES) | {"A": "action", "C": "condition", "R": "stateful"})
    theirs = [harness.run(c.xml, c.scripts, ticks, mode=mode) for c in cases]
    ours = _ours(cases, mode, ticks)
    bad = [(s, c.xml, c.scripts, t, o) for s, c, t, o in zip(seeds, cases, theirs, ours) if t != o]
    assert not bad, f"{len(bad)} mismatches; first: {bad[0]}"
    return cases, theirs


def test_random_trees_exactly_once():
    cases, theirs = _compare(range(N_DEFAULT))
    assert len(cases) >= 2000
    # the generator must exercise the interesting paths, or the test proves little: every builtin
    # control/decorator (and the -1 / negative-threshold forms) in many trees, every status at the root
    for tag in randtree.CONTROLS + randtree.DECORATORS + ("AlwaysSuccess", "AlwaysFailure", 'num_attempts="-1"',
                                                           'num_cycles="-1"', 'success_count="-', 'failure_count="-',
                                                           'max_failures="-', 'then_skip="false"'):
        n = sum(f"<{tag}" in c.xml if tag[0].isupper() else tag in c.xml for c in cases)
        assert n >= 20, (tag, n)
    statuses = {row[0] for rows in theirs for row in rows}
    assert {"RUNNING", "SUCCESS", "FAILURE", "SKIPPED", "ERROR"} <= statuses, statuses
    assert sum(len(calls) for rows in theirs for _, calls in rows) >= 6 * len(cases)  # ~8 per case


#: deliberately broken semantics: compile one node type as another (a monkeypatched node registry)
MUTANTS = [("SequenceWithMemory", "Sequence"), ("ReactiveSequence", "Sequence"), ("Fallback", "ReactiveFallback"),
           ("ForceSuccess", "Inverter"), ("ParallelAll", "Parallel"), ("IfThenElse", "WhileDoElse")]


@pytest.mark.parametrize("node,as_", MUTANTS, ids=[f"{a}_as_{b}" for a, b in MUTANTS])
def test_broken_interpreter_is_caught(monkeypatch, node, as_):
    """The comparison can fail: the same random trees with one node type's semantics swapped disagree with
    BT.CPP on some case (the runner is not recompiled: kinds are program data)."""
    import dataclasses

    from bt_compile import nodes

    cases = [c for c in (randtree.random_case(s) for s in range(N_DEFAULT // 2)) if f"<{node}" in c.xml][:200]
    harness = Harness({"A": "action", "C": "condition", "R": "stateful"})
    theirs = [harness.run(c.xml, c.scripts, TICKS) for c in cases]
    assert _ours(cases, "exactly_once", TICKS) == theirs  # the intact interpreter agrees
    monkeypatch.setitem(nodes.BUILTINS, node, dataclasses.replace(nodes.BUILTINS[node], kind=nodes.BUILTINS[as_].kind))
    ours = _ours(cases, "exactly_once", TICKS)
    assert sum(o != t for o, t in zip(ours, theirs)) >= 1


def test_random_trees_tick_once():
    _compare(range(10_000, 10_512), mode="tick_once", allow_infinite=False)


@pytest.mark.slow
def test_random_trees_exactly_once_many():
    _compare(range(100_000, 120_000))


@pytest.mark.slow
def test_random_trees_bigger_buckets():
    _compare(range(200_000, 202_000), max_nodes=60, max_depth=7, max_children=6, ticks=12)


@pytest.mark.slow
def test_random_trees_tick_once_many():
    _compare(range(300_000, 305_000), mode="tick_once", allow_infinite=False)
