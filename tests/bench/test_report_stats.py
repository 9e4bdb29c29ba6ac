"""Statistics done right (issue #16): Wilson intervals, pass@k over one fixed task set (never falls with
k), and plots that survive 1 and 1,000 tasks with SVG / PDF beside the PNG."""
import math

import numpy as np
import pandas as pd
import pytest

from bench import metrics, report, trees


def test_wilson_matches_known_values():
    lo, hi = metrics.wilson(11, 15)
    assert abs(lo - 0.4805) < 1e-3 and abs(hi - 0.8910) < 1e-3
    assert metrics.wilson(0, 5)[0] == 0.0 and metrics.wilson(5, 5)[1] == 1.0
    assert all(math.isnan(v) for v in metrics.wilson(0, 0))


def test_pass_curve_uses_one_task_set_and_never_falls():
    # the case: tasks with fewer samples drop out as k grows, so the mean over "n >= k" fell
    counts = [(3, 1), (3, 0), (2, 2), (1, 1), (1, 1)]
    naive = [np.mean([metrics.pass_at_k(n, c, k) for n, c in counts if n >= k]) for k in (1, 2, 3)]
    assert naive[2] < naive[1]                      # the bug the fixed set removes
    cv = metrics.pass_curve_fixed_set(counts, 3)
    assert cv.ks == (1, 2, 3) and cv.tasks == 2 and cv.excluded == 3
    assert all(b >= a - 1e-12 for a, b in zip(cv.mean, cv.mean[1:]))
    assert all(lo <= m <= hi for lo, m, hi in zip(cv.ci_low, cv.mean, cv.ci_high))
    assert metrics.pass_curve_fixed_set([(1, 1)], 3).ks == ()


def test_bootstrap_mean_ci_is_seeded_and_brackets_the_mean():
    v = [0.1, 0.5, 0.9, 0.7]
    assert metrics.bootstrap_mean_ci(v, seed=1) == metrics.bootstrap_mean_ci(v, seed=1)
    lo, hi = metrics.bootstrap_mean_ci(v)
    assert lo <= np.mean(v) <= hi


def _summary(n_tasks):
    rng = np.random.default_rng(0)
    rows = []
    for t in range(n_tasks):
        for m in ("adapter", "gpt5"):
            n = int(rng.integers(1, 4))
            rows.append({"task": f"task_{n_tasks - t:04d}", "model": m, "condition": "cot", "n_samples": n, "k": 3,
                         "success_rate": float(rng.integers(0, n + 1)) / n})
    return pd.DataFrame(rows)


@pytest.mark.parametrize("n_tasks", [1, 1000])
def test_plots_survive_one_and_a_thousand_tasks(tmp_path, n_tasks):
    s = _summary(n_tasks)
    report.plot_success_by_task(s, tmp_path / "success_by_task.png")
    report.plot_pass_at_k(s, tmp_path / "pass_at_k.png")
    for stem in ("success_by_task", "pass_at_k"):
        for ext in ("png", "svg", "pdf"):
            assert (tmp_path / f"{stem}.{ext}").stat().st_size > 0
    from PIL import Image
    w, h = Image.open(tmp_path / "success_by_task.png").size
    assert w >= 600 and h <= 40 * 110 + 1


def test_per_task_table_is_sorted_and_uses_display_names():
    s = _summary(3).assign(bt_valid=1, sr=0, pass_at_k=1, pass_at_k_unbiased=0.5, pass_at_k_se=0.1,
                           robustness_mean=0.5, robustness_ci_low=0.4, robustness_ci_high=0.6, first_failure="none")
    d = report.per_task_display(s)
    assert d["task"].tolist() == sorted(d["task"].tolist())
    assert set(d["model"]) == {"Gemma-3-4B FT", "GPT-5"}


def test_tree_svg_marks_the_failing_node_and_the_xml_line():
    xml = ('<root main_tree_to_execute="M">\n<BehaviorTree ID="M">\n<Sequence>\n'
           '<Action ID="GRASP" obj="radio"/>\n<SubTree ID="S"/>\n</Sequence>\n</BehaviorTree>\n'
           '<BehaviorTree ID="S"><Action ID="TOGGLE_ON" obj="radio"/></BehaviorTree>\n</root>')
    svg = trees.tree_svg(xml, {(4, "GRASP"): 3}, total=4)
    assert svg.startswith("<svg") and "failed 3×" in svg and "TOGGLE_ON" in svg   # SubTree expanded
    assert trees.tree_svg("not xml") is None
    h = trees.xml_lines_html(xml, {4: 3})
    assert h.count("background:#fdd") == 1 and "failed in 3 episode(s)" in h
