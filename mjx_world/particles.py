"""Particle systems (dust, stains, water, ...) for WIPE, SOAK_UNDER and SOAK_INSIDE, as OmniGibson models them.

BEHAVIOR-1K has no per-particle state in its symbolic layer: a system is an object slot (``dust.n.01_1``) and
the relations ``covered(obj, system)``, ``saturated(tool, system)``, ``contains``/``filled(container, system)``
say where it is. What a tool can do with a system comes from bddl's ability parameters
(:func:`mjx_world.knowledge.remover_requirement` / :func:`~mjx_world.knowledge.source_requirement`); this module
turns them into fixed-shape tables over a task's slots, and :func:`removable` evaluates OmniGibson's
``ParticleRemover.check_conditions_for_system`` on them:

* ``support[tool, s]``: the tool can ever remove ``s`` (OmniGibson's ``supports_system``: the system is in its
  conditions, or the tool's default for that kind of substance is not "never");
* ``needs_toggle[tool, s]``: it must be toggled on (a vacuum);
* ``needs_sat[tool, s]`` / ``sat_with[s, k]``: it must be saturated with one of the systems ``k`` (a rag
  needs detergent, vinegar, ... for a stain). In bddl the alternatives depend on the system only (every tool
  that needs a saturation for a stain lists the same eleven cleaners), so ``sat_with`` has no tool axis;
  :func:`particle_tables` checks that this holds for the task;
* and, always, the tool must not be saturated with ``s`` already (OmniGibson's limit condition).

``makes[src, s]`` / ``makes_needs_toggle[src, s]``: a particle source (a sink) produces ``s`` (water), when
toggled on. ``applies[a, s]``: a particle applier (a salt shaker, a sprayer) applies ``s``.
``coverable[o]``: ``o`` can be covered (any object that is not a substance or the agent).

Two more ways particles move, beyond OmniGibson's symbolic primitives (which have none for them):

* **POUR** (``strict`` profile; :func:`pourable`): the held object pours or sprays every system it holds
  (contains / filled / insource in the state) or makes (source / applier abilities) into a fillable target
  (``contains``, and ``filled`` when it is filled with the system or a source of it) or onto any other
  coverable target (``covered``). Its own contents are not used up: the symbolic state has no quantities.
* **Running sources fill containers** (both profiles, like OmniGibson's ``ParticleSource`` under physics;
  :func:`fill_from_sources`): after every primitive, a source that produces a system now fills every
  fillable object inside it (a pot in a running sink), i.e. sets ``filled`` and ``contains``.
"""
from __future__ import annotations

import numpy as np

from bt_compile.pytree import pytree_dataclass
from mjx_world import knowledge
from mjx_world.predicates import BINARY_SLOT

_INSOURCE_SLOT = BINARY_SLOT["insource"]
#: particle sources per task that :func:`fill_from_sources` considers (bddl 3.6 tasks have at most 2 sinks)
MAX_SOURCES = 4

@pytree_dataclass
class ParticleStatics:
    """The tables of :func:`particle_tables` as a pytree (part of ``primitives.WorldStatics``)."""

    coverable: np.ndarray           # bool[O]
    support: np.ndarray             # bool[O, O]     tool x system
    needs_toggle: np.ndarray        # bool[O, O]
    needs_sat: np.ndarray           # bool[O, O]
    sat_with: np.ndarray            # bool[O, O]     system x saturating system
    makes: np.ndarray               # bool[O, O]     source x system
    makes_needs_toggle: np.ndarray  # bool[O, O]
    applies: np.ndarray             # bool[O, O]     applier x system


def empty_tables(capacity: int) -> ParticleStatics:
    """No particle abilities anywhere (hand-built worlds)."""
    o = int(capacity)
    return ParticleStatics(np.zeros(o, bool), *(np.zeros((o, o), bool) for _ in range(7)))


def particle_tables(synsets, is_substance, is_agent, capacity: int) -> ParticleStatics:
    """The particle tables of a task's slots (``synsets[i]``, "" for padding), as numpy arrays of ``capacity``."""
    o = int(capacity)
    syn = list(synsets)[:o] + [""] * max(0, o - len(synsets))
    sub = np.zeros(o, bool)
    sub[: len(is_substance)] = np.asarray(is_substance, bool)[:o]
    agent = np.zeros(o, bool)
    agent[: len(is_agent)] = np.asarray(is_agent, bool)[:o]
    systems = [i for i in range(o) if sub[i] and syn[i]]
    out = {
        "coverable": np.array([bool(s) for s in syn], bool) & ~sub & ~agent,
        "support": np.zeros((o, o), bool), "needs_toggle": np.zeros((o, o), bool),
        "needs_sat": np.zeros((o, o), bool), "sat_with": np.zeros((o, o), bool),
        "makes": np.zeros((o, o), bool), "makes_needs_toggle": np.zeros((o, o), bool),
        "applies": np.zeros((o, o), bool),
    }
    removers = [i for i in range(o) if syn[i] and not sub[i] and "particleRemover" in knowledge.abilities(syn[i])]
    sources = [i for i in range(o) if syn[i] and not sub[i] and "particleSource" in knowledge.abilities(syn[i])]
    for t in removers:
        for s in systems:
            req = knowledge.remover_requirement(syn[t], syn[s])
            if req is None:
                continue
            toggled, sat = req
            out["support"][t, s] = True
            out["needs_toggle"][t, s] = toggled
            out["needs_sat"][t, s] = bool(sat)
            if sat:
                row = np.array([k in systems and any(knowledge.is_a(syn[k], alt) for alt in sat) for k in range(o)])
                if out["sat_with"][s].any() and not np.array_equal(out["sat_with"][s], row):
                    raise ValueError(f"tools of this task need different saturations to remove {syn[s]}")
                out["sat_with"][s] = row
    for src in sources:
        for s in systems:
            req = knowledge.source_requirement(syn[src], syn[s])
            if req is not None:
                out["makes"][src, s] = True
                out["makes_needs_toggle"][src, s] = req[0]
    if len(sources) > MAX_SOURCES:
        raise ValueError(f"{len(sources)} particle sources; the world handles {MAX_SOURCES}")
    for a in range(o):
        if syn[a] and not sub[a] and "particleApplier" in knowledge.abilities(syn[a]):
            for s in systems:
                out["applies"][a, s] = knowledge.source_requirement(syn[a], syn[s], "particleApplier") is not None
    return ParticleStatics(**out)


def tables_from_task(task) -> ParticleStatics:
    return particle_tables(task.synsets, task.is_substance, task.is_agent, task.capacity)


def removable(xp, support, needs_toggle, needs_sat, sat_with, tool_toggled, tool_saturated, candidates):
    """bool[O]: the systems among ``candidates`` (bool[O]) that a tool removes right now, from the tool's rows
    ``support[tool]``, ``needs_toggle[tool]``, ``needs_sat[tool]`` (bool[O] each), the table ``sat_with``
    (bool[O, O]), whether it is toggled on (bool) and its row of ``saturated`` (bool[O]). ``xp``: numpy or
    jax.numpy."""
    sat_ok = ~needs_sat | xp.any(sat_with & tool_saturated[None, :], axis=-1)
    return candidates & support & (~needs_toggle | tool_toggled) & sat_ok & ~tool_saturated


def produced(makes, makes_needs_toggle, source_toggled, insource_row):
    """bool[O]: the systems a source produces right now (SOAK_UNDER's candidates), from its rows of ``makes`` /
    ``makes_needs_toggle``: those its abilities make, or that the state says it is a source of
    (``insource(source, s)``, ``insource_row``), when the toggle they need is on."""
    return (makes | insource_row) & (~makes_needs_toggle | source_toggled)


def pourable(held_contains, held_filled, held_insource, held_makes, held_applies):
    """(pours, fills) bool[O] each, from the held object's rows: the systems POUR gives a target (everything
    it contains, is filled with, is a source of or applies) and those of them that fill a fillable target
    (it is filled with them or a source of them; a shaker or a jar that merely contains some only adds it)."""
    fills = held_filled | held_makes
    return held_contains | held_insource | held_applies | fills, fills



def fill_from_sources(pt: ParticleStatics, fillable, present, binary, unary, inside_slot, filled_slot,
                      contains_slot, toggled_slot):
    """The relation tensor after running sources have filled what is inside them (JAX; returns ``binary``).

    A source is a slot with a ``makes`` row (static data: its first :data:`MAX_SOURCES` slots are gathered, so
    the pass is O·O·K, and a task without sources skips it under ``lax.cond``). It produces a system now as
    :func:`produced` says; every present fillable object directly inside it (not the source itself) becomes
    ``filled`` with and ``contains`` that system."""
    import jax
    import jax.numpy as jnp

    makes = jnp.asarray(pt.makes)

    def act(b):
        idx = jnp.nonzero(jnp.any(makes, axis=1), size=MAX_SOURCES, fill_value=0)[0]         # int32[K]
        valid = (jnp.arange(MAX_SOURCES) < jnp.sum(jnp.any(makes, axis=1))) & present[idx]
        on = unary[toggled_slot, idx]
        prod = produced(makes[idx], jnp.asarray(pt.makes_needs_toggle)[idx], on[:, None], b[_INSOURCE_SLOT, idx])
        prod = prod & valid[:, None] & present[None, :]                                      # [K, O] systems
        o = present.shape[0]
        receivers = b[inside_slot][:, idx] & (jnp.arange(o)[:, None] != idx[None, :])       # [O, K] x in src
        receivers = receivers & (jnp.asarray(fillable) & present)[:, None]
        fill = jnp.any(receivers[:, :, None] & prod[None, :, :], axis=1)                     # [O, O] x, s
        return b.at[filled_slot].set(b[filled_slot] | fill).at[contains_slot].set(b[contains_slot] | fill)

    return jax.lax.cond(jnp.any(makes), act, lambda b: b, binary)
