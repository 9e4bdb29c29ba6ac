"""``python -m bench.variation``: what makes a sample's success vary across instances (docs/robustness.md).

Runs the sweep twice on the same instances and keys, with the fitted outcome model and without it
(``--outcomes fitted`` / ``none``), and reports per profile: the share of samples whose success varies across
instances (with the model, and from the instances alone), the shares of the success variance that come from
the samples, the instances and the outcome model (:func:`bench.metrics.variance_shares`), the samples that
met the goal after a modelled failure (Retry / Fallback credit), and for every varying sample its success
probability with a Wilson interval and what varied (the failure labels over its instances, and whether the
instances alone already vary it).

``python -m bench.variation --model replay --k 3 --instances 64 --profile omnigibson [--json] [--out DIR]``
"""
from __future__ import annotations

import argparse
import collections
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench import metrics
from bench.sweep import OutputConfig, SourceConfig, SweepConfig, WorldConfig, run_sweep

KEY = ["task", "model", "condition", "index"]


def _matrix(episodes):
    """(sample ids, success bool[S, M], modelled_failure bool[S, M], labels [S][M]) in a stable order."""
    df = episodes.sort_values(KEY + ["instance"])
    ids, succ, mod, labels = [], [], [], []
    for key, g in df.groupby(KEY, sort=True):
        ids.append("/".join(str(k) for k in key))
        succ.append(g["success"].to_numpy(bool))
        mod.append(g["modelled_failure"].to_numpy(bool) if "modelled_failure" in g else np.zeros(len(g), bool))
        labels.append(list(g["failure_label"].astype(str)))
    return ids, np.array(succ), np.array(mod), labels


def analyse(with_model, without_model) -> dict:
    """The report of one profile from the two sweeps' episode tables."""
    ids, y, mod, labels = _matrix(with_model)
    ids0, y0, _, labels0 = _matrix(without_model)
    assert ids == ids0, "the two sweeps must hold the same samples"
    vary, vary0 = metrics.varying_samples(y), metrics.varying_samples(y0)
    rec = metrics.recovered(y, mod)
    probs = metrics.success_probability(y)
    samples = []
    for i in np.flatnonzero(vary | vary0):
        p, lo, hi = probs[i]
        samples.append(dict(
            id=ids[i], success_probability=round(p, 4), interval=[round(lo, 4), round(hi, 4)],
            varies_with_instances_alone=bool(vary0[i]), modelled_failures=int(mod[i].sum()),
            recovered_after_modelled_failure=int(rec[i]),
            outcomes=dict(collections.Counter(labels[i]).most_common()),
            outcomes_without_model=dict(collections.Counter(labels0[i]).most_common())))
    return dict(n_samples=len(ids), n_instances=int(y.shape[1]), varying=int(vary.sum()),
                varying_share=float(vary.mean()), varying_instances_alone=int(vary0.sum()),
                mean_success=float(y.mean()), mean_success_without_model=float(y0.mean()),
                variance_shares=metrics.variance_shares(y, y0),
                samples_recovering=int((rec > 0).sum()), samples=samples)


def run(*, model: str, k: int, instances: int, profile: str, tasks: str = "thesis15", seed: int = 0,
        out: str | None = None) -> dict:
    base = Path(out or tempfile.mkdtemp(prefix="btbatch-variation-"))
    tables = {}
    for outcomes in ("fitted", "none"):
        cfg = SweepConfig(SourceConfig(model=model, k=k, tasks=tasks),
                          WorldConfig(instances=instances, outcomes=outcomes, profile=profile),
                          output=OutputConfig(out=str(base / f"{profile}-{outcomes}"), progress=False, report=False),
                          seed=seed)
        tables[outcomes] = run_sweep(cfg)["episodes"]
    return dict(profile=profile, **analyse(tables["fitted"], tables["none"]))


def format_report(rep: dict) -> str:
    sh = rep["variance_shares"]
    lines = [f"{rep['profile']}: {rep['n_samples']} samples x {rep['n_instances']} instances",
             f"  success varies across instances: {rep['varying']}/{rep['n_samples']} "
             f"({100 * rep['varying_share']:.1f}%); from the instances alone {rep['varying_instances_alone']}",
             f"  mean success {rep['mean_success']:.3f} "
             f"(without the outcome model {rep['mean_success_without_model']:.3f})",
             f"  variance shares: samples {sh['samples']:.3f}, instances {sh['instances']:.3f}, "
             f"outcome model {sh['outcomes']:.3f}",
             f"  samples meeting the goal after a modelled failure (Retry / Fallback): {rep['samples_recovering']}",
             "  varying samples (success probability [95% Wilson]; what varied):"]
    for s in rep["samples"]:
        what = "; ".join(f"{k} x{v}" for k, v in s["outcomes"].items())
        src = "instances" if s["varies_with_instances_alone"] else "outcome model"
        lines.append(f"    {s['id']}: {s['success_probability']:.2f} [{s['interval'][0]:.2f}, {s['interval'][1]:.2f}]"
                     f" ({src}; recovered {s['recovered_after_modelled_failure']}) {what}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.variation", description=__doc__.splitlines()[0])
    ap.add_argument("--model", default="replay")
    ap.add_argument("--k", type=int, default=3)
    ap.add_argument("--tasks", default="thesis15")
    ap.add_argument("--instances", type=int, default=16)
    ap.add_argument("--profile", choices=("omnigibson", "strict"), action="append")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", help="folder for the two sweeps (default: a temporary one)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    reps = [run(model=args.model, k=args.k, instances=args.instances, profile=p, tasks=args.tasks, seed=args.seed,
                out=args.out) for p in (args.profile or ["omnigibson", "strict"])]
    print(json.dumps(reps, indent=1) if args.json else "\n\n".join(format_report(r) for r in reps))
    return 0


if __name__ == "__main__":
    sys.exit(main())
