"""bt_compile.extract: the thesis' extraction rule (reference: the recorded ``bt_xml`` of every episode) and
lenient recovery."""
import json

import pytest

from bt_compile.extract import extract, thesis_block
from tests.conftest import EPISODES

ROOT_A = '<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><GRASP obj="a"/></BehaviorTree></root>'
ROOT_B = '<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><GRASP obj="b"/></BehaviorTree></root>'


def _records():
    path = EPISODES / "outputs.jsonl"
    if not path.exists():
        pytest.skip("../shared not available")
    return [json.loads(line) for line in path.read_text().splitlines()]


def codes(e):
    return [d.code for d in e.diagnostics]


def test_recorded_bt_xml_is_reproduced():
    """The executed XML (bt_xml) equals the re-extraction for >= 203 of the 207 records with an output."""
    recs = [r for r in _records() if r["output"] is not None]
    assert len(recs) == 207
    same = [r["id"] for r in recs if extract(r["output"]).xml == r["bt_xml"]]
    assert len(same) >= 203, len(same)


def test_last_main_root_block_wins():
    e = extract("first " + ROOT_A + " then " + ROOT_B)
    assert e.xml == ROOT_B and "several_root_blocks" in codes(e)


def test_main_root_preferred_over_later_plain_root():
    plain = '<root><BehaviorTree ID="X"><RELEASE/></BehaviorTree></root>'
    assert extract(ROOT_A + "\n" + plain).xml == ROOT_A
    assert extract(plain).xml == plain


def test_first_closing_tag_after_start():
    text = ROOT_A[:-7] + "</root> trailing </root>"
    assert extract(text).xml == ROOT_A


def test_fences_removed_and_case_sensitive():
    e = extract("```xml\n" + ROOT_A + "\n```")
    assert e.xml == ROOT_A and "fences_removed" in codes(e)
    upper = "<Root><BehaviorTree ID='MainTree'><GRASP obj='a'/></BehaviorTree></Root>"
    e = extract(upper)
    assert e.xml == upper and "no_root_block" in codes(e)  # passed on whole: <Root> does not count


def test_no_closing_root_passes_whole_text_on():
    text = "Plan:\n```xml\n<root main_tree_to_execute=\"MainTree\"><BehaviorTree ID=\"MainTree\">"
    e = extract(text)
    assert e.xml == text  # raw, fences included, as generate_bt did
    assert "no_root_block" in codes(e) and "no_xml" not in codes(e)


def test_no_xml_at_all():
    e = extract("I cannot help with that. Plan: go to the fridge.")
    assert "no_xml" in codes(e) and e.xml is not None
    for empty in ("", "   ", None, b""):
        e = extract(empty)
        assert e.xml is None and codes(e)[0] == "no_xml"


def test_state_analysis_cut():
    text = ROOT_B + "\nState Analysis: ok\n" + ROOT_A
    e = extract(text)
    assert e.xml == ROOT_A and "state_analysis_cut" in codes(e)
    # everything before the LAST occurrence is dropped, so a root block before it is invisible
    e = extract(ROOT_A + "\nState Analysis: nothing here")
    assert "no_xml" in codes(e)
    assert extract(ROOT_A + "\nState Analysis: nothing here", cut_state_analysis=False).xml == ROOT_A


def test_thesis_block_matches_recorded_for_raw_fallback():
    """Records whose output has no <root>...</root> pair were executed with the whole output."""
    recs = [r for r in _records() if r["output"] is not None and thesis_block(r["output"]) is None]
    assert recs, "the corpus has outputs without a root block"
    for r in recs:
        assert extract(r["output"]).xml == r["bt_xml"] == r["output"], r["id"]


def test_lenient_recovers_bare_tree_and_control_node():
    bare = '<BehaviorTree ID="MainTree"><Sequence><GRASP obj="a"/></Sequence></BehaviorTree>'
    e = extract("Plan:\n" + bare, mode="lenient")
    assert e.recovered and e.xml.startswith('<root BTCPP_format="4">') and bare in e.xml
    assert "lenient_recovered" in codes(e)
    seq = '<Sequence><GRASP obj="a"/><RELEASE/></Sequence>'
    e = extract("here you go: " + seq + " done", mode="lenient")
    assert e.recovered and seq in e.xml and '<BehaviorTree ID="MainTree">' in e.xml
    # thesis mode never recovers
    assert not extract("Plan:\n" + bare).recovered
    # a complete root block is taken as in thesis mode
    assert extract(ROOT_A, mode="lenient").xml == ROOT_A


def test_lenient_recovery_parses():
    from bt_compile.parse import parse
    e = extract("<Fallback><GRASP obj='a'/><RELEASE/></Fallback>", mode="lenient")
    pr = parse(e.xml)
    assert pr.doc is not None and pr.doc.trees[0].root.tag == "Fallback"


def test_scene_analysis_block():
    text = ('scene_analysis:\n  target: "radio"\n  destination: ""\n  expected_sequence: "go, toggle"\n'
            "Plan:\n" + ROOT_A)
    e = extract(text)
    assert e.scene_analysis == {"target": "radio", "destination": "", "expected_sequence": "go, toggle"}
    assert e.scene_analysis_text.startswith("scene_analysis:") and "Plan" not in e.scene_analysis_text
    # ends at the XML when there is no Plan: line
    e = extract('scene_analysis:\n  target: "radio"\n' + ROOT_A)
    assert e.scene_analysis == {"target": "radio"}
    assert "scene_analysis_missing" in codes(extract(ROOT_A))


def test_scene_analysis_invalid_yaml_never_raises():
    e = extract('scene_analysis:\n  target: "["a", "b"]"\n  destination: x: y: z\nPlan:\n' + ROOT_A)
    assert "scene_analysis_invalid" in codes(e)
    assert e.scene_analysis["target"] == '["a", "b"]'
    for junk in ("scene_analysis:\n  - [", "scene_analysis: !!python/object:os.system x", "scene_analysis: 3"):
        extract(junk)  # must not raise


def test_scene_analysis_matches_recorded_field():
    n = 0
    for r in _records():
        if r["output"] is None or not r["scene_analysis"]:
            continue
        e = extract(r["output"])
        if e.scene_analysis_text and r["scene_analysis"].startswith(e.scene_analysis_text):
            n += 1
    assert n >= 199, n  # 19_outfit_a_basic_toolbox/cot/adapter/1: the recorded field differs from its output
