"""The prompt's object names (``display_names``, which ``mjx_world.names`` resolves back) and a bddl goal in
English (``goal_text``, ``instruction``)."""
from __future__ import annotations

import re
from typing import Any, Mapping, Sequence


_PHRASE = {
    "inside": "inside", "ontop": "on top of", "nextto": "next to", "under": "under", "overlaid": "laid over",
    "covered": "covered with", "filled": "filled with", "saturated": "soaked with",
    "attached": "attached to", "draped": "draped over",
}

_UNARY = {"toggled_on": ("turned on", "turned off"), "open": ("open", "closed"), "folded": ("folded", "unfolded"),
          "unfolded": ("unfolded", "folded")}


def term_slot(task, term: str) -> int | None:
    name = term.lstrip("?")
    try:
        return task.object_names.index(name)
    except ValueError:
        return None


def display_names(task) -> dict[int, str]:
    """Slot -> the name the prompt uses: the generic name, `generic_<n>` where several share it.

    Fixed scenery that repeats (two floors) is listed once under its generic name. Every name is in the
    task's alias table, so `mjx_world.names` resolves it back to its slot.
    """
    structure = task.is_structure   # the scene's doors: not BDDL objects, not listed
    present = [i for i in range(task.n_objects)
               if task.object_names[i] and bool(task.default_present[i]) and not bool(task.is_agent[i])
               and not bool(structure[i])]
    counts: dict[str, int] = {}
    for i in present:
        counts[task.generic_names[i]] = counts.get(task.generic_names[i], 0) + 1
    out: dict[int, str] = {}
    for i in present:
        g = task.generic_names[i]
        num = re.search(r"_(\d+)$", task.object_names[i])
        if counts[g] > 1 and not bool(task.is_fixed[i]) and num:
            out[i] = f"{g}_{num.group(1)}"
        else:
            out[i] = g
    return out


def available_objects(task) -> tuple[str, ...]:
    """The scene's objects, sorted, each listed once (the thesis' "Available Objects")."""
    return tuple(sorted(set(display_names(task).values())))


def _generic_of_synset(synset: str) -> str:
    return synset.split(".")[0].replace("__", "_")


def _name(task, term: str, env: Mapping[str, str], names: Mapping[int, str]) -> str:
    if term in env:
        return env[term]
    slot = term_slot(task, term)
    if slot is not None and slot in names:
        return f"the {names[slot]}"
    return term.lstrip("?").split(".")[0].replace("__", "_")


def _atom_text(task, atom: Sequence, env, names, positive: bool) -> str:
    pred, args = atom[0], atom[1:]
    a = _name(task, args[0], env, names) if args else ""
    if pred == "real" and len(args) == 1:
        return f"{a} {'exists' if positive else 'no longer exists'}"
    if pred == "contains" and len(args) == 2:
        return f"{a} {'contains' if positive else 'does not contain'} {_name(task, args[1], env, names)}"
    if len(args) == 1:
        if pred in _UNARY:
            return f"{a} is {_UNARY[pred][0 if positive else 1]}"
        return f"{a} is {'' if positive else 'not '}{pred.replace('_', ' ')}"
    b = _name(task, args[1], env, names)
    return f"{a} is {'' if positive else 'not '}{_PHRASE.get(pred, pred.replace('_', ' '))} {b}"


def goal_text(task, expr: Any = None, env: Mapping[str, str] | None = None, positive: bool = True) -> str:
    """English for a bddl goal expression (nested tuples, as in `TaskSpec.goal_raw`)."""
    names = display_names(task)
    env = dict(env or {})
    if expr is None:
        parts = [goal_text(task, e, env) for e in task.goal_raw]
        return _join(parts, "and")
    head = expr[0]
    if head == "and":
        return _join([goal_text(task, e, env, positive) for e in expr[1:]], "and" if positive else "or")
    if head == "or":
        return _join([goal_text(task, e, env, positive) for e in expr[1:]], "or" if positive else "and")
    if head == "not":
        return goal_text(task, expr[1], env, not positive)
    if head == "imply":
        return f"if {goal_text(task, expr[1], env)}, then {goal_text(task, expr[2], env, positive)}"
    if head in ("forall", "exists"):
        var, syn = expr[1][0], expr[1][2]
        generic = _generic_of_synset(syn)
        word = "every" if (head == "forall") == positive else ("an" if generic[:1] in "aeiou" else "a")
        env[var] = f"{word} {generic}"
        return goal_text(task, expr[2], env, positive)
    if head == "forn":
        n, var, syn = expr[1][0], expr[2][0], expr[2][2]
        env[var] = f"{n} {_generic_of_synset(syn)}(s)"
        return goal_text(task, expr[3], env, positive)
    if head in ("forpairs", "fornpairs"):
        off = 2 if head == "fornpairs" else 1
        count = f"{expr[1][0]} " if head == "fornpairs" else "each "
        v1, s1, v2, s2 = expr[off][0], expr[off][2], expr[off + 1][0], expr[off + 1][2]
        env[v1] = f"{count}{_generic_of_synset(s1)}"
        env[v2] = f"its own {_generic_of_synset(s2)}"
        return goal_text(task, expr[off + 2], env, positive)
    return _atom_text(task, expr, env, names, positive)


def _join(parts: list[str], word: str) -> str:
    parts = [p for p in parts if p]
    if len(parts) <= 1:
        return "".join(parts)
    return ", ".join(parts[:-1]) + f" {word} " + parts[-1]


def instruction(task) -> str:
    """The generated instruction: the goal in words."""
    text = goal_text(task)
    return f"Make sure that {text}." if text else "Explore the scene."
