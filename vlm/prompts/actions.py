"""What a goal needs: its ground atoms, the allowed actions (each predicate's primitives and the states they
need) and a numbered CoT workflow in a feasible order."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from .goal_words import display_names, term_slot
from .layout import ACTION_ORDER


# goal predicate -> (primitives when it must hold, primitives when it must not hold)
PREDICATE_ACTIONS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "inside": (("GRASP", "PLACE_INSIDE"), ("GRASP", "PLACE_ON_TOP")),
    "ontop": (("GRASP", "PLACE_ON_TOP"), ("GRASP", "PLACE_ON_TOP")),
    "nextto": (("GRASP", "PLACE_NEXT_TO"), ("GRASP", "PLACE_ON_TOP")),
    "under": ((), ()),  # the primitive library has no PLACE_UNDER
    "toggled_on": (("TOGGLE_ON",), ("TOGGLE_OFF",)),
    "open": (("OPEN",), ("CLOSE",)),
    "covered": (("GRASP", "SOAK_UNDER"), ("GRASP", "WIPE")),
    "saturated": (("GRASP", "SOAK_UNDER"), ()),
    "stained": ((), ("GRASP", "WIPE")),
    "dusty": ((), ("GRASP", "WIPE")),
    "sliced": (("GRASP", "CUT"), ()),
    "diced": (("GRASP", "CUT"), ()),
    "cooked": (("GRASP", "PLACE_NEAR_HEATING_ELEMENT"), ()),
    "hot": (("GRASP", "PLACE_NEAR_HEATING_ELEMENT"), ()),
    "filled": (("GRASP", "POUR"), ()),
    "contains": (("GRASP", "POUR"), ()),
    "folded": (("FOLD",), ("UNFOLD",)),
    "unfolded": (("UNFOLD",), ("FOLD",)),
    "draped": (("GRASP", "HANG"), ()),
    "attached": (("GRASP", "HANG"), ()),
}


@dataclass(frozen=True)
class GroundAtom:
    pred: str
    args: tuple[int, ...]  # object slots
    positive: bool


def ground_goal(task, expr: Any = None, env: Mapping[str, int] | None = None, positive: bool = True) -> list[GroundAtom]:
    """One way to satisfy the goal as ground atoms: forall/forpairs expand over their domains, exists picks
    the first candidate, forn the first n, or its first branch (used for allowed actions and the workflow)."""
    env = dict(env or {})
    if expr is None:
        out: list[GroundAtom] = []
        for e in task.goal_raw:
            out.extend(ground_goal(task, e, env))
        return out
    head = expr[0]
    if head == "and" or (head == "or" and not positive):
        return [a for e in expr[1:] for a in ground_goal(task, e, env, positive)]
    if head == "or" or (head == "and" and not positive):
        branches = [ground_goal(task, e, env, positive) for e in expr[1:]]
        for atoms in branches:  # the first branch the primitive library can bring about
            if atoms and all(_actionable(a) for a in atoms):
                return atoms
        return branches[0]
    if head == "not":
        return ground_goal(task, expr[1], env, not positive)
    if head == "imply":
        return ground_goal(task, expr[2], env, positive)
    if head in ("forall", "exists", "forn"):
        var_decl = expr[2] if head == "forn" else expr[1]
        body = expr[3] if head == "forn" else expr[2]
        slots = [int(i) for i in _domain_slots(task, var_decl[2])]
        if head == "exists":
            slots = slots[:1]
        elif head == "forn":
            slots = slots[: int(expr[1][0])]
        return [a for s in slots for a in ground_goal(task, body, {**env, var_decl[0]: s}, positive)]
    if head in ("forpairs", "fornpairs"):
        off = 2 if head == "fornpairs" else 1
        d1 = [int(i) for i in _domain_slots(task, expr[off][2])]
        d2 = [int(i) for i in _domain_slots(task, expr[off + 1][2])]
        pairs = list(zip(d1, d2))
        if head == "fornpairs":
            pairs = pairs[: int(expr[1][0])]
        return [a for s1, s2 in pairs
                for a in ground_goal(task, expr[off + 2], {**env, expr[off][0]: s1, expr[off + 1][0]: s2}, positive)]
    args = []
    for term in expr[1:]:
        slot = env.get(term)
        if slot is None:
            slot = term_slot(task, term)
        if slot is None:
            return []
        args.append(slot)
    return [GroundAtom(expr[0], tuple(args), positive)]


def _actionable(atom: GroundAtom) -> bool:
    return bool(PREDICATE_ACTIONS.get(atom.pred, ((), ()))[0 if atom.positive else 1])


def _domain_slots(task, synset: str):

    dom = np.asarray(task.domain(synset)) & np.asarray(task.default_present, dtype=bool)
    return np.flatnonzero(dom)


def _is_openable(task, slot: int) -> bool:
    ab = task.abilities.get("openable")
    return bool(ab is not None and ab[slot])


def _initially_inside(task) -> dict[int, int]:
    """Object slot -> container slot for the init's inside literals."""
    return {lit.args[0]: lit.args[1] for lit in task.init if lit.pred == "inside" and lit.positive}


def needed_actions(task, atoms: Sequence[GroundAtom] | None = None) -> tuple[str, ...]:
    """The allowed actions: NAVIGATE_TO, each goal predicate's primitives, and the states they need
    (OPEN/CLOSE for openable destinations and for openable containers a moved object starts in)."""
    atoms = ground_goal(task) if atoms is None else atoms
    acts = {"NAVIGATE_TO"}
    start_in = _initially_inside(task)
    for atom in atoms:
        acts.update(PREDICATE_ACTIONS.get(atom.pred, ((), ()))[0 if atom.positive else 1])
        if atom.pred == "inside" and atom.positive and len(atom.args) == 2 and _is_openable(task, atom.args[1]):
            acts.update(("OPEN", "CLOSE"))
        if len(atom.args) == 2 and atom.pred in ("inside", "ontop", "nextto"):
            src = start_in.get(atom.args[0])
            if src is not None and _is_openable(task, src):
                acts.update(("GRASP", "OPEN", "CLOSE"))
    return tuple(a for a in ACTION_ORDER if a in acts)


_PLACE = {"inside": "PLACE_INSIDE", "ontop": "PLACE_ON_TOP", "nextto": "PLACE_NEXT_TO"}


def workflow_steps(task, atoms: Sequence[GroundAtom] | None = None) -> list[str]:
    """A numbered CoT decomposition (like Figure 16's), one step per goal atom, in a feasible order:
    open closed containers first, fill inner containers before moving them, close at the end."""
    atoms = ground_goal(task) if atoms is None else atoms
    names = display_names(task)
    nm = lambda s: names.get(s, task.generic_names[s])  # noqa: E731
    steps: list[str] = []
    opened: list[int] = []
    start_in = _initially_inside(task)
    placements = [a for a in atoms if a.positive and a.pred in _PLACE and len(a.args) == 2]
    moved = {a.args[0] for a in placements}
    # fill a container before it is moved itself (camera into container, then container into car)
    inner_first = [a for a in placements if a.args[1] in moved]
    rest = [a for a in placements if a.args[1] not in moved]
    for a in inner_first + rest:
        obj, dest = a.args
        for c in (start_in.get(obj), dest if a.pred == "inside" else None):
            if c is not None and _is_openable(task, c) and c not in opened and c in names:
                steps.append(f"NAVIGATE_TO({nm(c)}) → OPEN({nm(c)})")
                opened.append(c)
        steps.append(f"NAVIGATE_TO({nm(obj)}) → GRASP({nm(obj)}) → NAVIGATE_TO({nm(dest)}) → {_PLACE[a.pred]}({nm(dest)})")
    for a in atoms:
        if a.pred in _PLACE or len(a.args) != 1 or a.args[0] not in names:
            continue
        prims = PREDICATE_ACTIONS.get(a.pred, ((), ()))[0 if a.positive else 1]
        if a.pred == "open" and not a.positive and a.args[0] in opened:
            continue  # closed below
        if prims:
            steps.append(f"NAVIGATE_TO({nm(a.args[0])}) → " + " → ".join(f"{p}({nm(a.args[0])})" for p in prims
                                                                          if p != "GRASP"))
    for c in opened:
        steps.append(f"NAVIGATE_TO({nm(c)}) → CLOSE({nm(c)})")
    return list(dict.fromkeys(steps))  # objects listed under one name (two cabinets) give one step
