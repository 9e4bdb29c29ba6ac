"""A classical symbolic planner over the btbatch world: the "full state knowledge" ceiling row.

``python -m bench.planner ACTIVITY`` prints a plan; ``python -m bench.planner --tasks all --budget N [--limit K]
[--seconds S] [--out ROWS.jsonl] --json`` reports how many runnable activities are solved within N expanded
states (and S seconds) each, overall and per goal category (:data:`GOAL_CATEGORIES`); ``--out`` keeps a row
per activity as it finishes and resumes from it.
"""
from __future__ import annotations

import argparse
import concurrent.futures
import json
import multiprocessing
import os
import random
import sys
import time

from bddl.activity import get_all_activities, get_instance_count

from bench.thesis.tasks import THESIS15_ACTIVITIES, activity
from mjx_world.coverage import classify, goal_needs
from mjx_world.task import load_task

from .emit import VARIANTS
from . import verify
from .expand import warm
from .search import plan

def runnable_activities(problem: int = 0, profile: str = "strict") -> list[str]:
    """Every bddl activity ``mjx_world.coverage.classify`` calls runnable under ``profile`` (loads, goal
    compiles, every goal predicate is changeable by a primitive of that profile), sorted."""
    acts = sorted(a for a in get_all_activities() if get_instance_count(a) > problem)
    ok = (lambda v: v.runnable) if profile == "strict" else (lambda v: v.runnable_omnigibson)
    return [a for a in acts if ok(classify(a, problem, trace=False))]


#: goal categories of the solve report, first match wins: (name, goal (predicate, polarity) pairs)
GOAL_CATEGORIES = (
    ("recipe", {("real", True), ("real", False)}),
    ("cooking", {("cooked", True), ("hot", True), ("hot", False), ("frozen", True), ("frozen", False)}),
    ("cleaning", {("covered", False), ("saturated", True), ("saturated", False)}),
    ("pouring", {("contains", True), ("filled", True), ("covered", True), ("contains", False), ("filled", False)}),
    ("attaching", {("attached", True)}),
    ("folding", {("folded", True), ("unfolded", True)}),
)


def goal_category(task) -> str:
    """The activity's goal category (:data:`GOAL_CATEGORIES`; ``relational`` when none matches)."""
    needs = goal_needs(task)
    return next((name for name, pairs in GOAL_CATEGORIES if needs & pairs), "relational")


def _stored_rows(out: str | None, activities, key: dict) -> dict[str, dict]:
    """Rows of ``out`` (JSON lines) for ``activities`` planned with the same ``key`` (profile, budget, cap)."""
    rows: dict[str, dict] = {}
    if not out or not os.path.exists(out):
        return rows
    wanted = set(activities)
    with open(out) as f:
        for line in f:
            try:
                r = json.loads(line)
            except json.JSONDecodeError:       # a line cut off by a kill
                continue
            if r.get("activity") in wanted and all(r.get(k) == v for k, v in key.items()):
                rows[r["activity"]] = {k: v for k, v in r.items() if k != "activity" and k not in key}
    return rows


def _plan_row(act: str, profile: str, budget: int, max_seconds: float | None, check: bool = False) -> dict:
    """One activity's row: solved, plan length, expansions, category, ``compile_seconds`` (the batched step's
    compile for a capacity this process has not seen, shared by every later task of that capacity) and
    ``seconds`` (load + search, the part ``max_seconds`` limits); ``error`` where the planner crashed.
    ``check``: a solved plan also gets ``verified`` (:func:`bench.planner.verify.check`: the episode pipeline and
    the reference world) and ``verify_seconds``, outside ``seconds``."""
    t0 = time.perf_counter()
    row: dict = {}
    try:
        task = load_task(act)
        row["category"] = goal_category(task)
        row["compile_seconds"] = round(warm(task, profile), 2)
        t0 += row["compile_seconds"]
        res = plan(task, profile=profile, max_expansions=budget, max_seconds=max_seconds)
        row.update(solved=res.solved, actions=len(res.actions), expanded=res.expanded_states)
    except Exception as e:  # noqa: BLE001 - reported per activity
        row.update(solved=False, error=f"{type(e).__name__}: {e}"[:200])
    row["seconds"] = round(time.perf_counter() - t0, 2)
    if max_seconds is not None and not row["solved"] and "error" not in row:
        # the search stops at the deadline; an exhausted frontier or budget is no time-out
        row["timed_out"] = row["seconds"] >= max_seconds and row["expanded"] < budget
    if check and row["solved"]:
        t1 = time.perf_counter()
        row["verified"] = verify.check(task, res, profile)
        row["verify_seconds"] = round(time.perf_counter() - t1, 2)
    return row


def report(rows: dict[str, dict], **key) -> dict:
    """The solve report of ``rows`` (activity -> row): solved / runnable overall and per goal category."""
    solved = sum(bool(r["solved"]) for r in rows.values())
    by_category: dict[str, dict[str, int]] = {}
    for r in rows.values():
        c = by_category.setdefault(r.get("category", "unknown"), {"runnable": 0, "solved": 0})
        c["runnable"] += 1
        c["solved"] += int(r["solved"])
    checked = {a: r["verified"] for a, r in rows.items() if r["solved"] and "verified" in r}
    return {**key, "activities": len(rows), "solved": solved, "solve_rate": solved / max(len(rows), 1),
            "verified": sum(v["pipeline"] and v["reference"] for v in checked.values()), "checked": len(checked),
            "failed_checks": sorted(a for a, v in checked.items() if not (v["pipeline"] and v["reference"])),
            "by_category": dict(sorted(by_category.items())),
            "compile_seconds": round(sum(r.get("compile_seconds", 0.0) for r in rows.values()), 2),
            "timed_out": sorted(a for a, r in rows.items() if r.get("timed_out")),
            "unsolved": sorted(a for a, r in rows.items() if not r["solved"]), "per_activity": rows}


#: environment of a planner worker process: one core each (XLA's CPU client and OpenBLAS would otherwise each
#: start a pool of every core's threads in every worker), JAX on the CPU (a GPU host's device is not shared).
#: ``XLA_FLAGS`` is merged with the user's (:func:`_worker_env`), never replaced.
_WORKER_ENV = {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
               "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "JAX_PLATFORMS": "cpu"}


def _flag_name(token: str) -> str:
    return token.lstrip("-").split("=", 1)[0]


def merge_xla_flags(user: str | None, ours: str) -> str:
    """``XLA_FLAGS`` for a worker: every flag of ``user`` as given, then each of ``ours`` the user did not set
    (a user's ``--xla_dump_to`` or own thread setting survives; ours fill in the rest)."""
    mine = (user or "").split()
    given = {_flag_name(t) for t in mine}
    return " ".join(mine + [t for t in ours.split() if _flag_name(t) not in given])


def _worker_env(environ=None) -> dict[str, str]:
    """:data:`_WORKER_ENV` as set for the workers: ``XLA_FLAGS`` merged with ``environ``'s
    (:func:`merge_xla_flags`), the others as they are."""
    environ = os.environ if environ is None else environ
    return {**_WORKER_ENV, "XLA_FLAGS": merge_xla_flags(environ.get("XLA_FLAGS"), _WORKER_ENV["XLA_FLAGS"])}


def _pool(workers: int) -> concurrent.futures.ProcessPoolExecutor:
    """Spawned worker processes with :func:`_worker_env` (read by the libraries as they load, so it is set in
    this process while the workers start and restored after)."""
    env = _worker_env()
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    try:
        pool = concurrent.futures.ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
        for f in [pool.submit(os.getpid) for _ in range(workers)]:   # start every worker now
            f.result()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    return pool


def solve(activities, *, profile: str = "omnigibson", budget: int = 2000, max_seconds: float | None = None,
          log=None, out: str | None = None, workers: int = 1, check: bool = False) -> dict:
    """Plan each activity's canonical instance within ``budget`` expanded states (and ``max_seconds`` of wall
    clock each, if given; see :func:`_plan_row`), and :func:`report` the rows. A planner crash on an exotic
    activity is a data point (``error``), not a stop.

    ``out``: a JSON-lines file that gets one row per activity as soon as it is planned (``{"activity", ...}``);
    activities already in it (from an interrupted run with the same profile, budget and ``max_seconds``) are
    not planned again, so a long run that is killed keeps what it found and resumes (with ``check``, solved
    rows without ``verified`` are planned again).

    ``workers`` > 1 plans that many activities at once in spawned processes of one thread each (a machine of
    many cores; every worker compiles its own batched step, so ``compile_seconds`` repeats per worker). Each
    activity's ``seconds`` is still its own wall clock on one core; rows reach ``out`` in the order they finish."""
    key = {"profile": str(profile), "budget": budget, "max_seconds": max_seconds}
    rows = _stored_rows(out, activities, key)
    if check:
        rows = {a: r for a, r in rows.items() if not r["solved"] or "verified" in r}
    todo = [a for a in activities if a not in rows]
    sink = open(out, "a") if out else None

    def keep(act, row):
        rows[act] = row
        if sink:
            sink.write(json.dumps({"activity": act, **key, **row}) + "\n")
            sink.flush()
        if log:
            log(f"{act}: {row}")

    try:
        if workers <= 1:
            for act in todo:
                keep(act, _plan_row(act, str(profile), budget, max_seconds, check))
        elif todo:
            with _pool(workers) as pool:
                futures = {pool.submit(_plan_row, act, str(profile), budget, max_seconds, check): act for act in todo}
                for fut in concurrent.futures.as_completed(futures):
                    try:
                        row = fut.result()
                    except Exception as e:  # noqa: BLE001 - a worker that died (memory) is that activity's row
                        row = {"solved": False, "error": f"{type(e).__name__}: {e}"[:200], "seconds": None}
                    keep(futures[fut], row)
    finally:
        if sink:
            sink.close()
    return report({a: rows[a] for a in activities if a in rows}, **key)


def stratified_sample(activities, k: int, seed: int = 0, at_least: int = 3) -> list[str]:
    """A seeded sample of about ``k`` of ``activities`` stratified by :func:`goal_category`: each category in
    proportion to its share (rounded), at least ``at_least`` (or all it has), each drawn with
    ``random.Random(seed)`` from its sorted activities; sorted."""
    by: dict[str, list[str]] = {}
    for a in sorted(activities):
        by.setdefault(goal_category(load_task(a)), []).append(a)
    n = sum(len(v) for v in by.values())
    out: list[str] = []
    for cat in sorted(by):
        acts = by[cat]
        want = min(len(acts), max(at_least, round(k * len(acts) / max(n, 1))))
        out += random.Random(seed).sample(acts, want)
    return sorted(out)


def _task_list(spec: str, limit: int | None, seed: int, profile: str = "strict", stratify: bool = False) -> list[str]:
    """``thesis15`` | ``all`` (the set runnable under ``profile``) | a comma-separated list | a file of names;
    ``limit``: a seeded sample of that many (``stratify``: per goal category, :func:`stratified_sample`)."""

    if spec == "thesis15":
        acts = list(THESIS15_ACTIVITIES)
    elif spec == "all":
        acts = runnable_activities(profile=profile)
    elif os.path.isfile(spec):
        acts = [activity(t) for t in open(spec).read().split()]
    else:
        acts = [activity(t.strip()) for t in spec.split(",") if t.strip()]
    if limit is not None and limit < len(acts):
        acts = stratified_sample(acts, limit, seed) if stratify else sorted(random.Random(seed).sample(acts, limit))
    return acts


#: the expansion budget of a timed run (``--seconds`` without ``--budget``)
TIMED_BUDGET = 100_000


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.planner", description=__doc__.splitlines()[0])
    ap.add_argument("activity", nargs="?", help="bddl activity (or thesis task id) to plan; prints the XML")
    ap.add_argument("--tasks", help="thesis15 | all (runnable activities) | a,b,c | FILE: report the solve rate")
    ap.add_argument("--limit", type=int, help="with --tasks: a seeded sample of this many activities")
    ap.add_argument("--stratify", action="store_true", help="with --limit: sample each goal category in proportion "
                    "(at least 3 each)")
    ap.add_argument("--list", action="store_true", help="with --tasks: print the activity names and stop")
    ap.add_argument("--budget", type=int, help="expanded states per activity (default 2000; with --seconds "
                                                 f"{TIMED_BUDGET}, so the wall clock decides)")
    ap.add_argument("--seconds", type=float, help="with --tasks: wall-clock limit per activity (timed_out rows)")
    ap.add_argument("--out", help="with --tasks: append one JSON line per activity as it is planned; resume from it")
    ap.add_argument("--json", action="store_true", help="with --tasks: print the full JSON report")
    ap.add_argument("--profile", default="omnigibson", choices=("omnigibson", "strict"))
    ap.add_argument("--variant", default="plain", choices=VARIANTS)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--verify", action="store_true", help="with --tasks: check each solved plan through the episode "
                    "pipeline and in the reference world (rows get 'verified'; the report counts them)")
    ap.add_argument("--workers", type=int, default=1, help="with --tasks: activities planned at once, one process "
                    "of one thread each (a machine of many cores)")
    args = ap.parse_args(argv)
    if args.budget is None:
        args.budget = TIMED_BUDGET if args.seconds is not None else 2000
    if args.tasks and args.list:
        print("\n".join(_task_list(args.tasks, args.limit, args.seed, args.profile, args.stratify)))
        return 0
    if args.tasks:
        rep = solve(_task_list(args.tasks, args.limit, args.seed, args.profile, args.stratify), profile=args.profile,
                    budget=args.budget, max_seconds=args.seconds, out=args.out, workers=args.workers,
                    check=args.verify, log=None if args.json else (lambda s: print(s, file=sys.stderr)))
        if args.json:
            print(json.dumps(rep))
        else:
            print(f"{rep['solved']}/{rep['activities']} solved ({rep['profile']}, budget {rep['budget']}, "
                  f"{rep['max_seconds']} s cap, {rep['compile_seconds']} s compiling the step apart); "
                  f"unsolved: {', '.join(rep['unsolved']) or 'none'}")
            if rep["checked"]:
                print(f"  checked {rep['checked']} solved plans: {rep['verified']} reach the goal through the "
                      f"pipeline and in the reference world; failed: {', '.join(rep['failed_checks']) or 'none'}")
            for cat, c in rep["by_category"].items():
                print(f"  {cat}: {c['solved']}/{c['runnable']} solved")
        return 0
    if not args.activity:
        ap.error("give an activity or --tasks")
    res = plan(load_task(activity(args.activity)), profile=args.profile, variant=args.variant,
               max_expansions=args.budget)
    if not res.solved:
        print(f"no plan found ({res.expanded_states} states expanded)", file=sys.stderr)
        return 1
    sys.stdout.write(res.xml)
    return 0

