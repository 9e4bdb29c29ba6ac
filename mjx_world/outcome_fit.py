"""Fitting the outcome model (:mod:`mjx_world.outcomes`) on the 115 recorded OmniGibson verdicts.

``python -m bench.thesis.calibration --fit [--episodes DIR] [--mc N] [--no-save]``:

1. **Exposures.** Every recorded episode's executed XML runs once in the JAX world on its canonical instance
   (deterministic, the calibration replay) with the per-tick leaf trace recorded; the trace's leaf calls are
   replayed in the reference world (:mod:`mjx_world.reference`), which gives, for every primitive step whose
   preconditions held, the model's features at that moment (family, fill of the target, closed target).
   Episodes where the reference replay's goal differs from the JAX verdict are reported and left out.
2. **Likelihood.** The predicted success probability of an episode is ``det * prod_j (1 - sigmoid(theta @
   x_j))`` (``det``: the deterministic world's success; a modelled failure is taken to fail the episode, which
   is what the omnigibson executor's drift does: no node sees it). Against the recorded ``success`` it is
   scored after clipping to ``[EPS, 1 - EPS]`` (the deterministic world's 0/1 predictions get the same
   clipping, so its log-loss is finite). The fit is the MAP under a weak Gaussian prior (:data:`PRIOR`)
   within bounds (:data:`BOUNDS`), by L-BFGS-B.
3. **Leave-one-task-out**: for each of the 8 tasks the parameters are fitted on the other 7 and its episodes
   are predicted; held-out log-loss and Brier against the deterministic world's. The saved parameters are
   the fit on all 115 (``data/outcomes.json``, with the figures and the per-episode data it used).
4. ``--mc N``: the held-out predictions once more by Monte Carlo in the JAX world itself (N draws of the
   model on the canonical instance per episode, each task with its own held-out parameters), which checks
   the product formula against the world's actual dynamics (Retry / Fallback, drift then re-placement).

No per-task parameter exists: the 7 parameters are shared by every task and profile.
"""
from __future__ import annotations

import argparse
import collections
import json

import jax
import numpy as np
from scipy.optimize import minimize

from bt_compile import library
from bt_compile import status as S
from mjx_world import episodes as E, evaluate as V
from mjx_world import outcomes as OC
from mjx_world.generator import canonical_state
from mjx_world.primitives import PRIMITIVES
from mjx_world.reference import ReferenceWorld
from mjx_world.task import load_task

EPS = 0.02
#: (mean, sd) of the Gaussian prior per parameter: rare failures a priori, no size effect
PRIOR = dict(inside_bias=(-4.0, 2.0), inside_fill=(0.0, 1.0), inside_closed=(0.0, 2.0), ontop_bias=(-4.0, 2.0),
             ontop_fill=(0.0, 1.0), grasp=(-5.0, 2.0), articulate=(-5.0, 2.0))
BOUNDS = dict(inside_bias=(-10.0, 4.0), inside_fill=(-3.0, 3.0), inside_closed=(-4.0, 4.0),
              ontop_bias=(-10.0, 4.0), ontop_fill=(-3.0, 3.0), grasp=(-10.0, 2.0), articulate=(-10.0, 2.0))


def _calls(trace_ticked) -> list[int]:
    """Leaf node indices in call order from one sample's ``trace_ticked`` [T, L] (-1 padded)."""
    t = np.asarray(trace_ticked)
    return [int(n) for n in t.reshape(-1) if n >= 0]


def replay_calls(task, profile: str, program, calls) -> tuple[list[np.ndarray], bool]:
    """Replay the leaf calls ``calls`` of ``program`` on a deterministic reference world from the canonical
    instance: (features of every primitive step whose preconditions held and the model applies to, goal)."""
    w = ReferenceWorld(task, profile, canonical_state(task))
    leaf_id, args = np.asarray(program.leaf_id), np.asarray(program.args)
    xs = []
    for n in calls:
        lid, a0, a1 = int(leaf_id[n]), int(args[n][0]), int(args[n][1])
        if lid >= library.CONDITION_BASE:
            w.execute(library.CONDITIONS[lid - library.CONDITION_BASE], (a0, a1))
            continue
        name = PRIMITIVES[lid] if 0 <= lid < len(PRIMITIVES) else None
        obj = a0 if a0 != -1 else a1
        x = w.outcome_features(name, w.target(w.semantics(name), obj)) if name else None
        status, _ = w.step(lid if name else -1, (obj, a1))
        if x is not None and status == S.SUCCESS:
            xs.append(x)
    return xs, w.goal_satisfied()


def exposures(eps, profile: str = "omnigibson") -> list[dict]:
    """Per episode: id, task, recorded success, deterministic success, the features of its risky steps."""
    by_activity: dict[str, list[int]] = collections.defaultdict(list)
    for i, e in enumerate(eps):
        by_activity[e.activity].append(i)
    out: list[dict | None] = [None] * len(eps)
    key = jax.random.PRNGKey(0)
    for activity, idx in by_activity.items():
        task = load_task(activity)
        samples = [E.compile_sample(eps[i].bt_xml, task, profile=profile, is_xml=True,
                                    mapping=eps[i].object_mapping, id=eps[i].id) for i in idx]
        inst = E.canonical_instances(task, 1)
        for lo in range(0, len(idx), 16):
            group = samples[lo:lo + 16]
            v, goal0 = V.evaluate_samples(group, task, inst, key, profile=profile, bucket=32)
            _, ticked = V.trace(E.stack_samples(group, 32), task, inst, key, profile=profile, program_bucket=32)
            for j, (i, smp) in enumerate(zip(idx[lo:lo + 16], group)):
                det = bool(v.goal_satisfied[j, 0]) if smp.runnable else bool(goal0[0][0])
                xs, ref_goal = (replay_calls(task, profile, smp.compiled.program, _calls(ticked[j]))
                                if smp.runnable else ([], det))
                out[i] = dict(id=eps[i].id, task=eps[i].task, recorded=bool(eps[i].recorded["success"]), det=det,
                              ref_agrees=ref_goal == det, x=[list(map(float, x)) for x in xs])
    return out  # type: ignore[return-value]


def design(rows) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The exposure rows as arrays: (features float64[n_steps, len(PARAMS)], each step's row int[n_steps],
    deterministic success float64[n_rows])."""
    xs = np.asarray([x for r in rows for x in r["x"]], np.float64).reshape(-1, len(OC.PARAMS))
    row = np.repeat(np.arange(len(rows)), [len(r["x"]) for r in rows])
    return xs, row, np.asarray([1.0 if r["det"] else 0.0 for r in rows])


def predict(theta, rows) -> np.ndarray:
    """Predicted success probability per exposure row (product formula, unclipped); ``rows`` may be
    :func:`design`'s arrays."""
    xs, row, det = rows if isinstance(rows, tuple) else design(rows)
    p = det.copy()
    np.multiply.at(p, row, 1.0 - OC.sigmoid(OC.OutcomeModel.from_theta(theta).logits(xs)))   # in step order
    return p


def scores(p, y) -> dict:
    """Log-loss (predictions clipped to [EPS, 1 - EPS]) and Brier score."""
    p, y = np.asarray(p, float), np.asarray(y, float)
    pc = EPS + (1 - 2 * EPS) * p
    return dict(log_loss=float(-np.mean(y * np.log(pc) + (1 - y) * np.log(1 - pc))),
                brier=float(np.mean((p - y) ** 2)), n=int(len(y)))


def _objective(theta, rows, y):
    pc = EPS + (1 - 2 * EPS) * predict(theta, rows)
    nll = -np.sum(y * np.log(pc) + (1 - y) * np.log(1 - pc))
    prior = sum(((t - PRIOR[n][0]) / PRIOR[n][1]) ** 2 / 2 for n, t in zip(OC.PARAMS, theta))
    return nll + prior


def fit(rows) -> np.ndarray:
    """MAP parameters (theta in :data:`mjx_world.outcomes.PARAMS` order) for the exposure rows."""
    y = np.array([r["recorded"] for r in rows], float)
    x0 = np.array([PRIOR[n][0] for n in OC.PARAMS])
    res = minimize(_objective, x0, args=(design(rows), y), method="L-BFGS-B",
                   bounds=[BOUNDS[n] for n in OC.PARAMS])
    return res.x


def loto(rows) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Held-out predictions (in row order) and the parameters fitted without each task."""
    p = np.zeros(len(rows))
    thetas = {}
    for t in sorted({r["task"] for r in rows}):
        train = [r for r in rows if r["task"] != t]
        thetas[t] = fit(train)
        idx = [i for i, r in enumerate(rows) if r["task"] == t]
        p[idx] = predict(thetas[t], [rows[i] for i in idx])
    return p, thetas


def monte_carlo(eps, thetas: dict, n: int, profile: str = "omnigibson", seed: int = 0) -> dict[str, float]:
    """Episode id -> success rate of ``n`` draws of the model (its task's held-out parameters) on the canonical
    instance in the JAX world."""
    by_activity: dict[str, list] = collections.defaultdict(list)
    for e in eps:
        by_activity[e.activity].append(e)
    out = {}
    for activity, es in by_activity.items():
        task = load_task(activity)
        model = OC.OutcomeModel.from_theta(thetas[es[0].task])
        samples = [E.compile_sample(e.bt_xml, task, profile=profile, is_xml=True, mapping=e.object_mapping, id=e.id)
                   for e in es]
        inst = E.canonical_instances(task, n)
        for lo in range(0, len(es), 16):
            group = samples[lo:lo + 16]
            vs = V.verdict_dicts(group, task, *V.evaluate_samples(group, task, inst, jax.random.PRNGKey(seed),
                                                                  profile=profile, noise=model, bucket=32))
            for e, row in zip(es[lo:lo + 16], vs):
                out[e.id] = float(np.mean([v["success"] for v in row]))
    return out


def run_fit(eps, *, profile: str = "omnigibson", mc: int = 0) -> dict:
    """The whole fit (module docstring): a JSON-able report with the parameters, figures and data."""
    rows_all = exposures(eps, profile)
    rows = [r for r in rows_all if r["ref_agrees"]]
    y = np.array([r["recorded"] for r in rows], float)
    det = np.array([1.0 if r["det"] else 0.0 for r in rows])
    theta = fit(rows)
    p_loto, thetas = loto(rows)
    rep = dict(
        params={n: round(float(v), 4) for n, v in zip(OC.PARAMS, theta)},
        episodes=len(rows_all), used=len(rows), left_out=[r["id"] for r in rows_all if not r["ref_agrees"]],
        eps=EPS, prior=PRIOR, bounds=BOUNDS,
        deterministic=scores(det, y), fitted_in_sample=scores(predict(theta, rows), y), loto=scores(p_loto, y),
        loto_params={t: {n: round(float(v), 4) for n, v in zip(OC.PARAMS, th)} for t, th in thetas.items()},
        per_task={t: dict(n=int(sum(r["task"] == t for r in rows)),
                          deterministic=scores(det[[r["task"] == t for r in rows]], y[[r["task"] == t for r in rows]]),
                          loto=scores(p_loto[[r["task"] == t for r in rows]], y[[r["task"] == t for r in rows]]))
                  for t in sorted(thetas)},
        data=[dict(id=r["id"], task=r["task"], recorded=r["recorded"], det=r["det"], p_loto=round(float(p), 4),
                   steps=collections.Counter(OC.FAMILY_NAMES[_family(x)] for x in r["x"]))
              for r, p in zip(rows, p_loto)],
    )
    if mc:
        rates = monte_carlo([e for e in eps if e.id in {r["id"] for r in rows}], thetas, mc, profile)
        p_mc = np.array([rates[r["id"]] for r in rows])
        rep["loto_monte_carlo"] = dict(scores(p_mc, y), draws=mc)
    return rep


def _family(x) -> int:
    x = np.asarray(x)
    return next((f for f in range(1, 5) if x[OC._BIAS[f]] > 0), OC.NONE)


def save(rep: dict) -> None:
    """Write the fitted parameters and the fit's figures to ``mjx_world/data/outcomes.json``."""
    OC.DATA.write_text(json.dumps({k: v for k, v in rep.items() if k != "data"}, indent=1) + "\n")
    OC.fitted.cache_clear()


def format_fit(rep: dict) -> str:
    f = lambda s: f"log-loss {s['log_loss']:.4f}  Brier {s['brier']:.4f}  (n={s['n']})"
    lines = [f"outcome model fit on {rep['used']}/{rep['episodes']} recorded episodes (EPS={rep['eps']})",
             "  params: " + ", ".join(f"{k}={v:+.3f}" for k, v in rep["params"].items()),
             f"  deterministic world      {f(rep['deterministic'])}",
             f"  fitted, in sample        {f(rep['fitted_in_sample'])}",
             f"  fitted, leave-task-out   {f(rep['loto'])}"]
    if "loto_monte_carlo" in rep:
        lines.append(f"  LOTO, Monte Carlo ({rep['loto_monte_carlo']['draws']} draws) {f(rep['loto_monte_carlo'])}")
    lines.append("  per task (held out): deterministic Brier -> fitted Brier")
    for t, d in rep["per_task"].items():
        lines.append(f"    {t:32s} n={d['n']:3d}  {d['deterministic']['brier']:.4f} -> {d['loto']['brier']:.4f}")
    if rep["left_out"]:
        lines.append(f"  left out (reference replay disagrees): {rep['left_out']}")
    return "\n".join(lines)


def main(argv, *, load_episodes) -> int:
    """The ``--fit`` command of :mod:`bench.thesis.calibration` (``load_episodes``: its episode loader)."""
    ap = argparse.ArgumentParser(prog="python -m bench.thesis.calibration --fit", description=__doc__.splitlines()[0])
    ap.add_argument("--fit", action="store_true")
    ap.add_argument("--json", action="store_true", help="print the whole report (with the per-episode data)")
    ap.add_argument("--episodes", metavar="DIR", help="thesis-episodes folder (default: the embedded corpus)")
    ap.add_argument("--mc", type=int, default=0, metavar="N", help="also score LOTO by N Monte Carlo draws")
    ap.add_argument("--no-save", action="store_true", help="do not write mjx_world/data/outcomes.json")
    args = ap.parse_args(argv)
    rep = run_fit(load_episodes(args.episodes), mc=args.mc)
    if not args.no_save:
        save(rep)
    print(json.dumps(rep, indent=1) if args.json else format_fit(rep))
    return 0

