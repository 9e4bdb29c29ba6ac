"""The preconditions of the primitives (:data:`mjx_world.profiles.CHECKS`), all evaluated at once.

:func:`_all_checks` gives bool[NC] for a target (the step picks a row's checks from it by index);
:func:`evaluate_check` one check by name.
"""
from __future__ import annotations

import jax.numpy as jnp

from mjx_world import profiles
from mjx_world.effects import EFFECT_PARAMS, OP_NONE, particle_sets
from mjx_world.relations import _INSIDE, _OPEN, _take, _valid
from mjx_world.state import WorldState, flag, row as rel_row, unpack
from mjx_world.statics import WorldStatics

CHECK_NAMES: tuple[str, ...] = tuple(profiles.CHECKS)
CHECK_INDEX = {n: i for i, n in enumerate(CHECK_NAMES)}


def _closed_container_of(state: WorldState, st: WorldStatics, a):
    """bool[]: ``a`` is inside some openable container that is not open."""
    inside = rel_row(state, _INSIDE, a)
    closed = jnp.asarray(st.openable) & ~unpack(state.flags[_OPEN], state.capacity) & state.present
    return jnp.any(inside & closed) & _valid(state, a)


def _all_checks(state: WorldState, st: WorldStatics, t, arg, op=OP_NONE, psets=None):
    """bool[NC]: every precondition of :data:`profiles.CHECKS` for target ``t`` (raw argument ``arg``);
    ``op`` (the row's effect op) selects which particles the particle checks look at (``psets``: those sets
    if already computed)."""
    h = state.held
    tc = jnp.clip(t, 0, state.capacity - 1)
    cand, supported, rem = particle_sets(state, st, t, op) if psets is None else psets
    vals = {
        "known": jnp.asarray(False), "implemented": jnp.asarray(False),
        "has_argument": arg != -1, "resolved": _valid(state, t), "holding": h >= 0,
        "hand_free_or_same": (h < 0) | (h == t), "hand_free": h < 0,
        "openable": _take(st.openable, t), "toggleable": _take(st.toggleable, t),
        "graspable": ~_take(st.fixed, t) & ~_take(st.agent, t),
        "not_in_closed": ~_closed_container_of(state, st, t),
        "target_open": ~_take(st.openable, t) | flag(state, _OPEN, tc),
        "near": state.agent_near == t, "target_not_held": t != h, "tool_not_target": t != h,
        "tool_slicer": _take(st.slicer, h), "tool_remover": _take(st.particle_remover, h),
        "sliceable": _take(st.sliceable, t), "particle_source": _take(st.particle_source, t),
        "source_or_applier": _take(st.particle_source, t) | _take(st.particles.applier, t),
        "receptacle": _take(st.receptacle, t),
        "fillable": _take(st.fillable, t), "heat_source": _take(st.thermal.source, t),
        "heat_element": ~_take(st.thermal.needs_inside, t),
        "coverable": _take(st.particles.coverable, t), "has_particles": jnp.any(cand),
        "pour_target": _take(st.fillable, t) | _take(st.particles.coverable, t), "cloth": _take(st.cloth, t),
        "tool_supports": jnp.any(supported), "tool_ready": jnp.any(rem),
        "attachable": _take(st.attachable, h) & _take(st.attachable, t),
        "hang_support": _take(st.fixed, t) | _take(st.hook, t), "screwable": _take(st.screwable, h),
    }
    return jnp.stack([jnp.asarray(vals[n], bool) for n in CHECK_NAMES])


def evaluate_check(name: str, state: WorldState, st: WorldStatics, t, arg, effect: str = "none"):
    """bool[]: does precondition ``name`` (:data:`profiles.CHECKS`) hold for target ``t``? ``effect``: the
    row's effect (:data:`profiles.EFFECTS`), which the particle checks depend on."""
    op = jnp.asarray(EFFECT_PARAMS[effect][2], jnp.int32)
    return _all_checks(state, st, jnp.asarray(t, jnp.int32), jnp.asarray(arg, jnp.int32), op)[CHECK_INDEX[name]]
