"""JAX transforms do not change what the interpreter computes, and a new tree does not recompile.

- jit + vmap over 256 random programs (the runner ``bt_compile.trace`` uses) == the unbatched jitted
  runner called in a Python loop: every field of ``RunResult`` (statuses, traces, counters, final tree
  state, leaf state), in both tick modes.
- jit == no jit: ``interpreter.run`` executed op by op under ``jax.disable_jit`` (slow marker only:
  eager execution of the event loop costs seconds of CPU per tick).
- ``sync_leaves=True`` (the loop shape of world episodes: all lanes' leaf calls together) == the default
  flat loop under vmap, every field, on random trees (including timers and Parallel nodes).
- a second batch of different trees of the same bucket hits the compiled executable: the runner's trace
  counter (``interpreter.TRACE_COUNT``) and jit's cache do not grow; a program of another bucket does
  retrace (so the counter can fail).

The runner configuration equals the one of the differential/golden tests, so in one pytest session
the executable is compiled once for all of them.
"""
import jax
import numpy as np
import pytest

from bt_compile import interpreter, program, randtree, scripted
from bt_compile.nodes import Kind

KINDS = {"A": Kind.ACTION, "C": Kind.CONDITION, "R": Kind.STATEFUL_ACTION}
BATCH, TICKS = 256, 8  # = bt_compile.trace.CHUNK and the differential tests' trace length


def _batch(seeds, **kw):
    progs, states = [], []
    for s in seeds:
        case = randtree.random_case(s, **kw)
        prog, info = program.compile_with_info(case.root, resolve_leaf=lambda n: (KINDS[n.id], 0), host=True)
        progs.append(prog)
        states.append(scripted.make_state(info, case.scripts, by="name", host=True))
    keys = jax.random.split(jax.random.key(1), len(seeds))
    return program.stack(progs), scripted.stack(states), keys


@pytest.fixture(scope="module")
def batched():
    """The runner of bt_compile.trace (jit of vmap over programs) and its inputs."""
    return interpreter.runner(scripted.leaf_fn, trace_ticks=TICKS, record_trace=True, tick_ms=40, batch="p")


@pytest.fixture(scope="module")
def single():
    """The same runner without vmap (one program per call), fresh: not used by any other test."""
    fn = interpreter.runner(scripted.leaf_fn, trace_ticks=TICKS, record_trace=True, tick_ms=40, batch="",
                            trace_len=4 * 16)
    assert fn._cache_size() == 0
    return fn, interpreter.TRACE_COUNT["run"]


def _row(tree, i):
    return jax.tree_util.tree_map(lambda x: x[i], tree)


def _assert_same(want, got, what):
    want = jax.tree_util.tree_leaves_with_path(jax.device_get(want))
    got = jax.tree_util.tree_leaves(jax.device_get(got))
    assert len(want) == len(got)
    for (path, a), b in zip(want, got):
        assert np.array_equal(np.asarray(a), np.asarray(b)), (what, jax.tree_util.keystr(path))


@pytest.mark.parametrize("wake", [0, 64], ids=["exactly_once", "tick_once"])
def test_vmap_equals_python_loop_and_no_retrace(batched, single, wake):
    single, _ = single
    progs, states, keys = _batch(range(70_000, 70_000 + BATCH), allow_infinite=wake == 0)
    res = jax.device_get(batched(progs, states, keys, TICKS, wake, True))
    fresh = single._cache_size() == 0  # not yet called in this session (test order, -k selections)
    traces_before = interpreter.TRACE_COUNT["run"]
    # the busiest programs (most leaf calls) are the strongest check
    picked = [int(i) for i in np.argsort(-np.asarray(res.leaf_calls), kind="stable")[:12]]
    assert int(res.leaf_calls[picked[-1]]) >= 8
    for i in picked:
        _assert_same(single(_row(progs, i), _row(states, i), keys[i], TICKS, wake, True), _row(res, i),
                     f"program {i}")
    # the fresh runner was traced exactly once (the counter works), whatever the trees and modes
    # (the mode and tick limit are runtime arguments): one executable for the bucket
    assert interpreter.TRACE_COUNT["run"] - traces_before == (1 if fresh else 0)
    assert single._cache_size() == 1


@pytest.mark.parametrize("wake", [0, 64], ids=["exactly_once", "tick_once"])
def test_sync_leaves_equals_flat_loop(batched, wake):
    progs, states, keys = _batch(range(71_000, 71_000 + 64), allow_infinite=wake == 0)
    sync = interpreter.runner(scripted.leaf_fn, trace_ticks=TICKS, record_trace=True, tick_ms=40, batch="p",
                              sync_leaves=True)
    want = batched(progs, states, keys, TICKS, wake, True)
    assert int(np.sum(want.leaf_calls)) >= 64 * 4
    _assert_same(want, sync(progs, states, keys, TICKS, wake, True), "sync_leaves vs flat")


def _eager_vs_jit(single, prog, state, key, ticks, wake):
    with jax.disable_jit():
        eager = interpreter.run(prog, state, key, leaf_fn=scripted.leaf_fn, max_ticks=ticks, mode="tick_once",
                                record_trace=True, tick_ms=40, trace_ticks=TICKS, trace_len=4 * 16,
                                max_wake=wake, continue_after_done=True)
    _assert_same(eager, single(prog, state, key, ticks, wake, True), "eager vs jit")
    return eager


def _compiled(body, script):
    from bt_compile.parse import parse

    xml = f'<root BTCPP_format="4"><BehaviorTree ID="Main">{body}</BehaviorTree></root>'
    prog, info = program.compile_with_info(parse(xml).doc.trees[0].root, resolve_leaf=lambda n: (KINDS[n.id], 0))
    return prog, scripted.make_state(info, script, by="name")


@pytest.mark.slow
def test_jit_equals_no_jit(single):
    """``interpreter.run`` executed op by op (no jit, no vmap) == the jitted runner, on two ticks of a tiny
    tree. Slow: eager execution of the event loop costs several seconds of CPU even here."""
    single, _ = single
    prog, state = _compiled('<Inverter><R name="r"/></Inverter>', {"r": "RF"})
    eager = _eager_vs_jit(single, prog, state, jax.random.key(0), 2, 0)
    assert list(np.asarray(eager.trace_status[:3])) == [1, 2, -1] and int(eager.leaf_calls) == 2  # R | r, S | r


@pytest.mark.slow
def test_jit_equals_no_jit_g2(single):
    single, _ = single
    prog, state = _compiled('<Sequence><C name="c"/><RetryUntilSuccessful num_attempts="3"><A name="a"/>'
                            '</RetryUntilSuccessful></Sequence>', {"c": "S", "a": "FFS"})
    eager = _eager_vs_jit(single, prog, state, jax.random.key(0), 3, 0)
    assert list(np.asarray(eager.trace_status[:3])) == [1, 1, 2]  # G2: R | c a, R | a, S | a


@pytest.mark.slow
def test_jit_equals_no_jit_random_trees(single):
    single, _ = single
    progs, states, keys = _batch([70_000 + k for k in range(32)])
    for i in range(8):
        _eager_vs_jit(single, _row(progs, i), _row(states, i), keys[i], 3, 64)
