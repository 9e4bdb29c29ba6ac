"""The outcome model: where OmniGibson's primitives fail or drift, as a small table of parameters.

docs/robustness.md says where OmniGibson's outcomes vary and why (with citations). This module turns that into
per-step failure probabilities of the world's dynamics, for randomized instances (the canonical instance 0
stays deterministic: the sweep runs it without the model, as it does with uniform noise).

A primitive step whose preconditions hold *fails by the model* with probability ``sigmoid(logit)``:

| family | primitives | logit |
|---|---|---|
| ``inside`` | PLACE_INSIDE into a receptacle | ``inside_bias + inside_fill * log(fill) + inside_closed * closed`` |
| ``ontop`` | PLACE_ON_TOP | ``ontop_bias + ontop_fill * log(fill)`` |
| ``grasp`` | GRASP of a graspable object | ``grasp`` |
| ``articulate`` | OPEN / CLOSE | ``articulate`` |

Why (docs/robustness.md): OnTop / Inside sampling looks for a collision-free pose and falls back to a drop
that may leave the object outside; GRASP's post-check finds no / the wrong object in hand; a joint may not
reach its threshold after settling.

``fill`` = (footprint of the held object + footprints of what already is inside / on top of the target) /
footprint of the target (footprints: x * y extents of :mod:`mjx_world.sizes`, bddl's asset inventory), so
crowded and small receptacles lose more; ``closed``: the target is openable and not open (only reachable in
the ``omnigibson`` profile, which never checks it). Every logit is a function of the task statics and the
current state only; the parameters are the same for every task (``data/outcomes.json``, fitted on the 115
recorded verdicts by :mod:`mjx_world.outcome_fit`, ``python -m bench.thesis.calibration --fit``).

What a modelled failure does follows the executor: in ``omnigibson`` PLACE_INSIDE / PLACE_ON_TOP *drift*:
OmniGibson's last fallback reports success (docs/omnigibson-primitives.md, PLACE_INSIDE and PLACE_ON_TOP), so
the step returns SUCCESS and the object ends on the floor (no BT node can react). Everywhere else the step
FAILS with code ``noise`` and the profile's ``on_noise`` effect (omnigibson: the object is released; strict:
the hand keeps it), so Retry / Fallback can recover.

Hook into the world: :meth:`OutcomeModel.outcome_table` makes an :class:`OutcomeTable` (a pytree of arrays,
traced like the uniform noise table it replaces in ``WorldContext.noise``); ``primitives.step_with`` calls
:meth:`OutcomeTable.prob` and :meth:`OutcomeTable.silent_row`. :mod:`mjx_world.reference` implements the same
model with its own code (tests/mjx_world/test_outcomes.py checks agreement in distribution).
"""
from __future__ import annotations

import functools
import json
import pathlib
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile.pytree import pytree_dataclass
from mjx_world import sizes
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.primitives import PRIMITIVE_ID, PRIMITIVES
from mjx_world.state import col, flag

#: parameter names (logits); order = the theta vector of the fit
PARAMS: tuple[str, ...] = ("inside_bias", "inside_fill", "inside_closed", "ontop_bias", "ontop_fill", "grasp",
                           "articulate")
#: family codes
NONE, INSIDE, ONTOP, GRASP, ARTICULATE = range(5)
FAMILY_NAMES = ("none", "inside", "ontop", "grasp", "articulate")
FAMILY_OF: dict[str, int] = {"PLACE_INSIDE": INSIDE, "PLACE_ON_TOP": ONTOP, "GRASP": GRASP, "OPEN": ARTICULATE,
                             "CLOSE": ARTICULATE}
#: primitives whose modelled failure is silent drift in a profile (the step reports SUCCESS)
SILENT: dict[str, frozenset[str]] = {"omnigibson": frozenset({"PLACE_INSIDE", "PLACE_ON_TOP"}),
                                     "strict": frozenset()}
MIN_AREA = 1e-4          # m^2: substances and padding slots
FILL_RANGE = (1e-3, 1e3)
OFF_LOGIT = -30.0        # a bias at or below OFF_LOGIT / 2 never fires (probability exactly 0)
#: the default of a missing parameter: biases off, slopes 0
DEFAULTS = dict(inside_bias=OFF_LOGIT, inside_fill=0.0, inside_closed=0.0, ontop_bias=OFF_LOGIT, ontop_fill=0.0,
                grasp=OFF_LOGIT, articulate=OFF_LOGIT)
DATA = pathlib.Path(__file__).parent / "data" / "outcomes.json"
_INSIDE_SLOT, _ONTOP_SLOT = BINARY_SLOT["inside"], BINARY_SLOT["ontop"]
_OPEN_SLOT = UNARY_SLOT["open"]
#: family -> index of its bias parameter (NONE: a slot that is always off)
_BIAS = np.array([0, 0, 3, 5, 6], np.int32)


def sigmoid(x):
    return 1.0 / (1.0 + np.exp(-np.asarray(x, np.float64)))


def features(family: int, log_fill: float, closed: bool) -> np.ndarray:
    """float64[len(PARAMS)]: the step's logit is ``theta @ features`` (all zero: no risk)."""
    x = np.zeros(len(PARAMS))
    if family == INSIDE:
        x[[0, 1, 2]] = (1.0, log_fill, float(closed))
    elif family == ONTOP:
        x[[3, 4]] = (1.0, log_fill)
    elif family == GRASP:
        x[5] = 1.0
    elif family == ARTICULATE:
        x[6] = 1.0
    return x


@functools.lru_cache(maxsize=256)
def footprints(task) -> np.ndarray:
    """float32[O]: x * y extents (m^2) of every slot, at least :data:`MIN_AREA`."""
    ext, _ = sizes.slot_extents(task)
    ext = np.asarray(ext, np.float64)
    return np.maximum(ext[:, 0] * ext[:, 1], MIN_AREA).astype(np.float32)


@pytree_dataclass
class OutcomeTable:
    """The model for one task and profile as arrays (row P = unknown leaf)."""

    family: jax.Array   # int32[P+1]  FAMILY code per primitive row
    silent: jax.Array   # bool[P+1]   modelled failure reports SUCCESS (drift) instead of FAILURE
    theta: jax.Array    # float32[len(PARAMS)]
    area: jax.Array     # float32[O]  footprints
    uniform: jax.Array  # float32[P+1] explicit uniform noise per row (NoiseConfig; never silent)
    active: jax.Array   # bool[]      some parameter or uniform probability can fire

    def prob(self, state, st, row, t):
        """float32[]: failure probability of primitive row ``row`` at target ``t`` in ``state`` (preconditions
        are checked by the caller)."""
        return self.prob_of(self.view(state, t), st, row, t)

    @staticmethod
    def view(state, t):
        """What :meth:`prob_of` reads of ``state`` at target ``t``: (what is inside ``t``, what is on ``t``
        (bool[O] each), ``t`` open (bool[]), the held slot, present bool[O]). Small, so that the step's
        ``lax.cond`` over the draw takes these and not the world as operands (XLA copies a loop-carried array
        that a conditional takes before it is written in place)."""
        tc = jnp.clip(t, 0, state.capacity - 1)
        return (col(state, _INSIDE_SLOT, tc), col(state, _ONTOP_SLOT, tc), flag(state, _OPEN_SLOT, tc),
                state.held, state.present)

    def prob_of(self, view, st, row, t):
        """:meth:`prob` from :meth:`view`'s arrays."""
        inside, ontop, is_open, h, present = view
        o = present.shape[-1]
        tc = jnp.clip(t, 0, o - 1)
        hc = jnp.clip(h, 0, o - 1)
        fam = jnp.asarray(self.family)[row]
        area = jnp.asarray(self.area)
        th = jnp.asarray(self.theta)
        others = present & (jnp.arange(o) != h)
        rel = jnp.where(fam == INSIDE, inside, ontop)
        load = jnp.where(h >= 0, area[hc], 0.0) + jnp.sum(jnp.where(rel & others, area, 0.0))
        log_fill = jnp.log(jnp.clip(load / area[tc], *FILL_RANGE))
        closed = (jnp.asarray(st.openable)[tc] & ~is_open).astype(jnp.float32)
        valid = (t >= 0) & (t < o)
        logit = jnp.select(
            [fam == INSIDE, fam == ONTOP, fam == GRASP, fam == ARTICULATE],
            [th[0] + th[1] * log_fill + th[2] * closed, th[3] + th[4] * log_fill, th[5], th[6]], OFF_LOGIT)
        bias = th[jnp.asarray(_BIAS)[fam]]
        applies = valid & (bias > OFF_LOGIT / 2) & jnp.where(
            fam == INSIDE, jnp.asarray(st.receptacle)[tc],
            jnp.where(fam == GRASP, ~jnp.asarray(st.fixed)[tc] & ~jnp.asarray(st.agent)[tc], fam != NONE))
        model = jnp.where(applies, jax.nn.sigmoid(logit), 0.0)
        u = jnp.asarray(self.uniform)[row]
        return u + (1.0 - u) * model     # exactly ``u`` where the model does not apply

    def silent_row(self, row):
        return jnp.asarray(self.silent)[row]


def uniform_table(noise, task, profile: str, capacity: int | None = None) -> OutcomeTable:
    """A :class:`OutcomeTable` for ``noise`` (a ``primitives.NoiseConfig``): only its uniform probabilities, the
    model off. The episode runner always carries an OutcomeTable, so one compiled runner serves no noise,
    uniform noise and the outcome model alike."""
    t = NO_OUTCOMES.outcome_table(task, profile, capacity)
    u = np.asarray(noise.table(), np.float32)
    return t.replace(uniform=u, silent=np.zeros_like(t.silent), active=np.asarray(bool(np.any(u > 0))))


@dataclass(frozen=True)
class OutcomeModel:
    """Parameter values (logits, by name; missing ones are off). ``active`` like ``NoiseConfig.active``."""

    params: tuple[tuple[str, float], ...] = field(default=())

    def __post_init__(self):
        unknown = {n for n, _ in self.params} - set(PARAMS)
        if unknown:
            raise ValueError(f"unknown outcome parameters {sorted(unknown)}; expected {PARAMS}")

    @classmethod
    def from_theta(cls, theta) -> "OutcomeModel":
        return cls(tuple((n, float(v)) for n, v in zip(PARAMS, theta)))

    @property
    def theta(self) -> np.ndarray:
        d = {**DEFAULTS, **dict(self.params)}
        return np.array([d[n] for n in PARAMS], np.float64)

    @property
    def active(self) -> bool:
        return bool(np.any(self.theta[list(_BIAS[1:])] > OFF_LOGIT / 2))

    def logit(self, x: np.ndarray) -> float:
        """The logit of a step with :func:`features` ``x``; :data:`OFF_LOGIT` when its family is off."""
        return float(self.logits(np.asarray(x, np.float64)[None])[0])

    def logits(self, xs: np.ndarray) -> np.ndarray:
        """float64[n]: :meth:`logit` of each row of ``xs`` float64[n, len(PARAMS)] (a step's family is the first
        whose bias feature is set; none, or a family whose bias is off, gives :data:`OFF_LOGIT`)."""
        th = self.theta
        xs = np.asarray(xs, np.float64).reshape(-1, len(PARAMS))
        flags = xs[:, _BIAS[1:]] > 0                              # [n, 4]: families INSIDE..ARTICULATE
        fam = np.where(flags.any(axis=1), np.argmax(flags, axis=1) + 1, NONE)
        on = (fam != NONE) & (th[_BIAS[fam]] > OFF_LOGIT / 2)
        return np.where(on, xs @ th, OFF_LOGIT)

    def outcome_table(self, task, profile: str, capacity: int | None = None) -> OutcomeTable:
        """The model's arrays for ``task`` under ``profile`` (object axis padded to ``capacity``)."""
        n = len(PRIMITIVES)
        family = np.zeros(n + 1, np.int32)
        silent = np.zeros(n + 1, bool)
        for p, f in FAMILY_OF.items():
            family[PRIMITIVE_ID[p]] = f
            silent[PRIMITIVE_ID[p]] = p in SILENT[profile]
        area = footprints(task)
        cap = capacity or area.shape[0]
        area = np.pad(area, (0, cap - area.shape[0]), constant_values=1.0)
        th = self.theta
        return OutcomeTable(family, silent, th.astype(np.float32), area, np.zeros(n + 1, np.float32),
                            np.asarray(self.active))


NO_OUTCOMES = OutcomeModel()


@functools.lru_cache(maxsize=1)
def fitted() -> OutcomeModel:
    """The fitted parameters (``data/outcomes.json``, written by ``python -m bench.thesis.calibration --fit``)."""
    d = json.loads(DATA.read_text())
    return OutcomeModel(tuple((n, float(d["params"][n])) for n in PARAMS))
