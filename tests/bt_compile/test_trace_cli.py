"""End-to-end tests of ``python -m bt_compile.trace`` (subprocess, files on disk), including the
acceptance check: 300 random trees through ``--batch`` agree trace for trace with behaviortreepy.

Run ``python tests/bt_compile/test_trace_cli.py [N]`` to print the acceptance result for N trees.
"""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bt_compile import randtree

sys.path.insert(0, str(Path(__file__).parents[1]))
from btcpp_harness import Harness  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
G1 = ('<root BTCPP_format="4"><BehaviorTree ID="Main"><Sequence><C/><RetryUntilSuccessful num_attempts="3">'
      '<A/></RetryUntilSuccessful></Sequence></BehaviorTree></root>')


@pytest.fixture(scope="module")
def cache_env(tmp_path_factory):
    env = dict(os.environ)
    env["BTBATCH_JAX_CACHE"] = "0"  # one CLI process per test session: a persistent cache cannot help
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _cli(args, env):
    proc = subprocess.run([sys.executable, "-m", "bt_compile.trace", *args], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return [json.loads(line) for line in proc.stdout.splitlines() if line.strip()]


def _main(args, capsys, monkeypatch):
    """The CLI's ``main`` in this process (same argument handling and output; shares the compiled runner
    with the other tests, so only the --batch acceptance test pays for a fresh process). The persistent
    XLA cache stays off: switching it on mid-session would change jit's configuration."""
    from bt_compile import trace

    monkeypatch.setenv("BTBATCH_JAX_CACHE", "0")
    capsys.readouterr()
    assert trace.main(args) == 0
    return [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.strip()]


def test_single_tree(tmp_path, capsys, monkeypatch):
    tree = tmp_path / "tree.xml"
    tree.write_text(G1)
    script = tmp_path / "script.json"
    script.write_text(json.dumps({"C": ["SUCCESS"], "A": ["FAILURE", "FAILURE", "SUCCESS"]}))
    # stateful leaves (the contract), tickExactlyOnce: A is retried after a yield each tick
    (row,) = _main([str(tree), "--script", str(script), "--max-ticks", "8"], capsys, monkeypatch)
    assert row["id"] == "tree.xml"
    assert row["trace"] == [{"tick": 0, "status": "RUNNING", "ticked": ["C", "A"]},
                            {"tick": 1, "status": "RUNNING", "ticked": ["A"]},
                            {"tick": 2, "status": "SUCCESS", "ticked": ["A"]}]
    (row,) = _main([str(tree), "--script", str(script), "--max-ticks", "2"], capsys, monkeypatch)
    assert len(row["trace"]) == 2 and row["trace"][-1]["status"] == "RUNNING"
    (row,) = _main([str(tree), "--script", str(script), "--mode", "tick_once"], capsys, monkeypatch)
    assert row["trace"] == [{"tick": 0, "status": "SUCCESS", "ticked": ["C", "A", "A", "A"]}]


EXTRA = [{"id": "g1", "xml": G1, "script": {"C": ["SUCCESS"], "A": ["FAILURE", "FAILURE", "SUCCESS"]},
          "max_ticks": 8},
         {"id": "bad", "xml": "<root><BehaviorTree>", "script": {}, "max_ticks": 3},
         {"id": "fail", "xml": G1, "script": {"C": ["FAILURE"]}, "max_ticks": 8}]


def _check_extra(rows):
    assert [r["id"] for r in rows] == ["g1", "bad", "fail"]
    assert rows[0]["trace"][2] == {"tick": 2, "status": "SUCCESS", "ticked": ["A"]}
    assert rows[1]["trace"] == [] and rows[1]["error"]["class"] == "malformed_xml"
    assert rows[2]["trace"] == [{"tick": 0, "status": "FAILURE", "ticked": ["C"]}]


def acceptance(n_trees: int, workdir: Path, env=None, max_ticks: int = 8, extra=()):
    """Run ``n_trees`` random trees (stateful leaves with own IDs) through ``--batch`` and through
    behaviortreepy; return (number agreeing, list of mismatches, the CLI rows of the ``extra`` lines,
    which go first in the same batch file)."""
    cases = [randtree.random_case(50_000 + i, ids="id") for i in range(n_trees)]
    path = workdir / "random_cases.jsonl"
    path.write_text("".join(json.dumps(x) + "\n" for x in extra)
                    + "".join(json.dumps({"id": i, "xml": c.xml, "script": c.scripts, "max_ticks": max_ticks}) + "\n"
                              for i, c in enumerate(cases)))
    rows = _cli(["--batch", str(path)], env or dict(os.environ, PYTHONPATH=str(ROOT)))
    head, rows = rows[:len(extra)], rows[len(extra):]
    assert len(rows) == n_trees
    types = {k: v for c in cases for k, v in c.leaf_kinds.items()}
    harness = Harness(types)
    bad = []
    for i, (c, row) in enumerate(zip(cases, rows)):
        theirs = harness.run(c.xml, c.scripts, max_ticks, by="id", stop_at_done=True)
        ours = [(r["status"], r["ticked"]) for r in row["trace"]]
        if row["id"] != i or ours != theirs:
            bad.append((i, c.xml, c.scripts, theirs, ours))
    return n_trees - len(bad), bad, head


def test_batch_acceptance_300_random_trees(tmp_path, cache_env):
    """The acceptance check of issue #2, plus the batch contract (ids, order, error rows) in one process."""
    ok, bad, head = acceptance(300, tmp_path, cache_env, extra=EXTRA)
    _check_extra(head)
    assert not bad, f"{len(bad)} of 300 differ; first: {bad[0]}"
    assert ok == 300


if __name__ == "__main__":
    import tempfile

    n = int(sys.argv[1]) if len(sys.argv) > 1 else 300
    with tempfile.TemporaryDirectory() as d:
        ok, bad, _ = acceptance(n, Path(d))
    print(json.dumps({"trees": n, "identical": ok, "mismatches": len(bad), "first": bad[0] if bad else None}))
