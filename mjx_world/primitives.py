"""The world's dynamics in JAX: one step function for every primitive, driven by :data:`mjx_world.profiles.TABLE`.

Each primitive is ``fn(state, args, key) -> (state, status, failure_code)`` over a :class:`WorldState`
(``args: int32[A]``, the object is ``args[0]``; -1 = absent, -2 = unresolvable name). Preconditions are the
row's ``checks`` in order (first failing one gives the code, :mod:`mjx_world.checks`); the effect is one row of
:data:`mjx_world.effects.EFFECT_PARAMS`, whose relation change is a small edit of the bit rows
(:mod:`mjx_world.relations`). Static per-task data (abilities, fixedness, floors) is a
:class:`mjx_world.statics.WorldStatics`, passed in. This module is the dispatch: the profile tables
(:func:`compile_tables`), the noise (:class:`NoiseConfig`) and :func:`step_with`; it also re-exports the
public names of those modules.

Shapes: O objects, NB binary predicates, NU unary predicates (see :mod:`mjx_world.state`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile import status as S
from bt_compile.library import PRIMITIVES as LIBRARY_PRIMITIVES
from bt_compile.pytree import pytree_dataclass
from mjx_world import failures as F
from mjx_world import fire as FI   # hook (cover): on_fire, mjx_world/fire.py
from mjx_world import particles as P
from mjx_world import profiles
from mjx_world import quantity as QU   # hook (cover): a diced object fills its vessel
from mjx_world import ambient as AM   # hook (cover): heat then ambient cooling, mjx_world/ambient.py
from mjx_world import transitions as TR
from mjx_world.checks import CHECK_INDEX, CHECK_NAMES, _all_checks, evaluate_check
from mjx_world.effects import (APPROACH_M, EFFECT_PARAMS, HAND_OFFSET, NEXTTO_DX, ONTOP_DZ, UNDER_DZ, _apply_delta, _effect_delta,
                               apply_effect, floor_of_room, particle_sets)
from mjx_world.relations import (_CONTAINS, _FILLED, _FUTURE, _INSIDE, _TOGGLED, SUPPORT, _apply_edit, _edit,
                                 _materialize, _select, _select_small)
from mjx_world.predicates import UNARY_SLOT
from mjx_world.state import WorldState
from mjx_world.statics import (CONTAINER_SYNSET, GROUND_CATEGORIES, WorldStatics, has_dynamics, make_statics,
                               statics_from_task)

__all__ = ["PRIMITIVES", "PRIMITIVE_ID", "NoiseConfig", "NO_NOISE", "ProfileTables", "compile_tables", "step_with",
           "make_step", "primitive_fn",
           # re-exported from the modules of the step
           "CHECK_INDEX", "CHECK_NAMES", "evaluate_check", "APPROACH_M", "EFFECT_PARAMS", "HAND_OFFSET", "NEXTTO_DX",
           "ONTOP_DZ", "UNDER_DZ", "apply_effect", "floor_of_room", "particle_sets", "SUPPORT", "CONTAINER_SYNSET",
           "GROUND_CATEGORIES", "WorldStatics", "has_dynamics", "make_statics", "statics_from_task"]

#: Primitive names; index = primitive id (bt_compile.library order).
PRIMITIVES: tuple[str, ...] = tuple(LIBRARY_PRIMITIVES)
PRIMITIVE_ID: dict[str, int] = {p: i for i, p in enumerate(PRIMITIVES)}


@dataclass(frozen=True)
class NoiseConfig:
    """Action-failure noise: each executed primitive fails with probability ``per_primitive.get(name, prob)``
    once its preconditions hold (code ``noise``; PLACE_* in the ``omnigibson`` profile then drop the object)."""

    prob: float = 0.0
    per_primitive: tuple[tuple[str, float], ...] = field(default=())

    def table(self) -> np.ndarray:
        """float32[P + 1]: failure probability per primitive id (last entry: unknown leaves, 0)."""
        p = np.full(len(PRIMITIVES) + 1, float(self.prob), np.float32)
        for name, q in self.per_primitive:
            p[PRIMITIVE_ID[name]] = q
        p[-1] = 0.0
        return p

    @property
    def active(self) -> bool:
        return self.prob > 0 or any(q > 0 for _, q in self.per_primitive)


NO_NOISE = NoiseConfig()


@pytree_dataclass
class ProfileTables:
    """The table of one profile compiled to arrays over primitive ids (row P = unknown leaf)."""

    checks: np.ndarray     # int32[P+1, K] check index per position, -1 padding
    codes: np.ndarray      # int32[P+1, K] failure code per position
    release: np.ndarray    # bool[P+1, K]  the object is already released when that check fails
    effect: np.ndarray     # int32[P+1, 7] EFFECT_PARAMS row
    retarget: np.ndarray   # bool[P+1]
    noise_release: np.ndarray  # bool[P+1]


def compile_tables(profile: str, names: tuple[str, ...] = PRIMITIVES) -> ProfileTables:
    """The rows of ``profile`` as arrays. The check axis has the width of the longest row of *every* profile,
    so the tables of all profiles have one shape and one compiled runner serves them all."""
    rows = [profiles.semantics(profile, p) for p in names] + [profiles.UNKNOWN]
    k = max(1, max(len(profiles.semantics(q, p).checks) for q in profiles.PROFILES for p in names))
    checks = np.full((len(rows), k), -1, np.int32)
    codes = np.zeros((len(rows), k), np.int32)
    release = np.zeros((len(rows), k), bool)
    for i, r in enumerate(rows):
        for j, (c, on_fail) in enumerate(r.checks):
            checks[i, j], codes[i, j], release[i, j] = CHECK_INDEX[c], profiles.CHECKS[c][0], on_fail == "release"
    effect = np.array([EFFECT_PARAMS[r.effect] for r in rows], np.int32)
    return ProfileTables(checks, codes, release, effect, np.array([r.retarget_held for r in rows]),
                         np.array([r.on_noise == "release" for r in rows]))


_RELEASE_ROW, _NONE_ROW = (np.array(EFFECT_PARAMS[e], np.int32) for e in ("release", "none"))


def step_with(state: WorldState, primitive, args, key, st: WorldStatics, tb: ProfileTables, probs, skip=None):
    """One primitive execution with every table a (possibly traced) argument, so one compiled program
    serves every task and profile: ``-> (state, status, code)``. ``probs``: float32[P+1] noise per row, or an
    outcome model's table (:class:`mjx_world.outcomes.OutcomeTable`: per-step probabilities from the target's
    properties and the state; a *silent* row reports SUCCESS and leaves the object released: drift).

    The outcome (effect / release on failure / unchanged) is chosen as an effect row (:data:`EFFECT_PARAMS`),
    so only that one is computed (:func:`mjx_world.effects._effect_delta`, inside :func:`_materialize`'s fusion
    boundary: the navigation and the op as per-lane values and the :class:`_Edit` of the relations); outside it
    the wide fields are written from those values (:func:`mjx_world.effects._apply_delta`) and the bit rows
    once (:func:`_apply_edit`). ``skip`` (bool[], optional): leave the
    world unchanged (the world leaf's condition calls), without a select over the whole state."""
    n = tb.retarget.shape[0] - 1
    row = jnp.where((primitive >= 0) & (primitive < n), primitive, n)
    arg = jnp.asarray(args, jnp.int32)[0]
    t = jnp.where(jnp.asarray(tb.retarget)[row] & (arg == state.held) & (arg >= 0) & (state.agent_near >= 0),
                  state.agent_near, arg)
    psets = particle_sets(state, st, t, jnp.asarray(tb.effect)[row, 2])          # once for checks and effect
    oks_all = _all_checks(state, st, t, arg, psets=psets)                          # bool[NC]
    idx = jnp.asarray(tb.checks)[row]                                              # int32[K]
    oks = jnp.where(idx >= 0, oks_all[jnp.clip(idx, 0)], True)                     # bool[K]
    ok = jnp.all(oks)
    first = jnp.argmin(oks)
    if hasattr(probs, "prob"):      # an outcome model's table (mjx_world.outcomes.OutcomeTable)
        active, view, silent = probs.active, probs.view(state, t), probs.silent_row(row)
        p = lambda v: probs.prob_of(v, st, row, t)
    else:                           # uniform noise: float32[P+1]
        probs = jnp.asarray(probs)
        active, view, silent = jnp.any(probs > 0), (), jnp.zeros((), bool)
        p = lambda v: probs[row]
    # without noise (all probabilities 0, uniform < 0 never holds) skip the draw; a real branch whenever the
    # table is not batched (the episode runner), else both sides are computed and selected. The branch takes
    # the model's small view of the state, not the state (see OutcomeTable.view).
    noisy = jax.lax.cond(active, lambda k, v: jax.random.uniform(k) < p(v), lambda k, v: jnp.zeros((), bool),
                         key, view)
    # a silent modelled failure (drift) reports success and leaves the object released where it fell
    drift = noisy & silent
    fail_release = jnp.where(ok, noisy & (jnp.asarray(tb.noise_release)[row] | drift),
                             jnp.asarray(tb.release)[row, first])
    apply = ok & ~noisy
    if skip is not None:
        apply, fail_release = apply & ~skip, fail_release & ~skip
    # the outcome is one effect row (the primitive's, a release, or nothing), applied by the one effect path
    params = jnp.where(apply, jnp.asarray(tb.effect)[row], jnp.where(fail_release, _RELEASE_ROW, _NONE_ROW))
    (nv, od), edit = _materialize(lambda: _effect_delta(state, st, t, params, psets))
    out = _apply_delta(state, nv, od).replace(rel=_apply_edit(state.rel, edit))
    if st.dynamic:      # sources, washers, recipes (static: tasks without any compile without these passes)
        b, u, pose, clock = _after_step(st, out.present, out.binary, out.unary, out.pose, out.clock)
        out = out.replace(binary=b, unary=u, pose=pose, clock=clock)
        if skip is not None:    # a skipped leaf (a condition) leaves the world as it was
            out = out.replace(**{f: jnp.where(skip, getattr(state, f), getattr(out, f))
                                 for f in ("rel", "flags", "pose", "clock")})
    code = jnp.where(ok, jnp.where(noisy & ~drift, F.NOISE, F.NONE),
                     jnp.asarray(tb.codes)[row, first]).astype(jnp.int32)
    status = jnp.where(code == F.NONE, S.SUCCESS, S.FAILURE).astype(jnp.int32)
    return out, status, code


def _after_step(st: WorldStatics, present, binary, unary, pose, clock):
    """What the world does by itself after a primitive: heat sources and sinks act (:mod:`mjx_world.thermal`),
    running particle sources fill what is in them, washers and dryers run (:mod:`mjx_world.particles`), and
    the task's transition rules fire (:mod:`mjx_world.transitions`). Skipped at trace time for a task without
    any (``st.dynamic``, static); otherwise each pass skips itself when its own tables are empty."""
    if not st.dynamic:
        return binary, unary, pose, clock
    pt = st.particles
    u, clock = AM.settle(st.thermal, present, binary, unary, clock)   # hook (cover): heat, ambient cooling
    u = FI.ignite(st.fire, st.thermal, present, binary, u)      # hook (cover): fires start and spread
    b = P.fill_from_sources(pt, st.fillable, present, binary, u, _INSIDE, _FILLED, _CONTAINS, _TOGGLED)
    b, u = P.launder(pt, present, b, u, _TOGGLED, st.particle_remover, UNARY_SLOT["real"], _FUTURE)
    b1, u1, pose = TR.fire(st.transitions, st.thermal, present, b, u, pose, unary_start=unary)
    return QU.fill_by_cut(st.quantity, present, b, u, b1, u1), u1, pose, clock   # hook (cover)


def make_step(st: WorldStatics, profile: str = "omnigibson", noise: NoiseConfig = NO_NOISE):
    """``step(state, primitive_id, args, key) -> (state, status, code)`` for a traced primitive id (ids outside
    the library, e.g. ``UNKNOWN_LEAF``, fail as ``unknown_primitive``). One fused computation for all rows."""
    tb = compile_tables(profile)
    probs = noise.table()
    return lambda state, primitive, args, key: step_with(state, primitive, args, key, st, tb, probs)


def primitive_fn(name: str, st: WorldStatics, profile: str = "omnigibson", noise: NoiseConfig = NO_NOISE):
    """The pure function of primitive ``name`` under ``profile``: ``(state, args, key) -> (state, status, code)``."""
    step = make_step(st, profile, noise)
    pid = PRIMITIVE_ID.get(name, -1)
    return lambda state, args, key: step(state, jnp.asarray(pid, jnp.int32), args, key)
