"""Failure taxonomy: the verdict classes (assigned by ``mjx_world.evaluate.classify``), and counts per model.

Why: "bad input is data": every model output gets a class, from "no XML at all" to "the plan ran and the
goal was not met", so a report can say *why* a model fails, not only how often. The classes are the stable
failure classes of docs/architecture.md, in pipeline order (an output stops at the first stage it fails):

no_xml, malformed_xml, not_btcpp, unsupported_node, too_large (front end: the tree never runs);
unknown_primitive, unknown_object, bad_parameters (naming: at compile time, or when a leaf is ticked);
precondition (a primitive's precondition was violated: which primitive, which reason); tick_limit (a bound
of the evaluator was exhausted: ticks, events within one tick or wake-ups; docs/engine.md); goal_unmet (the tree ended, the BDDL goal is false: which terms); none (success).
``error`` marks a crash inside btbatch itself (a bug, never the model's fault), kept visible.

The thesis' BT Valid ("parseable as BehaviorTree.CPP XML") is false exactly for the front-end classes:
its executor fails unknown leaves and names only when they are ticked.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Mapping, Sequence

import pandas as pd


FRONT_END = ("no_xml", "malformed_xml", "not_btcpp", "unsupported_node", "too_large")
NAMING = ("unknown_primitive", "unknown_object", "bad_parameters")
WORLD = ("precondition", "tick_limit", "goal_unmet")
CLASSES: tuple[str, ...] = FRONT_END + NAMING + WORLD + ("error", "none")

#: bt_status names (bt_compile.status ints).
STATUS_NAMES = {0: "IDLE", 1: "RUNNING", 2: "SUCCESS", 3: "FAILURE", 4: "SKIPPED", 5: "ERROR"}


@dataclass(frozen=True)
class Failure:
    """A classified verdict. ``primitive``/``reason`` for world failures (``GRASP`` / ``hand_full``),
    ``terms`` = unmet goal terms for ``goal_unmet``, ``detail`` = a human message."""

    cls: str
    primitive: str | None = None
    reason: str | None = None
    terms: tuple[str, ...] = ()
    detail: str = ""

    def __post_init__(self):
        if self.cls not in CLASSES:
            raise ValueError(f"unknown failure class {self.cls!r}")

    @property
    def label(self) -> str:
        """``precondition:GRASP:hand_full``, ``goal_unmet``, ``unknown_object`` ... (for counts)."""
        parts = [self.cls] + [p for p in (self.primitive, self.reason) if p and self.cls == "precondition"]
        return ":".join(parts)

    def as_dict(self) -> dict:
        return {"class": self.cls, "primitive": self.primitive, "reason": self.reason,
                "terms": list(self.terms), "detail": self.detail}


def bt_valid(front_end_class: str | None) -> bool:
    """The thesis' BT Valid from the compile verdict: not a front-end failure."""
    return front_end_class not in FRONT_END


def counts(rows: Iterable[Mapping], by: Sequence[str] = ("model",), column: str = "failure_class"):
    """A DataFrame: one row per ``by`` group, one column per class of :data:`CLASSES` (zeros included)."""
    df = pd.DataFrame(list(rows))
    if df.empty:
        return pd.DataFrame(columns=list(by) + list(CLASSES))
    table = df.groupby(list(by))[column].value_counts().unstack(fill_value=0)
    for c in CLASSES:
        if c not in table.columns:
            table[c] = 0
    extra = [c for c in table.columns if c not in CLASSES]
    return table[list(CLASSES) + extra].reset_index()


def precondition_detail(rows: Iterable[Mapping], by: Sequence[str] = ("model",)):
    """Counts of ``precondition`` verdicts by (primitive, reason) per group, for the report."""
    df = pd.DataFrame([r for r in rows if r.get("failure_class") == "precondition"])
    if df.empty:
        return pd.DataFrame(columns=list(by) + ["failure_primitive", "failure_reason", "count"])
    return (df.groupby(list(by) + ["failure_primitive", "failure_reason"], dropna=False).size()
            .rename("count").reset_index().sort_values("count", ascending=False))
