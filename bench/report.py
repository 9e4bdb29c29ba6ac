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
from .thesis.corpus import MODEL_NAMES, _model_order
from .thesis.table10 import THESIS_TABLE10

PLOTS = ("success_by_task.png", "failures.png", "robustness.png", "pass_at_k.png")


def _label(model: str, cond: str) -> str:
    return f"{MODEL_NAMES.get(model, model)} / {cond}"


def _groups(df) -> list[tuple[str, str]]:
    pairs = {(m, c) for m, c in zip(df["model"], df["condition"])}
    return sorted(pairs, key=lambda p: (_model_order(p[0]), p[1]))


# ------------------------------------------------------------------------------------------------ plots
def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_success_by_task(summary, path: Path) -> None:
    plt = _plt()
    groups = _groups(summary)
    tasks = list(dict.fromkeys(summary["task"]))
    grid = np.full((len(tasks), len(groups)), np.nan)
    for _, r in summary.iterrows():
        grid[tasks.index(r["task"]), groups.index((r["model"], r["condition"]))] = r["success_rate"]
    fig, ax = plt.subplots(figsize=(1.2 + 0.9 * max(len(groups), 1), 1.0 + 0.35 * max(len(tasks), 1)))
    im = ax.imshow(grid, vmin=0, vmax=1, cmap="viridis", aspect="auto")
    ax.set_xticks(range(len(groups)), [_label(*g) for g in groups], rotation=45, ha="right", fontsize=7)
    ax.set_yticks(range(len(tasks)), tasks, fontsize=7)
    for i in range(len(tasks)):
        for j in range(len(groups)):
            if not np.isnan(grid[i, j]):
                ax.text(j, i, f"{grid[i, j]:.2f}", ha="center", va="center", fontsize=6,
                        color="white" if grid[i, j] < 0.5 else "black")
    fig.colorbar(im, ax=ax, label="success on canonical instance (fraction of samples)")
    ax.set_title("Success by task")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_failures(episodes, path: Path) -> None:
    plt = _plt()
    canon = episodes[episodes["instance"] == 0]
    groups = _groups(canon) if len(canon) else []
    fig, ax = plt.subplots(figsize=(1.5 + 0.9 * max(len(groups), 1), 4.0))
    bottom = np.zeros(len(groups))
    cmap = plt.get_cmap("tab20")
    for ci, cls in enumerate(taxonomy.CLASSES):
        vals = np.array([int(((canon["model"] == m) & (canon["condition"] == c) & (canon["failure_class"] == cls)).sum())
                         for m, c in groups], dtype=float)
        if vals.sum() == 0:
            continue
        ax.bar(range(len(groups)), vals, bottom=bottom, label=cls, color=cmap(ci % 20))
        bottom += vals
    ax.set_xticks(range(len(groups)), [_label(*g) for g in groups], rotation=45, ha="right", fontsize=7)
    ax.set_ylabel("samples (canonical instance)")
    ax.set_title("Failure taxonomy")
    if groups:
        ax.legend(fontsize=6, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_robustness(episodes, path: Path) -> None:
    plt = _plt()
    groups = _groups(episodes) if len(episodes) else []
    data = []
    for m, c in groups:
        g = episodes[(episodes["model"] == m) & (episodes["condition"] == c)]
        data.append(g.groupby("sample_key")["success"].mean().to_numpy(dtype=float))
    fig, ax = plt.subplots(figsize=(1.5 + 0.9 * max(len(groups), 1), 4.0))
    if data:
        ax.boxplot(data, showmeans=True)
        for j, d in enumerate(data, 1):
            ax.scatter(np.full(d.shape, j) + np.random.default_rng(j).uniform(-0.15, 0.15, d.shape), d, s=6,
                       alpha=0.5)
        ax.set_xticks(range(1, len(groups) + 1), [_label(*g) for g in groups], rotation=45, ha="right", fontsize=7)
    ax.axhline(metrics.ROBUST_THRESHOLD, ls="--", lw=0.8, color="grey")
    ax.set_ylim(-0.05, 1.05)
    ax.set_ylabel("per-sample success rate over instances")
    ax.set_title("Robustness")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def pass_at_k_curves(summary) -> dict[tuple[str, str], list[tuple[int, float, int]]]:
    """(model, prompt) -> [(k, mean unbiased pass@k over tasks with n >= k, tasks)] for k = 1..max n."""
    out = {}
    for m, c in _groups(summary):
        g = summary[(summary["model"] == m) & (summary["condition"] == c)]
        kmax = int(g["n_samples"].max()) if len(g) else 0
        curve = []
        for k in range(1, kmax + 1):
            vals = [metrics.pass_at_k(int(r["n_samples"]), int(round(r["success_rate"] * r["n_samples"])), k)
                    for _, r in g.iterrows() if r["n_samples"] >= k]
            if vals:
                curve.append((k, float(np.mean(vals)), len(vals)))
        out[(m, c)] = curve
    return out


def plot_pass_at_k(summary, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    for (m, c), curve in pass_at_k_curves(summary).items():
        if curve:
            ax.plot([k for k, _, _ in curve], [v for _, v, _ in curve], marker="o", label=_label(m, c))
    ax.set_xlabel("k")
    ax.set_ylabel("unbiased pass@k (mean over tasks with n >= k)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_title("pass@k")
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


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


def _table10_display(table10):
    import pandas as pd
    rows = []
    for _, r in table10.iterrows():
        n = r["tasks"]
        rows.append({"model": MODEL_NAMES.get(r["model"], r["model"]), "prompt": r["condition"],
                     "BT valid": f"{r['bt_valid']}/{n}", "SR": f"{r['sr']}/{n}", "PASS@k": f"{r['pass_at_k']}/{n}",
                     "pass@k unbiased ± se": "-" if _isnan(r["pass_at_k_unbiased"]) else
                     f"{r['pass_at_k_unbiased']:.2f} ± {r['pass_at_k_se']:.2f} ({r['tasks_with_k_samples']} tasks)",
                     "robustness": _fmt(r["robustness_mean"]), "robust ≥95%": _fmt(r["robust_fraction"])})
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
    view["model"] = view["model"].map(lambda m: MODEL_NAMES.get(m, m))
    cols = [c for c in ("model", "condition", "tasks", "thesis_bt_valid", "sim_bt_valid", "thesis_sr", "sim_sr",
                        "thesis_pass", "sim_pass", "recorded_tasks", "recorded_sr", "sim_sr_on_recorded",
                        "recorded_pass", "sim_pass_on_recorded", "thesis_sr_on_withheld", "sim_sr_on_withheld",
                        "thesis_pass_on_withheld", "sim_pass_on_withheld") if c in view.columns]
    lines.append(md_table(view, cols))
    lines.append("\n### Differences and their causes\n")
    any_diff = False
    for _, r in cmp.iterrows():
        name = f"{MODEL_NAMES.get(r['model'], r['model'])} {r['condition']}"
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
    if not any_diff:
        lines.append("- none: every count equals Table 10.")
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
          f"- samples: {meta.get('new_samples', '?')} new, {meta.get('resumed_samples', '?')} resumed"
          + (f"; {len(meta['problems'])} corpus line(s) with problems" if meta.get("problems") else ""),
          "- time: " + ", ".join(f"{k2} {v:.1f}s" for k2, v in t.items() if isinstance(v, (int, float))) + "\n",
          "## Results per model and prompt (Table-10 view)\n",
          "BT valid / SR / PASS@k count tasks (attempt 1 parses as BT.CPP / attempt 1 succeeds on the canonical "
          "instance / one of the first k does). Unbiased pass@k (Chen et al. 2021) is averaged over tasks with at "
          "least k samples, ± its standard error (exact bootstrap over samples, independent tasks). Robustness = "
          "mean per-sample success rate over the randomized instances; robust = samples with ≥ 95 %.\n",
          md_table(_table10_display(table10))]
    if cmp is not None:
        md.append(comparison_text(cmp, dis, short))
    md += ["## Per task\n",
           md_table(summary, [c for c in ("task", "model", "condition", "n_samples", "bt_valid", "sr", "pass_at_k",
                                          "success_rate", "pass_at_k_unbiased", "pass_at_k_se", "robustness_mean",
                                          "robustness_ci_low", "robustness_ci_high", "robust_fraction",
                                          "first_failure") if c in summary.columns]),
           "## Failure taxonomy (canonical instance, every sample)\n", md_table(fail)]
    if prec is not None and len(prec):
        md += ["\n### Precondition failures by primitive and reason\n", md_table(prec)]
    if meta.get("problems"):
        md += ["\n## Corpus lines with problems\n"] + [f"- {getattr(p, 'source', '')}:{getattr(p, 'line', '')}: "
                                                     f"{getattr(p, 'reason', p)}" for p in meta["problems"]]
    md += ["\n## Plots\n"] + [f"![{p}]({p})" for p in paths]
    text = "\n".join(md) + "\n"
    (out / "report.md").write_text(text, encoding="utf-8")
    (out / "report.html").write_text(_html(text), encoding="utf-8")
    paths["report.md"], paths["report.html"] = out / "report.md", out / "report.html"
    return paths


def _html(markdown: str) -> str:
    """A small markdown subset (headings, lists, pipe tables, images, bold/code) to standalone HTML."""
    import re
    body, table = [], []

    def inline(s: str) -> str:
        s = html.escape(s)
        s = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", r'<img alt="\1" src="\2" style="max-width:100%">', s)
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
            body.append(f"<table><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table>")
            table.clear()

    for line in markdown.splitlines():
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
    style = ("body{font-family:sans-serif;max-width:1200px;margin:auto;padding:1em}table{border-collapse:collapse;"
             "font-size:12px;margin:0.5em 0}td,th{border:1px solid #ccc;padding:2px 6px}th{background:#eee}")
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
