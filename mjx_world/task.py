"""A BEHAVIOR-1K activity (bddl problem file) as static, typed task data: ``load_task(...) -> TaskSpec``.

Parsing happens here, at the edge: bddl's own parser (``bddl.activity.Conditions``) reads the problem, and its
objects, init literals and goal become frozen dataclasses and numpy arrays indexed by object slot. The goal
compiler (``mjx_world.goal``) and the instance generator build JAX arrays from this, never from strings.

Slot layout (``object_names``): the BDDL instances in ``:objects`` order (the agent where BDDL lists it);
a wildcard instance ``X_*`` expands in place to ``n_wildcard`` slots named with the next free instance numbers
of its synset (the first one on by default, the others ``optional`` for the generator to switch on); then
``n_distractors`` distractor slots; then padding up to ``capacity`` (a multiple of 8).
"""
from __future__ import annotations

import contextlib
import dataclasses
import functools
import re
import sys
from typing import Mapping

import numpy as np
from bddl.activity import Conditions

from mjx_world import bddl_io, knowledge, predicates
from mjx_world.bddl_io import Expr

AGENT_SYNSET = "agent.n.01"
# World predicates that an object can only take if it has the matching bddl ability; init leaves them open
# when no literal fixes them (the generator samples them).
FREE_UNARY_ABILITY = {"open": "openable", "toggled_on": "toggleable"}
STORED = frozenset(predicates.BINARY) | frozenset(predicates.UNARY) | {"inroom"}
_INSTANCE = re.compile(r"^(?P<synset>.+)_(?P<num>\d+|\*)$")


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
    is_fixed: np.ndarray                # bool[O] sceneObject per taxonomy, or bound to a room by inroom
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


def _transitions():
    from mjx_world import transitions   # imports bddl's recipe files; only tasks with future objects need it
    return transitions


def _pad8(n: int) -> int:
    return max(8, -(-n // 8) * 8)


def _instance_number(name: str) -> int | None:
    m = _INSTANCE.match(name)
    if m and m.group("num") != "*":
        return int(m.group("num"))
    return None


@functools.lru_cache(maxsize=None)
def _conditions(activity: str, problem: int) -> Conditions:
    """bddl's parse of the problem; bddl's parser prints warnings to stdout, which go to stderr here."""
    with contextlib.redirect_stdout(sys.stderr):
        return Conditions(activity, problem, "omnigibson")


def _choose_category(options: tuple[str, ...], room_types: list[str]) -> str:
    """Among a synset's categories pick the one most frequent in its rooms' inventories (then overall)."""
    if len(options) <= 1:
        return options[0] if options else ""
    inv = knowledge.room_inventories()

    def score(cat: str) -> tuple:
        in_room = sum(dict(inv.get(r, ())).get(cat, 0) for r in room_types)
        overall = sum(dict(v).get(cat, 0) for v in inv.values())
        return (in_room, overall)

    return max(options, key=lambda c: (score(c), -options.index(c)))


DEFAULT_DISTRACTORS = 4
DEFAULT_WILDCARD = 2


def load_task(activity: str, problem: int = 0, *, n_distractors: int = DEFAULT_DISTRACTORS,
              n_wildcard: int = DEFAULT_WILDCARD) -> TaskSpec:
    """Load ``activity``'s ``problem{problem}.bddl`` from the bddl package into a :class:`TaskSpec` (cached:
    equal arguments give the same object).

    ``n_wildcard``: slots a wildcard instance ``X_*`` expands to (OmniGibson binds it to every remaining scene
    object of the synset in its room; the thesis' scenes had 1-26). Raises whatever bddl raises for a
    missing/malformed file; representational gaps (predicates the world does not store, ...) do not raise but
    set ``supported=False`` with ``unsupported_reasons``.
    """
    return _load(activity, int(problem), int(n_distractors), int(n_wildcard))


@functools.lru_cache(maxsize=None)
def _load(activity: str, problem: int, n_distractors: int, n_wildcard: int) -> TaskSpec:
    conds = _conditions(activity, problem)
    reasons: list[str] = []
    rooms, inroom_of = _rooms(conds.parsed_initial_conditions)
    names, syns, optional, wildcards = _expand_objects(conds.parsed_objects, n_wildcard)
    n_task = len(names)
    distractors = _pick_distractors(set(syns), rooms, n_distractors)
    if len(distractors) < n_distractors:
        reasons.append(f"distractors: only {len(distractors)} of {n_distractors} found")
    names += [f"{syn}_1" for _, syn, _ in distractors]
    syns += [syn for _, syn, _ in distractors]
    optional += [False] * len(distractors)
    structure = _scene_structure(set(syns), rooms)
    n_extra = len(names)
    names += [f"{syn}_{k + 1}" for k, (_, syn, _) in enumerate(structure)]
    syns += [syn for _, syn, _ in structure]
    optional += [False] * len(structure)
    structure_slots = set(range(n_extra, len(names)))
    # hidden intermediates of chained recipes (mjx_world.transitions): future slots no prompt lists
    raw_init = list(conds.parsed_initial_conditions)
    task_syn_of = dict(zip(names[:n_task], syns[:n_task]))
    future_syns = tuple(dict.fromkeys(task_syn_of[x[1]] for x in raw_init if x[0] == "future" and x[1] in task_syn_of))
    hidden = _transitions().hidden_intermediates(syns[:n_task], future_syns) if future_syns else ()
    n_shown = len(names)
    names += [f"{h}_1" for h in hidden]
    syns += list(hidden)
    optional += [False] * len(hidden)
    raw_init += [["future", f"{h}_1"] for h in hidden]
    n_objects = len(names)
    capacity = _pad8(n_objects)
    names_p = tuple(names) + ("",) * (capacity - n_objects)
    syns_p = tuple(syns) + ("",) * (capacity - n_objects)
    name_to_slot = {n: i for i, n in enumerate(names)}

    # --- per-slot knowledge
    wildcard_of = {s: w for w, slots in wildcards.items() for s in slots}
    room_types_of = [inroom_of.get(wildcard_of.get(i, n), rooms) for i, n in enumerate(names[:n_task])]
    room_types_of += [[rooms[r]] for _, _, r in distractors]
    room_types_of += [[rooms[r]] for _, _, r in structure]
    room_types_of += [rooms for _ in hidden]
    cat_opts = tuple(knowledge.categories(s) or ((knowledge.generic_name(s),) if s else ()) for s in syns_p)
    cats = tuple(_choose_category(cat_opts[i], room_types_of[i]) if i < n_objects else ""
                 for i in range(capacity))
    generic = tuple(knowledge.generic_name(s) if s else "" for s in syns_p)
    in_room = {i for i, n in enumerate(names[:n_task]) if wildcard_of.get(i, n) in inroom_of}
    is_fixed = np.array([bool(s) and s != AGENT_SYNSET and (knowledge.is_scene_object(s) or i in in_room
                                                                  or i in structure_slots)
                         for i, s in enumerate(syns_p)], bool)
    is_distractor = np.zeros(capacity, bool)
    is_distractor[n_task:n_extra] = True
    optional_a = np.zeros(capacity, bool)
    optional_a[:n_objects] = optional
    default_present = np.zeros(capacity, bool)
    default_present[:n_task] = ~optional_a[:n_task]
    default_present[sorted(structure_slots)] = True
    abilities = _ability_masks(syns_p)

    init, fixed_unary = _init_literals(raw_init, name_to_slot, wildcards, rooms, reasons)
    choices = [InitChoice("wildcard", slots, rooms=tuple(rooms.index(r) for r in inroom_of.get(w, ())), detail=w)
               for w, slots in wildcards.items()]
    choices += [InitChoice("unary_free", (i,), pred=pred)
                for pred, ability in FREE_UNARY_ABILITY.items()
                for i in range(n_shown) if abilities[ability][i] and (pred, i) not in fixed_unary]
    choices += [InitChoice("category", (i,), detail=cats[i], options=cat_opts[i])
                for i in range(n_task) if len(cat_opts[i]) > 1]
    choices += [InitChoice("distractor", (n_task + k,), rooms=_distractor_rooms(cat, r, rooms), detail=cats[n_task + k])
                for k, (cat, _, r) in enumerate(distractors)]
    choices += [InitChoice("structure", (n_extra + k,), rooms=(r,), detail=cat) for k, (cat, _, r) in enumerate(structure)]
    choices += [InitChoice("hidden", (n_shown + k,), detail=h) for k, h in enumerate(hidden)]

    goal, conjuncts, terms = _goal(conds.parsed_goal_conditions, name_to_slot, set(syns[:n_task]), reasons)
    reasons = list(dict.fromkeys(reasons))
    blocking = [r for r in reasons if not r.startswith("distractors:")]
    return TaskSpec(
        activity=activity, problem=problem, n_distractors=n_distractors, n_wildcard=n_wildcard,
        object_names=names_p, synsets=syns_p, categories=cats, category_options=cat_opts,
        generic_names=generic, capacity=capacity, n_objects=n_objects,
        is_agent=np.array([s == AGENT_SYNSET for s in syns_p], bool), is_fixed=is_fixed,
        is_substance=np.array([bool(s) and knowledge.is_substance(s) for s in syns_p], bool),
        is_distractor=is_distractor, optional=optional_a, default_present=default_present,
        abilities=abilities, rooms=tuple(rooms), init=tuple(init), init_choices=tuple(choices),
        goal=goal, goal_conjuncts=conjuncts, goal_raw=_freeze(conds.parsed_goal_conditions),
        goal_terms=terms, wildcards=wildcards,
        aliases=_aliases(names_p[:n_objects], cats[:n_objects], generic[:n_objects]),
        supported=not blocking, unsupported_reasons=tuple(reasons),
    )


def _rooms(raw_init) -> tuple[list[str], dict[str, list[str]]]:
    """Room types named by ``inroom`` (first-appearance order) and instance -> its rooms."""
    rooms: list[str] = []
    inroom_of: dict[str, list[str]] = {}
    for lit in raw_init:
        if lit[0] == "inroom":
            if lit[2] not in rooms:
                rooms.append(lit[2])
            inroom_of.setdefault(lit[1], []).append(lit[2])
    return rooms, inroom_of


def _expand_objects(parsed_objects: Mapping[str, list[str]], n_wildcard: int):
    """:objects -> (names, synsets, optional, wildcards) with each ``X_*`` expanded in place to
    ``n_wildcard`` slots numbered after the synset's highest explicit instance (as OmniGibson names them)."""
    names: list[str] = []
    syns: list[str] = []
    optional: list[bool] = []
    wildcards: dict[str, tuple[int, ...]] = {}
    for synset, insts in parsed_objects.items():
        next_num = max((n for n in map(_instance_number, insts) if n is not None), default=0) + 1
        for inst in dict.fromkeys(insts):   # a repeated instance is one object (bddl's scope is a dict)
            if not inst.endswith("_*"):
                names.append(inst)
                syns.append(synset)
                optional.append(False)
                continue
            wildcards[inst] = tuple(range(len(names), len(names) + n_wildcard))
            for k in range(n_wildcard):
                names.append(f"{synset}_{next_num + k}")
                syns.append(synset)
                optional.append(k > 0)
            next_num += n_wildcard
    return names, syns, optional, wildcards


def _scene_structure(task_syns: set[str], rooms: list[str]) -> list[tuple[str, str, int]]:
    """(category, synset, room index) of each room's structure (a door, :func:`knowledge.structure_of_room`),
    unless the activity lists that synset itself. They are not BDDL objects: marked like distractors, but
    always present and fixed in their room."""
    return [(cat, syn, ri) for ri, room in enumerate(rooms) for cat, syn in knowledge.structure_of_room(room)
            if syn not in task_syns]


def _pick_distractors(task_syns: set[str], rooms: list[str], n: int) -> list[tuple[str, str, int]]:
    """``n`` (category, synset, room index): movable objects from bddl's room lists of the activity's rooms,
    round-robin over the rooms, most frequent first; rooms with too few fall back to all rooms' lists."""
    out: list[tuple[str, str, int]] = []
    if not rooms:
        return out
    taken = set(task_syns)
    queues = {r: list(knowledge.distractor_candidates(r)) for r in rooms}
    ri = 0
    while len(out) < n and any(queues.values()):
        room = rooms[ri % len(rooms)]
        ri += 1
        while queues[room]:
            cat, syn = queues[room].pop(0)
            if syn not in taken:
                taken.add(syn)
                out.append((cat, syn, rooms.index(room)))
                break
    for cat, syn in knowledge.distractor_candidates(None):
        if len(out) >= n:
            break
        if syn not in taken:
            taken.add(syn)
            out.append((cat, syn, len(out) % len(rooms)))
    return out


def _distractor_rooms(category: str, default_room: int, rooms: list[str]) -> tuple[int, ...]:
    """Rooms a distractor may stand in: its default room first, then every other room of the activity whose
    bddl room inventory lists its category (the generator picks one)."""
    inv = knowledge.room_inventories()
    others = [r for r, name in enumerate(rooms)
              if r != default_room and category in dict(inv.get(name, ()))]
    return (default_room, *others)


def _ability_masks(syns_p: tuple[str, ...]) -> dict[str, np.ndarray]:
    """ability -> read-only bool[O], for every ability bddl's taxonomy knows."""
    slot_abilities = [knowledge.abilities(s) if s else frozenset() for s in syns_p]
    out = {}
    for ab in knowledge.all_abilities():
        arr = np.array([ab in a for a in slot_abilities], bool)
        arr.setflags(write=False)
        out[ab] = arr
    return out


def _init_literals(raw_init, name_to_slot, wildcards, rooms, reasons):
    """bddl init literals -> ``Literal`` over slots (wildcards over all their slots), and the set of
    (unary predicate, slot) the init fixes."""
    init: list[Literal] = []
    fixed_unary: set[tuple[str, int]] = set()
    for lit in raw_init:
        positive = lit[0] != "not"
        pred, *args = lit if positive else lit[1]
        if pred not in STORED:
            reasons.append(f"init predicate not stored: {pred}")
            continue
        objs = args[:1] if pred == "inroom" else args
        slot_lists = [wildcards.get(a) or ((name_to_slot[a],) if a in name_to_slot else None) for a in objs]
        if any(s is None for s in slot_lists):
            reasons.append(f"init names an unknown object: {lit}")
            continue
        for combo in _product(slot_lists):
            if pred == "inroom":
                init.append(Literal("inroom", (combo[0], rooms.index(args[1])), positive))
                continue
            init.append(Literal(pred, combo, positive))
            if len(combo) == 1:
                fixed_unary.add((pred, combo[0]))
    return init, fixed_unary


def _goal(raw_goal, name_to_slot, task_syns, reasons):
    """bddl goal conjuncts -> (And(conjuncts), conjuncts, rendered terms); problems go to ``reasons``."""
    def resolve(name: str) -> int:
        if name in name_to_slot:
            return name_to_slot[name]
        raise bddl_io.ParseError(f"goal names an unknown object: {name}")

    conjuncts: list[Expr] = []
    for raw in raw_goal:
        try:
            conjuncts.append(bddl_io.to_expr(raw, resolve))
        except bddl_io.ParseError as e:
            reasons.append(str(e))
    goal = bddl_io.And(tuple(conjuncts))
    for p in sorted(bddl_io.predicates_of(goal)):
        if p not in STORED or p == "inroom":
            reasons.append(f"goal predicate not stored: {p}")
    for t in sorted(bddl_io.quantified_types(goal)):
        if not any(knowledge.is_a(s, t) for s in task_syns):
            reasons.append(f"quantifier over a type with no objects: {t}")
    return goal, tuple(conjuncts), tuple(bddl_io.render_term(raw) for raw in raw_goal)


def _product(lists):
    if not lists:
        yield ()
        return
    for head in lists[0]:
        for tail in _product(lists[1:]):
            yield (head,) + tail


def _freeze(x):
    return tuple(_freeze(e) for e in x) if isinstance(x, list) else x


def thaw(x):
    """Nested tuples back to the nested lists bddl works with."""
    return [thaw(e) for e in x] if isinstance(x, tuple) else x


def _aliases(names, cats, generic) -> dict[str, tuple[int, ...]]:
    """Lower-case names a model might write -> slots: instance ids, ``generic_k``, ``generic``, categories."""
    out: dict[str, list[int]] = {}

    def add(key: str, slot: int) -> None:
        lst = out.setdefault(key.lower(), [])
        if slot not in lst:
            lst.append(slot)

    for i, n in enumerate(names):
        add(n, i)
    for i, n in enumerate(names):
        num = _instance_number(n)
        add(generic[i], i)
        if cats[i]:
            add(cats[i], i)
        if num is not None:
            add(f"{generic[i]}_{num}", i)
            if cats[i]:
                add(f"{cats[i]}_{num}", i)
    return {k: tuple(v) for k, v in out.items()}
