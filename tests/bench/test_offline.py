"""bench.offline: the thesis' offline metrics on hand-computed cases."""
import math

import pytest

from bench.offline import aggregate, offline_scores

REF = """<root main_tree_to_execute="MainTree">
  <BehaviorTree ID="MainTree">
    <Sequence>
      <Action ID="NAVIGATE_TO" obj="cup"/>
      <RetryUntilSuccessful num_attempts="3">
        <Action ID="GRASP" obj="cup"/>
      </RetryUntilSuccessful>
      <Action ID="PLACE_ON_TOP" obj="table"/>
    </Sequence>
  </BehaviorTree>
</root>"""

LINEAR = """<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
<Action ID="NAVIGATE_TO" obj="cup"/><GRASP obj="cup"/><Action ID="PLACE_INSIDE" obj="box"/>
</Sequence></BehaviorTree></root>"""


def test_identical_prediction_scores_perfectly():
    r = offline_scores("scene_analysis:\n  target: cup\nPlan:\n" + REF, REF)
    assert r["xml_valid"] and r["btcpp_valid"] and r["structural_match"] is True
    assert r["action_jaccard"] == 1.0 and r["decorators_ref"] == ["RetryUntilSuccessful"] and not r["linear"]
    assert r["bleu"] == pytest.approx(100.0)
    assert all(r[k] == pytest.approx(1.0) for k in ("rouge1", "rouge2", "rougeL", "rougeLsum"))


def test_structure_and_jaccard_hand_case():
    r = offline_scores(LINEAR, REF)
    # D(pred) = {} != {RetryUntilSuccessful}; A(pred) = {NAVIGATE_TO, GRASP, PLACE_INSIDE} (compact GRASP counts),
    # A(ref) = {NAVIGATE_TO, GRASP, PLACE_ON_TOP}: |&| = 2, |u| = 4
    assert r["structural_match"] is False
    assert r["actions_pred"] == ["GRASP", "NAVIGATE_TO", "PLACE_INSIDE"]
    assert r["action_jaccard"] == pytest.approx(0.5)
    assert 0 < r["bleu"] < 100 and 0 < r["rouge1"] < 1


def test_validity_levels():
    bad_xml = offline_scores("<root><BehaviorTree ID='M'><Sequence></root>", REF)
    assert not bad_xml["xml_valid"] and not bad_xml["btcpp_valid"]
    assert bad_xml["structural_match"] is None and bad_xml["action_jaccard"] is None
    # well-formed XML but no BehaviorTree ID / two children: XML valid, not BT-CPP valid
    no_id = offline_scores("<root><BehaviorTree><Sequence/></BehaviorTree></root>", REF)
    assert no_id["xml_valid"] and not no_id["btcpp_valid"]
    two = offline_scores("<root><BehaviorTree ID='M'><Sequence/><Sequence/></BehaviorTree></root>", REF)
    assert two["xml_valid"] and not two["btcpp_valid"]
    nothing = offline_scores(None, REF)
    assert not nothing["xml_valid"] and nothing["bleu"] == 0.0
    # entities are never expanded
    evil = offline_scores('<!DOCTYPE r [<!ENTITY a "aaaa">]><root><BehaviorTree ID="M"><Sequence>&a;</Sequence>'
                          '</BehaviorTree></root>', REF)
    assert isinstance(evil["xml_valid"], bool)


def test_conditions_and_fallback_are_decorators_not_actions():
    pred = """<root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Fallback>
    <Condition ID="IS_OPEN" obj="box"/><Action ID="OPEN" obj="box"/></Fallback></BehaviorTree></root>"""
    r = offline_scores(pred, pred)
    assert r["decorators_pred"] == ["Condition", "Fallback"] and r["actions_pred"] == ["OPEN"]


def _row(linear, match, valid=True, jac=1.0, t=None):
    return {"xml_valid": valid, "btcpp_valid": valid, "linear": linear,
            "structural_match": (match if valid else None), "action_jaccard": (jac if valid else None),
            "inference_s": t, "bleu": 50.0, "rouge1": 0.5, "rouge2": 0.25, "rougeL": 0.5, "rougeLsum": 0.5}


def test_aggregate_reproduces_table8_smolvlm2_denominator():
    # Table 8, SmolVLM2 FT: 142 of 152 linear and 10 of 76 decorator examples match; 200 of 228 BT-CPP valid:
    # structural match = (142 + 10) / 228 = 66.67 % (over all examples, not over the 200 valid ones)
    rows = ([_row(True, True)] * 142 + [_row(True, False)] * 2 + [_row(True, False, valid=False)] * 8
            + [_row(False, True)] * 10 + [_row(False, False)] * 46 + [_row(False, False, valid=False)] * 20)
    a = aggregate(rows)
    assert a["n"] == 228 and a["n_linear"] == 152 and a["n_decorator"] == 76
    assert a["structural_match_linear"] == 142 and a["structural_match_decorator"] == 10
    assert a["structural_match_pct"] == pytest.approx(66.67, abs=0.005)
    assert a["btcpp_valid_pct"] == pytest.approx(100 * 200 / 228)
    assert a["action_jaccard_n"] == 200


def test_aggregate_jaccard_and_time_mean_std():
    rows = [_row(True, True, jac=1.0, t=10.0), _row(True, True, jac=0.5, t=20.0), _row(True, False, valid=False)]
    a = aggregate(rows)
    assert a["action_jaccard_mean"] == pytest.approx(0.75) and a["action_jaccard_std"] == pytest.approx(0.25)
    assert a["inference_s_mean"] == 15.0 and a["inference_s_std"] == 5.0 and a["inference_s_n"] == 2
    assert "bleu" not in a  # corpus BLEU needs the texts
    assert aggregate([]) == {"n": 0}


def test_aggregate_corpus_bleu():
    rows = [offline_scores(REF, REF), offline_scores(LINEAR, REF)]
    a = aggregate(rows)
    assert 0 < a["bleu"] < 100 and math.isfinite(a["bleu_sentence_mean"])
