"""The candidate steps of a task: which (primitive, object) pairs the search tries at all.

Relevance pruning: only objects the goal mentions (constants and quantifier domains) and the containers /
supports they start in are acted on, widened by what the goal's predicates need (tools, sources, vessels,
heat sources, machines); only the placement primitives that can change a goal predicate
(``mjx_world.coverage.PRIMITIVE_EFFECTS``) are tried, plus RELEASE to free the hand. PLACE_ON_TOP only goes
onto what can be a support of the plan (:func:`supports_for`): a goal's second argument, fixed furniture, a
container or vessel, a heat source, or what holds something at the start; never onto a prawn or a knife
that nothing in the goal stands on."""
from __future__ import annotations

import numpy as np

from mjx_world import predicates
from mjx_world.bddl_io import And, Atom, Const, Imply, Not, Or, Pairs, Quant, atoms_with_polarity
from mjx_world.coverage import PRIMITIVE_EFFECTS
from mjx_world.statics import statics_from_task
from mjx_world.profiles import IMPLEMENTED, as_profile
from mjx_world.transitions import KIND_HEAT

from . import tables
from .view import NEEDS_HAND_TOOL, PARTICLE_PREDS, STATE_PRIMS, SURFACE_PREDS, THERMAL_PREDS, as_view, domain, holdings


#: placements that expose a vessel to a heat source with a heating element
_ON_SOURCE = frozenset({"PLACE_ON_TOP", "PLACE_NEAR_HEATING_ELEMENT"})


def _relevant(task, state) -> tuple[set[int], set[str]]:
    """Objects the goal mentions (constants, quantifier domains) plus their initial containers/supports, and
    the goal's predicates (polarity ignored)."""
    view = as_view(state)
    rel: set[int] = set()
    preds: set[str] = set()
    for atom, _pol in atoms_with_polarity(task.goal):
        preds.add(atom.pred)
        rel.update(a.slot for a in atom.args if isinstance(a, Const))
    for expr in _quantifiers(task.goal):
        types = (expr.type,) if isinstance(expr, Quant) else (expr.type1, expr.type2)
        for t in types:
            rel.update(domain(task, t, view))
    rel = {o for o in rel | _supports(view, rel) if view.present[o] and not task.is_agent[o]}
    return rel, preds


def _supports(view, objs) -> set[int]:
    """What the objects ``objs`` are inside or on top of in ``view`` (a closed fridge to open, a shelf)."""
    support = [predicates.BINARY_SLOT[p] for p in ("inside", "ontop")]
    return {int(b) for o in objs for p in support for b in np.flatnonzero(view.binary[p, o])}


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


def _second_args(expr, types: dict, task, view) -> set[int]:
    """Slots any binary goal atom has as its second argument (a constant, or the domain of a quantified
    variable)."""
    out: set[int] = set()
    if isinstance(expr, Atom) and len(expr.args) == 2:
        a = expr.args[1]
        if isinstance(a, Const):
            out.add(a.slot)
        elif a.name in types:
            out.update(domain(task, types[a.name], view))
    elif isinstance(expr, Quant):
        out |= _second_args(expr.body, {**types, expr.var: expr.type}, task, view)
    elif isinstance(expr, Pairs):
        out |= _second_args(expr.body, {**types, expr.var1: expr.type1, expr.var2: expr.type2}, task, view)
    elif isinstance(expr, Not):
        out |= _second_args(expr.child, types, task, view)
    elif isinstance(expr, (And, Or)):
        for c in expr.children:
            out |= _second_args(c, types, task, view)
    elif isinstance(expr, Imply):
        out |= _second_args(expr.antecedent, types, task, view) | _second_args(expr.consequent, types, task, view)
    return out


def supports_for(task, state) -> np.ndarray:
    """bool[O]: what PLACE_ON_TOP may put the held object onto: a second argument of a goal atom, fixed
    furniture, a container or vessel (bddl container / fillable), a heat source, or what something is on or in
    at the start. The rest (a prawn, a knife, a salt shaker) is a support no step of the plan needs."""
    view = as_view(state)
    cap = int(task.capacity)
    none = np.zeros(cap, bool)
    out = np.asarray(task.is_fixed, bool)[:cap].copy()
    out |= np.asarray(task.abilities.get("fillable", none), bool)[:cap]
    out |= np.asarray(statics_from_task(task).receptacle, bool)[:cap]
    out |= np.asarray(tables.thermal(task).source, bool)[:cap]
    support = [predicates.BINARY_SLOT[p] for p in ("inside", "ontop", "under", "overlaid", "draped", "attached")]
    out |= view.binary[support].any(axis=(0, 1))[:cap]
    out[list(_second_args(task.goal, {}, task, view))] = True
    return out


def _establishers(preds: set[str]) -> set[str]:
    """Placement primitives whose effects (``mjx_world.coverage.PRIMITIVE_EFFECTS``, the world's own table of
    what each primitive can change) touch one of the goal's predicates: PLACE_ON_TOP for overlaid, draped,
    attached and touching too."""
    return {q for q, effs in PRIMITIVE_EFFECTS.items() if q.startswith("PLACE_") and any(p in preds for p, _ in effs)}


def _sheds_goal(task, state) -> bool:
    """The goal has a negative ``covered`` atom and a present system falls off what is turned over (FLIP under
    ``strict``: :func:`mjx_world.particles.shedding`)."""
    if not any(atom.pred == "covered" and not pol for atom, pol in atoms_with_polarity(task.goal)):
        return False
    return bool((np.asarray(tables.particles(task).sheds, bool) & np.asarray(state.present, bool)).any())


def candidate_steps(task, profile: str, state) -> list[tuple[str, int]]:
    """Every (primitive, slot) the search may apply (slot -1: no argument); which succeed in a given state is
    the world's business."""
    rel, preds = _relevant(task, state)
    none = np.zeros(task.capacity, bool)
    openable = task.abilities.get("openable", none)
    movable = sorted(o for o in rel if not task.is_fixed[o] and not task.is_substance[o])
    if any(q in NEEDS_HAND_TOOL for p in preds for q in STATE_PRIMS.get(p, ())):
        present = np.asarray(state.present, bool)
        movable += [o for o in range(task.n_objects) if present[o] and not task.is_fixed[o]
                    and not task.is_agent[o] and not task.is_substance[o] and o not in rel]
    place_for = as_profile(profile).place_for
    places = sorted({place_for[p] for p in preds if p in place_for} | _establishers(preds))
    near_only: set[int] | None = None   # where a recipe's heat rule alone adds PLACE_ON_TOP / NEAR: its sources
    extra = sorted({q for p in preds for q in STATE_PRIMS.get(p, ()) if q not in ("OPEN", "CLOSE")
                    and q in IMPLEMENTED[profile]})
    toggleable = task.abilities.get("toggleable", none)
    steps_toggle: list[tuple[str, int]] = []
    to_open: set[int] = set()   # containers opened (and closed) only to take something out
    if preds & PARTICLE_PREDS:
        # cleaning: the tool may first have to be soaked (a cleaner from a bottle, water from a sink that must be
        # on) and a vacuum switched on; pouring needs something that holds the system, or a container filled
        # in a running sink; so sources, filled containers and toggleable tools join the search
        present = np.asarray(state.present, bool)
        pt = tables.particles(task)
        holders = holdings(state).any(axis=1)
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
        if preds & SURFACE_PREDS:
            # wiping and soaking only change covered / saturated: a goal of filled / contains alone (pouring,
            # a recipe's product in its pot) never needs them, and they are half the candidates of a full hand
            extra = sorted(set(extra) | {"WIPE", "SOAK_UNDER", "SOAK_INSIDE"})
        tools = [o for o in movable if task.abilities.get("particleRemover", none)[o]]
        steps_toggle += [("TOGGLE_ON", o) for o in sorted(rel | set(tools)) if toggleable[o]]
        # a sponge or a soap bottle in a closed cabinet: the cabinet must be opened first
        to_open |= {o for o in _supports(as_view(state), set(tools) | set(held_ok)) if openable[o]} - rel
    if preds & THERMAL_PREDS:
        # heating / cooling happens where a source acts: on its burner or inside it, switched on / closed
        sources = np.asarray(tables.thermal(task).source) & np.asarray(state.present, bool)
        rel = rel | {int(o) for o in np.flatnonzero(sources)}
        places = sorted(set(places) | {"PLACE_ON_TOP", "PLACE_INSIDE", "PLACE_NEAR_HEATING_ELEMENT"})
        steps_toggle += [(p, o) for o in np.flatnonzero(sources) for p in ("TOGGLE_ON", "TOGGLE_OFF") if toggleable[o]]
    if "real" in preds:
        # transition rules: inputs go into a vessel (or are cut with a slicer), which is then toggled on,
        # heated or stirred; systems are poured in
        ts = tables.transitions(task)
        present = np.asarray(state.present, bool)
        rows = ts.kind != 0
        inputs = ts.inp[rows].any(axis=(0, 1)) & present
        vessels = ts.vessel[rows].any(axis=0) & present
        tools = (np.asarray(task.abilities.get("slicer", none), bool) | np.asarray(ts.mixing_tool, bool)) & present
        holders = (holdings(state) & ts.inp[rows].any(axis=(0, 1))[None, :]).any(axis=1)
        new = {int(o) for o in np.flatnonzero(inputs | vessels | tools | (holders & present))
               if not task.is_substance[o] and not task.is_agent[o]}
        # and where they are: the inputs in a closed fridge need it opened
        rel = rel | new | {o for o in _supports(as_view(state), new) if present[o] and not task.is_agent[o]}
        movable = sorted(set(movable) | {o for o in new if not task.is_fixed[o]})
        places = sorted(set(places) | {"PLACE_INSIDE"})
        extra = sorted(set(extra) | ({"CUT", "POUR"} & IMPLEMENTED[profile]))
        steps_toggle += [("TOGGLE_ON", o) for o in np.flatnonzero(vessels) if toggleable[o]]
        if (ts.kind == KIND_HEAT).any():
            sources = np.asarray(tables.thermal(task).source) & present
            rel = rel | {int(o) for o in np.flatnonzero(sources)}
            near_only = {int(o) for o in np.flatnonzero(sources)} if not set(places) & _ON_SOURCE else None
            places = sorted(set(places) | _ON_SOURCE)
            steps_toggle += [("TOGGLE_ON", o) for o in np.flatnonzero(sources) if toggleable[o]]
    # FLIP only empties (and unloads) its target: no positive filled / contains needs it; POUR onto what is not
    # fillable only covers it
    emptied = {atom.pred for atom, pol in atoms_with_polarity(task.goal) if not pol} & {"filled", "contains"}
    fillable = task.abilities.get("fillable", none)
    support = supports_for(task, state)
    targets = {p: [o for o in sorted(rel) if (near_only is None or p not in _ON_SOURCE or o in near_only)
                   and (p != "PLACE_ON_TOP" or support[o])] for p in places}
    targets["POUR"] = [o for o in sorted(rel) if fillable[o] or "covered" in preds]
    targets["FLIP"] = sorted(rel) if emptied else []
    if "FLIP" in IMPLEMENTED[profile] and _sheds_goal(task, state):
        # turning an object over sheds what lies on it (breadcrumbs: mjx_world.particles.shedding)
        extra = sorted(set(extra) | {"FLIP"})
        targets["FLIP"] = sorted(set(targets["FLIP"]) | {o for o in movable if o in rel})
    steps: list[tuple[str, int]] = [("GRASP", o) for o in movable]
    steps += [(p, o) for p in places for o in targets[p]]
    steps += [(p, o) for o in sorted(rel | to_open) if openable[o] for p in ("OPEN", "CLOSE")]
    steps += [(p, o) for p in extra for o in targets.get(p, sorted(rel))]
    steps += steps_toggle
    steps.append(("RELEASE", -1))
    return list(dict.fromkeys(steps))

