"""Every instance explained (issue #16): readable BDDL goal terms (mjx_world.terms), what an instance
randomized, and the explanation columns / causes of failing episodes (bench.explain), end to end through
bench.replay's failure histogram and a one-task sweep's episodes.parquet."""
import json
from types import SimpleNamespace

import jax
import numpy as np
import pandas as pd
import pytest

from bench import explain, replay
from mjx_world import failures as F
from mjx_world import terms as T
from mjx_world.generator import sample_instances
from mjx_world.task import load_task


def test_short_names_and_readable_bddl():
    assert T.short_name("?carton__of__milk.n.01_2") == "carton_of_milk_2"
    assert T.short_name("?pumpkin.n.02") == "?pumpkin" and T.short_name("pumpkin.n.02") == "pumpkin"
    assert T.short_name("floor_1") == "floor_1"
    assert T.readable(["inside", "?pumpkin.n.02_1", "?cabinet.n.01_1"]) == "(inside pumpkin_1 cabinet_1)"
    assert T.readable(["not", ["open", "?toolbox.n.01_1"]]) == "(not (open toolbox_1))"
    assert T.readable(["forn", ["2"], ["?sink.n.01", "-", "sink.n.01"], ["toggled_on", "?sink.n.01"]]) == \
        "(forn 2 (?sink - sink) (toggled_on ?sink))"
    assert T.readable(["forpairs", ["?a.n.01", "-", "a.n.01"], ["?b.n.01", "-", "b.n.01"], ["ontop", "?a.n.01", "?b.n.01"]]) \
        == "(forpairs (?a - a) (?b - b) (ontop ?a ?b))"


def test_goal_terms_of_a_task_are_bddl_not_list_reprs():
    task = load_task("putting_away_Halloween_decorations")
    g = T.goal_terms(task)
    assert len(g) == len(task.goal_terms)
    assert g[0] == "(forall (?pumpkin - pumpkin) (exists (?cabinet - cabinet) (inside ?pumpkin ?cabinet)))"
    assert all("[" not in t and "'" not in t for t in g)
    assert T.goal_terms(load_task("turning_on_radio")) == ("(toggled_on radio_receiver_1)",)


def test_instance_changes_name_what_was_randomized():
    task = load_task("putting_away_Halloween_decorations")
    inst = jax.device_get(sample_instances(task, jax.random.PRNGKey(0), 6))
    names = T.object_names(task)
    assert T.instance_changes(inst, 0, names, task.rooms) == []
    notes = [T.instance_changes(inst, m, names, task.rooms) for m in range(1, 6)]
    assert any(notes), "the generator changed nothing in 5 instances"
    for n in notes:
        for lit in n:
            assert lit[0] in "+-(." and "?" not in lit


def _info(ids, names, lines):
    return SimpleNamespace(ids=ids, names=names, lines=lines)


def test_episode_fields_for_a_failed_primitive():
    r = {"fail_code": F.HAND_FULL, "fail_primitive": 0, "fail_node": 2, "first_fail_code": F.HAND_FULL,
         "first_fail_primitive": 0}
    info = _info(("Sequence", "NAVIGATE_TO", "GRASP"), ("Sequence", "NAVIGATE_TO", "grab pumpkin"), (3, 4, 5))
    f = explain.episode_fields(r, klass="precondition", success=False, terms=[True, False],
                               term_names=["(a)", "(inside pumpkin_1 cabinet_1)"], info=info)
    from bt_compile.library import PRIMITIVES
    assert f["failure_code"] == F.HAND_FULL and f["failure_reason"] == "hand_full"
    assert f["failure_primitive"] == PRIMITIVES[0] and f["failure_node"] == 2 and f["failure_line"] == 5
    assert f["failure_node_name"] == "grab pumpkin" and f["unmet_terms"] == ["(inside pumpkin_1 cabinet_1)"]
    assert f["failure_cause"] == f"precondition: {PRIMITIVES[0]} hand_full @ GRASP 'grab pumpkin' (line 5)"


def test_episode_fields_goal_unmet_front_end_and_success():
    none = {"fail_code": F.NONE, "fail_primitive": -1, "fail_node": -1, "first_fail_code": F.NONE,
            "first_fail_primitive": -1}
    f = explain.episode_fields(none, klass="goal_unmet", success=False, terms=[False, False],
                               term_names=["(x)", "(y)"])
    assert f["failure_cause"] == "goal_unmet: (x) (+1 more)" and f["failure_code"] is None
    d = SimpleNamespace(code="xml_syntax", message="bad", line=7, severity="error")
    f = explain.episode_fields(None, klass="malformed_xml", success=False, terms=[False], term_names=["(x)"],
                               diagnostics=[d])
    assert f["failure_cause"] == "malformed_xml: xml_syntax (line 7)" and f["failure_line"] == 7
    f = explain.episode_fields(none, klass="none", success=True, terms=[True], term_names=["(x)"])
    assert f["failure_cause"] == "" and f["unmet_terms"] is None


def test_histogram_and_group_causes():
    h = explain.histogram(["", "a", "b", "a", ""])
    assert h == [{"cause": "a", "count": 2, "instances": [1, 3]}, {"cause": "b", "count": 1, "instances": [2]}]
    ep = pd.DataFrame({"success": [False, False, True, False], "failure_class": ["precondition"] * 2 + ["none", "goal_unmet"],
                       "failure_cause": ["p", "p", "", ""], "sample_key": ["s1", "s2", "s1", "s1"],
                       "instance": [0, 1, 2, 3], "task": ["t"] * 4, "model": ["m"] * 4})
    g = explain.group_causes(ep)
    assert g["failure_cause"].tolist() == ["p", "goal_unmet"] and g["episodes"].tolist() == [2, 1]
    assert g["samples"].tolist() == [2, 1] and abs(g["share"].sum() - 1) < 1e-9


RADIO = ('<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>'
         '<Action ID="GRASP" obj="radio_receiver"/><Action ID="TOGGLE_ON" obj="radio_receiver"/>'
         '</Sequence></BehaviorTree></root>')


def test_replay_adds_a_failure_histogram_over_instances(tmp_path):
    src, out = tmp_path / "in.jsonl", tmp_path / "out.jsonl"
    src.write_text(json.dumps({"id": "held", "activity": "turning_on_radio", "bt_xml": RADIO}) + "\n")
    assert replay.main([str(src), "--out", str(out), "--instances", "3"]) == 0
    (row,) = [json.loads(l) for l in out.read_text().splitlines()]
    assert {"id", "success", "bt_status", "goal_satisfied", "failure", "ticks", "success_rate"} <= set(row)
    assert row["unmet_terms"] == ["(toggled_on radio_receiver_1)"]
    h = row["failure_histogram"]
    assert sum(e["count"] for e in h) == 3 - round(3 * row["success_rate"])
    assert h[0]["cause"] == "precondition: TOGGLE_ON holding_blocks_action"


def test_name_notes_report_renames_and_unknown_objects_with_closest_names():
    task = load_task("turning_on_radio")
    xml = ('<root main_tree_to_execute="M"><BehaviorTree ID="M"><Sequence>\n'
           '<Action ID="NAVIGATE_TO" obj="radio"/>\n<Action ID="TOGGLE_ON" obj="radio_reciever"/>\n'
           '<Action ID="GRASP" obj="radio_receiver_1"/>\n</Sequence></BehaviorTree></root>')
    notes = explain.name_notes(xml, task, "omnigibson")
    assert "radio -> radio_receiver_1" in notes.renames
    assert not any(r.startswith("radio_receiver_1") for r in notes.renames)
    assert "radio_reciever" in notes.unknown and notes.unknown["radio_reciever"]
    hint = explain.unknown_hint(notes, 3, "TOGGLE_ON")
    assert hint.startswith("obj 'radio_reciever' names no object (closest: ") and "radio" in hint
    assert explain.unknown_hint(notes, 2, "NAVIGATE_TO") == ""
    assert explain.name_notes("not xml", task) == explain.NameNotes()
