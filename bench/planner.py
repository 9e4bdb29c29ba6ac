"""A classical symbolic planner over the btbatch world: the "full state knowledge" ceiling row.

``plan(task, state=None, *, profile, variant, max_depth, max_expansions)`` runs greedy best-first search on
the symbolic world state. Successors apply primitives with the world's own step
(:func:`mjx_world.primitives.step_with`, the function the episode runner ticks, under the same profile and
no noise), so a plan found is valid in the simulator by construction; the goal test is the compiled BDDL
goal (:func:`mjx_world.goal.compile_goal`). The plan is emitted as BehaviorTree.CPP v4 XML that names
objects the way the thesis' models did (BDDL generic names such as ``radio_receiver`` when the world's name
resolution maps them back to the same object, else instance ids).

Speed: one expansion evaluates every candidate step of a state in two batched calls of one jitted, vmapped
step whose task and profile tables are arguments (as in :func:`mjx_world.evaluate.evaluate`), at the
task's capacity and padded to a candidate bucket, so tasks of the same capacity and bucket share one compile.

Search (why it scales to the thesis' 6-object container tasks):

* **Relevance pruning.** Only objects the goal mentions (constants and quantifier domains) and the
  containers/supports they start in are acted on; only the placement primitives that can change a goal
  predicate (``mjx_world.coverage.PRIMITIVE_EFFECTS``) are tried, plus RELEASE to free the hand.
* **Macro steps.** Each step is "NAVIGATE_TO(x) (unless already near x), then PRIMITIVE(x)", as the thesis'
  trees are written; under ``strict`` this also satisfies reachability.
* **Only successful steps are edges** (a plan is a Sequence: any failure fails the tree); states are
  deduplicated on their symbolic facts (relations, hand, last navigation target).
* **Heuristic**: a relaxed action count over the goal expression (:func:`goal_distance`), ties broken by
  depth, so plateaus (grasp-then-place) are searched breadth-first. Under ``strict`` a closed destination
  costs one OPEN more (placing inside needs it open there), so the search opens containers before filling.
  A thermal atom (hot / cooked / frozen) costs the placement that exposes the object to a suitable heat
  source or sink plus the source's activation (toggle on, close), not one action; a relation that holds but
  must be redone counts as undone (its object still has to make a thermal detour, or, where a grasp leaves
  contents behind, its container still has to move: :func:`_pending`), so the search freezes the food and
  takes the box to the fridge before it fills the box; ``forpairs`` costs a minimum-cost assignment (distinct
  partners), not each row's cheapest partner.

Output node types: Sequence, Fallback, RetryUntilSuccessful and Action only (the thesis executor's set).

CLI: ``python -m bench.planner ACTIVITY`` prints a plan; ``python -m bench.planner --tasks all --budget N
[--limit K] [--seconds S] [--out ROWS.jsonl] --json`` reports how many runnable activities are solved within N
expanded states (and S seconds) each; ``--out`` keeps a row per activity as it finishes and resumes from it.
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import heapq
import itertools
import json
import re
import sys
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from mjx_world import predicates
from mjx_world.profiles import as_profile
from mjx_world.particles import tables_from_task
from mjx_world.thermal import tables_from_task as thermal_tables
from mjx_world.bddl_io import And, Atom, Const, Expr, Imply, Not, Or, Pairs, Quant, atoms_with_polarity

VARIANTS = ("plain", "retry", "fallback")

#: goal predicate -> further primitives that can change it (target = the atom's object)
_STATE_PRIMS = {"open": ("OPEN", "CLOSE"), "closed": ("OPEN", "CLOSE"), "toggled_on": ("TOGGLE_ON", "TOGGLE_OFF"),
                "sliced": ("CUT",), "diced": ("CUT",), "covered": ("WIPE", "POUR"),
                "saturated": ("SOAK_UNDER", "SOAK_INSIDE"), "filled": ("POUR", "FLIP"), "contains": ("POUR", "FLIP"),
                "hot": ("PLACE_NEAR_HEATING_ELEMENT",), "cooked": ("PLACE_NEAR_HEATING_ELEMENT",),
                "frozen": (), "folded": ("FOLD", "UNFOLD"), "unfolded": ("FOLD", "UNFOLD")}
_NEEDS_HAND_TOOL = frozenset({"CUT", "WIPE", "SOAK_UNDER", "SOAK_INSIDE"})
_PARTICLE_PREDS = frozenset({"covered", "saturated", "filled", "contains"})
_THERMAL_PREDS = frozenset({"hot", "cooked", "frozen"})
#: binary relations a placement primitive can establish (heuristic cost: grasp + place)
_PLACEMENT = frozenset({"inside", "ontop", "nextto", "under", "touching", "overlaid", "draped", "attached"})


@dataclass(frozen=True)
class PlanResult:
    """A plan: ``xml`` (BT.CPP v4, ``None`` if unsolved), ``actions`` ((primitive, object name), ...) in
    execution order, ``expanded_states`` (search effort), ``solved`` (goal reached within the limits)."""

    xml: str | None
    actions: tuple[tuple[str, str | None], ...]
    expanded_states: int
    solved: bool
    slots: tuple[tuple[str, int], ...] = ()   # (primitive, object slot, -1 for none) in execution order


# ------------------------------------------------------------------------------------------ heuristic
@dataclass(frozen=True)
class StateView:
    """The symbolic facts the heuristic reads (numpy arrays in ``WorldState`` layout)."""

    binary: np.ndarray   # bool[NB, O, O]
    unary: np.ndarray    # bool[NU, O]
    present: np.ndarray  # bool[O]
    held: int            # slot in hand, -1 if empty
    closed: np.ndarray | None = None  # bool[O] closed openables, where placing inside needs them open (strict)
    carry: bool = True   # a grasped container takes its contents along (the profile's GRASP effect)
    pending: frozenset[int] | None = None  # objects that still have to move (:func:`_pending`); None: not yet known


def _slot(term, env: dict) -> int:
    return term.slot if isinstance(term, Const) else env[term.name]


def _holds(atom: Atom, env: dict, view: StateView) -> bool:
    slots = [_slot(a, env) for a in atom.args]
    if atom.pred in predicates.BINARY_SLOT and len(slots) == 2:
        return bool(view.binary[predicates.BINARY_SLOT[atom.pred], slots[0], slots[1]])
    if atom.pred in predicates.UNARY_SLOT and len(slots) == 1:
        return bool(view.unary[predicates.UNARY_SLOT[atom.pred], slots[0]])
    return False


def _atom_cost(atom: Atom, env: dict, view: StateView, want: bool, task=None) -> float:
    holds = _holds(atom, env, view)
    if atom.pred in _PLACEMENT and len(atom.args) == 2:
        x = _slot(atom.args[0], env)
        if holds == want and not (want and view.pending and x in view.pending):
            return 0.0
        # a relation that holds but will have to be redone (_pending) is as good as undone
        in_hand = x == view.held
        shut = (want and atom.pred == "inside" and view.closed is not None
                and bool(view.closed[_slot(atom.args[1], env)]))
        return ((1.0 if in_hand else 2.0) + shut) if want else (0.0 if in_hand else 1.0)
    if holds == want:
        return 0.0
    if atom.pred in _THERMAL_PREDS and len(atom.args) == 1 and task is not None:
        return _thermal_cost(task, atom.pred, _slot(atom.args[0], env), view, want)
    return 1.0


def _domain(task, synset: str, view: StateView) -> list[int]:
    return [int(i) for i in np.flatnonzero(task.domain(synset) & view.present)]


def cost(expr: Expr, view: StateView, task, env: dict | None = None, want: bool = True) -> float:
    """Estimated primitive count to give ``expr`` the truth value ``want`` in ``view`` (negation pushed in)."""
    env = env or {}
    if isinstance(expr, Atom) and expr.pred == "real" and want and len(expr.args) == 1:
        return _real_cost(task, _slot(expr.args[0], env), view)
    if isinstance(expr, Atom):
        return _atom_cost(expr, env, view, want, task)
    if isinstance(expr, Not):
        return cost(expr.child, view, task, env, not want)
    if isinstance(expr, Imply):
        return cost(Or((Not(expr.antecedent), expr.consequent)), view, task, env, want)
    if isinstance(expr, (And, Or)):
        parts = [cost(c, view, task, env, want) for c in expr.children]
        every = isinstance(expr, And) == want  # and-true / or-false: every child must comply
        if not parts:
            return 0.0 if every else float("inf")
        return sum(parts) if every else min(parts)
    if isinstance(expr, Quant):
        return _quant_cost(expr, view, task, env, want)
    if isinstance(expr, Pairs):
        return _pairs_cost(expr, view, task, env, want)
    return 0.0


def _transitions(task):
    from mjx_world.transitions import tables_from_task   # cached per task there
    return tables_from_task(task)


def _real_cost(task, x: int, view: StateView) -> float:
    """Relaxed steps until a transition rule makes ``x`` real: for the cheapest rule that makes it, two steps
    (grasp, place / pour) per input still missing from its best vessel, plus one to start it (toggle on,
    heat, stir, cut)."""
    from mjx_world.transitions import KIND_CUT
    if view.unary[predicates.UNARY_SLOT["real"], x]:
        return 0.0
    ts = _transitions(task)
    inside = view.binary[predicates.BINARY_SLOT["inside"]]
    hold = view.binary[predicates.BINARY_SLOT["contains"]] | view.binary[predicates.BINARY_SLOT["filled"]]
    exists = view.present & ~view.unary[predicates.UNARY_SLOT["future"]]
    best = float("inf")
    for r in np.flatnonzero((ts.out_obj[:, :, x].any(axis=1) | ts.out_sys[:, x]) & (ts.kind != 0)):
        if ts.kind[r] == KIND_CUT:
            best = min(best, 2.0 if (ts.inp[r, 0] & exists).any() else float("inf"))
            continue
        for v in np.flatnonzero(ts.vessel[r] & exists):
            miss = 0.0
            for g in np.flatnonzero(ts.inp_used[r]):
                if ts.inp_sys[r, g]:
                    miss += 0.0 if (hold[v] & ts.inp[r, g]).any() else 2.0
                else:
                    miss += 2.0 * max(0, int(ts.count[r, g]) - int((ts.inp[r, g] & exists & inside[:, v]).sum()))
            best = min(best, miss + 1.0)
    return best if best < float("inf") else 1.0


def _quant_cost(expr: Quant, view: StateView, task, env: dict, want: bool) -> float:
    dom = _domain(task, expr.type, view)
    true_c = [cost(expr.body, view, task, {**env, expr.var: s}, True) for s in dom]
    false_c = [cost(expr.body, view, task, {**env, expr.var: s}, False) for s in dom]
    if expr.kind == "forall":
        return sum(true_c) if want else min(false_c, default=float("inf"))
    if expr.kind == "exists":
        return min(true_c, default=float("inf")) if want else sum(false_c)
    if expr.n > len(dom):  # forn: exactly n
        return float("inf") if want else 0.0
    exact = sum(false_c) + sum(sorted(t - f for t, f in zip(true_c, false_c))[: expr.n])
    return exact if want else (0.0 if exact > 0 else 1.0)


def _pairs_cost(expr: Pairs, view: StateView, task, env: dict, want: bool) -> float:
    """forpairs / fornpairs: bddl counts the rows *and* the columns with a satisfied pair, so ``need`` pairs
    must hold on distinct objects of both types (two apples in one box leave the second box empty). The
    estimate is the cheapest such set of pairs: a minimum-cost assignment (each row's cheapest column alone
    would send every apple to the same box)."""
    d1, d2 = _domain(task, expr.type1, view), _domain(task, expr.type2, view)
    if not d1 or not d2:
        est = 0.0 if expr.kind == "forpairs" else (float("inf") if expr.n > 0 else 0.0)
        return est if want else (0.0 if est > 0 else 1.0)
    c = np.array([[cost(expr.body, view, task, {**env, expr.var1: a, expr.var2: b}, True) if b != a else np.inf
                   for b in d2] for a in d1])
    need = min(len(d1), len(d2)) if expr.kind == "forpairs" else expr.n
    done = c == 0
    if done.any(axis=1).sum() >= need and done.any(axis=0).sum() >= need:
        est = 0.0   # bddl's test holds (rows and columns covered) even where no matching of that size does
    else:
        est = _assignment_cost(c, need)
    return est if want else (0.0 if est > 0 else 1.0)


def _assignment_cost(c: np.ndarray, need: int) -> float:
    """Sum of the ``need`` cheapest pairs of a minimum-cost assignment of rows to distinct columns of ``c``
    (inf where no pair can hold); inf when fewer than ``need`` pairs can."""
    from scipy.optimize import linear_sum_assignment  # scipy comes with jax
    if need <= 0:
        return 0.0
    finite = np.isfinite(c)
    big = (np.max(c[finite]) if finite.any() else 0.0) * c.size + 1.0
    rows, cols = linear_sum_assignment(np.where(finite, c, big))
    picked = np.sort(c[rows, cols])
    return float(np.sum(picked[:need])) if len(picked) >= need else float("inf")


def goal_distance(task, view: StateView) -> float:
    """The heuristic value of ``view`` for ``task.goal`` (0 when the relaxed goal holds)."""
    if view.pending is None:
        view = dataclasses.replace(view, pending=_pending(task, view))
    return cost(task.goal, view, task)


# ------------------------------------------------------------------------------------------ heating / cooling
# A thermal goal (hot / cooked / frozen) is reached where a source acts (mjx_world.thermal.settle): the object
# must be in or on a suitable source (directly or through one holder), which must be active. Counting such an
# atom as one action (as any other unary state) hides that detour: the search would put the food into its box
# first and then face a valley (take it out again, freeze it, put it back). So a thermal atom costs the
# placement that exposes the object plus what activates the source, and a relation of an object that still has
# to make that detour does not count as done.
def _suits(th, pred: str, x: int, s: int, want: bool) -> bool:
    """Source ``s`` gives object ``x`` the value ``want`` of ``pred`` when it acts on it (thermal.settle)."""
    t = float(th.source_c[s])
    if pred == "hot":
        return bool(th.heatable[x]) and (t >= float(th.heat_c[x])) == want
    if pred == "frozen":
        return bool(th.freezable[x]) and (t <= float(th.freeze_c[x])) == want
    return want and bool(th.cookable[x]) and t >= float(th.cook_c[x])   # cooked: never undone


def _at_source(th, view: StateView, x: int, s: int) -> bool:
    """``x`` is where ``s`` acts on it: inside it (or also on it, without ``needs_inside``), directly or
    through one holder it is in or on (thermal.settle's exposure test, activity aside)."""
    inside, ontop = view.binary[predicates.BINARY_SLOT["inside"]], view.binary[predicates.BINARY_SLOT["ontop"]]
    rel = inside[:, s] if th.needs_inside[s] else inside[:, s] | ontop[:, s]
    return bool(rel[x] or np.any((inside[x] | ontop[x]) & rel))


def _activation_cost(th, view: StateView, s: int, placing: bool) -> float:
    """Actions that make ``s`` act: TOGGLE_ON if it must be on; CLOSE if it must be closed and is open; under
    strict, placing into a closed source needs an OPEN first and then the CLOSE."""
    u = view.unary
    toggle = bool(th.needs_toggle[s]) and not bool(u[predicates.UNARY_SLOT["toggled_on"], s])
    close = bool(th.needs_closed[s]) and bool(u[predicates.UNARY_SLOT["open"], s])
    if placing and th.needs_inside[s] and view.closed is not None and view.closed[s]:
        return float(toggle) + 1.0 + float(th.needs_closed[s])     # OPEN, place, CLOSE again if it must be
    return float(toggle) + float(close)


def _thermal_cost(task, pred: str, x: int, view: StateView, want: bool) -> float:
    """Cheapest way to give ``x`` the value ``want`` of ``pred``: over the suitable present sources, (grasp +)
    place it there unless it already is, plus the source's activation. One action when no source suits (the
    coverage check keeps such goals out; the old unit cost)."""
    th = _thermal(task)
    best = float("inf")
    for s in np.flatnonzero(th.source & view.present):
        if s == x or not _suits(th, pred, x, s, want):
            continue
        there = _at_source(th, view, x, s)
        # the placement the goal already asks for (the food into its box, the box into the fridge) exposes it:
        # that placement is counted by its own atom
        on_the_way = not there and want and _destination_at_source(task, th, view, x, s)
        move = 0.0 if there or on_the_way else (1.0 if x == view.held else 2.0)
        best = min(best, move + _activation_cost(th, view, s, not there))
    return best if np.isfinite(best) else 1.0


def _destination_at_source(task, th, view: StateView, x: int, s: int) -> bool:
    """Some goal destination ``d`` of ``x`` (``inside`` / ``ontop`` ``x d``, :func:`_goal_requirements`) is, or
    by its own goal will be, where ``s`` acts on what it holds: ``d`` directly in ``s`` (or on it, for a source
    with a heating element)."""
    rels = ("inside",) if th.needs_inside[s] else ("inside", "ontop")
    places = _goal_places(task)
    for d in _goal_destinations(task).get(x, ()):
        if d == s or not view.present[d]:
            continue
        if any(view.binary[predicates.BINARY_SLOT[r], d, s] or (r, s) in places.get(d, ()) for r in rels):
            return True
    return False


@functools.lru_cache(maxsize=256)
def _goal_places(task) -> dict[int, frozenset[tuple[str, int]]]:
    """object -> the (relation, support) pairs a single-alternative goal requirement (:func:`_goal_requirements`)
    allows it: ``forall ?tupperware: inside ?tupperware ?fridge`` gives each tupperware {(inside, fridge)}."""
    out: dict[int, set] = {}
    for xs, alts in _goal_requirements(task):
        if len(alts) == 1 and alts[0][0] in ("inside", "ontop"):
            for x in xs:
                out.setdefault(x, set()).update((alts[0][0], y) for y in alts[0][1])
    return {x: frozenset(v) for x, v in out.items()}


@functools.lru_cache(maxsize=256)
def _goal_destinations(task) -> dict[int, frozenset[int]]:
    """object -> the supports it must end up in or on (any of them), from :func:`_goal_places`."""
    return {x: frozenset(y for _r, y in v) for x, v in _goal_places(task).items()}


@functools.lru_cache(maxsize=256)
def _thermal(task):
    return thermal_tables(task)


# ------------------------------------------------------------------------------------------ relations to redo
def _pending(task, view: StateView) -> frozenset[int]:
    """Objects whose goal relations (inside / ontop / ... them as first argument) cannot stay as they are:

    * an object with a thermal goal it lacks, which is not where a suitable source acts on it: it must make the
      detour to the source and come back;
    * where a grasp leaves contents behind (``view.carry`` False: the omnigibson profile), the contents of an
      object that must still move itself (its own positive placement goal does not hold): taking the box to
      the fridge empties it, so filling it first is wasted.
    """
    th = _thermal(task)
    out: set[int] = set()
    for xs, alts in _goal_requirements(task):
        if len(alts) != 1 or alts[0][0] not in _THERMAL_PREDS:
            continue
        pred = alts[0][0]
        u = view.unary[predicates.UNARY_SLOT[pred]]
        for x in xs:
            if view.present[x] and not u[x] and not any(
                    _suits(th, pred, x, s, True) and _at_source(th, view, x, s)
                    for s in np.flatnonzero(th.source & view.present) if s != x):
                out.add(int(x))
    if not view.carry:
        inside, ontop = view.binary[predicates.BINARY_SLOT["inside"]], view.binary[predicates.BINARY_SLOT["ontop"]]
        movers = set()
        for xs, alts in _goal_requirements(task):
            if all(p in _PLACEMENT and p in predicates.BINARY_SLOT and ys for p, ys in alts):
                movers |= {int(x) for x in xs if view.present[x] and not task.is_fixed[x] and not any(
                    view.binary[predicates.BINARY_SLOT[p], x, list(ys)].any() for p, ys in alts)}
        for m in movers:
            out |= {int(c) for c in np.flatnonzero((inside[:, m] | ontop[:, m]) & view.present)}
    return frozenset(out)


@functools.lru_cache(maxsize=256)
def _goal_requirements(task) -> tuple[tuple[tuple[int, ...], tuple[tuple[str, tuple[int, ...]], ...]], ...]:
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


# ------------------------------------------------------------------------------------------ successors
def _as_view(state, openable: np.ndarray | None = None, carry: bool = True) -> StateView:
    """The heuristic's view of ``state``; ``openable`` (bool[O], given where placing inside needs an open
    container) makes a closed destination cost one OPEN more, so the search opens before it fills; ``carry``:
    whether a grasp takes the contents along (else filling a container that must still move is wasted)."""
    unary = np.asarray(state.unary, bool)
    closed = None if openable is None else openable & ~unary[predicates.UNARY_SLOT["open"]]
    return StateView(binary=np.asarray(state.binary, bool), unary=unary,
                     present=np.asarray(state.present, bool), held=int(state.held), closed=closed, carry=carry)


def _grasp_carries(profile: str) -> bool:
    """Under ``profile``, GRASP takes a container's contents along (``mjx_world.profiles``: ``grasp_carry``)."""
    from mjx_world.profiles import semantics
    return semantics(profile, "GRASP").effect == "grasp_carry"


def _state_key(state) -> bytes:
    """Symbolic identity of a state: relations, presence, hand and last navigation target (poses ignored)."""
    return b"".join((np.packbits(np.asarray(state.binary, bool)).tobytes(),
                     np.packbits(np.asarray(state.unary, bool)).tobytes(),
                     np.packbits(np.asarray(state.present, bool)).tobytes(),
                     np.asarray([int(state.held), int(state.agent_near)], np.int32).tobytes()))


#: candidate counts are padded to these sizes, so one compiled expansion serves many tasks (steps of 64 up to
#: 512: a cooking task's 273 candidates padded to 512 cost 1.4x those padded to 320)
_K_BUCKETS = (64, 128, 192, 256, 320, 384, 448, 512, 768, 1024)


@functools.lru_cache(maxsize=None)
def _batched_step():
    """``step(states[K], primitive[K], args[K, 2], ctx) -> (states[K], status[K])``: the world's own
    :func:`mjx_world.primitives.step_with`, vmapped and jitted once; the task and profile tables are traced
    arguments (as in :func:`mjx_world.evaluate.evaluate`), so every task of one capacity and candidate
    bucket shares one compile."""
    import jax
    from mjx_world.primitives import step_with

    def one(state, prim, args, ctx):
        key = jax.random.PRNGKey(0)  # noise-free context: the key is never used for a draw that matters
        out, status, _code = step_with(state, prim, args, key, ctx.statics, ctx.tables, ctx.noise)
        return out, status

    return jax.jit(jax.vmap(one, in_axes=(0, 0, 0, None)))


def _bucket(n: int) -> int:
    return next((b for b in _K_BUCKETS if n <= b), n)


class Expander:
    """All candidate macro steps of one state, evaluated with two batched calls of the world's step.

    A macro step is ``NAVIGATE_TO(x)`` (when ``navigate[k]``) then ``PRIMITIVE(x)``; it succeeds when both
    do. Primitive semantics are :func:`mjx_world.primitives.step_with` under ``profile`` with no noise: the
    semantics trees are scored with, so a plan found here is valid in the simulator by construction.
    Worlds keep the task's own capacity (a multiple of 8), not the episode runner's bucket: a step's cost
    grows with the square of the capacity (a 40-slot cooking task padded to 64 expanded 2.7x slower), and
    the search makes thousands of them. Candidates are padded to a size bucket (padding rows use primitive
    id -1, which the world fails as an unknown primitive).
    """

    def __init__(self, task, profile: str, candidates: list[tuple[str, int]]):
        from mjx_world.evaluate import make_context
        from mjx_world.primitives import PRIMITIVE_ID

        self.task, self.candidates = task, candidates
        self.capacity = int(task.capacity)
        self.ctx = make_context(task, profile, capacity=self.capacity)
        k = _bucket(len(candidates))
        self.prims = np.full(k, -1, np.int32)
        self.prims[: len(candidates)] = [PRIMITIVE_ID[p] for p, _ in candidates]
        self.args = np.full((k, 2), -1, np.int32)
        self.args[: len(candidates), 0] = [o for _, o in candidates]
        self.nav = np.full(k, PRIMITIVE_ID["NAVIGATE_TO"], np.int32)

    def __call__(self, state, navigate: np.ndarray):
        """(successor states as a numpy pytree with a leading K axis, ok bool[K]) for ``state`` (numpy,
        task capacity)."""
        import jax
        from bt_compile import status as S
        from mjx_world.evaluate import pad_state, unpad_state

        n, k = len(self.candidates), self.prims.shape[0]
        nav = np.zeros(k, bool)
        nav[:n] = navigate
        step = _batched_step()
        base = jax.tree_util.tree_map(lambda x: np.broadcast_to(x, (k,) + x.shape), pad_state(state, self.capacity))
        s_nav, st_nav = step(base, self.nav, self.args, self.ctx)
        s_nav = jax.tree_util.tree_map(np.asarray, s_nav)
        pick = lambda a, b: np.where(nav.reshape((k,) + (1,) * (a.ndim - 1)), a, b)
        s1 = jax.tree_util.tree_map(pick, s_nav, jax.tree_util.tree_map(np.asarray, base))
        s2, st2 = step(s1, self.prims, self.args, self.ctx)
        ok = (~nav | (np.asarray(st_nav) == S.SUCCESS)) & (np.asarray(st2) == S.SUCCESS)
        states = jax.tree_util.tree_map(lambda x: np.asarray(x)[:n], unpad_state(s2, self.task.capacity))
        return states, ok[:n]


# ------------------------------------------------------------------------------------------ search
_HOLD_SLOTS = [predicates.BINARY_SLOT[p] for p in ("contains", "filled", "insource")]


def _holdings(state) -> np.ndarray:
    """bool[holder, system]: what each object contains, is filled with or is a source of in ``state``."""
    return np.asarray(state.binary, bool)[_HOLD_SLOTS].any(axis=0)


def _relevant(task, state) -> tuple[set[int], set[str]]:
    """Objects the goal mentions (constants, quantifier domains) plus their initial containers/supports, and
    the goal's predicates (polarity ignored)."""
    view = _as_view(state)
    rel: set[int] = set()
    preds: set[str] = set()
    for atom, _pol in atoms_with_polarity(task.goal):
        preds.add(atom.pred)
        rel.update(a.slot for a in atom.args if isinstance(a, Const))
    for expr in _quantifiers(task.goal):
        types = (expr.type,) if isinstance(expr, Quant) else (expr.type1, expr.type2)
        for t in types:
            rel.update(_domain(task, t, view))
    support = [predicates.BINARY_SLOT[p] for p in ("inside", "ontop")]
    for o in list(rel):
        for p in support:
            rel.update(int(b) for b in np.flatnonzero(view.binary[p, o]))
    rel = {o for o in rel if view.present[o] and not task.is_agent[o]}
    return rel, preds


def _quantifiers(expr):
    if isinstance(expr, (Quant, Pairs)):
        yield expr
        yield from _quantifiers(expr.body)
    elif isinstance(expr, Not):
        yield from _quantifiers(expr.child)
    elif isinstance(expr, (And, Or)):
        for c in expr.children:
            yield from _quantifiers(c)
    elif isinstance(expr, Imply):
        yield from _quantifiers(expr.antecedent)
        yield from _quantifiers(expr.consequent)


def _establishers(preds: set[str]) -> set[str]:
    """Placement primitives whose effects (``mjx_world.coverage.PRIMITIVE_EFFECTS``, the world's own table of
    what each primitive can change) touch one of the goal's predicates: PLACE_ON_TOP for overlaid, draped,
    attached and touching too."""
    from mjx_world.coverage import PRIMITIVE_EFFECTS
    return {q for q, effs in PRIMITIVE_EFFECTS.items() if q.startswith("PLACE_") and any(p in preds for p, _ in effs)}


def candidate_steps(task, profile: str, state) -> list[tuple[str, int]]:
    """Every (primitive, slot) the search may apply (slot -1: no argument); which succeed in a given state is
    the world's business."""
    rel, preds = _relevant(task, state)
    none = np.zeros(task.capacity, bool)
    openable = task.abilities.get("openable", none)
    movable = sorted(o for o in rel if not task.is_fixed[o] and not task.is_substance[o])
    if any(q in _NEEDS_HAND_TOOL for p in preds for q in _STATE_PRIMS.get(p, ())):
        present = np.asarray(state.present, bool)
        movable += [o for o in range(task.n_objects) if present[o] and not task.is_fixed[o]
                    and not task.is_agent[o] and not task.is_substance[o] and o not in rel]
    from mjx_world.profiles import IMPLEMENTED
    place_for = as_profile(profile).place_for
    places = sorted({place_for[p] for p in preds if p in place_for} | _establishers(preds))
    extra = sorted({q for p in preds for q in _STATE_PRIMS.get(p, ()) if q not in ("OPEN", "CLOSE")
                    and q in IMPLEMENTED[profile]})
    toggleable = task.abilities.get("toggleable", none)
    steps_toggle: list[tuple[str, int]] = []
    if preds & _PARTICLE_PREDS:
        # cleaning: the tool may first have to be soaked (a cleaner from a bottle, water from a sink that must be
        # on) and a vacuum switched on; pouring needs something that holds the system, or a container filled
        # in a running sink; so sources, filled containers and toggleable tools join the search
        present = np.asarray(state.present, bool)
        pt = tables_from_task(task)
        holders = _holdings(state).any(axis=1)
        sources = np.asarray(pt.makes).any(axis=1)
        holders |= sources | np.asarray(pt.applies).any(axis=1)
        held_ok = [int(o) for o in np.flatnonzero(holders & present) if not task.is_substance[o]]
        rel = rel | set(held_ok)
        machines = (np.asarray(pt.washer) | np.asarray(pt.dryer)) & present     # wash / dry what is inside
        if machines.any():
            rel = rel | {int(o) for o in np.flatnonzero(machines)}
            places = sorted(set(places) | {"PLACE_INSIDE"})
            steps_toggle += [(p, int(o)) for o in np.flatnonzero(machines) for p in ("TOGGLE_ON", "TOGGLE_OFF")]
        if "POUR" in extra:
            movable = sorted(set(movable) | {o for o in held_ok if not task.is_fixed[o] and not task.is_agent[o]})
            if (sources & present).any():
                places = sorted(set(places) | {"PLACE_INSIDE"})
        extra = sorted(set(extra) | {"WIPE", "SOAK_UNDER", "SOAK_INSIDE"})
        tools = [o for o in movable if task.abilities.get("particleRemover", none)[o]]
        steps_toggle += [("TOGGLE_ON", o) for o in sorted(rel | set(tools)) if toggleable[o]]
    if preds & _THERMAL_PREDS:
        # heating / cooling happens where a source acts: on its burner or inside it, switched on / closed
        sources = np.asarray(thermal_tables(task).source) & np.asarray(state.present, bool)
        rel = rel | {int(o) for o in np.flatnonzero(sources)}
        places = sorted(set(places) | {"PLACE_ON_TOP", "PLACE_INSIDE", "PLACE_NEAR_HEATING_ELEMENT"})
        steps_toggle += [(p, o) for o in np.flatnonzero(sources) for p in ("TOGGLE_ON", "TOGGLE_OFF") if toggleable[o]]
    if "real" in preds:
        # transition rules: inputs go into a vessel (or are cut with a slicer), which is then toggled on,
        # heated or stirred; systems are poured in
        ts = _transitions(task)
        present = np.asarray(state.present, bool)
        rows = ts.kind != 0
        inputs = ts.inp[rows].any(axis=(0, 1)) & present
        vessels = ts.vessel[rows].any(axis=0) & present
        tools = (np.asarray(task.abilities.get("slicer", none), bool) | np.asarray(ts.mixing_tool, bool)) & present
        holders = (_holdings(state) & ts.inp[rows].any(axis=(0, 1))[None, :]).any(axis=1)
        new = {int(o) for o in np.flatnonzero(inputs | vessels | tools | (holders & present))
               if not task.is_substance[o] and not task.is_agent[o]}
        rel = rel | new
        movable = sorted(set(movable) | {o for o in new if not task.is_fixed[o]})
        places = sorted(set(places) | {"PLACE_INSIDE"})
        extra = sorted(set(extra) | ({"CUT", "POUR"} & IMPLEMENTED[profile]))
        steps_toggle += [("TOGGLE_ON", o) for o in np.flatnonzero(vessels) if toggleable[o]]
        from mjx_world.transitions import KIND_HEAT
        if (ts.kind == KIND_HEAT).any():
            sources = np.asarray(thermal_tables(task).source) & present
            rel = rel | {int(o) for o in np.flatnonzero(sources)}
            places = sorted(set(places) | {"PLACE_ON_TOP", "PLACE_NEAR_HEATING_ELEMENT"})
            steps_toggle += [("TOGGLE_ON", o) for o in np.flatnonzero(sources) if toggleable[o]]
    steps: list[tuple[str, int]] = [("GRASP", o) for o in movable]
    steps += [(p, o) for p in places for o in sorted(rel)]
    steps += [(p, o) for o in sorted(rel) if openable[o] for p in ("OPEN", "CLOSE")]
    steps += [(p, o) for p in extra for o in sorted(rel)]
    steps += steps_toggle
    steps.append(("RELEASE", -1))
    return list(dict.fromkeys(steps))


@functools.lru_cache(maxsize=64)
def _goal_fn(task):
    import jax
    from mjx_world.goal import compile_goal
    return jax.jit(lambda s: compile_goal(task)(s)[0])


def goal_reached(task, state) -> bool:
    """The goal test: the compiled BDDL goal (:func:`mjx_world.goal.compile_goal`, what episodes are scored
    with). The search calls it only where the heuristic is 0 (the relaxed goal holds), so it compiles once
    per task and runs rarely."""
    return bool(_goal_fn(task)(state))


def search(task, state, *, profile: str = "omnigibson", max_depth: int = 96, max_expansions: int = 5000,
           max_seconds: float | None = None):
    """Greedy best-first search from ``state``: ``(steps or None, expanded_states)``.

    ``steps`` are (primitive, slot) pairs including the NAVIGATE_TO of each macro step; ``max_depth`` bounds
    the primitive count of a plan; ``max_seconds`` (wall clock, checked between expansions) the search time.
    """
    import time

    import jax
    deadline = None if max_seconds is None else time.perf_counter() + max_seconds
    state = jax.tree_util.tree_map(np.asarray, state)
    candidates = candidate_steps(task, profile, state)
    expander = Expander(task, profile, candidates)
    if goal_reached(task, state):
        return (), 0
    args = np.array([o for _, o in candidates])
    openable = None
    if as_profile(profile).places_inside_open_only:
        openable = np.zeros(task.capacity, bool)
        ab = np.asarray(task.abilities.get("openable", openable), bool)[: task.capacity]
        openable[: ab.shape[0]] = ab
    view = functools.partial(_as_view, openable=openable, carry=_grasp_carries(profile))
    counter = itertools.count()
    frontier = [(goal_distance(task, view(state)), 0, next(counter), state, ())]
    seen = {_state_key(state)}
    expanded = 0
    while frontier and expanded < max_expansions and (deadline is None or time.perf_counter() < deadline):
        _h, depth, _c, st, steps = heapq.heappop(frontier)
        expanded += 1
        navigate = (args >= 0) & (args != int(st.agent_near))
        succ, ok = expander(st, navigate)
        for k in np.flatnonzero(ok):
            length = 2 if navigate[k] else 1
            if depth + length > max_depth:
                continue
            nxt = jax.tree_util.tree_map(lambda x, k=k: x[k], succ)
            key = _state_key(nxt)
            if key in seen:
                continue
            seen.add(key)
            prim, obj = candidates[k]
            new_steps = steps + ((("NAVIGATE_TO", obj),) if navigate[k] else ()) + ((prim, obj),)
            h = goal_distance(task, view(nxt))
            if h == 0 and goal_reached(task, nxt):
                return new_steps, expanded
            heapq.heappush(frontier, (h, depth + length, next(counter), nxt, new_steps))
    return None, expanded


# ------------------------------------------------------------------------------------------ XML
def _resolve(task, name: str, profile: str) -> int:
    """The slot the world's name resolution (:func:`mjx_world.names.resolve_name`) gives ``name``."""
    from mjx_world import names
    return int(names.resolve_name(task, name, profile=profile))


def object_name(task, slot: int, profile: str = "omnigibson") -> str:
    """How the plan names ``slot``, as the thesis' models did: the BDDL generic name (``radio_receiver``), or
    ``generic_<n>`` (``can_of_soda_2``) when the task has several of that kind, provided the world's name
    resolution maps it back to this slot under ``profile``; else the BDDL instance id (``cabinet.n.01_2``)."""
    inst = task.object_names[slot]
    generic = task.generic_names[slot]
    m = re.match(r"^.+_(\d+)$", inst)
    indexed = [f"{generic}_{m.group(1)}"] if m else []
    siblings = sum(1 for i, g in enumerate(task.generic_names) if g == generic and task.task_mask[i])
    cands = (indexed + [generic] if siblings > 1 else [generic] + indexed) + [inst]
    for c in cands:
        if c and _resolve(task, c, profile) == slot:
            return c
    return inst


def _action(prim: str, name: str | None, indent: str) -> str:
    obj = "" if name is None else f" obj={quoteattr(name)}"
    return f'{indent}<Action ID="{prim}"{obj}/>'


def _wrap(prim: str, name: str | None, held: str | None, variant: str, indent: str) -> list[str]:
    """One primitive as XML lines under ``variant``: plain, Retry around GRASP, or a Fallback recovery."""
    inner = indent + "  "
    if variant == "retry" and prim == "GRASP":
        return [f'{indent}<RetryUntilSuccessful num_attempts="3">', _action(prim, name, inner),
                f"{indent}</RetryUntilSuccessful>"]
    if variant == "fallback" and name is not None and prim != "NAVIGATE_TO":
        # alternative: navigate again and retry; a failed placement (object dropped) re-grasps it first
        alt = [_action("NAVIGATE_TO", name, inner + "  ")]
        if prim.startswith("PLACE_") and held is not None:
            alt = [_action("NAVIGATE_TO", held, inner + "  "), _action("GRASP", held, inner + "  ")] + alt
        return [f"{indent}<Fallback>", _action(prim, name, inner), f"{inner}<Sequence>", *alt,
                _action(prim, name, inner + "  "), f"{inner}</Sequence>", f"{indent}</Fallback>"]
    return [_action(prim, name, indent)]


def to_xml(named: list[tuple[str, str | None]], variant: str = "plain") -> str:
    """A BT.CPP v4 document: MainTree = Sequence of ``named`` actions, structured per ``variant``."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; expected one of {VARIANTS}")
    lines = ['<root BTCPP_format="4" main_tree_to_execute="MainTree">', '  <BehaviorTree ID="MainTree">',
             "    <Sequence>"]
    held: str | None = None  # what the plan holds when a placement runs (re-grasped by its Fallback)
    for prim, name in named:
        lines += _wrap(prim, name, held, variant, "      ")
        if prim == "GRASP":
            held = name
    lines += ["    </Sequence>", "  </BehaviorTree>", "</root>"]
    return "\n".join(lines) + "\n"


def plan(task, state=None, *, profile: str = "omnigibson", variant: str = "plain", max_depth: int = 96,
         max_expansions: int = 5000, max_seconds: float | None = None) -> PlanResult:
    """Plan ``task`` from ``state`` (its canonical instance when ``None``) under ``profile``.

    ``variant``: ``plain`` (a flat Sequence), ``retry`` (RetryUntilSuccessful num_attempts=3 around each
    GRASP) or ``fallback`` (each manipulation in a Fallback whose alternative re-navigates, and for a
    placement re-grasps, then tries again). The search is the same for every variant.
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; expected one of {VARIANTS}")
    if state is None:
        from mjx_world.generator import canonical_state
        state = canonical_state(task)
    steps, expanded = search(task, state, profile=profile, max_depth=max_depth, max_expansions=max_expansions,
                             max_seconds=max_seconds)
    if steps is None:
        return PlanResult(None, (), expanded, False)
    named = [(p, None if s < 0 else object_name(task, s, profile)) for p, s in steps]
    return PlanResult(to_xml(named, variant), tuple(named), expanded, True, tuple(steps))


# ------------------------------------------------------------------------------------------ CLI
def runnable_activities(problem: int = 0, profile: str = "strict") -> list[str]:
    """Every bddl activity ``mjx_world.coverage.classify`` calls runnable under ``profile`` (loads, goal
    compiles, every goal predicate is changeable by a primitive of that profile), sorted."""
    from bddl.activity import get_all_activities, get_instance_count
    from mjx_world.coverage import classify
    acts = sorted(a for a in get_all_activities() if get_instance_count(a) > problem)
    ok = (lambda v: v.runnable) if profile == "strict" else (lambda v: v.runnable_omnigibson)
    return [a for a in acts if ok(classify(a, problem, trace=False))]


#: goal categories of the solve report, first match wins: (name, goal (predicate, polarity) pairs)
GOAL_CATEGORIES = (
    ("recipe", {("real", True), ("real", False)}),
    ("cooking", {("cooked", True), ("hot", True), ("hot", False), ("frozen", True), ("frozen", False)}),
    ("cleaning", {("covered", False), ("saturated", True), ("saturated", False)}),
    ("pouring", {("contains", True), ("filled", True), ("covered", True), ("contains", False), ("filled", False)}),
    ("attaching", {("attached", True)}),
    ("folding", {("folded", True), ("unfolded", True)}),
)


def goal_category(task) -> str:
    """The activity's goal category (:data:`GOAL_CATEGORIES`; ``relational`` when none matches)."""
    from mjx_world.coverage import goal_needs
    needs = goal_needs(task)
    return next((name for name, pairs in GOAL_CATEGORIES if needs & pairs), "relational")


def solve(activities, *, profile: str = "omnigibson", budget: int = 2000, max_seconds: float | None = None,
          log=None, out: str | None = None) -> dict:
    """Plan each activity's canonical instance within ``budget`` expanded states (and ``max_seconds`` of wall
    clock each, if given): per activity ``solved``, plan length, expansions and seconds, plus the solve rate.
    A planner crash on an exotic activity is a data point (``error``), not a stop.

    ``out``: a JSON-lines file that gets one row per activity as soon as it is planned (``{"activity", ...}``);
    activities already in it (from an interrupted run with the same profile and budget) are not planned again,
    so a long run that is killed keeps what it found and resumes."""
    import json
    import os
    import time

    from mjx_world.task import load_task
    rows = {}
    if out and os.path.exists(out):
        with open(out) as f:
            for line in f:
                try:
                    r = json.loads(line)
                except json.JSONDecodeError:       # a line cut off by a kill
                    continue
                if r.get("profile") == profile and r.get("budget") == budget and r.get("activity") in activities:
                    rows[r["activity"]] = {k: v for k, v in r.items() if k not in ("activity", "profile", "budget")}
    sink = open(out, "a") if out else None
    try:
        for act in activities:
            if act in rows:
                continue
            t0 = time.perf_counter()
            try:
                task = load_task(act)
                category = goal_category(task)
                res = plan(task, profile=profile, max_expansions=budget, max_seconds=max_seconds)
                rows[act] = {"solved": res.solved, "actions": len(res.actions), "expanded": res.expanded_states,
                             "category": category}
            except Exception as e:  # noqa: BLE001 - reported per activity
                rows[act] = {"solved": False, "error": f"{type(e).__name__}: {e}"[:200]}
            rows[act]["seconds"] = round(time.perf_counter() - t0, 2)
            if max_seconds is not None and not rows[act]["solved"] and "error" not in rows[act]:
                # the search stops at the deadline; an exhausted frontier or budget is no time-out
                rows[act]["timed_out"] = rows[act]["seconds"] >= max_seconds and rows[act]["expanded"] < budget
            if sink:
                sink.write(json.dumps({"activity": act, "profile": profile, "budget": budget, **rows[act]}) + "\n")
                sink.flush()
            if log:
                log(f"{act}: {rows[act]}")
    finally:
        if sink:
            sink.close()
    rows = {a: rows[a] for a in activities if a in rows}
    solved = sum(r["solved"] for r in rows.values())
    by_category: dict[str, dict[str, int]] = {}
    for r in rows.values():
        c = by_category.setdefault(r.get("category", "unknown"), {"runnable": 0, "solved": 0})
        c["runnable"] += 1
        c["solved"] += int(r["solved"])
    return {"profile": profile, "budget": budget, "max_seconds": max_seconds, "activities": len(rows),
            "solved": solved, "solve_rate": solved / max(len(rows), 1),
            "by_category": dict(sorted(by_category.items())),
            "timed_out": sorted(a for a, r in rows.items() if r.get("timed_out")),
            "unsolved": sorted(a for a, r in rows.items() if not r["solved"]), "per_activity": rows}


def _task_list(spec: str, limit: int | None, seed: int, profile: str = "strict") -> list[str]:
    """``thesis15`` | ``all`` (the set runnable under ``profile``) | a comma-separated list | a file of names;
    ``limit``: a seeded sample of that many."""
    import os
    import random

    from bench.thesis.tasks import THESIS15_ACTIVITIES, activity
    if spec == "thesis15":
        acts = list(THESIS15_ACTIVITIES)
    elif spec == "all":
        acts = runnable_activities(profile=profile)
    elif os.path.isfile(spec):
        acts = [activity(t) for t in open(spec).read().split()]
    else:
        acts = [activity(t.strip()) for t in spec.split(",") if t.strip()]
    if limit is not None and limit < len(acts):
        acts = sorted(random.Random(seed).sample(acts, limit))
    return acts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.planner", description=__doc__.splitlines()[0])
    ap.add_argument("activity", nargs="?", help="bddl activity (or thesis task id) to plan; prints the XML")
    ap.add_argument("--tasks", help="thesis15 | all (runnable activities) | a,b,c | FILE: report the solve rate")
    ap.add_argument("--limit", type=int, help="with --tasks: a seeded sample of this many activities")
    ap.add_argument("--budget", type=int, default=2000, help="expanded states per activity")
    ap.add_argument("--seconds", type=float, help="with --tasks: wall-clock limit per activity (timed_out rows)")
    ap.add_argument("--out", help="with --tasks: append one JSON line per activity as it is planned; resume from it")
    ap.add_argument("--json", action="store_true", help="with --tasks: print the full JSON report")
    ap.add_argument("--profile", default="omnigibson", choices=("omnigibson", "strict"))
    ap.add_argument("--variant", default="plain", choices=VARIANTS)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.tasks:
        rep = solve(_task_list(args.tasks, args.limit, args.seed, args.profile), profile=args.profile,
                    budget=args.budget, max_seconds=args.seconds, out=args.out,
                    log=None if args.json else (lambda s: print(s, file=sys.stderr)))
        if args.json:
            print(json.dumps(rep))
        else:
            print(f"{rep['solved']}/{rep['activities']} solved ({rep['profile']}, budget {rep['budget']}); "
                  f"unsolved: {', '.join(rep['unsolved']) or 'none'}")
            for cat, c in rep["by_category"].items():
                print(f"  {cat}: {c['solved']}/{c['runnable']} solved")
        return 0
    if not args.activity:
        ap.error("give an activity or --tasks")
    from mjx_world.task import load_task
    from bench.thesis.tasks import activity
    res = plan(load_task(activity(args.activity)), profile=args.profile, variant=args.variant,
               max_expansions=args.budget)
    if not res.solved:
        print(f"no plan found ({res.expanded_states} states expanded)", file=sys.stderr)
        return 1
    sys.stdout.write(res.xml)
    return 0


if __name__ == "__main__":
    sys.exit(main())
