"""The interpreter's wake-up bound ends an episode (``ERR_WAKE_LIMIT``) instead of running on.

``RetryUntilSuccessful num_attempts="-1"`` over a failing leaf wakes the tree after every attempt; BT.CPP's
``tickOnce`` loops on such a tree forever. In ``tick_once`` mode the interpreter allows ``max_wake`` extra
micro-ticks within one tick and then ends the episode (root RUNNING, ``ERR_WAKE_LIMIT``): one tick, ``max_wake + 1``
leaf calls, where it used to run ``max_ticks`` such ticks. ``exactly_once`` has no wake-ups (one micro-tick per
tick), so there the tick bound is the one exhausted; a finite retry within the wake bound still completes.
"""
import functools

import jax
import numpy as np
import pytest

from bt_compile import interpreter, program, scripted, status as st
from bt_compile.nodes import Kind
from bt_compile.parse import parse


def _case(body, script):
    xml = f'<root BTCPP_format="4"><BehaviorTree ID="Main">{body}</BehaviorTree></root>'
    prog, info = program.compile_with_info(parse(xml).doc.trees[0].root, resolve_leaf=lambda n: (Kind.ACTION, 0))
    return prog, scripted.make_state(info, script, by="name")


@functools.lru_cache(maxsize=None)
def _run(max_wake):
    return jax.jit(functools.partial(interpreter.run, leaf_fn=scripted.leaf_fn, max_ticks=50, mode="tick_once",
                                     max_wake=max_wake))


@pytest.mark.timeout(300)
def test_endless_retry_ends_at_the_wake_bound():
    prog, state = _case('<RetryUntilSuccessful num_attempts="-1"><A name="a"/></RetryUntilSuccessful>', {"a": "F" * 400})
    r = _run(8)(prog, state, jax.random.key(0))
    assert int(r.error) == interpreter.ERR_WAKE_LIMIT and interpreter.ERROR_NAMES[int(r.error)] == "wake_limit"
    assert int(r.status) == st.RUNNING and int(r.ticks) == 1 and int(r.leaf_calls) == 9 and int(r.micro_ticks) == 9
    # exactly_once (max_wake 0): no wake-ups, one attempt per tick until the tick bound
    r0 = _run(0)(prog, state, jax.random.key(0))
    assert int(r0.error) == 0 and int(r0.status) == st.RUNNING and int(r0.ticks) == 50 and int(r0.leaf_calls) == 50


@pytest.mark.timeout(300)
def test_finite_retry_within_the_bound_completes():
    prog, state = _case('<RetryUntilSuccessful num_attempts="5"><A name="a"/></RetryUntilSuccessful>', {"a": "FFFFS"})
    r = _run(8)(prog, state, jax.random.key(0))
    assert int(r.error) == 0 and int(r.status) == st.SUCCESS and int(r.ticks) == 1 and int(r.leaf_calls) == 5
    prog, state = _case('<RetryUntilSuccessful num_attempts="5"><A name="a"/></RetryUntilSuccessful>', {"a": "F" * 9})
    r = _run(8)(prog, state, jax.random.key(0))
    assert int(r.error) == 0 and int(r.status) == st.FAILURE and int(r.leaf_calls) == 5
    assert np.asarray(r.tree.status).shape == (prog.size,)
