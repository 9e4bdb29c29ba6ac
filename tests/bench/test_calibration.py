"""The world against OmniGibson: the 115 recorded verdicts of ../shared/data/thesis-episodes, replayed.

The reference is not written here: ``verdicts-calibration.jsonl`` holds OmniGibson's own verdicts. Every
episode is replayed (``omnigibson`` profile, canonical instance) and its agreement on ``success`` and
``bt_success`` must be exactly as listed in ``tests/data/calibration_disagreements.json`` (each disagreement
with its explanation): a new disagreement fails, and so does one that got fixed (update the list). Also the
``bench.replay`` command line on a few lines, bad ones included.
"""
import json
from pathlib import Path

import pytest

from bench import replay
from bench.thesis import calibration as C

DISAGREEMENTS = Path(__file__).parents[1] / "data" / "calibration_disagreements.json"
#: success agreement may not drop below the listed state (115 - listed success disagreements)
TARGET = 0.97


@pytest.fixture(scope="module")
def replayed(shared_dir):
    eps = C.load_episodes(shared_dir / "data" / "thesis-episodes")
    assert len(eps) == 115
    return C.replay(eps)


def test_agreement_with_recorded_verdicts_is_exactly_the_listed_one(replayed):
    listed = {d["id"]: d for d in json.loads(DISAGREEMENTS.read_text())}
    for d in listed.values():
        assert len(d["explanation"]) > 80, f"{d['id']}: every disagreement needs its explanation"
    got = {r.episode.id: r for r in replayed if not (r.agree_success and r.agree_bt)}
    assert sorted(got) == sorted(listed), "new or fixed disagreements: update calibration_disagreements.json"
    for i, r in got.items():
        want = listed[i]
        assert (bool(r.episode.recorded["success"]), bool(r.episode.recorded["bt_success"])) == \
            (want["recorded"]["success"], want["recorded"]["bt_success"]), i
        assert (bool(r.ours["success"]), bool(r.ours["bt_success"])) == \
            (want["ours"]["success"], want["ours"]["bt_success"]), i
    rep = C.report(replayed)
    n_success = sum(1 for d in listed.values() if d["recorded"]["success"] != d["ours"]["success"])
    assert rep["success_agree"] == 115 - n_success
    assert rep["per_task"].keys() == {r.episode.task for r in replayed}


@pytest.mark.xfail(reason="documented disagreements (per-task overrides of the recorded pipeline, OmniGibson "
                          "physics, scene fixtures outside the symbolic world) keep agreement below 97%",
                   strict=True)
def test_success_agreement_reaches_the_target(replayed):
    assert C.report(replayed)["success_agree"] >= TARGET * 115


def test_calibration_command_prints_agreement_and_disagreements(replayed, capsys, monkeypatch):
    monkeypatch.setattr(C, "replay", lambda eps, profile="omnigibson": replayed)
    assert C.main(["--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["episodes"] == 115 and rep["profile"] == "omnigibson"
    assert {d["id"] for d in rep["disagreements"]} == {d["id"] for d in json.loads(DISAGREEMENTS.read_text())}
    assert C.main([]) == 0
    text = capsys.readouterr().out
    assert "success    agreement" in text and "05_setting_mousetraps" in text


RADIO_OK = ('<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>'
            '<Action ID="NAVIGATE_TO" obj="radio_receiver"/><Action ID="TOGGLE_ON" obj="radio_receiver"/>'
            '</Sequence></BehaviorTree></root>')
RADIO_HOLDING = RADIO_OK.replace('ID="NAVIGATE_TO"', 'ID="GRASP"')


def test_replay_cli_classifies_every_line(tmp_path, replayed):
    lines = [
        json.dumps({"id": "ok", "activity": "turning_on_radio", "bt_xml": RADIO_OK}),
        json.dumps({"id": "raw", "activity": "turning_on_radio",
                    "output": f"State Analysis: fine.\n```xml\n{RADIO_HOLDING}\n```\n"}),
        json.dumps({"id": "garbage", "activity": "turning_on_radio", "bt_xml": "<root><BehaviorTree ID=\"MainTree\">"}),
        json.dumps({"id": "prose", "activity": "turning_on_radio", "output": "I would turn the radio on."}),
        json.dumps({"id": "nosuch", "activity": "no_such_activity_anywhere", "bt_xml": RADIO_OK}),
        "this line is not JSON",
        json.dumps({"id": "nofield", "activity": "turning_on_radio"}),
    ]
    src, out = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    src.write_text("\n".join(lines) + "\n")
    assert replay.main([str(src), "--out", str(out)]) == 0
    rows = [json.loads(l) for l in out.read_text().splitlines()]
    assert [r["id"] for r in rows] == ["ok", "raw", "garbage", "prose", "nosuch", "line6", "nofield"]
    for r in rows:
        # the contract's fields, plus only the added explanation fields (issue #16)
        assert {"id", "success", "bt_status", "goal_satisfied", "failure", "ticks"} <= set(r)
        assert set(r) - {"id", "success", "bt_status", "goal_satisfied", "failure", "ticks"} <= {"unmet_terms"}
        assert set(r["failure"]) == {"class", "primitive", "detail"}
    by = {r["id"]: r for r in rows}
    assert by["ok"]["success"] and by["ok"]["bt_status"] == "SUCCESS" and by["ok"]["failure"]["class"] == "none"
    assert by["raw"]["failure"] == {"class": "precondition", "primitive": "TOGGLE_ON", "detail": "holding_blocks_action"}
    assert by["garbage"]["failure"]["class"] == "malformed_xml" and by["garbage"]["ticks"] == 0
    assert by["prose"]["failure"]["class"] == "no_xml"
    for i in ("nosuch", "line6", "nofield"):
        assert by[i]["failure"]["class"] == "bad_input" and not by[i]["success"]
    # the executed XML of a recorded episode gives the replayed calibration verdict
    for eid in ("16_moving_boxes_to_storage/cot/adapter/2", "13_loading_the_car/cot/gpt5/1"):
        rec = next(r for r in replayed if r.episode.id == eid)
        one = replay.replay_lines([json.dumps({"id": rec.episode.id, "activity": rec.episode.activity,
                                               "task": rec.episode.task, "bt_xml": rec.episode.bt_xml})])[0]
        assert one["failure"]["class"] == rec.ours["failure"]["klass"]
        assert one["success"] == rec.ours["success"]


@pytest.mark.slow
def test_replay_cli_with_instances_reports_success_rate(tmp_path):
    src, out = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    src.write_text(json.dumps({"id": "ok", "activity": "turning_on_radio", "bt_xml": RADIO_OK}) + "\nnot json\n")
    assert replay.main([str(src), "--out", str(out), "--instances", "4", "--seed", "3"]) == 0
    ok, bad = [json.loads(l) for l in out.read_text().splitlines()]
    assert ok["success"] and ok["success_rate"] == 1.0
    assert bad["failure"]["class"] == "bad_input" and bad["success_rate"] == 0.0
