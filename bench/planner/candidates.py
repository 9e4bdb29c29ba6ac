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
from mjx_world.transitions import KIND_CUT, KIND_HEAT

from . import tables
from .view import (NEEDS_HAND_TOOL, PARTICLE_PREDS, STATE_PRIMS, SURFACE_PREDS, THERMAL_PREDS, as_view,
                   domain, holdings)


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
    for expr in tables.quantifiers(task.goal):
        types = (expr.type,) if isinstance(expr, Quant) else (expr.type1, expr.type2)
        for t in types:
            rel.update(domain(task, t, view))
    rel = {o for o in rel | _supports(view, rel) if view.present[o] and not task.is_agent[o]}
    return rel, preds


def _supports(view, objs) -> set[int]:
    """What the objects ``objs`` are inside or on top of in ``view`` (a closed fridge to open, a shelf)."""
    support = [predicates.BINARY_SLOT[p] for p in ("inside", "ontop")]
    return {int(b) for o in objs for p in support for b in np.flatnonzero(view.binary[p, o])}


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


def _elsewhere(task, state, rel: set[int]) -> set[int]:
    """Where an object the goal takes off something (``not ontop ?turf ?lawn``) can go: the present ground
    (:data:`mjx_world.statics.GROUND_CATEGORIES`) the goal does not already name. RELEASE drops the held object
    on the first ground of the agent's room, which may be the very lawn or driveway it came from; a
    PLACE_ON_TOP onto another ground (the garden's floor) is the way off it."""
    floor = np.asarray(statics_from_task(task).floor, bool)
    view = as_view(state)
    off_ground = False     # a negated ontop whose support is ground (elsewhere RELEASE is the way off)
    for atom, pol in atoms_with_polarity(task.goal):
        if not pol and atom.pred == "ontop" and len(atom.args) == 2:
            b = atom.args[1]
            ys = [b.slot] if isinstance(b, Const) else domain(task, tables.var_types(task.goal).get(b.name, ""), view)
            off_ground |= any(y < floor.shape[0] and floor[y] for y in ys)
    if not off_ground:
        return set()
    present = np.asarray(state.present, bool)
    return {int(o) for o in np.flatnonzero(floor & present[: floor.shape[0]]) if o not in rel}


def _splitters(task, state, rel: set[int]) -> list[int]:
    """Movable fillable objects outside ``rel`` that a goal system held only in limited amounts may be poured
    into and out of again: a bucket of fertilizer empties into the first pot plant it covers (a filled source
    pours all of it into what is at least its size, :mod:`mjx_world.quantity`), but keeps it poured into a
    smaller beaker, which then covers the next one; a jar filled with coffee it does not yet ``contain`` gets
    that from a bowl it was poured into. Only for a system the goal wants poured (positive ``covered`` /
    ``filled`` / ``contains``) that nothing present makes, applies or is a source of."""
    systems = {atom.args[1].slot for atom, pol in atoms_with_polarity(task.goal)
               if pol and atom.pred in ("covered", "filled", "contains") and len(atom.args) == 2
               and isinstance(atom.args[1], Const)}
    if not systems:
        return []
    present = np.asarray(state.present, bool)
    pt = tables.particles(task)
    insource = np.asarray(state.binary, bool)[predicates.BINARY_SLOT["insource"]]
    unlimited = (np.asarray(pt.makes) | np.asarray(pt.applies) | insource) & present[:, None]
    holding = holdings(state) & present[:, None]
    bigger = np.asarray(statics_from_task(task).quantity.bigger, bool)
    view = as_view(state)
    types = tables.var_types(task.goal)
    short = []      # systems with more objects to pour into than the others that hold some (limited amounts)
    for s in systems:
        if unlimited[:, s].any():
            continue
        targets = set()
        for atom, pol in atoms_with_polarity(task.goal):
            if pol and atom.pred in ("covered", "filled", "contains") and len(atom.args) == 2 and \
                    isinstance(atom.args[1], Const) and atom.args[1].slot == s:
                a = atom.args[0]
                targets |= {a.slot} if isinstance(a, Const) else set(domain(task, types.get(a.name, ""), view))
        others = set(np.flatnonzero(holding[:, s]).tolist()) - targets
        # a holder bigger than every target keeps its filling poured into each (a casserole for the plates)
        keeps = any(all(bigger[h, t] for t in targets) for h in others)
        if len(targets) > len(others) and not keeps:
            short.append(s)
    if not short:
        return []
    fillable = np.asarray(task.abilities.get("fillable", np.zeros(task.capacity, bool)), bool)
    cands = [o for o in range(task.n_objects) if present[o] and fillable[o] and o not in rel
             and not task.is_fixed[o] and not task.is_agent[o] and not task.is_substance[o]]
    if not cands:
        return []
    # one is enough (it is filled again and again), and every further one multiplies the states a plateau holds:
    # the first that a limited holder keeps its filling poured into (bigger than it), else the first
    held = holding[:, short].any(axis=1)
    keeps = [o for o in cands if bigger[held, o].any()]
    return (keeps or cands)[:1]


def _cut_targets(task) -> np.ndarray | None:
    """bool[O]: what a CUT can be of use on where the goal reads no ``sliced`` / ``diced``: an input of a cut
    rule (its pieces or halves, :mod:`mjx_world.transitions`), or of a rule that needs its input sliced. Cutting
    anything else only marks it sliced, which nothing reads (a prawn of the seafood stew cut in its box: every
    such cut is a new state of equal cost, and a recipe's plateau multiplies them). ``None`` where no rule
    exists (CUT is then the goal's own business)."""
    ts = tables.transitions(task)
    rows = np.asarray(ts.kind) != 0
    if not rows.any():
        return None
    inp = np.asarray(ts.inp, bool)
    out = inp[np.asarray(ts.kind) == KIND_CUT][:, 0].any(axis=0)
    cut_state = np.asarray(ts.inp_req)[..., [predicates.UNARY_SLOT[p] for p in ("sliced", "diced")
                                             if p in predicates.UNARY_SLOT]].any(axis=-1)    # [R, G]
    out |= (inp & (cut_state & rows[:, None])[:, :, None]).any(axis=(0, 1))
    return out


def _soaked_by_pour(task, state) -> list[int]:
    """Objects a positive ``saturated ?x ?s`` goal atom names whose ``s`` a POUR onto them soaks up: a POUR
    onto a particle remover of ``s`` saturates it as a held tool would be (``mjx_world.effects``' POUR: the pot
    plant watered from the can). SOAK_UNDER / SOAK_INSIDE only ever soak the held tool, so a fixed pot plant is
    saturated only by pouring onto it."""
    support = np.asarray(tables.particles(task).support, bool)
    present = np.asarray(state.present, bool)
    view = as_view(state)
    types = tables.var_types(task.goal)
    out: set[int] = set()
    for atom, pol in atoms_with_polarity(task.goal):
        if not (pol and atom.pred == "saturated" and len(atom.args) == 2 and isinstance(atom.args[1], Const)):
            continue
        a, s = atom.args[0], atom.args[1].slot
        xs = [a.slot] if isinstance(a, Const) else domain(task, types.get(a.name, ""), view)
        out |= {int(x) for x in xs if present[x] and support[x, s]}
    return sorted(out)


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
    soaked = _soaked_by_pour(task, state) if "saturated" in preds and "POUR" in IMPLEMENTED[profile] else []
    if soaked:
        extra = sorted(set(extra) | {"POUR"})      # a held holder of the system poured onto what soaks it up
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
        # a system input from a source that runs only switched on (water from a sink into the ice tray)
        pt = tables.particles(task)
        sys_in = (ts.inp[rows] & ts.inp_sys[rows][:, :, None]).any(axis=(0, 1))
        runs = (np.asarray(pt.makes_needs_toggle, bool) & sys_in[None, :]).any(axis=1) & present
        steps_toggle += [("TOGGLE_ON", int(o)) for o in np.flatnonzero(runs) if toggleable[o]]
        rel = rel | {int(o) for o in np.flatnonzero(runs)}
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
    away = _elsewhere(task, state, rel)
    if away:
        targets["PLACE_ON_TOP"] = targets.get("PLACE_ON_TOP", []) + sorted(away)
        places = sorted(set(places) | {"PLACE_ON_TOP"})
    targets["POUR"] = [o for o in sorted(rel) if fillable[o] or "covered" in preds or o in soaked]
    if "POUR" in extra and "real" not in preds:      # a recipe's inputs are the heuristic's own business
        split = _splitters(task, state, rel)
        movable = sorted(set(movable) | set(split))
        targets["POUR"] += split
    if "CUT" in extra and not ({"sliced", "diced"} & preds):
        cuts = _cut_targets(task)
        if cuts is not None:
            targets["CUT"] = [o for o in sorted(rel) if cuts[o]]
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

