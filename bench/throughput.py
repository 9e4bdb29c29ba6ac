"""``python -m bench.throughput --json``: episodes per second of the batched JAX world vs Python baselines.

Measures one activity (or a suite): S compiled trees x M world instances through
``mjx_world.evaluate.evaluate`` (rows sharded over ``--devices`` local devices, default all). The first call
(trace + XLA compile + one run) is reported as ``compile_s`` and never timed as throughput; then the call is
repeated ``--repeats`` times, each ending with the verdict arrays on the host, and the median wall time gives ``episodes_per_s`` (S*M / median) and
``leaf_executions_per_s`` (primitive executions, i.e. world steps, summed over the batch / median; condition
leaves are not counted, on either path).

Unless ``--no-baselines``, the same compiled programs run one episode at a time on the plain-Python reference
world under BehaviorTree.CPP (behaviortreepy) and py_trees (:mod:`bench.baselines`), on the first
``--baseline-instances`` of the same instances; their verdicts are compared with the JAX verdicts
(``agreement``: goal, root status, primitive executions and last failure code all equal) and ``ratios`` gives
JAX episodes/s (and leaf executions/s) over each baseline's. ``btcpp_dict`` is BehaviorTree.CPP over a dict
world without semantics (:class:`bench.baselines.DictWorld`: every leaf succeeds): the tree machinery's own
cost per episode, the floor a batched evaluator should beat. Baseline rates are per episode, measured on a
subset of the M instances (``baseline_note`` in the JSON says so); ``--suite thesis15`` sums episodes and
seconds over the 15 tasks for both paths.

Default tree: the planner's plans for the activity (``--samples`` S cycles through its plain / retry /
fallback variants); ``--tree FILE.xml`` measures a given tree instead (S copies of it).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import sys
import time

import jax
import numpy as np

from bench.baselines import DictWorld, reference_world, run_baseline
from bench.planner import plan, to_xml
from bench.thesis.tasks import THESIS15_ACTIVITIES
from bt_compile.program import stack
from mjx_world.episodes import compile_sample
from mjx_world.evaluate import evaluate, initialize_distributed, local_devices, split_host
from mjx_world.generator import sample_instances
from mjx_world.primitives import statics_from_task
from mjx_world.task import load_task

DEFAULT_ACTIVITY = "putting_away_Halloween_decorations"
VARIANT_CYCLE = ("plain", "retry", "fallback")


def device_string() -> str:
    """The JAX backend and device kind, plus the host's CPU count (the numbers depend on both)."""
    d = jax.devices()[0]
    return f"{d.platform}:{getattr(d, 'device_kind', d.platform)} ({os.cpu_count()} host cpus, jax {jax.__version__})"


def planner_trees(task, samples: int, profile: str) -> list[str]:
    """S planner trees for ``task``'s canonical instance, cycling through the structural variants."""
    res = plan(task, profile=profile)          # one search; the variants only differ in their XML
    if not res.solved:
        raise RuntimeError(f"planner found no plan for {task.activity} under {profile}")
    out = [to_xml(list(res.actions), v) for v in VARIANT_CYCLE[: min(samples, len(VARIANT_CYCLE))]]
    return [out[i % len(out)] for i in range(samples)]


def compile_trees(xmls, task, profile: str):
    """Compile XML texts as the sweep does (:func:`mjx_world.episodes.compile_sample`: the profile's dialect
    and name resolution); returns (programs, seconds). Raises on a tree that does not compile."""
    t0 = time.perf_counter()
    programs = []
    for xml in xmls:
        c = compile_sample(xml, task, profile=profile, is_xml=True).compiled
        if c.program is None:
            raise ValueError(f"tree does not compile: {c.failure_class}: {[d.message for d in c.diagnostics][:3]}")
        programs.append(c.program)
    return programs, time.perf_counter() - t0


def time_jax(programs, instances, task, *, profile: str, max_ticks: int, repeats: int, seed: int,
             devices: int | None = None) -> dict:
    """Run the batch once (compile), then ``repeats`` timed runs; returns figures and the last result."""
    batch = stack(programs)
    key = jax.random.PRNGKey(seed + 1)

    def call():
        return evaluate(batch, task, instances, key, profile=profile, max_ticks=max_ticks, devices=devices)

    t0 = time.perf_counter()
    result = call()
    compile_s = time.perf_counter() - t0
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    s, m = len(programs), int(np.asarray(instances.present).shape[0])
    leaf_calls = int(np.asarray(result.n_actions).sum())
    return {"compile_s": compile_s, "run_s_median": med, "run_s_all": times, "episodes_per_s": s * m / med,
            "leaf_executions_per_s": leaf_calls / med, "leaf_executions": leaf_calls,
            "success_rate": float(np.asarray(result.goal_satisfied).mean()),
            "verdict_sha256": verdict_digest(result), "result": result}


def verdict_digest(result) -> str:
    """SHA-256 over every verdict field (name, dtype, shape, bytes): equal digests mean bit-identical verdicts,
    to compare machines, devices and compiler settings on the same batch."""
    h = hashlib.sha256()
    for name, value in sorted(vars(result).items()):
        a = np.ascontiguousarray(np.asarray(value))
        h.update(f"{name}:{a.dtype}:{a.shape};".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def instance_states(instances, m: int) -> list:
    """The first ``m`` instances of a stacked ``WorldState`` as per-instance numpy states."""
    return [jax.tree_util.tree_map(lambda x, i=i: np.asarray(x[i]), instances) for i in range(m)]


def reference_factory(task, profile: str):
    """``new_world(state) -> ReferenceWorld``: the baselines' reset (the task's statics built once, here)."""
    st = statics_from_task(task)
    return lambda state: reference_world(task, profile, state, statics=st)


def time_baselines(programs, instances, task, result, *, profile: str, max_ticks: int, m: int,
                   drivers=("btcpp", "py_trees", "btcpp_dict")) -> dict:
    """Each driver over the S programs x first ``m`` instances: its figures, and ``agreement``, the fraction of
    episodes whose verdict equals the JAX path's in every field (goal, root status, primitive executions,
    last failure code). ``btcpp_dict`` is BT.CPP on :class:`bench.baselines.DictWorld` (no semantics: every
    leaf succeeds), the cost of the tree machinery alone; its ``agreement`` is None."""
    states = instance_states(instances, m)
    new_world = reference_factory(task, profile)
    jax_fields = np.stack([np.asarray(result.goal_satisfied, np.int64)[:, :m], np.asarray(result.status)[:, :m],
                           np.asarray(result.n_actions)[:, :m], np.asarray(result.fail_code)[:, :m]])
    out = {}
    for driver in drivers:
        dict_world = driver == "btcpp_dict"
        runs = [run_baseline("btcpp" if dict_world else driver, p, states,
                             (lambda _s: DictWorld()) if dict_world else new_world, max_ticks=max_ticks)
                for p in programs]
        seconds = sum(r.seconds for r in runs)
        episodes = [e for r in runs for e in r.episodes]
        fields = np.array([[[int(e.goal_satisfied) for e in r.episodes] for r in runs],
                           [[e.bt_status for e in r.episodes] for r in runs],
                           [[e.primitive_executions for e in r.episodes] for r in runs],
                           [[e.fail_code for e in r.episodes] for r in runs]])
        out[driver] = {
            "episodes_per_s": len(episodes) / seconds,
            "leaf_executions_per_s": sum(e.primitive_executions for e in episodes) / seconds,
            "leaf_calls_per_s": sum(e.leaf_executions for e in episodes) / seconds,
            "episodes": len(episodes), "instances": m, "seconds": seconds,
            "leaf_executions": sum(e.primitive_executions for e in episodes),
            "success_rate": float(fields[0].mean()),
            "agreement": None if dict_world else float(np.all(fields == jax_fields, axis=0).mean()),
        }
    return out


def measure(task, xmls, *, instances: int, profile: str = "omnigibson", max_ticks: int = 1000, repeats: int = 5,
            seed: int = 0, baselines: bool = False, baseline_instances: int = 256, devices: int | None = None) -> dict:
    """The throughput figures of ``xmls`` on ``task`` at M = ``instances`` (see the module docstring)."""
    programs, xml_compile_s = compile_trees(xmls, task, profile)
    inst = sample_instances(task, jax.random.PRNGKey(seed), instances)
    fig = time_jax(programs, inst, task, profile=profile, max_ticks=max_ticks, repeats=repeats, seed=seed,
                   devices=devices)
    result = fig.pop("result")
    out = {"activity": task.activity, "profile": profile, "instances": instances, "samples": len(programs),
           "episodes_per_s": fig["episodes_per_s"], "leaf_executions_per_s": fig["leaf_executions_per_s"],
           "compile_s": fig["compile_s"], "xml_compile_s": xml_compile_s, "run_s_median": fig["run_s_median"],
           "repeats": repeats, "leaf_executions": fig["leaf_executions"], "success_rate": fig["success_rate"],
           "max_ticks": max_ticks, "devices": len(local_devices(devices)), "verdict_sha256": fig["verdict_sha256"]}
    if baselines:
        m = min(instances, baseline_instances)
        out["baselines"] = time_baselines(programs, inst, task, result, profile=profile, max_ticks=max_ticks, m=m)
        out["baseline_instances"] = m
        out["baseline_note"] = BASELINE_NOTE.format(m=m, M=instances)
        out["ratios"] = ratios(out)
    return out


BASELINE_NOTE = ("baselines run one episode at a time on the first {m} of the {M} instances (same programs, same "
                 "instances, same semantics); their rates are per episode, so they scale to M; ratios are JAX "
                 "episodes/s over each baseline's")


def ratios(fig: dict) -> dict:
    """JAX over each baseline, for episodes/s and leaf executions/s."""
    out = {}
    for d, b in fig["baselines"].items():
        out[f"jax_over_{d}"] = fig["episodes_per_s"] / b["episodes_per_s"]
        leaf = b["leaf_executions_per_s"]
        out[f"jax_over_{d}_leaf_executions"] = fig["leaf_executions_per_s"] / leaf if leaf else None
    return out


def _suite_activities(name: str) -> list[str]:
    if name != "thesis15":
        raise ValueError(f"unknown suite {name!r}; expected thesis15")
    return list(THESIS15_ACTIVITIES)


def _trees_for(task, args) -> list[str]:
    if args.tree:
        with open(args.tree, encoding="utf-8") as f:
            xml = f.read()
        return [xml] * args.samples
    return planner_trees(task, args.samples, args.profile)


def run_cli(args) -> dict:
    """The JSON object the CLI prints."""
    common = dict(profile=args.profile, max_ticks=args.max_ticks, repeats=args.repeats, seed=args.seed,
                  baselines=args.baselines, baseline_instances=args.baseline_instances, devices=args.devices)
    if args.suite:
        per, skipped = {}, {}
        for act in _suite_activities(args.suite):
            task = load_task(act)
            try:
                trees = _trees_for(task, args)
            except RuntimeError as e:          # the planner found no tree: say so, measure the others
                skipped[act] = str(e)
                continue
            per[act] = measure(task, trees, instances=args.instances, **common)
        if not per:
            raise RuntimeError(f"no task of the suite could be measured: {skipped}")
        out = _aggregate(per)
        out["skipped"] = skipped
    elif args.sweep_instances:
        task = load_task(args.activity)
        trees = _trees_for(task, args)
        sweep = [measure(task, trees, instances=m, **common) for m in args.sweep_instances]
        out = dict(sweep[-1])
        out["sweep"] = sweep
    else:
        task = load_task(args.activity)
        out = measure(task, _trees_for(task, args), instances=args.instances, **common)
    out["device"] = device_string()
    out["devices"] = len(local_devices(args.devices))
    return out


def _aggregate(per: dict) -> dict:
    """Suite totals: episodes and leaf calls over total median run time; compile time summed."""
    run_s = sum(r["run_s_median"] for r in per.values())
    episodes = sum(r["instances"] * r["samples"] for r in per.values())
    leaves = sum(r["leaf_executions"] for r in per.values())
    first = next(iter(per.values()))
    out = {"suite": list(per), "instances": first["instances"], "samples": first["samples"],
           "profile": first["profile"], "episodes_per_s": episodes / run_s, "leaf_executions_per_s": leaves / run_s,
           "compile_s": sum(r["compile_s"] for r in per.values()), "tasks": per}
    if all("baselines" in r for r in per.values()):
        out["baselines"] = {}
        for d in first["baselines"]:
            rows = [r["baselines"][d] for r in per.values()]
            secs = sum(b["seconds"] for b in rows)
            eps = sum(b["episodes"] for b in rows)
            out["baselines"][d] = {"episodes_per_s": eps / secs,
                                   "leaf_executions_per_s": sum(b["leaf_executions"] for b in rows) / secs,
                                   "episodes": eps, "seconds": secs,
                                   "agreement": (None if any(b["agreement"] is None for b in rows) else
                                                 float(sum(b["agreement"] * b["episodes"] for b in rows) / eps))}
        out["baseline_instances"] = first["baseline_instances"]
        out["baseline_note"] = first["baseline_note"]
        out["ratios"] = ratios(out)
    return out


def _int_list(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x.strip()]


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m bench.throughput", description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object (the only output format)")
    ap.add_argument("--tree", help="BT XML file to measure (default: the planner's trees)")
    ap.add_argument("--activity", default=DEFAULT_ACTIVITY)
    ap.add_argument("--instances", type=int, default=1024)
    ap.add_argument("--samples", type=int, default=1)
    ap.add_argument("--suite", choices=("thesis15",))
    ap.add_argument("--sweep-instances", type=_int_list, metavar="M1,M2,...")
    ap.add_argument("--baselines", action=argparse.BooleanOptionalAction, default=True,
                    help="also time BT.CPP and py_trees on the reference world (default; --no-baselines skips)")
    ap.add_argument("--baseline-instances", type=int, default=256,
                    help="instances the baselines run (the first of the same M; rates are per episode)")
    ap.add_argument("--profile", default="omnigibson", choices=("omnigibson", "strict"))
    ap.add_argument("--max-ticks", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--devices", type=int, default=None, help="local devices the rows are sharded over (default all)")
    ap.add_argument("--cpu-devices", type=int, default=None, metavar="N",
                    help="present the host CPU as N JAX devices, so N row chunks run at once (CPU only; e.g. 2x the cores)")
    return ap


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    split_host(args.cpu_devices)
    initialize_distributed()
    out = run_cli(args)
    json.dump(out, sys.stdout, default=float)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
