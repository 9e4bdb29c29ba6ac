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
toggled on. ``applies[a, s]``: a particle applier (a salt shaker, a sprayer) applies ``s`` (``applier[a]``,
``applier_needs_toggle[a]``: it is one, and sprays only when toggled on). In ``strict``, SOAK_UNDER also takes a
tool held in front of a running sprayer (:func:`sprayed`); OmniGibson's ``_soak_under`` takes particle sources
only.
``coverable[o]``: ``o`` can be covered (any object that is not a substance or the agent).

Two more ways particles move, beyond OmniGibson's symbolic primitives (which have none for them):

* **POUR** (``strict`` profile; :func:`pourable`): the held object pours or sprays every system it holds
  (contains / filled / insource in the state) or makes (source / applier abilities) into a fillable target
  (``contains``, and ``filled`` when it is filled with the system or a source of it) and onto its surface
  (``covered``, as OmniGibson's contact-based Covered reports for liquid in a bowl too). What leaves the
  held object is decided by bddl's bounding boxes (:func:`mjx_world.quantity.poured_out`).
* **Running sources fill containers** (both profiles, like OmniGibson's ``ParticleSource`` under physics;
  :func:`fill_from_sources`): after every primitive, a source that produces a system now fills every
  fillable object inside it (a pot in a running sink), i.e. sets ``filled`` and ``contains``.
* **Washers and dryers** (both profiles, OmniGibson's ``WasherRule`` / ``DryerRule``; :func:`launder`): a
  toggled-on washer (the machines of bddl's ``washer_*`` recipes) removes from what is inside it every
  system bddl's ``washer.json`` lists, when the washer contains one of the cleaners listed for it (none for
  dust or dirt, a detergent for a stain), and leaves it wet: saturated with water if it is a particle remover
  (cloth), else covered with it. A toggled-on clothes dryer (OmniGibson's DryerRule category) dries what is
  inside it.
"""
from __future__ import annotations

import functools
import json
import pathlib

import bddl
import jax
import jax.numpy as jnp
import numpy as np

from bt_compile.pytree import pytree_dataclass
from mjx_world import knowledge
from mjx_world.predicates import BINARY_SLOT

_INSOURCE_SLOT = BINARY_SLOT["insource"]
_INSIDE_SLOT, _CONTAINS_SLOT, _FILLED_SLOT = BINARY_SLOT["inside"], BINARY_SLOT["contains"], BINARY_SLOT["filled"]
_COVERED_SLOT, _SATURATED_SLOT = BINARY_SLOT["covered"], BINARY_SLOT["saturated"]
#: particle sources per task that :func:`fill_from_sources` considers (bddl 3.6 tasks have at most 2 sinks)
MAX_SOURCES = 4

@pytree_dataclass
class ParticleStatics:
    """The tables of :func:`particle_tables` as a pytree (part of ``primitives.WorldStatics``)."""

    coverable: np.ndarray           # bool[O]
    systems: np.ndarray             # bool[O]        particle-system slots (none: every particle set is empty)
    support: np.ndarray             # bool[O, O]     tool x system
    needs_toggle: np.ndarray        # bool[O, O]
    needs_sat: np.ndarray           # bool[O, O]
    sat_with: np.ndarray            # bool[O, O]     system x saturating system
    makes: np.ndarray               # bool[O, O]     source x system
    makes_needs_toggle: np.ndarray  # bool[O, O]
    applies: np.ndarray             # bool[O, O]     applier x system
    washer: np.ndarray              # bool[O]        a washing machine
    dryer: np.ndarray               # bool[O]        a clothes dryer
    water: np.ndarray               # bool[O]        water systems (what a washer wets with, a dryer removes)
    wash_removes: np.ndarray        # bool[O]        systems a washer removes ...
    wash_needs: np.ndarray          # bool[O, O]     ... if it contains one of these cleaners (system x cleaner)
    applier: np.ndarray             # bool[O]        a particle applier (bddl particleApplier: a sprayer)
    applier_needs_toggle: np.ndarray  # bool[O]      it applies only when toggled on
    sheds: np.ndarray               # bool[O]        systems that fall off an object turned over (:func:`shedding`)


def empty_tables(capacity: int) -> ParticleStatics:
    """No particle abilities anywhere (hand-built worlds)."""
    o = int(capacity)
    z1, z2 = (lambda: np.zeros(o, bool)), (lambda: np.zeros((o, o), bool))
    return ParticleStatics(z1(), z1(), *(z2() for _ in range(7)), z1(), z1(), z1(), z1(), z2(), z1(), z1(), z1())


def particle_tables(synsets, is_substance, is_agent, capacity: int, instantiated=None) -> ParticleStatics:
    """The particle tables of a task's slots (``synsets[i]``, "" for padding), as numpy arrays of ``capacity``.
    ``instantiated`` (slot -> leaf synset, ``TaskSpec.instantiated``): those slots remove what their leaf
    removes (bddl's particleRemover parameters of the leaf, not of their node)."""
    o = int(capacity)
    syn = list(synsets)[:o] + [""] * max(0, o - len(synsets))
    tool = list(syn)                  # the synset whose particleRemover a slot has
    for i, leaf in (instantiated or {}).items():
        if i < o:
            tool[i] = leaf
    sub = np.zeros(o, bool)
    sub[: len(is_substance)] = np.asarray(is_substance, bool)[:o]
    agent = np.zeros(o, bool)
    agent[: len(is_agent)] = np.asarray(is_agent, bool)[:o]
    systems = [i for i in range(o) if sub[i] and syn[i]]
    out = {
        "coverable": np.array([bool(s) for s in syn], bool) & ~sub & ~agent,
        "systems": np.array([bool(s) for s in syn], bool) & sub,
        "support": np.zeros((o, o), bool), "needs_toggle": np.zeros((o, o), bool),
        "needs_sat": np.zeros((o, o), bool), "sat_with": np.zeros((o, o), bool),
        "makes": np.zeros((o, o), bool), "makes_needs_toggle": np.zeros((o, o), bool),
        "applies": np.zeros((o, o), bool),
    }
    out.update(_laundry_tables(syn, sub))
    removers = [i for i in range(o) if syn[i] and not sub[i] and "particleRemover" in knowledge.abilities(tool[i])]
    sources = [i for i in range(o) if syn[i] and not sub[i] and "particleSource" in knowledge.abilities(syn[i])]
    for t in removers:
        for s in systems:
            req = knowledge.remover_requirement(tool[t], syn[s])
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
    out["applier"], out["applier_needs_toggle"] = np.zeros(o, bool), np.zeros(o, bool)
    for a in range(o):
        if syn[a] and not sub[a] and "particleApplier" in knowledge.abilities(syn[a]):
            out["applier"][a] = True
            for s in systems:
                req = knowledge.source_requirement(syn[a], syn[s], "particleApplier")
                out["applies"][a, s] = req is not None
                out["applier_needs_toggle"][a] |= req is not None and req[0]
    out["sheds"] = shedding(syn, sub)
    return ParticleStatics(**out)


def shedding(synsets, is_substance) -> np.ndarray:
    """bool[O]: the systems that fall off an object turned over (FLIP, ``strict``): bddl's physical substances
    that are not liquids (breadcrumbs, salt, snow, grass clippings: ``physicalSubstance`` without ``liquid``).
    OmniGibson's Covered for a physical particle system counts particles resting on the object, and such
    particles fall under gravity; a visual substance (dust, stain, sand.n.04) is stuck to the mesh, and a
    liquid's drops cling, so neither comes off. WIPE removes them as before."""
    def sheds(s, sub):
        ab = knowledge.abilities(s) if (s and sub) else ()
        return "physicalSubstance" in ab and "liquid" not in ab
    return np.array([sheds(s, bool(b)) for s, b in zip(synsets, is_substance)], bool)


@functools.lru_cache(maxsize=1)
def _washer_data() -> tuple[tuple[str, ...], dict[str, tuple[str, ...]]]:
    """(washer machine synsets, system -> cleaners it needs) from bddl's transition map."""
    tm = pathlib.Path(bddl.__file__).parent / "generated_data" / "transition_map" / "tm_jsons"
    machines = set()
    for name in ("washer_particleremover.json", "washer_nonparticleremover.json"):
        for r in json.loads((tm / name).read_text()):
            machines.update((r.get("machine") or {}).keys())
    # None: a washer never removes it (rust, tarnish, wrinkles); []: no cleaner needed
    needs = {s: tuple(c) for s, c in json.loads((tm / "washer.json").read_text()).items() if c is not None}
    return tuple(sorted(machines)), needs


#: OmniGibson's DryerRule acts on this category (bddl has no dryer recipe file)
DRYER_SYNSET = "clothes_dryer.n.01"


def _laundry_tables(syn, sub) -> dict:
    o = len(syn)
    machines, needs = _washer_data()
    is_a = lambda x, s: bool(x) and knowledge.is_a(x, s)
    out = {"washer": np.array([not sub[i] and any(is_a(syn[i], m) for m in machines) for i in range(o)]),
           "dryer": np.array([not sub[i] and is_a(syn[i], DRYER_SYNSET) for i in range(o)]),
           "water": np.array([bool(sub[i]) and is_a(syn[i], "water.n.06") for i in range(o)]),
           "wash_removes": np.zeros(o, bool), "wash_needs": np.zeros((o, o), bool)}
    for i in range(o):
        if not sub[i]:
            continue
        key = next((k for k in needs if is_a(syn[i], k)), None)
        if key is None:
            continue
        out["wash_removes"][i] = True
        out["wash_needs"][i] = [bool(sub[k]) and any(is_a(syn[k], c) for c in needs[key]) for k in range(o)]
    return out


def launder(pt: ParticleStatics, present, binary, unary, toggled_slot, remover, real_slot, future_slot):
    """The state after running washers and dryers have acted (JAX; ``-> (binary, unary)``); ``remover``:
    bool[O], particle removers (they get saturated with water, other objects covered); the water a washer
    wets with becomes ``real`` (bddl declares it ``future``). A task without a washer or dryer skips the pass
    (``lax.cond`` on static data)."""
    def act(carry):
        b, u = carry
        on = u[toggled_slot] & present
        ins = b[_INSIDE_SLOT]                                                              # x in m
        hold = b[_CONTAINS_SLOT] | b[_FILLED_SLOT]                                         # m holds k
        washing = ins & (jnp.asarray(pt.washer) & on)[None, :]                             # [x, w]
        needs = jnp.asarray(pt.wash_needs)
        cleaner_ok = ~jnp.any(needs, axis=1)[None, :] | jnp.any(hold[:, None, :] & needs[None, :, :], axis=2)
        removes = cleaner_ok & jnp.asarray(pt.wash_removes)[None, :]                       # [w, s]
        washed = jnp.einsum("xw,ws->xs", washing.astype(jnp.int32), removes.astype(jnp.int32)) > 0
        in_washer = jnp.any(washing, axis=1) & present
        water = jnp.asarray(pt.water) & present
        wet = in_washer[:, None] & water[None, :]
        drying = jnp.any(ins & (jnp.asarray(pt.dryer) & on)[None, :], axis=1) & present
        dry = drying[:, None] & water[None, :]
        rem = jnp.asarray(remover)[:, None]
        cov = (b[_COVERED_SLOT] & ~washed | (wet & ~rem)) & ~dry
        sat = (b[_SATURATED_SLOT] | (wet & rem)) & ~dry
        made = water & jnp.any(in_washer)
        u = u.at[real_slot].set(u[real_slot] | made).at[future_slot].set(u[future_slot] & ~made)
        return b.at[_COVERED_SLOT].set(cov).at[_SATURATED_SLOT].set(sat), u

    active = jnp.any(jnp.asarray(pt.washer)) | jnp.any(jnp.asarray(pt.dryer))
    return jax.lax.cond(active, act, lambda c: c, (binary, unary))


def tables_from_task(task) -> ParticleStatics:
    return particle_tables(task.synsets, task.is_substance, task.is_agent, task.capacity,
                           getattr(task, "instantiated", None))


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


def sprayed(applies, applier_needs_toggle, applier_toggled, insource_row):
    """bool[O]: the systems an applier sprays right now (``strict`` SOAK_UNDER's candidates when the tool is held
    in front of a sprayer): those it applies or the state says it holds (``insource``), when it is toggled on
    if it needs to be."""
    return (applies | insource_row) & (~applier_needs_toggle | applier_toggled)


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
