"""Shared helpers of the world tests."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bt_compile import status as S


def run_both(activity, plan, profile="strict", *, succeed=True):
    """Run ``plan`` ((primitive name, object slot), ...) from ``activity``'s canonical init in the JAX world
    and in the reference world; both must give the same status, code and relations after every step (and,
    with ``succeed``, succeed). Returns (task, JAX states after each step, the reference world)."""
    from mjx_world.generator import canonical_state
    from mjx_world.primitives import PRIMITIVES, compile_tables, statics_from_task, step_with
    from mjx_world.reference import ReferenceWorld
    from mjx_world.task import load_task

    task = load_task(activity)
    st, s = statics_from_task(task), canonical_state(task)
    tb = compile_tables(profile)
    step = jax.jit(lambda s, p, a: step_with(s, p, a, jax.random.PRNGKey(0), st, tb, jnp.zeros(len(PRIMITIVES))))
    w = ReferenceWorld(task, profile, s)
    states = []
    for name, obj in plan:
        s, status, code = step(s, jnp.int32(PRIMITIVES.index(name)), jnp.array([obj, -1], jnp.int32))
        assert (int(status), int(code)) == w.step(name, (obj, -1)), (name, obj)
        assert not succeed or int(status) == S.SUCCESS, (activity, name, obj, int(code))
        assert np.array_equal(np.asarray(s.binary), w.binary), (name, obj)
        assert np.array_equal(np.asarray(s.unary), w.unary) and np.array_equal(np.asarray(s.clock), w.clock)
        states.append(s)
    return task, states, w


@pytest.fixture
def both_worlds():
    return run_both
