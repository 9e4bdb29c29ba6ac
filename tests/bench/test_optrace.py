"""bench.optrace: per-op exclusive times of a compiled executable, with the type each op writes."""
import jax
import jax.numpy as jnp

from bench.optrace import _exclusive, device_events, hlo_shapes, op_times, thread_busy


def test_exclusive_time_subtracts_nested_events():
    ev = [{"ph": "X", "name": "loop", "ts": 0, "dur": 10, "pid": 1, "tid": 1},
          {"ph": "X", "name": "a", "ts": 1, "dur": 3, "pid": 1, "tid": 1},
          {"ph": "X", "name": "b", "ts": 5, "dur": 4, "pid": 1, "tid": 1},
          {"ph": "X", "name": "a", "ts": 0, "dur": 2, "pid": 1, "tid": 2}]
    excl, count = _exclusive(ev)
    assert excl == {"loop": 3, "a": 5, "b": 4} and count["a"] == 2


def test_thread_busy_counts_nested_and_overlapping_events_once():
    ev = [{"ph": "M", "name": "thread_name", "pid": 1, "tid": 1, "args": {"name": "stream 7"}},
          {"ph": "M", "name": "process_name", "pid": 1, "args": {"name": "/device:GPU:0"}},
          {"ph": "X", "name": "k", "ts": 0, "dur": 10, "pid": 1, "tid": 1},
          {"ph": "X", "name": "n", "ts": 2, "dur": 3, "pid": 1, "tid": 1},      # nested: no time of its own
          {"ph": "X", "name": "o", "ts": 8, "dur": 6, "pid": 1, "tid": 1},      # overlaps: 4 more
          {"ph": "X", "name": "g", "ts": 20, "dur": 2, "pid": 1, "tid": 1},     # after a gap
          {"ph": "X", "name": "h", "ts": 0, "dur": 5, "pid": 2, "tid": 3}]
    rows = thread_busy(ev, runs=2)
    assert rows[0] == {"process": "/device:GPU:0", "thread": "stream 7", "busy_us": 8.0, "events": 2.0}
    assert rows[1]["busy_us"] == 2.5 and rows[1]["thread"] == ""


def test_op_times_names_the_ops_of_a_loop():
    def f(x):
        return jax.lax.fori_loop(0, 50, lambda i, y: jnp.sin(y) * 1.5 + y[::-1], x)
    x = jnp.ones((256, 128))
    compiled = jax.jit(f).lower(x).compile()
    shapes = hlo_shapes(compiled.as_text())
    assert any(t.startswith("f32[256,128]") for t, _ in shapes.values())
    out = op_times(compiled, (x,), runs=2, top=10)
    assert out["ops"] and out["total_us"] > 0
    assert all(r["us"] >= 0 and r["calls"] > 0 for r in out["ops"])
    assert any(r["type"].startswith("f32[256,128]") for r in out["ops"])
    assert out["threads"] and out["threads"][0]["busy_us"] > 0


def test_device_events_keep_only_the_accelerators_streams():
    """A GPU trace has the kernels on the device's streams and their launch events, of the same names, on host
    threads: ``device_events`` keeps the first only (``op_times``' ``device_ops``)."""
    meta = lambda pid, name: {"ph": "M", "name": "process_name", "pid": pid, "args": {"name": name}}
    ev = lambda pid, name, ts, dur: {"ph": "X", "pid": pid, "tid": 1, "name": name, "ts": ts, "dur": dur}
    events = [meta(1, "/host:CPU"), meta(2, "/device:GPU:0"), meta(3, "/device:CPU:0"),
              ev(1, "loop_or_fusion", 0, 5), ev(2, "loop_or_fusion", 2, 40), ev(3, "x", 0, 1)]
    dev = device_events(events)
    assert [(e["pid"], e["dur"]) for e in dev if e["ph"] == "X"] == [(2, 40)]
    excl, count = _exclusive(dev)
    assert excl["loop_or_fusion"] == 40 and count["loop_or_fusion"] == 1
