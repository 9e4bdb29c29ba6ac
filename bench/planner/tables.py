"""Per-task tables the planner reads at every expansion, computed once per task (``lru_cache`` on the task):
the world's thermal, transition and particle tables, what the goal asks of single objects, and the goal
test on the host."""
from __future__ import annotations

import functools

import numpy as np

from mjx_world.bddl_io import And, Atom, Const, Imply, Not, Or, Pairs, Quant
from mjx_world.goal import compile_goal_host
from mjx_world.particles import tables_from_task as particle_tables
from mjx_world.thermal import tables_from_task as thermal_tables
from mjx_world.transitions import tables_from_task as transition_tables
@functools.lru_cache(maxsize=4096)
def domain_mask(task, synset: str) -> np.ndarray:
    """bool[O]: the slots a quantifier over ``synset`` ranges over (:meth:`TaskSpec.domain`, which rebuilds
    the task's masks on every call), read-only."""
    mask = np.asarray(task.domain(synset), bool).copy()
    mask.flags.writeable = False
    return mask


@functools.lru_cache(maxsize=256)
def goal_places(task) -> dict[int, frozenset[tuple[str, int]]]:
    """object -> the (relation, support) pairs a single-alternative goal requirement (:func:`goal_requirements`)
    allows it: ``forall ?tupperware: inside ?tupperware ?fridge`` gives each tupperware {(inside, fridge)}."""
    out: dict[int, set] = {}
    for xs, alts in goal_requirements(task):
        if len(alts) == 1 and alts[0][0] in ("inside", "ontop"):
            for x in xs:
                out.setdefault(x, set()).update((alts[0][0], y) for y in alts[0][1])
    return {x: frozenset(v) for x, v in out.items()}


@functools.lru_cache(maxsize=256)
def goal_destinations(task) -> dict[int, frozenset[int]]:
    """object -> the supports it must end up in or on (any of them), from :func:`goal_places`."""
    return {x: frozenset(y for _r, y in v) for x, v in goal_places(task).items()}


@functools.lru_cache(maxsize=256)
def thermal(task):
    """The task's heat sources and sinks (:func:`mjx_world.thermal.tables_from_task`)."""
    return thermal_tables(task)


def transitions(task):
    """The task's transition rules (:func:`mjx_world.transitions.tables_from_task`, cached per task there)."""
    return transition_tables(task)


@functools.lru_cache(maxsize=256)
def particles(task):
    """The task's particle tables (:func:`mjx_world.particles.tables_from_task`)."""
    return particle_tables(task)


@functools.lru_cache(maxsize=256)
def goal_requirements(task) -> tuple[tuple[tuple[int, ...], tuple[tuple[str, tuple[int, ...]], ...]], ...]:
    """What every way of satisfying the goal needs of single objects: (first-argument slots, alternatives
    ((predicate, second-argument slots), ...)); each of those slots must satisfy one alternative with some slot
    of its second argument (none for a unary predicate).

    Collected through ``and`` / ``forall`` / ``forpairs`` / ``exists`` only, from atoms whose first argument is
    a constant or a universally quantified variable; the second argument may be any slot of its domain
    (``exists ?p - platter: ontop ?muffin ?p``); an ``or`` of atoms about the same first argument gives one
    requirement with several alternatives (``ontop ?platter ?tray or ontop ?platter ?table``). Atoms under
    ``not`` / ``imply`` / ``forn`` or other disjunctions, or about an existentially chosen object, are left
    out: no single object is bound to them."""
    out = []

    def slots(term, types):
        if isinstance(term, Const):
            return (term.slot,)
        return tuple(int(i) for i in np.flatnonzero(task.domain(types[term.name]))) if term.name in types else ()

    def bound(atom, universal):
        return bool(atom.args) and (isinstance(atom.args[0], Const) or atom.args[0].name in universal)

    def alt(atom, types):
        return atom.pred, (slots(atom.args[1], types) if len(atom.args) > 1 else ())

    def walk(expr, types, universal):
        if isinstance(expr, Atom) and bound(expr, universal):
            out.append((slots(expr.args[0], types), (alt(expr, types),)))
        elif isinstance(expr, Or) and expr.children and all(
                isinstance(c, Atom) and bound(c, universal) and c.args[0] == expr.children[0].args[0]
                for c in expr.children):
            out.append((slots(expr.children[0].args[0], types), tuple(alt(c, types) for c in expr.children)))
        elif isinstance(expr, And):
            for c in expr.children:
                walk(c, types, universal)
        elif isinstance(expr, Quant) and expr.kind in ("forall", "exists"):
            walk(expr.body, {**types, expr.var: expr.type},
                 universal | {expr.var} if expr.kind == "forall" else universal - {expr.var})
        elif isinstance(expr, Pairs) and expr.kind == "forpairs":
            # bddl covers min(|S1|, |S2|) rows and columns: every object of the smaller type has a partner
            n1, n2 = int(task.domain(expr.type1).sum()), int(task.domain(expr.type2).sum())
            every = {v for v, ok in ((expr.var1, n1 <= n2), (expr.var2, n2 <= n1)) if ok}
            walk(expr.body, {**types, expr.var1: expr.type1, expr.var2: expr.type2},
                 (universal - {expr.var1, expr.var2}) | every)

    walk(task.goal, {}, frozenset())
    return tuple(out)


def quantifiers(expr):
    """Every ``Quant`` / ``Pairs`` of a goal expression, outermost first."""
    if isinstance(expr, (Quant, Pairs)):
        yield expr
        yield from quantifiers(expr.body)
    elif isinstance(expr, Not):
        yield from quantifiers(expr.child)
    elif isinstance(expr, (And, Or)):
        for c in expr.children:
            yield from quantifiers(c)
    elif isinstance(expr, Imply):
        yield from quantifiers(expr.antecedent)
        yield from quantifiers(expr.consequent)


def var_types(expr) -> dict[str, str]:
    """Every quantified variable of ``expr`` -> its type (bddl names them after their type, so one each)."""
    types = {}
    for q in quantifiers(expr):
        if isinstance(q, Quant):
            types[q.var] = q.type
        else:
            types[q.var1], types[q.var2] = q.type1, q.type2
    return types


@functools.lru_cache(maxsize=256)
def goal_uncovers(task) -> dict[int, frozenset[int]]:
    """object -> the systems a negated ``covered`` goal atom wants off it (a constant, or every slot of a
    quantified variable's domain): the mud off the baseball glove, the stain off each cymbal."""
    from mjx_world.bddl_io import atoms_with_polarity
    types = var_types(task.goal)
    out: dict[int, set[int]] = {}
    for atom, pol in atoms_with_polarity(task.goal):
        if pol or atom.pred != "covered" or len(atom.args) != 2 or not isinstance(atom.args[1], Const):
            continue
        a = atom.args[0]
        xs = (a.slot,) if isinstance(a, Const) else tuple(
            int(i) for i in np.flatnonzero(task.domain(types[a.name]))) if a.name in types else ()
        for x in xs:
            out.setdefault(int(x), set()).add(int(atom.args[1].slot))
    return {x: frozenset(v) for x, v in out.items()}


#: unary states the ambient clock runs out (:mod:`mjx_world.ambient`: hot and frozen last a while away from a
#: source)
CLOCKED = ("hot", "frozen")


@functools.lru_cache(maxsize=256)
def clock_matters(task) -> bool:
    """Whether the ambient clock can matter to the plan: the goal reads a clocked state (hot / frozen) or a
    transition rule needs one of its inputs in one. Elsewhere a frozen steak thawing on the counter changes
    nothing the goal or a recipe reads, and states that differ only by how long it stays frozen are one state
    to the search (else every step makes a new state and a plateau never ends: preserving_meat)."""
    from mjx_world.bddl_io import atoms_with_polarity
    from mjx_world.predicates import UNARY_SLOT
    if {a.pred for a, _pol in atoms_with_polarity(task.goal)} & set(CLOCKED):
        return True
    ts = transitions(task)
    return bool(np.asarray(ts.inp_req)[..., [UNARY_SLOT[p] for p in CLOCKED]].any())


@functools.lru_cache(maxsize=256)
def lapse_helps(task) -> bool:
    """Whether letting time pass can help: the goal wants a clocked state (hot / frozen) false somewhere, or a
    transition rule needs an input not hot / not frozen. The ambient clock only ever clears those states
    (:mod:`mjx_world.ambient`), so elsewhere a step that changes nothing but the clock (GRASP of what is
    already in hand) is never progress, though with the clock in the state key it is a new state each time
    (freeze_pies re-grasped a pie while the frozen ones' counters ran down)."""
    from mjx_world.bddl_io import atoms_with_polarity
    from mjx_world.predicates import UNARY_SLOT
    if any(a.pred in CLOCKED and not pol for a, pol in atoms_with_polarity(task.goal)):
        return True
    ts = transitions(task)
    slots = [UNARY_SLOT[p] for p in CLOCKED]
    return bool((np.asarray(ts.inp_req)[..., slots] & ~np.asarray(ts.inp_val)[..., slots]).any())


@functools.lru_cache(maxsize=256)
def host_goal(task):
    """The goal on the host (:func:`mjx_world.goal.compile_goal_host`, the function a sweep scores episodes
    with: :func:`mjx_world.goal.compile_goal`'s semantics without an XLA compile per task)."""
    return compile_goal_host(task)


def goal_reached(task, state) -> bool:
    """The goal test (:func:`host_goal`). The search calls it only where the heuristic is 0 (the relaxed
    goal holds)."""
    return bool(host_goal(task)(state)[0])
