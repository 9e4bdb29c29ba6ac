"""A BEHAVIOR-1K activity as a ``brax.envs.Env`` ("Brax is the world's interface").

``BehaviorEnv(activity)`` drives the same symbolic world the benchmark runs: ``reset(rng)`` samples an
instance with ``mjx_world.generator`` (only the generator touches randomness), ``step(state, action)``
applies one primitive through ``mjx_world.primitives.make_step`` (the profile table, noise included) and
scores the goal with ``mjx_world.goal.compile_goal``.

* **action**: ``int32[2] = (primitive id, object slot)``; primitive ids are ``bt_compile.library.PRIMITIVES``
  indices, slots index ``task.object_names``. Float actions are rounded (so a policy head can emit them);
  a slot outside ``[0, O)`` is passed on as -1 (absent argument); an unknown primitive id fails as the
  world's ``unknown_primitive``. :meth:`BehaviorEnv.encode_action` / :meth:`decode_flat` map to and from one
  flat discrete index ``primitive * O + slot`` for categorical policies.
* **observation**: the flattened symbolic state, float32[``observation_size``] (:func:`flatten_world`).
  The robot-camera image is available off the hot path with :meth:`BehaviorEnv.render_image`.
* **reward**: goal terms newly satisfied minus terms newly broken (so an episode's return is the net number
  of top-level goal conjuncts it achieved; toggling a term back and forth earns nothing).
* **done** (float32, Brax's convention): the goal is satisfied or ``max_steps`` primitives were applied.
  A done state is absorbing: stepping it again changes nothing and gives reward 0.
* **pipeline_state**: a :class:`WorldPipeline` holding the ``WorldState`` (with the goal terms and the step
  count). The world lives here, not in ``info``, because Brax's ``AutoResetWrapper`` restores only
  ``pipeline_state`` and ``obs`` on reset; :meth:`BehaviorEnv.world` reads it. ``info`` carries the PRNG key
  and the last primitive's ``status`` (bt_compile.status) and ``failure`` code (mjx_world.failures).
* **metrics**: ``goal_terms`` (satisfied count), ``success`` (goal satisfied), ``action_failed``.

Works under ``jit``, ``vmap`` and Brax's training wrappers (``VmapWrapper``, ``EpisodeWrapper``,
``AutoResetWrapper``, ``training.wrap``).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from brax.envs.base import Env, State

from bt_compile import status as S
from bt_compile.pytree import pytree_dataclass
from mjx_world import failures, primitives
from mjx_world import generator as gen
from mjx_world.goal import compile_goal
from mjx_world.predicates import BINARY, UNARY
from mjx_world.state import WorldState
from mjx_world.task import load_task

ARGS = 2    # argument vector length handed to the primitives (object first, -1 padding)


@pytree_dataclass
class WorldPipeline:
    """The env's dynamic world: everything an auto-reset must restore."""
    world: WorldState     # the symbolic world instance
    terms: jax.Array      # bool[T] goal terms satisfied in ``world``
    t: jax.Array          # int32[] primitives applied this episode


def flatten_world(world: WorldState) -> jax.Array:
    """float32[N]: present, binary, unary, room, pose, one-hot held / agent_near, agent_pos, agent_room.

    N = O + NB*O*O + NU*O + O + 3*O + 2*O + 3 + 1 for capacity O (see :func:`observation_layout`).
    """
    o = world.present.shape[-1]
    slots = jnp.arange(o)
    parts = [
        world.present, world.binary.reshape(-1), world.unary.reshape(-1), world.room, world.pose.reshape(-1),
        slots == world.held, slots == world.agent_near, world.agent_pos, world.agent_room[None],
    ]
    return jnp.concatenate([jnp.asarray(p, jnp.float32).reshape(-1) for p in parts])


def observation_layout(capacity: int, n_binary: int, n_unary: int) -> dict[str, slice]:
    """Field -> slice of :func:`flatten_world`'s vector (for policies that want structure back)."""
    sizes = [("present", capacity), ("binary", n_binary * capacity * capacity), ("unary", n_unary * capacity),
             ("room", capacity), ("pose", 3 * capacity), ("held", capacity), ("agent_near", capacity),
             ("agent_pos", 3), ("agent_room", 1)]
    out, start = {}, 0
    for name, n in sizes:
        out[name] = slice(start, start + n)
        start += n
    return out


def _select(pred, on_true, on_false):
    return jax.tree_util.tree_map(lambda a, b: jnp.where(pred, a, b), on_true, on_false)


class BehaviorEnv(Env):
    """One activity problem as a Brax environment (see the module docstring for the spaces)."""

    def __init__(self, task, *, problem: int = 0, profile: str = "omnigibson",
                 noise: primitives.NoiseConfig = primitives.NO_NOISE, max_steps: int = 64,
                 randomize: bool = True, world_step=None, goal_fn=None, generator=None):
        """``task``: an activity name or a ``TaskSpec``. ``randomize=False`` resets to the canonical instance.
        ``world_step(state, primitive, args, key) -> (state, status, code)``, ``goal_fn`` and
        ``generator(key) -> WorldState`` override the defaults from primitives / goal / generator."""
        self.task = load_task(task, problem) if isinstance(task, str) else task
        self.profile = profile
        self.max_steps = int(max_steps)
        self._world_step = world_step or primitives.make_step(
            primitives.statics_from_task(self.task), profile, noise)
        self._goal = goal_fn or compile_goal(self.task)
        if generator is not None:
            self._generator = generator
        elif randomize:
            self._generator = gen.make_generator(self.task)
        else:
            canonical = gen.canonical_state(self.task)
            self._generator = lambda key: canonical
        self.n_primitives = len(primitives.PRIMITIVES)
        self.capacity = int(self.task.capacity)

    # ------------------------------------------------------------------------------------ spaces
    @property
    def observation_size(self) -> int:
        o = self.capacity
        return o + len(BINARY) * o * o + len(UNARY) * o + o + 3 * o + 2 * o + 3 + 1

    @property
    def action_size(self) -> int:
        return 2

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def n_actions(self) -> int:
        """Size of the flat discrete action space of :meth:`decode_flat`."""
        return self.n_primitives * self.capacity

    def encode_action(self, primitive, slot) -> jax.Array:
        """int32[2] action from a primitive id (or name) and an object slot (or instance name)."""
        if isinstance(primitive, str):
            primitive = primitives.PRIMITIVE_ID[primitive]
        if isinstance(slot, str):
            slot = self.task.slot(slot)
        return jnp.asarray([primitive, slot], jnp.int32)

    def decode_flat(self, index) -> jax.Array:
        """int32[..., 2] action from a flat index ``primitive * O + slot`` (jittable)."""
        index = jnp.asarray(index, jnp.int32)
        return jnp.stack([index // self.capacity, index % self.capacity], axis=-1)

    @staticmethod
    def world(state: State) -> WorldState:
        """The ``WorldState`` inside an env state."""
        return state.pipeline_state.world

    # ------------------------------------------------------------------------------------ dynamics
    def reset(self, rng: jax.Array) -> State:
        rng, k_instance = jax.random.split(rng)
        world = self._generator(k_instance)
        satisfied, terms = self._goal(world)
        pipeline = WorldPipeline(world=world, terms=terms, t=jnp.zeros((), jnp.int32))
        metrics = {"goal_terms": jnp.sum(terms).astype(jnp.float32),
                   "success": satisfied.astype(jnp.float32), "action_failed": jnp.zeros((), jnp.float32)}
        info = {"rng": rng, "status": jnp.asarray(S.IDLE, jnp.int32),
                "failure": jnp.asarray(failures.NONE, jnp.int32)}
        return State(pipeline_state=pipeline, obs=flatten_world(world), reward=jnp.zeros((), jnp.float32),
                     done=satisfied.astype(jnp.float32), metrics=metrics, info=info)

    def _parse_action(self, action) -> tuple[jax.Array, jax.Array]:
        a = jnp.asarray(action)
        if jnp.issubdtype(a.dtype, jnp.floating):
            a = jnp.round(a)
        a = a.astype(jnp.int32)
        primitive, slot = a[0], a[1]
        slot = jnp.where((slot >= 0) & (slot < self.capacity), slot, -1)
        return primitive, jnp.concatenate([slot[None], jnp.full((ARGS - 1,), -1, jnp.int32)])

    def step(self, state: State, action: jax.Array) -> State:
        ps: WorldPipeline = state.pipeline_state
        primitive, args = self._parse_action(action)
        rng, key = jax.random.split(state.info["rng"])
        world, status, code = self._world_step(ps.world, primitive, args, key)
        satisfied, terms = self._goal(world)
        t = ps.t + 1
        reward = (jnp.sum(terms) - jnp.sum(ps.terms)).astype(jnp.float32)
        done = satisfied | (t >= self.max_steps)
        failed = (status == S.FAILURE).astype(jnp.float32)
        new = state.replace(
            pipeline_state=WorldPipeline(world=world, terms=terms, t=t), obs=flatten_world(world), reward=reward,
            done=done.astype(jnp.float32),
            metrics={"goal_terms": jnp.sum(terms).astype(jnp.float32), "success": satisfied.astype(jnp.float32),
                     "action_failed": failed},
            info={**state.info, "rng": rng, "status": status.astype(jnp.int32), "failure": code.astype(jnp.int32)},
        )
        # a finished episode is absorbing (pgx style): same state, no reward
        was_done = state.done > 0
        kept = state.replace(reward=jnp.zeros_like(state.reward), info={**state.info, "rng": rng})
        return _select(was_done, kept, new)

    # ------------------------------------------------------------------------------------ images
    def render_image(self, state: State, *, width: int = 320, height: int = 240, camera: str = "robot") -> np.ndarray:
        """uint8[H, W, 3] of an unbatched state's world (host-side, not jittable; see mjx_world.render)."""
        from mjx_world import render

        world = jax.tree_util.tree_map(np.asarray, self.world(state))
        return render.render(self.task, world, width=width, height=height, camera=camera)
