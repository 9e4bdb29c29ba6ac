"""bench.metrics and bench.taxonomy on hand-computed cases."""
import math
from math import comb

import numpy as np
import pytest

from bench import metrics as M
from bench import taxonomy as T


def test_thesis_metrics_first_attempt_and_early_stop():
    assert M.sr([True, False, False]) is True
    assert M.sr([False, True]) is False
    assert M.sr([]) is False
    assert M.bt_valid([False, True]) is False
    assert M.pass_at_k_early_stop([False, False, True], 3) is True
    assert M.pass_at_k_early_stop([False, False, False, True], 3) is False  # 4th attempt not counted
    assert M.pass_at_k_early_stop([False], 3) is False  # fewer than k attempts count as they are
    assert M.attempts_used([False, True, True], 3) == 2
    assert M.attempts_used([False, False, False, False], 3) == 3


@pytest.mark.parametrize("n,c,k,expected", [
    (5, 2, 1, 0.4),
    (5, 2, 3, 0.9),     # 1 - C(3,3)/C(5,3) = 1 - 1/10
    (4, 0, 2, 0.0),
    (3, 1, 3, 1.0),     # n - c < k
    (10, 3, 2, 1 - comb(7, 2) / comb(10, 2)),  # 1 - 21/45
])
def test_pass_at_k_hand_cases(n, c, k, expected):
    assert M.pass_at_k(n, c, k) == pytest.approx(expected, abs=1e-12)


def test_pass_at_k_matches_combinatorial_form_and_is_stable():
    for n in range(1, 30):
        for c in range(n + 1):
            for k in range(1, n + 1):
                assert M.pass_at_k(n, c, k) == pytest.approx(1 - comb(n - c, k) / comb(n, k), abs=1e-9)
    # large n: product form stays finite where the binomials overflow floats
    v = M.pass_at_k(5000, 10, 100)
    assert 0.0 < v < 1.0 and np.isfinite(v)
    assert math.isnan(M.pass_at_k(2, 1, 3))
    with pytest.raises(ValueError):
        M.pass_at_k(3, 4, 1)


def test_pass_at_k_se_exact_bootstrap_hand_cases():
    # n=2, c=1, k=1: c* ~ Bin(2, 1/2) -> values 0, .5, 1 with weights 1/4, 1/2, 1/4: var = 1/8
    assert M.pass_at_k_se(2, 1, 1) == pytest.approx(math.sqrt(1 / 8))
    # pass@1 bootstrap se equals the plug-in binomial se sqrt(p(1-p)/n)
    assert M.pass_at_k_se(10, 3, 1) == pytest.approx(math.sqrt(0.3 * 0.7 / 10))
    # n=3, c=1, k=3: value 1 unless c* = 0 (prob 8/27): se = sqrt(p(1-p)), p = 19/27
    assert M.pass_at_k_se(3, 1, 3) == pytest.approx(math.sqrt(19 * 8) / 27)
    assert M.pass_at_k_se(4, 0, 2) == 0.0 and M.pass_at_k_se(4, 4, 2) == 0.0
    assert math.isnan(M.pass_at_k_se(2, 1, 3))


def test_pass_at_k_se_jackknife_hand_case():
    # n=3, c=1, k=1: leave-one-out values 0, 1/2, 1/2 (mean 1/3): var = 2/3 * (1/9 + 2/36) = 1/9
    assert M.pass_at_k_se(3, 1, 1, method="jackknife") == pytest.approx(1 / 3)
    assert math.isnan(M.pass_at_k_se(3, 1, 3, method="jackknife"))  # n - 1 < k
    with pytest.raises(ValueError):
        M.pass_at_k_se(3, 1, 1, method="nope")


def test_mean_with_se():
    mean, se = M.mean_with_se([1.0, 0.0, math.nan], [0.3, 0.4, 0.5])
    assert mean == 0.5 and se == pytest.approx(0.5 / 2)


def test_robustness_rates_fraction_and_ci():
    success = np.array([[1, 1, 1, 1], [1, 0, 1, 0], [0, 0, 0, 0]], dtype=bool)
    rates = M.success_rates(success)
    assert rates.tolist() == [1.0, 0.5, 0.0]
    assert M.robust_fraction(rates) == pytest.approx(1 / 3)
    assert M.robust_fraction([0.95, 0.949]) == 0.5
    r = M.robustness(success, seed=1)
    assert r.mean == pytest.approx(0.5) and r.n_samples == 3 and r.n_instances == 4
    assert 0.0 <= r.ci_low < 0.5 < r.ci_high <= 1.0
    assert M.robustness(success, seed=1) == r  # seeded
    ones = M.robustness(np.ones((5, 64), bool))
    assert (ones.ci_low, ones.ci_high, ones.robust_fraction) == (1.0, 1.0, 1.0)
    empty = M.robustness(np.zeros((0, 4), bool))
    assert math.isnan(empty.mean) and empty.n_samples == 0


def test_bootstrap_ci_single_sample_uses_instance_variation():
    lo, hi = M.bootstrap_ci([0.5], 100, seed=0)
    # Binomial(100, .5)/100 has sd .05: a 95% CI of roughly +-0.1
    assert 0.38 < lo < 0.45 and 0.55 < hi < 0.62


def test_taxonomy_classification_order():
    """The one classifier (mjx_world.evaluate.classify) on hand-built verdict rows: front end first, then the
    goal, a failed primitive, an exhausted bound (naming it), else goal_unmet."""
    from types import SimpleNamespace as NS
    from bt_compile import interpreter, status as st
    from mjx_world import evaluate as V, failures
    task = NS(goal_terms=("open(a)", "open(b)"))
    ran = NS(runnable=True, compiled=NS(program=object(), failure_class=None, diagnostics=()))
    broken = NS(runnable=False, compiled=NS(program=None, failure_class="malformed_xml", diagnostics=()))

    def row(**kw):
        base = dict(status=st.SUCCESS, goal_satisfied=False, goal_terms=np.array([True, False]), ticks=3,
                    fail_code=failures.NONE, fail_primitive=-1, error=0, bound=V.BOUND_NONE)
        return {**base, **kw}

    goal0 = (True, np.array([True, True]))
    assert V.classify(broken, task, {}, (False, np.array([False, False])))["failure"]["klass"] == "malformed_xml"
    assert V.classify(broken, task, {}, goal0)["failure"]["klass"] == "none"     # nothing ran, the goal holds
    assert V.classify(ran, task, row(status=st.FAILURE, goal_satisfied=True), goal0)["failure"]["klass"] == "none"
    f = V.classify(ran, task, row(status=st.FAILURE, fail_code=failures.HAND_FULL, fail_primitive=0), goal0)["failure"]
    assert (f["klass"], f["detail"]) == ("precondition", "hand_full")
    f = V.classify(ran, task, row(status=st.FAILURE, fail_code=failures.OBJECT_UNKNOWN, fail_primitive=0), goal0)
    assert f["failure"]["klass"] == "unknown_object"
    f = V.classify(ran, task, row(status=st.RUNNING, ticks=10, bound=V.BOUND_TICKS), goal0)["failure"]
    assert (f["klass"], f["detail"]) == ("tick_limit", "root RUNNING after 10 ticks")
    f = V.classify(ran, task, row(status=st.RUNNING, ticks=1, bound=V.BOUND_WAKE,
                                  error=interpreter.ERR_WAKE_LIMIT), goal0)["failure"]
    assert f["klass"] == "tick_limit" and f["detail"].startswith("wake-ups")
    f = V.classify(ran, task, row(status=st.ERROR, bound=V.BOUND_EVENTS, error=interpreter.ERR_EVENT_LIMIT),
                   goal0)["failure"]
    assert f["klass"] == "tick_limit" and f["detail"].startswith("events within one tick")
    f = V.classify(ran, task, row(status=st.ERROR, error=interpreter.ERR_PARALLEL_THRESHOLD), goal0)["failure"]
    assert f["klass"] == "unsupported_node"
    f = V.classify(ran, task, row(), goal0)["failure"]
    assert (f["klass"], f["detail"]) == ("goal_unmet", "unsatisfied: open(b)")
    assert T.bt_valid("unknown_object") and not T.bt_valid("not_btcpp") and T.bt_valid(None)
    with pytest.raises(ValueError):
        T.Failure("made_up")


def test_taxonomy_counts_have_every_class():
    rows = [{"model": "a", "failure_class": "none"}, {"model": "a", "failure_class": "no_xml"},
            {"model": "b", "failure_class": "no_xml"}, {"model": "b", "failure_class": "no_xml"}]
    t = T.counts(rows).set_index("model")
    assert t.loc["a", "none"] == 1 and t.loc["b", "no_xml"] == 2 and t.loc["b", "goal_unmet"] == 0
    assert set(T.CLASSES) <= set(t.columns)


def test_bootstrap_ci_stage_one_hand_case():
    # 10 samples, 5 with rate 1 and 5 with rate 0, no instance stage: the resampled mean is Binomial(10, .5)/10,
    # P(X <= 1) = 11/1024 < .025 < P(X <= 2) = 56/1024, symmetric on top: the 95% CI is exactly (0.2, 0.8)
    lo, hi = M.bootstrap_ci([1.0] * 5 + [0.0] * 5, 0, n_boot=20000, seed=3)
    assert (lo, hi) == (pytest.approx(0.2), pytest.approx(0.8))
    assert M.bootstrap_ci([0.25, 0.25], 0) == (0.25, 0.25)      # no variation, no width


def test_sweep_summary_of_a_hand_built_group():
    """bench.summary.summarize on 4 attempts x 3 instances: every column against hand-computed values."""
    import pandas as pd
    from bench.summary import summarize
    success = {1: [False, False, False], 2: [True, True, True], 3: [True, False, True], 4: [False, False, False]}
    klass = {1: "precondition", 2: "none", 3: "none", 4: "no_xml"}
    rows = [{"task": "t", "activity": "a", "model": "m", "condition": "cot", "index": i, "instance": j,
             "success": success[i][j], "bt_valid": i != 4,
             "failure_class": klass[i] if j == 0 else ("none" if success[i][j] else "goal_unmet")}
            for i in success for j in range(3)]
    s = summarize(pd.DataFrame(rows), k=3, n_boot=500).iloc[0]
    assert (s["n_samples"], s["n_instances"]) == (4, 3)
    assert (s["bt_valid"], s["sr"], s["pass_at_k"], s["attempts_used"]) == (1, 0, 1, 2)   # early stop at 2
    assert s["bt_valid_rate"] == 0.75 and s["success_rate"] == 0.5                      # canonical: 2 of 4
    assert s["pass_at_k_unbiased"] == pytest.approx(1.0)         # n - c = 2 < k = 3
    assert s["robustness_mean"] == pytest.approx((0 + 1 + 2 / 3 + 0) / 4)
    assert s["robust_fraction"] == 0.25                           # only attempt 2 is >= 95 %
    assert (s["fail_precondition"], s["fail_none"], s["fail_no_xml"], s["fail_goal_unmet"]) == (1, 2, 1, 0)
    assert s["first_failure"] == "precondition"
    s2 = summarize(pd.DataFrame(rows), k=2, n_boot=500).iloc[0]
    assert s2["pass_at_k_unbiased"] == pytest.approx(1 - 1 / 6)   # 1 - C(2,2)/C(4,2)
    assert s2["pass_at_k_se"] == pytest.approx(M.pass_at_k_se(4, 2, 2))


# ---------------------------------------------------------------- sources of variation
def test_wilson_by_hand():
    lo, hi = M.wilson(8, 10)
    # p = 0.8, z = 1.96: centre (0.8 + 0.19208) / 1.38416, half-width 1.96 sqrt(0.016 + 0.009604) / 1.38416
    assert lo == pytest.approx(0.4902, abs=1e-3) and hi == pytest.approx(0.9433, abs=1e-3)
    assert M.wilson(0, 5)[0] == 0.0 and M.wilson(5, 5)[1] == 1.0
    assert all(np.isnan(M.wilson(0, 0)))
    (p, lo, hi), = M.success_probability(np.array([[True, False, True, True]]))
    assert p == 0.75 and lo < 0.75 < hi


def test_variance_shares_separate_samples_instances_and_outcomes():
    # sample 0 always succeeds, sample 1 never: all variance between samples
    y = np.array([[1, 1, 1, 1], [0, 0, 0, 0]], bool)
    sh = M.variance_shares(y, y)
    assert sh["samples"] == pytest.approx(1.0) and sh["instances"] == 0 and sh["outcomes"] == 0
    # without the model sample 0 varies over its instances (half), with it a quarter more fails
    y0 = np.array([[1, 0, 1, 0], [1, 1, 1, 1]], bool)
    y1 = np.array([[1, 0, 0, 0], [1, 1, 0, 1]], bool)
    sh = M.variance_shares(y1, y0)
    between = np.var([0.25, 0.75])
    within = (0.25 * 0.75 + 0.75 * 0.25) / 2
    inst = (0.25 + 0.0) / 2
    total = between + within
    assert sh["samples"] == pytest.approx(between / total)
    assert sh["instances"] == pytest.approx(inst / total)
    assert sh["outcomes"] == pytest.approx((within - inst) / total)
    assert sh["samples"] + sh["instances"] + sh["outcomes"] == pytest.approx(1.0)
    assert M.variance_shares(np.zeros((2, 3), bool), np.zeros((2, 3), bool))["total_variance"] == 0
    with pytest.raises(ValueError):
        M.variance_shares(np.zeros((2, 3)), np.zeros((3, 2)))


def test_recovered_and_varying_samples():
    y = np.array([[1, 0, 1], [1, 1, 1], [0, 0, 0]], bool)
    mod = np.array([[1, 1, 0], [0, 0, 0], [1, 0, 0]], bool)
    assert list(M.recovered(y, mod)) == [1, 0, 0]
    assert list(M.varying_samples(y)) == [True, False, False]
