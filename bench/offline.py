"""Offline metrics of a generated tree against a reference tree, as the thesis defines them (§5.1).

Why: the thesis judges generation quality before simulation (Tables 7-8, Figure 15): XML validity, BT-CPP
validity, structural compliance, action Jaccard, BLEU and ROUGE. ``vlm.evaluate`` and the sweep share these
definitions through two calls:

* ``offline_scores(prediction_text, reference_text, *, inference_s=None) -> dict`` for one pair;
* ``aggregate(rows) -> dict`` over many such dicts.

Definitions (the thesis, §5.1.1-5.1.2):

* the XML is the last ``<root ...</root>`` block of the text (``bt_compile.extract``, thesis mode);
* ``xml_valid``: that block parses with a standard XML parser;
* ``btcpp_valid``: XML-valid, and it has at least one ``<BehaviorTree ID="...">`` (ID mandatory), each
  with exactly one child element;
* ``structural_match`` (eq. 6): the sets of decorator tags present, from
  D = {RetryUntilSuccessful, Fallback, Condition, Timeout, SubTree}, are equal. Only defined for BT-CPP
  valid predictions, but the percentage in Table 8 is taken over *all* examples (SmolVLM2: (142 + 10) /
  228 = 66.67 % with 200 valid), so an invalid prediction counts as no match in ``aggregate``;
  ``linear`` = the reference has no decorator (Table 8's linear/decorator split);
* ``action_jaccard`` (eq. 7): Jaccard index of the sets of distinct action primitives (``<Action ID=X>``
  and compact leaves ``<X .../>`` that are not BT.CPP built-in nodes); structural tags, decorators and
  conditions are excluded; two empty sets give 1.0. Only on BT-CPP valid predictions; ``aggregate``
  reports mean +- std and n;
* ``bleu``: sacrebleu sentence BLEU (0-100) of the prediction's XML against the reference's XML (the whole
  text where there is no block); ``aggregate`` gives corpus BLEU and the mean sentence BLEU;
* ``rouge1/rouge2/rougeL/rougeLsum``: rouge-score F-measures (0-1, Porter stemming), mean in ``aggregate``.
"""
from __future__ import annotations

import math
from functools import lru_cache
from typing import Iterable, Mapping

import numpy as np
import sacrebleu
from lxml import etree
from rouge_score import rouge_scorer

from bt_compile import nodes as _nodes
from bt_compile.extract import extract as _extract

DECORATOR_VOCABULARY = ("RetryUntilSuccessful", "Fallback", "Condition", "Timeout", "SubTree")
_STRUCTURAL_TAGS = {"root", "BehaviorTree", "TreeNodesModel", "include"}
_NON_ACTION_TAGS = set(_nodes.BUILTINS) | set(_nodes.EXPLICIT_TAGS) | set(_nodes.V3_NAMES) | _STRUCTURAL_TAGS
ROUGE_TYPES = ("rouge1", "rouge2", "rougeL", "rougeLsum")

_PARSER = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False, load_dtd=False)


def extract_xml(text: str | None) -> str | None:
    """The XML block the thesis would take from a model's text (None when there is no text)."""
    if not isinstance(text, str) or not text.strip():
        return None
    return _extract(text, mode="thesis").xml


def _parse(xml: str | None):
    if not xml:
        return None
    try:
        return etree.fromstring(xml.encode("utf-8"), _PARSER)
    except (etree.XMLSyntaxError, ValueError):
        return None


def _elements(root) -> list:
    """Every element below root, skipping comments/PIs and the TreeNodesModel section."""
    out = []
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        if any(a.tag == "TreeNodesModel" for a in el.iterancestors()) or el.tag == "TreeNodesModel":
            continue
        out.append(el)
    return out


def btcpp_valid(root) -> bool:
    """At least one ``<BehaviorTree ID=...>``, each with exactly one child element (thesis §5.1.1)."""
    if root is None:
        return False
    trees = [root] if root.tag == "BehaviorTree" else list(root.iter("BehaviorTree"))
    if not trees:
        return False
    for t in trees:
        if not t.get("ID"):
            return False
        if sum(1 for c in t if isinstance(c.tag, str)) != 1:
            return False
    return True


def decorator_set(root) -> frozenset[str]:
    """D(tree): the decorator tags of :data:`DECORATOR_VOCABULARY` present."""
    if root is None:
        return frozenset()
    return frozenset(el.tag for el in _elements(root) if el.tag in DECORATOR_VOCABULARY)


def action_set(root) -> frozenset[str]:
    """A(tree): distinct action primitives (``<Action ID>`` values and compact primitive tags)."""
    if root is None:
        return frozenset()
    acts = set()
    for el in _elements(root):
        if el.tag == "Action":
            if el.get("ID"):
                acts.add(el.get("ID"))
        elif el.tag not in _NON_ACTION_TAGS and len([c for c in el if isinstance(c.tag, str)]) == 0:
            acts.add(el.tag)
    return frozenset(acts)


def jaccard(a: frozenset, b: frozenset) -> float:
    """|a & b| / |a | b|, 1.0 for two empty sets."""
    union = a | b
    return 1.0 if not union else len(a & b) / len(union)


@lru_cache(maxsize=1)
def _rouge_scorer():
    return rouge_scorer.RougeScorer(list(ROUGE_TYPES), use_stemmer=True)


def _lexical_text(text: str | None, xml: str | None) -> str:
    return xml if xml is not None else (text or "")


def lexical_scores(prediction: str, reference: str) -> dict:
    """BLEU (sacrebleu sentence BLEU, 0-100) and ROUGE F-measures (0-1) of two strings."""
    bleu = sacrebleu.sentence_bleu(prediction, [reference]).score if prediction or reference else 0.0
    scores = _rouge_scorer().score(reference, prediction)
    return {"bleu": float(bleu), **{k: float(scores[k].fmeasure) for k in ROUGE_TYPES}}


def offline_scores(prediction_text: str | None, reference_text: str, *, inference_s: float | None = None) -> dict:
    """Every offline metric of one prediction against its reference (module docstring)."""
    pred_xml, ref_xml = extract_xml(prediction_text), extract_xml(reference_text)
    pred, ref = _parse(pred_xml), _parse(ref_xml)
    valid = btcpp_valid(pred)
    ref_decorators = decorator_set(ref)
    pred_decorators = decorator_set(pred) if pred is not None else frozenset()
    row = {
        "xml_valid": pred is not None,
        "btcpp_valid": valid,
        "reference_valid": btcpp_valid(ref),
        "linear": not ref_decorators,
        "decorators_pred": sorted(pred_decorators),
        "decorators_ref": sorted(ref_decorators),
        "structural_match": (pred_decorators == ref_decorators) if valid else None,
        "actions_pred": sorted(action_set(pred)),
        "actions_ref": sorted(action_set(ref)),
        "action_jaccard": jaccard(action_set(pred), action_set(ref)) if valid else None,
        "inference_s": float(inference_s) if inference_s is not None else None,
        "prediction_xml": pred_xml,
        "reference_xml": ref_xml,
    }
    hyp, refx = _lexical_text(prediction_text, pred_xml), _lexical_text(reference_text, ref_xml)
    row["bleu_hypothesis"], row["bleu_reference"] = hyp, refx
    row.update(lexical_scores(hyp, refx))
    return row


def _mean_std(values: list[float]) -> tuple[float, float]:
    if not values:
        return math.nan, math.nan
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=0))


def aggregate(rows: Iterable[Mapping]) -> dict:
    """Table 7/8/Figure 15 figures over rows of :func:`offline_scores`.

    Percentages are over all rows (n); ``structural_match_linear``/``_decorator`` are counts of matches
    among linear/decorator references (Table 8's "of 152"/"of 76"); ``action_jaccard_mean/std/n`` over
    BT-CPP valid rows (population std). Corpus BLEU needs the ``bleu_hypothesis``/``bleu_reference``
    texts kept in each row.
    """
    rows = list(rows)
    n = len(rows)
    out: dict = {"n": n}
    if n == 0:
        return out
    pct = lambda xs: 100.0 * sum(bool(x) for x in xs) / n  # noqa: E731
    out["xml_valid_pct"] = pct(r["xml_valid"] for r in rows)
    out["btcpp_valid_pct"] = pct(r["btcpp_valid"] for r in rows)
    out["structural_match_pct"] = pct(r["structural_match"] is True for r in rows)
    out["n_linear"] = sum(1 for r in rows if r["linear"])
    out["n_decorator"] = n - out["n_linear"]
    out["structural_match_linear"] = sum(1 for r in rows if r["linear"] and r["structural_match"] is True)
    out["structural_match_decorator"] = sum(1 for r in rows if not r["linear"] and r["structural_match"] is True)
    jac = [r["action_jaccard"] for r in rows if r["action_jaccard"] is not None]
    out["action_jaccard_mean"], out["action_jaccard_std"] = _mean_std(jac)
    out["action_jaccard_n"] = len(jac)
    times = [r["inference_s"] for r in rows if r.get("inference_s") is not None]
    out["inference_s_mean"], out["inference_s_std"] = _mean_std(times)
    out["inference_s_n"] = len(times)
    out["bleu_sentence_mean"] = _mean_std([r["bleu"] for r in rows])[0]
    if all("bleu_hypothesis" in r and "bleu_reference" in r for r in rows):
        hyps = [r["bleu_hypothesis"] for r in rows]
        refs = [r["bleu_reference"] for r in rows]
        out["bleu"] = float(sacrebleu.corpus_bleu(hyps, [refs]).score)
    for k in ROUGE_TYPES:
        out[k] = _mean_std([r[k] for r in rows])[0]
    return out
