"""``python -m bt_compile.bench``: interpreter throughput, S random trees x M instances, scripted leaves.

Why: the interpreter's speed is what bounds a sweep; this measures it alone (no world), with compile
time (``jit(...).lower(...).compile()``) kept apart from run time (the compiled call up to
``block_until_ready``; ``run_cpu_s`` is the process CPU time of the same run, which shows when the machine
is shared). Trees come from ``bt_compile.randtree`` (every builtin control/decorator);
each instance of a tree gets its own random leaf scripts (sync actions S/F, conditions S/F,
stateful actions R/S/F), so the M instances of one tree take different paths. Trees are grouped by
size bucket; each bucket is one ``jit(vmap(vmap(run)))`` call over programs [S_b] x instances [M].

Output: one JSON line, e.g. ``{"trees": 64, "instances": 1024, "episodes": 65536, "compile_s": ...,
"run_s": ..., "ticks": ..., "ticks_per_s": ..., "leaf_ticks_per_s": ..., ...}``. ``ticks`` counts the
outer ticks episodes actually executed (an episode stops when its root is no longer RUNNING, or at
``--max-ticks``); ``leaf_ticks`` counts leaf-function calls.

``corpus`` (with ``--corpus JSONL``, default the thesis corpus ``bench/thesis/data/thesis_outputs.jsonl`` when run
from the repository root; ``--corpus ""`` skips it): how many model outputs of a corpus (records with ``bt_xml``
or ``output``) compile to a program, and of those how many take the flow tables (``bt_compile.flow``) and how
many the general event machine, the choice ``mjx_world.evaluate`` makes per row.

The flow path runs each bucket through ``bt_compile.flow.run_lanes`` with ``--lanes`` slots (default
``flow.auto_lanes`` of the bucket's episodes, ``lanes`` in the output; 0: every episode at once, the plain
``vmap``): random trees give episodes of very different lengths (most end after a few leaf calls, a few loop to
``--max-ticks``), and the slots are refilled as episodes end instead of every lane waiting for the longest.

``--cost`` adds, per bucket and path, what XLA says of the compiled runner: ``cost_analysis()``'s flops and bytes
accessed per lane (XLA counts each loop body once, so per lane per iteration plus the episode's prefix), and the
compiled HLO's instruction count, fusions and while loops (``cost`` in the output). For a time per fusion, run
the compiled call under ``jax.profiler.trace(DIR, create_perfetto_trace=True)`` and sum the trace's events by
name: the fusion names are those of ``compiled.as_text()``.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import sys
import time

import jax
import numpy as np

from bt_compile import flow as flow_mod
from bt_compile import interpreter, pipeline, program, randtree, scripted
from bt_compile import status as st
from bt_compile.nodes import Kind

_KINDS = {"A": Kind.ACTION, "C": Kind.CONDITION, "R": Kind.STATEFUL_ACTION}
#: per leaf kind: the statuses its scripts draw from (BT.CPP forbids RUNNING from sync actions)
_ALPHABET = {Kind.ACTION: (st.SUCCESS, st.FAILURE), Kind.CONDITION: (st.SUCCESS, st.FAILURE),
             Kind.STATEFUL_ACTION: (st.RUNNING, st.RUNNING, st.SUCCESS, st.FAILURE)}


def build(n_trees: int, n_instances: int, *, seed: int = 0, max_nodes: int = 16, script_len: int = 4,
          flow: bool = False):
    """Random programs and per-instance scripted leaf states, grouped by bucket.

    Returns ``{bucket: (programs [S_b], ScriptState [S_b, M])}`` with numpy-backed states. ``flow``: trees of
    the flow class (drawn until ``n_trees`` of them compile to flow tables).
    """
    rng = np.random.default_rng(seed)
    groups: dict[int, tuple[list, list]] = {}
    t = draws = 0
    while t < n_trees:
        case = randtree.random_case(seed * 1_000_003 + draws, max_nodes=max_nodes, flow=flow)
        draws += 1
        prog, info = program.compile_with_info(
            case.root, resolve_leaf=lambda n: (_KINDS[n.id], 0), host=True)
        if flow and flow_mod.compile_flow(prog) is None:
            continue
        t += 1
        n = info.bucket
        script = np.full((n_instances, n, script_len), st.SUCCESS, np.int32)
        length = np.zeros((n_instances, n), np.int32)
        for i in info.leaves:
            alphabet = np.asarray(_ALPHABET[Kind(info.kinds[i])], np.int32)
            script[:, i, :] = alphabet[rng.integers(len(alphabet), size=(n_instances, script_len))]
            length[:, i] = rng.integers(1, script_len + 1, size=n_instances)
        state = scripted.ScriptState(script=script, length=length, cursor=np.zeros((n_instances, n), np.int32))
        progs, states = groups.setdefault(n, ([], []))
        progs.append(prog)
        states.append(state)
    out = {}
    for bucket, (progs, states) in groups.items():
        stacked = scripted.ScriptState(**{f: np.stack([getattr(s, f) for s in states])
                                          for f in ("script", "length", "cursor")})
        out[bucket] = (program.stack(progs), stacked)
    return out


def measure(n_trees: int = 64, n_instances: int = 1024, *, max_ticks: int = 100, mode: str = "exactly_once",
            seed: int = 0, max_nodes: int = 16, repeats: int = 3, flow: bool = False, cost: bool = False,
            lanes: int | None = -1) -> dict:
    """Compile and run every bucket; the run time is the best of ``repeats`` runs (summed over buckets).
    ``cost``: also XLA's cost analysis and HLO counts of every bucket's executable (``cost_of``). ``lanes``: the
    flow path's slots (``bt_compile.flow.run_lanes``; -1 = ``flow.auto_lanes`` of the bucket's episodes, None =
    all episodes at once)."""
    groups = build(n_trees, n_instances, seed=seed, max_nodes=max_nodes, flow=flow)
    base = {"trees": n_trees, "instances": n_instances, "episodes": n_trees * n_instances, "mode": mode,
            "max_ticks": max_ticks, "buckets": sorted(groups)}
    device = f"{jax.devices()[0].platform} ({platform.processor() or platform.machine()})"
    if not flow:
        out, _ = _measure(groups, "general", n_trees * n_instances, max_ticks=max_ticks, mode=mode, seed=seed,
                          repeats=repeats, cost=cost)
        return {**base, **out, "device": device}
    gen, want = _measure(groups, "general", n_trees * n_instances, max_ticks=max_ticks, mode=mode, seed=seed,
                         repeats=repeats, cost=cost)
    fl, got = _measure(groups, "flow", n_trees * n_instances, max_ticks=max_ticks, mode=mode, seed=seed,
                       repeats=repeats, cost=cost, lanes=lanes)
    agree = all(np.array_equal(a, b) for a, b in zip(want, got))
    return {**base, "flow": fl, "general": gen, "flow_over_general": fl["leaf_ticks_per_s"] / gen["leaf_ticks_per_s"],
            "agree": agree, "device": device}


def xla_cost(compiled) -> dict:
    """``compiled.cost_analysis()`` as one dict (older jax: one dict per computation, the first taken)."""
    ca = compiled.cost_analysis()
    if isinstance(ca, (list, tuple)):
        ca = ca[0] if ca else {}
    return dict(ca or {})


def hlo_opcodes(compiled) -> list[str]:
    """The opcode of every instruction of the optimized HLO (``fusion``, ``while``, ``select``, ...)."""
    return re.findall(r"^\s+(?:ROOT )?%\S+ = .*?([a-z][\w-]*)\(", compiled.as_text(), flags=re.M)  # first `word(`


def cost_of(compiled, lanes: int) -> dict:
    """XLA's view of one compiled runner over ``lanes`` lanes: ``cost_analysis()`` per lane (each loop body counted
    once) and the optimized HLO's instruction, fusion and while-loop counts."""
    ca, ops = xla_cost(compiled), hlo_opcodes(compiled)
    return {"bytes_accessed_per_lane": round(float(ca.get("bytes accessed", 0.0)) / lanes, 1),
            "flops_per_lane": round(float(ca.get("flops", 0.0)) / lanes, 1), "hlo_instructions": len(ops),
            "fusions": ops.count("fusion"), "whiles": ops.count("while"), "selects": ops.count("select")}


def _measure(groups, path: str, episodes: int, *, max_ticks, mode, seed, repeats, cost=False, lanes=None):
    wake = interpreter.mode_wake(mode)
    compile_s = run_s = run_cpu_s = 0.0
    ticks = micro = leaf_calls = 0
    statuses = np.zeros(6, np.int64)
    seen = []
    costs, slots = {}, {}
    for bucket, (progs, states) in sorted(groups.items()):
        s = progs.kind.shape[0]
        keys = jax.random.split(jax.random.key(seed), s * states.script.shape[1]).reshape(s, -1)
        states = jax.tree_util.tree_map(jax.numpy.asarray, states)
        if path == "flow":
            c = flow_mod.auto_lanes(s * states.script.shape[1]) if lanes == -1 else lanes
            fn = flow_mod.runner(scripted.leaf_fn, batch="pm", lanes=c)
            slots[str(bucket)] = c
        else:
            fn = interpreter.runner(scripted.leaf_fn, batch="pm")
        if path == "flow":
            host = jax.tree_util.tree_map(np.asarray, progs)
            tables = flow_mod.stack([flow_mod.compile_flow(jax.tree_util.tree_map(lambda x, i=i: x[i], host))
                                     for i in range(s)])
            args = (progs, tables, states, keys, max_ticks, wake, False)
        else:
            args = (progs, states, keys, max_ticks, wake, False)
        t0 = time.perf_counter()
        compiled = fn.lower(*args).compile()
        compile_s += time.perf_counter() - t0
        if cost:
            costs[str(bucket)] = cost_of(compiled, s * states.script.shape[1])
        best, best_cpu = float("inf"), float("inf")
        for _ in range(max(1, repeats)):
            t0, c0 = time.perf_counter(), time.process_time()
            res = jax.block_until_ready(compiled(*args))
            best, best_cpu = min(best, time.perf_counter() - t0), min(best_cpu, time.process_time() - c0)
        if path == "flow":
            res = res[0]
        run_s += best
        run_cpu_s += best_cpu
        ticks += int(np.sum(res.ticks))
        micro += int(np.sum(res.micro_ticks))
        leaf_calls += int(np.sum(res.leaf_calls))
        statuses += np.bincount(np.asarray(res.status).ravel(), minlength=6)[:6]
        seen += [np.asarray(getattr(res, f)) for f in ("status", "ticks", "micro_ticks", "leaf_calls")]
    out = {"compile_s": round(compile_s, 3), "run_s": round(run_s, 4), "run_cpu_s": round(run_cpu_s, 4),
           "ticks": ticks, "micro_ticks": micro, "leaf_ticks": leaf_calls,
           "ticks_per_s": round(ticks / run_s), "leaf_ticks_per_s": round(leaf_calls / run_s),
           "episodes_per_s": round(episodes / run_s),
           "final_status": {st.NAMES[i]: int(c) for i, c in enumerate(statuses) if c}}
    if path == "flow":
        out["lanes"] = slots
    if cost:
        out["cost"] = costs
    return out, seen


THESIS_CORPUS = "bench/thesis/data/thesis_outputs.jsonl"


def corpus_paths(path: str) -> dict:
    """Which interpreter each model output of the JSONL corpus ``path`` runs on (see the module docstring)."""
    counts = {"records": 0, "no_program": 0, "flow": 0, "general": 0}
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            if not line.strip():
                continue
            rec = json.loads(line)
            counts["records"] += 1
            text = rec.get("output") or rec.get("bt_xml") or ""
            comp = pipeline.compile_output(text)
            if comp.program is None:
                counts["no_program"] += 1
            else:
                counts["flow" if flow_mod.flow_ok(comp.program) else "general"] += 1
    ran = counts["flow"] + counts["general"]
    return {"path": path, **counts, "flow_fraction": round(counts["flow"] / ran, 4) if ran else None}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bt_compile.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--trees", type=int, default=64, help="S random trees")
    ap.add_argument("--instances", type=int, default=1024, help="M instances per tree")
    ap.add_argument("--max-ticks", type=int, default=100)
    ap.add_argument("--mode", choices=("exactly_once", "tick_once"), default="exactly_once")
    ap.add_argument("--max-nodes", type=int, default=16, help="tree size bound (16 = one bucket)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--flow", action="store_true", help="flow-class trees on both interpreters (see above)")
    ap.add_argument("--cost", action="store_true", help="XLA cost analysis and HLO counts per bucket (see above)")
    ap.add_argument("--lanes", type=int, default=-1, help="flow path: episodes run at once per bucket "
                    "(bt_compile.flow.run_lanes; -1: flow.auto_lanes, 0: all of them)")
    ap.add_argument("--corpus", default=THESIS_CORPUS, help="JSONL of model outputs: which path each takes "
                    "(skipped where the file is absent; \"\" skips it)")
    a = ap.parse_args(argv)
    out = measure(a.trees, a.instances, max_ticks=a.max_ticks, mode=a.mode, seed=a.seed, max_nodes=a.max_nodes,
                  repeats=a.repeats, flow=a.flow, cost=a.cost, lanes=a.lanes or None)
    if a.corpus and os.path.isfile(a.corpus):
        out["corpus"] = corpus_paths(a.corpus)
    sys.stdout.write(json.dumps(out) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
