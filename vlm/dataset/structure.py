"""Structural augmentation (dual: tree *and* prompt change together): Retry, Fallback, Timeout, Condition,
SubTree, singly or two combined, each with its instruction phrase and CONSTRAINT line."""
from __future__ import annotations

import random
import re
from dataclasses import dataclass, replace
from typing import Sequence

from .tree import Node, Tree, action, linear_tree
from .vocabulary import PLACEMENTS


STRUCTURES = ("retry", "fallback", "timeout", "condition", "subtree")

#: the mixed templates (thesis Table 3: about a third of the augmented episodes combine constructs)
MIXED = (("condition", "retry"), ("timeout", "retry"), ("retry", "fallback"), ("timeout", "condition"),
         ("subtree", "retry"))

#: state-changing primitive -> the condition that says it is already done (Condition augmentation)
_DONE_CHECK = {"OPEN": "IS_OPEN", "CLOSE": "IS_CLOSED", "TOGGLE_ON": "IS_TOGGLED_ON"}

_RELATION_CHECK = {"PLACE_INSIDE": "IS_INSIDE", "PLACE_ON_TOP": "IS_ON_TOP", "PLACE_NEXT_TO": "IS_NEXT_TO"}


@dataclass(frozen=True)
class Augmented:
    """A tree with the prompt changes that go with it (the thesis' dual augmentation)."""

    tree: Tree
    phrases: tuple[str, ...] = ()
    constraints: tuple[str, ...] = ()
    extra_actions: tuple[str, ...] = ()
    conditions: tuple[str, ...] = ()
    structure: tuple[str, ...] = ()


def held_before(actions: Sequence[tuple[str, str | None]]) -> list[str | None]:
    """For each step, the object the plan holds when it runs (the latest GRASP, until a placement/RELEASE)."""
    held, out = None, []
    for p, o in actions:
        out.append(held)
        if p == "GRASP":
            held = o
        elif p in PLACEMENTS or p == "RELEASE":
            held = None
    return out


def _map_steps(aug: Augmented, fn) -> Augmented:
    """Rewrite the main Sequence's children with ``fn(index, node, children) -> [nodes]``."""
    kids = aug.tree.main.children
    out: list[Node] = []
    for i, n in enumerate(kids):
        out += fn(i, n, kids)
    return replace(aug, tree=replace(aug.tree, main=replace(aug.tree.main, children=tuple(out))))


def _first_action(n: Node) -> Node | None:
    """The plan step a top-level node stands for: the first Action in it (wrappers keep one step each)."""
    if n.tag == "Action":
        return n
    return next((a for a in map(_first_action, n.children) if a is not None), None)


def _steps(aug: Augmented) -> list[tuple[str, str | None]]:
    """(primitive, obj) of each top-level step of the main Sequence."""
    return [(a.attr("ID"), a.attr("obj")) for a in map(_first_action, aug.tree.main.children)]


def applicable(actions: Sequence[tuple[str, str | None]]) -> tuple[str, ...]:
    """The structural templates a linear plan admits (as the thesis selects templates by the actions)."""
    prims = {p for p, _ in actions}
    out = []
    if "GRASP" in prims:
        out.append("retry")
    if prims & (PLACEMENTS | set(_DONE_CHECK)):
        out += ["fallback", "condition"]
    out.append("timeout")
    if sum(p in PLACEMENTS for p, _ in actions) >= 1:
        out.append("subtree")
    return tuple(out)


def add_retry(aug: Augmented, attempts: int = 3) -> Augmented:
    """RetryUntilSuccessful(num_attempts) around every GRASP."""
    def fn(_i, n, _k):
        if n.tag == "Action" and n.attr("ID") == "GRASP":
            return [Node("RetryUntilSuccessful", (("num_attempts", str(attempts)),), (n,))]
        return [n]
    return replace(_map_steps(aug, fn), phrases=aug.phrases + (f"Retry grasping up to {attempts} times if it fails.",),
                   constraints=aug.constraints + (f"Wrap every GRASP in a RetryUntilSuccessful node with "
                                                  f"num_attempts=\"{attempts}\".",),
                   structure=aug.structure + ("retry",))


def add_fallback(aug: Augmented) -> Augmented:
    """The first placement (else the first state change) in a Fallback whose Plan B re-approaches (and for a
    placement re-grasps the held object) and tries again."""
    steps = _steps(aug)
    held = held_before(steps)
    target = next((i for i, (p, _) in enumerate(steps) if p in PLACEMENTS), None)
    if target is None:
        target = next(i for i, (p, _) in enumerate(steps) if p in _DONE_CHECK)
    prim, obj = steps[target]
    plan_b = [action("NAVIGATE_TO", obj), action(prim, obj)]
    if prim in PLACEMENTS and held[target] is not None:
        plan_b = [action("NAVIGATE_TO", held[target]), action("GRASP", held[target])] + plan_b
    verb = "placing" if prim in PLACEMENTS else "the " + prim.lower().replace("_", " ") + " action"

    def fn(i, n, _k):
        return [Node("Fallback", children=(n, Node("Sequence", children=tuple(plan_b))))] if i == target else [n]
    out = _map_steps(aug, fn)
    return replace(out, phrases=aug.phrases + (f"If {verb} fails, use an alternative strategy as Plan B: "
                                               "approach again and retry.",),
                   constraints=aug.constraints + (f"Use a Fallback node around {prim}({obj}) with a Plan B "
                                                  "Sequence as its second child.",),
                   extra_actions=aug.extra_actions + tuple(c.attr("ID") for c in plan_b),
                   structure=aug.structure + ("fallback",))


def add_timeout(aug: Augmented, seconds: int = 120) -> Augmented:
    """The whole plan under a Timeout (BT.CPP ``msec``)."""
    main = Node("Timeout", (("msec", str(seconds * 1000)),), (aug.tree.main,))
    return replace(aug, tree=replace(aug.tree, main=main),
                   phrases=aug.phrases + (f"Abort if the task takes longer than {seconds} seconds.",),
                   constraints=aug.constraints + (f"Wrap the plan in a Timeout node with msec=\"{seconds * 1000}\".",),
                   structure=aug.structure + ("timeout",))


def add_condition(aug: Augmented) -> Augmented:
    """Condition checks before acting: ``Fallback(IS_OPEN(x), OPEN(x))`` for state changes (skip what is
    already done) and ``Fallback(IS_<REL>(held, dest), PLACE_<REL>(dest))`` for placements."""
    steps = _steps(aug)
    held = held_before(steps)
    used: list[str] = []

    def fn(i, n, _k):
        prim, obj = steps[i]
        h = held[i]
        if n.tag != "Action":
            return [n]
        if prim in _DONE_CHECK:
            cond = Node("Condition", (("ID", _DONE_CHECK[prim]), ("obj", obj)))
        elif prim in _RELATION_CHECK and h is not None:
            cond = Node("Condition", (("ID", _RELATION_CHECK[prim]), ("obj", h), ("dest", obj)))
        else:
            return [n]
        used.append(cond.attr("ID"))
        return [Node("Fallback", children=(cond, n))]
    out = _map_steps(aug, fn)
    conds = tuple(dict.fromkeys(used))
    return replace(out, phrases=aug.phrases + ("Before each action, check whether its effect already holds and "
                                               "skip it if so.",),
                   constraints=aug.constraints + (f"Use Condition nodes ({', '.join(conds)}) in a Fallback before "
                                                  "the action they guard.",),
                   conditions=aug.conditions + conds, structure=aug.structure + ("condition",))


def add_subtree(aug: Augmented) -> Augmented:
    """Each pick-and-place (from the NAVIGATE_TO before its GRASP to the placement) as its own BehaviorTree
    called through ``<SubTree ID=.../>``."""
    kids = list(aug.tree.main.children)
    steps = _steps(aug)
    groups: list[tuple[int, int, str]] = []
    i = 0
    while i < len(kids):
        end = next((j for j in range(i + 1, len(kids)) if steps[j][0] in PLACEMENTS), None)
        if steps[i][0] == "GRASP" and end is not None:
            start = i - 1 if i > 0 and steps[i - 1][0] == "NAVIGATE_TO" and (not groups or groups[-1][1] < i - 1) else i
            groups.append((start, end, steps[i][1]))
            i = end + 1
        else:
            i += 1
    subtrees, main, last, names = [], [], 0, {}
    for start, end, obj in groups:
        main += kids[last:start]
        base = "Move_" + re.sub(r"\W+", "_", obj)
        names[base] = names.get(base, 0) + 1
        name = base if names[base] == 1 else f"{base}_{names[base]}"
        subtrees.append((name, Node("Sequence", children=tuple(kids[start:end + 1]))))
        main.append(Node("SubTree", (("ID", name),)))
        last = end + 1
    main += kids[last:]
    tree = Tree(replace(aug.tree.main, children=tuple(main)), aug.tree.subtrees + tuple(subtrees))
    return replace(aug, tree=tree, phrases=aug.phrases + ("Organize each pick-and-place as a reusable sub-plan.",),
                   constraints=aug.constraints + ("Define each pick-and-place as its own BehaviorTree and call it "
                                                  "with a SubTree node.",),
                   structure=aug.structure + ("subtree",))


_ADD = {"retry": add_retry, "fallback": add_fallback, "timeout": add_timeout, "condition": add_condition,
        "subtree": add_subtree}

#: order in which combined templates are applied (inner constructs first)
_ORDER = ("condition", "retry", "fallback", "subtree", "timeout")


def augment(actions: Sequence[tuple[str, str | None]], structure: Sequence[str]) -> Augmented:
    """The linear plan ``actions`` with the templates ``structure`` applied (in a fixed inner-to-outer order)."""
    aug = Augmented(linear_tree(actions))
    for s in sorted(structure, key=_ORDER.index):
        aug = _ADD[s](aug)
    return aug


def choose_structure(actions, rng: random.Random) -> tuple[str, ...]:
    """One template for a base tree: a single construct (2/3) or a mix of two (1/3), among the applicable."""
    ok = applicable(actions)
    mixes = [m for m in MIXED if all(s in ok for s in m)]
    if mixes and rng.random() < 1 / 3:
        return rng.choice(mixes)
    return (rng.choice(ok),)
