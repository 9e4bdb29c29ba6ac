"""How many BEHAVIOR-1K activities the symbolic world can run, and what keeps the others out.

``python -m mjx_world.coverage [--json] [--problem N]`` loads every activity in the bddl package and classifies
it. An activity is *runnable* when it loads, its goal compiles (and traces) to a JAX predicate, its init is
representable in ``WorldState``, every goal atom can be driven to the polarity the goal needs by some
primitive of the world's primitive set (:data:`PRIMITIVE_EFFECTS`) or a transition (:data:`TRANSITION_EFFECTS`),
and the task's own objects can do it (a tool that removes the stain, a source hot enough, something that
holds the system to pour). ``runnable`` counts the ``strict`` profile, which implements every primitive the
``omnigibson`` profile does and more (POUR, FOLD, UNFOLD, PLACE_UNDER; the thesis' bridge fails those);
``runnable_by_profile`` gives both. The JSON object carries
``activities``, ``loaded``, ``runnable``, ``reasons`` (reason -> number of activities it keeps out),
``sole_reasons`` (the same for activities kept out by that reason alone), ``runnable_activities``,
``kept_out`` (activity -> its reasons), ``ruled_out`` (those bddl's own definitions rule out, by at least one
reason: activity -> [[reason, the definition that decides it], ...] for those reasons,
:data:`BDDL_DEFINITIONS`), ``world_limits`` (the others: activity -> the reasons that are limits of the
symbolic world), ``target_relational`` (goals that use only
the ten relational/open/toggle predicates) and, for every named subset the caller passes to :func:`report`
(e.g. ``thesis15``, Table 9 of the thesis: ``bench.thesis.tasks.THESIS15_ACTIVITIES``), its runnable count.

The reasons per kind of need (stains, pours, emptying, heat, recipes) are :mod:`mjx_world.coverage_reasons`.
"""
from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import sys
from typing import Mapping, Sequence

import jax
import numpy as np
from bddl.activity import get_all_activities, get_instance_count

from mjx_world import bddl_io, goal_sat, profiles
from mjx_world.coverage_reasons import (amount_reasons, bddl_makes, empty_reasons, fire_reasons, particle_reasons, pour_reasons,
                                       preds_true_at_init, thermal_reasons, transition_reasons, unneeded_frozen)
from mjx_world.generator import canonical_state
from mjx_world.goal import UnsupportedPredicate, compile_goal
from mjx_world.predicates import BINARY_SLOT
from mjx_world.state import empty_state
from mjx_world.task import load_task

#: What the world's primitives (mjx_world.primitives, docs/omnigibson-semantics.md) can change:
#: primitive -> ((predicate, value it can give it), ...). PLACE_ON_TOP also yields the contact relations
#: OmniGibson reports for a placed object (touching; overlaid/draped for cloth; attached for attachables);
#: GRASP takes an object off/out of whatever it was in, on or at.
PRIMITIVE_EFFECTS: dict[str, tuple[tuple[str, bool], ...]] = {
    "NAVIGATE_TO": (),
    "GRASP": tuple((p, False) for p in ("inside", "ontop", "nextto", "under", "touching", "overlaid",
                                        "attached", "draped")),
    "RELEASE": (("ontop", True), ("touching", True)),
    "PLACE_ON_TOP": (("ontop", True), ("touching", True), ("overlaid", True), ("draped", True),
                     ("attached", True)),
    "PLACE_INSIDE": (("inside", True),),
    "PLACE_NEXT_TO": (("nextto", True),),
    "PLACE_UNDER": (("under", True),),
    "OPEN": (("open", True),),
    "CLOSE": (("open", False),),
    "TOGGLE_ON": (("toggled_on", True),),
    "TOGGLE_OFF": (("toggled_on", False),),
    "WIPE": (("covered", False),),
    "SOAK_UNDER": (("saturated", True),),
    "SOAK_INSIDE": (("saturated", True),),
    "POUR": (("contains", True), ("filled", True), ("covered", True)),
    "FOLD": (("folded", True), ("unfolded", False)),
    "UNFOLD": (("unfolded", True), ("folded", False)),
    "ATTACH": (("attached", True), ("touching", True)),
    "HANG": (("attached", True), ("touching", True)),
    "SCREW": (("attached", True), ("touching", True)),
    "PUSH": (("open", False),),
    "FLIP": (("contains", False), ("filled", False), ("ontop", False), ("inside", False)),
}
#: What the world's transitions change without a primitive of their own (mjx_world.thermal): heat sources and
#: sinks act on whatever is placed on or in them.
TRANSITION_EFFECTS: dict[str, tuple[tuple[str, bool], ...]] = {
    "heat sources and sinks": (("hot", True), ("hot", False), ("cooked", True), ("frozen", True), ("frozen", False)),
    "fire (mjx_world.fire)": (("on_fire", True),),
    "running particle sources": (("filled", True), ("contains", True)),
    "transition rules": (("real", True), ("real", False)),
    "washers and dryers": (("covered", False), ("covered", True), ("saturated", True), ("saturated", False)),
}


def changeable(profile: str) -> frozenset[tuple[str, bool]]:
    """(predicate, value) pairs the primitives ``profile`` implements, or a transition, can produce."""
    prims = [p for p in PRIMITIVE_EFFECTS if p in profiles.IMPLEMENTED[profile]]
    return frozenset(e for effs in [*(PRIMITIVE_EFFECTS[p] for p in prims), *TRANSITION_EFFECTS.values()] for e in effs)


#: What the most capable profile (``strict``) can change; ``omnigibson``'s set is a subset.
CHANGEABLE: frozenset[tuple[str, bool]] = changeable("strict")
assert changeable("omnigibson") <= CHANGEABLE
RELATIONAL_TARGET = frozenset({"inside", "ontop", "nextto", "under", "open", "toggled_on", "touching",
                               "overlaid", "attached", "draped"})


@dataclasses.dataclass(frozen=True)
class Verdict:
    """The classification of one activity problem."""
    activity: str
    loaded: bool
    runnable: bool                      # in the ``strict`` profile
    reasons: tuple[str, ...]            # ``strict``'s
    goal_predicates: tuple[str, ...] = ()
    omnigibson_reasons: tuple[str, ...] = ()   # what keeps it out of the ``omnigibson`` profile

    @property
    def runnable_omnigibson(self) -> bool:
        return self.loaded and not self.omnigibson_reasons


#: Kept-out reasons that bddl's own definitions decide, by their opening words -> the definition that rules
#: the activity out. An activity with one of these reasons is *impossible* (``ruled_out``: every reason stands
#: in the way); any other reason is a limit of the symbolic world (``world_limits``, for an activity with no
#: reason bddl decides).
BDDL_DEFINITIONS: dict[str, str] = {
    "no tool of the task removes": "bddl particleRemover conditions (object_taxonomy abilities) of the task's "
                                   "tools: none removes the system, or only saturated with a cleaner no object of the "
                                   "task holds or makes; no washer of the task lists it (transition_map washer.json)",
    "no transition rule of the task makes": "bddl transition_map recipes (tm_jsons): none makes it from the task's "
                                            "objects (each input in the recipe's count, its container / machine, heat "
                                            "source, slicer or mixing tool)",
    "no primitive makes not broken": "bddl: breakable objects only break; no recipe or ability makes a broken "
                                     "object whole",
    "nothing of the task pours": "bddl init and abilities: no object of the task holds the system (contains / filled / "
                                 "insource) or is a particleSource / particleApplier of it, and no recipe makes it",
    "nothing of the task gives": "bddl init and abilities: no object of the task holds the system or is a source / "
                                 "applier of it, and no recipe makes it",
    "nothing of the task fills": "bddl init and abilities: nothing of the task is filled with the system, or is a "
                                 "particleSource of it, and no recipe makes it from an input that fills the vessel",
    "no heat source or sink of the task cooks": "bddl heatSource / coldSource temperatures of the task's sources: none "
                                                "reaches the object's cookable temperature",
    "no heat source or sink of the task heats": "bddl heatSource temperatures of the task's sources: none reaches the "
                                                "object's heatable temperature",
    "no heat source of the task ignites": "bddl heatSource temperatures of the task's sources and flammable "
                                          "ignition / fire temperatures of its objects: none is hotter than the "
                                          "object's ignition temperature, directly or through burning objects",
    "no amount of the task's objects fills": "bddl inventory bounding boxes (mjx_world.sizes) and OmniGibson's "
                                              "VOLUME_FILL_PROPORTION (0.2): every object of the task that a cut "
                                              "makes into the system, together, is under 20 % of the container's "
                                              "volume",
    "the goal holds in no state": "bddl condition_evaluation: the goal's connectives and quantifiers are false "
                                  "for every value of its atoms (NQuantifier: forn holds when exactly n of its "
                                  "children do, sum(child_values) == N; ForPairs / ForNPairs count rows and "
                                  "columns; mjx_world.goal_sat)",
    "no heat source or sink of the task freezes": "bddl coldSource temperatures of the task's sources: none reaches "
                                                  "the object's freezable temperature",
}


#: The reason for a goal no state satisfies (:func:`mjx_world.goal_sat.satisfiable` is False).
CONTRADICTION = ("the goal holds in no state: no values of its atoms satisfy bddl's connectives and quantifiers "
                 "(forn counts exactly n)")


#: Activities whose goal needs two objects next to each other while each is inside another container, which the
#: world's placements do not give: ``strict``'s PLACE_NEXT_TO puts the placed object where the target stands (in
#: its container, on its support), so two objects next to each other share their container, and moving either
#: ends the relation. bddl does not rule these out: OmniGibson's NextTo is geometric (AABB gap at most a sixth of
#: the two objects' mean extent, and in each other's horizontal adjacency rays), so clothes in two wardrobes
#: standing side by side can be next to each other; but bddl's init does not place the wardrobes (only
#: ``inroom``) and the symbolic world has no adjacency of fixed furniture. Checked by
#: tests/mjx_world/test_coverage_limits.py (the goal is false for every placement the world can give).
PLACEMENT_LIMITS: dict[str, str] = {
    "sorting_clothes": "the goal needs a nextto across two wardrobes (blouse_1 and trouser_1 in different "
                       "wardrobes, a blouse and a trouser in wardrobe_2, the blouses and the trousers next to each "
                       "other), which only the scene's furniture layout could give",
}
#: The same for one profile only: ``omnigibson``'s PLACE_NEXT_TO puts the object on the floor of the target's
#: room (docs/omnigibson-semantics.md), so two objects next to each other inside one container take a
#: placement the profile does not give.
PROFILE_PLACEMENT_LIMITS: dict[str, dict[str, str]] = {
    "omnigibson": {"store_vodka": "omnigibson's PLACE_NEXT_TO puts a bottle on the floor next to the other, out "
                                  "of the cabinet (both bottles inside it, next to each other)"},
}


#: relations a placement establishes with the placed (held) object as first argument, and that nothing else
#: makes: where the first argument is fixed furniture, no primitive can make them hold
MOVED_BY_PLACEMENT = ("inside", "ontop", "under", "overlaid", "draped", "attached")


def _required_atoms(expr, env: dict, task):
    """(atom, first-argument slots, env) of the positive atoms every way of satisfying ``expr`` needs, each
    with one of the partners its second argument ranges over: through ``and`` and ``forall``, and through
    ``exists`` / ``forn`` with n >= 1 for an atom whose first argument is not the quantified object (each
    branch needs it, with that branch's partner: clearing_table_after_breakfast's one plate that the
    fridge must be inside); an ``or``, ``not`` or ``imply`` leaves a choice."""
    if isinstance(expr, bddl_io.Atom) and expr.args:
        a = expr.args[0]
        if isinstance(a, bddl_io.Const):
            yield expr, (a.slot,), env
        elif a.name in env:
            yield expr, tuple(int(i) for i in env[a.name]), env
    elif isinstance(expr, bddl_io.And):
        for c in expr.children:
            yield from _required_atoms(c, env, task)
    elif isinstance(expr, bddl_io.Quant) and expr.kind == "forall":
        yield from _required_atoms(expr.body, {**env, expr.var: np.flatnonzero(task.domain(expr.type))}, task)
    elif isinstance(expr, bddl_io.Quant) and (expr.kind == "exists" or (expr.kind == "forn" and expr.n >= 1)):
        # one branch at least must hold: an atom every branch needs, whose first argument is not the branch's
        # own object, is needed with one of the partners the branches give (the variable ranges over them all)
        for atom, xs, inner in _required_atoms(expr.body, {**env, expr.var: np.flatnonzero(task.domain(expr.type))},
                                               task):
            a = atom.args[0]
            if not (isinstance(a, bddl_io.Var) and a.name == expr.var):
                yield atom, xs, inner


def fixed_placement_reasons(task) -> list[str]:
    """The goal needs an object the world holds fixed to be placed: a positive ``inside`` / ``ontop`` / ...
    atom (:data:`MOVED_BY_PLACEMENT`) every way of satisfying the goal needs, whose first argument is fixed
    (``TaskSpec.is_fixed``: a bddl sceneObject bound to a room by ``inroom``, which OmniGibson takes from the
    scene as it stands there; whether that scene object can be moved is its model's ``fixed_base`` in the
    scene file, which neither bddl nor this world has) and which does not hold in the canonical instance, for
    every partner the atom allows. Only a grasped object is ever placed, so in a profile whose GRASP fails on
    fixed furniture (``strict``'s ``graspable`` check; the thesis' bridge grasps anything) no primitive makes
    it hold: a limit of the symbolic world (packing_moving_van: its two chairs are ``inroom`` the garden and
    the goal puts them onto the pickup)."""
    rel = None
    out = []
    for atom, xs, env in _required_atoms(task.goal, {}, task):
        if atom.pred not in MOVED_BY_PLACEMENT or len(atom.args) != 2:
            continue
        fixed = [x for x in xs if task.is_fixed[x] and not task.is_agent[x]]
        if not fixed:
            continue
        b = atom.args[1]    # a variable here is bound by an enclosing forall (_required_atoms' env)
        ys = [b.slot] if isinstance(b, bddl_io.Const) else [int(i) for i in env.get(b.name, ())]
        if rel is None:
            rel = _canonical_relations(task)
            if rel is None:
                return []
        for x in fixed:
            if not any(rel[BINARY_SLOT[atom.pred], x, y] for y in ys):
                out.append(f"the goal places fixed furniture: {atom.pred} {task.object_names[x]} "
                           f"{' / '.join(task.object_names[y] for y in ys) or '?'} ({task.object_names[x]} is "
                           "bound to its room by inroom; only a grasped object is placed)")
    return list(dict.fromkeys(out))


#: how many clauses (and how many partial choices) :func:`nextto_partner_reasons` looks at before it gives up
#: (and flags nothing)
_NEXTTO_MAX_CLAUSES, _NEXTTO_MAX_NODES = 64, 200_000


def _nextto_clauses(expr, env: dict, task):
    """The ``nextto`` clauses every way of satisfying ``expr`` needs (:func:`_pair_clauses`)."""
    return _pair_clauses(expr, env, task, "nextto")


def _pair_clauses(expr, env: dict, task, pred: str, moving=None):
    """The ``pred`` clauses every way of satisfying ``expr`` needs: a list of clauses, each a frozenset of
    ground ``(a, b)`` pairs of which one must hold (``pred a b``), through ``and`` / ``forall`` (each clause
    of each conjunct), ``or`` / ``exists`` / ``forn`` with n >= 1 (one clause, when every branch gives exactly
    one), ``forpairs`` / ``fornpairs`` (one clause per row, when bddl's count needs every row to have a
    satisfied pair, and one per column alike: a row's clause is the union of its pairs' clauses, when each
    gives exactly one; over objects whose presence the world cannot change), nothing else (``not``,
    ``imply``: no requirement). Sound, not complete: a clause is implied by the goal."""
    if isinstance(expr, bddl_io.Atom):
        if expr.pred != pred or len(expr.args) != 2:
            return []
        a, b = (x.slot if isinstance(x, bddl_io.Const) else env.get(x.name) for x in expr.args)
        if a is None or b is None:
            return []
        return [frozenset() if a == b else frozenset({(int(a), int(b))})]    # nextto x x never holds
    if isinstance(expr, bddl_io.And):
        return [c for ch in expr.children for c in _pair_clauses(ch, env, task, pred, moving)]
    branches = None
    if isinstance(expr, bddl_io.Or):
        branches = [_pair_clauses(ch, env, task, pred, moving) for ch in expr.children]
    elif isinstance(expr, bddl_io.Quant):
        dom = [int(i) for i in np.flatnonzero(task.domain(expr.type))]
        bodies = [_pair_clauses(expr.body, {**env, expr.var: i}, task, pred, moving) for i in dom]
        if expr.kind == "forall":
            return [c for b in bodies for c in b]
        if expr.kind == "exists" or (expr.kind == "forn" and expr.n >= 1):
            branches = bodies
    elif isinstance(expr, bddl_io.Pairs):
        d1 = [int(i) for i in np.flatnonzero(task.domain(expr.type1))]
        d2 = [int(i) for i in np.flatnonzero(task.domain(expr.type2))]
        if moving is None:
            moving = goal_sat.changing_presence(task)
        if not d1 or not d2 or any(moving[x] for x in d1 + d2):
            return []                       # the counts follow presence (mjx_world.goal): no requirement here
        cell = {(i, j): _pair_clauses(expr.body, {**env, expr.var1: i, expr.var2: j}, task, pred, moving)
                for i in d1 for j in d2 if i != j}
        need = expr.n if expr.kind == "fornpairs" else min(len(d1), sum(j != d1[0] for j in d2))
        lines = []
        if need >= len(d1):                 # every row needs a satisfied pair
            lines += [[cell[i, j] for j in d2 if j != i] for i in d1]
        if need >= len(d2):                 # every column too
            lines += [[cell[i, j] for i in d1 if i != j] for j in d2]
        return [frozenset().union(*(b[0] for b in line)) for line in lines if all(len(b) == 1 for b in line)]
    if branches and all(len(b) == 1 for b in branches):
        return [frozenset().union(*(b[0] for b in branches))]
    return []


def _node_budget():
    """``spend()``, to call once per search node: raises ``OverflowError`` past :data:`_NEXTTO_MAX_NODES`."""
    left = [_NEXTTO_MAX_NODES]

    def spend():
        left[0] -= 1
        if left[0] < 0:
            raise OverflowError
    return spend


def _canonical_relations(task):
    """bool[NB, O, O]: the canonical instance's relations, or ``None`` when the world cannot build its init
    (that activity has its own reasons)."""
    try:
        return np.asarray(canonical_state(task).binary, bool)
    except Exception:  # noqa: BLE001 - an init the world cannot build has its own reasons
        return None


def _pending(clauses, rel):
    """The distinct clauses (tuples of ``(a, b)`` pairs) none of whose pairs ``rel`` (bool[O, O]) already has,
    shortest first."""
    return sorted(dict.fromkeys(c for c in clauses if not any(rel[a, b] for a, b in c)), key=len)


def nextto_partner_reasons(task) -> list[str]:
    """The goal needs ``nextto`` pairs that no sequence of placements gives. Every profile's PLACE_NEXT_TO
    puts the held object next to one target (``nextto`` both ways), and moving either object ends the pair
    (docs/omnigibson-semantics.md (b)); so each pair that the init does not have is made by the last placement
    of one of its two objects, which must be movable (not fixed, not the agent), and each placement makes one.
    Hence the pairs, as edges of a graph over the objects, form a forest (the object of a cycle placed last
    keeps only the pair its own placement made) with at most one immovable object per tree (a tree of n objects
    has n - 1 pairs, made by at most n - f placements). The goal's clauses (:func:`_nextto_clauses`) must have a
    choice of one pair each that is such a forest; where none has, no plan of placements reaches the goal: a
    limit of the symbolic world (OmniGibson's NextTo is geometric, any number of neighbours; bddl does not
    rule it out). Clauses with a pair the canonical instance already has are left out (it may be kept). Not
    credited: FLIP (and ``omnigibson``'s GRASP, which leaves a container's contents behind) hands a container's
    ``nextto`` row to what was in it."""
    clauses = _nextto_clauses(task.goal, {}, task)
    if not clauses:
        return []
    binary = _canonical_relations(task)
    if binary is None:
        return []
    clauses = _pending(clauses, binary[BINARY_SLOT["nextto"]])
    if not clauses or len(clauses) > _NEXTTO_MAX_CLAUSES:
        return []
    immovable = np.asarray(task.is_fixed, bool) | np.asarray(task.is_agent, bool)
    spend = _node_budget()
    # a forest over the objects the clauses name, each tree with at most one immovable object, has at most
    # this many pairs
    objects = {x for c in clauses for e in c for x in e}
    max_pairs = len(objects) - max(1, sum(bool(immovable[x]) for x in objects))
    undirected = [frozenset(frozenset(e) for e in c) for c in clauses]

    def pairs_still_needed(k, chosen):
        """A lower bound on the new pairs clauses k.. need: how many of them, unsatisfied by ``chosen``,
        share no pair (greedy)."""
        used: set = set()
        n = 0
        for c in undirected[k:]:
            if not (c & chosen) and not (c & used):
                used |= c
                n += 1
        return n

    def feasible(k, parent, fixed_root, chosen):
        """DFS over the clauses from the k-th with the union-find ``parent`` (root -> has an immovable object)."""
        spend()
        if k == len(clauses):
            return True
        undirected_chosen = frozenset(frozenset(e) for e in chosen)
        if len(undirected_chosen) + pairs_still_needed(k, undirected_chosen) > max_pairs:
            return False                                              # more pairs than a forest has
        if any(e in chosen or (e[1], e[0]) in chosen for e in clauses[k]):
            return feasible(k + 1, parent, fixed_root, chosen)       # a pair chosen before satisfies it
        for a, b in sorted(clauses[k]):
            ra, rb = _find(parent, a), _find(parent, b)
            fa, fb = fixed_root.get(ra, bool(immovable[ra])), fixed_root.get(rb, bool(immovable[rb]))
            if ra == rb or (fa and fb):
                continue                                              # a cycle, or two immovable objects
            p2, f2 = dict(parent), dict(fixed_root)
            p2[ra] = rb
            f2[rb] = fa or fb
            if feasible(k + 1, p2, f2, chosen | {(a, b)}):
                return True
        return False

    try:
        if feasible(0, {}, {}, frozenset()):
            return []
    except OverflowError:
        return []
    names = sorted({f"{task.object_names[a]} / {task.object_names[b]}" for c in clauses for a, b in c})
    return ["the goal needs more nextto partners than placements give (each placement makes one pair, moving "
            f"either object ends it; pairs {', '.join(names)})"]


#: relations a placement gives the placed object with its one target only (PLACE_ON_TOP of a cloth /
#: drapeable object: docs/omnigibson-semantics.md (b)); what falls off a flipped or grasped object takes over
#: its row, and a cut object's pieces its row: at most one target per object, unless the init gives more
ONE_TARGET = ("overlaid", "draped")


def one_target_reasons(task) -> list[str]:
    """The goal needs one cloth overlaid (or one drapeable object draped) on two objects at once. The world
    sets ``overlaid`` / ``draped`` only when PLACE_ON_TOP puts the cloth onto its target, with that target
    alone, and moving the cloth ends it (every profile); so an object has at most one such target in any
    state the canonical instance leads to, unless the init gives it more. The goal's clauses
    (:func:`_pair_clauses`) must admit a choice of one pair each in which no object has two targets; where
    none does (wrap_silverware: each napkin on a knife and on a spoon, bddl's ``forpairs`` over both), no plan
    reaches the goal: a limit of the symbolic world. bddl does not rule it out: OmniGibson's Overlaid is
    geometric (the cloth touches the object and its particles' convex hull covers over half of the object's
    base-aligned bounding box, ``object_states/overlaid.py``), so one napkin can lie over a knife and a spoon
    side by side."""
    wanted = {pred: c for pred in ONE_TARGET if (c := _pair_clauses(task.goal, {}, task, pred))}
    if not wanted:
        return []
    binary = _canonical_relations(task)
    if binary is None:
        return []
    out = []
    for pred, clauses in wanted.items():
        rel = binary[BINARY_SLOT[pred]]
        if (rel.sum(axis=1) > 1).any():
            continue                    # the init gives an object two targets: not this rule's world
        clauses = _pending(clauses, rel)
        if not clauses or len(clauses) > _NEXTTO_MAX_CLAUSES:
            continue
        spend = _node_budget()

        def feasible(k, target):
            spend()
            if k == len(clauses):
                return True
            if any(target.get(a) == b for a, b in clauses[k]):
                return feasible(k + 1, target)
            return any(feasible(k + 1, {**target, a: b}) for a, b in sorted(clauses[k]) if a not in target)

        try:
            if feasible(0, {}):
                continue
        except OverflowError:
            continue
        firsts = sorted({a for c in clauses for a, _b in c})
        names = ", ".join(task.object_names[a] for a in firsts)
        out.append(f"the goal needs one object {pred} on two at once ({names}: a placement gives one target)")
    return out


def _find(parent: dict, x: int) -> int:
    while parent.get(x, x) != x:
        x = parent[x]
    return x


def bddl_definition(reason: str) -> str | None:
    """The bddl definition that decides a kept-out ``reason`` (:data:`BDDL_DEFINITIONS`), or None when the
    reason is a limit of the symbolic world."""
    return next((d for k, d in BDDL_DEFINITIONS.items() if reason.startswith(k)), None)


def goal_needs(task) -> set[tuple[str, bool]]:
    """(predicate, polarity) pairs the goal can require; polarity flips under not / imply's antecedent."""
    return set((a.pred, pol) for a, pol in bddl_io.atoms_with_polarity(task.goal))


def classify(activity: str, problem: int = 0, *, trace: bool = True) -> Verdict:
    """Load, compile and check one activity; never raises."""

    try:
        task = load_task(activity, problem)
    except Exception as e:  # a broken or missing bddl file is data here
        return Verdict(activity, False, False, (f"load: {type(e).__name__}",))
    base = [r for r in task.unsupported_reasons if not r.startswith("distractors:")]
    try:
        goal_fn = compile_goal(task)
        if trace:
            jax.eval_shape(goal_fn, empty_state(task.capacity))
    except UnsupportedPredicate as e:
        base.append(f"goal: {e}")
    needs = goal_needs(task)

    true_at_init = preds_true_at_init(task)
    fixed_placement = fixed_placement_reasons(task)
    nextto_partners = nextto_partner_reasons(task) + one_target_reasons(task)
    if goal_sat.satisfiable(task) is False:
        base.append(CONTRADICTION)

    def reasons_in(profile):
        can = changeable(profile)
        out = base + [f"no primitive makes {'' if pol else 'not '}{pred}" for pred, pol in sorted(needs)
                      if (pred, pol) not in can and (pol or pred in true_at_init)]
        if not out:
            out += (particle_reasons(task, profile) + pour_reasons(task, profile) + empty_reasons(task, profile)
                    + amount_reasons(task, profile)
                    + thermal_reasons(task) + fire_reasons(task)
                    + transition_reasons(task, profile))
            # a stain no tool removes, kept where it is, may still leave the goal satisfiable (an imply's
            # antecedent: the stained eggplant stays out of the basket): not a reason then
            drop = set(unneeded_frozen(task, out, profile))
            out = [r for r in out if r not in drop]
        limits = {**PLACEMENT_LIMITS, **PROFILE_PLACEMENT_LIMITS.get(profile, {})}
        if activity in limits:                  # hook (cover): placements the profile does not give
            out.append(limits[activity])
        out += nextto_partners                  # both profiles: one nextto partner per placement
        if any(c == "graspable" for c, _f in profiles.semantics(profile, "GRASP").checks):
            out += fixed_placement              # a profile whose GRASP fails on fixed furniture (strict)
        return tuple(dict.fromkeys(out))

    reasons = reasons_in("strict")
    preds = tuple(sorted({p for p, _ in needs}))
    return Verdict(activity, True, not reasons, reasons, preds, omnigibson_reasons=reasons_in("omnigibson"))


def report(problem: int = 0, *, trace: bool = True, subsets: Mapping[str, Sequence[str]] | None = None) -> dict:
    """The coverage JSON object (contract in docs/cli.md); ``subsets`` maps a name to activities whose
    runnable count gets a key of that name."""

    acts = sorted(a for a in get_all_activities() if get_instance_count(a) > problem)
    verdicts = [classify(a, problem, trace=trace) for a in acts]
    reasons: collections.Counter = collections.Counter()
    for v in verdicts:
        reasons.update(v.reasons)
    sole: collections.Counter = collections.Counter(v.reasons[0] for v in verdicts if len(v.reasons) == 1)
    by_name = {v.activity: v for v in verdicts}
    target = [v for v in verdicts if v.loaded and v.goal_predicates and set(v.goal_predicates) <= RELATIONAL_TARGET]
    return {
        "problem": problem,
        "activities": len(verdicts),
        "loaded": sum(v.loaded for v in verdicts),
        "runnable": sum(v.runnable for v in verdicts),
        "runnable_by_profile": {"omnigibson": sum(v.runnable_omnigibson for v in verdicts),
                                "strict": sum(v.runnable for v in verdicts)},
        "reasons": dict(reasons.most_common()),
        "sole_reasons": dict(sole.most_common()),   # activities that this one reason alone keeps out
        "target_relational": {"activities": len(target), "runnable": sum(v.runnable for v in target)},
        "runnable_activities": [v.activity for v in verdicts if v.runnable],
        "kept_out": {v.activity: list(v.reasons) for v in verdicts if not v.runnable},
        # impossible by bddl's own definitions: every reason with the definition that decides it
        # (one reason bddl decides is enough: every reason stands in the way; the reasons listed are those)
        "ruled_out": {v.activity: [[r, bddl_definition(r)] for r in v.reasons if bddl_definition(r)]
                      for v in verdicts if not v.runnable and v.loaded and any(bddl_definition(r) for r in v.reasons)},
        # kept out by a limit of the symbolic world (at least one reason bddl does not decide)
        "world_limits": {v.activity: [r for r in v.reasons if not bddl_definition(r)] for v in verdicts
                         if not v.runnable and not (v.loaded and any(bddl_definition(r) for r in v.reasons))},
        **{name: _subset(by_name, acts) for name, acts in (subsets or {}).items()},
    }


def _subset(by_name: Mapping[str, Verdict], activities: Sequence[str]) -> dict:
    sub = [by_name[a] for a in activities if a in by_name]
    return {"activities": len(sub), "runnable": sum(v.runnable for v in sub),
            "not_runnable": {v.activity: list(v.reasons) for v in sub if not v.runnable}}


def _table(rep: dict) -> str:
    by = rep["runnable_by_profile"]
    lines = [
        f"bddl problem{rep['problem']}: {rep['activities']} activities, {rep['loaded']} load, "
        f"{rep['runnable']} runnable (profile strict; omnigibson: {by['omnigibson']})",
        f"relational target (goal uses only {', '.join(sorted(RELATIONAL_TARGET))}): "
        f"{rep['target_relational']['runnable']} / {rep['target_relational']['activities']} runnable",
        "",
        f"{'activities kept out':>20}  reason",
    ]
    sole = rep["sole_reasons"]
    lines[-1] += "  (alone)"
    lines += [f"{n:>20}  {r}  ({sole.get(r, 0)})" for r, n in rep["reasons"].items()]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="BEHAVIOR-1K coverage of the symbolic world")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--problem", type=int, default=0, help="bddl problem index (default 0)")
    ap.add_argument("--no-trace", action="store_true", help="skip tracing each compiled goal (faster)")
    args = ap.parse_args(argv)
    rep = report(args.problem, trace=not args.no_trace)
    if args.json:
        json.dump(rep, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(_table(rep))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
