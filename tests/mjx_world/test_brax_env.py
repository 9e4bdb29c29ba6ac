"""mjx_world.brax_env: the world as a brax.envs.Env, under jit, vmap and Brax's training wrappers."""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from brax.envs.base import Env
from brax.envs.wrappers import training

from bt_compile import status as S
from mjx_world import failures, primitives
from mjx_world.brax_env import BehaviorEnv, flatten_world, observation_layout
from mjx_world.generator import FAST_COMPILE
from mjx_world.goal import compile_goal
from mjx_world.predicates import BINARY, UNARY, UNARY_SLOT

RADIO = "radio_receiver.n.01_1"
N = 8



def fast_jit(fn):
    """jax.jit(fn) compiled per input shapes with cheap XLA options (compiles dominate this file's time)."""
    cache = {}

    def run(*args):
        key = str(jax.tree_util.tree_map(lambda x: (jnp.shape(x), jnp.result_type(x)), args))
        if key not in cache:
            cache[key] = jax.jit(fn).lower(*args).compile(compiler_options=FAST_COMPILE)
        return cache[key](*args)
    return run


@functools.lru_cache(maxsize=None)
def _env(**kw):
    """One compiled env per configuration (compiles dominate the run time: share them)."""
    kw.setdefault("randomize", False)
    kw.setdefault("max_steps", 100)
    env = BehaviorEnv("turning_on_radio", **kw)
    return (env, fast_jit(env.reset), fast_jit(env.step), fast_jit(jax.vmap(env.reset)),
            fast_jit(jax.vmap(env.step)))


def test_is_a_brax_env_with_documented_spaces():
    env, reset, *_ = _env()
    assert isinstance(env, Env)
    s = reset(jax.random.PRNGKey(0))
    assert s.obs.shape == (env.observation_size,) and s.obs.dtype == jnp.float32
    lay = observation_layout(env.capacity, len(BINARY), len(UNARY))
    w = env.world(s)
    np.testing.assert_array_equal(s.obs[lay["unary"]].reshape(len(UNARY), -1), np.asarray(w.unary, np.float32))
    np.testing.assert_array_equal(s.obs[lay["present"]], np.asarray(w.present, np.float32))
    assert env.action_size == 2 and env.n_actions == len(primitives.PRIMITIVES) * env.capacity
    flat = int(env.encode_action("TOGGLE_ON", RADIO)[0]) * env.capacity + env.task.slot(RADIO)
    np.testing.assert_array_equal(env.decode_flat(flat), env.encode_action("TOGGLE_ON", RADIO))


def test_scripted_episode_rewards_goal_terms_and_absorbs():
    """NAVIGATE_TO + TOGGLE_ON the radio: reward = goal terms newly satisfied (judged by compile_goal),
    then done, and a done state is absorbing."""
    env, reset, step, *_ = _env()
    goal = compile_goal(env.task)
    s = reset(jax.random.PRNGKey(0))
    assert float(s.done) == 0 and not bool(goal(env.world(s))[0])
    total = 0.0
    for prim in ("NAVIGATE_TO", "TOGGLE_ON"):
        s = step(s, env.encode_action(prim, RADIO))
        assert int(s.info["status"]) == S.SUCCESS, (prim, failures.name(int(s.info["failure"])))
        total += float(s.reward)
    sat, terms = goal(env.world(s))
    assert bool(sat) and total == float(terms.sum()) == 1.0 and float(s.done) == 1.0
    assert bool(env.world(s).unary[UNARY_SLOT["toggled_on"], env.task.slot(RADIO)])
    again = step(s, env.encode_action("TOGGLE_OFF", RADIO))
    assert float(again.reward) == 0.0 and float(again.done) == 1.0
    np.testing.assert_array_equal(np.asarray(again.obs), np.asarray(s.obs))


def test_failed_action_reports_its_reason():
    env, reset, step, *_ = _env()
    s = step(reset(jax.random.PRNGKey(0)), jnp.array([primitives.PRIMITIVE_ID["OPEN"], env.task.slot(RADIO)]))
    assert int(s.info["status"]) == S.FAILURE and float(s.metrics["action_failed"]) == 1.0
    assert failures.name(int(s.info["failure"])) != "none" and float(s.reward) == 0.0
    bad = step(reset(jax.random.PRNGKey(0)), jnp.array([999, 0]))
    assert int(bad.info["failure"]) == failures.UNKNOWN_PRIMITIVE


def test_vmap_equals_per_instance_jit():
    """vmap(step) over N envs equals jit(step) of each (reset is the generator: tests/mjx_world/test_generator.py)."""
    env, reset, step, vreset, vstep = _env()
    keys = jax.random.split(jax.random.PRNGKey(3), N)
    bs = vreset(keys)
    acts = jnp.stack([env.encode_action("NAVIGATE_TO" if k % 2 else "TOGGLE_ON", RADIO) for k in range(N)])
    bs2 = vstep(bs, acts)
    for k in (0, 3, N - 1):
        one = step(reset(keys[k]), acts[k])
        for x, y in zip(jax.tree_util.tree_leaves(one), jax.tree_util.tree_leaves(bs2)):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y)[k])
    # obs is the flattened world
    np.testing.assert_array_equal(np.asarray(bs.obs[2]), np.asarray(flatten_world(
        jax.tree_util.tree_map(lambda x: x[2], env.world(bs)))))


def test_brax_training_wrappers_truncate_and_auto_reset():
    """training.wrap = VmapWrapper + EpisodeWrapper + AutoResetWrapper: a useless action runs the episode
    to its length (truncation), solving it resets the world to the episode's first state."""
    env, *_ = _env()
    w = training.wrap(env, episode_length=3, action_repeat=1)
    reset, step = fast_jit(w.reset), fast_jit(w.step)
    s0 = reset(jax.random.split(jax.random.PRNGKey(0), 2))
    wait = jnp.stack([env.encode_action("NAVIGATE_TO", RADIO), env.encode_action("TOGGLE_ON", RADIO)])
    s = step(s0, wait)
    np.testing.assert_array_equal(np.asarray(s.done), [0.0, 1.0])       # env 1 solved in one step
    np.testing.assert_array_equal(np.asarray(s.reward), [0.0, 1.0])
    toggled = np.asarray(env.world(s).unary[:, UNARY_SLOT["toggled_on"], env.task.slot(RADIO)])
    assert not toggled[1]                                                 # auto-reset restored the start
    for _ in range(2):
        s = step(s, jnp.stack([env.encode_action("NAVIGATE_TO", RADIO)] * 2))
    assert float(s.done[0]) == 1.0 and float(s.info["truncation"][0]) == 1.0
    assert int(env.world(s).agent_near[0]) == -1          # truncated: auto-reset undid NAVIGATE_TO


def test_action_failure_noise_per_primitive():
    """NoiseConfig: TOGGLE_ON fails half the time (code ``noise``); no noise, never."""
    noisy = primitives.NoiseConfig(per_primitive=(("TOGGLE_ON", 0.5),))
    env, _, _, vreset, vstep = _env(noise=noisy)
    m = 64
    bs = vreset(jax.random.split(jax.random.PRNGKey(5), m))
    bs = vstep(bs, jnp.tile(env.encode_action("TOGGLE_ON", RADIO), (m, 1)))
    failed = np.asarray(bs.metrics["action_failed"])
    assert 0.25 < failed.mean() < 0.75
    assert (np.asarray(bs.info["failure"])[failed > 0] == failures.NOISE).all()
    np.testing.assert_array_equal(np.asarray(bs.reward), 1.0 - failed)
