"""The search's heuristic: a relaxed action count over the goal expression (:func:`goal_distance`).

A placement atom costs grasp + place (one less with the object in hand); under ``strict`` a closed
destination costs one OPEN more (placing inside needs it open there), so the search opens containers before
filling; so does a ``contains`` / ``filled`` atom whose holder is closed (a POUR needs it open), so closing
the jar the goal wants closed before the chicken is in it is no progress. A thermal atom (hot / cooked / frozen) costs the placement that exposes the object to a suitable heat
source or sink plus the source's activation (toggle on, close), not one action; a relation that holds but must
be redone counts as undone (its object still has to make a thermal detour, or, where a grasp leaves contents
behind, its container still has to move: :func:`pending`), so the search freezes the food and takes the box to
the fridge before it fills the box; ``forpairs`` costs a minimum-cost assignment (distinct partners), not each
row's cheapest partner; ``real`` (a transition rule's output) costs the rule's missing inputs: a diced system costs cutting its
object inside the vessel, an intermediate not made yet (dough) its own rule, a raw input already cooked or
pieces cut where they are lost make the rule a dead end (inf), and a heat source acting before a raw input is in
costs switching it off and on again.
"""
from __future__ import annotations

import dataclasses
import functools

import numpy as np
from scipy.optimize import linear_sum_assignment  # scipy comes with jax

from mjx_world import predicates
from mjx_world.bddl_io import And, Atom, Expr, Imply, Not, Or, Pairs, Quant, atoms_with_polarity
from mjx_world.thermal import ROOM_C
from mjx_world.transitions import KIND_CUT, KIND_HEAT, KIND_MACHINE

from . import tables
from .view import PLACEMENT, THERMAL_PREDS, StateView, atom_holds, domain, holdings_of, slot_of


def _atom_cost(atom: Atom, env: dict, view: StateView, want: bool, task=None) -> float:
    holds = atom_holds(atom, env, view)
    if atom.pred in PLACEMENT and len(atom.args) == 2:
        x = slot_of(atom.args[0], env)
        if holds == want and not (want and view.pending and (x in view.pending or (
                atom.pred in SYMMETRIC and slot_of(atom.args[1], env) in view.pending))) and not (
                want and atom.pred == "nextto" and view.movers
                and (x in view.movers or slot_of(atom.args[1], env) in view.movers)):
            return 0.0
        # a symmetric relation (touching, nextto) is cleared when either side moves, and a grasp keeps only what
        # is on or in the grasped object: the clove touching the lamb that must still go to the grill is undone
        # nextto is cleared when either side moves (mjx_world.relations: a placement clears its object's
        # relations and everything next to it): with one of them still to be placed, it is to be redone
        # a relation that holds but will have to be redone (pending) is as good as undone
        in_hand = x == view.held
        shut = 0.0
        if want and atom.pred == "inside" and view.closed is not None:
            # under strict PLACE_INSIDE needs its target open and not in a closed container (the tupperware
            # in the closed fridge: one OPEN each)
            d = slot_of(atom.args[1], env)
            shut = float(view.closed[d]) + float(
                (view.binary[predicates.BINARY_SLOT["inside"], d] & view.closed).any())
        # the grasp: under strict one OPEN more where x is in a closed container (the porkchop in the oven:
        # opening the oven is then no step away from the goal)
        return (_reach(view, x) + 1.0 + shut) if want else (0.0 if in_hand else 1.0)
    if want and holds and atom.pred == "covered" and len(atom.args) == 2 and task is not None:
        x, s = slot_of(atom.args[0], env), slot_of(atom.args[1], env)
        if _wiped_later(task, x, s, view):
            # every wipe still due on x takes s along: covering x now is no progress (the bottle emptied onto
            # the glove before the mud is off leaves nothing to cover it again: a dead end)
            return _cover_cost(task, x, s, view) if view.refined else (
                float("inf") if _lost(task, s, view) else 1.0)
    if not want and not holds and atom.pred == "saturated" and len(atom.args) == 2 and task is not None \
            and view.refined:
        x, s = slot_of(atom.args[0], env), slot_of(atom.args[1], env)
        if _wetted_later(task, x, s, view):
            return _dry_cost(task, x, s, view)
    if holds == want:
        return 0.0
    if atom.pred in THERMAL_PREDS and len(atom.args) == 1 and task is not None:
        return _thermal_cost(task, atom.pred, slot_of(atom.args[0], env), view, want)
    if atom.pred == "covered" and len(atom.args) == 2 and task is not None and view.refined:
        x, s = slot_of(atom.args[0], env), slot_of(atom.args[1], env)
        return _uncover_cost(task, s, view, x) if not want else _cover_cost(task, x, s, view)
    if atom.pred == "saturated" and not want and len(atom.args) == 2 and task is not None and view.refined:
        return _dry_cost(task, slot_of(atom.args[0], env), slot_of(atom.args[1], env), view)
    if want and atom.pred in _POURED_INTO and len(atom.args) == 2:
        x, s = slot_of(atom.args[0], env), slot_of(atom.args[1], env)
        shut = view.closed is not None and bool(view.closed[x])
        if task is not None and view.refined and np.asarray(tables.transitions(task).out_sys)[:, s].any():
            # a system a rule makes (diced pepper): the rule's ways into the vessel, cut inside it included
            return _fill_cost(task, x, s, view) + shut
        if shut:
            return 2.0      # under strict a POUR needs its target open: the OPEN first (then a goal's CLOSE again)
        if task is not None and view.refined:
            return _self_held_cost(task, x, s, view)
    return 1.0


def _fill_cost(task, x: int, s: int, view: StateView) -> float:
    """Relaxed steps until ``x`` contains system ``s`` (a ``contains`` / ``filled`` goal atom), as a rule's
    system input into its vessel (:func:`_system_input_costs`): POUR from a held holder (1), grasp + POUR from a
    movable one (2), else a cut rule's pieces cut inside ``x`` (diced pepper cut in the fridge cannot be poured
    from there: the other peppers have to be cut in the pan; inf when none is left to cut), else ``x`` into a
    fixed source (a sink)."""
    key = ("hold",)
    if key not in view.memo:
        view.memo[key] = view.binary[predicates.BINARY_SLOT["contains"]] | view.binary[predicates.BINARY_SLOT["filled"]]
    hold = view.memo[key]
    held = view.held
    if held >= 0 and hold[held, s]:
        return 1.0                      # POUR (the atom does not hold, so x is not what is in hand)
    key = ("movable_holders", s)        # the fast path of _system_input_costs: a movable holder to grasp
    if key not in view.memo:
        pt = tables.particles(task)
        gives = (hold[:, s] | np.asarray(pt.makes)[:, s] | np.asarray(pt.applies)[:, s]
                 | view.binary[predicates.BINARY_SLOT["insource"]][:, s])
        view.memo[key] = np.flatnonzero(gives & view.present & ~_fixed(task, view))
    if np.any(view.memo[key] != x):
        return 2.0
    in_hand = hold[held] if held >= 0 else np.zeros(hold.shape[1], bool)
    inp = np.zeros(hold.shape[1], bool)
    inp[s] = True
    c, _away = _system_input_costs(task, np.array([x]), inp, view, hold, in_hand)
    return max(1.0, float(c[0]))        # the atom does not hold (x may contain s without being filled with it)


def _self_held_cost(task, x: int, s: int, view: StateView) -> float:
    """Relaxed steps to make ``x`` contain (or be filled with) system ``s`` that no transition rule makes: one
    (a POUR) where something else movable holds it or anything makes, applies or is a source of it; where ``x``
    is its only holder (a jar filled with coffee it does not yet ``contain``, as the init may give it), pouring
    it into something else and back (grasp, POUR, grasp the other, POUR); where only fixed objects hold it and
    none is a source (the coffee poured into the sink), never (inf)."""
    ts = tables.transitions(task)
    if np.asarray(ts.out_sys)[:, s].any():
        return 1.0
    pt = tables.particles(task)
    holding = holdings_of(view)
    unlimited = ((np.asarray(pt.makes)[:, s] | np.asarray(pt.applies)[:, s] | view.binary[
        predicates.BINARY_SLOT["insource"], :, s]) & view.present).any()
    others = holding[:, s] & view.present & ~_fixed(task, view)
    others[x] = False
    if unlimited or others.any():
        return 1.0
    return _reach(view, x) + 3.0 if holding[x, s] else float("inf")


#: particle relations a POUR into the first argument establishes (its ``target_open`` check applies)
_POURED_INTO = frozenset({"contains", "filled"})


def _fixed(task, view: StateView) -> np.ndarray:
    """bool[O]: what cannot be picked up (the task's fixed objects, padded to the view's capacity)."""
    out = np.zeros(view.present.shape[0], bool)
    fixed = np.asarray(task.is_fixed, bool)[: out.shape[0]]
    out[: fixed.shape[0]] = fixed
    return out


def _uncover_cost(task, s: int, view: StateView, x: int = -1) -> float:
    """Relaxed steps to wipe system ``s`` off ``x``: over the present tools that can remove it
    (bddl particleRemover, :func:`mjx_world.particles.removable`), grasp it (unless held), switch it on
    and soak it in a saturating system where it needs that, then WIPE; or, where the profile's FLIP sheds
    ``s`` (``view.flip``: breadcrumbs fall off) and ``x`` can be picked up, FLIP it (an empty hand first).
    One step when no way can."""
    pt = tables.particles(task)
    sat = view.binary[predicates.BINARY_SLOT["saturated"]]
    on = view.unary[predicates.UNARY_SLOT["toggled_on"]]
    best = float("inf")
    for t in np.flatnonzero(np.asarray(pt.support)[:, s] & view.present & ~_fixed(task, view)):
        if t == x and not view.wipes_self:
            continue        # strict's WIPE fails on the held tool itself (the glove cannot wipe itself)
        toggle = bool(pt.needs_toggle[t, s]) and not bool(on[t])
        soak = bool(pt.needs_sat[t, s]) and not bool((np.asarray(pt.sat_with)[s] & sat[t]).any())
        best = min(best, _reach(view, int(t)) + toggle + soak + 1.0)
    if view.flip and x >= 0 and bool(np.asarray(pt.sheds)[s]) and not _fixed(task, view)[x]:
        best = min(best, 1.0 + (view.held >= 0))     # FLIP it over (an empty hand: the RELEASE first)
    if x >= 0 and bool(np.asarray(pt.wash_removes)[s]):
        best = min(best, _machine_cost(task, x, view, np.asarray(pt.washer, bool), np.asarray(pt.wash_needs)[s]))
    return best if np.isfinite(best) else 1.0


def _machine_cost(task, x: int, view: StateView, machines: np.ndarray, needs: np.ndarray) -> float:
    """Relaxed steps until a running washer (or dryer) of ``machines`` acts on ``x``
    (:func:`mjx_world.particles.launder`: on what is inside it while toggled on): over the present ones, ``x``
    into it unless it is (its grasp, under strict the machine's OPEN where closed, the placement), one of the
    cleaners ``needs`` (bool[O]) poured into it unless none is needed or it holds one (a holder's grasp and
    the POUR), and TOGGLE_ON unless on. inf where none is present or no holder of a needed cleaner is."""
    best = float("inf")
    if _fixed(task, view)[x]:
        return best
    inside = view.binary[predicates.BINARY_SLOT["inside"], x]
    on = view.unary[predicates.UNARY_SLOT["toggled_on"]]
    hold = holdings_of(view)
    cleaner = 0.0
    for m in np.flatnonzero(machines & view.present):
        if m == x:
            continue
        if needs.any() and not (hold[m] & needs).any():
            holders = np.flatnonzero((hold[:, needs].any(axis=1)) & view.present & ~_fixed(task, view))
            cleaner = min((_reach(view, int(h)) + 1.0 for h in holders), default=float("inf"))
        else:
            cleaner = 0.0
        put = 0.0 if inside[m] else _reach(view, x) + 1.0 + float(view.closed is not None and bool(view.closed[m]))
        best = min(best, put + cleaner + float(not on[m]))
    return best


def _wetted_later(task, x: int, s: int, view: StateView) -> bool:
    """``s`` is water and a washer, the only way off ``x`` of a system a negated ``covered`` goal atom still
    wants off it (no movable tool removes it), will leave ``x`` saturated with it (``x`` is a particle remover:
    :func:`mjx_world.particles.launder`)."""
    pt = tables.particles(task)
    if not bool(np.asarray(pt.water)[s]) or not (np.asarray(pt.washer, bool) & view.present).any():
        return False
    remover = np.asarray(task.abilities.get("particleRemover", np.zeros(task.capacity, bool)), bool)
    if x >= remover.shape[0] or not remover[x]:
        return False
    covered = view.binary[predicates.BINARY_SLOT["covered"], x]
    support = np.asarray(pt.support, bool)
    movable = view.present & ~_fixed(task, view)
    for s2 in tables.goal_uncovers(task).get(x, ()):
        if covered[s2] and bool(np.asarray(pt.wash_removes)[s2]):
            tools = support[:, s2] & movable
            tools[x] &= view.wipes_self
            if not tools.any():
                return True
    return False


def _dry_cost(task, x: int, s: int, view: StateView) -> float:
    """Relaxed steps to make ``x`` no longer saturated with ``s``: a running dryer dries water off what is
    inside it (:func:`mjx_world.particles.launder`), so where ``s`` is water and a dryer is present, the dryer's
    way (:func:`_machine_cost`); one step elsewhere."""
    pt = tables.particles(task)
    if not bool(np.asarray(pt.water)[s]):
        return 1.0
    c = _machine_cost(task, x, view, np.asarray(pt.dryer, bool), np.zeros(view.present.shape[0], bool))
    return c if np.isfinite(c) else 1.0


def _wiped_later(task, x: int, s: int, view: StateView) -> bool:
    """A negated ``covered x s2`` goal atom (:func:`bench.planner.tables.goal_uncovers`) does not hold yet,
    and every present tool that can wipe ``s2`` (a movable particle remover of it; not ``x`` itself where the
    profile fails a tool wiping itself) also removes ``s`` (a WIPE removes every system on its target the tool removes,
    :func:`mjx_world.particles.removable`), with no FLIP to shed ``s2`` alone: ``s`` on ``x`` will be wiped
    off with it."""
    due = tables.goal_uncovers(task).get(x)
    if not due:
        return False
    pt = tables.particles(task)
    support = np.asarray(pt.support, bool)
    covered = view.binary[predicates.BINARY_SLOT["covered"], x]
    movable = view.present & ~_fixed(task, view)
    for s2 in due:
        if s2 == s or not covered[s2]:
            continue
        if view.flip and bool(np.asarray(pt.sheds)[s2]) and not bool(np.asarray(pt.sheds)[s]) and movable[x]:
            continue
        tools = support[:, s2] & movable
        tools[x] &= view.wipes_self
        if tools.any() and support[tools, s].all():
            return True
    return False


def _cover_cost(task, x: int, s: int, view: StateView) -> float:
    """Relaxed steps to cover ``x`` with system ``s``: grasp (unless held) something that holds, makes or
    applies it, and POUR. One step when nothing does."""
    pt = tables.particles(task)
    holders = (holdings_of(view)[:, s] | np.asarray(pt.makes)[:, s] | np.asarray(pt.applies)[:, s]) & view.present
    holders[x] = False
    cands = np.flatnonzero(holders & ~_fixed(task, view))
    if cands.size == 0 and _lost(task, s, view):
        return float("inf")
    if cands.size == 0:
        return _source_fill_cost(task, x, s, view)
    return min((_reach(view, int(h)) + 1.0 for h in cands), default=1.0)


def _source_fill_cost(task, x: int, s: int, view: StateView) -> float:
    """Relaxed steps to pour system ``s`` onto ``x`` where only fixed sources make it (the sink's water): a
    running source fills a fillable inside it (:func:`mjx_world.particles.fill_from_sources`), so a movable
    fillable's grasp (unless held), its placement into the source, the source's TOGGLE_ON where it must run and
    does not, the grasp again and the POUR. One step where no fixed source or no movable fillable is present."""
    pt = tables.particles(task)
    on = view.unary[predicates.UNARY_SLOT["toggled_on"]]
    fixed = _fixed(task, view)
    sources = np.flatnonzero(np.asarray(pt.makes, bool)[:, s] & view.present & fixed)
    if sources.size == 0:
        return 1.0
    fillable = np.zeros(view.present.shape[0], bool)
    ab = np.asarray(task.abilities.get("fillable", fillable), bool)[: fillable.shape[0]]
    fillable[: ab.shape[0]] = ab
    vessels = np.flatnonzero(fillable & view.present & ~fixed)
    vessels = vessels[vessels != x]
    if vessels.size == 0:
        return 1.0
    toggle = min(float(bool(np.asarray(pt.makes_needs_toggle)[src, s]) and not bool(on[src])) for src in sources)
    return min(_reach(view, int(v)) for v in vessels) + 3.0 + toggle


def _lost(task, s: int, view: StateView) -> bool:
    """Nothing can pour system ``s`` any more: no rule makes it, no machine acts, nothing present makes, applies
    or is a source of it, and nothing movable holds it (the bucket of fertilizer emptied onto the first pot
    plant with no beaker filled from it first)."""
    pt = tables.particles(task)
    if np.asarray(tables.transitions(task).out_sys)[:, s].any() or (np.asarray(pt.washer) | np.asarray(pt.dryer)).any():
        return False
    made = (np.asarray(pt.makes)[:, s] | np.asarray(pt.applies)[:, s]
            | view.binary[predicates.BINARY_SLOT["insource"], :, s]) & view.present
    return not made.any() and not (holdings_of(view)[:, s] & view.present & ~_fixed(task, view)).any()


def _put(view: StateView, o: int, there: bool) -> float:
    """Relaxed steps until ``o`` is where a rule or goal needs it: 0 if ``there``, else the place (1) with
    ``o`` in hand, or the grasp and the place (2)."""
    return 0.0 if there else (1.0 if view.held == o else 2.0)


def _reach(view: StateView, o: int) -> float:
    """Steps until ``o`` is in hand: 0 if it is, else the grasp, and under ``strict`` the OPEN of a closed
    container it is inside."""
    if view.held == o:
        return 0.0
    shut = view.closed is not None and bool((view.binary[predicates.BINARY_SLOT["inside"], o] & view.closed).any())
    return 1.0 + shut


def cost(expr: Expr, view: StateView, task, env: dict | None = None, want: bool = True) -> float:
    """Estimated primitive count to give ``expr`` the truth value ``want`` in ``view`` (negation pushed in)."""
    env = env or {}
    if isinstance(expr, Atom) and expr.pred == "real" and want and len(expr.args) == 1:
        return _real_cost(task, slot_of(expr.args[0], env), view)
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


#: how deep a chain of recipes the heuristic follows (dough mixed, then baked: 2)
MAX_CHAIN = 3


def _real_cost(task, x: int, view: StateView, chain: int = 0) -> float:
    """Relaxed steps until a transition rule makes ``x`` real: for the cheapest rule that makes it and its best
    vessel, two steps (grasp, place / pour) per input still missing from the vessel (one when that input or
    the holder of that system is in hand; an input object not made yet, a recipe's intermediate, adds its own
    cost to make, up to :data:`MAX_CHAIN` rules deep), plus what starts the rule: for a heat rule, the vessel's way to one
    of the rule's heat sources and the source's activation (:func:`_activation_cost`), as for a thermal atom;
    for a machine, switching it on; else one step (stir, cut)."""
    if view.unary[predicates.UNARY_SLOT["real"], x]:
        return 0.0
    ts = tables.transitions(task)
    best, tried = float("inf"), False
    for r in np.flatnonzero((ts.out_obj[:, :, x].any(axis=1) | ts.out_sys[:, x]) & (ts.kind != 0)):
        key = (int(r), chain)
        if key not in view.memo:       # the same for every output of the rule (six cookies of one dough)
            view.memo[key] = _rule_cost(task, ts, int(r), view, chain)
        c, vessels = view.memo[key]
        best, tried = min(best, c), tried or vessels
    # inf where every vessel of a rule was costed and each is a dead end (an input cut where its pieces are lost)
    return best if best < float("inf") or tried else 1.0


def _rule_cost(task, ts, r: int, view: StateView, chain: int) -> tuple[float, bool]:
    """:func:`_real_cost` of one rule ``r``: (the cheapest vessel's cost, whether any vessel was costed).

    Every vessel at once (float[V] per input group, summed, plus :func:`_rule_starts`): the per-vessel terms
    are small integers or inf, so the sums are exact in any order."""
    inside = view.binary[predicates.BINARY_SLOT["inside"]]
    hold = view.binary[predicates.BINARY_SLOT["contains"]] | view.binary[predicates.BINARY_SLOT["filled"]]
    exists = view.present & ~view.unary[predicates.UNARY_SLOT["future"]]
    held = view.held
    in_hand = hold[held] if held >= 0 else np.zeros(hold.shape[1], bool)
    if ts.kind[r] == KIND_CUT:
        return (2.0 if (ts.inp[r, 0] & exists).any() else float("inf")), False
    vessels = np.flatnonzero(ts.vessel[r] & exists)
    if vessels.size == 0:
        return float("inf"), False
    miss = np.zeros(vessels.size)
    detour = np.zeros(vessels.size, bool)
    raw = np.zeros(vessels.size, bool)
    for g in np.flatnonzero(ts.inp_used[r]):
        inp = ts.inp[r, g]
        if ts.inp_sys[r, g]:
            c, away = _system_input_costs(task, vessels, inp, view, hold, in_hand)
            miss, detour = miss + c, detour | away
            continue
        inp = inp & _uncooked_ok(ts, r, g, view)
        if int((inp & view.present).sum()) < int(ts.count[r, g]):   # a future one may be made
            return float("inf"), True        # the inputs it needs uncooked are cooked: never undone
        avail = inp & exists
        there = avail[:, None] & inside[:, vessels]                  # bool[O, V]: input o is in vessel v
        need = np.maximum(0, int(ts.count[r, g]) - there.sum(axis=0))
        raw |= (need > 0) & _needs_uncooked(ts, r, g)
        miss += 2.0 * need - ((need > 0) & (held >= 0 and bool(inp[held])))
        future = inp & view.present & ~exists
        if not avail.any() and future.any() and chain < MAX_CHAIN and (need > 0).any():
            miss += np.where(need > 0, min(_real_cost(task, int(o), view, chain + 1) for o in np.flatnonzero(future)),
                             0.0)
        if view.closed is not None:
            miss += [_shut_in(view, avail & ~there[:, j], int(n), inside) for j, n in enumerate(need)]
    best = miss + _rule_starts(task, ts, r, vessels, view, exists, away=detour, raw=raw)
    return float(best.min()), True


def _uncooked_ok(ts, r: int, g: int, view: StateView) -> np.ndarray:
    """bool[O]: the objects that can still be input group ``g`` of rule ``r`` as far as ``cooked`` goes: a rule
    that needs its input uncooked (raw chicken into the soup) cannot use one the stove already cooked, and
    nothing uncooks (the other required states can still change)."""
    if not _needs_uncooked(ts, r, g):
        return np.ones(view.present.shape[0], bool)
    return ~view.unary[predicates.UNARY_SLOT["cooked"]]


def _needs_uncooked(ts, r: int, g: int) -> bool:
    """Input group ``g`` of rule ``r`` must not be cooked."""
    c = predicates.UNARY_SLOT["cooked"]
    return bool(ts.inp_req[r, g, c]) and not bool(ts.inp_val[r, g, c])


def _shut_in(view: StateView, cands: np.ndarray, need: int, inside: np.ndarray) -> float:
    """Under ``strict`` (``view.closed`` known), the OPENs before ``need`` of the objects ``cands`` (bool[O]) can
    be grasped: one per closed container the cheapest choice has to open (the ones outside any first)."""
    if need <= 0 or view.closed is None:
        return 0.0
    shut = inside[:, view.closed]                               # bool[O, C]: o is inside closed container c
    free = int((cands & ~shut.any(axis=1)).sum())
    if free >= need:
        return 0.0
    # the rest come from closed containers, the fullest first
    counts = sorted((int((cands & shut[:, c]).sum()) for c in range(shut.shape[1])), reverse=True)
    opened, got = 0, free
    for n in counts:
        if got >= need or n == 0:
            break
        opened, got = opened + 1, got + n
    return float(opened)


def _put_all(view: StateView, objs: np.ndarray, there: np.ndarray) -> np.ndarray:
    """:func:`_put` of each of ``objs`` (int[V]; ``there`` bool[V], or bool[V, K] for K places each)."""
    steps = np.where(objs == view.held, 1.0, 2.0)
    return np.where(there, 0.0, steps if there.ndim == 1 else steps[:, None])


def _system_input_costs(task, vessels: np.ndarray, inp: np.ndarray, view: StateView, hold: np.ndarray,
                        in_hand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Relaxed steps until each vessel ``v`` of ``vessels`` (int[V]) holds one of the systems ``inp``
    (bool[O]), and whether ``v`` must leave where it is for it (float[V], bool[V]): 0 if it does; POUR (1)
    from a held holder; grasp + POUR (2) from a movable holder, source or applier other than ``v``; else a
    cut rule's pieces (:func:`_cut_costs`); else the vessel goes into a fixed source of it (a sink: grasp +
    place, one less with the vessel in hand, nothing if it is in there) and the source is switched on where
    it must be, after which the vessel has to come back (``True``); 2 when nothing holds it."""
    here = hold[vessels][:, inp].any(axis=1)
    away = np.zeros(vessels.size, bool)
    if (in_hand & inp).any():
        return np.where(here, 0.0, 1.0), away
    pt = tables.particles(task)
    insource = view.binary[predicates.BINARY_SLOT["insource"]]
    makes = (np.asarray(pt.makes) | insource)[:, inp].any(axis=1) & view.present
    holders = (hold[:, inp].any(axis=1) | makes | np.asarray(pt.applies)[:, inp].any(axis=1)) & view.present
    fixed = _fixed(task, view)
    movable = holders & ~fixed
    done = here | (int(movable.sum()) - movable[vessels] > 0)       # a movable holder other than v
    settled = np.where(here, 0.0, 2.0)
    if done.all():
        return settled, away
    inside = view.binary[predicates.BINARY_SLOT["inside"]]
    diced = _cut_costs(task, vessels, inp, view, inside)
    if diced is not None:
        return np.where(done, settled, diced), away
    sources = np.flatnonzero(makes & fixed)
    if sources.size == 0:
        return settled, away
    on = view.unary[predicates.UNARY_SLOT["toggled_on"]]
    toggle = np.array([bool((np.asarray(pt.makes_needs_toggle)[f] & inp).all()) and not bool(on[f])
                       for f in sources], float)
    best = (_put_all(view, vessels, inside[vessels][:, sources]) + toggle).min(axis=1)
    return np.where(done, settled, best), ~done


def _cut_costs(task, vessels: np.ndarray, inp: np.ndarray, view: StateView, inside: np.ndarray) -> np.ndarray | None:
    """Relaxed steps until a cut rule puts one of the systems ``inp`` (bool[O]) into each vessel of ``vessels``
    (float[V]): a cut object lands its pieces in what it is inside (``mjx_world.transitions``), so the
    cheapest existing input of such a rule goes into ``v`` (grasp + place, one less in hand, nothing if it is
    there), a slicer comes to hand (:func:`_reach`) and CUT; ``None`` when no cut rule makes them or nothing
    can cut; inf when every input of those rules is already cut (its pieces went where no movable holder can
    pour them from)."""
    ts = tables.transitions(task)
    exists = view.present & ~view.unary[predicates.UNARY_SLOT["future"]]
    slicers = np.flatnonzero(np.asarray(task.abilities.get("slicer", np.zeros(task.capacity, bool)), bool)
                             [: exists.shape[0]] & exists[: len(task.abilities.get("slicer", ()))])
    if slicers.size == 0:
        return None
    rules = np.flatnonzero((ts.kind == KIND_CUT) & ts.out_sys[:, inp].any(axis=1))
    if rules.size == 0:
        return None
    knife = min(_reach(view, int(k)) for k in slicers)
    best = np.full(vessels.size, float("inf"))
    for r in rules:
        cut = np.flatnonzero(ts.inp[r, 0] & exists)
        if cut.size:
            move = _put_all(view, cut, inside[cut][:, vessels])              # float[C, V]
            best = np.minimum(best, (move + knife + 1.0).min(axis=0))
    # every input already cut where no movable holder took the pieces (into the fridge it was in): a dead end
    return best


def _rule_starts(task, ts, r: int, vessels: np.ndarray, view: StateView, exists: np.ndarray,
                 away: np.ndarray, raw: np.ndarray) -> np.ndarray:
    """Relaxed steps that make rule ``r`` fire in each vessel of ``vessels`` (float[V]) once its inputs are
    there; ``away`` (bool[V]): ``v`` must first leave for an input (:func:`_system_input_costs`), so being at
    a heat source now does not count; ``raw`` (bool[V]): an input the rule needs uncooked is still missing, so
    a source already acting on ``v`` would cook it on arrival: it costs switching off and on again (the search
    switches the stove on last)."""
    if ts.kind[r] == KIND_MACHINE:
        return np.where(view.unary[predicates.UNARY_SLOT["toggled_on"], vessels], 0.0, 1.0)
    if ts.kind[r] != KIND_HEAT:
        return np.ones(vessels.size)
    th = tables.thermal(task)
    hot = np.asarray(th.source, bool) & (np.asarray(th.source_c) > ROOM_C)   # transitions: any hotter source
    sources = (hot if ts.any_source[r] else ts.source[r]) & exists
    best = np.full(vessels.size, float("inf"))
    for s in np.flatnonzero(sources):
        there = _exposed(th, view, int(s))[vessels] & ~away
        act = np.where(there, _activation_cost(th, view, int(s), False), _activation_cost(th, view, int(s), True))
        act = np.where(raw & there & (act == 0), 2.0, act)
        best = np.minimum(best, np.where(vessels == s, float("inf"), _put_all(view, vessels, there) + act))
    # a source acts on what is in or on it, never on itself (mjx_world.thermal.exposure): the microwave as the
    # vessel of its own heat rule (grated cheese poured into it) never fires it; one step only where no source is
    return np.where(np.isfinite(best), best, float("inf") if sources.any() else 1.0)


def _quant_cost(expr: Quant, view: StateView, task, env: dict, want: bool) -> float:
    dom = domain(task, expr.type, view)

    def each(value: bool) -> list[float]:
        return [cost(expr.body, view, task, {**env, expr.var: s}, value) for s in dom]

    if expr.kind == "forall":
        return sum(each(True)) if want else min(each(False), default=float("inf"))
    if expr.kind == "exists":
        return min(each(True), default=float("inf")) if want else sum(each(False))
    true_c, false_c = each(True), each(False)
    if expr.n > len(dom):  # forn: exactly n
        return float("inf") if want else 0.0
    exact = sum(false_c) + sum(sorted(t - f for t, f in zip(true_c, false_c))[: expr.n])
    return exact if want else (0.0 if exact > 0 else 1.0)


def _pairs_cost(expr: Pairs, view: StateView, task, env: dict, want: bool) -> float:
    """forpairs / fornpairs: bddl counts the rows *and* the columns with a satisfied pair, so ``need`` pairs
    must hold on distinct objects of both types (two apples in one box leave the second box empty). The
    estimate is the cheapest such set of pairs: a minimum-cost assignment (each row's cheapest column alone
    would send every apple to the same box)."""
    d1, d2 = domain(task, expr.type1, view), domain(task, expr.type2, view)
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
        est = assignment_cost(c, need)
    return est if want else (0.0 if est > 0 else 1.0)


def assignment_cost(c: np.ndarray, need: int) -> float:
    """Sum of the ``need`` cheapest pairs of a minimum-cost assignment of rows to distinct columns of ``c``
    (inf where no pair can hold); inf when fewer than ``need`` pairs can."""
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
        view = dataclasses.replace(view, pending=pending(task, view))   # the memo does not read pending
    if view.movers is None and _has_nextto(task):
        view = dataclasses.replace(view, movers=movers(task, view))
    return cost(task.goal, view, task)


@functools.lru_cache(maxsize=256)
def _has_nextto(task) -> bool:
    return any(atom.pred == "nextto" and pol for atom, pol in atoms_with_polarity(task.goal))


#: placement relations that hold both ways (mjx_world.relations): either side can move to make them
SYMMETRIC = frozenset({"nextto", "touching"})


def movers(task, view: StateView) -> frozenset[int]:
    """Movable objects a goal requirement (:func:`bench.planner.tables.goal_requirements`) of placement
    relations only still has to place: none of its alternatives holds (the pencil box not yet on the checkout:
    the pencil put next to it now would be cleared by that move). A requirement of symmetric relations only
    (``nextto``) moves its object only where no partner can come to it instead (:func:`_anchored`: each is
    fixed or has a placement of its own to reach): the bowl can be put next to the plate, so the plate is no
    mover and the water bottle next to it stays (serving_food_at_a_homeless_shelter); the fork must go to the
    plate that goes onto the mat, so the teaspoon next to the fork is to be redone."""
    out = set()
    anchored = _anchored(task)
    for xs, alts in tables.goal_requirements(task):
        if not all(p in PLACEMENT and p in predicates.BINARY_SLOT and ys for p, ys in alts):
            continue
        if all(p in SYMMETRIC for p, _ys in alts) and any(
                y not in anchored and view.present[y] for _p, ys in alts for y in ys):
            continue        # a partner can come (that is its own move, not this object's)
        out |= {int(x) for x in xs if view.present[x] and not task.is_fixed[x] and not any(
            view.binary[predicates.BINARY_SLOT[p], x, list(ys)].any() for p, ys in alts)}
    return frozenset(out)


@functools.lru_cache(maxsize=256)
def _anchored(task) -> frozenset[int]:
    """Objects that cannot be the side that moves to satisfy another's symmetric goal relation: fixed ones, and
    those with a goal requirement of placements only that is not all symmetric (the plate that must be on the
    place mat: put next to the fork instead, it leaves the mat)."""
    out = {int(x) for x in np.flatnonzero(np.asarray(task.is_fixed, bool))}
    for xs, alts in tables.goal_requirements(task):
        if all(p in PLACEMENT and ys for p, ys in alts) and not all(p in SYMMETRIC for p, _ys in alts):
            out |= {int(x) for x in xs}
    return frozenset(out)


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
    """``x`` is where ``s`` acts on it (:func:`_exposed`)."""
    return bool(_exposed(th, view, s)[x])


def _exposed(th, view: StateView, s: int) -> np.ndarray:
    """bool[O]: the objects ``s`` acts on where it is active: inside it (or also on it, without
    ``needs_inside``), directly or through one holder they are in or on (thermal.settle's exposure test,
    activity aside); kept in the view's memo."""
    key = ("exposed", s)
    if key not in view.memo:
        inside, ontop = view.binary[predicates.BINARY_SLOT["inside"]], view.binary[predicates.BINARY_SLOT["ontop"]]
        rel = inside[:, s] if th.needs_inside[s] else inside[:, s] | ontop[:, s]
        view.memo[key] = rel | ((inside | ontop) & rel[None, :]).any(axis=1)
    return view.memo[key]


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
    th = tables.thermal(task)
    best = float("inf")
    for s in np.flatnonzero(th.source & view.present):
        if s == x or not _suits(th, pred, x, s, want):
            continue
        there = _at_source(th, view, x, s)
        # the placement the goal already asks for (the food into its box, the box into the fridge) exposes it:
        # that placement is counted by its own atom
        on_the_way = not there and want and _destination_at_source(task, th, view, x, s)
        move = _put(view, x, bool(there or on_the_way))
        best = min(best, move + _activation_cost(th, view, s, not there))
    return best if np.isfinite(best) else 1.0


def _destination_at_source(task, th, view: StateView, x: int, s: int) -> bool:
    """Some goal destination ``d`` of ``x`` (``inside`` / ``ontop`` ``x d``, :func:`goal_requirements`) is, or
    by its own goal will be, where ``s`` acts on what it holds: ``d`` directly in ``s`` (or on it, for a source
    with a heating element)."""
    rels = ("inside",) if th.needs_inside[s] else ("inside", "ontop")
    places = tables.goal_places(task)
    for d in tables.goal_destinations(task).get(x, ()):
        if d == s or not view.present[d]:
            continue
        if any(view.binary[predicates.BINARY_SLOT[r], d, s] or (r, s) in places.get(d, ()) for r in rels):
            return True
    return False


# ------------------------------------------------------------------------------------------ relations to redo
def pending(task, view: StateView) -> frozenset[int]:
    """Objects whose goal relations (inside / ontop / ... them as first argument) cannot stay as they are:

    * an object with a thermal goal it lacks, which is not where a suitable source acts on it: it must make the
      detour to the source and come back;
    * where a grasp leaves contents behind (``view.carry`` False: the omnigibson profile), the contents of an
      object that must still move itself (its own positive placement goal does not hold): taking the box to
      the fridge empties it, so filling it first is wasted.
    """
    th = tables.thermal(task)
    out: set[int] = set()
    for xs, alts in tables.goal_requirements(task):
        if len(alts) != 1 or alts[0][0] not in THERMAL_PREDS:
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
        for xs, alts in tables.goal_requirements(task):
            if all(p in PLACEMENT and p in predicates.BINARY_SLOT and ys for p, ys in alts):
                movers |= {int(x) for x in xs if view.present[x] and not task.is_fixed[x] and not any(
                    view.binary[predicates.BINARY_SLOT[p], x, list(ys)].any() for p, ys in alts)}
        for m in movers:
            out |= {int(c) for c in np.flatnonzero((inside[:, m] | ontop[:, m]) & view.present)}
    return frozenset(out)


