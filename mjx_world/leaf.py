"""The world leaf function of the interpreter (``bt_compile.interpreter`` leaf protocol) and its leaf state.

:func:`world_leaf` over :class:`EpisodeLeafState` (the world and the first and last failing primitive):
primitive leaves step the world (:mod:`mjx_world.primitives`), condition leaves (ids >= 100) query it
(:mod:`mjx_world.conditions`). The task and profile tables (``mjx_world.episodes.WorldContext``) are bound by
:func:`make_world_leaf`.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from bt_compile.pytree import pytree_dataclass
from mjx_world import conditions, failures as F
from mjx_world.primitives import step_with
from mjx_world.state import WorldState


@pytree_dataclass
class EpisodeLeafState:
    """The interpreter's leaf state for world episodes. The task tables (:class:`WorldContext`) are not part
    of it: the leaf closes over them (:func:`make_world_leaf`), still traced arguments of the runner, so they
    stay unbatched constants of the interpreter loop (a carried table would be selected per event and,
    under ``vmap``, batched: a ``lax.cond`` on static data would then run both branches)."""

    world: WorldState
    first_fail_node: jax.Array   # int32[] node of the first failing primitive (-1 none)
    first_fail_prim: jax.Array   # int32[] its primitive id
    first_fail_code: jax.Array   # int32[] its failure code
    last_fail_node: jax.Array    # int32[] the latest failing primitive (the one that failed the tree)
    last_fail_prim: jax.Array
    last_fail_code: jax.Array
    n_actions: jax.Array         # int32[] primitive executions


def init_leaf_state(world: WorldState) -> EpisodeLeafState:
    m = jnp.asarray(-1, jnp.int32)
    z = jnp.asarray(0, jnp.int32)
    return EpisodeLeafState(world, m, m, z, m, m, z, z)


class _WorldLeaf(functools.partial):
    """``world_leaf`` with its tables bound; ``key_needed()`` (bt_compile.flow's optional leaf protocol): the
    step reads its key only to draw action noise, so without noise (the outcome table's ``active``, unbatched)
    the flow interpreter derives no leaf keys."""

    def masked(self, ls, node, primitive, args, key, skip):
        """bt_compile.flow's optional leaf protocol: the call, with ``ls`` unchanged where ``skip``."""
        return world_leaf(*self.args, ls, node, primitive, args, key, skip=skip)

    #: bt_compile.flow's optional leaf protocol: the step's jaxpr refers to its key (the noise draw's branch
    #: takes it), declared so that the interpreter need not trace the whole step once more to find out
    reads_key = True

    def key_needed(self):
        noise = self.args[0].noise
        return jnp.asarray(noise.active if hasattr(noise, "prob") else jnp.any(jnp.asarray(noise) > 0), bool)


def make_world_leaf(ctx: WorldContext):
    """The world leaf function (interpreter protocol) for the task tables ``ctx``."""
    return _WorldLeaf(world_leaf, ctx)


def world_leaf(c: WorldContext, ls: EpisodeLeafState, node, primitive, args, key, skip=None):
    """The world leaf (``c`` bound by :func:`make_world_leaf`): primitives step the world, conditions query
    it. ``skip`` (bool[], optional): no call at all, ``ls`` comes back unchanged (the status is meaningless)."""
    args = jnp.asarray(args, jnp.int32)
    obj = jnp.where(args[0] != -1, args[0], args[1])          # first given object port
    is_cond = primitive >= conditions.CONDITION_BASE
    acts = ~is_cond if skip is None else ~is_cond & ~skip
    # a condition skips the step's writes (no select over the whole world here)
    world, st_p, code = step_with(ls.world, primitive, jnp.stack([obj, args[1]]), key, c.statics, c.tables, c.noise,
                                  skip=~acts)
    st_c = conditions.condition_status(ls.world, primitive, args)
    failed = acts & (code != F.NONE)
    first = failed & (ls.first_fail_code == F.NONE)
    pick = lambda cnd, new, old: jnp.where(cnd, new, old).astype(jnp.int32)
    ls = ls.replace(
        world=world,
        first_fail_node=pick(first, node, ls.first_fail_node),
        first_fail_prim=pick(first, primitive, ls.first_fail_prim),
        first_fail_code=pick(first, code, ls.first_fail_code),
        last_fail_node=pick(failed, node, ls.last_fail_node),
        last_fail_prim=pick(failed, primitive, ls.last_fail_prim),
        last_fail_code=pick(failed, code, ls.last_fail_code),
        n_actions=ls.n_actions + acts.astype(jnp.int32),
    )
    return ls, jnp.where(is_cond, st_c, st_p).astype(jnp.int32)
