"""bt_compile.flow (host transition tables for synchronous trees) == the general interpreter, field by field.

- random trees of the flow class (every flow node type, Retry/Repeat -1, loop decorators nested in loop
  decorators, sync actions and conditions with S/F scripts), both tick modes, with and without
  ``continue_after_done``: root status, ticks, micro-ticks, leaf calls, error, the final leaf state and the
  whole trace equal the general interpreter's (``RunResult.tree`` is not kept by the flow path);
- a leaf whose result and state are drawn from its PRNG key: the flow path passes every leaf call the same key;
- ``flow.run_lanes`` (a queue of slots refilled as episodes end) == the batch run, iteration counts included;
- ``compile_flow`` refuses trees outside the class (Parallel, timers, stateful actions, memory sequences,
  a loop decorator under a reactive node) and they keep running on the general interpreter;
- the evaluator (``mjx_world.evaluate``) on the world: ``path="auto"`` (flow rows), ``"general"`` and a mixed batch give identical
  EpisodeResults.

The general runner has the configuration of tests/bt_compile/test_interpreter_transforms.py (compiled once per session).
"""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bt_compile import flow, interpreter, platform, program, randtree, scripted
from bt_compile.nodes import Kind
from bt_compile.parse import parse
from tests.conftest import GROCERIES_PLAN

KINDS = {"A": Kind.ACTION, "C": Kind.CONDITION, "R": Kind.STATEFUL_ACTION}
TICKS = 8
FIELDS = ("status", "ticks", "micro_ticks", "leaf_calls", "error", "trace_status", "trace_ticked", "trace_count")


def _cases(seeds, max_nodes=16):
    progs, states, tables = [], [], []
    for s in seeds:
        case = randtree.random_case(s, flow=True, max_nodes=max_nodes)
        prog, info = program.compile_with_info(case.root, resolve_leaf=lambda n: (KINDS[n.id], 0), host=True,
                                               bucket=16)
        table = flow.compile_flow(prog)
        if table is None:
            continue
        progs.append(prog)
        tables.append(table)
        states.append(scripted.make_state(info, case.scripts, by="name", host=True))
    return program.stack(progs), scripted.stack(states), flow.stack(tables)


def _same(want, got, what):
    for f in FIELDS + ("leaf_state",):
        a = jax.tree_util.tree_leaves(jax.device_get(getattr(want, f)))
        b = jax.tree_util.tree_leaves(jax.device_get(getattr(got, f)))
        assert len(a) == len(b)
        for x, y in zip(a, b):
            bad = np.nonzero(np.any((np.asarray(x) != np.asarray(y)).reshape(len(x), -1), axis=1))[0]
            assert bad.size == 0, (what, f, bad[:5])


@pytest.fixture(scope="module")
def general():
    return interpreter.runner(scripted.leaf_fn, trace_ticks=TICKS, record_trace=True, tick_ms=40, batch="p")


@pytest.fixture(scope="module")
def cases():
    progs, states, tables = _cases(range(90_000, 90_000 + 256))
    assert progs.kind.shape[0] >= 150          # most flow-class draws compile to tables
    kinds = set(np.asarray(progs.kind).ravel().tolist())
    assert {Kind.RETRY, Kind.REPEAT, Kind.KEEP_RUNNING_UNTIL_FAILURE, Kind.REACTIVE_SEQUENCE,
            Kind.WHILE_DO_ELSE, Kind.IF_THEN_ELSE} <= kinds
    keys = jax.random.split(jax.random.key(7), progs.kind.shape[0])
    return progs, states, tables, keys


@pytest.mark.parametrize("wake", [0, 64], ids=["exactly_once", "tick_once"])
@pytest.mark.parametrize("again", [False, True], ids=["stop", "continue_after_done"])
def test_flow_equals_general(general, cases, wake, again):
    progs, states, tables, keys = cases
    fl = flow.runner(scripted.leaf_fn, trace_ticks=TICKS, record_trace=True, batch="p")
    want = general(progs, states, keys, TICKS, wake, again)
    got, iters = fl(progs, tables, states, keys, TICKS, wake, again)
    assert int(np.sum(want.leaf_calls)) >= 400
    # loop decorators yield: extra micro-ticks in tick_once, whole ticks (up to the limit) in exactly_once
    assert int(np.max(want.micro_ticks)) > TICKS if wake else int(np.max(want.ticks)) == TICKS
    _same(want, got, "flow vs general")
    assert int(np.min(iters)) >= 1


def _keyed_leaf(state, node, primitive, args, key):
    """Result and state drawn from the key: any difference in the keys of leaf calls shows."""
    bits = jax.random.bits(key, dtype=jnp.uint32)
    return state.at[node].add((bits % 1000).astype(jnp.int32)), jnp.where(bits % 3 == 0, 3, 2).astype(jnp.int32)


def test_flow_leaf_keys_equal_general(cases):
    progs, _, tables, keys = cases
    states = jnp.zeros((progs.kind.shape[0], 16), jnp.int32)
    gen = interpreter.runner(_keyed_leaf, trace_ticks=TICKS, record_trace=True, tick_ms=40, batch="p")
    fl = flow.runner(_keyed_leaf, trace_ticks=TICKS, record_trace=True, batch="p")
    want = gen(progs, states, keys, TICKS, 64, True)
    got, _ = fl(progs, tables, states, keys, TICKS, 64, True)
    _same(want, got, "keyed leaves")


class _GatedLeaf:
    """The keyed leaf with the optional ``key_needed`` protocol (an unbatched bool[] at run time)."""

    def __init__(self, need):
        self.need = need

    def __call__(self, *a):
        return _keyed_leaf(*a)

    def key_needed(self):
        return jnp.asarray(self.need)


def test_flow_key_needed(cases):
    """A leaf that needs its key gets the same keys as without the protocol; one that says it needs none gets no
    derived keys (the results change: this leaf does read the key it is given)."""
    progs, _, tables, keys = cases
    states = jnp.zeros((progs.kind.shape[0], 16), jnp.int32)
    run = lambda leaf: flow.runner(leaf, trace_ticks=TICKS, record_trace=True, batch="p")(
        progs, tables, states, keys, TICKS, 64, True)[0]
    want = run(_keyed_leaf)
    _same(want, run(_GatedLeaf(True)), "key_needed true")
    assert not np.array_equal(np.asarray(want.leaf_state), np.asarray(run(_GatedLeaf(False)).leaf_state))


@pytest.mark.parametrize("leaf", [_keyed_leaf, _GatedLeaf(False)], ids=["keyed", "no_key"])
def test_flow_platform_variants(cases, leaf):
    """The leaf keys' derivation on CPU (loops that skip lanes with nothing due) and on the other platforms
    (straight-line code, ``bt_compile.platform.by_platform``): both give every leaf call the same key, so every
    field, the trace, the leaf state and the iteration counts agree; each variant is forced on this CPU."""
    progs, _, tables, keys = cases
    states = jnp.zeros((progs.kind.shape[0], 16), jnp.int32)

    def run(variant):
        with platform.forced(variant):
            fn = jax.jit(jax.vmap(lambda p, t, s, k: flow.run(p, t, s, k, leaf_fn=leaf, max_ticks=TICKS, max_wake=64,
                                                              continue_after_done=True, record_trace=True,
                                                              trace_ticks=TICKS)))
            return fn(progs, tables, states, keys)

    want, want_iters = run("cpu")
    got, iters = run("default")
    _same(want, got, "cpu vs default")
    assert np.array_equal(np.asarray(want_iters), np.asarray(iters))
    assert int(np.sum(want.leaf_calls)) >= 400


def test_world_leaf_needs_key_only_with_noise():
    from mjx_world import evaluate as V
    from mjx_world.leaf import make_world_leaf
    from mjx_world.primitives import NoiseConfig
    from mjx_world.task import load_task

    task = load_task("carrying_in_groceries")
    assert not bool(make_world_leaf(V.make_context(task)).key_needed())
    assert bool(make_world_leaf(V.make_context(task, noise=NoiseConfig(prob=0.3))).key_needed())


@pytest.mark.parametrize("leaf,lanes,refill,wake,again", [
    ("scripted", 37, 1, 0, False), ("keyed", 16, 4, 64, True), ("keyed", 64, 2, 0, False)])
def test_flow_lanes_equal_flow(cases, leaf, lanes, refill, wake, again):
    """``run_lanes``' queue of slots (episodes refilled as others end) gives every episode what the batch run gives
    it, keys, traces, leaf states and iteration counts included."""
    progs, states, tables, keys = cases
    fn = scripted.leaf_fn if leaf == "scripted" else _keyed_leaf
    if leaf == "keyed":
        states = jnp.zeros((progs.kind.shape[0], 16), jnp.int32)
    plain = flow.runner(fn, trace_ticks=TICKS, record_trace=True, batch="p")
    queued = flow.runner(fn, trace_ticks=TICKS, record_trace=True, batch="p", lanes=lanes, refill=refill)
    want, want_iters = plain(progs, tables, states, keys, TICKS, wake, again)
    got, iters = queued(progs, tables, states, keys, TICKS, wake, again)
    _same(want, got, f"lanes={lanes}")
    np.testing.assert_array_equal(np.asarray(want_iters), np.asarray(iters))
    assert len(set(np.asarray(iters).tolist())) > 3       # episodes of different lengths share the slots


def test_flow_lanes_zero_ticks(cases):
    """Episodes that are over before their first tick (``max_ticks`` 0) still get their results written."""
    progs, states, tables, keys = cases
    plain = flow.runner(scripted.leaf_fn, trace_ticks=TICKS, record_trace=True, batch="p")
    queued = flow.runner(scripted.leaf_fn, trace_ticks=TICKS, record_trace=True, batch="p", lanes=37, refill=1)
    want, _ = plain(progs, tables, states, keys, 0, 0, False)
    got, iters = queued(progs, tables, states, keys, 0, 0, False)
    _same(want, got, "max_ticks 0")
    assert int(np.max(iters)) == 0


def _prog(body):
    xml = f'<root BTCPP_format="4"><BehaviorTree ID="Main">{body}</BehaviorTree></root>'
    return program.compile_with_info(parse(xml).doc.trees[0].root, resolve_leaf=lambda n: (KINDS[n.id], 0),
                                     host=True)[0]


@pytest.mark.parametrize("body", [
    '<Parallel><A name="a"/><A name="b"/></Parallel>',
    '<Timeout msec="40"><A name="a"/></Timeout>',
    '<Sequence><R name="r"/></Sequence>',
    '<SequenceWithMemory><A name="a"/></SequenceWithMemory>',
    '<ReactiveSequence><C name="c"/><RetryUntilSuccessful num_attempts="2"><A name="a"/></RetryUntilSuccessful>'
    '</ReactiveSequence>',
    '<RunOnce><A name="a"/></RunOnce>',
])
def test_outside_the_class(body):
    assert flow.compile_flow(_prog(body)) is None and not flow.flow_ok(_prog(body))


def test_sequence_table():
    """A Sequence of three actions: each leaf's success moves to the next (2 events later), the last one's
    ends the tick (the root returns in the event after it); any failure returns FAILURE at the root."""
    t = flow.compile_flow(_prog('<Sequence><A name="a"/><A name="b"/><A name="c"/></Sequence>'))
    assert tuple(t.first) == (flow.LEAF, 1, 0, 1)
    assert tuple(t.up[1, 0]) == (flow.LEAF, 2, 0, 1) and tuple(t.up[2, 0]) == (flow.LEAF, 3, 0, 1)
    assert tuple(t.up[3, 0])[:3] == (flow.ROOT, 0, 2) and tuple(t.up[2, 1])[:3] == (flow.ROOT, 0, 3)


PARALLEL = """<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"><Sequence>
  <Parallel success_count="1"><Action ID="OPEN" obj="car"/><Action ID="NAVIGATE_TO" obj="sack"/></Parallel>
  <Action ID="GRASP" obj="sack"/></Sequence></BehaviorTree></root>"""


def test_evaluator_paths_agree():
    """World episodes: the planner's three variants on the flow path (auto) == the general interpreter, and a
    batch mixing them with a Parallel tree (general rows) == the general path, every Verdict field and the final worlds
    (root status, ticks, first/last failure, n_actions, final worlds, goal)."""
    from bench.planner import VARIANTS, to_xml
    from bt_compile.program import stack
    from mjx_world import episodes as E, evaluate as V
    from mjx_world.generator import sample_instances
    from mjx_world.primitives import NoiseConfig
    from mjx_world.task import load_task

    task = load_task("carrying_in_groceries")
    xmls = [to_xml(list(GROCERIES_PLAN), v) for v in VARIANTS] + [PARALLEL]   # the planner's plan, written out
    # the BT.CPP dialect keeps the Parallel (the thesis executor's dialect rewrites it into a Sequence)
    progs = [E.compile_sample(x, task, is_xml=True, profile="strict" if x is PARALLEL else "omnigibson"
                              ).compiled.program for x in xmls]
    assert [flow.flow_ok(jax.tree_util.tree_map(np.asarray, p)) for p in progs] == [True] * len(VARIANTS) + [False]
    inst = sample_instances(task, jax.random.PRNGKey(0), 6)
    noise = NoiseConfig(prob=0.3)                     # failures, retries and keyed noise draws on every path
    key = jax.random.PRNGKey(4)

    def run(batch, path):
        v, final = V.evaluate(stack(batch), task, inst, key, path=path, noise=noise, chunk=16, final=True)
        return v, final

    def same(a, b):
        for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
            assert np.array_equal(x, y)

    want = run(progs, "general")
    same(want, run(progs, "auto"))
    same(jax.tree_util.tree_map(lambda x: x[:len(VARIANTS)], want), run(progs[:len(VARIANTS)], "flow"))
    want = want[0]
    assert int(np.sum(want.n_actions)) > 0 and len(set(np.asarray(want.fail_code).ravel().tolist())) > 1
    with pytest.raises(ValueError):
        run(progs, "flow")
