"""Heating and cooling: ``hot``, ``cooked`` and ``frozen`` from heat sources and sinks, as OmniGibson models them.

OmniGibson gives every object a temperature. A ``HeatSourceOrSink`` (bddl ``heatSource`` / ``coldSource``: a
stove, an oven, a fridge) pulls the temperature of the objects it affects towards its own ``temperature`` at
``heating_rate`` per simulation step while it is active: toggled on if it ``requires_toggled_on``, closed if
it ``requires_closed``. It affects the objects inside it if it ``requires_inside`` (oven, microwave, fridge),
else those near its heating element (a stove's burners). ``Heated`` (bddl ``hot``) holds at or above the
object's ``heat_temperature`` (default 40 °C), ``Frozen`` at or below its ``freeze_temperature`` (default
0 °C), and ``Cooked`` once its temperature has reached ``cook_temperature`` (default 70 °C; cooked stays).

The symbolic world has no temperature field. Its model: a primitive takes long enough (OmniGibson's bridge
settles every action for tens of steps) for an affected object to reach its source's temperature, so after
every executed primitive (:func:`settle`)

* an object is *exposed* to an active source when it is inside it (``requires_inside``: an oven, a fridge),
  or else on top of or inside it; either directly or through one holder it is in or on (fruit in a box in
  the fridge, a pan on a burner, food on a sheet in the oven) — OmniGibson's geometric Inside / distance
  tests see through such nesting;
* an exposed object takes the temperature of its source (of the one farthest from room temperature when
  several apply): ``hot`` and ``frozen`` are set from it, ``cooked`` is set once reached and never cleared;
* an object that is not exposed cools or thaws at room temperature after a number of primitives
  (:mod:`mjx_world.ambient`, the per-object ``WorldState.clock``).

Every temperature and requirement comes from bddl's ability parameters; the defaults are OmniGibson's
(``object_states/heated.py``, ``frozen.py``, ``cooked.py`` macros).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile.pytree import pytree_dataclass, static_field
from mjx_world import knowledge
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT

DEFAULT_HEAT_C, DEFAULT_FREEZE_C, DEFAULT_COOK_C = 40.0, 0.0, 70.0   # OmniGibson's macros
ROOM_C = 23.0
MAX_SOURCES = 4      # heat sources / sinks per task the dynamics consider (bddl 3.6: at most 3)
_INSIDE, _ONTOP = BINARY_SLOT["inside"], BINARY_SLOT["ontop"]
_OPEN, _TOGGLED = UNARY_SLOT["open"], UNARY_SLOT["toggled_on"]
_HOT, _COOKED, _FROZEN = UNARY_SLOT["hot"], UNARY_SLOT["cooked"], UNARY_SLOT["frozen"]


@pytree_dataclass
class ThermalStatics:
    """Per-slot thermal data of a task (part of ``primitives.WorldStatics``); O entries each."""

    source: np.ndarray          # bool: a heat source or sink
    source_c: np.ndarray        # float32: its temperature (°C)
    needs_toggle: np.ndarray    # bool: active only when toggled on
    needs_closed: np.ndarray    # bool: active only when closed
    needs_inside: np.ndarray    # bool: affects only what is inside it (no heating element to place near)
    heatable: np.ndarray        # bool: has a ``hot`` state
    heat_c: np.ndarray          # float32
    freezable: np.ndarray       # bool
    freeze_c: np.ndarray        # float32
    cookable: np.ndarray        # bool
    cook_c: np.ndarray          # float32
    #: static: objects can cool or thaw at room temperature here (a source, or an init hot / frozen object;
    #: :mod:`mjx_world.ambient`); the ambient pass is traced only then
    ambient: bool = static_field(default=False)


def empty_thermal(capacity: int) -> ThermalStatics:
    """Nothing heats, nothing can be heated (hand-built worlds)."""
    b, f = np.zeros(capacity, bool), np.zeros(capacity, np.float32)
    return ThermalStatics(b, f, b, b, b, b, f, b, f, b, f)


def _source_params(tax, syn: str, category: str):
    """bddl's ``heatSource`` / ``coldSource`` parameters of a slot, or None. A synset that bddl gives the
    ability without parameters (heater, blower, autoclave, refrigerator, cooling_system: none of OmniGibson's
    categories belongs to them, only to their descendants) takes those of its category's synset: OmniGibson
    builds an object from a category, and the category's synset's abilities give its HeatSourceOrSink (a
    ``fridge`` is an electric_refrigerator.n.01, -18 °C; a ``radiator`` 91 °C)."""
    ab = knowledge.ability_params(syn)
    src = ab.get("heatSource", ab.get("coldSource"))
    if src is None or "temperature" in src or not category:
        return src
    own = tax.get_synset_from_category(category)
    if not own or own == syn or not tax.is_valid_synset(own):
        return src
    return knowledge.ability_params(own).get("heatSource" if "heatSource" in ab else "coldSource", src)


def thermal_tables(synsets, is_substance, capacity: int, categories=None) -> ThermalStatics:
    """The thermal data of a task's slots from bddl's ``heatSource`` / ``coldSource`` / ``heatable`` /
    ``freezable`` / ``cookable`` parameters (substances are left out: a system has no pose to heat);
    ``categories``: each slot's OmniGibson category, for a source bddl gives no parameters
    (:func:`_source_params`)."""
    o = int(capacity)
    out = {k: np.zeros(o, bool) for k in ("source", "needs_toggle", "needs_closed", "needs_inside", "heatable",
                                           "freezable", "cookable")}
    out.update({k: np.full(o, v, np.float32) for k, v in (("source_c", ROOM_C), ("heat_c", DEFAULT_HEAT_C),
                                                          ("freeze_c", DEFAULT_FREEZE_C), ("cook_c", DEFAULT_COOK_C))})
    tax = knowledge.taxonomy()
    for i, syn in enumerate(list(synsets)[:o]):
        if not syn or (i < len(is_substance) and is_substance[i]) or not tax.is_valid_synset(syn):
            continue
        ab = knowledge.ability_params(syn)
        src = _source_params(tax, syn, categories[i] if categories is not None and i < len(categories) else "")
        if src is not None and "temperature" in src:
            out["source"][i] = True
            out["source_c"][i] = float(src["temperature"])
            out["needs_toggle"][i] = bool(src.get("requires_toggled_on", 0))
            out["needs_closed"][i] = bool(src.get("requires_closed", 0))
            out["needs_inside"][i] = bool(src.get("requires_inside", 0))
        for flag, key, name in (("heatable", "heat_c", "heat_temperature"), ("freezable", "freeze_c", "freeze_temperature"),
                                ("cookable", "cook_c", "cook_temperature")):
            p = ab.get(flag)
            if p is not None:
                out[flag][i] = True
                if name in p:
                    out[key][i] = float(p[name])
    if out["source"].sum() > MAX_SOURCES:
        raise ValueError(f"{int(out['source'].sum())} heat sources / sinks; the world handles {MAX_SOURCES}")
    return ThermalStatics(**out)


def tables_from_task(task) -> ThermalStatics:
    th = thermal_tables(task.synsets, task.is_substance, task.capacity, task.categories)
    starts = any(lit.positive and lit.pred in ("hot", "frozen") for lit in task.init)
    return th.replace(ambient=bool(th.source.any() or starts))     # hook (cover): ambient cooling


def exposure(th: ThermalStatics, present, binary, unary):
    """Which objects the active sources act on (JAX): ``(idx int32[K], temp float32[K], exposed bool[O, K])``
    for the task's first :data:`MAX_SOURCES` sources (static data, so the gather is not per instance; the
    exposure test is O·O·K instead of O³)."""
    idx = jnp.nonzero(jnp.asarray(th.source), size=MAX_SOURCES, fill_value=0)[0]              # int32[K]
    valid = jnp.arange(MAX_SOURCES) < jnp.sum(jnp.asarray(th.source))
    take = lambda a: jnp.asarray(a)[idx]
    active = (valid & present[idx] & (~take(th.needs_toggle) | unary[_TOGGLED, idx])
              & (~take(th.needs_closed) | ~unary[_OPEN, idx]))
    inside, ontop = binary[_INSIDE], binary[_ONTOP]
    holder = inside | ontop                                                               # o in / on c
    ins, ont = inside[:, idx], ontop[:, idx]                                               # [O, K]
    in_h = ins | jnp.any(holder[:, :, None] & ins[None, :, :], axis=1)                   # o in h, or via c
    on_h = ont | jnp.any(holder[:, :, None] & ont[None, :, :], axis=1)                   # o on h, or via a pan
    exposed = jnp.where(take(th.needs_inside)[None, :], in_h, on_h | in_h) & active[None, :] & present[:, None]
    return idx, take(th.source_c), exposed


def hit_temperature(th: ThermalStatics, present, binary, unary):
    """``(hit bool[O], temp float32[O])``: which objects an active source acts on, and the temperature of the
    one farthest from room temperature among those acting on each (JAX; :func:`exposure`)."""
    _, temp_k, exposed = exposure(th, present, binary, unary)
    delta = jnp.where(exposed, jnp.abs(temp_k - ROOM_C)[None, :], -1.0)
    return jnp.any(exposed, axis=1), temp_k[jnp.argmax(delta, axis=1)]


def apply(th: ThermalStatics, hit, temp, u):
    """The unary states after the sources acted (``hit``, ``temp`` from :func:`hit_temperature`)."""
    hot = jnp.where(hit, th.heatable & (temp >= th.heat_c), u[_HOT])
    frozen = jnp.where(hit, th.freezable & (temp <= th.freeze_c), u[_FROZEN])
    cooked = u[_COOKED] | (hit & th.cookable & (temp >= th.cook_c))
    return u.at[_HOT].set(hot).at[_FROZEN].set(frozen).at[_COOKED].set(cooked)


def settle(th: ThermalStatics, present, binary, unary):
    """The unary states after the sources have acted (JAX; returns the new ``unary``). ``present`` bool[O],
    ``binary`` bool[NB, O, O], ``unary`` bool[NU, O]. A task without sources skips the whole pass
    (``lax.cond`` on static data stays a branch under ``vmap``); the exposure test is :func:`exposure`."""
    def act(u):
        return apply(th, *hit_temperature(th, present, binary, u), u)

    return jax.lax.cond(jnp.any(jnp.asarray(th.source)), act, lambda u: u, unary)
