"""Where a compiled executable's time goes, op by op: ``bench.profile --trace`` (and the GPU figures script).

:func:`op_times` runs a compiled JAX executable under ``jax.profiler.trace`` (a Perfetto trace), then sums each
event's *exclusive* time (its duration less that of the events nested in it on the same thread) per name over
the runs. On CPU the events are XLA's thunks (fusions, copies, loops), on GPU the kernels and their launch
events. :func:`hlo_shapes` reads each instruction's result type from the compiled HLO text, so a row says
what the op writes (``u32[256,13,32,1]``: the whole relation array of 256 lanes).

Profiling adds a fixed cost per event (~1 us on CPU), which inflates ops that run many times on little data;
the ranking of the large ops is what this is for. On a shared machine other processes' load makes single
events long: compare runs made back to back.
"""
from __future__ import annotations

import collections
import glob
import gzip
import json
import os
import re
import tempfile

import jax

_INSTR = re.compile(r"^\s+(?:ROOT )?%([\w.\-]+) = (\S+?(?:\{[^}]*\})?) ([\w\-]+)\(", re.M)
_SKIP = ("$", "ThunkExecutor", "PjitFunction", "PjRt", "ParseArguments", "CommonPjRt")


def hlo_shapes(hlo_text: str) -> dict:
    """``{instruction name: (result type, opcode)}`` of every instruction in the HLO text."""
    return {m.group(1): (m.group(2), m.group(3)) for m in _INSTR.finditer(hlo_text)}


def _exclusive(events) -> tuple[collections.Counter, collections.Counter]:
    by_thread = collections.defaultdict(list)
    for e in events:
        if e.get("ph") == "X":
            by_thread[(e.get("pid"), e.get("tid"))].append(e)
    excl, count = collections.Counter(), collections.Counter()
    for es in by_thread.values():
        es.sort(key=lambda e: (e["ts"], -e.get("dur", 0)))
        stack = []
        for e in es:
            ts, dur = e["ts"], e.get("dur", 0)
            while stack and stack[-1][0] + stack[-1][1] <= ts:
                stack.pop()
            if stack:
                excl[stack[-1][2]] -= dur
            excl[e["name"]] += dur
            count[e["name"]] += 1
            stack.append((ts, dur, e["name"]))
    return excl, count


def op_times(compiled, args, *, runs: int = 3, top: int = 30, log_dir: str | None = None) -> dict:
    """Profile ``compiled(*args)`` ``runs`` times: ``{"total_us", "ops": [{name, us, calls, type, opcode}]}``
    per run (exclusive microseconds, largest first, ``top`` rows; profiler bookkeeping left out); on a GPU also
    ``device_ops`` / ``device_total_us``, the kernels alone. The trace goes to ``log_dir`` (or
    ``$BTBATCH_TRACE_DIR``, else a temporary folder)."""
    jax.block_until_ready(compiled(*args))                    # warm
    log_dir = log_dir or os.environ.get("BTBATCH_TRACE_DIR") or tempfile.mkdtemp(prefix="btbatch-trace-")
    with jax.profiler.trace(log_dir, create_perfetto_trace=True):
        for _ in range(runs):
            jax.block_until_ready(compiled(*args))
    files = sorted(glob.glob(os.path.join(log_dir, "**", "*.trace.json.gz"), recursive=True), key=os.path.getmtime)
    if not files:
        return {"total_us": None, "ops": [], "error": "the profiler wrote no trace"}
    with gzip.open(files[-1]) as f:
        events = json.load(f).get("traceEvents", [])
    shapes = hlo_shapes(compiled.as_text())

    def table(evs):
        excl, count = _exclusive(evs)
        rows = []
        for name, us in excl.items():
            if name.startswith(_SKIP):
                continue
            base = name.replace("end: ", "")
            ty, op = shapes.get(base, ("", ""))
            rows.append({"name": name, "us": us / runs, "calls": count[name] / runs, "type": ty, "opcode": op})
        rows.sort(key=lambda r: -r["us"])
        return rows

    rows = table(events)
    out = {"total_us": sum(r["us"] for r in rows), "ops": rows[:top], "runs": runs,
           "threads": thread_busy(events, runs)}
    # on a GPU the kernels alone (events of the device's streams; ``ops`` adds their host launch events)
    dev = device_events(events)
    if dev:
        drows = table(dev)
        out.update(device_total_us=sum(r["us"] for r in drows), device_ops=drows[:top])
    return out


def _process_names(events) -> dict:
    """pid -> the process's name in the trace's metadata (``/host:CPU``, ``/device:GPU:0`` ...)."""
    return {e.get("pid"): e.get("args", {}).get("name", "")
            for e in events if e.get("ph") == "M" and e.get("name") == "process_name"}


def device_events(events) -> list:
    """The events of an accelerator's processes (``/device:GPU:0`` ...: kernels, copies), without the host's."""
    procs = _process_names(events)
    is_dev = lambda n: n.startswith("/device:") and not n.startswith("/device:CPU")
    return [e for e in events if is_dev(procs.get(e.get("pid"), ""))]


def thread_busy(events, runs: int = 1) -> list[dict]:
    """Per thread (a host thread, or a GPU stream), the time covered by its events per run (``busy_us``: nested
    events counted once) and its name from the trace's metadata: a GPU stream's busy time over the run's wall
    time says whether the device or the host is what the loop waits on."""
    names = {(e.get("pid"), e.get("tid")): e.get("args", {}).get("name", "")
             for e in events if e.get("ph") == "M" and e.get("name") == "thread_name"}
    procs = _process_names(events)
    spans = collections.defaultdict(list)
    for e in events:
        if e.get("ph") == "X" and e.get("dur"):
            spans[(e.get("pid"), e.get("tid"))].append((e["ts"], e["ts"] + e["dur"]))
    out = []
    for k, iv in spans.items():
        iv.sort()
        busy, end = 0.0, None
        for a, b in iv:
            if end is None or a > end:
                busy += b - a
                end = b
            elif b > end:
                busy += b - end
                end = b
        out.append({"process": procs.get(k[0], ""), "thread": names.get(k, ""), "busy_us": busy / runs,
                    "events": len(iv) / runs})
    out.sort(key=lambda r: -r["busy_us"])
    return out[:8]
