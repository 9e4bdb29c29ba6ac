"""Ambient cooling and thawing: ``hot`` and ``frozen`` lapse once an object has been away from every heat
source / sink long enough, as OmniGibson's temperature model has it.

OmniGibson (``object_states/temperature.py``): an object no source acts on relaxes towards
``DEFAULT_TEMPERATURE`` = 23 °C, every simulation step, by ``TEMPERATURE_DECAY_SPEED`` = 0.02 of the difference
per second (``T += (23 - T) * 0.02 * rendering_dt``), so after ``t`` seconds
``T(t) = 23 + (T0 - 23) * exp(-0.02 t)``. ``Heated`` holds while ``T >= heat_temperature``, ``Frozen`` while
``T <= freeze_temperature``; an object bddl's init sets ``hot`` starts 10–20 °C above its heat temperature
(``heated.py``: ``HEATED_SAMPLING_RANGE_MIN/MAX``), one set ``frozen`` 10–50 °C below its freeze temperature
(``frozen.py``).

The symbolic world has no temperature: a heat source gives an exposed object its own temperature after a
primitive (:mod:`mjx_world.thermal`). Its time unit is the primitive, taken as :data:`PRIMITIVE_S` seconds
(the 50 settle steps at OmniGibson's 30 Hz rendering rate the bridge adds after a placement). The state
keeps one counter per object, ``WorldState.clock`` (uint8[O]): how many more primitives its ``hot`` /
``frozen`` state holds away from any source. After every primitive (after :func:`mjx_world.thermal.settle`):

* an object a source acts on gets the count its source's temperature gives (:func:`lapse`, the source the
  thermal pass chose: the one farthest from room temperature; 0 where the source leaves it neither hot nor
  frozen);
* every other object's count goes down by one, and where it reaches 0 from 1 the object is no longer ``hot``
  nor ``frozen``. A count of 0 stays 0 and clears nothing: a state no temperature stands behind (a hand-built
  world) stays as it is.

The generator starts the init's ``hot`` / ``frozen`` objects at the middle of OmniGibson's sampling ranges
(15 °C above the heat temperature, 30 °C below the freeze temperature; :func:`initial_clock`). A count is at
most :data:`CLOCK_MAX`; a threshold on the far side of room temperature never lapses, and gets that count.
``cooked`` stays (OmniGibson's is the maximum temperature reached). The pass runs for a task with a heat
source or sink, or with an object that can be hot or frozen (``ThermalStatics.ambient``, static).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from mjx_world import thermal as TH
from mjx_world.predicates import UNARY_SLOT

ROOM_C = 23.0                 # OmniGibson's DEFAULT_TEMPERATURE
DECAY_PER_S = 0.02            # OmniGibson's TEMPERATURE_DECAY_SPEED
PRIMITIVE_S = 50.0 / 30.0     # seconds one primitive takes in the symbolic world
HEATED_START_C = 15.0         # middle of OmniGibson's HEATED_SAMPLING_RANGE (10-20 °C above heat_temperature)
FROZEN_START_C = 30.0         # middle of OmniGibson's frozen sampling range (10-50 °C below freeze_temperature)
CLOCK_MAX = 255               # uint8
_HOT, _FROZEN = UNARY_SLOT["hot"], UNARY_SLOT["frozen"]


def lapse(start_c, threshold_c):
    """Primitives after which an object at ``start_c`` away from any source has crossed ``threshold_c`` on its
    way to room temperature (JAX, broadcasting; float32 in, int32 out): the least ``n`` with
    ``|T(n) - 23| < |threshold - 23|``; 0 where ``start_c`` is not beyond the threshold, :data:`CLOCK_MAX`
    where the threshold is not on the start's side of room temperature (never crossed)."""
    d0, dt = jnp.abs(start_c - ROOM_C), jnp.abs(threshold_c - ROOM_C)
    same_side = (start_c - ROOM_C) * (threshold_c - ROOM_C) > 0
    n = jnp.floor(jnp.log(jnp.maximum(d0, 1e-6) / jnp.maximum(dt, 1e-6)) / (DECAY_PER_S * PRIMITIVE_S)) + 1
    n = jnp.where(same_side, jnp.clip(n, 1, CLOCK_MAX), CLOCK_MAX)
    return jnp.where(d0 >= dt, n, 0).astype(jnp.int32)


def source_count(th, temp):
    """int32[O]: the count an object gets from a source at ``temp`` (float32[O]): how long its ``hot`` lasts
    when the source heats it, its ``frozen`` when it freezes it, else 0."""
    hot = th.heatable & (temp >= th.heat_c)
    frozen = th.freezable & (temp <= th.freeze_c)
    return jnp.where(hot, lapse(temp, th.heat_c), jnp.where(frozen, lapse(temp, th.freeze_c), 0))


def initial_clock(th, unary):
    """uint8[..., O]: the init's counts (``unary`` bool[..., NU, O]): a ``hot`` object from 15 °C above its heat
    temperature, a ``frozen`` one from 30 °C below its freeze temperature, every other object 0."""
    hot = lapse(jnp.asarray(th.heat_c) + HEATED_START_C, th.heat_c)
    frozen = lapse(jnp.asarray(th.freeze_c) - FROZEN_START_C, th.freeze_c)
    u_hot, u_frozen = unary[..., _HOT, :], unary[..., _FROZEN, :]
    n = jnp.where(u_hot & th.heatable, hot, jnp.where(u_frozen & th.freezable, frozen, 0))
    return n.astype(jnp.uint8)


def relax(th, exposed_count, hit, clock, unary):
    """The ambient pass (JAX): ``(unary, clock uint8[O])`` after one primitive. ``hit`` bool[O]: a source acts
    on the object now; ``exposed_count`` int32[O]: the count its source gives (:func:`source_count`)."""
    was = clock.astype(jnp.int32)
    lapsed = ~hit & (was == 1)
    new = jnp.where(hit, exposed_count, jnp.maximum(was - 1, 0)).astype(jnp.uint8)
    keep = ~lapsed
    return unary.at[_HOT].set(unary[_HOT] & keep).at[_FROZEN].set(unary[_FROZEN] & keep), new


def settle(th, present, binary, unary, clock):
    """:func:`mjx_world.thermal.settle`, then the ambient pass (:func:`relax`), the exposure test done once
    (JAX): ``(unary, clock)``. Without ``th.ambient`` (static) it is the thermal pass alone."""
    o = present.shape[-1]

    def act(u):
        hit, temp = TH.hit_temperature(th, present, binary, u)
        return TH.apply(th, hit, temp, u), hit, source_count(th, temp)

    def idle(u):
        return u, jnp.zeros(o, bool), jnp.zeros(o, jnp.int32)

    unary, hit, count = jax.lax.cond(jnp.any(jnp.asarray(th.source)), act, idle, unary)
    if not th.ambient:
        return unary, clock
    return relax(th, count, hit, clock, unary)
