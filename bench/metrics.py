"""Metrics over verdicts: the thesis' own (BT valid, SR, PASS@k), unbiased pass@k with its standard error,
and robustness over randomized instances.

Inputs are plain Python/NumPy booleans in *attempt order* (attempt 1 first), so every function can be
checked by hand:

* thesis metrics (Table 10, §5.2.1): ``bt_valid`` = the first attempt parses as BT.CPP; ``sr`` = the first
  attempt satisfies the goal; ``pass_at_k_early_stop`` = one of the first k attempts succeeds (the thesis
  stopped after a success, which does not change this value).
* ``pass_at_k(n, c, k)``: the unbiased estimator of Chen et al. 2021 (Codex paper, eq. 1) from n samples with
  c successes, in its numerically stable product form ``1 - prod(1 - k / arange(n - c + 1, n + 1))``.
* ``pass_at_k_se``: its standard error by the **exact bootstrap over samples** (default): resampling n iid
  Bernoulli outcomes with replacement makes the resampled success count ``c* ~ Binomial(n, c/n)``, so the
  bootstrap variance ``Var[pass_at_k(n, c*, k)]`` is a finite sum -- no Monte Carlo noise. The jackknife
  (leave one sample out, needs n - 1 >= k) is available as ``method="jackknife"``.
* robustness: per sample the success rate over M instances; per group the mean, a seeded two-stage bootstrap
  CI (resample samples, then instances within each sample) and the fraction of robust samples (rate >= 0.95).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

ROBUST_THRESHOLD = 0.95


# ---------------------------------------------------------------- thesis metrics (first attempt, PASS@k)
def bt_valid(valid_in_attempt_order: Sequence[bool]) -> bool:
    """The first attempt parses as BehaviorTree.CPP XML (False if there is no attempt)."""
    return bool(valid_in_attempt_order[0]) if len(valid_in_attempt_order) else False


def sr(success_in_attempt_order: Sequence[bool]) -> bool:
    """SR: the first attempt satisfies every goal predicate (False if there is no attempt)."""
    return bool(success_in_attempt_order[0]) if len(success_in_attempt_order) else False


def pass_at_k_early_stop(success_in_attempt_order: Sequence[bool], k: int = 3) -> bool:
    """PASS@k as the thesis counted it: any of the first k attempts succeeds (early stopping after a
    success does not change the value). Fewer than k attempts count as they are."""
    return any(bool(s) for s in list(success_in_attempt_order)[:k])


def attempts_used(success_in_attempt_order: Sequence[bool], k: int = 3) -> int:
    """Attempts the early-stopping protocol runs: up to and including the first success, at most k."""
    for i, s in enumerate(list(success_in_attempt_order)[:k]):
        if s:
            return i + 1
    return min(k, len(success_in_attempt_order))


# ---------------------------------------------------------------- unbiased pass@k
def pass_at_k(n: int, c: int, k: int) -> float:
    """Unbiased pass@k (Chen et al. 2021) from n samples with c correct; NaN where n < k."""
    n, c, k = int(n), int(c), int(k)
    if k < 1 or not 0 <= c <= n:
        raise ValueError(f"need k >= 1 and 0 <= c <= n (n={n}, c={c}, k={k})")
    if n < k:
        return math.nan
    if n - c < k:
        return 1.0
    return float(1.0 - np.prod(1.0 - k / np.arange(n - c + 1, n + 1)))


def _binom_pmf(n: int, p: float) -> np.ndarray:
    j = np.arange(n + 1)
    logc = np.array([math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) for i in j])
    with np.errstate(divide="ignore"):
        logp = logc + j * np.log(p) + (n - j) * np.log1p(-p) if 0 < p < 1 else None
    if logp is None:  # degenerate p
        out = np.zeros(n + 1)
        out[0 if p <= 0 else n] = 1.0
        return out
    return np.exp(logp)


def pass_at_k_se(n: int, c: int, k: int, method: str = "bootstrap") -> float:
    """Standard error of :func:`pass_at_k`.

    ``bootstrap`` (default): exact bootstrap over samples, ``sqrt(sum_j B(j; n, c/n) (p(n,j,k) - mean)^2)``.
    ``jackknife``: ``sqrt((n-1)/n * sum_i (theta_(i) - theta_bar)^2)`` over the n leave-one-out estimates;
    NaN where n - 1 < k. NaN where n < k for both.
    """
    n, c, k = int(n), int(c), int(k)
    if n < k:
        return math.nan
    if method == "bootstrap":
        w = _binom_pmf(n, c / n)
        vals = np.array([pass_at_k(n, j, k) for j in range(n + 1)])
        mean = float(w @ vals)
        return float(math.sqrt(max(float(w @ (vals - mean) ** 2), 0.0)))
    if method == "jackknife":
        if n - 1 < k:
            return math.nan
        # c of the leave-one-out sets drop a success (c - 1 left), n - c drop a failure (c left)
        loo = np.array([pass_at_k(n - 1, c - 1, k)] * c + [pass_at_k(n - 1, c, k)] * (n - c))
        return float(math.sqrt((n - 1) / n * float(((loo - loo.mean()) ** 2).sum())))
    raise ValueError(f"unknown method {method!r} (bootstrap, jackknife)")


def pass_at_k_curve(n: int, c: int, ks: Iterable[int] | None = None) -> list[tuple[int, float]]:
    """``[(k, pass_at_k(n, c, k))]`` for k = 1..n (or the given ks)."""
    ks = range(1, n + 1) if ks is None else ks
    return [(k, pass_at_k(n, c, k)) for k in ks]


def mean_with_se(values: Sequence[float], ses: Sequence[float]) -> tuple[float, float]:
    """Mean of per-group estimates and its standard error assuming independent groups
    (``sqrt(sum se^2) / G``); NaN entries are left out."""
    v = np.asarray(values, dtype=float)
    s = np.asarray(ses, dtype=float)
    keep = ~np.isnan(v)
    if not keep.any():
        return math.nan, math.nan
    se = s[keep]
    return float(v[keep].mean()), float(math.sqrt(np.nansum(se ** 2)) / keep.sum())


# ---------------------------------------------------------------- robustness
def success_rates(success: np.ndarray) -> np.ndarray:
    """[S, M] booleans (sample x instance) -> [S] success rate per sample over its M instances."""
    success = np.asarray(success, dtype=float)
    if success.ndim != 2:
        raise ValueError(f"expected [S, M], got shape {success.shape}")
    return success.mean(axis=1) if success.shape[1] else np.full(success.shape[0], np.nan)


def robust_fraction(rates: Sequence[float], threshold: float = ROBUST_THRESHOLD) -> float:
    """Fraction of samples whose success rate over instances is >= threshold (NaN for no samples)."""
    r = np.asarray(rates, dtype=float)
    return float((r >= threshold).mean()) if r.size else math.nan


@dataclass(frozen=True)
class Robustness:
    mean: float
    ci_low: float
    ci_high: float
    robust_fraction: float
    n_samples: int
    n_instances: int


def bootstrap_ci(rates: Sequence[float], n_instances: int, *, n_boot: int = 2000, alpha: float = 0.05,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile CI of the mean success rate by a seeded two-stage bootstrap.

    Stage 1 resamples the S samples with replacement; stage 2 resamples each chosen sample's M instances
    (its resampled rate is ``Binomial(M, rate) / M``). With M = 0 only stage 1 runs.
    """
    r = np.asarray(rates, dtype=float)
    if r.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, r.size, size=(n_boot, r.size))
    picked = r[idx]
    if n_instances > 0:
        picked = rng.binomial(int(n_instances), np.clip(picked, 0.0, 1.0)) / n_instances
    means = picked.mean(axis=1)
    lo, hi = np.quantile(means, [alpha / 2, 1 - alpha / 2])
    return float(lo), float(hi)


def robustness(success: np.ndarray, *, threshold: float = ROBUST_THRESHOLD, n_boot: int = 2000,
               alpha: float = 0.05, seed: int = 0) -> Robustness:
    """Robustness of a group of samples from their [S, M] instance verdicts."""
    success = np.asarray(success, dtype=bool)
    if success.ndim != 2 or success.shape[0] == 0:
        return Robustness(math.nan, math.nan, math.nan, math.nan, 0, int(success.shape[-1]) if success.ndim == 2 else 0)
    rates = success_rates(success)
    lo, hi = bootstrap_ci(rates, success.shape[1], n_boot=n_boot, alpha=alpha, seed=seed)
    return Robustness(float(rates.mean()), lo, hi, robust_fraction(rates, threshold), success.shape[0],
                      success.shape[1])


# ---------------------------------------------------------------- intervals and fixed task sets (issue #16)
Z95 = 1.959963984540054


def wilson(successes: float, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % by default); (nan, nan) for n = 0. Used for SR
    and PASS@k counts over tasks and for per-task success rates over samples."""
    if n <= 0:
        return math.nan, math.nan
    p = successes / n
    d = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return max(0.0, centre - half), min(1.0, centre + half)


def normal_ci(mean: float, se: float, z: float = Z95) -> tuple[float, float]:
    """``mean ± z·se`` clipped to [0, 1] (for means of per-task pass@k with their exact-bootstrap se)."""
    if mean is None or se is None or math.isnan(mean) or math.isnan(se):
        return math.nan, math.nan
    return max(0.0, mean - z * se), min(1.0, mean + z * se)


def bootstrap_mean_ci(values: Sequence[float], *, n_boot: int = 2000, alpha: float = 0.05, seed: int = 0
                      ) -> tuple[float, float]:
    """Percentile CI of the mean of ``values`` (NaNs left out) by a seeded bootstrap over the values (over
    tasks, for the mean robustness of a model)."""
    v = np.asarray(values, dtype=float)
    v = v[~np.isnan(v)]
    if v.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = v[rng.integers(0, v.size, size=(n_boot, v.size))].mean(axis=1)
    lo, hi = np.quantile(means, [alpha / 2, 1 - alpha / 2])
    return float(lo), float(hi)


@dataclass(frozen=True)
class PassCurve:
    """pass@k for k = 1..K over ONE fixed set of tasks (those with n >= K samples), so that the curve can
    only rise with k. ``mean[k-1]``, ``ci_low/ci_high`` (mean ± 1.96 se, se from the per-task exact
    bootstrap, tasks independent), ``tasks``: how many tasks the set has, ``excluded``: tasks left out
    (fewer than K samples)."""

    ks: tuple[int, ...]
    mean: tuple[float, ...]
    ci_low: tuple[float, ...]
    ci_high: tuple[float, ...]
    tasks: int
    excluded: int


def pass_curve_fixed_set(counts: Sequence[tuple[int, int]], k_max: int) -> PassCurve:
    """The pass@k curve of one model x prompt from per-task (n samples, c successes), over the tasks with
    n >= k_max (:class:`PassCurve`)."""
    keep = [(int(n), int(c)) for n, c in counts if int(n) >= k_max]
    ks = tuple(range(1, k_max + 1)) if keep else ()
    means, lows, highs = [], [], []
    for k in ks:
        m, se = mean_with_se([pass_at_k(n, c, k) for n, c in keep], [pass_at_k_se(n, c, k) for n, c in keep])
        lo, hi = normal_ci(m, se)
        means.append(m), lows.append(lo), highs.append(hi)
    return PassCurve(ks, tuple(means), tuple(lows), tuple(highs), len(keep), len(counts) - len(keep))


# ---------------------------------------------------------------- sources of variation (docs/robustness.md)


def success_probability(success: np.ndarray, z: float = Z95) -> list[tuple[float, float, float]]:
    """[S, M] booleans -> per sample (success probability over its M instances, Wilson low, high)."""
    success = np.asarray(success, dtype=bool)
    out = []
    for row in success:
        lo, hi = wilson(int(row.sum()), int(row.size), z)
        out.append((float(row.mean()) if row.size else math.nan, lo, hi))
    return out


def variance_shares(with_model: np.ndarray, without_model: np.ndarray) -> dict[str, float]:
    """Shares of the variance of the success indicator over (sample, instance) that come from the samples,
    the instances and the outcome model.

    ``with_model`` / ``without_model``: [S, M] booleans of the same samples on the same instances, with and
    without the outcome model. Law of total variance: Var(Y) = Var_s(E[Y | s]) + E_s[Var_m(Y | s)]; the
    within-sample part splits into what the instances alone produce (the within-sample variance without the
    model) and the rest, credited to the outcome model (clipped at 0: the model can also remove variation
    by making a sample fail everywhere). Shares sum to 1 (all 0 when nothing varies)."""
    y = np.asarray(with_model, dtype=float)
    y0 = np.asarray(without_model, dtype=float)
    if y.shape != y0.shape or y.ndim != 2:
        raise ValueError(f"expected two [S, M] arrays of one shape, got {y.shape} and {y0.shape}")
    between = float(y.mean(axis=1).var()) if y.size else 0.0
    within = float(y.var(axis=1).mean()) if y.size else 0.0
    inst = min(float(y0.var(axis=1).mean()) if y0.size else 0.0, within)
    total = between + within
    if total <= 0:
        return dict(samples=0.0, instances=0.0, outcomes=0.0, total_variance=0.0)
    return dict(samples=between / total, instances=inst / total, outcomes=(within - inst) / total,
                total_variance=total)


def recovered(success: np.ndarray, modelled_failure: np.ndarray) -> np.ndarray:
    """[S] count of instances where a sample met the goal although a modelled failure (failure code
    ``noise``) happened during the episode: the credit of Retry / Fallback structure."""
    return (np.asarray(success, bool) & np.asarray(modelled_failure, bool)).sum(axis=-1)


def varying_samples(success: np.ndarray) -> np.ndarray:
    """[S] booleans: the sample's success differs between its instances."""
    s = np.asarray(success, bool)
    return s.any(axis=1) & ~s.all(axis=1)
