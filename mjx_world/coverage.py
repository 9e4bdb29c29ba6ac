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
``kept_out`` (activity -> its reasons), ``ruled_out`` (those bddl's own definitions rule out: activity ->
[[reason, the definition that decides it], ...], :data:`BDDL_DEFINITIONS`), ``world_limits`` (the others:
activity -> the reasons that are limits of the symbolic world), ``target_relational`` (goals that use only
the ten relational/open/toggle predicates) and, for every named subset the caller passes to :func:`report`
(e.g. ``thesis15``, Table 9 of the thesis: ``bench.thesis.tasks.THESIS15_ACTIVITIES``), its runnable count.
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

from mjx_world import bddl_io
from mjx_world.goal import UnsupportedPredicate, compile_goal
from mjx_world.state import empty_state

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
    "running particle sources": (("filled", True), ("contains", True)),
    "transition rules": (("real", True), ("real", False)),
    "washers and dryers": (("covered", False), ("covered", True), ("saturated", True), ("saturated", False)),
}


def changeable(profile: str) -> frozenset[tuple[str, bool]]:
    """(predicate, value) pairs the primitives ``profile`` implements, or a transition, can produce."""
    from mjx_world import profiles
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


def _atoms_with_domains(expr, task, env=None, positive=True):
    """Yield (atom, polarity, per-argument slot lists): a constant's slot, a variable's quantifier domain."""
    env = env or {}
    if isinstance(expr, bddl_io.Atom):
        yield expr, positive, [[a.slot] if isinstance(a, bddl_io.Const) else env.get(a.name, []) for a in expr.args]
    elif isinstance(expr, bddl_io.Not):
        yield from _atoms_with_domains(expr.child, task, env, not positive)
    elif isinstance(expr, (bddl_io.And, bddl_io.Or)):
        for c in expr.children:
            yield from _atoms_with_domains(c, task, env, positive)
    elif isinstance(expr, bddl_io.Imply):
        yield from _atoms_with_domains(expr.antecedent, task, env, not positive)
        yield from _atoms_with_domains(expr.consequent, task, env, positive)
    elif isinstance(expr, bddl_io.Quant):
        inner = {**env, expr.var: [int(i) for i in np.flatnonzero(task.domain(expr.type))]}
        yield from _atoms_with_domains(expr.body, task, inner, positive)
        if expr.kind == "forn":
            yield from _atoms_with_domains(expr.body, task, inner, not positive)
    elif isinstance(expr, bddl_io.Pairs):
        inner = {**env, expr.var1: [int(i) for i in np.flatnonzero(task.domain(expr.type1))],
                 expr.var2: [int(i) for i in np.flatnonzero(task.domain(expr.type2))]}
        yield from _atoms_with_domains(expr.body, task, inner, positive)


def _init_holdings(task) -> dict[str, np.ndarray]:
    """bool[holder, system] per particle relation (contains, filled, insource): the init's positive literals."""
    o = task.capacity
    out = {p: np.zeros((o, o), bool) for p in ("contains", "filled", "insource")}
    for lit in task.init:
        if lit.positive and lit.pred in out and len(lit.args) == 2:
            out[lit.pred][lit.args[0], lit.args[1]] = True
    return out


def particle_reasons(task, profile: str = "strict") -> list[str]:
    """Why the task's own objects cannot clean / soak what its goal asks (empty if they can): every system a
    goal says must stop covering something needs a tool of the task that removes it, and a cleaner it must
    be soaked in first needs a bottle, container or source of the task that holds it; every system a goal
    says must saturate a tool needs that tool to take it up and a holder of it. A static check on bddl's
    ability parameters (:mod:`mjx_world.particles`) and the init; the planner checks real plans."""
    from mjx_world.particles import tables_from_task
    pt = tables_from_task(task)
    o = task.capacity
    # holder x system: a fillable container that contains / is filled with it in the init (SOAK_INSIDE), or a
    # particle source of it (SOAK_UNDER); an atomizer that is "insource" of a spray is a particle *applier*,
    # which soaks a tool held in front of it in ``strict`` only (OmniGibson's _soak_under takes sources)
    from mjx_world import profiles
    none = np.zeros(o, bool)
    sprayers = any(c == "source_or_applier" for c, _ in profiles.semantics(profile, "SOAK_UNDER").checks)
    can_hold = {"contains": task.abilities.get("fillable", none), "filled": task.abilities.get("fillable", none),
                "insource": task.abilities.get("particleSource", none) | (pt.applier if sprayers else none)}
    holds = np.any([pairs & can_hold[p][:, None] for p, pairs in _init_holdings(task).items()], axis=0)
    gives = pt.makes | (pt.applies if sprayers else np.zeros_like(pt.applies))
    available = (holds | gives).any(axis=0)                          # systems some object can give a tool
    tools = np.flatnonzero(pt.support.any(axis=1))

    def soakable(t, k):                                               # tool t can take up system k
        return available[k] and pt.support[t, k] and not pt.needs_sat[t, k]

    def can_remove(t, s):
        return pt.support[t, s] and (not pt.needs_sat[t, s]
                                     or any(soakable(t, k) for k in np.flatnonzero(pt.sat_with[s])))

    # a washer lifts what it lists, with a cleaner in it: poured in (strict) or already there
    washers = np.flatnonzero(pt.washer)
    in_washer = holds[washers].any(axis=0) if washers.size else np.zeros(o, bool)
    cleaners = in_washer | (available if "POUR" in profiles.IMPLEMENTED[profile] else np.zeros(o, bool))

    def washable(s):
        return bool(washers.size) and pt.wash_removes[s] and (not pt.wash_needs[s].any()
                                                              or bool((pt.wash_needs[s] & cleaners).any()))

    out = []
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        if atom.pred == "covered" and not pol and len(doms) == 2:
            for s in doms[1]:
                if not any(can_remove(t, s) for t in tools) and not washable(s):
                    out.append(f"no tool of the task removes {task.synsets[s]}")
        elif atom.pred == "saturated" and not pol and len(doms) == 2:
            if not pt.dryer.any():
                out.append("nothing of the task dries " + ", ".join(task.synsets[x] for x in doms[0]))
        elif atom.pred == "saturated" and pol and len(doms) == 2:
            for s in doms[1]:
                if not any(soakable(t, s) for t in doms[0]):
                    out.append(f"nothing of the task soaks a tool with {task.synsets[s]}")
    return out


def pour_reasons(task, profile: str = "strict") -> list[str]:
    """Why the task's own objects cannot give its goal the ``contains`` / ``filled`` / ``covered`` it asks
    (empty if they can): a static check on the init and bddl's abilities (:mod:`mjx_world.particles`).

    A system reaches a container by POUR (``strict``) from something graspable that holds it (contains /
    filled / insource in the init, or a source / applier ability; filling needs one that is filled with it or
    makes it), or from a particle source that produces it (a sink: the container is put in it, or a graspable
    container is filled there and poured). A system covers an object only by POUR onto it."""
    from mjx_world import profiles
    from mjx_world.particles import tables_from_task
    pt = tables_from_task(task)
    o = task.capacity
    none = np.zeros(o, bool)
    fillable = np.asarray(task.abilities.get("fillable", none), bool)
    graspable = ~np.asarray(task.is_fixed, bool)[:o] & ~np.asarray(task.is_agent, bool)[:o] & task.task_mask
    init = _init_holdings(task)
    holds = pt.makes | pt.applies | init["contains"] | init["filled"] | init["insource"]   # holder x system
    fills = pt.makes | init["filled"]
    rule_holds, rule_fills = _rule_holders(task, fillable & graspable, (fills | init["insource"]).any(axis=0))
    holds |= rule_holds                                            # what transition rules make, where
    fills = fills | rule_fills
    sources = pt.makes.any(axis=0)                                 # systems some running source produces
    pour = "POUR" in profiles.IMPLEMENTED[profile]
    carrier = pour and bool((graspable & fillable).any())          # fill something in the sink, pour it on
    out = []
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        if not pol or atom.pred not in ("contains", "filled", "covered") or len(doms) != 2:
            continue
        for x in doms[0]:
            for s in doms[1]:
                via_pour = pour and bool(((fills if atom.pred == "filled" else holds)[:, s] & graspable).any())
                if atom.pred == "covered":
                    if not (via_pour or (sources[s] and carrier)):
                        out.append(f"nothing of the task pours {task.synsets[s]}")
                elif not fillable[x]:
                    out.append(f"{task.synsets[x]} is not fillable")
                elif not (via_pour or (sources[s] and (graspable[x] or carrier))
                          or (rule_fills if atom.pred == "filled" else rule_holds)[x, s]):
                    if atom.pred == "filled" and rule_holds[:, s].any():     # made, but no quantity fills
                        out.append(f"the world does not fill {task.synsets[x]} with {task.synsets[s]} made by "
                                   f"a recipe from objects")
                    else:
                        out.append(f"nothing of the task {'fills' if atom.pred == 'filled' else 'gives'} "
                                   f"{task.synsets[x]} with {task.synsets[s]}")
    return out


def empty_reasons(task, profile: str = "strict") -> list[str]:
    """Why the task cannot empty what its goal says must stop containing / being filled with a system it
    holds in the init (empty if it can): FLIP (turning it over, ``strict``) empties a graspable holder; POUR
    keeps what it pours (no amounts)."""
    from mjx_world import profiles
    o = task.capacity
    graspable = ~np.asarray(task.is_fixed, bool)[:o] & ~np.asarray(task.is_agent, bool)[:o] & task.task_mask
    init = _init_holdings(task)
    held = init["contains"] | init["filled"]
    can = "FLIP" in profiles.IMPLEMENTED[profile]
    out = []
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        if pol or atom.pred not in ("contains", "filled") or len(doms) != 2:
            continue
        for x in doms[0]:
            if any(held[x, s] for s in doms[1]) and not (can and graspable[x]):
                out.append(f"nothing of the task empties {task.synsets[x]}")
    return out


def _rule_holders(task, carriers, filling) -> tuple[np.ndarray, np.ndarray]:
    """bool[holder, system] twice: the systems the task's transition rules make, in their vessels (a
    blender's smoothie) or, for a cut, in a container the object can be cut in (``carriers``); and those that
    fill their vessel, because an input system can fill it (``filling``: bool[system], what something of the
    task is filled with or produces; water boiled in a full kettle)."""
    from mjx_world import transitions as TR
    o = task.capacity
    out, fill = np.zeros((o, o), bool), np.zeros((o, o), bool)
    try:
        ts = TR.tables_from_task(task)
    except ValueError:              # rules that do not fit: transition_reasons says so
        return out, fill
    for r in np.flatnonzero(ts.kind != TR.KIND_NONE):
        where = carriers if ts.kind[r] == TR.KIND_CUT else ts.vessel[r]
        made = where[:, None] & ts.out_sys[r][None, :]
        out |= made
        sys_in = (ts.inp[r] & (ts.inp_used[r] & ts.inp_sys[r])[:, None]).any(axis=0)
        if ts.kind[r] != TR.KIND_CUT and (sys_in & filling).any():
            fill |= made
    return out, fill


def transition_reasons(task) -> list[str]:
    """Why the task's transition rules (:mod:`mjx_world.transitions`) cannot make what its goal asks to be
    ``real`` (empty if they can): a future object or system needs a rule that makes it, a cutting rule a
    slicer of the task, a mixing rule a mixing tool."""
    from mjx_world import transitions as TR
    try:
        ts = TR.tables_from_task(task)
    except ValueError as e:
        return [f"transition rules: {e}"]
    o = task.capacity
    future = np.zeros(o, bool)
    for lit in task.init:
        if lit.positive and lit.pred == "future":
            future[lit.args[0]] = True
    slicer = np.asarray(task.abilities.get("slicer", np.zeros(o, bool)), bool) & ~np.asarray(task.is_fixed, bool)[:o]
    can_fire = np.array([(k == TR.KIND_CUT and slicer.any()) or (k == TR.KIND_MIX and ts.mixing_tool.any())
                         or k in (TR.KIND_MACHINE, TR.KIND_HEAT) for k in ts.kind])
    # a recipe needs as many objects of each input as it counts (two raw eggs: a task with one cannot), each
    # there from the start or made by a recipe that can run (cookie dough, then cookies): a fixpoint
    avail = np.zeros(o, bool)
    avail[: len(task.synsets)] = [bool(x) for x in task.synsets]
    avail &= ~future
    usable = np.zeros(len(ts.kind), bool)
    for _ in range(TR.MAX_HIDDEN_DEPTH + 2):
        usable = can_fire & np.array([all((ts.inp[r, g] & avail).sum() >= (1 if ts.inp_sys[r, g] else ts.count[r, g])
                                          for g in np.flatnonzero(ts.inp_used[r])) for r in range(len(ts.kind))])
        avail = avail | ((ts.out_obj.any(axis=1) | ts.out_sys) & usable[:, None]).any(axis=0)
    makes = ((ts.out_obj.any(axis=1) | ts.out_sys) & usable[:, None]).any(axis=0)
    used = (ts.inp.any(axis=1) & usable[:, None]).any(axis=0)
    out = []
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        if atom.pred != "real" or len(doms) != 1:
            continue
        for x in doms[0]:
            if pol and future[x] and not makes[x]:
                out.append(f"no transition rule of the task makes {task.synsets[x]}")
            elif not pol and not future[x] and not used[x]:
                out.append(f"no transition rule of the task uses up {task.synsets[x]}")
    return out


def thermal_reasons(task) -> list[str]:
    """Why the task's own heat sources and sinks cannot give its goal objects the hot / cooked / frozen state
    the goal asks (empty if they can): cooking needs a source at or above the object's cook temperature,
    freezing one at or below its freeze temperature, and so on (bddl's parameters, :mod:`mjx_world.thermal`)."""
    from mjx_world.thermal import tables_from_task
    th = tables_from_task(task)
    temps = th.source_c[th.source & task.task_mask]
    wants = {("cooked", True): ("cookable", lambda o: (temps >= th.cook_c[o]).any(), "cooks"),
             ("hot", True): ("heatable", lambda o: (temps >= th.heat_c[o]).any(), "heats"),
             ("hot", False): ("heatable", lambda o: (temps < th.heat_c[o]).any(), "cools"),
             ("frozen", True): ("freezable", lambda o: (temps <= th.freeze_c[o]).any(), "freezes"),
             ("frozen", False): ("freezable", lambda o: (temps > th.freeze_c[o]).any(), "thaws")}
    out = []
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        key = (atom.pred, pol)
        if key not in wants or len(doms) != 1:
            continue
        ability, ok, verb = wants[key]
        for o in doms[0]:
            if not getattr(th, ability)[o]:
                out.append(f"{task.synsets[o]} is not {ability}")
            elif not ok(o):
                out.append(f"no heat source or sink of the task {verb} {task.synsets[o]}")
    return out


def preds_true_at_init(task) -> set[str]:
    """Predicates of which some atom the goal negates is true in the init. A negated atom that no init
    literal makes true (a bowl that must not contain what is not made yet) asks the plan to avoid it, not to
    undo it, so it needs no primitive that makes it false."""
    init = {}
    for lit in task.init:
        if lit.positive:
            init.setdefault(lit.pred, set()).add(tuple(lit.args))
    init["contains"] = init.get("contains", set()) | init.get("filled", set())     # filled implies contains
    out = set()
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        if not pol and any(len(args) == len(doms) and all(a in d for a, d in zip(args, doms))
                           for args in init.get(atom.pred, ())):
            out.add(atom.pred)
    return out


#: Kept-out reasons that bddl's own definitions decide, by their opening words -> the definition that rules
#: the activity out. An activity every reason of which is one of these is *impossible* (``ruled_out``); any
#: other reason is a limit of the symbolic world (``world_limits``).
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
    "no heat source or sink of the task freezes": "bddl coldSource temperatures of the task's sources: none reaches "
                                                  "the object's freezable temperature",
}


def bddl_definition(reason: str) -> str | None:
    """The bddl definition that decides a kept-out ``reason`` (:data:`BDDL_DEFINITIONS`), or None when the
    reason is a limit of the symbolic world."""
    return next((d for k, d in BDDL_DEFINITIONS.items() if reason.startswith(k)), None)


def goal_needs(task) -> set[tuple[str, bool]]:
    """(predicate, polarity) pairs the goal can require; polarity flips under not / imply's antecedent."""
    return set((a.pred, pol) for a, pol in bddl_io.atoms_with_polarity(task.goal))


def classify(activity: str, problem: int = 0, *, trace: bool = True) -> Verdict:
    """Load, compile and check one activity; never raises."""
    from mjx_world.task import load_task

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

    def reasons_in(profile):
        can = changeable(profile)
        out = base + [f"no primitive makes {'' if pol else 'not '}{pred}" for pred, pol in sorted(needs)
                      if (pred, pol) not in can and (pol or pred in true_at_init)]
        if not out:
            out += (particle_reasons(task, profile) + pour_reasons(task, profile) + empty_reasons(task, profile)
                    + thermal_reasons(task)
                    + transition_reasons(task))
        return tuple(dict.fromkeys(out))

    reasons = reasons_in("strict")
    preds = tuple(sorted({p for p, _ in needs}))
    return Verdict(activity, True, not reasons, reasons, preds, omnigibson_reasons=reasons_in("omnigibson"))


def report(problem: int = 0, *, trace: bool = True, subsets: Mapping[str, Sequence[str]] | None = None) -> dict:
    """The coverage JSON object (contract in docs/cli.md); ``subsets`` maps a name to activities whose
    runnable count gets a key of that name."""
    from bddl.activity import get_all_activities, get_instance_count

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
        "ruled_out": {v.activity: [[r, bddl_definition(r)] for r in v.reasons] for v in verdicts
                      if not v.runnable and v.loaded and all(bddl_definition(r) for r in v.reasons)},
        # kept out by a limit of the symbolic world (at least one reason bddl does not decide)
        "world_limits": {v.activity: [r for r in v.reasons if not bddl_definition(r)] for v in verdicts
                         if not v.runnable and not all(bddl_definition(r) for r in v.reasons)},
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
