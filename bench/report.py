"""The human report of a sweep: ``report.md`` + ``report.html`` with PNG plots beside them.

Sections: the run (source, profile, instances, timings); the Table-10 view (BT Valid / SR / PASS@k per model
x prompt, next to unbiased pass@k and robustness); for the thesis corpus, the comparison with the thesis'
Table 10 (the thesis' numbers, our simulator's, and the recorded OmniGibson verdicts of the 8 released
tasks) with every difference and its cause; per-task results; the failure taxonomy; plots:

* ``success_by_task.png``: canonical-instance success rate per task x (model, prompt);
* ``failures.png``: failure classes (canonical instance, all samples) per (model, prompt);
* ``robustness.png``: distribution of per-sample success rates over instances per (model, prompt);
* ``pass_at_k.png``: mean unbiased pass@k over tasks against k.

``python -m bench.report DIR`` re-renders from ``DIR/summary.csv``, ``DIR/episodes.parquet`` and
``DIR/config.json``.
"""
from __future__ import annotations

import argparse
import html
import json
import math
from pathlib import Path
from typing import Mapping

import numpy as np

from . import metrics, taxonomy
from . import explain, trees
from .thesis.corpus import _model_order, display_name
from .thesis.table10 import THESIS_TABLE10

PLOTS = ("success_by_task.png", "failures.png", "robustness.png", "pass_at_k.png")

#: The Table-10 comparison as three tables that fit a page (issue #16), column -> header.
COMPARISON_TABLES = (
    ("All tasks: the thesis' Table 10 and the simulator", {
        "model": "model", "condition": "prompt", "tasks": "tasks", "thesis_bt_valid": "BT valid thesis",
        "sim_bt_valid": "BT valid sim", "thesis_sr": "SR thesis", "sim_sr": "SR sim", "thesis_pass": "PASS@3 thesis",
        "sim_pass": "PASS@3 sim"}),
    ("Released tasks: OmniGibson's recorded verdicts and the simulator", {
        "model": "model", "condition": "prompt", "recorded_tasks": "tasks", "recorded_sr": "SR recorded",
        "sim_sr_on_recorded": "SR sim", "recorded_pass": "PASS@3 recorded", "sim_pass_on_recorded": "PASS@3 sim"}),
    ("Withheld tasks: the thesis (Table 10 minus recorded) and the simulator", {
        "model": "model", "condition": "prompt", "withheld_tasks": "tasks", "thesis_sr_on_withheld": "SR thesis",
        "sim_sr_on_withheld": "SR sim", "thesis_pass_on_withheld": "PASS@3 thesis",
        "sim_pass_on_withheld": "PASS@3 sim"}),
)


def _label(model: str, cond: str) -> str:
    return f"{display_name(model)} / {cond}"


def _groups(df) -> list[tuple[str, str]]:
    pairs = {(m, c) for m, c in zip(df["model"], df["condition"])}
    return sorted(pairs, key=lambda p: (_model_order(p[0]), p[1]))


# ------------------------------------------------------------------------------------------------ plots
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> None:
    """PNG (for the HTML) plus SVG and PDF (for papers) of one figure."""
    path = Path(path)
    fig.savefig(path, dpi=110)
    for ext in (".svg", ".pdf"):
        fig.savefig(path.with_suffix(ext))
    _plt().close(fig)


def _xlabels(ax, groups, counts=None):
    labels = [_label(*g) + (f"\n(n={counts[i]})" if counts is not None else "") for i, g in enumerate(groups)]
    ax.set_xticks(range(len(groups)), labels, rotation=40 if len(groups) > 2 else 0,
                  ha="right" if len(groups) > 2 else "center", fontsize=7)


def plot_success_by_task(summary, path: Path) -> None:
    """Heatmap task x (model, prompt): success rate of the samples on the canonical instance, with n per
    cell. Tasks sorted by name; past 40 tasks the cells lose their numbers, past 80 the axis its labels
    (every task stays a row), so 1 and 1,000 tasks both fit."""
    plt = _plt()
    groups = _groups(summary)
    tasks = sorted(dict.fromkeys(summary["task"]))
    grid = np.full((len(tasks), len(groups)), np.nan)
    ns = np.zeros((len(tasks), len(groups)), int)
    for _, r in summary.iterrows():
        i, j = tasks.index(r["task"]), groups.index((r["model"], r["condition"]))
        grid[i, j], ns[i, j] = r["success_rate"], int(r["n_samples"])
    nt = max(len(tasks), 1)
    height = min(2.4 + 0.32 * nt, 40.0) if nt <= 80 else min(6 + 0.05 * nt, 40.0)
    fig, ax = plt.subplots(figsize=(max(6.0, 3.5 + 0.9 * len(groups)), height), layout="constrained")
    im = ax.imshow(grid, vmin=0, vmax=1, cmap="viridis", aspect="auto", interpolation="nearest")
    _xlabels(ax, groups)
    if nt <= 80:
        ax.set_yticks(range(len(tasks)), tasks, fontsize=7)
    else:
        step = int(math.ceil(nt / 60))
        ax.set_yticks(range(0, nt, step), [tasks[i] for i in range(0, nt, step)], fontsize=5)
    if nt <= 40:
        for i in range(len(tasks)):
            for j in range(len(groups)):
                if not np.isnan(grid[i, j]):
                    ax.text(j, i, f"{grid[i, j]:.2f}\nn={ns[i, j]}", ha="center", va="center", fontsize=6,
                            color="white" if grid[i, j] < 0.5 else "black")
    ax.set_xlabel("model / prompt")
    ax.set_ylabel(f"task ({nt})")
    cb = fig.colorbar(im, ax=ax, shrink=0.8 if nt > 3 else 1.0)
    cb.set_label("success rate\n(canonical instance)", fontsize=7)
    ax.set_title("Success by task", fontsize=10)
    _save(fig, path)


def plot_failures(episodes, path: Path) -> None:
    """Failure classes as the FRACTION of each (model, prompt)'s samples (canonical instance), n on the
    axis, so models with different sample counts compare."""
    plt = _plt()
    canon = episodes[episodes["instance"] == 0]
    groups = _groups(canon) if len(canon) else []
    n = [int(((canon["model"] == m) & (canon["condition"] == c)).sum()) for m, c in groups]
    fig, ax = plt.subplots(figsize=(max(6.0, 3.5 + 0.9 * len(groups)), 4.6), layout="constrained")
    bottom = np.zeros(len(groups))
    cmap = plt.get_cmap("tab20")
    for ci, cls in enumerate(taxonomy.CLASSES):
        vals = np.array([int(((canon["model"] == m) & (canon["condition"] == c) & (canon["failure_class"] == cls)).sum())
                         for m, c in groups], dtype=float) / np.maximum(n, 1)
        if vals.sum() == 0:
            continue
        ax.bar(range(len(groups)), vals, bottom=bottom, label=cls, color=cmap(ci % 20))
        bottom += vals
    _xlabels(ax, groups, n)
    ax.set_ylim(0, 1.0)
    ax.set_xlabel("model / prompt (n = samples)")
    ax.set_ylabel("fraction of samples (canonical instance)")
    ax.set_title("Verdict classes", fontsize=10)
    if groups:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0), title="class", title_fontsize=7)
    _save(fig, path)


def plot_robustness(episodes, path: Path, n_boot: int = 1000) -> None:
    """Per (model, prompt): the distribution of per-sample success rates over instances (box: quartiles,
    dots: samples), the mean with its 95 % two-stage bootstrap interval, and the 95 % robust threshold."""
    plt = _plt()
    groups = _groups(episodes) if len(episodes) else []
    data, cis, n_inst = [], [], int(episodes["instance"].nunique()) if len(episodes) else 0
    for m, c in groups:
        g = episodes[(episodes["model"] == m) & (episodes["condition"] == c)]
        d = g.groupby("sample_key")["success"].mean().to_numpy(dtype=float)
        data.append(d)
        cis.append(metrics.bootstrap_ci(d, n_inst, n_boot=n_boot, seed=0))
    fig, ax = plt.subplots(figsize=(max(6.0, 3.5 + 0.9 * len(groups)), 4.6), layout="constrained")
    handles = []
    if data:
        ax.boxplot(data, positions=range(len(groups)), widths=0.5, showfliers=False,
                   medianprops={"color": "tab:orange"})
        for j, d in enumerate(data):
            ax.scatter(np.full(d.shape, j) + np.random.default_rng(j).uniform(-0.15, 0.15, d.shape), d, s=6,
                       alpha=0.4, color="tab:blue")
        means = [float(np.mean(d)) if len(d) else math.nan for d in data]
        err = np.array([[m - lo, hi - m] for m, (lo, hi) in zip(means, cis)]).T
        h = ax.errorbar(range(len(groups)), means, yerr=np.nan_to_num(err), fmt="D", color="black", ms=5,
                        capsize=4, label="mean, 95 % CI (bootstrap)")
        handles.append(h)
        _xlabels(ax, groups, [len(d) for d in data])
    from matplotlib.lines import Line2D
    handles += [Line2D([], [], color="tab:orange", label="median (box: quartiles)"),
                Line2D([], [], ls="", marker="o", color="tab:blue", alpha=0.5, ms=4, label="one sample"),
                ax.axhline(metrics.ROBUST_THRESHOLD, ls="--", lw=0.8, color="grey", label="robust (≥ 0.95)")]
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel(f"model / prompt (n = samples, {n_inst} instances each)")
    ax.set_ylabel("per-sample success rate over instances")
    ax.set_title("Robustness over randomized instances", fontsize=10)
    ax.legend(handles=handles, fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    _save(fig, path)


def pass_at_k_curves(summary, k_max: int | None = None) -> dict[tuple[str, str], metrics.PassCurve]:
    """(model, prompt) -> its pass@k curve for k = 1..k_max over ONE fixed task set: the tasks with at
    least k_max samples (default: the sweep's k, the ``k`` column), the same set for every k
    (bench.metrics.pass_curve_fixed_set)."""
    out = {}
    for m, c in _groups(summary):
        g = summary[(summary["model"] == m) & (summary["condition"] == c)]
        km = int(k_max or (g["k"].max() if "k" in g and len(g) else g["n_samples"].max()))
        counts = [(int(r["n_samples"]), int(round(r["success_rate"] * r["n_samples"]))) for _, r in g.iterrows()]
        out[(m, c)] = metrics.pass_curve_fixed_set(counts, km)
    return out


def plot_pass_at_k(summary, path: Path) -> None:
    plt = _plt()
    from matplotlib.ticker import MaxNLocator
    fig, ax = plt.subplots(figsize=(7.5, 4.4), layout="constrained")
    curves = pass_at_k_curves(summary)
    sets = sorted({(cv.tasks, cv.excluded) for cv in curves.values()})
    for (m, c), cv in curves.items():
        if cv.ks:
            line, = ax.plot(cv.ks, cv.mean, marker="o", label=f"{_label(m, c)} ({cv.tasks} tasks)")
            ax.fill_between(cv.ks, cv.ci_low, cv.ci_high, color=line.get_color(), alpha=0.12)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("k (samples drawn)")
    ax.set_ylabel("unbiased pass@k, mean over tasks")
    ax.set_ylim(-0.05, 1.05)
    k = int(summary["k"].max()) if "k" in summary and len(summary) else 0
    ax.set_title(f"pass@k over a fixed task set per curve: tasks with ≥ {k} samples "
                 f"(shaded: 95 % CI)", fontsize=9)
    missing = [_label(m, c) for (m, c), cv in curves.items() if not cv.ks]
    if missing:
        ax.text(1.02, 0.0, f"no task with ≥ {k} samples (no curve):\n" + "\n".join(missing), fontsize=6,
                transform=ax.transAxes, va="bottom")
    if any(cv.ks for cv in curves.values()):
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    _save(fig, path)


# ------------------------------------------------------------------------------------------------ thesis comparison
def _first_k_success(g, k: int, column: str) -> tuple[bool, bool, int]:
    """(SR, PASS@k, attempts) of one task x model x prompt from the canonical rows' ``column``."""
    g = g[g["instance"] == 0].sort_values("index")
    vals = [bool(v) for v in g[column].tolist()[:k]]
    return metrics.sr(vals), metrics.pass_at_k_early_stop(vals, k), len(vals)


def _first_valid(g, column: str) -> bool:
    """BT Valid of one task x model x prompt: ``column`` of its first attempt (canonical row)."""
    g = g[g["instance"] == 0].sort_values("index")
    if column not in g or not len(g):
        return False
    v = g[column].iloc[0]
    return bool(v) if v is not None and not (isinstance(v, float) and math.isnan(v)) else False


def thesis_comparison(episodes, k: int = 3):
    """Per (model, prompt): the thesis' Table 10, our simulator over all tasks, the recorded verdicts of the
    released tasks, our simulator on those same tasks, and the thesis minus recorded (= the thesis on the
    withheld tasks, since SR@1 over the 15 reproduces Table 10; README) against our simulator there."""
    import pandas as pd
    rows = []
    if episodes is None or len(episodes) == 0 or "recorded_available" not in episodes:
        return pd.DataFrame(rows)
    canon = episodes[episodes["instance"] == 0]
    for m, c in _groups(canon):
        g = canon[(canon["model"] == m) & (canon["condition"] == c)]
        tasks = list(dict.fromkeys(g["task"]))
        rec_tasks = [t for t in tasks if g[g["task"] == t]["recorded_available"].all()]
        other = [t for t in tasks if t not in rec_tasks]
        sim = {t: _first_k_success(g[g["task"] == t], k, "success") for t in tasks}
        rec = {t: _first_k_success(g[g["task"] == t], k, "recorded_success") for t in rec_tasks}
        th = THESIS_TABLE10.get((m, c))
        row = {"model": m, "condition": c, "tasks": len(tasks),
               "thesis_bt_valid": th[0] if th else None, "thesis_sr": th[1] if th else None,
               "thesis_pass": th[2] if th else None,
               "sim_bt_valid": int(sum(bool(g[(g["task"] == t) & (g["index"] == g[g["task"] == t]["index"].min())]
                                            ["bt_valid"].iloc[0]) for t in tasks)),
               "sim_sr": sum(v[0] for v in sim.values()), "sim_pass": sum(v[1] for v in sim.values()),
               "recorded_tasks": len(rec_tasks),
               "recorded_bt_valid": sum(_first_valid(g[g["task"] == t], "recorded_bt_valid") for t in rec_tasks),
               "sim_bt_valid_on_recorded": sum(_first_valid(g[g["task"] == t], "bt_valid") for t in rec_tasks),
               "recorded_sr": sum(v[0] for v in rec.values()), "recorded_pass": sum(v[1] for v in rec.values()),
               "sim_sr_on_recorded": sum(sim[t][0] for t in rec_tasks),
               "sim_pass_on_recorded": sum(sim[t][1] for t in rec_tasks),
               "withheld_tasks": len(other),
               "sim_sr_on_withheld": sum(sim[t][0] for t in other),
               "sim_pass_on_withheld": sum(sim[t][1] for t in other),
               "groups_short": sum(1 for t in tasks if sim[t][2] < k and not sim[t][1])}
        if th and len(tasks) == 15:
            row["thesis_sr_on_withheld"] = th[1] - row["recorded_sr"]
            row["thesis_pass_on_withheld"] = th[2] - row["recorded_pass"]
        rows.append(row)
    return pd.DataFrame(rows)


def disagreements(episodes):
    """Samples (canonical instance) where our simulator's verdict differs from the recorded OmniGibson one."""
    import pandas as pd
    if episodes is None or len(episodes) == 0 or "recorded_success" not in episodes:
        return pd.DataFrame()
    canon = episodes[(episodes["instance"] == 0) & episodes["recorded_available"].astype(bool)]
    d = canon[canon["success"].astype(bool) != canon["recorded_success"].astype(bool)]
    cols = [c for c in ("task", "model", "condition", "index", "record_id", "recorded_success", "success",
                        "xml_edited", "failure_label", "failure_primitive", "detail", "unmet_terms") if c in d.columns]
    return d[cols].reset_index(drop=True)


def short_groups(episodes, k: int = 3):
    """Groups with fewer than k recorded attempts and no success among them: PASS@k may be understated by
    the records (the thesis stopped early only after a success)."""
    import pandas as pd
    if episodes is None or len(episodes) == 0:
        return pd.DataFrame()
    canon = episodes[episodes["instance"] == 0]
    rows = []
    for (t, m, c), g in canon.groupby(["task", "model", "condition"], sort=False):
        if len(g) < k and not g["success"].astype(bool).any():
            rows.append({"task": t, "model": m, "condition": c, "attempts": len(g),
                         "recorded_any_success": bool(g["recorded_success"].fillna(False).astype(bool).any())
                         if "recorded_success" in g else None})
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------------ rendering
def _fmt(v, nd=2):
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
        lines.append("| " + " | ".join(_fmt(r[c]).replace("|", "\\|").replace("\n", " ") for c in columns) + " |")
    return "\n".join(lines) + "\n"


def _ci(lo, hi, nd=2) -> str:
    return "" if _isnan(lo) or _isnan(hi) else f" [{lo:.{nd}f}, {hi:.{nd}f}]"


def _table10_display(table10):
    """The Table-10 view with 95 % intervals: Wilson over tasks for the counts, mean ± 1.96 se for the
    unbiased pass@k (over the n tasks with ≥ k samples, stated), a bootstrap over tasks for robustness."""
    import pandas as pd
    rows = []
    for _, r in table10.iterrows():
        n = r["tasks"]
        g = lambda c: r[c] if c in r else math.nan
        rows.append({"model": display_name(r["model"]), "prompt": r["condition"],
                     "BT valid": f"{r['bt_valid']}/{n}",
                     "SR [95% CI]": f"{r['sr']}/{n}" + _ci(g("sr_ci_low"), g("sr_ci_high")),
                     "PASS@k [95% CI]": f"{r['pass_at_k']}/{n}" + _ci(g("pass_at_k_ci_low"), g("pass_at_k_ci_high")),
                     "pass@k unbiased [95% CI], tasks": "-" if _isnan(r["pass_at_k_unbiased"]) else
                     f"{r['pass_at_k_unbiased']:.2f}" + _ci(g("pass_at_k_unbiased_ci_low"), g("pass_at_k_unbiased_ci_high"))
                     + f", n={r['tasks_with_k_samples']}",
                     "robustness [95% CI]": _fmt(r["robustness_mean"]) + _ci(g("robustness_ci_low"), g("robustness_ci_high")),
                     "robust ≥95%": _fmt(r["robust_fraction"])})
    return pd.DataFrame(rows)


def _per_task_display(summary):
    """Per task x model x prompt, tasks sorted by name, with n and 95 % intervals."""
    import pandas as pd
    if summary is None or len(summary) == 0:
        return pd.DataFrame()
    rows = []
    s = summary.assign(_o=summary["model"].map(_model_order)).sort_values(["task", "_o", "condition"])
    for _, r in s.iterrows():
        g = lambda c: r[c] if c in r else math.nan
        rows.append({"task": r["task"], "model": display_name(r["model"]), "prompt": r["condition"],
                     "n": int(r["n_samples"]), "BT valid": int(r["bt_valid"]), "SR": int(r["sr"]),
                     "PASS@k": int(r["pass_at_k"]),
                     "success rate [95% CI]": _fmt(r["success_rate"]) + _ci(g("success_rate_ci_low"), g("success_rate_ci_high")),
                     "pass@k ± se": "-" if _isnan(r["pass_at_k_unbiased"]) else
                     f"{r['pass_at_k_unbiased']:.2f} ± {r['pass_at_k_se']:.2f}",
                     "robustness [95% CI]": _fmt(r["robustness_mean"]) + _ci(r["robustness_ci_low"], r["robustness_ci_high"]),
                     "first failure": _fmt(r["first_failure"])})
    return pd.DataFrame(rows)


def _isnan(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def comparison_text(cmp, dis, short) -> str:
    """The Table-10 comparison as markdown: counts, then each difference with its cause."""
    if cmp is None or len(cmp) == 0:
        return ""
    lines = ["## Table 10 of the thesis against this run\n",
             "As in the thesis, attempts are its experiments in recorded order with early stopping: SR = "
             "attempt 1 succeeds on the canonical instance; PASS@3 = one of attempts 1-3 succeeds (the thesis "
             "stopped after the first success, so missing later attempts do not change it; a group with fewer "
             "than 3 attempts and no success lacks records). The simulator replays the XML the thesis executed, "
             "hand edits included (4 episodes; `--text output` re-extracts the model's own text). "
             "`recorded` = OmniGibson's verdicts released with the outputs (8 tasks); `withheld` = the other "
             "tasks, where the thesis' count is Table 10 minus the recorded count (README: SR@1 over the 15 "
             "reproduces Table 10).\n"]
    view = cmp.copy()
    view["model"] = view["model"].map(display_name)
    for title, cols in COMPARISON_TABLES:
        cols = {c: h for c, h in cols.items() if c in view.columns}
        if len(cols) > 3:
            lines.append(f"\n**{title}**\n")
            lines.append(md_table(view[list(cols)].rename(columns=cols)))
    lines.append("\n### Differences and their causes\n")
    any_diff = False
    for _, r in cmp.iterrows():
        name = f"{display_name(r['model'])} {r['condition']}"
        for metric, th, sim in (("BT valid", r.get("thesis_bt_valid"), r["sim_bt_valid"]),
                                ("SR", r.get("thesis_sr"), r["sim_sr"]), ("PASS@3", r.get("thesis_pass"), r["sim_pass"])):
            if th is None or _isnan(th) or r["tasks"] != 15 or int(th) == int(sim):
                continue
            any_diff = True
            causes = []
            if metric != "BT valid":
                key = "sr" if metric == "SR" else "pass"
                d_rec = int(r[f"sim_{key}_on_recorded"]) - int(r[f"recorded_{key}"])
                if d_rec:
                    causes.append(f"{d_rec:+d} on the recorded tasks: the simulator's verdict differs from "
                                  f"OmniGibson's (samples listed below)")
                if f"thesis_{key}_on_withheld" in r and not _isnan(r[f"thesis_{key}_on_withheld"]):
                    d_w = int(r[f"sim_{key}_on_withheld"]) - int(r[f"thesis_{key}_on_withheld"])
                    if d_w:
                        causes.append(f"{d_w:+d} on the withheld tasks: the simulator's verdict (no recorded "
                                      f"verdict to check it against)")
                if d_rec == 0 and int(r[f"recorded_{key}"]) + int(r.get(f"thesis_{key}_on_withheld", 0) or 0) != int(th):
                    causes.append("the records")
            if metric == "BT valid" and "recorded_bt_valid" in r:
                d_rec = int(r["sim_bt_valid_on_recorded"]) - int(r["recorded_bt_valid"])
                if d_rec:
                    causes.append(f"{d_rec:+d} on the recorded tasks: bt_compile's BT.CPP validity of attempt 1 "
                                  f"differs from the thesis' (the recorded run parsed the tree, ticks > 0)")
                d_w = (int(sim) - int(r["sim_bt_valid_on_recorded"])) - (int(th) - int(r["recorded_bt_valid"]))
                if d_w:
                    causes.append(f"{d_w:+d} on the withheld tasks: bt_compile's validity check against the "
                                  f"thesis' parse (no recorded verdict to check it against)")
            if metric == "PASS@3" and r.get("groups_short"):
                causes.append(f"{int(r['groups_short'])} task(s) with fewer than 3 recorded attempts and no "
                              f"success among them (records)")
            lines.append(f"- **{name} {metric}**: thesis {int(th)}/15, simulator {int(sim)}/15 — "
                         + ("; ".join(causes) if causes else "cause not attributed") + ".")
    if not any_diff and (cmp["tasks"] == 15).all():
        lines.append("- none: every count equals Table 10.")
    elif not any_diff:
        lines.append(f"- not compared: this run has {', '.join(map(str, sorted(set(cmp['tasks']))))} task(s), "
                     f"Table 10 counts 15.")
    lines.append("\n### Samples where the simulator disagrees with the recorded OmniGibson verdict\n")
    if "xml_edited" in dis and len(dis):
        n_ed = int(dis["xml_edited"].fillna(False).astype(bool).sum())
        lines.append(f"{len(dis)} sample(s); {n_ed} of them replay XML that was edited by hand after the model "
                     f"wrote it (`xml_edited`: the executed XML differs from the thesis' extraction of the output; "
                     f"the records, not the model).\n")
    lines.append(md_table(dis))
    if short is not None and len(short):
        lines.append("\n### Groups with fewer than 3 recorded attempts and no success (simulator)\n")
        lines.append(md_table(short))
    return "\n".join(lines) + "\n"


def render(out_dir, *, summary, episodes, table10, config: Mapping | None = None, meta: Mapping | None = None
           ) -> dict[str, Path]:
    """Write report.md, report.html and the plots into ``out_dir``; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    config, meta = dict(config or {}), dict(meta or {})
    k = int(config.get("k", 3))
    paths: dict[str, Path] = {}
    if len(summary):
        plot_success_by_task(summary, out / "success_by_task.png")
        plot_pass_at_k(summary, out / "pass_at_k.png")
    if len(episodes):
        plot_failures(episodes, out / "failures.png")
        plot_robustness(episodes, out / "robustness.png")
    for p in PLOTS:
        if (out / p).exists():
            paths[p] = out / p

    is_thesis = str(config.get("model", "")).startswith("replay") and not config.get("corpus")
    cmp = thesis_comparison(episodes, k) if is_thesis and config.get("verdicts", "sim") == "sim" else None
    dis = disagreements(episodes) if cmp is not None else None
    short = short_groups(episodes, k) if cmp is not None else None
    fail = taxonomy.counts(episodes[episodes["instance"] == 0].to_dict("records"), by=("model", "condition")) \
        if len(episodes) else None
    if fail is not None and len(fail):
        fail = fail.loc[:, (fail != 0).any(axis=0)]
    prec = taxonomy.precondition_detail(episodes[episodes["instance"] == 0].to_dict("records"),
                                        by=("model", "condition")) if len(episodes) else None

    t = meta.get("timings", {})
    md = [f"# btbatch sweep report\n",
          f"- source: `{meta.get('source', config.get('model'))}`, tasks: `{config.get('tasks')}`, k = {k}, "
          f"prompts: {', '.join(config.get('prompt') or []) or 'source default'}",
          f"- verdicts: `{config.get('verdicts', 'sim')}`, profile: `{config.get('profile')}`, instances per sample: "
          f"{meta.get('instances', config.get('instances'))}, noise: {config.get('noise')}, seed: {config.get('seed')}, "
          f"max ticks: {config.get('max_ticks')}",
          (f"- samples: {meta.get('new_samples', '?')} new, {meta.get('resumed_samples', '?')} resumed"
           if "new_samples" in meta else f"- samples: {episodes['sample_key'].nunique() if len(episodes) else 0}")
          + (f" ({int(t['reused_samples'])} with stored verdicts, not simulated again)" if t.get("reused_samples") else "")
          + (f"; {len(meta['problems'])} corpus line(s) with problems" if meta.get("problems") else ""),
          "- time: " + ", ".join(f"{k2} {v:.1f}s" for k2, v in t.items() if isinstance(v, (int, float))
                                 and k2.endswith("_s")) + "\n",
          "## Results per model and prompt (Table-10 view)\n",
          "BT valid / SR / PASS@k count tasks (attempt 1 parses as BT.CPP / attempt 1 succeeds on the canonical "
          "instance / one of the first k does), with 95 % Wilson intervals of the proportion of tasks. Unbiased "
          "pass@k (Chen et al. 2021) is averaged over the n tasks with at least k samples, with a 95 % interval "
          "(mean ± 1.96 se, se from the exact bootstrap over samples, tasks independent). Robustness = mean "
          "per-sample success rate over the randomized instances, 95 % bootstrap interval over tasks; robust = "
          "samples with ≥ 95 %. docs/reports.md describes every statistic.\n",
          md_table(_table10_display(table10))]
    if cmp is not None:
        md.append(comparison_text(cmp, dis, short))
    md += ["## Per task\n",
           "Tasks sorted by name; n = samples; success rate over the n samples on the canonical instance with its "
           "Wilson 95 % interval; robustness with its two-stage bootstrap 95 % interval.\n",
           md_table(_per_task_display(summary)),
           "## Failure taxonomy (canonical instance, every sample)\n",
           md_table(fail.assign(model=fail["model"].map(display_name)) if fail is not None and len(fail) else fail)]
    if prec is not None and len(prec):
        md += ["\n### Precondition failures by primitive and reason\n",
               md_table(prec.assign(model=prec["model"].map(display_name)))]
    causes = explain.group_causes(episodes) if len(episodes) else None
    if causes is not None and len(causes):
        n_fail = int((~episodes["success"].astype(bool)).sum())
        view = causes.head(MAX_CAUSES).copy()
        view["models"] = view["models"].map(lambda t: ", ".join(display_name(m) for m in t.split(", ")))
        view["share"] = view["share"].map(lambda v: f"{100 * v:.1f} %")
        md += ["\n## Failures by cause across instances\n",
               f"{n_fail} failing episodes (sample × instance) of {len(episodes)}, grouped by cause (the failing "
               f"primitive, its reason and node for a failed action; the first unmet goal term for a tree that "
               f"ended without the goal; the compiler's diagnostic for a tree that never ran)"
               + (f"; the {MAX_CAUSES} most frequent of {len(causes)} causes" if len(causes) > MAX_CAUSES else "")
               + ". `samples` = distinct samples hit, `instances` = distinct instance indices.\n",
               md_table(view.rename(columns={"failure_class": "class", "failure_cause": "cause"}))]
    snippets: list[str] = []
    md += failing_samples_section(out, episodes, snippets)
    if meta.get("problems"):
        md += ["\n## Corpus lines with problems\n"] + [f"- {getattr(p, 'source', '')}:{getattr(p, 'line', '')}: "
                                                     f"{getattr(p, 'reason', p)}" for p in meta["problems"]]
    md += ["\n## Plots\n"] + [f"![{p}]({p})" for p in paths]
    text = "\n".join(md) + "\n"
    (out / "report.md").write_text(text, encoding="utf-8")
    (out / "report.html").write_text(_html(text, snippets), encoding="utf-8")
    paths["report.md"], paths["report.html"] = out / "report.md", out / "report.html"
    return paths


MAX_CAUSES = 30
MAX_FAILING_SAMPLES = 8


def _read_trees(out: Path) -> dict[str, str]:
    p = Path(out) / "trees.jsonl"
    if not p.exists():
        return {}
    got = {}
    for line in p.read_text(encoding="utf-8").splitlines():
        try:
            d = json.loads(line)
        except json.JSONDecodeError:
            continue
        if d.get("xml"):
            got[d["sample_key"]] = d["xml"]
    return got


def failing_samples_section(out: Path, episodes, snippets: list[str]) -> list[str]:
    """The most-failing samples (most failing instances first, at most :data:`MAX_FAILING_SAMPLES`): each
    with its causes, its tree (``trees/*.svg``: nodes red by how often they failed across instances) and
    its XML with the failing lines marked. HTML parts go to ``snippets`` (``<!--html:N-->`` markers)."""
    xml_of = _read_trees(out)
    if not len(episodes) or "failure_cause" not in episodes.columns or not xml_of:
        return []
    f = episodes[~episodes["success"].astype(bool)]
    if f.empty:
        return []
    n_inst = episodes.groupby("sample_key")["instance"].nunique()
    # trees that ran first (their failing node can be shown), then by failing instances
    ran = f.assign(_ran=~f["failure_class"].isin(taxonomy.FRONT_END)).groupby("sample_key").agg(
        n=("instance", "size"), ran=("_ran", "any"))
    ran = ran.sort_values(["ran", "n"], ascending=[False, False], kind="stable")
    order = [k for k in ran.index if k in xml_of][:MAX_FAILING_SAMPLES]
    (Path(out) / "trees").mkdir(exist_ok=True)
    md = ["\n## Failing samples: trees and XML\n",
          f"{len(order)} failing samples: trees that ran first, then by failing instances. Tree nodes are shaded red by the number of "
          f"instances in which that node was the failing action (darkest = every failing instance); the XML's "
          f"failing lines are highlighted.\n"]
    for key in order:
        g = f[f["sample_key"] == key]
        r0 = g.iloc[0]
        lines = g["failure_line"].dropna().astype(int).value_counts().to_dict() if "failure_line" in g else {}
        nodes = {}
        if "failure_node_id" in g:
            for (ln, nid), cnt in g.dropna(subset=["failure_line", "failure_node_id"]).groupby(
                    ["failure_line", "failure_node_id"]).size().items():
                nodes[(int(ln), str(nid))] = int(cnt)
        hist = explain.histogram(g["failure_cause"].fillna(g["failure_class"]).tolist(),
                                 examples=g["instance"].tolist(), top=3)
        title = f"{r0['task']} / {display_name(r0['model'])} / {r0['condition']} / attempt {r0['index']}"
        md.append(f"### {title}\n")
        md.append(f"- failed on {len(g)} of {int(n_inst.get(key, len(g)))} instances")
        for h in hist:
            md.append(f"- {h['count']}×: `{h['cause']}` (instances {', '.join(map(str, h['instances']))})")
        svg = trees.tree_svg(xml_of[key], nodes, total=len(g), title=title)
        name = "".join(ch if ch.isalnum() else "_" for ch in key)[:120] + ".svg"
        if svg:
            (Path(out) / "trees" / name).write_text(svg, encoding="utf-8")
            md.append(f"\n![tree](trees/{name})\n")
        snippets.append(trees.xml_lines_html(xml_of[key], lines))
        md.append(f"<!--html:{len(snippets) - 1}-->")
        md.append("<!--md-->\n```xml\n" + "\n".join(
            t + ("   <!-- ◀ failed here -->" if i in lines else "") for i, t in enumerate(xml_of[key].splitlines(), 1))
                  + "\n```\n<!--/md-->")
    return md


def _html(markdown: str, snippets: list[str] | None = None) -> str:
    """A small markdown subset (headings, lists, pipe tables, images, bold/code) to standalone HTML; tables
    scroll sideways inside their box rather than run off the page; ``<!--html:N-->`` lines insert
    ``snippets[N]``, ``<!--md-->`` ... ``<!--/md-->`` blocks are for the markdown file only."""
    import re
    body, table = [], []
    snippets = snippets or []
    md_only = False

    def inline(s: str) -> str:
        s = html.escape(s)
        s = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", r'<img alt="\1" src="\2">', s)
        s = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", s)
        s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
        s = re.sub(r"_\(([^)]*)\)_", r"<i>(\1)</i>", s)
        return s

    def flush():
        if table:
            rows = [r for r in table if not re.fullmatch(r"\|(-+\|)+", r)]
            cells = [[c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", r.strip())[1:-1]] for r in rows]
            h = "".join(f"<th>{inline(c)}</th>" for c in cells[0])
            b = "".join("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in row) + "</tr>" for row in cells[1:])
            body.append(f"<div class='tw'><table><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table></div>")
            table.clear()

    for line in markdown.splitlines():
        if line.startswith("<!--md-->"):
            md_only = True
        if md_only:
            md_only = not line.endswith("<!--/md-->")
            continue
        m = re.fullmatch(r"<!--html:(\d+)-->", line.strip())
        if m:
            flush()
            body.append(snippets[int(m.group(1))])
            continue
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{inline(line[level:].strip())}</h{level}>")
        elif line.startswith("- "):
            body.append(f"<ul><li>{inline(line[2:])}</li></ul>")
        elif line.strip():
            body.append(f"<p>{inline(line)}</p>")
    flush()
    style = ("body{font-family:sans-serif;max-width:1320px;margin:auto;padding:1em}table{border-collapse:collapse;"
             "font-size:12px;margin:0.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;vertical-align:top}"
             "th{background:#eee}.tw{max-width:100%;overflow-x:auto}img{max-width:100%;height:auto}")
    return f"<!doctype html><html><head><meta charset='utf-8'><title>btbatch report</title><style>{style}</style>" \
           f"</head><body>{''.join(body)}</body></html>\n"


def load_run(out_dir):
    """(summary, episodes, table10, config) of a finished sweep directory."""
    import pandas as pd
    out = Path(out_dir)
    summary = pd.read_csv(out / "summary.csv")
    ep = out / "episodes.parquet"
    episodes = pd.read_parquet(ep) if ep.exists() else pd.read_csv(out / "episodes.csv")
    table10 = pd.read_csv(out / "table10.csv")
    config = json.loads((out / "config.json").read_text()) if (out / "config.json").exists() else {}
    return summary, episodes, table10, config


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.report", description="re-render a sweep's report")
    ap.add_argument("out_dir")
    args = ap.parse_args(argv)
    summary, episodes, table10, config = load_run(args.out_dir)
    timings = {}
    tp = Path(args.out_dir) / "timings.json"
    if tp.exists():
        timings = json.loads(tp.read_text())
    paths = render(args.out_dir, summary=summary, episodes=episodes, table10=table10, config=config,
                   meta={"timings": timings, "instances": config.get("instances_used"),
                         "source": config.get("source")})
    print("\n".join(str(p) for p in paths.values()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
