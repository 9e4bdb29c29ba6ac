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

The class is split by concern: its preconditions (:mod:`mjx_world.reference_checks`), motion and placement
(:mod:`mjx_world.reference_motion`), the world's own dynamics after every primitive
(:mod:`mjx_world.reference_dynamics`), the goal (:mod:`mjx_world.reference_goal`) and the effect tables
(:mod:`mjx_world.reference_tables`).
"""
from __future__ import annotations

from typing import Sequence

import jax
import numpy as np

from bt_compile import library
from bt_compile import status as S
from mjx_world import failures as F
from mjx_world import knowledge
from mjx_world import outcomes
from mjx_world import profiles
from mjx_world.primitives import NO_NOISE, PRIMITIVE_ID, PRIMITIVES, NoiseConfig, statics_from_task
from mjx_world.reference_checks import Checks
from mjx_world.reference_dynamics import Dynamics
from mjx_world.reference_goal import GoalEvaluator
from mjx_world.reference_motion import Motion
from mjx_world.reference_tables import (_CONTAINS, _COVERED, _EFFECTS, _FILLED, _FUTURE, _INSIDE, _INSOURCE, _NEXTTO, _ONTOP,
                                        _OPEN, _OPPOSITE, _SATURATED, _TOGGLED, _UNDER)
from mjx_world.state import WorldState, make_state


#: the outcome model's families (docs/robustness.md's table), and the primitives whose modelled failure is a
#: silent drift per profile
_OUTCOME_FAMILY = {"PLACE_INSIDE": outcomes.INSIDE, "PLACE_ON_TOP": outcomes.ONTOP, "GRASP": outcomes.GRASP,
                   "OPEN": outcomes.ARTICULATE, "CLOSE": outcomes.ARTICULATE}
_DRIFT = {"omnigibson": ("PLACE_INSIDE", "PLACE_ON_TOP"), "strict": ()}


def _sigmoid_or_zero(logit: float) -> float:
    return 0.0 if logit <= outcomes.OFF_LOGIT / 2 else 1.0 / (1.0 + float(np.exp(-logit)))


_RELATION_CONDITIONS = {"IS_INSIDE": _INSIDE, "IS_ON_TOP": _ONTOP, "IS_NEXT_TO": _NEXTTO, "IS_UNDER": _UNDER}


class ReferenceWorld(Checks, Motion, Dynamics):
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
        self._fire = jax.tree_util.tree_map(np.asarray, st.fire)
        self._quantity = jax.tree_util.tree_map(np.asarray, st.quantity)
        self._instantiate_removers(task)
        self._rows = {p: profiles.semantics(profile, p) for p in PRIMITIVES}
        # an outcome model (mjx_world.outcomes.OutcomeModel) or uniform noise (NoiseConfig)
        self._model = noise if hasattr(noise, "outcome_table") and noise.active else None
        self._noise = noise.table() if noise.active and self._model is None else None
        area = outcomes.footprints(task)
        self._area = np.pad(area, (0, cap - area.shape[0]), constant_values=1.0).astype(np.float64)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._goal = GoalEvaluator(task)
        self.reset(state)

    def _instantiate_removers(self, task) -> None:
        """A slot the task instantiates as a leaf category (``task.instantiated``: a garment.n.01 that is
        boxers) is a particle remover with its leaf's bddl parameters, read here from
        ``knowledge.remover_requirement`` (toggle, saturation alternatives) with this world's own code, over
        copies of the statics' tables, which must say the same."""
        leaves = dict(getattr(task, "instantiated", None) or {})
        if not leaves:
            return
        pt = self._pt
        sup, tog, sat, with_ = (np.array(a, bool) for a in (pt.support, pt.needs_toggle, pt.needs_sat, pt.sat_with))
        self._remover = self._remover.copy()
        systems = [k for k in range(len(task.synsets)) if task.synsets[k] and pt.systems[k]]
        for t, leaf in leaves.items():
            self._remover[t] = True
            for s in systems:
                req = knowledge.remover_requirement(leaf, task.synsets[s])
                sup[t, s] = req is not None
                tog[t, s] = req is not None and req[0]
                sat[t, s] = req is not None and bool(req[1])
                if sat[t, s]:
                    with_[s] = False
                    for k in systems:
                        with_[s, k] = any(knowledge.is_a(task.synsets[k], alt) for alt in req[1])
        self._pt = pt.replace(support=sup, needs_toggle=tog, needs_sat=sat, sat_with=with_)

    # ------------------------------------------------------------------------------------------ state
    def reset(self, state: WorldState) -> None:
        """Start from ``state`` (copied; the caller's arrays are never modified)."""
        self.present = np.array(state.present, bool)
        self.binary = np.array(state.binary, bool)
        self.unary = np.array(state.unary, bool)
        self._unary_start = self.unary.copy()       # the states rules fire on (step: before heat acts)
        self.room = np.array(state.room, np.int32)
        self.pose = np.array(state.pose, np.float32)
        self.held = int(state.held)
        self.agent_near = int(state.agent_near)
        self.agent_pos = np.array(state.agent_pos, np.float32)
        self.agent_room = int(state.agent_room)
        self.clock = np.array(state.clock, np.int64)          # hook (cover): mjx_world.ambient
        self.capacity = int(self.present.shape[0])

    def state(self) -> WorldState:
        """The current state as a :class:`WorldState` of numpy arrays (copies)."""
        return make_state(present=self.present.copy(), binary=self.binary.copy(), unary=self.unary.copy(),
                          room=self.room.copy(), pose=self.pose.copy(), held=np.int32(self.held),
                          agent_near=np.int32(self.agent_near), agent_pos=self.agent_pos.copy(),
                          agent_room=np.int32(self.agent_room), clock=self.clock.astype(np.uint8))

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
        self._unary_start = self.unary.copy()
        self._heat_and_cool()
        self._ignite()
        self._run_sources()
        self._launder()
        before = self.binary.copy(), self.unary.copy()
        self._fire_rules()
        self._fill_by_cut(*before)
        return out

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
            pours, fills, soaks = self._particles(t, effect)
            self._empty_source(t, pours)         # hook (cover): what leaves the source (mjx_world.quantity)
            self.binary[_SATURATED, t] |= soaks       # a remover target (a pot plant) soaks up what is poured on it
            if self._fillable[t]:
                self.binary[_CONTAINS, t] |= pours
                self.binary[_FILLED, t] |= fills
            if self._pt.coverable[t]:                 # what is poured wets / coats the target's surface
                self.binary[_COVERED, t] |= pours
        elif op == "flip":                            # turned over: contents fall out, systems spill
            self._drop_contents(t)
            self.binary[_CONTAINS, t, :] = False
            self.binary[_FILLED, t, :] = False
            self._shed(t)

    def _shed(self, t: int) -> None:
        """``t`` turned over: the physical, non-liquid systems that cover it fall off (breadcrumbs off a plate;
        mjx_world.particles.shedding); dust, stains and liquids stay."""
        self.binary[_COVERED, t, np.asarray(self._pt.sheds, bool)] = False

    def _empty_source(self, t: int, pours: np.ndarray) -> None:
        """The held object after pouring ``pours`` at ``t``: each system it contains or is filled with leaves it,
        unless it produces it (particle source or applier of it, or insource) or is filled with it and its
        bounding box is bigger than the target's (docs: :mod:`mjx_world.quantity`)."""
        h, b = self.held, self.binary
        for k in np.flatnonzero(pours):
            if not (b[_CONTAINS, h, k] or b[_FILLED, h, k]):
                continue
            if b[_INSOURCE, h, k] or self._pt.makes[h, k] or self._pt.applies[h, k]:
                continue
            if b[_FILLED, h, k] and self._quantity.bigger[h, t]:
                continue
            b[_CONTAINS, h, k] = b[_FILLED, h, k] = False

    # ------------------------------------------------------------------------------------------ goal
    def goal(self) -> tuple[bool, tuple[bool, ...]]:
        """(satisfied, per top-level conjunct) of the task's BDDL goal in the current state."""
        terms = tuple(self._goal.holds(c, self) for c in self.task.goal_conjuncts)
        return all(terms), terms

    def goal_satisfied(self) -> bool:
        """The thesis' success rule: the BDDL goal holds."""
        return all(self._goal.holds(c, self) for c in self.task.goal_conjuncts)
