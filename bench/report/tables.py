"""Markdown tables: cell formatting, intervals, the Table-10 view and the per-task view."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..thesis.corpus import _model_order, display_name


def fmt(v, nd=2):
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if isinstance(v, (float, np.floating)):
        return f"{v:.{nd}f}"
    if isinstance(v, (list, tuple)):
        return ", ".join(map(str, v))
    return str(v)


def md_table(df, columns=None) -> str:
    if df is None or len(df) == 0:
        return "_(none)_\n"
    columns = list(columns or df.columns)
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(fmt(r[c]).replace("|", "\\|").replace("\n", " ") for c in columns) + " |")
    return "\n".join(lines) + "\n"


def ci_text(lo, hi, nd=2) -> str:
    return "" if isnan(lo) or isnan(hi) else f" [{lo:.{nd}f}, {hi:.{nd}f}]"


def table10_display(table10):
    """The Table-10 view with 95 % intervals: Wilson over tasks for the counts, mean ± 1.96 se for the
    unbiased pass@k (over the n tasks with ≥ k samples, stated), a bootstrap over tasks for robustness."""
    rows = []
    for _, r in table10.iterrows():
        n = r["tasks"]
        g = lambda c: r[c] if c in r else math.nan
        rows.append({"model": display_name(r["model"]), "prompt": r["condition"],
                     "BT valid": f"{r['bt_valid']}/{n}",
                     "SR [95% CI]": f"{r['sr']}/{n}" + ci_text(g("sr_ci_low"), g("sr_ci_high")),
                     "PASS@k [95% CI]": f"{r['pass_at_k']}/{n}" + ci_text(g("pass_at_k_ci_low"), g("pass_at_k_ci_high")),
                     "pass@k unbiased [95% CI], tasks": "-" if isnan(r["pass_at_k_unbiased"]) else
                     f"{r['pass_at_k_unbiased']:.2f}" + ci_text(g("pass_at_k_unbiased_ci_low"), g("pass_at_k_unbiased_ci_high"))
                     + f", n={r['tasks_with_k_samples']}",
                     "robustness [95% CI]": fmt(r["robustness_mean"]) + ci_text(g("robustness_ci_low"), g("robustness_ci_high")),
                     "robust ≥95%": fmt(r["robust_fraction"])})
    return pd.DataFrame(rows)


def per_task_display(summary):
    """Per task x model x prompt, tasks sorted by name, with n and 95 % intervals."""
    if summary is None or len(summary) == 0:
        return pd.DataFrame()
    rows = []
    s = summary.assign(_o=summary["model"].map(_model_order)).sort_values(["task", "_o", "condition"])
    for _, r in s.iterrows():
        g = lambda c: r[c] if c in r else math.nan
        rows.append({"task": r["task"], "model": display_name(r["model"]), "prompt": r["condition"],
                     "n": int(r["n_samples"]), "BT valid": int(r["bt_valid"]), "SR": int(r["sr"]),
                     "PASS@k": int(r["pass_at_k"]),
                     "success rate [95% CI]": fmt(r["success_rate"]) + ci_text(g("success_rate_ci_low"), g("success_rate_ci_high")),
                     "pass@k ± se": "-" if isnan(r["pass_at_k_unbiased"]) else
                     f"{r['pass_at_k_unbiased']:.2f} ± {r['pass_at_k_se']:.2f}",
                     "robustness [95% CI]": fmt(r["robustness_mean"]) + ci_text(r["robustness_ci_low"], r["robustness_ci_high"]),
                     "first failure": fmt(r["first_failure"])})
    return pd.DataFrame(rows)


def isnan(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))
