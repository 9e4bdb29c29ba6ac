"""What keeps one activity out of the world, per kind of need (:mod:`mjx_world.coverage` collects them):
the goal's atoms with their quantifier domains, and for the stains, pours, emptyings, heat and recipes its
goal asks for, whether the task's own objects can do it under bddl's ability parameters and recipes."""
from __future__ import annotations

import numpy as np

from mjx_world import ambient as AM
from mjx_world import bddl_io, knowledge, profiles, sizes
from mjx_world import fire as FI
from mjx_world import particles as P
from mjx_world import quantity as QU
from mjx_world import thermal as TH
from mjx_world import transitions as TR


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


def _init_relation(task, pred: str) -> np.ndarray:
    """bool[a, b]: the init's positive ``(pred a b)`` literals."""
    out = np.zeros((task.capacity, task.capacity), bool)
    for lit in task.init:
        if lit.positive and lit.pred == pred and len(lit.args) == 2:
            out[lit.args[0], lit.args[1]] = True
    return out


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
    pt = P.tables_from_task(task)
    o = task.capacity
    # holder x system: a fillable container that contains / is filled with it in the init (SOAK_INSIDE), or a
    # particle source of it (SOAK_UNDER); an atomizer that is "insource" of a spray is a particle *applier*,
    # which soaks a tool held in front of it in ``strict`` only (OmniGibson's _soak_under takes sources)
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

    covered = _init_relation(task, "covered")
    sheds_off = _sheds_off(task, profile, pt)                         # FLIP turns it over (strict)
    out = []
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        if atom.pred == "covered" and not pol and len(doms) == 2:
            for s in doms[1]:
                if (not any(can_remove(t, s) for t in tools) and not washable(s)
                        and not all(sheds_off[x, s] for x in doms[0] if covered[x, s])):
                    # (a non-leaf slot whose leaves would remove it is instantiated as one of them when the
                    # task is loaded: mjx_world.task.objects.instantiate_removers, washing_fabrics' garments)
                    out.append(f"no tool of the task removes {task.synsets[s]}")
        elif atom.pred == "saturated" and not pol and len(doms) == 2:
            if not pt.dryer.any():
                out.append("nothing of the task dries " + ", ".join(task.synsets[x] for x in doms[0]))
        elif atom.pred == "saturated" and pol and len(doms) == 2:
            for s in doms[1]:
                if not any(soakable(t, s) for t in doms[0]):
                    out.append(f"nothing of the task soaks a tool with {task.synsets[s]}")
    return out


def _sheds_off(task, profile: str, pt=None) -> np.ndarray:
    """bool[x, s]: turning ``x`` over (FLIP, in ``profile``) makes system ``s`` fall off it: ``x`` is graspable
    and ``s`` a physical, non-liquid substance (:func:`mjx_world.particles.shedding`)."""
    o = task.capacity
    pt = P.tables_from_task(task) if pt is None else pt
    graspable = ~np.asarray(task.is_fixed, bool)[:o] & ~np.asarray(task.is_agent, bool)[:o] & task.task_mask
    flip = "FLIP" in profiles.IMPLEMENTED[profile]
    return graspable[:, None] & np.asarray(pt.sheds, bool)[None, :] & flip


def pour_reasons(task, profile: str = "strict") -> list[str]:
    """Why the task's own objects cannot give its goal the ``contains`` / ``filled`` / ``covered`` it asks
    (empty if they can): a static check on the init and bddl's abilities (:mod:`mjx_world.particles`).

    A system reaches a container by POUR (``strict``) from something graspable that holds it (contains /
    filled / insource in the init, or a source / applier ability; filling needs one that is filled with it or
    makes it), or from a particle source that produces it (a sink: the container is put in it, or a graspable
    container is filled there and poured). A system covers an object only by POUR onto it."""
    pt = P.tables_from_task(task)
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
    # what already holds in the init needs no pour (a hot tub filled with water that must stay filled, a
    # chicken covered with gravy that must stay covered)
    already = {"contains": init["contains"] | init["filled"], "filled": init["filled"],
               "covered": _init_relation(task, "covered")}
    out = []
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        if not pol or atom.pred not in ("contains", "filled", "covered") or len(doms) != 2:
            continue
        for x in doms[0]:
            for s in doms[1]:
                if already[atom.pred][x, s]:
                    continue
                via_pour = pour and bool(((fills if atom.pred == "filled" else holds)[:, s] & graspable).any())
                if atom.pred == "covered":
                    if not (via_pour or (sources[s] and carrier)):
                        out.append(f"nothing of the task pours {task.synsets[s]}")
                elif not fillable[x]:
                    out.append(f"{task.synsets[x]} is not fillable")
                elif not (via_pour or (sources[s] and (graspable[x] or carrier))
                          or (rule_fills if atom.pred == "filled" else rule_holds)[x, s]):
                    if atom.pred == "filled" and rule_holds[:, s].any():     # made, but no quantity fills
                        out.append(_fill_amount_reason(task, x, s))
                    else:
                        out.append(f"nothing of the task {'fills' if atom.pred == 'filled' else 'gives'} "
                                   f"{task.synsets[x]} with {task.synsets[s]}")
    return out


def _required_covers(expr, task, env=None):
    """(x, s) ground pairs of the positive ``covered`` atoms every way of satisfying ``expr`` needs (through
    ``and`` / ``forall``)."""
    env = env or {}
    if isinstance(expr, bddl_io.Atom):
        if expr.pred == "covered" and len(expr.args) == 2:
            xs = [a.slot if isinstance(a, bddl_io.Const) else env.get(a.name) for a in expr.args]
            if None not in xs:
                yield int(xs[0]), int(xs[1])
    elif isinstance(expr, bddl_io.And):
        for c in expr.children:
            yield from _required_covers(c, task, env)
    elif isinstance(expr, bddl_io.Quant) and expr.kind == "forall":
        for i in np.flatnonzero(task.domain(expr.type)):
            yield from _required_covers(expr.body, task, {**env, expr.var: int(i)})


def amount_reasons(task, profile: str = "strict") -> list[str]:
    """The goal needs a system on more objects than the task has pours of it: a system only POUR puts on an
    object (``covered``), one pour each, that no object of the task produces or holds without running out (a
    particle source or applier, an ``insource``, a holder *filled* with it, which keeps some when it is bigger
    than the target: :mod:`mjx_world.quantity`) and that is only *contained* somewhere: each container that
    holds it in the init, and each run of a recipe that makes it (bounded by the recipe's input objects, one
    melted butter from one butter; a cut two: it covers what the object lay on and is contained in what it was
    in), gives one pour, after which the holder is empty (a container that merely contains a system is under
    20 % full and pours all of it out). A fillable goal object is not counted against (poured into, it is
    covered and passes the system on). Where the goal's objects outnumber these
    pours, no plan reaches it in the world; OmniGibson decides it by particle counts (Covered: 20 particles
    in contact), which the symbolic world does not have: a world limit (cook_corn: one butter melted in the
    pot, four ears to coat)."""
    if "POUR" not in profiles.IMPLEMENTED[profile]:
        return []
    init = _init_holdings(task)
    pt = P.tables_from_task(task)
    o = task.capacity
    covered = _init_relation(task, "covered")
    need: dict[int, set] = {}
    for x, sy in _required_covers(task.goal, task):
        if not covered[x, sy]:
            need.setdefault(sy, set()).add(x)
    if not need:
        return []
    try:
        ts = TR.tables_from_task(task)
    except ValueError:
        return []
    none = np.zeros(o, bool)
    fillable = np.asarray(task.abilities.get("fillable", none), bool)
    graspable = ~np.asarray(task.is_fixed, bool)[:o] & ~np.asarray(task.is_agent, bool)[:o] & task.task_mask
    _, rule_fills = _rule_holders(task, fillable & graspable, (pt.makes | init["filled"] | init["insource"]).any(axis=0))
    unlimited = (pt.makes | pt.applies | init["insource"] | init["filled"] | rule_fills).any(axis=0)
    out = []
    for sy, xs in sorted(need.items()):
        if unlimited[sy] or len(xs) < 2 or fillable[sorted(xs)].any():
            continue                        # a fillable target poured into passes it on (and is covered)
        pours = int(init["contains"][:, sy].sum())
        for r in np.flatnonzero((ts.kind != TR.KIND_NONE) & ts.out_sys[:, sy]):
            groups = [g for g in np.flatnonzero(ts.inp_used[r]) if not ts.inp_sys[r, g]]
            if not groups:                      # made from systems alone (water boiled from a sink): no bound
                pours = len(xs)
                break
            runs = min(int(ts.inp[r, g].sum()) // max(int(ts.count[r, g]), 1) for g in groups)
            # a cut covers what the object lay on and fills what it was in: two targets a run
            pours += runs * (2 if ts.kind[r] == TR.KIND_CUT else 1)
        if pours < len(xs):
            out.append(f"the goal needs {task.synsets[sy]} on {len(xs)} objects, and the task's objects give it "
                       f"for {pours} pour{'s' if pours != 1 else ''} (contained, no source; amounts are not "
                       "modelled)")
    return out


def empty_reasons(task, profile: str = "strict") -> list[str]:
    """Why the task cannot empty what its goal says must stop containing / being filled with a system it
    holds in the init (empty if it can): FLIP (turning it over, ``strict``) empties a graspable holder (so
    does POUR where the sizes decide it, :func:`mjx_world.quantity.poured_out`; a graspable holder suffices)."""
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


def _fill_amount_reason(task, x: int, s: int) -> str:
    """Why diced pieces do not fill ``x`` with system ``s``: when every object of the task that a cut makes
    into ``s`` is, all together, under OmniGibson's 20 % of ``x``'s volume (bddl's bounding boxes,
    :mod:`mjx_world.quantity`), no amount of them could (bddl decides); otherwise the world's amounts, which do
    not add up, are the limit."""
    try:
        qs = QU.tables_from_task(task, TR.tables_from_task(task))
    except ValueError:
        qs = None
    ext, _ = sizes.slot_extents(task)
    vol = np.prod(np.asarray(ext, np.float64), axis=-1)
    share = 0.0
    if qs is not None and vol[x] > 0:
        share = float(vol[np.flatnonzero(np.asarray(qs.dices_into)[: vol.shape[0], s])].sum() / vol[x])
    if share < QU.FILL_PROPORTION:
        return (f"no amount of the task's objects fills {task.synsets[x]} with {task.synsets[s]}: what the task "
                f"dices into it is {share:.0%} of its volume together")
    return (f"the world does not fill {task.synsets[x]} with {task.synsets[s]} made by a recipe from objects "
            f"(no object of the task it is made from is 20 % of its volume, and amounts do not add up)")


def _rule_holders(task, carriers, filling) -> tuple[np.ndarray, np.ndarray]:
    """bool[holder, system] twice: the systems the task's transition rules make, in their vessels (a
    blender's smoothie) or, for a cut, in a container the object can be cut in (``carriers``); and those that
    fill their vessel, because an input system can fill it (``filling``: bool[system], what something of the
    task is filled with or produces; water boiled in a full kettle)."""
    o = task.capacity
    out, fill = np.zeros((o, o), bool), np.zeros((o, o), bool)
    try:
        ts = TR.tables_from_task(task)
    except ValueError:              # rules that do not fit: transition_reasons says so
        return out, fill
    qs = QU.tables_from_task(task, ts)
    for r in np.flatnonzero(ts.kind != TR.KIND_NONE):
        where = carriers if ts.kind[r] == TR.KIND_CUT else ts.vessel[r]
        made = where[:, None] & ts.out_sys[r][None, :]
        out |= made
        sys_in = (ts.inp[r] & (ts.inp_used[r] & ts.inp_sys[r])[:, None]).any(axis=0)
        if ts.kind[r] != TR.KIND_CUT and (sys_in & filling).any():
            fill |= made
        elif ts.kind[r] == TR.KIND_CUT:      # an object big enough for the container, cut in it (mjx_world.quantity)
            big = (ts.inp[r, 0][:, None] & qs.fills).any(axis=0) & carriers
            fill |= big[:, None] & ts.out_sys[r][None, :]
    return out, fill


_SYSTEM_ABILITIES = {"liquid", "physicalSubstance", "visualSubstance"}


def bddl_makes(task, synset: str, depth: int = 4) -> bool:
    """Could bddl's recipes make ``synset`` from the activity's own objects (bddl's counts, up to ``depth``
    chained recipes)? Each input in its recipe's count (a system counts once; a recipe run ``k`` times needs
    ``k`` times its object inputs and yields ``k`` times its outputs: a tomato sliced gives two halves), the
    container / machine and heat source the recipe names among the activity's objects, a slicer for slicing /
    dicing, a mixing tool for mixing. Input states (cooked, ...) and sharing one object between two recipes
    are not checked: an upper bound, so that a ``False`` is bddl's verdict."""
    future = {lit.args[0] for lit in task.init if lit.positive and lit.pred == "future"}
    objs = [s for i, (s, m) in enumerate(zip(task.synsets, task.task_mask)) if m and s and i not in future]
    count = lambda s: sum(knowledge.is_a(o, s) for o in objs)
    has = lambda s: count(s) > 0
    ab = lambda s: knowledge.abilities(s) if s else {}
    tools = {"slicing": any("slicer" in ab(o) for o in objs), "dicing": any("slicer" in ab(o) for o in objs),
             "mixing_stick": any("mixingTool" in ab(o) for o in objs)}

    def enough(s: str, n: int, d: int) -> bool:
        if _SYSTEM_ABILITIES & set(ab(s)):
            n = 1
        short = n - count(s)
        if short <= 0:
            return True
        if d == 0:
            return False
        for r in TR.all_rules():
            made = sum(k for out, k in r.outputs if knowledge.is_a(out, s))
            if not made or not tools.get(r.family, True):
                continue
            if r.vessels and not any(has(v) for v in r.vessels) or r.sources and not any(has(h) for h in r.sources):
                continue
            runs = -(-short // made)
            if all(enough(m, c * runs, d - 1) for m, c in r.inputs):
                return True
        return False

    return enough(synset, 1, depth)


def _unmade_reason(task, synset: str) -> str:
    """Why the task's rules do not make ``synset``: bddl's own recipes cannot either (bddl decides), or they
    could and the world's rule selection (one slot per hidden intermediate, composed cuts) is the limit."""
    if not bddl_makes(task, synset):
        return f"no transition rule of the task makes {synset}"
    return (f"the world's rules do not make {synset} from the task's objects (bddl's recipes do: counted "
            f"intermediates)")


def _systems_reach(task, ts, profile: str) -> np.ndarray:
    """bool[R, G]: each input system of each rule can get into a vessel of the rule in ``profile``: a vessel
    holds it in the init, a running particle source produces it (the vessel is put in it, or a graspable
    container filled there is poured), a rule makes it in the vessel, or (POUR) something graspable holds it
    or a rule makes it in a graspable container. An input object is placed, so only systems are checked."""
    o = task.capacity
    pt = P.tables_from_task(task)
    none = np.zeros(o, bool)
    fillable = np.asarray(task.abilities.get("fillable", none), bool)
    graspable = ~np.asarray(task.is_fixed, bool)[:o] & ~np.asarray(task.is_agent, bool)[:o] & task.task_mask
    init = _init_holdings(task)
    pour = "POUR" in profiles.IMPLEMENTED[profile]
    rule_holds, _ = _rule_holders(task, fillable & graspable, np.zeros(o, bool))
    held_init = init["contains"] | init["filled"]
    holders = pt.makes | pt.applies | held_init | init["insource"] | rule_holds
    sources = pt.makes.any(axis=0)
    reach = np.ones(ts.inp_used.shape, bool)
    for r in np.flatnonzero(ts.kind != TR.KIND_NONE):
        v = ts.vessel[r]
        carry = (v & graspable).any() or (pour and (graspable & fillable).any())
        for g in np.flatnonzero(ts.inp_used[r] & ts.inp_sys[r]):
            sys_g = ts.inp[r, g]
            reach[r, g] = bool(((held_init | rule_holds)[v][:, sys_g].any())
                               or (sources[sys_g].any() and carry)
                               or (pour and (holders[graspable][:, sys_g]).any()))
    return reach


def transition_reasons(task, profile: str = "strict") -> list[str]:
    """Why the task's transition rules (:mod:`mjx_world.transitions`) cannot make what its goal asks to be
    ``real`` (empty if they can): a future object or system needs a rule that makes it, a cutting rule a
    slicer of the task, a mixing rule a mixing tool, each input system a way into the rule's vessel in
    ``profile`` (:func:`_systems_reach`: without POUR, only what is there, made there or a source fills)."""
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
    start = np.zeros(o, bool)
    start[: len(task.synsets)] = [bool(x) for x in task.synsets]
    start &= ~future

    def usable_rules(reach):
        avail, usable = start, np.zeros(len(ts.kind), bool)
        for _ in range(TR.MAX_HIDDEN_DEPTH + 2):
            usable = can_fire & np.array([all((ts.inp[r, g] & avail).sum() >= (1 if ts.inp_sys[r, g] else ts.count[r, g])
                                              and reach[r, g] for g in np.flatnonzero(ts.inp_used[r]))
                                          for r in range(len(ts.kind))])
            avail = avail | ((ts.out_obj.any(axis=1) | ts.out_sys) & usable[:, None]).any(axis=0)
        return usable

    made_by = lambda usable: ((ts.out_obj.any(axis=1) | ts.out_sys) & usable[:, None]).any(axis=0)
    usable = usable_rules(_systems_reach(task, ts, profile))
    makes, used = made_by(usable), (ts.inp.any(axis=1) & usable[:, None]).any(axis=0)
    placed = made_by(usable_rules(np.ones(ts.inp_used.shape, bool)))     # every input system in its vessel
    out = []
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        if atom.pred != "real" or len(doms) != 1:
            continue
        for x in doms[0]:
            if pol and future[x] and not makes[x] and placed[x]:
                out.append(f"no primitive of {profile} brings the systems {task.synsets[x]} is made from into "
                           f"its recipe's vessel (POUR)")
            elif pol and future[x] and not makes[x]:
                out.append(_unmade_reason(task, task.synsets[x]))
            elif not pol and not future[x] and not used[x]:
                out.append(f"no transition rule of the task uses up {task.synsets[x]}")
    return out


def thermal_reasons(task) -> list[str]:
    """Why the task's own heat sources and sinks cannot give its goal objects the hot / cooked / frozen state
    the goal asks (empty if they can): cooking needs a source at or above the object's cook temperature,
    freezing one at or below its freeze temperature, and so on (bddl's parameters, :mod:`mjx_world.thermal`)."""
    th = TH.tables_from_task(task)
    temps = th.source_c[th.source & task.task_mask]
    wants = {("cooked", True): ("cookable", lambda o: (temps >= th.cook_c[o]).any(), "cooks"),
             ("hot", True): ("heatable", lambda o: (temps >= th.heat_c[o]).any(), "heats"),
             # room temperature cools and thaws too (mjx_world.ambient), below a heat / above a freeze threshold
             ("hot", False): ("heatable", lambda o: (temps < th.heat_c[o]).any() or th.heat_c[o] > AM.ROOM_C, "cools"),
             ("frozen", True): ("freezable", lambda o: (temps <= th.freeze_c[o]).any(), "freezes"),
             ("frozen", False): ("freezable", lambda o: (temps > th.freeze_c[o]).any() or th.freeze_c[o] < AM.ROOM_C,
                                 "thaws")}
    init = {(lit.pred, lit.args[0]) for lit in task.init if lit.positive and len(lit.args) == 1}
    out = []
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        key = (atom.pred, pol)
        if key not in wants or len(doms) != 1:
            continue
        ability, ok, verb = wants[key]
        for o in doms[0]:
            if ((atom.pred, o) in init) == pol:
                continue                       # the init already has it (a hot dish that must stay hot)
            if not getattr(th, ability)[o]:
                out.append(f"{task.synsets[o]} is not {ability}")
            elif not ok(o):
                out.append(f"no heat source or sink of the task {verb} {task.synsets[o]}")
    return out


def fire_reasons(task) -> list[str]:
    """Why the task cannot set its goal objects on fire (empty if it can; :mod:`mjx_world.fire`): the object
    must be bddl-``flammable``, and a heat source of the task must be hotter than its ignition temperature, or
    a flammable object of the task such a source lights (and so on) must burn hotter than that."""
    th, fs = TH.tables_from_task(task), FI.tables_from_task(task)
    mask = np.asarray(task.task_mask, bool)[: fs.flammable.shape[0]]
    temps = th.source_c[th.source & task.task_mask]
    lit = fs.flammable & mask & np.array([(temps > c).any() for c in fs.ignition_c])
    for _ in range(FI.MAX_CHAIN):
        lit |= fs.flammable & mask & np.array([(fs.fire_c[lit] > c).any() for c in fs.ignition_c])
    out = []
    for atom, pol, doms in _atoms_with_domains(task.goal, task):
        if (atom.pred, pol) != ("on_fire", True) or len(doms) != 1:
            continue
        for o in doms[0]:
            if not fs.flammable[o]:
                out.append(f"{task.synsets[o]} is not flammable")
            elif not lit[o]:
                out.append(f"no heat source of the task ignites {task.synsets[o]}")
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


# ------------------------------------------------------------------------------------ frozen goal atoms
#: Kleene's three truth values for :func:`goal_may_hold`.
_F, _T, _U = 0, 1, 2


def _kleene(expr, task, frozen, env):
    """The goal ``expr`` in Kleene's three-valued logic: a ground atom in ``frozen`` ((pred, *slots) -> bool)
    has that value, every other atom is unknown; quantifiers range over the task's domains, future slots
    included (a goal that names a future object asks for it real: the halves of a pepper it wants covered)."""
    if isinstance(expr, bddl_io.Atom):
        key = (expr.pred, *(a.slot if isinstance(a, bddl_io.Const) else env[a.name] for a in expr.args))
        return (_T if frozen[key] else _F) if key in frozen else _U
    if isinstance(expr, bddl_io.Not):
        v = _kleene(expr.child, task, frozen, env)
        return _U if v == _U else 1 - v
    if isinstance(expr, (bddl_io.And, bddl_io.Or)):
        vals = [_kleene(c, task, frozen, env) for c in expr.children]
        absorbing = _F if isinstance(expr, bddl_io.And) else _T
        return absorbing if absorbing in vals else (_U if _U in vals else 1 - absorbing)
    if isinstance(expr, bddl_io.Imply):
        return _kleene(bddl_io.Or((bddl_io.Not(expr.antecedent), expr.consequent)), task, frozen, env)
    if isinstance(expr, bddl_io.Quant):
        vals = [_kleene(expr.body, task, frozen, {**env, expr.var: int(i)}) for i in np.flatnonzero(task.domain(expr.type))]
        if expr.kind == "forall":
            return _F if _F in vals else (_U if _U in vals else _T)
        if expr.kind == "exists":
            return _T if _T in vals else (_U if _U in vals else _F)
        yes, maybe = vals.count(_T), vals.count(_U)        # forn: exactly n
        if yes > expr.n or yes + maybe < expr.n:
            return _F
        return _T if maybe == 0 else _U
    if isinstance(expr, bddl_io.Pairs):
        d1, d2 = np.flatnonzero(task.domain(expr.type1)), np.flatnonzero(task.domain(expr.type2))
        vals = [_kleene(expr.body, task, frozen, {**env, expr.var1: int(i), expr.var2: int(j)})
                for i in d1 for j in d2 if i != j]
        return _U if _U in vals else (_T if _host_pairs_hold(expr, d1, d2, vals) else _F)
    raise TypeError(f"not an expression: {expr!r}")


def _host_pairs_hold(expr, d1, d2, vals) -> bool:
    """forpairs / fornpairs on known pair values (``vals`` row-major over d1 x d2 without i == j), as
    :mod:`mjx_world.goal` counts them: rows and columns with a satisfied pair, against bddl's L or n."""
    it = iter(vals)
    hit = np.array([[(next(it) == _T) if i != j else False for j in d2] for i in d1], bool).reshape(len(d1), len(d2))
    rows, cols = int(hit.any(axis=1).sum()), int(hit.any(axis=0).sum())
    need = expr.n if expr.kind == "fornpairs" else min(len(d1), int(sum(j != d1[0] for j in d2)) if len(d1) else 0)
    return rows >= need and cols >= need


def goal_may_hold(task, frozen: dict) -> bool:
    """Whether the task's goal can still hold when the ground atoms in ``frozen`` keep the values given (the
    init's, where nothing of the task can change them) and every other atom may take any value: the goal
    is not false in Kleene's three-valued logic. A goal that reaches an unchangeable atom only through an
    ``imply``'s antecedent or one branch of an ``or`` / ``exists`` does not need to change it."""
    return _kleene(task.goal, task, frozen, {}) != _F


#: Reasons whose atoms keep their init value: the reason's opening words -> (predicate, the init value that
#: freezes an atom). A system no tool removes stays on what it covers in the init; a system nothing pours
#: never comes onto what it does not cover.
FROZEN_BY: dict[str, tuple[str, bool]] = {
    "no tool of the task removes": ("covered", True),
    "nothing of the task pours": ("covered", False),
}


def frozen_atoms(task, reasons, profile: str = "strict") -> dict:
    """(covered, x, s) -> its init value for every system ``s`` a reason of :data:`FROZEN_BY` names, over every
    object ``x`` of the task whose init value is the one the reason freezes (but for what turning ``x`` over
    sheds, :func:`_sheds_off`)."""
    o = task.capacity
    covered = _init_relation(task, "covered") & ~_sheds_off(task, profile)
    out = {}
    for r in reasons:
        for prefix, (pred, value) in FROZEN_BY.items():
            if not r.startswith(prefix):
                continue
            name = r[len(prefix):].split()[0]
            for s in (i for i, syn in enumerate(task.synsets) if syn == name):
                for x in range(min(o, len(task.synsets))):
                    if task.synsets[x] and x != s and covered[x, s] == value:
                        out[(pred, x, s)] = value
    return out


def unneeded_frozen(task, reasons, profile: str = "strict") -> list[str]:
    """The reasons of :data:`FROZEN_BY` among ``reasons`` that the goal does not need to overcome (all of them
    when :func:`goal_may_hold` with every atom they freeze), else ``[]``."""
    mine = [r for r in reasons if r.startswith(tuple(FROZEN_BY))]
    if mine and goal_may_hold(task, frozen_atoms(task, mine, profile)):
        return mine
    return []
