"""bench.sweep end to end on 2 tasks x few instances: every output file and its columns, resume, robustness to
corrupt sample lines and garbage outputs, and the one-line error of a live model without weights.

The two tasks (00, 01) have recorded OmniGibson verdicts; their programs and capacity fall in the same buckets
as tests/mjx_world/test_episodes.py, so both files share one compiled episode runner in a pytest process.
"""
import dataclasses
import io
import json

import pandas as pd
import pytest

from bench import sweep
from bench import store, summary, taxonomy
from bench.sweep import MetricConfig, OutputConfig, SourceConfig, SweepConfig, WorldConfig, run_sweep

TASKS = "00_turning_on_radio,01_picking_up_trash"
M = 4


def _cfg(out, *, report=True, seed=0, **kw):
    """A small sweep's config; ``kw`` are SourceConfig or WorldConfig fields."""
    source = {f.name: kw.pop(f.name) for f in dataclasses.fields(SourceConfig) if f.name in kw}
    return SweepConfig(SourceConfig(**{"model": "replay", "k": 3, "tasks": TASKS, **source}),
                       WorldConfig(**{"instances": M, **kw}), MetricConfig(n_boot=200),
                       OutputConfig(out=str(out), progress=False, report=report), seed=seed)


@pytest.fixture(scope="module")
def first_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    return out, run_sweep(_cfg(out))


def test_every_output_file_and_its_columns(first_run):
    out, res = first_run
    for name in ("samples.jsonl", "episodes.parquet", "summary.csv", "table10.csv", "report.md", "report.html",
                 "config.json", "timings.json", "success_by_task.png", "failures.png", "robustness.png",
                 "pass_at_k.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    samples = [json.loads(x) for x in (out / "samples.jsonl").read_text().splitlines()]
    assert {"key", "task", "activity", "model", "condition", "index", "text", "recorded"} <= set(samples[0])
    assert {s["task"] for s in samples} == set(TASKS.split(","))
    assert {s["model"] for s in samples} == {"adapter", "qwen25", "smolvlm2", "gpt5"}
    assert all(1 <= s["index"] <= 3 for s in samples)

    ep = pd.read_parquet(out / "episodes.parquet")
    assert len(ep) == len(samples) * M
    assert {"task", "activity", "model", "condition", "index", "instance", "sample_key", "success", "bt_valid",
            "failure_class", "failure_label", "compile_class", "recorded_success", "recorded_bt_valid",
            "ticks", "xml_edited"} <= set(ep.columns)
    assert sorted(ep["instance"].unique().tolist()) == list(range(M))
    assert ep["failure_class"].isin(list(taxonomy.CLASSES)).all()
    assert (ep["success"] == (ep["failure_class"] == "none")).all()
    # every failing episode of every instance is explained (issue #16): a cause, readable unmet terms
    fail = ep[~ep["success"].astype(bool)]
    assert len(fail) and (fail["failure_cause"].fillna("") != "").all()
    sim_fail = fail[fail["failure_class"] != "error"]
    assert sim_fail["unmet_terms"].notna().all() and (sim_fail["instance"] > 0).any()
    unmet = [t for js in sim_fail["unmet_terms"] for t in json.loads(js)]
    assert unmet and all(t.startswith("(") and "[" not in t for t in unmet)
    prim = fail[fail["failure_class"] == "precondition"]
    assert prim["failure_code"].notna().all() and prim["failure_node_id"].notna().all()
    inst = pd.read_parquet(out / "instances.parquet")
    assert set(inst["instance"]) == set(range(M)) and set(inst["task"]) == set(TASKS.split(","))

    summ = pd.read_csv(out / "summary.csv")
    assert list(summ.columns[:4]) == list(summary.SUMMARY_KEYS)
    assert {"bt_valid", "sr", "pass_at_k", "pass_at_k_unbiased", "pass_at_k_se", "robustness_mean",
            "robustness_ci_low", "robustness_ci_high", "robust_fraction"} <= set(summ.columns)
    assert len(summ) == ep.groupby(list(summary.SUMMARY_KEYS)).ngroups
    assert (summ["n_instances"] == M).all()
    assert ((summ["robustness_ci_low"] <= summ["robustness_mean"] + 1e-12)
            & (summ["robustness_mean"] <= summ["robustness_ci_high"] + 1e-12)).all()
    # summary rows are recomputable from the episodes: SR is attempt 1's canonical verdict
    canon = ep[(ep["instance"] == 0)].sort_values("index").groupby(list(summary.SUMMARY_KEYS))["success"].first()
    got = summ.set_index(list(summary.SUMMARY_KEYS))["sr"].astype(bool)
    assert canon.astype(bool).reindex(got.index).tolist() == got.tolist()

    t10 = pd.read_csv(out / "table10.csv")
    assert {"model", "condition", "tasks", "bt_valid", "sr", "pass_at_k", "robustness_mean"} <= set(t10.columns)
    assert (t10["tasks"] == 2).all() and len(t10) == 8
    report = (out / "report.md").read_text()
    assert "Table 10 of the thesis against this run" in report and "pass_at_k.png" in report
    assert "<table" in (out / "report.html").read_text()


def test_printed_summary_has_thesis_numbers_next_to_ours(first_run):
    from rich.console import Console
    _, res = first_run
    buf = io.StringIO()
    summary.print_summary(res, console=Console(file=buf, width=220), wide=True)
    text = buf.getvalue()
    assert "thesis SR" in text and "thesis PASS@3" in text and "robustness" in text
    assert "13/15" in text and "14/15" in text      # Gemma FT CoT in the thesis' Table 10
    assert "tasks n≥k" in text
    # the default summary fits 80 columns, the thesis' numbers in brackets
    buf = io.StringIO()
    summary.print_summary(res, console=Console(file=buf, width=80))
    lines = buf.getvalue().splitlines()
    assert max(len(x) for x in lines) <= 80
    assert any("Gemma-3-4B FT" in x and "(13)" in x and "(14)" in x for x in lines)


def test_resume_appends_nothing_and_gives_the_same_summary(first_run):
    out, res = first_run
    lines = (out / "samples.jsonl").read_text().splitlines()
    again = run_sweep(_cfg(out, report=False))
    assert again["new_samples"] == 0 and again["resumed_samples"] == len(lines)
    # resume simulates nothing: every stored verdict is reused (issue #16), rows identical
    assert again["timings"]["simulated_samples"] == 0 and again["timings"]["reused_samples"] == len(lines)
    assert store.StoredVerdicts.load(out, _cfg(out), M).rows
    for changed in (_cfg(out, noise=0.1), _cfg(out, profile="strict"), _cfg(out, seed=1)):
        assert not store.StoredVerdicts.load(out, changed, M).rows     # verdicts could differ: simulate again
    assert not store.StoredVerdicts.load(out, _cfg(out), M + 1).rows
    cols = ["sample_key", "instance", "success", "failure_class", "failure_cause", "ticks"]
    pd.testing.assert_frame_equal(again["episodes"][cols].reset_index(drop=True).astype(str),
                                  res["episodes"][cols].reset_index(drop=True).astype(str))
    assert (out / "samples.jsonl").read_text().splitlines() == lines
    pd.testing.assert_frame_equal(again["summary"].reset_index(drop=True), res["summary"].reset_index(drop=True))


def test_corrupt_lines_and_garbage_outputs_never_stop_the_sweep(first_run, tmp_path):
    out, res = first_run
    d = tmp_path / "corrupt"
    d.mkdir()
    good = (out / "samples.jsonl").read_text().splitlines()
    (d / "samples.jsonl").write_text("\n".join(good[:5] + ["{not json", '{"task": 1}', "\x00\x01garbage"] + good[5:])
                                     + '\n{"key": "torn')
    r = run_sweep(_cfg(d, report=False))
    assert r["torn_lines"] == 4 and r["new_samples"] == 0
    pd.testing.assert_frame_equal(r["summary"].reset_index(drop=True), res["summary"].reset_index(drop=True))

    corpus = tmp_path / "garbage.jsonl"
    rows = [{"task": "00_turning_on_radio", "model": "junk", "output": "\x00\xff<<<root>>>"},
            {"task": "00_turning_on_radio", "model": "junk", "bt_xml": "<root><BehaviorTree><Sequence>"},
            {"task": "00_turning_on_radio", "model": "junk", "bt_xml": '<root BTCPP_format="4"><BehaviorTree>'
             '<Action ID="FLY_TO_MOON" obj="radio_receiver"/></BehaviorTree></root>'},
            {"task": "01_picking_up_trash", "model": "junk", "output": ""}]
    corpus.write_text("\n".join(json.dumps(x) for x in rows) + "\nnot json either\n")
    g = run_sweep(SweepConfig(SourceConfig(model="replay", k=3, tasks=TASKS, corpus=str(corpus)),
                              WorldConfig(instances=M),
                              output=OutputConfig(out=str(tmp_path / "g"), progress=False, report=False)))
    ep = g["episodes"]
    assert len(ep) == 4 * M and not ep["success"].any()
    assert set(ep["failure_class"]) <= set(taxonomy.CLASSES) - {"none", "error"}
    assert len(g["problems"]) >= 1                   # the non-JSON corpus line is reported, not fatal


def test_live_model_without_weights_fails_with_one_line_naming_the_flag(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("TRANSFORMERS_OFFLINE", "1")
    monkeypatch.setenv("BTBATCH_JAX_CACHE", "off")   # keep this process's JAX config as it is
    rc = sweep.main(["--model", "qwen", "--k", "1", "--tasks", "00_turning_on_radio", "--out", str(tmp_path / "q"),
                     "--weights", str(tmp_path / "no-such-weights"), "--no-progress", "--no-report"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert err.startswith("error:") and "\n" not in err and "--weights" in err


def test_live_sources_batch_across_tasks_and_skip_what_is_stored():
    """A live model samples every task of a condition in one request list (vlm.sample batches rows across
    tasks, not k per task), skipping the (task, attempt) pairs already in samples.jsonl."""
    from types import SimpleNamespace

    from bench.sources import TaskRef, sample_key
    from vlm.source import VLMSource

    calls = []

    class FakeSampler:
        def request(self, task, activity, condition):
            return SimpleNamespace(task=task, condition=condition)

    def fake_sample(sampler, requests, *, k, seed, skip, encoded=None):
        calls.append(([r.task for r in requests], k, set(skip)))
        for r in requests:
            for i in range(k):
                if (r.task, i) not in skip:
                    yield SimpleNamespace(task=r.task, index=i, text=f"{r.task}:{r.condition}:{i}",
                                          inference_s=0.1, batch_size=len(requests) * k)

    src = VLMSource.__new__(VLMSource)
    src.family, src.name, src.seed = "qwen", "qwen", 0
    src.weights = src.adapter = src.quant = src.image_dir = None
    src._vsample, src._sampler = SimpleNamespace(sample=fake_sample), FakeSampler()
    src._inputs = {"requests": {}, "rows": {}}
    tasks = [TaskRef("00_turning_on_radio", "turning_on_radio"), TaskRef("01_picking_up_trash", "picking_up_trash")]
    done = {sample_key("00_turning_on_radio", "cot", "qwen", 2)}
    got = list(src.samples_many([(t, c) for t in tasks for c in ("cot", "zero-shot")], 2, done))
    assert [c[0] for c in calls] == [["00_turning_on_radio", "01_picking_up_trash"]] * 2
    assert calls[0][2] == {("00_turning_on_radio", 1)} and calls[1][2] == set()
    keys = [sample_key(s.task, s.condition, s.model, s.index) for s in got]
    assert len(keys) == 7 and not set(keys) & done and all(s.text.endswith(f":{s.index - 1}") for s in got)
    assert {s.meta["batch_size"] for s in got} == {4}


def test_config_groups_write_the_flat_config_json(first_run):
    """The nested SweepConfig writes config.json with the flat keys, in the order, that earlier runs wrote (a
    resume compares them; bench.report reads them)."""
    out, _ = first_run
    flat = ["model", "k", "tasks", "out", "prompt", "instances", "noise", "outcomes", "profile", "seed",
            "max_ticks", "verdicts", "corpus", "text", "weights", "adapter", "quant", "image_dir", "lexical",
            "constrained", "progress", "report", "n_boot", "devices"]
    written = json.loads((out / "config.json").read_text())
    assert list(written)[:len(flat)] == flat
    assert written["instances"] == M and written["n_boot"] == 200 and written["prompt"] == []
    d = _cfg(out, noise=0.1, text="output", seed=3).as_dict()
    assert (d["noise"], d["text"], d["seed"], d["model"]) == (0.1, "output", 3, "replay")
