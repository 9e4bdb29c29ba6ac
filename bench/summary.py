"""From episode rows to the sweep's tables: :func:`summarize` (per task x model x condition: BT validity, SR,
PASS@k, unbiased pass@k, robustness with intervals), :func:`table10_view` (per model x condition, the
thesis' Table 10 beside ours) and :func:`print_summary` (the terminal table, 80 columns unless ``wide``)."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
from rich.console import Console
from rich.table import Table

from . import metrics, taxonomy
from .thesis.corpus import _model_order, display_name
from .thesis.table10 import THESIS_TABLE10


SUMMARY_KEYS = ("task", "activity", "model", "condition")


# ------------------------------------------------------------------------------------------------ summary
def summarize(episodes, *, k: int, n_boot: int = 2000, seed: int = 0):
    """One row per task x model x condition from the episode rows (module docstring of bench.metrics).

    Columns: n_samples, n_instances, bt_valid (first attempt, 0/1), bt_valid_rate (all samples), sr (first
    attempt on the canonical instance), pass_at_k (any of the first k, the thesis' early-stop PASS@k),
    success_rate (c / n over samples on the canonical instance), pass_at_k_unbiased (Chen et al., n >= k) and
    pass_at_k_se (exact bootstrap over samples), robustness_mean / _ci_low / _ci_high (two-stage bootstrap,
    95 %), robust_fraction (samples with >= 95 % instance success), first_failure (class of attempt 1) and
    fail_<class> counts over samples (canonical instance).
    """
    cols = list(SUMMARY_KEYS) + ["n_samples", "n_instances", "k", "bt_valid", "bt_valid_rate", "sr", "pass_at_k",
                                 "attempts_used", "success_rate", "pass_at_k_unbiased", "pass_at_k_se",
                                 "robustness_mean", "robustness_ci_low", "robustness_ci_high", "robust_fraction",
                                 "first_failure"] + [f"fail_{c}" for c in taxonomy.CLASSES] + [
                                 "model_name", "success_rate_ci_low", "success_rate_ci_high"]
    if episodes is None or len(episodes) == 0:
        return pd.DataFrame(columns=cols)
    out = []
    for (task, activity, model, cond), g in episodes.groupby(list(SUMMARY_KEYS), sort=False):
        g = g.sort_values(["index", "instance"])
        idx = sorted(g["index"].unique())
        canon = g[g["instance"] == 0].set_index("index").reindex(idx)
        success0 = canon["success"].fillna(False).astype(bool).tolist()
        valid = canon["bt_valid"].fillna(False).astype(bool).tolist()
        n, c = len(success0), int(sum(success0))
        mat = g.pivot_table(index="index", columns="instance", values="success", aggfunc="first")
        mat = mat.reindex(idx).fillna(False).astype(bool).to_numpy()
        rob = metrics.robustness(mat, n_boot=n_boot, seed=seed)
        fails = canon["failure_class"].fillna("error").value_counts()
        row = {"task": task, "activity": activity, "model": model, "condition": cond, "n_samples": n,
               "n_instances": mat.shape[1], "k": k,
               "bt_valid": int(metrics.bt_valid(valid)), "bt_valid_rate": float(np.mean(valid)) if valid else math.nan,
               "sr": int(metrics.sr(success0)), "pass_at_k": int(metrics.pass_at_k_early_stop(success0, k)),
               "attempts_used": metrics.attempts_used(success0, k),
               "success_rate": c / n if n else math.nan,
               "pass_at_k_unbiased": metrics.pass_at_k(n, c, k) if n else math.nan,
               "pass_at_k_se": metrics.pass_at_k_se(n, c, k) if n else math.nan,
               "robustness_mean": rob.mean, "robustness_ci_low": rob.ci_low, "robustness_ci_high": rob.ci_high,
               "robust_fraction": rob.robust_fraction,
               "first_failure": canon["failure_class"].iloc[0] if n else None}
        for cls in taxonomy.CLASSES:
            row[f"fail_{cls}"] = int(fails.get(cls, 0))
        row["model_name"] = display_name(model)
        row["success_rate_ci_low"], row["success_rate_ci_high"] = metrics.wilson(c, n)
        out.append(row)
    return pd.DataFrame(out, columns=cols)


def table10_view(summary, *, k: int):
    """Per model x condition over tasks: BT Valid / SR / PASS@k counts (as Table 10, "x/N"), mean unbiased
    pass@k +- se, mean robustness."""
    cols = ["model", "condition", "tasks", "bt_valid", "sr", "pass_at_k", "pass_at_k_unbiased", "pass_at_k_se",
            "tasks_with_k_samples", "robustness_mean", "robust_fraction",
            # 95 % intervals (issue #16): Wilson over tasks for the counts, mean ± 1.96 se for unbiased pass@k,
            # a bootstrap over tasks for robustness
            "model_name", "sr_ci_low", "sr_ci_high", "pass_at_k_ci_low", "pass_at_k_ci_high",
            "pass_at_k_unbiased_ci_low", "pass_at_k_unbiased_ci_high", "robustness_ci_low", "robustness_ci_high"]
    if summary is None or summary.empty:
        return pd.DataFrame(columns=cols)
    rows = []
    for (model, cond), g in summary.groupby(["model", "condition"], sort=False):
        mean, se = metrics.mean_with_se(g["pass_at_k_unbiased"].tolist(), g["pass_at_k_se"].tolist())
        rows.append({"model": model, "condition": cond, "tasks": len(g), "bt_valid": int(g["bt_valid"].sum()),
                     "sr": int(g["sr"].sum()), "pass_at_k": int(g["pass_at_k"].sum()),
                     "pass_at_k_unbiased": mean, "pass_at_k_se": se,
                     "tasks_with_k_samples": int((g["n_samples"] >= k).sum()),
                     "robustness_mean": float(g["robustness_mean"].mean()),
                     "robust_fraction": float(g["robust_fraction"].mean())})
        n_t = len(g)
        rows[-1].update(model_name=display_name(model))
        rows[-1]["sr_ci_low"], rows[-1]["sr_ci_high"] = metrics.wilson(int(g["sr"].sum()), n_t)
        rows[-1]["pass_at_k_ci_low"], rows[-1]["pass_at_k_ci_high"] = metrics.wilson(int(g["pass_at_k"].sum()), n_t)
        (rows[-1]["pass_at_k_unbiased_ci_low"], rows[-1]["pass_at_k_unbiased_ci_high"]) = metrics.normal_ci(mean, se)
        # one task: its own two-stage bootstrap interval (a bootstrap over one task has no spread)
        (rows[-1]["robustness_ci_low"], rows[-1]["robustness_ci_high"]) = (
            metrics.bootstrap_mean_ci(g["robustness_mean"].tolist(), seed=0) if n_t > 1 else
            (float(g["robustness_ci_low"].iloc[0]), float(g["robustness_ci_high"].iloc[0])))
    df = pd.DataFrame(rows, columns=cols)
    return df.sort_values(["model", "condition"], key=lambda s: s.map(_model_order) if s.name == "model" else s
                          ).reset_index(drop=True)


# ------------------------------------------------------------------------------------------------ CLI
def print_summary(result: dict, console=None, *, wide: bool = False) -> None:
    """One screen: Table 10 (x/N per model x condition) next to robustness, timings, paths. By default the
    table fits 80 columns (the thesis' numbers in brackets next to ours); ``wide`` adds the unbiased
    pass@k (with the number of tasks it covers) and the robust fraction as columns of their own."""
    if console is None:
        console = Console()
        if not console.is_terminal:       # piped or captured: 80 columns, or wide enough for every column
            console = Console(width=170 if wide else 80)
    t10 = result["table10"]
    k = int(result["summary"]["k"].iloc[0]) if len(result["summary"]) else 0
    thesis = str(result["source"]) .startswith("replay") and not result.get("corpus")
    table = Table(title=f"btbatch sweep ({result['source']}, {result['instances']} instances/sample)")
    cols = ["model", "prompt", "BT valid", "SR", f"PASS@{k}"]
    cols += ["thesis SR", "thesis PASS@3"] if thesis and wide else []
    cols += [f"pass@{k} (unbiased)", "tasks n≥k"] if wide else []
    cols += ["robustness", "robust ≥95%"] if wide else ["robust"]
    for c in cols:
        table.add_column(c, justify="left" if c in ("model", "prompt") else "right",
                         overflow="fold", no_wrap=c not in ("model",))
    for _, r in t10.iterrows():
        n = r["tasks"]
        th = THESIS_TABLE10.get((r["model"], r["condition"])) if thesis else None
        sr, pk = f"{r['sr']}/{n}", f"{r['pass_at_k']}/{n}"
        if thesis and not wide:
            sr += f" ({th[1]})" if th else " (-)"
            pk += f" ({th[2]})" if th else " (-)"
        row = [display_name(r["model"]), r["condition"], f"{r['bt_valid']}/{n}", sr, pk]
        if thesis and wide:
            row += [f"{th[1]}/15", f"{th[2]}/15"] if th else ["-", "-"]
        if wide:
            row += ["-" if _nan(r["pass_at_k_unbiased"]) else f"{r['pass_at_k_unbiased']:.2f}±{r['pass_at_k_se']:.2f}",
                    f"{r['tasks_with_k_samples']}/{n}"]
        row.append("-" if _nan(r["robustness_mean"]) else f"{r['robustness_mean']:.2f}")
        if wide:
            row.append("-" if _nan(r["robust_fraction"]) else f"{r['robust_fraction']:.2f}")
        table.add_row(*row)
    console.print(table)
    if thesis and not wide:
        console.print("(n): the thesis' Table 10 (15 tasks). --wide: unbiased pass@k, robust fraction")
    t = result["timings"]
    console.print(f"samples: {result['new_samples']} new, {result['resumed_samples']} resumed; "
                  f"time {t.get('total_s', 0):.1f}s (simulate {t.get('simulate_s', 0):.1f}s)  ->  {result['out']}")


def _nan(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))
