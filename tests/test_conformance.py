"""Conformance of the world, in the manner of pgx's API test: every primitive x profile x a seeded sample of
activities gives the same result eagerly, under ``jit`` and under ``vmap``, and finished episodes are
absorbing (ticking a finished episode further changes nothing)."""
from __future__ import annotations

import random

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bench.thesis.tasks import THESIS15_ACTIVITIES
from bt_compile import status as S
from mjx_world import episodes as E
from mjx_world.generator import make_generator
from mjx_world.primitives import NO_NOISE, PRIMITIVES, compile_tables, statics_from_task, step_with
from mjx_world.profiles import PROFILES
from mjx_world.task import load_task

ACTIVITIES = tuple(random.Random(12).sample(THESIS15_ACTIVITIES, 3))
M = 4  # instances per activity
EAGER_STEPS = 6
STEP = jax.jit(step_with)
VSTEP = jax.jit(jax.vmap(step_with, in_axes=(0, None, None, 0, None, None, None)))


def _equal(a, b) -> bool:
    """Equal pytrees: ints and bools exactly, floats to 1e-5 (XLA may fuse float ops differently)."""
    def eq(x, y):
        x, y = np.asarray(x), np.asarray(y)
        return np.allclose(x, y, atol=1e-5) if x.dtype.kind == "f" else np.array_equal(x, y)
    return all(eq(x, y) for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


@pytest.fixture(scope="module", params=ACTIVITIES)
def world(request):
    task = load_task(request.param)
    gen = make_generator(task)
    keys = jax.random.split(jax.random.PRNGKey(7), M)
    return task, statics_from_task(task), jax.vmap(gen)(keys)


def _plan(task, seed: int) -> list[tuple[int, int]]:
    """Every primitive once (and an unknown leaf id), shuffled, each on a random object of the task."""
    rng = random.Random(seed)
    objects = [i for i, n in enumerate(task.object_names) if n]
    ids = list(range(len(PRIMITIVES))) + [-1]
    rng.shuffle(ids)
    return [(p, rng.choice(objects + [-1])) for p in ids]


@pytest.mark.parametrize("profile", PROFILES)
def test_every_primitive_is_the_same_eagerly_under_jit_and_under_vmap(world, profile):
    task, st, batch = world
    tb, probs = compile_tables(profile), NO_NOISE.table()
    singles = [jax.tree_util.tree_map(lambda x, i=i: x[i], batch) for i in range(M)]
    keys = jax.random.split(jax.random.PRNGKey(3), M)
    eager_state = singles[0]
    for n, (prim, obj) in enumerate(_plan(task, seed=len(task.object_names))):
        pid, args = jnp.asarray(prim, jnp.int32), jnp.asarray([obj, -1], jnp.int32)
        batch, vstatus, vcode = VSTEP(batch, pid, args, keys, st, tb, probs)
        if n < EAGER_STEPS:  # op by op is slow: the first steps of the plan only
            with jax.disable_jit():
                eager = step_with(eager_state, pid, args, keys[0], st, tb, probs)
        for i in range(M):
            j_state, j_status, j_code = STEP(singles[i], pid, args, keys[i], st, tb, probs)
            assert _equal(j_state, jax.tree_util.tree_map(lambda x: x[i], batch)), (prim, i, "jit vs vmap")
            assert (int(j_status), int(j_code)) == (int(vstatus[i]), int(vcode[i])), (prim, i)
            if i == 0 and n < EAGER_STEPS:
                assert _equal(eager[0], j_state) and int(eager[1]) == int(j_status), (prim, "eager vs jit")
                assert int(eager[2]) == int(j_code), (prim, "eager vs jit")
            singles[i] = j_state
        if n < EAGER_STEPS:
            eager_state = eager[0]


def _tree(task) -> str:
    """A tree over the task's first objects that finishes (success or failure) within a few ticks."""
    names = [n for n in task.object_names if n and not n.startswith("agent")][:2]
    leaves = "".join(f'<Action ID="NAVIGATE_TO" obj="{n}"/><Action ID="GRASP" obj="{n}"/>' for n in names)
    return (f'<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T"><Sequence>{leaves}'
            f'<Action ID="RELEASE"/></Sequence></BehaviorTree></root>')


@pytest.mark.slow  # 2-5 min on a loaded 2-core CPU (two runner compiles per profile)
@pytest.mark.parametrize("profile", PROFILES)
def test_finished_episodes_are_absorbing(world, profile):
    """An episode that ended at tick t ends the same way, with the same world, when the limit allows more."""
    task, _, instances = world
    sample = E.compile_sample(_tree(task), task, profile=profile, is_xml=True)
    assert sample.runnable
    programs = E.stack_samples([sample])
    key = jax.random.PRNGKey(5)
    short = E.run_episodes(programs, instances, key, task=task, profile=profile, max_ticks=20)
    long = E.run_episodes(programs, instances, key, task=task, profile=profile, max_ticks=200)
    finished = np.asarray(short.status) != S.RUNNING
    assert finished.all()
    for field in ("status", "goal_satisfied", "ticks", "fail_primitive", "fail_code", "n_actions"):
        assert np.array_equal(np.asarray(getattr(short, field)), np.asarray(getattr(long, field))), field
    assert _equal(short.final, long.final)
