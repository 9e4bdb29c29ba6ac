"""Conformance of the world, in the manner of pgx's API test: every primitive x profile x a seeded sample of
activities gives the same result eagerly, under ``jit`` and under ``vmap``, and finished episodes are
absorbing (ticking a finished episode further changes nothing; ``-m slow``)."""
from __future__ import annotations

import random

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bench.thesis.tasks import THESIS15_ACTIVITIES
from bt_compile import status as S
from mjx_world import episodes as E, evaluate as V
from mjx_world.generator import canonical_state, make_generator
from mjx_world.primitives import NO_NOISE, PRIMITIVES, compile_tables, statics_from_task, step_with
from mjx_world.profiles import PROFILES
from mjx_world.task import load_task

ACTIVITIES = tuple(random.Random(12).sample(THESIS15_ACTIVITIES, 3))
M = 4  # lanes per activity: the same instance, a different object argument in each lane
#: one compiled step for every activity and profile: tables are arguments, worlds padded to one capacity
STEP = jax.jit(step_with)
VSTEP = jax.jit(jax.vmap(step_with, in_axes=(0, None, 0, 0, None, None, None)))
LEAF_IDS = list(range(len(PRIMITIVES))) + [-1]   # every primitive and an unknown leaf id


def _equal(a, b) -> bool:
    """Equal pytrees: ints and bools exactly, floats to 1e-5 (XLA may fuse float ops differently)."""
    def eq(x, y):
        x, y = np.asarray(x), np.asarray(y)
        return np.allclose(x, y, atol=1e-5) if x.dtype.kind == "f" else np.array_equal(x, y)
    return all(eq(x, y) for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)))


@pytest.fixture(scope="module")
def worlds():
    tasks = [load_task(a) for a in ACTIVITIES]
    cap = max(V.capacity_bucket(t.capacity) for t in tasks)
    return [(t, statics_from_task(t).padded(cap), V.pad_state(canonical_state(t), cap)) for t in tasks]


def _plan(task, seed: int) -> list[tuple[int, np.ndarray]]:
    """Every leaf id once, shuffled, each lane on its own random object of the task (or none)."""
    rng = random.Random(seed)
    objects = [i for i, n in enumerate(task.object_names) if n] + [-1]
    ids = list(LEAF_IDS)
    rng.shuffle(ids)
    return [(p, np.array([[rng.choice(objects), -1] for _ in range(M)], np.int32)) for p in ids]


@pytest.mark.parametrize("profile", PROFILES)
def test_every_primitive_is_the_same_eagerly_under_jit_and_under_vmap(worlds, profile):
    """Each primitive's plan step runs under jit per lane and under jit(vmap) over the lanes; op by op (no
    jit) it runs once per primitive and profile, spread over the activities (eager execution is slow)."""
    tb, probs = compile_tables(profile), NO_NOISE.table()
    cells = len(worlds) * len(PROFILES)
    for a, (task, st, state) in enumerate(worlds):
        batch = jax.tree_util.tree_map(lambda x: jnp.stack([x] * M), state)
        singles = [state] * M
        keys = jax.random.split(jax.random.PRNGKey(a), M)
        for prim, args in _plan(task, seed=a):
            pid, jargs = jnp.asarray(prim, jnp.int32), jnp.asarray(args)
            eager = None
            if LEAF_IDS.index(prim) % cells == a * len(PROFILES) + PROFILES.index(profile):
                with jax.disable_jit():
                    eager = step_with(singles[0], pid, jargs[0], keys[0], st, tb, probs)
            batch, vstatus, vcode = VSTEP(batch, pid, jargs, keys, st, tb, probs)
            for i in range(M):
                j_state, j_status, j_code = STEP(singles[i], pid, jargs[i], keys[i], st, tb, probs)
                assert _equal(j_state, jax.tree_util.tree_map(lambda x: x[i], batch)), (prim, i, "jit vs vmap")
                assert (int(j_status), int(j_code)) == (int(vstatus[i]), int(vcode[i])), (prim, i)
                if eager is not None and i == 0:
                    assert _equal(eager[0], j_state), (prim, "eager vs jit")
                    assert (int(eager[1]), int(eager[2])) == (int(j_status), int(j_code)), (prim, "eager vs jit")
                singles[i] = j_state


def _tree(task) -> str:
    """A tree over the task's first objects that finishes (success or failure) within a few ticks."""
    names = [n for n in task.object_names if n and not n.startswith("agent")][:2]
    leaves = "".join(f'<Action ID="NAVIGATE_TO" obj="{n}"/><Action ID="GRASP" obj="{n}"/>' for n in names)
    return (f'<root BTCPP_format="4" main_tree_to_execute="T"><BehaviorTree ID="T"><Sequence>{leaves}'
            f'<Action ID="RELEASE"/></Sequence></BehaviorTree></root>')


@pytest.mark.slow  # two runner compiles (max_ticks is static): minutes on a loaded 2-core CPU
@pytest.mark.parametrize("profile", PROFILES)
def test_finished_episodes_are_absorbing(profile):
    """Episodes that ended within 20 ticks end the same way, with the same world, when 200 are allowed."""
    for activity in ACTIVITIES:
        task = load_task(activity)
        instances = jax.vmap(make_generator(task))(jax.random.split(jax.random.PRNGKey(7), M))
        sample = E.compile_sample(_tree(task), task, profile=profile, is_xml=True)
        assert sample.runnable
        programs = E.stack_samples([sample])
        key = jax.random.PRNGKey(5)
        short, short_final = V.evaluate(programs, task, instances, key, profile=profile, max_ticks=20, chunk=8,
                                        final=True)
        long, long_final = V.evaluate(programs, task, instances, key, profile=profile, max_ticks=200, chunk=8,
                                      final=True)
        assert (np.asarray(short.status) != S.RUNNING).all()
        for field in ("status", "goal_satisfied", "ticks", "fail_primitive", "fail_code", "n_actions"):
            assert np.array_equal(np.asarray(getattr(short, field)), np.asarray(getattr(long, field))), field
        assert _equal(short_final, long_final)
