"""bench.thesis.corpus: the embedded thesis corpus and user JSONL corpora."""
import json

import pytest

from bench.thesis import corpus


def test_embedded_corpus_matches_shared_outputs(shared_dir):
    ep = shared_dir / "data" / "thesis-episodes"
    shared = [json.loads(l) for l in (ep / "outputs.jsonl").read_text().splitlines() if l.strip()]
    verdicts = {json.loads(l)["id"]: json.loads(l) for l in (ep / "verdicts-calibration.jsonl").read_text().splitlines()
                if l.strip()}
    c = corpus.load_thesis()
    assert len(c.records) == len(shared) == 216
    by_id = {r.id: r for r in c.records}
    for d in shared:
        r = by_id[d["id"]]
        assert (r.task, r.activity, r.condition, r.model, r.experiment, r.bt_xml, r.output) == (
            d["task"], d["activity"], d["condition"], d["model"], d["experiment"], d["bt_xml"], d["output"])
        assert (r.recorded is not None) == (d["id"] in verdicts)
        if r.recorded is not None:
            assert r.recorded["success"] == verdicts[d["id"]]["success"]
    assert sum(r.recorded is not None for r in c.records) == 115


def test_groups_are_in_experiment_order_and_text_choice():
    c = corpus.load_thesis()
    g = c.groups()
    assert [r.experiment for r in g[("00_turning_on_radio", "cot", "adapter")]] == [1, 2, 3]
    assert ("11_putting_dishes_away_after_cleaning", "zero-shot", "qwen25") not in g
    assert c.models() == ["adapter", "qwen25", "smolvlm2", "gpt5"]
    no_output = next(r for r in c.records if r.output is None)
    assert no_output.text("output") == no_output.bt_xml == no_output.text("executed")
    r = g[("00_turning_on_radio", "cot", "adapter")][0]
    assert r.text("executed") == r.bt_xml and r.text("output") == r.output and r.output != r.bt_xml
    sel = c.select(model="gpt5", tasks=["turning_on_radio"], conditions=["cot"])
    assert {(x.task, x.model, x.condition) for x in sel.records} == {("00_turning_on_radio", "gpt5", "cot")}


def test_user_jsonl_keeps_bad_lines_as_problems(tmp_path):
    p = tmp_path / "api.jsonl"
    p.write_text("\n".join([
        json.dumps({"activity": "turning_on_radio", "model": "claude", "output": "<root/>"}),
        json.dumps({"activity": "turning_on_radio", "model": "claude", "bt_xml": "<root/>", "experiment": 7}),
        json.dumps({"task": "01_picking_up_trash", "model": "claude", "output": None}),   # no text: kept as ""
        "{not json",
        json.dumps(["a", "list"]),
        json.dumps({"output": "x"}),                                                    # no task / model
    ]) + "\n")
    c = corpus.load_jsonl(p)
    assert len(c.records) == 3 and len(c.problems) == 4
    assert [r.experiment for r in c.records] == [1, 7, 1]
    assert c.records[2].activity == "picking_up_trash" and c.records[2].text() == ""
    assert {pr.line for pr in c.problems} == {3, 4, 5, 6}
