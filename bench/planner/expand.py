"""Successors of a search state: every candidate macro step, evaluated with the world's own batched step.

A macro step is ``NAVIGATE_TO(x)`` (unless the agent is already near ``x``) then ``PRIMITIVE(x)``, as the
thesis' trees are written; it succeeds when both do. Primitive semantics are
:func:`mjx_world.primitives.step_with` under the profile with no noise (the semantics trees are scored with),
so a plan found here is valid in the simulator by construction.

Cost of an expansion (why large cooking tasks keep up):

* **Hand pruning.** A candidate whose primitive the profile's table (``Semantics.checks``) fails on the hand
  alone (``holding`` with an empty hand, ``hand_free`` while holding, ``hand_free_or_same`` holding another
  object, a target that is the held object) is not evaluated: the world would fail it, and only successful
  steps are edges. Roughly half of a task's candidates need the other hand state.
* **Static pruning.** A candidate whose target fails one of the profile's checks that read only the task's
  static abilities (:data:`STATIC_CHECKS`: a PLACE_INSIDE into an apple, a POUR onto what is neither fillable
  nor coverable, a CUT of what is not sliceable) fails in every state (:func:`static_feasible`, once per
  task), so it is never evaluated.
* **Held-tool pruning.** A candidate whose checks read a static ability of the held object (``tool_slicer``:
  CUT with something that is no slicer; ``tool_remover``: WIPE / SOAK_* with what removes nothing;
  ``screwable``) is not evaluated while the hand holds an object without it (:data:`HELD_CHECKS`).
* **Nothing to pour.** POUR (``has_particles``) with a held object that contains, is filled with, is a
  source of and applies no present system (:func:`mjx_world.particles.pourable` gives it nothing) is not
  evaluated.
* **Interchangeable objects.** Of the candidates that differ only by which of two objects interchangeable in
  the state they act on (:mod:`bench.planner.symmetry`: six identical prawns), only the representative's is
  evaluated; the others' successors are mirror images of its successor.
* **One navigation per target.** ``NAVIGATE_TO(x)`` depends on the state and ``x`` only, so it runs once per
  distinct target, not once per candidate, and each candidate starts from its target's navigated state.
* **Fixed chunks.** Lanes go through one jitted, vmapped step of :data:`CHUNK` lanes, the last call of a
  batch through one of :data:`SMALL_CHUNK` where the rest fits (padding lanes use primitive id -1, which the
  world fails as an unknown primitive), the task and profile tables traced arguments (as in
  :func:`mjx_world.evaluate.evaluate`): every task of one capacity (and table shape) shares two compiles,
  whatever its candidate count.

Worlds keep the task's own capacity (a multiple of 8), not the episode runner's bucket: a step's cost grows
with the square of the capacity (a 40-slot cooking task padded to 64 expanded 2.7x slower).
"""
from __future__ import annotations

import functools
import time

import jax
import numpy as np

from bt_compile import status as S
from bt_compile.platform import lowering_for
from mjx_world import predicates
from mjx_world.evaluate import make_context
from mjx_world.generator import canonical_state
from mjx_world.primitives import PRIMITIVE_ID, step_with
from mjx_world.profiles import semantics

from . import symmetry, tables

#: lanes of one batched step call (a multiple of 8; one compile per task capacity)
CHUNK = 32
#: lanes of the last call of a batch where the rest fits (a step costs every lane, padding included: six
#: navigations run in one call of 8 lanes, not 32); a second compile per task capacity
SMALL_CHUNK = 8

_NAVIGATE = PRIMITIVE_ID["NAVIGATE_TO"]
#: relations whose row of the held object lists what it pours (:func:`mjx_world.particles.pourable`)
_HOLD_SLOTS = [predicates.BINARY_SLOT[p] for p in ("contains", "filled", "insource")]


@functools.lru_cache(maxsize=None)
def _batched_step():
    """``step(states[K], primitive[K], args[K, 2], ctx) -> (states[K], status[K])``: the world's own
    :func:`mjx_world.primitives.step_with`, vmapped and jitted once; the task and profile tables are traced
    arguments, so every task of one capacity shares one compile."""

    def one(state, prim, args, ctx):
        key = jax.random.PRNGKey(0)  # noise-free context: the key is never used for a draw that matters
        # traced for the default device's platform only (its arguments are uncommitted host arrays)
        with lowering_for(jax.default_backend()):
            out, status, _code = step_with(state, prim, args, key, ctx.statics, ctx.tables, ctx.noise)
        return out, status

    return jax.jit(jax.vmap(one, in_axes=(0, 0, 0, None)))



def target_abilities(st) -> dict[str, np.ndarray]:
    """The checks of :data:`mjx_world.profiles.CHECKS` that read only the target's static abilities (no state,
    no hand), as :func:`mjx_world.checks.evaluate_check` computes them from the task's statics: name -> bool[O]
    over the slots. A target failing one fails that primitive in every state of the task."""
    a = {n: np.asarray(getattr(st, n), bool) for n in ("openable", "toggleable", "sliceable", "particle_source",
                                                        "receptacle", "fillable", "cloth")}
    coverable = np.asarray(st.particles.coverable, bool)
    return {**a, "graspable": ~np.asarray(st.fixed, bool) & ~np.asarray(st.agent, bool),
            "source_or_applier": a["particle_source"] | np.asarray(st.particles.applier, bool),
            "heat_source": np.asarray(st.thermal.source, bool),
            "heat_element": ~np.asarray(st.thermal.needs_inside, bool),
            "coverable": coverable, "pour_target": a["fillable"] | coverable,
            "hang_support": np.asarray(st.fixed, bool) | np.asarray(st.hook, bool)}


def static_feasible(profile, candidates: list[tuple[str, int]], statics) -> np.ndarray:
    """bool[K]: the candidates whose target passes every static check (:func:`target_abilities`) of its
    primitive's row under ``profile``; the others fail in every state."""
    ab = target_abilities(statics)
    ok = np.ones(len(candidates), bool)
    for k, (prim, obj) in enumerate(candidates):
        if obj >= 0:
            ok[k] = all(bool(ab[c][obj]) for c, _f in semantics(profile, prim).checks if c in ab)
    return ok


#: checks that read only a static ability of the held object: check name -> the statics field
HELD_CHECKS = {"tool_slicer": "slicer", "tool_remover": "particle_remover", "screwable": "screwable"}


def held_rules(profile, candidates: list[tuple[str, int]], statics) -> np.ndarray:
    """bool[K, O]: candidate ``k`` can pass its :data:`HELD_CHECKS` with object ``o`` in hand (all True where
    its primitive has none)."""
    cap = int(np.asarray(statics.fixed).shape[-1])
    out = np.ones((len(candidates), cap), bool)
    for k, (prim, _obj) in enumerate(candidates):
        for c, _f in semantics(profile, prim).checks:
            if c in HELD_CHECKS:
                out[k] &= np.asarray(getattr(statics, HELD_CHECKS[c]), bool)
    return out


def hand_rule(profile, primitive: str) -> tuple[bool, bool, bool, bool]:
    """What ``primitive``'s checks under ``profile`` ask of the hand alone: (needs an object in hand, needs an
    empty hand, needs an empty hand or the target in it, the target must not be the held object)."""
    checks = {name for name, _on_fail in semantics(profile, primitive).checks}
    return ("holding" in checks, "hand_free" in checks, "hand_free_or_same" in checks,
            bool(checks & {"target_not_held", "tool_not_target"}))


def _take(tree, idx: np.ndarray):
    return jax.tree_util.tree_map(lambda x: x[idx], tree)


class Expander:
    """All candidate macro steps of one state: ``expander(state) -> (index int[m], states[m], ok bool[m])``,
    the candidates the hand leaves possible (indices into ``candidates``), their successor states (a numpy
    pytree with a leading axis) and whether the macro step succeeded; ``navigates(state)`` says which
    candidates start with a NAVIGATE_TO."""

    def __init__(self, task, profile, candidates: list[tuple[str, int]], chunk: int | None = None,
                 small_chunk: int | None = None):
        # None: the module's CHUNK / SMALL_CHUNK as they are now (a test session may set both to one width: one
        # compile of the step per task signature instead of two)
        self.task, self.candidates = task, candidates
        self.chunk = CHUNK if chunk is None else chunk
        self.small_chunk = SMALL_CHUNK if small_chunk is None else small_chunk
        self.ctx = make_context(task, profile, capacity=int(task.capacity))
        self.prims = np.array([PRIMITIVE_ID[p] for p, _ in candidates], np.int32)
        self.objs = np.array([o for _, o in candidates], np.int32)
        rules = np.array([hand_rule(profile, p) for p, _ in candidates], bool).reshape(len(candidates), 4)
        self.needs_held, self.needs_free, self.free_or_same, self.not_held = rules.T.reshape(4, len(candidates))
        self.lanes = 0   # lanes evaluated so far (search effort; padding excluded)
        self.static_ok = static_feasible(profile, candidates, self.ctx.statics)
        self.held_ok = held_rules(profile, candidates, self.ctx.statics)
        self.classes = symmetry.static_classes(task, self.ctx.statics)
        cap = int(task.capacity)
        self._index = np.full((len(PRIMITIVE_ID) + 1, cap), -1, np.int64)   # (primitive id, slot) -> candidate
        for k, (p, o) in enumerate(candidates):
            if o >= 0:
                self._index[PRIMITIVE_ID[p], o] = k
        self.mirrored = 0   # candidates left out as mirror images so far
        self.pours = np.array([semantics(profile, p).effect == "pour" and
                               any(c == "has_particles" for c, _f in semantics(profile, p).checks)
                               for p, _ in candidates], bool)
        # GRASP of what is already in hand changes nothing but the clock: a wait, of use only where time
        # passing can help (tables.lapse_helps)
        self.no_wait = not tables.lapse_helps(task)
        pt = self.ctx.statics.particles
        self._gives = np.asarray(pt.makes, bool) | np.asarray(pt.applies, bool)     # bool[O, O] holder -> system

    def navigates(self, state) -> np.ndarray:
        """bool[K]: candidate ``k`` navigates to its target first (it has one, and the agent is not near it)."""
        return (self.objs >= 0) & (self.objs != int(state.agent_near))

    def feasible(self, held: int) -> np.ndarray:
        """bool[K]: the candidates whose hand checks pass with ``held`` in hand (-1: empty), static ones aside."""
        if held < 0:
            return ~self.needs_held
        return (~self.needs_free & (~self.free_or_same | (self.objs == held)) & ~(self.not_held & (self.objs == held))
                & self.held_ok[:, held])

    def mirrors(self, state) -> np.ndarray:
        """bool[K]: candidates on an object that is interchangeable in ``state`` with a lower slot
        (:func:`bench.planner.symmetry.representatives`) whose same step is a candidate too."""
        if not self.classes or not len(self.candidates):
            return np.zeros(len(self.candidates), bool)
        rep = symmetry.representatives(self.classes, state, int(self.task.capacity))
        objs = np.maximum(self.objs, 0)
        r = rep[objs]
        return (self.objs >= 0) & (r != objs) & (self._index[self.prims, r] >= 0)

    def gives_nothing(self, state) -> bool:
        """The held object has nothing to pour (:func:`mjx_world.particles.pourable` of its rows is empty)."""
        h = int(state.held)
        if h < 0:
            return True
        rows = np.asarray(state.binary, bool)[_HOLD_SLOTS, h].any(axis=0) | self._gives[h]
        return not bool((rows & np.asarray(state.present, bool)).any())

    def pruned(self, state) -> np.ndarray:
        """bool[K]: the candidates worth evaluating in ``state``: :meth:`feasible`, :func:`static_feasible`, no
        GRASP of the held object where waiting cannot help (``no_wait``), a POUR only with something to pour
        (:meth:`gives_nothing`), and not :meth:`mirrors`."""
        ok = self.feasible(int(state.held)) & self.static_ok
        if self.no_wait and int(state.held) >= 0:
            ok &= ~(self.free_or_same & (self.objs == int(state.held)))
        if self.pours.any() and self.gives_nothing(state):
            ok &= ~self.pours
        mirror = ok & self.mirrors(state)
        self.mirrored += int(mirror.sum())
        return ok & ~mirror

    def chunks(self, n: int) -> list[tuple[int, int]]:
        """(first lane, call width) of each call for ``n`` lanes: calls of :attr:`chunk` lanes, the last one of
        :attr:`small_chunk` where the rest fits (never more calls than chunks alone: on a small task a call's
        fixed cost outweighs its lanes)."""
        c = self.chunk
        out = [(i, c) for i in range(0, n, c)]
        if out and n - out[-1][0] <= self.small_chunk:
            out[-1] = (out[-1][0], self.small_chunk)
        return out

    def _step(self, states, prims: np.ndarray, objs: np.ndarray):
        """The world's step on ``len(prims)`` lanes (numpy pytree ``states`` with that leading axis), in chunks
        (:meth:`chunks`)."""
        n = len(prims)
        step = _batched_step()
        outs, stats = [], []
        for i, c in self.chunks(n):
            m = min(c, n - i)
            pad = np.concatenate([np.arange(i, i + m), np.full(c - m, i)])   # padding lanes repeat a real one
            args = np.full((c, 2), -1, np.int32)
            args[:m, 0] = objs[i:i + m]
            p = np.full(c, -1, np.int32)
            p[:m] = prims[i:i + m]
            out, st = step(_take(states, pad), p, args, self.ctx)
            outs.append(jax.tree_util.tree_map(lambda x, m=m: np.asarray(x)[:m], out))
            stats.append(np.asarray(st)[:m])
        self.lanes += n
        return jax.tree_util.tree_map(lambda *xs: np.concatenate(xs), *outs), np.concatenate(stats)

    def __call__(self, state):
        idx = np.flatnonzero(self.pruned(state))
        if idx.size == 0:
            return idx, None, np.zeros(0, bool)
        nav = self.navigates(state)[idx]
        base = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], state)
        targets, where = np.unique(self.objs[idx][nav], return_inverse=True)
        start = np.zeros(idx.size, np.int64)              # row 0: the state itself; 1 + j: navigated to targets[j]
        nav_ok = np.ones(idx.size, bool)
        if targets.size:
            s_nav, st_nav = self._step(_take(base, np.zeros(targets.size, np.int64)),
                                       np.full(targets.size, _NAVIGATE, np.int32), targets.astype(np.int32))
            base = jax.tree_util.tree_map(lambda a, b: np.concatenate([a, b]), base, s_nav)
            start[nav] = 1 + where.reshape(-1)
            nav_ok[nav] = st_nav[where.reshape(-1)] == S.SUCCESS
        states, st = self._step(_take(base, start), self.prims[idx], self.objs[idx])
        return idx, states, nav_ok & (st == S.SUCCESS)


def warm(task, profile) -> float:
    """Compile the batched step for ``task``'s capacity (and table shapes) unless this process already has:
    one call on padding lanes of its canonical instance. Returns the seconds it took (about 0 once compiled);
    the solve report keeps it apart from the search time, since every task of that capacity shares it."""
    t0 = time.perf_counter()
    state = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    expander = Expander(task, profile, [])
    for n in sorted({expander.small_chunk, expander.chunk}):      # both call widths (:meth:`Expander.chunks`)
        expander._step(jax.tree_util.tree_map(lambda x, n=n: np.repeat(x[None], n, axis=0), state),
                       np.full(n, -1, np.int32), np.full(n, -1, np.int32))
    return time.perf_counter() - t0
