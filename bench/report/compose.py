"""``render``: a run's report.md and report.html, section by section, with the plots beside them."""
from __future__ import annotations

from pathlib import Path
from typing import Mapping

from .. import explain, taxonomy
from ..thesis.corpus import display_name
from .comparison import comparison_text, disagreements, short_groups, thesis_comparison
from .failing import failing_samples_section
from .page import to_html
from .plots import PLOTS, plot_failures, plot_pass_at_k, plot_robustness, plot_success_by_task
from .tables import md_table, per_task_display, table10_display


MAX_CAUSES = 30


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
    md = ["# btbatch sweep report\n",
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
          md_table(table10_display(table10))]
    if cmp is not None:
        md.append(comparison_text(cmp, dis, short))
    md += ["## Per task\n",
           "Tasks sorted by name; n = samples; success rate over the n samples on the canonical instance with its "
           "Wilson 95 % interval; robustness with its two-stage bootstrap 95 % interval.\n",
           md_table(per_task_display(summary)),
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
    (out / "report.html").write_text(to_html(text, snippets), encoding="utf-8")
    paths["report.md"], paths["report.html"] = out / "report.md", out / "report.html"
    return paths
