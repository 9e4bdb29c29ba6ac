"""The task data: :class:`TaskSpec` (static, typed, indexed by object slot), its init literals and the
generator's init choices."""
from __future__ import annotations

import dataclasses
from typing import Mapping

import numpy as np

from mjx_world import bddl_io, knowledge, predicates
from mjx_world.bddl_io import Expr


AGENT_SYNSET = "agent.n.01"

# World predicates that an object can only take if it has the matching bddl ability; init leaves them open
# when no literal fixes them (the generator samples them).
FREE_UNARY_ABILITY = {"open": "openable", "toggled_on": "toggleable"}

STORED = frozenset(predicates.BINARY) | frozenset(predicates.UNARY) | {"inroom"}

DEFAULT_DISTRACTORS = 4

DEFAULT_WILDCARD = 2


@dataclasses.dataclass(frozen=True)
class Literal:
    """One ground init literal: ``(pred *args)`` or its negation. ``inroom`` args = (object slot, room index)."""
    pred: str
    args: tuple[int, ...]
    positive: bool


@dataclasses.dataclass(frozen=True)
class InitChoice:
    """Something the init leaves open for the generator to decide.

    kind ``wildcard``: ``slots`` are the expansion of the wildcard instance ``detail`` (slot 0 on by default,
    the rest optional); ``rooms`` the rooms it is ``inroom``. kind ``unary_free``: ``pred`` of ``slots[0]``
    is not fixed by the init (e.g. whether a cabinet starts open). kind ``distractor``: ``slots[0]`` is a
    distractor that may be present in one of ``rooms`` (the first is the canonical one; the others are the
    activity's rooms whose bddl inventory lists its category). kind ``category``: ``slots[0]``'s synset is realised
    by any of several OmniGibson categories (``options``; ``TaskSpec.categories`` holds the default). kind
    ``structure``: ``slots[0]`` is a door of the scene, always present, fixed in room ``rooms[0]``. kind
    ``hidden``: ``slots[0]`` is a hidden intermediate of synset ``detail`` (``TaskSpec.is_hidden``).
    """
    kind: str
    slots: tuple[int, ...]
    pred: str = ""
    rooms: tuple[int, ...] = ()
    detail: str = ""
    options: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True, eq=False)
class TaskSpec:
    """Static data of one activity problem; equality and hash use ``key`` (activity, problem, n_distractors).

    Per-slot tuples/arrays have length ``capacity`` (O); padding slots have name ``""`` and all-False masks.
    """
    activity: str
    problem: int
    n_distractors: int
    n_wildcard: int
    object_names: tuple[str, ...]       # [O] BDDL instance ids ("" = padding)
    synsets: tuple[str, ...]            # [O] declared synset (the :objects type)
    categories: tuple[str, ...]         # [O] chosen OmniGibson category
    category_options: tuple[tuple[str, ...], ...]  # [O] every category of the synset (subtree if not a leaf)
    generic_names: tuple[str, ...]      # [O] "carton_of_milk" from carton__of__milk.n.01
    capacity: int
    n_objects: int                      # slots in use (objects + wildcard extras + distractors + doors)
    is_agent: np.ndarray                # bool[O]
    is_fixed: np.ndarray                # bool[O] sceneObject per taxonomy (unless the init places it), or bound to a room by inroom
    is_substance: np.ndarray            # bool[O] particle systems (water, stain, ...)
    is_distractor: np.ndarray           # bool[O]
    optional: np.ndarray                # bool[O] wildcard extras the generator may enable
    default_present: np.ndarray         # bool[O] slots present in the canonical instance
    abilities: Mapping[str, np.ndarray]  # ability -> bool[O], every ability in bddl's taxonomy
    rooms: tuple[str, ...]              # room types named by inroom, first-appearance order
    init: tuple[Literal, ...]
    init_choices: tuple[InitChoice, ...]
    goal: Expr                          # bddl_io.And of the top-level conjuncts
    goal_conjuncts: tuple[Expr, ...]
    goal_raw: tuple                     # bddl's parsed goal (nested lists), for reference evaluation
    goal_terms: tuple[str, ...]         # rendered conjuncts, e.g. "toggled_on(?radio_receiver.n.01_1)"
    wildcards: Mapping[str, tuple[int, ...]]  # "X_*" -> its slots
    aliases: Mapping[str, tuple[int, ...]]    # lowercase name -> candidate slots, best first
    supported: bool
    unsupported_reasons: tuple[str, ...]
    #: slot -> the leaf synset a slot of a non-leaf synset is instantiated as, for a particleRemover ability
    #: its node lacks and the goal needs (``task.objects.instantiate_removers``; ``categories`` holds that
    #: leaf's category); empty for almost every activity
    instantiated: Mapping[int, str] = dataclasses.field(default_factory=dict)

    @property
    def key(self) -> tuple:
        """(activity, problem, n_distractors), plus n_wildcard when it is not the default."""
        k = (self.activity, self.problem, self.n_distractors)
        return k if self.n_wildcard == DEFAULT_WILDCARD else k + (self.n_wildcard,)

    def __hash__(self) -> int:
        return hash(self.key)

    def __eq__(self, other) -> bool:
        return isinstance(other, TaskSpec) and self.key == other.key

    def __repr__(self) -> str:
        return f"TaskSpec({self.activity!r}, problem={self.problem}, objects={self.n_objects}, O={self.capacity})"

    def slot(self, name: str) -> int:
        """Slot of a BDDL instance id (KeyError if unknown)."""
        return self.object_names.index(name)

    @property
    def task_mask(self) -> np.ndarray:
        """bool[O]: BDDL slots (incl. wildcard expansions), not distractors or padding."""
        used = np.array([bool(n) for n in self.object_names])
        return used & ~self.is_distractor & ~self.is_structure & ~self.is_hidden

    @property
    def is_structure(self) -> np.ndarray:
        """bool[O]: the scene's doors (``InitChoice`` kind ``structure``): present and fixed, not BDDL objects."""
        out = np.zeros(self.capacity, bool)
        for c in self.init_choices:
            if c.kind == "structure":
                out[c.slots[0]] = True
        return out

    @property
    def is_hidden(self) -> np.ndarray:
        """bool[O]: hidden intermediates of chained recipes (``InitChoice`` kind ``hidden``,
        :func:`mjx_world.transitions.hidden_intermediates`): in the scene's slots, ``future`` until a rule makes
        them, not BDDL objects, not default-present (no prompt lists them)."""
        out = np.zeros(self.capacity, bool)
        for c in self.init_choices:
            if c.kind == "hidden":
                out[c.slots[0]] = True
        return out

    def domain(self, synset: str) -> np.ndarray:
        """bool[O]: the slots a quantifier over ``synset`` ranges over.

        As bddl does (``object_map[category]``): the task slots declared with exactly that type. If none is,
        the task slots whose synset descends from it in the taxonomy.
        """
        mask = self.task_mask
        exact = np.array([s == synset for s in self.synsets]) & mask
        if exact.any():
            return exact
        return np.array([bool(s) and knowledge.is_a(s, synset) for s in self.synsets]) & mask

    @property
    def goal_mask(self) -> np.ndarray:
        """bool[O]: slots the goal names or quantifies over (what a plan has to touch or check)."""
        mask = np.zeros(self.capacity, bool)
        for atom, _ in bddl_io.atoms_with_polarity(self.goal):
            for a in atom.args:
                if isinstance(a, bddl_io.Const):
                    mask[a.slot] = True
        for t in bddl_io.quantified_types(self.goal):
            mask |= self.domain(t)
        return mask

    def literal_str(self, lit: Literal) -> str:
        if lit.pred == "inroom":
            body = f"inroom {self.object_names[lit.args[0]]} {self.rooms[lit.args[1]]}"
        else:
            body = " ".join([lit.pred] + [self.object_names[a] for a in lit.args])
        return f"({body})" if lit.positive else f"(not ({body}))"
