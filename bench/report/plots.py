"""The report's plots: PNG for the HTML, SVG and PDF beside them (matplotlib is imported only when a plot is
drawn, so the sweep's light commands do not load it)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import metrics, taxonomy
from .groups import group_label, model_groups


PLOTS = ("success_by_task.png", "failures.png", "robustness.png", "pass_at_k.png")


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
    labels = [group_label(*g) + (f"\n(n={counts[i]})" if counts is not None else "") for i, g in enumerate(groups)]
    ax.set_xticks(range(len(groups)), labels, rotation=40 if len(groups) > 2 else 0,
                  ha="right" if len(groups) > 2 else "center", fontsize=7)


def plot_success_by_task(summary, path: Path) -> None:
    """Heatmap task x (model, prompt): success rate of the samples on the canonical instance, with n per
    cell. Tasks sorted by name; past 40 tasks the cells lose their numbers, past 80 the axis its labels
    (every task stays a row), so 1 and 1,000 tasks both fit."""
    plt = _plt()
    groups = model_groups(summary)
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
    groups = model_groups(canon) if len(canon) else []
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
    groups = model_groups(episodes) if len(episodes) else []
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
    for m, c in model_groups(summary):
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
    for (m, c), cv in curves.items():
        if cv.ks:
            line, = ax.plot(cv.ks, cv.mean, marker="o", label=f"{group_label(m, c)} ({cv.tasks} tasks)")
            ax.fill_between(cv.ks, cv.ci_low, cv.ci_high, color=line.get_color(), alpha=0.12)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("k (samples drawn)")
    ax.set_ylabel("unbiased pass@k, mean over tasks")
    ax.set_ylim(-0.05, 1.05)
    k = int(summary["k"].max()) if "k" in summary and len(summary) else 0
    ax.set_title(f"pass@k over a fixed task set per curve: tasks with ≥ {k} samples "
                 f"(shaded: 95 % CI)", fontsize=9)
    missing = [group_label(m, c) for (m, c), cv in curves.items() if not cv.ks]
    if missing:
        ax.text(1.02, 0.0, f"no task with ≥ {k} samples (no curve):\n" + "\n".join(missing), fontsize=6,
                transform=ax.transAxes, va="bottom")
    if any(cv.ks for cv in curves.values()):
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    _save(fig, path)
