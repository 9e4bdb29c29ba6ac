"""bddl's init and goal over slots: the rooms, init literals (wildcards over all their slots), the compiled
goal expression with its conjuncts and readable terms."""
from __future__ import annotations

from mjx_world import bddl_io, knowledge
from mjx_world.bddl_io import Expr

from .spec import STORED, Literal


def rooms_of_init(raw_init) -> tuple[list[str], dict[str, list[str]]]:
    """Room types named by ``inroom`` (first-appearance order) and instance -> its rooms."""
    rooms: list[str] = []
    inroom_of: dict[str, list[str]] = {}
    for lit in raw_init:
        if lit[0] == "inroom":
            if lit[2] not in rooms:
                rooms.append(lit[2])
            inroom_of.setdefault(lit[1], []).append(lit[2])
    return rooms, inroom_of


def init_literals(raw_init, name_to_slot, wildcards, rooms, reasons):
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


def goal_of(raw_goal, name_to_slot, task_syns, reasons):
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


def removed_systems(goal, syns) -> tuple[str, ...]:
    """The systems ``goal`` says must stop covering something: the second argument of a ``covered`` atom of
    negative polarity (a constant's synset, or a variable's quantified type), in first-appearance order
    (:func:`bddl_io.atoms_in_scope`: ``forn`` counts both polarities, as coverage does)."""
    out: dict[str, None] = {}
    for atom, pol, types in bddl_io.atoms_in_scope(goal):
        if atom.pred == "covered" and not pol and len(atom.args) == 2:
            a = atom.args[1]
            syn = syns[a.slot] if isinstance(a, bddl_io.Const) else types.get(a.name)
            if syn:
                out.setdefault(syn)
    return tuple(out)


def _product(lists):
    if not lists:
        yield ()
        return
    for head in lists[0]:
        for tail in _product(lists[1:]):
            yield (head,) + tail


def freeze(x):
    return tuple(freeze(e) for e in x) if isinstance(x, list) else x


def thaw(x):
    """Nested tuples back to the nested lists bddl works with."""
    return [thaw(e) for e in x] if isinstance(x, tuple) else x
