"""Fire: bddl's ``on_fire`` as OmniGibson's ``OnFire`` state models it (both profiles).

OmniGibson gives every ``flammable`` object an ``ignition_temperature`` (default 250 °C) and a
``fire_temperature`` (default 1000 °C). Once its temperature is at or above the ignition temperature it is on
fire and stays on fire (nothing in OmniGibson or bddl puts a fire out); a burning object is itself a heat
source at its fire temperature, which is how a lit newspaper lights the firewood stacked on it
(``object_states/on_fire.py``; its demo: a stove lights one apple, which lights the next).

The symbolic world keeps :mod:`mjx_world.thermal`'s model: a primitive lasts long enough for an exposed object
to approach its source's temperature. OmniGibson's temperatures approach a source's temperature from below
and never reach it (``T += (T_source - T) * heating_rate * dt``), so a source ignites an object only when it
is *hotter* than the ignition temperature (bddl's oven, 250 °C, never lights a 250 °C cake; a stove at
1980 °C or a lighter at 1000 °C does). After every primitive (:func:`ignite`):

* a flammable object exposed to an active heat source (:func:`mjx_world.thermal.exposure`: in it, or on it
  unless it heats only its inside; directly or through one holder) hotter than its ignition temperature
  catches fire;
* a flammable object on top of or inside a burning one (directly or through one holder) catches fire when the
  burning one's fire temperature exceeds its ignition temperature, along chains of up to
  :data:`MAX_CHAIN` objects;
* ``on_fire`` is never cleared.

Only the fire itself is modelled: a burning object does not heat, cook or thaw other objects here (it would
change ``hot`` / ``cooked`` in activities whose goals never mention fire). Nothing but a goal reads
``on_fire`` (no primitive, condition or other rule does), so the pass runs only for tasks whose goal names it
(:attr:`FireStatics.active`, static): elsewhere the bit would be dead state, and the pass would cost every
step of the other activities. The reference world has its own code for it
(``mjx_world.reference_dynamics.Dynamics._ignite``).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile.pytree import pytree_dataclass, static_field
from mjx_world import bddl_io, knowledge
from mjx_world import thermal as TH
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT

DEFAULT_IGNITION_C, DEFAULT_FIRE_C = 250.0, 1000.0      # OmniGibson's on_fire.py macros
MAX_CHAIN = 8        # fire spreads through at most this many burning objects per primitive (a static bound)
_INSIDE, _ONTOP = BINARY_SLOT["inside"], BINARY_SLOT["ontop"]
_ON_FIRE = UNARY_SLOT["on_fire"]


@pytree_dataclass
class FireStatics:
    """Per-slot fire data of a task; O entries each."""

    flammable: np.ndarray       # bool: bddl ``flammable``
    ignition_c: np.ndarray      # float32: its ignition temperature (°C)
    fire_c: np.ndarray          # float32: the temperature it burns at
    #: static: the task's goal names ``on_fire`` (the pass is traced only then)
    active: bool = static_field(default=False)


def empty_fire(capacity: int) -> FireStatics:
    """Nothing burns (hand-built worlds)."""
    return FireStatics(np.zeros(capacity, bool), np.full(capacity, DEFAULT_IGNITION_C, np.float32),
                       np.full(capacity, DEFAULT_FIRE_C, np.float32), active=False)


def fire_tables(synsets, is_substance, capacity: int, *, active: bool) -> FireStatics:
    """The fire data of a task's slots from bddl's ``flammable`` parameters (substances are left out)."""
    fs = empty_fire(capacity)
    tax = knowledge.taxonomy()
    for i, syn in enumerate(list(synsets)[: int(capacity)]):
        if not syn or (i < len(is_substance) and is_substance[i]) or not tax.is_valid_synset(syn):
            continue
        p = knowledge.ability_params(syn).get("flammable")
        if p is not None:
            fs.flammable[i] = True
            fs.ignition_c[i] = float(p.get("ignition_temperature", DEFAULT_IGNITION_C))
            fs.fire_c[i] = float(p.get("fire_temperature", DEFAULT_FIRE_C))
    return fs.replace(active=bool(active))


def goal_names_fire(task) -> bool:
    return any(a.pred == "on_fire" for a, _ in bddl_io.atoms_with_polarity(task.goal))


def tables_from_task(task) -> FireStatics:
    return fire_tables(task.synsets, task.is_substance, task.capacity, active=goal_names_fire(task))


def ignite(fs: FireStatics, th: TH.ThermalStatics, present, binary, unary):
    """The unary states after fires have started and spread (JAX; returns the new ``unary``). ``present``
    bool[O], ``binary`` bool[NB, O, O], ``unary`` bool[NU, O]. The identity unless ``fs.active``."""
    if not fs.active:
        return unary
    _, temp_k, exposed = TH.exposure(th, present, binary, unary)                       # [K], [O, K]
    can = jnp.asarray(fs.flammable) & present
    ign = jnp.asarray(fs.ignition_c)
    lit = unary[_ON_FIRE] | (can & jnp.any(exposed & (temp_k[None, :] > ign[:, None]), axis=1))
    holder = binary[_INSIDE] | binary[_ONTOP]                                          # o in / on h
    near = holder | jnp.any(holder[:, :, None] & holder[None, :, :], axis=1)           # directly or via one
    spreads = near & (jnp.asarray(fs.fire_c)[None, :] > ign[:, None]) & can[:, None]   # [o, burning f]
    lit = jax.lax.fori_loop(0, MAX_CHAIN, lambda _, l: l | jnp.any(spreads & (l & present)[None, :], axis=1), lit)
    return unary.at[_ON_FIRE].set(lit)

