"""Where the suite's time goes: JAX's trace, lowering and XLA backend-compile seconds per test (opt-in plugin).

    python -m pytest -p tests.compile_stats -n0 -s tests/...          # a table of the 40 costliest tests at the end
    BTBATCH_COMPILE_STATS=DIR python -m pytest -p tests.compile_stats  # each xdist worker writes DIR/<worker>.json

The seconds come from JAX's own monitoring events (``/jax/core/compile/*_duration``), summed by the test that
was running (its setup included); ``<collect>`` is module imports. docs/measurements.md has what it showed."""
from __future__ import annotations

import collections
import json
import os
from pathlib import Path

from jax._src import monitoring

_EVENTS = {"/jax/core/compile/jaxpr_trace_duration": "trace",
           "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
           "/jax/core/compile/backend_compile_duration": "backend"}
_current = ["<collect>"]
_seconds: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)


def _listen(event: str, duration: float, **_) -> None:
    name = _EVENTS.get(event)
    if name:
        _seconds[_current[0]][name] += duration


monitoring.register_event_duration_secs_listener(_listen)


def pytest_runtest_setup(item) -> None:
    _current[0] = item.nodeid


def pytest_sessionfinish(session) -> None:
    total = collections.Counter()
    for c in _seconds.values():
        total.update(c)
    out = os.environ.get("BTBATCH_COMPILE_STATS")
    if out:
        Path(out).mkdir(parents=True, exist_ok=True)
        worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
        Path(out, f"{worker}.json").write_text(json.dumps({"total": total, "tests": _seconds}, indent=1))
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return                                   # a worker's output is not shown: the JSON files have it
    rows = sorted(_seconds.items(), key=lambda kv: -sum(kv[1].values()))
    print("\ncompile seconds per test:  trace   lower  backend")
    for nodeid, c in rows[:40]:
        print(f"  {c['trace']:7.1f} {c['lower']:7.1f} {c['backend']:8.1f}  {nodeid}")
    print(f"  {total['trace']:7.1f} {total['lower']:7.1f} {total['backend']:8.1f}  total")
