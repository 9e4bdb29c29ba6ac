"""Quantities where the symbolic world can know them: a diced object fills the vessel it was cut in.

OmniGibson's ``Filled(container, system)`` holds when the system's particles take up at least
:data:`FILL_PROPORTION` (``VOLUME_FILL_PROPORTION`` = 0.2, ``object_states/filled.py``) of the container's
fillable volume; ``Contains`` at the first particle. A diceable object cut by a slicer becomes its diced
system's particles where it was (``DicingRule``), as much of it as the object was. The symbolic world has no
amounts, but it has every object's size (bddl's inventory bounding boxes, :mod:`mjx_world.sizes`), so it can
decide this one case (docs/omnigibson-semantics.md (g)):

* after the transition rules fired (:func:`fill_by_cut`), a container that an object was inside when a cut
  rule diced it, and that now contains the diced system, is also *filled* with it when the object's
  bounding-box volume is at least :data:`FILL_PROPORTION` of the container's (:attr:`QuantityStatics.fills`;
  bounding boxes on both sides, so the proxy over-estimates neither alone: a steak is 91 % of a bowl, an onion
  29 %, a carrot 8 % of a mason jar).

Amounts do not add up (two carrots diced into one jar do not fill it: that needs a per-object amount in the
state).

POUR (``strict``) empties its source where the sizes decide it (:func:`poured_out`). OmniGibson's
``Contains`` ends with the last particle leaving, ``Filled`` below 20 % of the volume. A source that merely
*contains* a system (under 20 % of its volume) pours all of it out: it no longer contains it. A *filled* one
pours all of it when the target's bounding box is at least as big as its own (the target takes everything),
and keeps it, filled, when it is bigger than the target (a bucket of wine for four bottles:
:attr:`QuantityStatics.bigger`). What the source is a particle source or applier of, or an ``insource`` of
(a sink, a sprayer), it keeps producing. FLIP empties everything.
"""
from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from bt_compile.pytree import pytree_dataclass, static_field
from mjx_world import sizes
from mjx_world import transitions as TR
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT

FILL_PROPORTION = 0.2          # OmniGibson's Filled.VOLUME_FILL_PROPORTION
_INSIDE, _CONTAINS, _FILLED = BINARY_SLOT["inside"], BINARY_SLOT["contains"], BINARY_SLOT["filled"]
_FUTURE, _SLICED = UNARY_SLOT["future"], UNARY_SLOT["sliced"]


@pytree_dataclass
class QuantityStatics:
    """Per-task quantity tables; O x O each."""

    dices_into: np.ndarray      # bool[x, s]: a cut rule of the task makes object x into system s
    fills: np.ndarray           # bool[x, c]: x's volume is at least FILL_PROPORTION of fillable c's
    bigger: np.ndarray          # bool[s, t]: s's bounding box is bigger than t's (a filled s keeps some after
                                #             a POUR into t)
    #: static: some object of the task can fill something by being cut (the pass is traced only then)
    active: bool = static_field(default=False)


def empty_quantity(capacity: int) -> QuantityStatics:
    z = np.zeros((capacity, capacity), bool)
    return QuantityStatics(z, z.copy(), z.copy(), active=False)


def quantity_tables(volumes, fillable, ts: TR.TransitionStatics) -> QuantityStatics:
    """From per-slot bounding-box ``volumes`` (m³), ``fillable`` bool[O] and the task's rules ``ts``."""
    o = int(np.asarray(fillable).shape[0])
    vol = np.zeros(o, np.float64)
    v = np.asarray(volumes, np.float64)[:o]
    vol[: v.shape[0]] = v
    kind = np.asarray(ts.kind)
    dices = np.zeros((o, o), bool)
    for r in np.flatnonzero(kind == TR.KIND_CUT):
        dices |= np.asarray(ts.inp)[r, 0][:, None] & np.asarray(ts.out_sys)[r][None, :]
    fills = (np.asarray(fillable, bool)[None, :] & (vol[None, :] > 0)
             & (vol[:, None] >= FILL_PROPORTION * vol[None, :]) & dices.any(axis=1)[:, None])
    np.fill_diagonal(fills, False)
    bigger = vol[:, None] > vol[None, :]
    return QuantityStatics(dices, fills, bigger, active=bool(fills.any()))


def tables_from_task(task, ts: TR.TransitionStatics) -> QuantityStatics:
    ext, _ = sizes.slot_extents(task)
    vol = np.prod(np.asarray(ext, np.float64), axis=-1)
    fillable = np.zeros(int(task.capacity), bool)
    f = np.asarray(task.abilities.get("fillable", fillable), bool)
    fillable[: f.shape[0]] = f
    return quantity_tables(vol, fillable, ts)


def fill_by_cut(qs: QuantityStatics, present, b0, u0, b, u):
    """The binary relations after cut objects filled their containers (JAX; returns the new ``b``). ``b0`` /
    ``u0``: the relations before the transition rules fired, ``b`` / ``u`` after. The identity unless
    ``qs.active``."""
    if not qs.active:
        return b
    diced = present & ~u0[_FUTURE] & u[_FUTURE] & u0[_SLICED]                      # [x] cut and used up now
    big = diced[:, None] & b0[_INSIDE] & jnp.asarray(qs.fills)                     # [x, c]
    new = jnp.einsum("xc,xs->cs", big.astype(jnp.int32), jnp.asarray(qs.dices_into).astype(jnp.int32)) > 0
    return b.at[_FILLED].set(b[_FILLED] | (new & b[_CONTAINS]))


def poured_out(qs: QuantityStatics, h, t, poured, contains_h, filled_h, keeps_h):
    """bool[O]: the systems that leave the held object ``h`` when it pours ``poured`` (bool[O]) at ``t`` (JAX):
    those it contains or is filled with, except what it produces (``keeps_h``: a source / applier / insource
    of it) and what it is filled with and keeps because it is bigger than ``t`` (module docstring)."""
    o = poured.shape[-1]
    bigger = jnp.asarray(qs.bigger)[jnp.clip(h, 0, o - 1), jnp.clip(t, 0, o - 1)]
    return poured & (contains_h | filled_h) & ~keeps_h & ~(filled_h & bigger)
