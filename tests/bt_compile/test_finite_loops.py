"""Finite loops are exact in ``tick_once``: all N attempts of a RetryUntilSuccessful / Repeat in one tick, as BT.CPP.

A loop decorator over a synchronous child yields (wakes the tree) after every attempt, so ``N`` attempts take
``N - 1`` wake-ups inside one ``tickOnce``. The interpreters used to stop at ``max_wake`` (64) wake-ups with
``ERR_WAKE_LIMIT``; now a program without unbounded parts gets every wake-up it can need
(``bt_compile.machine.wake``). Each case runs on BT.CPP (behaviortreepy), the general interpreter and, where
the tree is in its class, the flow interpreter: same root status and ordered leaf calls at every tick.
Unbounded trees (``-1``, a yielding node under a reactive node) keep the ``max_wake`` bound.
"""
import functools

import jax
import numpy as np
import pytest

from bt_compile import flow, interpreter, program, randtree, scripted
from bt_compile import status as st
from bt_compile.machine import wake
from bt_compile.nodes import Kind
from bt_compile.parse import parse

from btcpp_harness import Harness

TICKS = 3
L = 512  # leaf calls per tick in the trace
W = 128  # script width (one shape: one compilation)
_KINDS = {"A": Kind.ACTION, "C": Kind.CONDITION, "R": Kind.STATEFUL_ACTION}

CASES = [  # (body, scripts)
    ('<RetryUntilSuccessful num_attempts="100"><A name="a"/></RetryUntilSuccessful>', {"a": "F" * 99 + "S"}),
    ('<RetryUntilSuccessful num_attempts="100"><A name="a"/></RetryUntilSuccessful>', {"a": "F"}),
    ('<Repeat num_cycles="80"><A name="a"/></Repeat>', {"a": "S"}),
    ('<Repeat num_cycles="80"><A name="a"/></Repeat>', {"a": "S" * 70 + "F"}),
    ('<Sequence><C name="c"/><RetryUntilSuccessful num_attempts="70"><A name="a"/></RetryUntilSuccessful>'
     '<A name="b"/></Sequence>', {"a": "F" * 69 + "S", "c": "S", "b": "S"}),
    ('<RetryUntilSuccessful num_attempts="12"><RetryUntilSuccessful num_attempts="9"><A name="a"/>'
     '</RetryUntilSuccessful></RetryUntilSuccessful>', {"a": "F"}),
    ('<Fallback><Repeat num_cycles="90"><Inverter><A name="a"/></Inverter></Repeat><A name="b"/></Fallback>',
     {"a": "F", "b": "S"}),
    ('<Repeat num_cycles="40"><AsyncSequence><A name="a"/><A name="b"/></AsyncSequence></Repeat>',
     {"a": "S", "b": "S"}),
    ('<Repeat num_cycles="30"><SequenceWithMemory><A name="a"/><C name="c"/><A name="b"/></SequenceWithMemory>'
     '</Repeat>', {"a": "S", "b": "S", "c": "S"}),
    ('<Parallel success_count="2" failure_count="1"><RetryUntilSuccessful num_attempts="75"><A name="a"/>'
     '</RetryUntilSuccessful><R name="r"/></Parallel>', {"a": "F" * 74 + "S", "r": "RS"}),
]


def _compile(body):
    xml = f'<root BTCPP_format="4"><BehaviorTree ID="Main">{body}</BehaviorTree></root>'
    prog, info = program.compile_with_info(parse(xml).doc.trees[0].root, resolve_leaf=lambda n: (_KINDS[n.id], 0),
                                           host=True)
    return xml, prog, info


@functools.lru_cache(maxsize=None)
def _general():
    return jax.jit(functools.partial(interpreter.run, leaf_fn=scripted.leaf_fn, max_ticks=TICKS, mode="tick_once",
                                     record_trace=True, trace_len=L, continue_after_done=True))


@functools.lru_cache(maxsize=None)
def _flow():
    return jax.jit(functools.partial(flow.run, leaf_fn=scripted.leaf_fn, max_ticks=TICKS, max_wake=64,
                                     continue_after_done=True, record_trace=True, trace_len=L))


def _rows(res, info):
    res = jax.device_get(res)
    out = []
    for t in range(int(res.ticks)):
        n = int(res.trace_count[t])
        assert n <= L
        out.append((st.NAMES[int(res.trace_status[t])], [info.names[int(i)] for i in res.trace_ticked[t, :n]]))
    return out


@pytest.mark.parametrize("body,script", CASES, ids=[f"case{i}" for i in range(len(CASES))])
def test_finite_loop_matches_btcpp(body, script):
    xml, prog, info = _compile(body)
    state = scripted.make_state(info, script, by="name", width=W)
    theirs = Harness({"A": "action", "C": "condition", "R": "stateful"}).run(xml, script, TICKS, mode="tick_once")
    assert any(len(calls) > 65 for _, calls in theirs)  # beyond the old bound of 64 wake-ups
    res = _general()(prog, state, jax.random.key(0))
    assert int(res.error) == 0
    assert _rows(res, info) == theirs
    table = flow.compile_flow(prog)
    if table is not None:
        fres, _ = _flow()(prog, table, state, jax.random.key(0))
        assert int(fres.error) == 0 and _rows(fres, info) == theirs


def test_wake_bound_per_program():
    """``W`` of machine/wake.py for a few shapes (-1: unbounded); unbounded trees keep ``max_wake``."""
    def bound(body):
        _, prog, _ = _compile(body)
        return int(prog.wake_bound)

    assert bound('<Sequence><A name="a"/><A name="b"/></Sequence>') == 1
    assert bound('<RetryUntilSuccessful num_attempts="100"><A name="a"/></RetryUntilSuccessful>') == 100
    assert bound('<RetryUntilSuccessful num_attempts="12"><RetryUntilSuccessful num_attempts="9"><A name="a"/>'
                 '</RetryUntilSuccessful></RetryUntilSuccessful>') == 1 + 11 + 12 * 8
    assert bound('<RetryUntilSuccessful num_attempts="-1"><A name="a"/></RetryUntilSuccessful>') == -1
    assert bound('<ReactiveSequence><C name="c"/><RetryUntilSuccessful num_attempts="3"><A name="a"/>'
                 '</RetryUntilSuccessful></ReactiveSequence>') == -1
    assert bound('<KeepRunningUntilFailure><RetryUntilSuccessful num_attempts="3"><A name="a"/>'
                 '</RetryUntilSuccessful></KeepRunningUntilFailure>') == -1
    assert bound('<Repeat num_cycles="1000000"><Repeat num_cycles="1000000"><A name="a"/></Repeat></Repeat>') \
        == wake.WAKE_CEIL == 1024


def _reference_bound(prog) -> int:
    """``W`` straight from the module docstring's formula, with each node's ancestors walked explicitly."""
    kind, parent, lim = np.asarray(prog.kind), np.asarray(prog.parent), np.asarray(prog.param)[:, 0]
    nch, n = np.asarray(prog.n_children), int(prog.n_nodes)
    loops = {int(Kind.RETRY), int(Kind.REPEAT)}
    seqs = {int(Kind.SEQUENCE_WITH_MEMORY), int(Kind.ASYNC_SEQUENCE), int(Kind.ASYNC_FALLBACK)}
    reticks = {int(Kind.REACTIVE_SEQUENCE), int(Kind.REACTIVE_FALLBACK), int(Kind.WHILE_DO_ELSE),
               int(Kind.KEEP_RUNNING_UNTIL_FAILURE)}
    total, unbounded = 1, any(int(kind[i]) in loops and lim[i] < 0 for i in range(n))
    for i in range(n):
        k = int(kind[i])
        y = max(int(lim[i]) - 1, 0) if k in loops else max(int(nch[i]) - 1, 0) if k in seqs else 0
        above, a = [], int(parent[i])
        while a >= 0:
            above.append(a)
            a = int(parent[a])
        unbounded |= y > 0 and any(int(kind[a]) in reticks for a in above)
        total += y * int(np.prod([max(int(lim[a]), 0) for a in above if int(kind[a]) in loops]))
    return -1 if unbounded else min(total, wake.WAKE_CEIL)


def test_wake_bound_of_random_trees():
    """The host-side bound stored in every compiled program equals the formula on 300 random trees."""
    for seed in range(300):
        case = randtree.random_case(seed, max_nodes=24)
        prog = program.compile_tree(case.root, resolve_leaf=lambda n: (_KINDS[n.id], 0))
        assert int(prog.wake_bound) == _reference_bound(prog), seed


def test_unbounded_finite_loop_keeps_the_bound():
    """A finite retry under a ReactiveSequence counts as unbounded (BT.CPP may re-tick it without end there):
    it still ends at ``max_wake`` wake-ups with ``ERR_WAKE_LIMIT``, a classified tick limit, as before."""
    _, prog, info = _compile('<ReactiveSequence><C name="c"/><RetryUntilSuccessful num_attempts="100"><A name="a"/>'
                             '</RetryUntilSuccessful></ReactiveSequence>')
    res = _general()(prog, scripted.make_state(info, {"a": "F", "c": "S"}, by="name", width=W), jax.random.key(0))
    assert int(res.error) == interpreter.ERR_WAKE_LIMIT and int(res.status) == st.RUNNING
    assert int(res.ticks) == 1 and int(res.micro_ticks) == 65
    assert np.asarray(res.trace_count)[0] == 130  # c and a in each of the 65 micro-ticks
