"""Every failing episode explained (issue #16): plain functions over verdict data (the episode's failing
node / primitive / failure code, its goal-term booleans, the compiler's diagnostics), kept apart from the
simulator so any evaluator can feed them.

* :func:`episode_fields` -> the explanation columns of one ``episodes.parquet`` row: ``unmet_terms``
  (readable BDDL, every failing instance), ``failure_code`` (mjx_world.failures int) and
  ``failure_reason`` (its name), ``failure_primitive``, ``failure_node`` (program node index),
  ``failure_node_id`` / ``failure_node_name`` and ``failure_line`` (1-based line of the failing element in
  the sample's XML), ``first_failure_primitive`` / ``first_failure_reason`` (the first primitive that
  failed, perhaps absorbed by a Fallback), ``failure_cause`` (the grouping label of :func:`cause`);
* :func:`cause` -> one short label per failure, the unit the report and ``bench.replay`` count over
  instances: ``precondition: GRASP hand_full @ Grasp pumpkin (line 7)``, ``goal_unmet: (inside pumpkin_1
  cabinet_1)``, ``unknown_object: obj 'radio'``;
* :func:`histogram` -> causes counted over a list of episodes (``bench.replay``'s per-episode
  ``failure_histogram``), :func:`group_causes` -> the report's table of causes across instances.
"""
from __future__ import annotations

import collections
import dataclasses
import difflib
from typing import Iterable, Mapping, Sequence

import pandas as pd
from lxml import etree

from bt_compile.library import PRIMITIVES
from mjx_world import failures as F
from mjx_world import names as N
from mjx_world.names import write_name
from mjx_world.terms import object_names, unmet

#: failure classes that come from the front end (no node ran): their line is the diagnostic's.
_NO_RUN = ("no_xml", "malformed_xml", "not_btcpp", "unsupported_node", "too_large")

def _prim_name(p: int) -> str | None:
    return PRIMITIVES[p] if 0 <= p < len(PRIMITIVES) else None


def _code_name(code: int) -> str | None:
    try:
        return F.name(int(code))
    except (IndexError, ValueError):
        return f"code_{int(code)}"


def first_diagnostic(diagnostics: Iterable) -> tuple[str, str, int]:
    """(code, message, line) of the first error diagnostic, or ("", "", 0)."""
    for d in diagnostics or ():
        if getattr(d, "severity", "error") == "error":
            return str(d.code), str(d.message), int(getattr(d, "line", 0) or 0)
    return "", "", 0


def cause(klass: str, *, primitive: str | None = None, reason: str | None = None, node: str | None = None,
          line: int | None = None, unmet_terms: Sequence[str] = (), diagnostic: str = "") -> str:
    """The grouping label of one failure (module docstring); ``""`` for a success."""
    if klass in (None, "none"):
        return ""
    where = ""
    if node:
        where = f" @ {node}" + (f" (line {line})" if line else "")
    if klass in ("precondition", "unknown_object", "unknown_primitive", "bad_parameters") and primitive:
        return f"{klass}: {primitive} {reason or ''}".rstrip() + where
    if klass in ("goal_unmet", "tick_limit"):
        if not unmet_terms:
            return klass
        more = f" (+{len(unmet_terms) - 1} more)" if len(unmet_terms) > 1 else ""
        return f"{klass}: {unmet_terms[0]}{more}"
    if diagnostic:
        return f"{klass}: {diagnostic}"
    return klass


def episode_fields(r: Mapping | None, *, klass: str, success: bool, terms, term_names: Sequence[str],
                   info=None, diagnostics: Sequence = ()) -> dict:
    """The explanation columns of one episode (module docstring).

    ``r``: the episode's result entries (``fail_code``, ``fail_primitive``, ``fail_node``,
    ``first_fail_code``, ``first_fail_primitive``; None when the tree never ran); ``terms``: its goal-term
    booleans; ``term_names``: readable terms (mjx_world.terms.goal_terms); ``info``: the program's
    ProgramInfo (ids, names, lines per node); ``diagnostics``: the compiler's."""
    out = {"unmet_terms": None, "failure_code": None, "failure_reason": None, "failure_node": None,
           "failure_node_id": None, "failure_node_name": None, "failure_line": None,
           "first_failure_primitive": None, "first_failure_reason": None, "failure_cause": ""}
    if success:
        return out
    u = unmet(term_names, terms) if terms is not None and len(term_names) else []
    out["unmet_terms"] = u
    d_code, d_msg, d_line = first_diagnostic(diagnostics)
    prim = reason = node_label = None
    line = None
    if r is not None and klass not in _NO_RUN:
        code, node = int(r.get("fail_code", F.NONE)), int(r.get("fail_node", -1))
        if code != F.NONE and node >= 0:
            prim = _prim_name(int(r.get("fail_primitive", -1))) or "UNKNOWN"
            reason = _code_name(code)
            out.update(failure_code=code, failure_reason=reason, failure_primitive=prim, failure_node=node)
            if info is not None and node < len(info.ids):
                name, id_ = info.names[node], info.ids[node]
                line = int(info.lines[node]) or None
                node_label = id_ if name in ("", id_) else f"{id_} {name!r}"
                out.update(failure_node_id=id_, failure_node_name=name, failure_line=line)
        fcode = int(r.get("first_fail_code", F.NONE))
        if fcode != F.NONE:
            out.update(first_failure_primitive=_prim_name(int(r.get("first_fail_primitive", -1))) or "UNKNOWN",
                       first_failure_reason=_code_name(fcode))
    elif d_line:
        out["failure_line"] = d_line
    diag = f"{d_code} (line {d_line})" if d_code and d_line else d_code
    out["failure_cause"] = cause(klass, primitive=prim, reason=reason, node=node_label, line=line,
                                 unmet_terms=u, diagnostic=diag if klass in _NO_RUN or r is None else "")
    return out


def histogram(causes: Iterable[str], *, examples: Iterable[int] | None = None, top: int = 20) -> list[dict]:
    """``[{"cause", "count", "instances": [first 5 instance indices]}]``, most frequent first, successes
    (empty causes) left out; ``examples`` gives each entry's instance index (default: its position)."""
    counts: collections.Counter = collections.Counter()
    where: dict[str, list[int]] = collections.defaultdict(list)
    idx = list(examples) if examples is not None else None
    for i, c in enumerate(causes):
        if not c:
            continue
        counts[c] += 1
        if len(where[c]) < 5:
            where[c].append(idx[i] if idx is not None else i)
    return [{"cause": c, "count": n, "instances": where[c]} for c, n in counts.most_common(top)]


def group_causes(episodes, by: Sequence[str] = ("failure_class", "failure_cause")):
    """The report's failures by cause across instances: one row per cause with ``episodes`` (count),
    ``share`` (of all failing episodes), ``samples`` (distinct samples it hit), ``instances`` (distinct
    instance indices), ``tasks`` and ``models`` (sorted, comma-joined). Most frequent first."""
    cols = list(by) + ["episodes", "share", "samples", "instances", "tasks", "models"]
    if episodes is None or len(episodes) == 0 or "failure_cause" not in episodes.columns:
        return pd.DataFrame(columns=cols)
    f = episodes[~episodes["success"].astype(bool)].copy()
    if f.empty:
        return pd.DataFrame(columns=cols)
    f["failure_cause"] = f["failure_cause"].fillna("").replace("", None).fillna(f["failure_class"])
    g = f.groupby(list(by), dropna=False)
    out = pd.DataFrame({
        "episodes": g.size(),
        "samples": g["sample_key"].nunique() if "sample_key" in f else g.size(),
        "instances": g["instance"].nunique(),
        "tasks": g["task"].agg(lambda s: ", ".join(sorted(set(map(str, s))))),
        "models": g["model"].agg(lambda s: ", ".join(sorted(set(map(str, s))))),
    }).reset_index()
    out["share"] = out["episodes"] / len(f)
    return out.sort_values(["episodes"] + list(by), ascending=[False] + [True] * len(by))[cols].reset_index(drop=True)


# ------------------------------------------------------------------------------------------------ names
@dataclasses.dataclass(frozen=True)
class NameNotes:
    """What the resolver did with a tree's object names: ``renames`` (``"radio -> radio_receiver_1"``: a
    name accepted for a different object name), ``unknown`` (name -> its closest valid names), and
    ``by_line`` ((line, element ID) -> the object names written on that element)."""

    renames: tuple[str, ...] = ()
    unknown: Mapping[str, tuple[str, ...]] = dataclasses.field(default_factory=dict)
    by_line: Mapping[tuple[int, str], tuple[str, ...]] = dataclasses.field(default_factory=dict)


def name_notes(xml: str | None, task, profile: str = "omnigibson", mapping=None) -> NameNotes:
    """:class:`NameNotes` of one sample's XML against ``task`` (mjx_world.names resolution, the same the
    world uses; the valid names are those ``python -m bench.objects`` lists)."""
    if not xml:
        return NameNotes()
    try:
        root = etree.fromstring(xml.encode("utf-8"), etree.XMLParser(resolve_entities=False, no_network=True))
    except (etree.XMLSyntaxError, ValueError):
        return NameNotes()
    short = _short_names(task)
    valid = sorted({write_name(task, i, profile) or "" for i in range(len(task.object_names))
                    if task.object_names[i] and not task.is_agent[i]} - {""})
    renames, unknown, by_line = [], {}, {}
    seen = set()
    for el in root.iter():
        if not isinstance(el.tag, str):
            continue
        vals = tuple(v for k, v in el.attrib.items() if k in N.OBJECT_PORTS)
        if not vals:
            continue
        by_line[(int(el.sourceline or 0), el.get("ID") or el.tag)] = vals
        for v in vals:
            if v in seen:
                continue
            seen.add(v)
            slot = N.resolve_name(task, v, profile=profile, mapping=mapping)
            if slot >= 0:
                base = short[slot].rsplit("_", 1)[0] if short[slot].rsplit("_", 1)[-1].isdigit() else short[slot]
                if v.lower() not in (short[slot].lower(), task.object_names[slot].lower(), base.lower()):
                    renames.append(f"{v} -> {short[slot]}")   # not just a dropped instance number
            else:
                unknown[v] = tuple(difflib.get_close_matches(v, valid, n=3, cutoff=0.4))
    return NameNotes(tuple(renames), unknown, by_line)


def _short_names(task):
    return object_names(task)


def unknown_hint(notes: NameNotes, line: int | None, node_id: str | None) -> str:
    """``obj 'radio_1' names no object (closest: radio_receiver_1)`` for the failing element, or ""."""
    vals = notes.by_line.get((int(line or 0), str(node_id)), ())
    bad = [v for v in vals if v in notes.unknown]
    if not bad:
        return ""
    v = bad[0]
    close = notes.unknown[v]
    return f"obj {v!r} names no object" + (f" (closest: {', '.join(close)})" if close else "")
