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

Modules: :mod:`~bench.report.compose` (``render``: the report's sections), :mod:`~bench.report.plots`,
:mod:`~bench.report.tables` (markdown tables and the Table-10 / per-task views),
:mod:`~bench.report.comparison` (the thesis' Table 10 against the run), :mod:`~bench.report.failing` (the
failing samples' trees and XML), :mod:`~bench.report.page` (markdown to HTML), :mod:`~bench.report.cli`.
"""
from __future__ import annotations

from .cli import load_run, main
from .comparison import disagreements, short_groups, thesis_comparison
from .compose import render
from .plots import (PLOTS, pass_at_k_curves, plot_failures, plot_pass_at_k, plot_robustness,
                    plot_success_by_task)
from .tables import md_table, per_task_display, table10_display

__all__ = ["PLOTS", "disagreements", "load_run", "main", "md_table", "pass_at_k_curves", "per_task_display",
           "plot_failures", "plot_pass_at_k", "plot_robustness", "plot_success_by_task", "render",
           "short_groups", "table10_display", "thesis_comparison"]
