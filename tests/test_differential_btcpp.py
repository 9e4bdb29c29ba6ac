"""Differential test: the JAX interpreter vs the real BT.CPP (behaviortreepy) on seeded random trees.

Identical root status and ordered list of called leaves at every tick (8 ticks, continuing through
root completions, since memories survive them). All cases of a bucket run in one vmapped call.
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
    # the generator must exercise the interesting paths, or the test proves little
    xml = " ".join(c.xml for c in cases)
    for tag in randtree.CONTROLS + randtree.DECORATORS + ('num_attempts="-1"', 'num_cycles="-1"'):
        assert tag in xml, tag
    statuses = {row[0] for rows in theirs for row in rows}
    assert {"RUNNING", "SUCCESS", "FAILURE", "SKIPPED"} <= statuses, statuses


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
