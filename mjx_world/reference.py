"""The reference world: the JAX world's semantics once more, in plain Python over mutable numpy arrays.

Two uses:

* **test oracle** for :mod:`mjx_world.primitives` / :mod:`mjx_world.conditions` / :mod:`mjx_world.goal`: it is
  written from the same specification (the primitive x profile table :data:`mjx_world.profiles.TABLE`, whose
  check and effect *names* it interprets with its own code, and docs/omnigibson-semantics.md), not from the
  JAX code's arrays, so a divergence between the two shows up as a differing status, failure code or state
  (tests/mjx_world/test_reference_world.py);
* **throughput baseline**: what a conventional Python simulator driven by BehaviorTree.CPP or py_trees costs
  per episode (:mod:`bench.baselines`). It is written to be reasonably fast for plain Python (scalar reads,
  in-place updates, goal quantifiers as loops over the few slots of a type), not handicapped.

A world is reset from one instance of the JAX generator (a :class:`mjx_world.state.WorldState`, unbatched,
any array type) and then stepped primitive by primitive: ``step(primitive, args) -> (status, failure_code)``.
``execute(name, args)`` is the leaf-level call (conditions too) with the port convention of the JAX world
leaf: a primitive acts on the first given object port. The goal is the task's BDDL goal expression
(``task.goal_conjuncts``) evaluated in Python with bddl's semantics (quantifiers over the present slots of the
declared type, ``forn`` = exactly n, pairs as bddl counts them).
"""
from __future__ import annotations

from typing import Sequence

import jax
import numpy as np

from bt_compile import library
from bt_compile import status as S
from mjx_world import failures as F
from mjx_world import outcomes
from mjx_world import profiles
from mjx_world import thermal as TH
from mjx_world import transitions as TR
from mjx_world.bddl_io import And, Atom, Const, Imply, Not, Or, Pairs, Quant
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.primitives import (APPROACH_M, HAND_OFFSET, NEXTTO_DX, NO_NOISE, ONTOP_DZ, PRIMITIVE_ID, PRIMITIVES,
                                  NoiseConfig, statics_from_task)
from mjx_world.state import NO_OBJECT, WorldState, make_state

_INSIDE, _ONTOP, _NEXTTO, _UNDER, _TOUCHING = (BINARY_SLOT[p] for p in ("inside", "ontop", "nextto", "under",
                                                                        "touching"))
_COVERED, _SATURATED = BINARY_SLOT["covered"], BINARY_SLOT["saturated"]
_CONTAINS, _FILLED, _INSOURCE = BINARY_SLOT["contains"], BINARY_SLOT["filled"], BINARY_SLOT["insource"]
_OPEN, _CLOSED, _TOGGLED, _SLICED = (UNARY_SLOT[p] for p in ("open", "closed", "toggled_on", "sliced"))
_HOT, _COOKED, _FROZEN = (UNARY_SLOT[p] for p in ("hot", "cooked", "frozen"))
_FOLDED, _UNFOLDED = UNARY_SLOT["folded"], UNARY_SLOT["unfolded"]
_FUTURE, _REAL = UNARY_SLOT["future"], UNARY_SLOT["real"]
#: an object's support relations (cleared when it is picked up or placed elsewhere); nextto/touching are
#: symmetric, so they are also cleared where the object is the second argument
_OVERLAID, _ATTACHED, _DRAPED = (BINARY_SLOT[p] for p in ("overlaid", "attached", "draped"))
_SUPPORT = (_INSIDE, _ONTOP, _NEXTTO, _UNDER, _TOUCHING, _OVERLAID, _ATTACHED, _DRAPED)
_SYMMETRIC = (_NEXTTO, _TOUCHING)

#: placement effect -> (relation slot, position offset from the support, flat: at floor level and also ontop
#: the floor of the support's room)
_PLACEMENT = {
    "ontop": (_ONTOP, (0.0, 0.0, ONTOP_DZ), False),
    "inside": (_INSIDE, (0.0, 0.0, 0.0), False),
    "nextto": (_NEXTTO, (NEXTTO_DX, 0.0, 0.0), True),
    "under": (_UNDER, (0.0, 0.0, 0.0), True),
    "attached": (_ATTACHED, (0.0, 0.0, 0.0), False),
}
#: effect name (profiles.EFFECTS) -> (navigate first, navigation records agent_near, operation, operand)
_EFFECTS: dict[str, tuple[bool, bool, str, object]] = {
    "none": (False, False, "none", None),
    "navigate": (True, True, "none", None),
    "grasp": (True, False, "grasp", False),              # operand: contents come along
    "grasp_carry": (True, True, "grasp", True),
    "release": (False, False, "release", None),
    "release_if_held": (False, False, "release", None),
    "place_ontop": (False, False, "place", ("ontop", False)),   # operand: (relation, contents come along)
    "place_ontop_nav": (True, True, "place", ("ontop", True)),
    "place_inside": (False, False, "place", ("inside", False)),
    "place_inside_nav": (True, True, "place", ("inside", True)),
    "place_nextto": (False, False, "place", ("nextto", False)),
    "place_nextto_nav": (True, True, "place", ("nextto", True)),
    "place_under_nav": (True, True, "place", ("under", True)),
    "place_near_heat": (False, False, "place", ("ontop", False)),
    "open": (False, False, "unary", (_OPEN, True)),
    "close": (False, False, "unary", (_OPEN, False)),
    "toggle_on": (False, False, "unary", (_TOGGLED, True)),
    "toggle_off": (False, False, "unary", (_TOGGLED, False)),
    "cut": (False, False, "unary", (_SLICED, True)),
    "wipe": (False, False, "wipe", None),
    "soak_under": (False, False, "soak", None),
    "soak_inside": (False, False, "soak", None),
    "pour": (False, False, "pour", None),
    "fold": (False, False, "unary", (_FOLDED, True)),
    "unfold": (False, False, "unary", (_UNFOLDED, True)),
    "attach_nav": (True, True, "place", ("attached", True)),
    "flip": (False, False, "flip", None),
}
#: a unary effect on one of these slots sets the other to the opposite value
_OPPOSITE = {_OPEN: _CLOSED, _FOLDED: _UNFOLDED, _UNFOLDED: _FOLDED}
assert set(_EFFECTS) == set(profiles.EFFECTS), "reference world: an effect of profiles.EFFECTS is not implemented"

#: the outcome model's families (docs/robustness.md's table), and the primitives whose modelled failure is a
#: silent drift per profile
_OUTCOME_FAMILY = {"PLACE_INSIDE": outcomes.INSIDE, "PLACE_ON_TOP": outcomes.ONTOP, "GRASP": outcomes.GRASP,
                   "OPEN": outcomes.ARTICULATE, "CLOSE": outcomes.ARTICULATE}
_DRIFT = {"omnigibson": ("PLACE_INSIDE", "PLACE_ON_TOP"), "strict": ()}


def _sigmoid_or_zero(logit: float) -> float:
    return 0.0 if logit <= outcomes.OFF_LOGIT / 2 else 1.0 / (1.0 + float(np.exp(-logit)))


_RELATION_CONDITIONS = {"IS_INSIDE": _INSIDE, "IS_ON_TOP": _ONTOP, "IS_NEXT_TO": _NEXTTO, "IS_UNDER": _UNDER}


class ReferenceWorld:
    """One mutable world instance of ``task`` under ``profile`` (``omnigibson`` | ``strict``).

    ``state``: the initial :class:`WorldState` (one instance). ``noise``: action-failure noise drawn from
    ``rng`` (numpy; its draws are not the JAX world's, only the probabilities are the same).
    """

    def __init__(self, task, profile: str, state: WorldState, *, noise: NoiseConfig = NO_NOISE, rng=None,
                 statics=None):
        if profile not in profiles.TABLE:
            raise ValueError(f"unknown profile {profile!r}; expected one of {profiles.PROFILES}")
        self.task = task
        self.profile = profile
        st = statics if statics is not None else statics_from_task(task)
        cap = int(np.asarray(state.present).shape[0])
        if st.capacity < cap:                      # an instance padded to a capacity bucket
            st = st.padded(cap)
        self._openable, self._toggleable = np.asarray(st.openable, bool), np.asarray(st.toggleable, bool)
        self._fixed, self._agent, self._floor = (np.asarray(st.fixed, bool), np.asarray(st.agent, bool),
                                                 np.asarray(st.floor, bool))
        self._slicer, self._sliceable = np.asarray(st.slicer, bool), np.asarray(st.sliceable, bool)
        self._remover, self._source = np.asarray(st.particle_remover, bool), np.asarray(st.particle_source, bool)
        self._fillable, self._cloth = np.asarray(st.fillable, bool), np.asarray(st.cloth, bool)
        self._drapeable, self._attachable = np.asarray(st.drapeable, bool), np.asarray(st.attachable, bool)
        self._receptacle = np.asarray(st.receptacle, bool)
        self._hook, self._screwable = np.asarray(st.hook, bool), np.asarray(st.screwable, bool)
        self._th = jax.tree_util.tree_map(np.asarray, st.thermal)      # numpy tables, read element-wise
        self._pt = jax.tree_util.tree_map(np.asarray, st.particles)
        self._tr = jax.tree_util.tree_map(np.asarray, st.transitions)
        self._rows = {p: profiles.semantics(profile, p) for p in PRIMITIVES}
        # an outcome model (mjx_world.outcomes.OutcomeModel) or uniform noise (NoiseConfig)
        self._model = noise if hasattr(noise, "outcome_table") and noise.active else None
        self._noise = noise.table() if noise.active and self._model is None else None
        area = outcomes.footprints(task)
        self._area = np.pad(area, (0, cap - area.shape[0]), constant_values=1.0).astype(np.float64)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._goal = _GoalEvaluator(task)
        self.reset(state)

    # ------------------------------------------------------------------------------------------ state
    def reset(self, state: WorldState) -> None:
        """Start from ``state`` (copied; the caller's arrays are never modified)."""
        self.present = np.array(state.present, bool)
        self.binary = np.array(state.binary, bool)
        self.unary = np.array(state.unary, bool)
        self.room = np.array(state.room, np.int32)
        self.pose = np.array(state.pose, np.float32)
        self.held = int(state.held)
        self.agent_near = int(state.agent_near)
        self.agent_pos = np.array(state.agent_pos, np.float32)
        self.agent_room = int(state.agent_room)
        self.capacity = int(self.present.shape[0])

    def state(self) -> WorldState:
        """The current state as a :class:`WorldState` of numpy arrays (copies)."""
        return make_state(present=self.present.copy(), binary=self.binary.copy(), unary=self.unary.copy(),
                          room=self.room.copy(), pose=self.pose.copy(), held=np.int32(self.held),
                          agent_near=np.int32(self.agent_near), agent_pos=self.agent_pos.copy(),
                          agent_room=np.int32(self.agent_room))

    def _valid(self, i: int) -> bool:
        """In the scene: present and not ``future`` (not made yet, or used up, by a transition rule)."""
        return 0 <= i < self.capacity and bool(self.present[i]) and not self.unary[_FUTURE, i]

    @staticmethod
    def _has(mask: np.ndarray, i: int) -> bool:
        return 0 <= i < mask.shape[0] and bool(mask[i])

    def _contents(self, a: int) -> np.ndarray:
        """bool[O]: objects directly inside or on top of ``a``."""
        if not self._valid(a):
            return np.zeros(self.capacity, bool)
        return self.binary[_INSIDE, :, a] | self.binary[_ONTOP, :, a]

    # ------------------------------------------------------------------------------------------ leaves
    def execute(self, name: str, args: Sequence[int]) -> tuple[int, int]:
        """A tree leaf: condition ``name`` (IS_*) -> (SUCCESS/FAILURE, NONE), else the primitive on the first
        given object port (``args[0]``, else ``args[1]``), as the JAX world leaf does."""
        if name in library.CONDITIONS:
            return (S.SUCCESS if self.condition(name, args) else S.FAILURE), F.NONE
        a0 = int(args[0]) if len(args) else -1
        a1 = int(args[1]) if len(args) > 1 else -1
        return self.step(name, (a0 if a0 != -1 else a1, a1))

    def condition(self, name: str, args: Sequence[int]) -> bool:
        """Condition ``name`` for ``args`` (``args[1]`` = -1: any object; IS_NEAR: the agent is near)."""
        a = int(args[0]) if len(args) else -1
        b = int(args[1]) if len(args) > 1 else -1
        if name == "IS_HAND_EMPTY":
            return self.held < 0
        if name == "IS_NEAR":
            target = a if b == -1 else b
            return self._valid(target) and self.agent_near == target
        if not self._valid(a):
            return False
        if name == "IS_OPEN":
            return bool(self.unary[_OPEN, a])
        if name == "IS_CLOSED":
            return not self.unary[_OPEN, a]
        if name == "IS_TOGGLED_ON":
            return bool(self.unary[_TOGGLED, a])
        if name == "IS_HOLDING":
            return self.held == a
        if name in _RELATION_CONDITIONS:
            row = self.binary[_RELATION_CONDITIONS[name], a]
            if b == -1:
                return bool(np.any(row & self.present))
            return self._valid(b) and bool(row[b])
        return False

    def step(self, primitive, args: Sequence[int]) -> tuple[int, int]:
        """Execute primitive ``primitive`` (name or library id; anything else is an unknown primitive) on
        ``args[0]``: its preconditions in table order, then its effect; then the heat sources act
        (docs: :mod:`mjx_world.thermal`). Returns (status, failure_code)."""
        out = self._step(primitive, args)
        self._heat_and_cool()
        self._run_sources()
        self._launder()
        self._fire_rules()
        return out

    def _launder(self) -> None:
        """Running washers clean what is inside them (a system it lists, with a cleaner it needs in the
        washer) and leave it wet; running dryers dry it."""
        pt = self._pt
        on = self.unary[_TOGGLED] & self.present
        water = pt.water & self.present
        for w in np.flatnonzero(pt.washer & on):
            hold = self.binary[_CONTAINS, w] | self.binary[_FILLED, w]
            for x in np.flatnonzero(self.binary[_INSIDE, :, w] & self.present):
                for sys in np.flatnonzero(pt.wash_removes):
                    if not pt.wash_needs[sys].any() or (pt.wash_needs[sys] & hold).any():
                        self.binary[_COVERED, x, sys] = False
                self.binary[_SATURATED if self._remover[x] else _COVERED, x, water] = True
                self.unary[_REAL, water], self.unary[_FUTURE, water] = True, False
        for d in np.flatnonzero(pt.dryer & on):
            for x in np.flatnonzero(self.binary[_INSIDE, :, d] & self.present):
                self.binary[_SATURATED, x, water] = self.binary[_COVERED, x, water] = False

    def _exposed_to(self, h: int) -> np.ndarray:
        """bool[O]: what the heat source / sink ``h`` acts on if active (in it, or on it unless it heats only
        its inside; directly or through one holder)."""
        th = self._th
        inside, ontop = self.binary[_INSIDE], self.binary[_ONTOP]
        holder = inside | ontop
        in_h = inside[:, h] | holder[:, inside[:, h]].any(axis=1)      # in it, or in / on something in it
        on_h = ontop[:, h] | holder[:, ontop[:, h]].any(axis=1)        # on it, or in / on a pan on it
        return (in_h if th.needs_inside[h] else (in_h | on_h)) & self.present

    def _active_source(self, h: int) -> bool:
        th = self._th
        return not ((th.needs_toggle[h] and not self.unary[_TOGGLED, h]) or (th.needs_closed[h] and self.unary[_OPEN, h]))

    def _fire_rules(self) -> None:
        """The task's transition rules (mjx_world.transitions), in order, each at most once at its first
        eligible vessel (or cut object)."""
        tr, th = self._tr, self._th
        if not (tr.kind != TR.KIND_NONE).any():
            return
        hot = np.zeros((TR.MAX_RULES, self.capacity), bool)           # vessels each rule's sources heat
        for h in np.flatnonzero(th.source & self.present):
            if self._active_source(h):
                for r in range(TR.MAX_RULES):
                    if tr.source[r, h] or (tr.any_source[r] and th.source_c[h] > TH.ROOM_C):
                        hot[r] |= self._exposed_to(h)
        for r in range(TR.MAX_RULES):
            if tr.kind[r] != TR.KIND_NONE:
                self._fire_rule(r, hot[r])

    def _fire_rule(self, r: int, hot: np.ndarray) -> None:
        tr = self._tr
        kind = tr.kind[r]
        exists = self.present & ~self.unary[_FUTURE]
        groups = [g for g in range(TR.MAX_INPUTS) if tr.inp_used[r, g]]

        def members(g):
            ok = tr.inp[r, g] & exists
            for p in np.flatnonzero(tr.inp_req[r, g]):
                ok &= self.unary[p] == tr.inp_val[r, g, p]
            return ok

        made = []
        for h in range(TR.MAX_OUTPUTS):
            made += list(np.flatnonzero(tr.out_obj[r, h] & self.unary[_FUTURE] & self.present))[: tr.out_count[r, h]]
        out_sys = np.flatnonzero(tr.out_sys[r] & self.present)
        hold = self.binary[_CONTAINS] | self.binary[_FILLED]
        for v in range(self.capacity):
            if kind == TR.KIND_CUT:
                if not (exists[v] and self.unary[_SLICED, v] and tr.inp[r, 0, v]):
                    continue
            else:
                if not (tr.vessel[r, v] and exists[v]):
                    continue
                if kind == TR.KIND_MACHINE and not self.unary[_TOGGLED, v]:
                    continue
                if kind == TR.KIND_HEAT and not hot[v]:
                    continue
                if kind == TR.KIND_MIX and not (tr.mixing_tool & exists & self.binary[_INSIDE, :, v]).any():
                    continue
                have = all((hold[v] & tr.inp[r, g]).any() if tr.inp_sys[r, g]
                           else (members(g) & self.binary[_INSIDE, :, v]).sum() >= tr.count[r, g] for g in groups)
                if not have:
                    continue
            if not made and all(hold[v, s] for s in out_sys):
                continue                                              # nothing new to make here
            self._transform(r, v, kind == TR.KIND_CUT, made, out_sys, members, groups)
            return

    def _transform(self, r, v, is_cut, made, out_sys, members, groups) -> None:
        tr = self._tr
        support = [(p, self.binary[p, v].copy()) for p in _SUPPORT]    # where the cut object was
        inside_of, ontop_of = self.binary[_INSIDE, v].copy(), self.binary[_ONTOP, v].copy()
        filled = False
        if is_cut:
            consumed = [v]
        else:
            consumed = [x for g in groups if not tr.inp_sys[r, g]
                        for x in np.flatnonzero(members(g) & self.binary[_INSIDE, :, v])]
            filled = any(self.binary[_FILLED, v, s] for g in groups if tr.inp_sys[r, g]
                         for s in np.flatnonzero(tr.inp[r, g]))
            for g in groups:
                if tr.inp_sys[r, g]:
                    for s in np.flatnonzero(tr.inp[r, g]):
                        self.binary[_CONTAINS, v, s] = self.binary[_FILLED, v, s] = False
        for x in set(consumed):
            self.binary[:, x, :] = False
            self.binary[:, :, x] = False
            self.unary[_FUTURE, x], self.unary[_REAL, x] = True, False
        for x in made:
            self.unary[_FUTURE, x], self.unary[_REAL, x] = False, True
            if is_cut:
                for p, row in support:
                    self.binary[p, x] |= row
            else:
                self.binary[_INSIDE, x, v] = True
            for p in np.flatnonzero(tr.out_req[r]):
                self.unary[p, x] = tr.out_val[r, p]
            self.pose[x] = self.pose[v]
        for s in out_sys:
            self.unary[_FUTURE, s], self.unary[_REAL, s] = False, True
            if is_cut:
                self.binary[_CONTAINS, inside_of, s] = True
                self.binary[_COVERED, ontop_of, s] = True
            else:
                self.binary[_CONTAINS, v, s] = True
                self.binary[_FILLED, v, s] |= filled          # what filled the vessel became the output

    def _run_sources(self) -> None:
        """Every particle source producing a system now fills the fillable objects directly inside it."""
        pt = self._pt
        for src in np.flatnonzero(pt.makes.any(axis=1) & self.present):
            on = bool(self.unary[_TOGGLED, src])
            for sys in np.flatnonzero(self.present):
                if not (pt.makes[src, sys] or self.binary[_INSOURCE, src, sys]):
                    continue
                if pt.makes_needs_toggle[src, sys] and not on:
                    continue
                for x in np.flatnonzero(self.binary[_INSIDE, :, src] & self.present & self._fillable):
                    if x != src:
                        self.binary[_FILLED, x, sys] = self.binary[_CONTAINS, x, sys] = True

    def _heat_and_cool(self) -> None:
        """Every active heat source / sink brings what it affects to its temperature: hot / frozen follow it,
        cooked is set once reached (the source farthest from room temperature wins; unexposed objects keep
        their states)."""
        th = self._th
        if not (th.source & self.present).any():
            return
        best = np.full(self.capacity, -1)
        for h in np.flatnonzero(th.source & self.present):
            if not self._active_source(h):
                continue
            for o in np.flatnonzero(self._exposed_to(h)):
                if best[o] < 0 or abs(th.source_c[h] - TH.ROOM_C) > abs(th.source_c[best[o]] - TH.ROOM_C):
                    best[o] = h
        for o in np.flatnonzero(best >= 0):
            c = th.source_c[best[o]]
            self.unary[_HOT, o] = bool(th.heatable[o] and c >= th.heat_c[o])
            self.unary[_FROZEN, o] = bool(th.freezable[o] and c <= th.freeze_c[o])
            if th.cookable[o] and c >= th.cook_c[o]:
                self.unary[_COOKED, o] = True

    def _step(self, primitive, args: Sequence[int]) -> tuple[int, int]:
        name = primitive if isinstance(primitive, str) else (
            PRIMITIVES[primitive] if 0 <= int(primitive) < len(PRIMITIVES) else None)
        row = self._rows.get(name, profiles.UNKNOWN) if name is not None else profiles.UNKNOWN
        arg = int(args[0]) if len(args) else -1
        t = self.target(row, arg)
        for check, on_fail in row.checks:
            if not self._check(check, t, arg, row.effect):
                if on_fail == "release":
                    self._release()
                return S.FAILURE, profiles.CHECKS[check][0]
        if self._noise is not None and name is not None:
            if self._rng.random() < self._noise[PRIMITIVE_ID[name]]:
                if row.on_noise == "release":
                    self._release()
                return S.FAILURE, F.NOISE
        if self._model is not None and name is not None:
            x = self.outcome_features(name, t)
            if x is not None and self._rng.random() < _sigmoid_or_zero(self._model.logit(x)):
                if name in _DRIFT[self.profile]:     # OmniGibson's last fallback reports success: drift
                    self._release()
                    return S.SUCCESS, F.NONE
                if row.on_noise == "release":
                    self._release()
                return S.FAILURE, F.NOISE
        self._apply(row.effect, t)
        return S.SUCCESS, F.NONE

    def target(self, row, arg: int) -> int:
        """The object a primitive with semantics ``row`` acts on for argument ``arg``."""
        if row.retarget_held and arg == self.held and arg >= 0 and self.agent_near >= 0:
            return self.agent_near   # the bridge: "place X" on the held X means "place at the last target"
        return arg

    def semantics(self, name: str):
        """The profile's row of primitive ``name`` (``profiles.UNKNOWN`` for anything else)."""
        return self._rows.get(name, profiles.UNKNOWN)

    def outcome_features(self, name: str, t: int):
        """The outcome model's features (``mjx_world.outcomes.features``) of primitive ``name`` at target
        ``t`` in the current state, None when the model does not apply (docs/robustness.md)."""
        fam = _OUTCOME_FAMILY.get(name)
        if fam is None or not self._valid(t):
            return None
        if fam == outcomes.GRASP and (self._fixed[t] or self._agent[t]):
            return None
        if fam == outcomes.INSIDE and not self._receptacle[t]:
            return None
        log_fill, closed = 0.0, False
        if fam in (outcomes.INSIDE, outcomes.ONTOP):
            slot = _INSIDE if fam == outcomes.INSIDE else _ONTOP
            load = self._area[self.held] if self.held >= 0 else 0.0
            for x in range(self.present.shape[0]):
                if x != self.held and self.present[x] and self.binary[slot, x, t]:
                    load += self._area[x]
            lo, hi = outcomes.FILL_RANGE
            log_fill = float(np.log(min(max(load / self._area[t], lo), hi)))
            closed = bool(self._openable[t] and not self.unary[_OPEN, t])
        return outcomes.features(fam, log_fill, closed)

    # ------------------------------------------------------------------------------------------ checks
    def _closed_container_of(self, t: int) -> bool:
        if not self._valid(t):
            return False
        closed = self._openable & ~self.unary[_OPEN] & self.present
        return bool(np.any(self.binary[_INSIDE, t] & closed))

    def _particles(self, t: int, effect: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(candidates, supported, removable) systems of a particle effect at ``t`` with the held tool:
        WIPE looks at what covers ``t``, SOAK_UNDER at what the source ``t`` produces now, SOAK_INSIDE at what
        the container ``t`` contains or is filled with."""
        none = np.zeros(self.capacity, bool)
        if not self._valid(t):
            return none, none, none
        pt = self._pt
        h = self.held
        if effect == "pour":                # what the held object pours, and what of it fills a container
            if h < 0:
                return none, none, none
            b = self.binary
            fills = (b[_FILLED, h] | pt.makes[h]) & self.present
            pours = (b[_CONTAINS, h] | b[_INSOURCE, h] | pt.applies[h]) & self.present | fills
            return pours, fills, none
        if effect == "soak_under":
            on = bool(self.unary[_TOGGLED, t])
            cand = (pt.makes[t] | self.binary[_INSOURCE, t]) & (on | ~pt.makes_needs_toggle[t])
            if pt.applier[t]:                   # a sprayer (strict): what it holds, when on if it needs to be
                cand = (pt.applies[t] | self.binary[_INSOURCE, t]) & (on | ~pt.applier_needs_toggle[t])
        elif effect == "soak_inside":
            cand = self.binary[_CONTAINS, t] | self.binary[_FILLED, t]
        else:
            cand = self.binary[_COVERED, t].copy()
        cand = cand & self.present
        if h < 0:
            return cand, none, none
        rem = np.zeros(self.capacity, bool)
        for s in np.flatnonzero(cand & pt.support[h]):   # OmniGibson's check_conditions_for_system, per system
            toggled_ok = not pt.needs_toggle[h, s] or bool(self.unary[_TOGGLED, h])
            soaked_ok = not pt.needs_sat[h, s] or bool((pt.sat_with[s] & self.binary[_SATURATED, h]).any())
            rem[s] = toggled_ok and soaked_ok and not self.binary[_SATURATED, h, s]
        return cand, cand & pt.support[h], rem

    def _check(self, check: str, t: int, arg: int, effect: str = "none") -> bool:
        """Does precondition ``check`` (profiles.CHECKS) hold for target ``t`` (raw argument ``arg``) in a row
        whose effect is ``effect``?"""
        h = self.held
        if check in ("known", "implemented"):
            return False
        if check == "has_argument":
            return arg != -1
        if check == "resolved":
            return self._valid(t)
        if check == "holding":
            return h >= 0
        if check == "hand_free_or_same":
            return h < 0 or h == t
        if check == "hand_free":
            return h < 0
        if check == "openable":
            return self._has(self._openable, t)
        if check == "toggleable":
            return self._has(self._toggleable, t)
        if check == "graspable":
            return not self._has(self._fixed, t) and not self._has(self._agent, t)
        if check == "not_in_closed":
            return not self._closed_container_of(t)
        if check == "target_open":
            return not self._has(self._openable, t) or self._has(self.unary[_OPEN], t)
        if check == "near":
            return self.agent_near == t
        if check in ("target_not_held", "tool_not_target"):
            return t != h
        if check == "tool_slicer":
            return self._has(self._slicer, h)
        if check == "tool_remover":
            return self._has(self._remover, h)
        if check == "sliceable":
            return self._has(self._sliceable, t)
        if check == "particle_source":
            return self._has(self._source, t)
        if check == "source_or_applier":
            return self._has(self._source, t) or self._has(self._pt.applier, t)
        if check == "fillable":
            return self._has(self._fillable, t)
        if check == "receptacle":
            return self._has(self._receptacle, t)
        if check == "heat_source":
            return self._has(self._th.source, t)
        if check == "heat_element":
            return not self._has(self._th.needs_inside, t)
        if check == "coverable":
            return self._has(self._pt.coverable, t)
        if check == "pour_target":
            return self._has(self._fillable, t) or self._has(self._pt.coverable, t)
        if check == "cloth":
            return self._has(self._cloth, t)
        if check == "attachable":
            return self._has(self._attachable, h) and self._has(self._attachable, t)
        if check == "hang_support":
            return self._has(self._fixed, t) or self._has(self._hook, t)
        if check == "screwable":
            return self._has(self._screwable, h)
        if check in ("has_particles", "tool_supports", "tool_ready"):
            sets = self._particles(t, effect)
            return bool(sets[("has_particles", "tool_supports", "tool_ready").index(check)].any())
        raise KeyError(f"reference world: check {check!r} of profiles.CHECKS is not implemented")

    # ------------------------------------------------------------------------------------------ effects
    def _apply(self, effect: str, t: int) -> None:
        nav, set_near, op, operand = _EFFECTS[effect]
        if op == "grasp" and self.held == t:
            return                       # grasping the held object again changes nothing (not even position)
        if nav:
            self._navigate(t, set_near)
        if op == "grasp":
            self._grasp(t, carry=operand)
        elif op == "release":
            self._release()
        elif op == "place":
            self._place(t, *operand)
        elif op == "unary":
            slot, value = operand
            self.unary[slot, t] = value
            if slot in _OPPOSITE:
                self.unary[_OPPOSITE[slot], t] = not value
        elif op == "wipe":
            self.binary[_COVERED, t] &= ~self._particles(t, effect)[2]
        elif op == "soak":
            self.binary[_SATURATED, self.held] |= self._particles(t, effect)[2]
        elif op == "pour":
            pours, fills, _ = self._particles(t, effect)
            if self._fillable[t]:
                self.binary[_CONTAINS, t] |= pours
                self.binary[_FILLED, t] |= fills
            if self._pt.coverable[t]:                 # what is poured wets / coats the target's surface
                self.binary[_COVERED, t] |= pours
        elif op == "flip":                            # turned over: contents fall out, systems spill
            self._drop_contents(t)
            self.binary[_CONTAINS, t, :] = False
            self.binary[_FILLED, t, :] = False

    def _move(self, a: int, new_pos, carried: np.ndarray) -> None:
        """``a`` to ``new_pos``; the ``carried`` objects keep their offset to it."""
        delta = np.asarray(new_pos, np.float32) - self.pose[a]
        self.pose[carried] += delta
        self.pose[a] = new_pos

    def _hand_pos(self) -> np.ndarray:
        return self.agent_pos + HAND_OFFSET

    def _clear_support(self, a: int) -> None:
        for p in _SUPPORT:
            self.binary[p, a, :] = False
        for p in _SYMMETRIC:
            self.binary[p, :, a] = False

    def _floor_of_room(self, room: int) -> int:
        floors = self._floor & self.present
        in_room = np.flatnonzero(floors & (self.room == room))
        if in_room.size:
            return int(in_room[0])
        anywhere = np.flatnonzero(floors)
        return int(anywhere[0]) if anywhere.size else NO_OBJECT

    def _navigate(self, t: int, set_near: bool) -> None:
        """Teleport APPROACH_M short of ``t`` (in the plane); the held object and its contents follow."""
        d = (self.pose[t] - self.agent_pos) * np.array([1.0, 1.0, 0.0], np.float32)
        dist = float(np.linalg.norm(d))
        if dist > APPROACH_M:
            self.agent_pos = (self.agent_pos + d * np.float32((dist - APPROACH_M) / max(dist, 1e-6))).astype(np.float32)
        self.agent_room = int(self.room[t])
        if set_near:
            self.agent_near = t
        h = self.held
        if h >= 0:
            carried = self._contents(h)
            self._move(h, self._hand_pos(), carried)
            self.room[carried] = self.agent_room
            self.room[h] = self.agent_room

    def _drop_contents(self, t: int) -> None:
        """What is in or on ``t`` stays where ``t`` was: it takes over ``t``'s support relations."""
        for x in np.flatnonzero(self._contents(t)):
            for p in _SUPPORT:
                self.binary[p, x, :] = self.binary[p, t, :]
                self.binary[p, x, t] = False

    def _grasp(self, t: int, carry: bool) -> None:
        """``t`` into the hand; its contents come along (``carry``) or stay, taking over ``t``'s support."""
        contents = self._contents(t)
        if not carry:
            self._drop_contents(t)
        self._clear_support(t)
        carried = contents if carry else np.zeros(self.capacity, bool)
        self._move(t, self._hand_pos(), carried)
        self.room[carried] = self.agent_room
        self.room[t] = self.agent_room
        self.held = t

    def _release(self) -> None:
        """Let go: the held object drops onto the floor of the agent's room, its contents with it."""
        h = self.held
        if h < 0:
            return
        f = self._floor_of_room(self.agent_room)
        contents = self._contents(h)
        self._clear_support(h)
        if f >= 0:
            self._rest_on(h, f)
        self._move(h, np.array([self.agent_pos[0], self.agent_pos[1], 0.0], np.float32), contents)
        self.held = NO_OBJECT

    def _rest_on(self, a: int, support: int) -> None:
        """``a`` lies on ``support``: ontop, and touching both ways."""
        self.binary[_ONTOP, a, support] = True
        self.binary[_TOUCHING, a, support] = self.binary[_TOUCHING, support, a] = True

    def _place(self, t: int, relation: str, carry: bool) -> None:
        """Release the held object ``relation`` ``t`` (its contents come along with ``carry``)."""
        h = self.held
        slot, offset, flat = _PLACEMENT[relation]
        contents = self._contents(h) if carry else np.zeros(self.capacity, bool)
        self._clear_support(h)
        self.binary[slot, h, t] = True
        if slot == _NEXTTO:
            self.binary[_NEXTTO, t, h] = True
        if slot == _ATTACHED:                          # hung / screwed / attached: it touches what holds it
            self.binary[_TOUCHING, h, t] = self.binary[_TOUCHING, t, h] = True
        if slot == _ONTOP:
            self._rest_on(h, t)
            self.binary[_OVERLAID, h, t] = bool(self._cloth[h])
            self.binary[_DRAPED, h, t] = bool(self._drapeable[h])
            self.binary[_ATTACHED, h, t] = bool(self._attachable[h] and self._attachable[t])
        room_t = int(self.room[t])
        if flat:
            f = self._floor_of_room(room_t)
            if f >= 0 and f != t:
                self._rest_on(h, f)
            base = self.pose[t] * np.array([1.0, 1.0, 0.0], np.float32)
        else:
            base = self.pose[t]
        self._move(h, base + np.asarray(offset, np.float32), contents)
        self.room[contents] = room_t
        self.room[h] = room_t
        self.held = NO_OBJECT

    # ------------------------------------------------------------------------------------------ goal
    def goal(self) -> tuple[bool, tuple[bool, ...]]:
        """(satisfied, per top-level conjunct) of the task's BDDL goal in the current state."""
        terms = tuple(self._goal.holds(c, self) for c in self.task.goal_conjuncts)
        return all(terms), terms

    def goal_satisfied(self) -> bool:
        """The thesis' success rule: the BDDL goal holds."""
        return all(self._goal.holds(c, self) for c in self.task.goal_conjuncts)


class _GoalEvaluator:
    """bddl's ``condition_evaluation`` over a :class:`ReferenceWorld`, for ``mjx_world.bddl_io`` expressions."""

    def __init__(self, task):
        self.task = task
        self._domains: dict[str, np.ndarray] = {}

    def _domain(self, synset: str, w: ReferenceWorld) -> list[int]:
        if synset not in self._domains:   # the task's slots, padded to the world's capacity
            d = np.asarray(self.task.domain(synset), bool)
            self._domains[synset] = np.pad(d, (0, max(0, w.capacity - d.shape[0])))[: w.capacity]
        return [int(i) for i in np.flatnonzero(self._domains[synset] & w.present)]

    def holds(self, expr, w: ReferenceWorld, env: dict | None = None) -> bool:
        env = {} if env is None else env
        if isinstance(expr, Atom):
            slots = [a.slot if isinstance(a, Const) else env[a.name] for a in expr.args]
            if len(slots) == 2:
                return bool(w.binary[BINARY_SLOT[expr.pred], slots[0], slots[1]])
            return bool(w.unary[UNARY_SLOT[expr.pred], slots[0]])
        if isinstance(expr, Not):
            return not self.holds(expr.child, w, env)
        if isinstance(expr, And):
            return all(self.holds(c, w, env) for c in expr.children)
        if isinstance(expr, Or):
            return any(self.holds(c, w, env) for c in expr.children)
        if isinstance(expr, Imply):
            return (not self.holds(expr.antecedent, w, env)) or self.holds(expr.consequent, w, env)
        if isinstance(expr, Quant):
            dom = self._domain(expr.type, w)
            vals = (self.holds(expr.body, w, {**env, expr.var: i}) for i in dom)
            if expr.kind == "forall":
                return all(vals)
            if expr.kind == "exists":
                return any(vals)
            return sum(vals) == expr.n                      # forn: exactly n
        if isinstance(expr, Pairs):
            return self._pairs(expr, w, env)
        raise TypeError(f"not an expression: {expr!r}")

    def _pairs(self, expr: Pairs, w: ReferenceWorld, env: dict) -> bool:
        """forpairs / fornpairs: enough rows and enough columns with a satisfied pair (no object with itself)."""
        d1, d2 = self._domain(expr.type1, w), self._domain(expr.type2, w)
        rows, cols = set(), set()
        for i in d1:
            for j in d2:
                if i != j and self.holds(expr.body, w, {**env, expr.var1: i, expr.var2: j}):
                    rows.add(i)
                    cols.add(j)
        if expr.kind == "forpairs":
            need = min(len(d1), len([j for j in d2 if not d1 or j != d1[0]]))
        else:
            need = expr.n
        return len(rows) >= need and len(cols) >= need
