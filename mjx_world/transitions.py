"""Transition rules: BEHAVIOR-1K's recipes (slicing, dicing, cooking, blending, mixing, melting) as data.

OmniGibson turns objects and particle systems into new ones with *transition rules*
(``omnigibson/transition_rules.py``): an apple cut by an active slicer becomes two ``half__apple``; a blender
toggled on with strawberries, ice and lemon juice in it makes ``smoothie``; dough on a cookie sheet in a hot
oven becomes cookies. bddl ships the recipes (``generated_data/transition_map/tm_jsons/*.json``), and a task
that needs one declares the objects it makes as ``future`` in its init and asks for them to be ``real`` in
its goal. This module reads those recipes, keeps the ones a task can use, and fires them in the symbolic
world after every primitive (:func:`fire`), with this model:

* **Which rules.** A rule is kept for a task when one of its outputs is a ``future`` slot of the task (object
  or system, by bddl's taxonomy: a rule's ``half__apple.n.01`` makes a task's ``half__apple.n.01_3``) and the
  task has a slot for each of its inputs, vessels and heat sources. At most :data:`MAX_RULES` per task.
* **Where and when** (the rule family):

  ===============================  =================================================================
  ``slicing``, ``dicing``           the input object has just been cut (CUT sets ``sliced``) — no vessel
  ``single_toggleable_machine``     the inputs are in the machine (a blender) and it is toggled on
  ``heat_cook``                     the inputs are in / on the container (a cookie sheet), and it is
                                    exposed to an active heat source or sink of the rule (an oven), as
                                    :mod:`mjx_world.thermal` defines exposure
  ``substance_cooking``,            the inputs are in a fillable vessel exposed to an active source hotter
  ``substance_watercooking``,       than room temperature (rice in a pot on a burner)
  ``melting``
  ``mixing_stick``                  the inputs are in a fillable vessel and so is an object with bddl's
                                    ``mixingTool`` ability (a spoon put into the bowl)
  ===============================  =================================================================

  Input *objects* count when they exist (present, not ``future``), are inside the vessel and satisfy the
  rule's unary input states (``cooked`` false, ...); input *systems* when the vessel contains or is filled
  with them. Binary input states (e.g. a pastry covered with filling) are not checked.
* **Hidden intermediates.** An input of another kind that the task does not declare (cookie dough, mixed in
  a bowl and then baked) gets hidden slots (:func:`hidden_slots`, ``TaskSpec.is_hidden``), as many as the
  recipes that use it count (six tomato halves for bddl's marinara; a system one): each is
  ``future`` at the start, the rule that makes it makes it real, the rule that uses it up makes it ``future``
  again, and no prompt lists it.
* **What.** The inputs are used up: input objects in the vessel (the cut object) leave the scene (``future``
  again, every relation cleared), input systems leave the vessel. Up to the rule's count of the output's
  ``future`` slots become ``real``: objects inside the vessel (cut: where the cut object was, with its support
  relations), with the rule's output states; systems contained in the vessel (cut: contained in what the
  object was inside, covering what it was on), and filling it when an input system filled it (water boiled
  in a full kettle). A rule fires at most once per step, at its first eligible
  vessel, and only when it makes something new.

Time is not modelled (OmniGibson's cooking rules wait ``timesteps``; here one primitive is enough), nor are
OmniGibson's garbage outputs of failed recipes.
"""
from __future__ import annotations

import functools
import json
import pathlib
from dataclasses import dataclass

import numpy as np

import bddl
from bt_compile.pytree import pytree_dataclass
from mjx_world import knowledge
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT

TM_DIR = pathlib.Path(bddl.__file__).parent / "generated_data" / "transition_map" / "tm_jsons"
KIND_NONE, KIND_CUT, KIND_MACHINE, KIND_HEAT, KIND_MIX = range(5)
#: rule family (bddl's file name) -> how it fires
FAMILIES = {"slicing": KIND_CUT, "dicing": KIND_CUT, "single_toggleable_machine": KIND_MACHINE,
            "heat_cook": KIND_HEAT, "substance_cooking": KIND_HEAT, "substance_watercooking": KIND_HEAT,
            "melting": KIND_HEAT, "mixing_stick": KIND_MIX}
MAX_RULES = 16      # rules per task (bddl 3.6 problem0: at most 12, make_chicken_fajitas)
MAX_INPUTS = 12     # input groups (synsets) per rule (bddl 3.6: at most 11, fish_stew)
MAX_OUTPUTS = 2     # output object groups per rule
_INSIDE, _ONTOP = BINARY_SLOT["inside"], BINARY_SLOT["ontop"]
_CONTAINS, _FILLED, _COVERED = BINARY_SLOT["contains"], BINARY_SLOT["filled"], BINARY_SLOT["covered"]
_SUPPORT_SLOTS = [BINARY_SLOT[p] for p in ("inside", "ontop", "nextto", "under", "touching", "overlaid",
                                           "attached", "draped")]
_FUTURE, _REAL, _SLICED, _TOGGLED = (UNARY_SLOT[p] for p in ("future", "real", "sliced", "toggled_on"))


@dataclass(frozen=True)
class Rule:
    """One recipe of bddl's transition map (plain Python data)."""

    family: str
    name: str
    inputs: tuple            # ((synset, count), ...)
    input_states: tuple      # ((synset, ((unary predicate, value), ...)), ...)
    vessels: tuple           # container / machine synsets (empty: any fillable)
    sources: tuple           # heat source synsets (empty: any source hotter than room temperature)
    outputs: tuple           # ((synset, count), ...)
    output_states: tuple     # ((synset, ((unary predicate, value), ...)), ...)


def _states(d) -> tuple:
    """bddl's ``{synset: [[pred, value], ...]}`` -> unary entries only (keys with a comma are binary)."""
    out = []
    for syn, lst in (d or {}).items():
        if "," in syn:
            continue
        out.append((syn, tuple((p, bool(v)) for p, v in lst if p in UNARY_SLOT)))
    return tuple(out)


@functools.lru_cache(maxsize=1)
def all_rules() -> tuple[Rule, ...]:
    """Every recipe of the families in :data:`FAMILIES`, in bddl's file order."""
    rules = []
    for family in FAMILIES:
        path = TM_DIR / f"{family}.json"
        if not path.exists():
            continue
        for r in json.loads(path.read_text()):
            rules.append(Rule(
                family=family, name=r.get("rule_name", ""),
                inputs=tuple((s, int(n)) for s, n in (r.get("input_synsets") or {}).items()),
                input_states=_states(r.get("input_states")),
                vessels=tuple((r.get("container") or r.get("machine") or {}).keys()),
                sources=tuple((r.get("heat_source") or {}).keys()),
                outputs=tuple((s, int(n)) for s, n in (r.get("output_synsets") or {}).items()),
                output_states=_states(r.get("output_states"))))
    return tuple(rules)


@functools.lru_cache(maxsize=None)
def _rules_making(synset: str) -> tuple[Rule, ...]:
    return tuple(r for r in all_rules() if any(knowledge.is_a(synset, out) for out, _ in r.outputs))


@pytree_dataclass
class TransitionStatics:
    """The rules a task keeps, as fixed-shape arrays (R = MAX_RULES, G = MAX_INPUTS, H = MAX_OUTPUTS)."""

    kind: np.ndarray          # int32[R]        KIND_* (KIND_NONE: unused row)
    vessel: np.ndarray        # bool[R, O]      slots that can serve as the vessel / machine
    source: np.ndarray        # bool[R, O]      heat sources the rule needs (KIND_HEAT)
    any_source: np.ndarray    # bool[R]         KIND_HEAT: any active source hotter than room temperature
    inp: np.ndarray           # bool[R, G, O]   slots of each input group
    count: np.ndarray         # int32[R, G]     how many of a group's objects must be there
    inp_sys: np.ndarray       # bool[R, G]      the group is a system
    inp_used: np.ndarray      # bool[R, G]      the group exists
    inp_req: np.ndarray       # bool[R, G, NU]  unary input states the group's objects need ...
    inp_val: np.ndarray       # bool[R, G, NU]  ... and their values
    out_obj: np.ndarray       # bool[R, H, O]   future object slots each output group can make real
    out_count: np.ndarray     # int32[R, H]
    out_sys: np.ndarray       # bool[R, O]      output systems
    out_req: np.ndarray       # bool[R, NU]     unary states the outputs get ...
    out_val: np.ndarray       # bool[R, NU]     ... and their values
    mixing_tool: np.ndarray   # bool[O]

    @property
    def active(self) -> bool:
        return bool(np.any(np.asarray(self.kind) != KIND_NONE))


def empty_transitions(capacity: int) -> TransitionStatics:
    o, r, g, h, nu = int(capacity), MAX_RULES, MAX_INPUTS, MAX_OUTPUTS, len(UNARY_SLOT)
    z = lambda *s: np.zeros(s, bool)
    return TransitionStatics(np.zeros(r, np.int32), z(r, o), z(r, o), z(r), z(r, g, o), np.zeros((r, g), np.int32),
                             z(r, g), z(r, g), z(r, g, nu), z(r, g, nu), z(r, h, o), np.zeros((r, h), np.int32),
                             z(r, o), z(r, nu), z(r, nu), z(o))


#: fields of TransitionStatics whose last axis is the object axis
_OBJECT_AXIS = ("vessel", "source", "inp", "out_obj", "out_sys", "mixing_tool")


def padded(ts: TransitionStatics, capacity: int) -> TransitionStatics:
    """``ts`` with absent (False) object slots up to ``capacity``."""
    def pad(name):
        a = np.asarray(getattr(ts, name))
        extra = int(capacity) - a.shape[-1]
        return np.pad(a, [(0, 0)] * (a.ndim - 1) + [(0, extra)])
    return ts.replace(**{f: pad(f) for f in _OBJECT_AXIS})


def _compose(rule: Rule, missing: str, producer: Rule) -> Rule:
    """``rule`` with its input ``missing`` replaced by the inputs of ``producer``, which makes it: the
    intermediate (a half the task does not declare, water that must boil first) is skipped."""
    inputs = tuple((s, n) for s, n in rule.inputs if s != missing) + tuple(
        x for x in producer.inputs if x[0] not in {s for s, _ in rule.inputs})
    # the intermediate's states pass to what it is made from (a cooked half: a cooked whole)
    passed = dict(rule.input_states).get(missing, ())
    states = tuple(x for x in rule.input_states if x[0] != missing) + tuple(
        (s, tuple(dict(producer.input_states).get(s, ())) + passed) for s, _ in producer.inputs
        if passed or s in dict(producer.input_states))
    return Rule(rule.family, f"{producer.name}+{rule.name}", inputs, states, rule.vessels or producer.vessels,
                rule.sources or producer.sources, rule.outputs, rule.output_states)


#: rounds of :func:`hidden_intermediates` (chains of up to this many recipes of different kinds)
MAX_HIDDEN_DEPTH = 3
MAX_HIDDEN = 12     # hidden intermediate slots per task (make_pasta_sauce: six tomato halves and the diced onion)


def hidden_intermediates(synsets, future_synsets) -> tuple[str, ...]:
    """Synsets of the intermediates a task needs slots for: an input of a recipe that makes one of the
    task's ``future`` objects (or another intermediate), which the task does not declare, and which a recipe
    makes from what the task has, for what no recipe makes from the task's objects alone. A same-kind
    intermediate that one recipe makes from the task's own objects is composed away in :func:`select_rules`
    instead (a half of an onion diced); one that needs another intermediate first gets a slot (cooked noodles
    from noodles and boiled water). Found in rounds (a chain of up to :data:`MAX_HIDDEN_DEPTH` recipes). One
    synset per intermediate; :func:`hidden_slots` says how many slots each gets."""
    have = [s for s in synsets if s]
    hidden: list[str] = []

    def has(s):
        return any(knowledge.is_a(x, s) for x in (*have, *hidden))

    def composable(q, m):       # select_rules composes m away with q: q's inputs all have slots
        return m not in {x for x, _ in q.inputs} and all(has(y) for y, _ in q.inputs)

    def makeable(p):            # every input of p exists, or one same-kind step away (select_rules composes)
        return all(has(m) or any(FAMILIES[q.family] == FAMILIES[p.family] and composable(q, m)
                                 for q in _rules_making(m))
                   for m, _ in p.inputs)

    for _ in range(MAX_HIDDEN_DEPTH):
        new = []
        for f in dict.fromkeys((*future_synsets, *hidden)):
            if any(makeable(r) for r in _rules_making(f)):
                continue                        # already made from what the task has
            for r in _rules_making(f):
                for m, _ in r.inputs:
                    if has(m) or m in new or any(FAMILIES[q.family] == FAMILIES[r.family] and composable(q, m)
                                                 for q in _rules_making(m)):
                        continue
                    if any(m not in {x for x, _ in p.inputs} and makeable(p) for p in _rules_making(m)):
                        new.append(m)
        new = [m for m in new if not has(m)]
        if not new:
            break
        hidden += new
    return tuple(hidden)


def hidden_slots(synsets, future_synsets) -> tuple[tuple[str, int], ...]:
    """(synset, slots) per hidden intermediate (:func:`hidden_intermediates`): a system one slot, an object as
    many as the recipes that use it count (bddl's marinara: six tomato halves, which three tomatoes cut make),
    at most :data:`MAX_HIDDEN` slots in all (the first intermediates first). The task loader gives each slot
    ``future`` at the start (``TaskSpec.is_hidden``): made and used up by the rules, never listed in prompts."""
    out, left = [], MAX_HIDDEN
    hidden = hidden_intermediates(synsets, future_synsets)
    users = {r for f in (*future_synsets, *hidden) for r in _rules_making(f)}
    for m in hidden:
        need = 1 if knowledge.is_substance(m) else max([n for r in users for s, n in r.inputs if s == m] or [1])
        n = min(need, left)
        if n <= 0:
            break
        out.append((m, n))
        left -= n
    return tuple(out)


def select_rules(task) -> list[Rule]:
    """The rules ``task`` can use: one of their outputs is a future slot, and every input, vessel and source
    has a slot (see the module docstring). An input without a slot is replaced by the inputs of a rule of the
    same kind that makes it from slots the task has (one level): cutting a whole onion dices it when the
    task declares no halves; beans and water in a heated pot cook the beans without declaring boiled water."""
    syn = list(task.synsets)
    future = [l.args[0] for l in task.init if l.positive and l.pred == "future"]
    slots_of = lambda s: [i for i, x in enumerate(syn) if x and knowledge.is_a(x, s)]
    fillable = np.asarray(task.abilities.get("fillable", np.zeros(task.capacity, bool)), bool)
    chosen: list[Rule] = []

    def available(rule):
        return all(slots_of(s) for s, _ in rule.inputs)

    for f in dict.fromkeys(syn[i] for i in future):
        for r in _rules_making(f):
            for m in [s for s, _ in r.inputs if not slots_of(s)]:
                producer = next((p for p in _rules_making(m) if FAMILIES[p.family] == FAMILIES[r.family]
                                 and m not in {s for s, _ in p.inputs} and available(p)), None)
                if producer is not None:
                    r = _compose(r, m, producer)
            if r in chosen or not available(r):
                continue
            if r.vessels and not any(slots_of(v) for v in r.vessels):
                continue
            if not r.vessels and FAMILIES[r.family] in (KIND_HEAT, KIND_MIX) and not fillable.any():
                continue
            if r.sources and not any(slots_of(s) for s in r.sources):
                continue
            chosen.append(r)
    return chosen


def transition_tables(task) -> TransitionStatics:
    """The task's rules (:func:`select_rules`) as arrays; raises if they do not fit the fixed shapes."""
    rules = select_rules(task)
    o = int(task.capacity)
    t = empty_transitions(o)
    if not rules:
        return t
    if len(rules) > MAX_RULES:
        raise ValueError(f"{len(rules)} transition rules; the world handles {MAX_RULES}")
    syn = list(task.synsets)[:o] + [""] * max(0, o - len(task.synsets))
    sub = np.zeros(o, bool)
    sub[: len(task.is_substance)] = np.asarray(task.is_substance, bool)[:o]
    future = np.zeros(o, bool)
    for l in task.init:
        if l.positive and l.pred == "future":
            future[l.args[0]] = True
    mask = lambda s: np.array([bool(x) and knowledge.is_a(x, s) for x in syn])
    fillable = np.zeros(o, bool)
    fv = np.asarray(task.abilities.get("fillable", np.zeros(o, bool)), bool)
    fillable[: fv.shape[0]] = fv[:o]
    a = {f: np.array(getattr(t, f)) for f in TransitionStatics.__dataclass_fields__}
    for i, r in enumerate(rules):
        if len(r.inputs) > MAX_INPUTS or len([s for s, _ in r.outputs if not knowledge.is_substance(s)]) > MAX_OUTPUTS:
            raise ValueError(f"transition rule {r.name} does not fit the world's fixed shapes")
        a["kind"][i] = FAMILIES[r.family]
        a["vessel"][i] = np.any([mask(v) for v in r.vessels], axis=0) if r.vessels else fillable.copy()
        a["source"][i] = np.any([mask(s) for s in r.sources], axis=0) if r.sources else False
        a["any_source"][i] = not r.sources
        states = dict(r.input_states)
        for g, (s, n) in enumerate(r.inputs):
            m = mask(s)
            a["inp"][i, g] = m
            a["inp_used"][i, g] = True
            a["inp_sys"][i, g] = bool((m & sub).any())
            a["count"][i, g] = n if not a["inp_sys"][i, g] else 1
            for pred, val in states.get(s, ()):
                a["inp_req"][i, g, UNARY_SLOT[pred]] = True
                a["inp_val"][i, g, UNARY_SLOT[pred]] = val
        h = 0
        for s, n in r.outputs:
            m = mask(s) & future
            if (m & sub).any() or knowledge.is_substance(s):
                a["out_sys"][i] |= m & sub
            else:
                a["out_obj"][i, h] = m
                a["out_count"][i, h] = n
                h += 1
        for s, lst in r.output_states:
            for pred, val in lst:
                a["out_req"][i, UNARY_SLOT[pred]] = True
                a["out_val"][i, UNARY_SLOT[pred]] = val
    a["mixing_tool"] = np.array([bool(x) and "mixingTool" in knowledge.abilities(x) for x in syn]) & ~sub
    return TransitionStatics(**a)


@functools.lru_cache(maxsize=64)
def tables_from_task(task) -> TransitionStatics:
    """:func:`transition_tables`, cached per task (coverage, the planner and the statics all ask for it)."""
    return transition_tables(task)


# ---------------------------------------------------------------------------------------------- dynamics
def heated(ts: TransitionStatics, th, present, binary, unary):
    """bool[R, O]: vessel ``v`` is exposed to an active heat source or sink of rule ``r`` (one of the rule's
    sources, or for a rule without any, a source hotter than room temperature), as
    :func:`mjx_world.thermal.exposure` defines exposure."""
    import jax.numpy as jnp
    from mjx_world.thermal import ROOM_C, exposure

    idx, temp_k, exposed = exposure(th, present, binary, unary)                      # [K], [K], [O, K]
    allowed = jnp.asarray(ts.source)[:, idx] | (jnp.asarray(ts.any_source)[:, None] & (temp_k > ROOM_C)[None, :])
    return jnp.any(exposed[None, :, :] & allowed[:, None, :], axis=2)


def fire(ts: TransitionStatics, th, present, binary, unary, pose, unary_start=None):
    """The state after the task's rules have fired (JAX): ``-> (binary, unary, pose)``; ``th``: the task's
    ``ThermalStatics`` (heat rules, :func:`heated`). Rules fire in order, each at most once, at its first
    eligible vessel (module docstring); a task without rules skips the pass (``lax.cond`` on static data).

    ``unary_start``: the unary states when the primitive ended, before heat sources acted (default
    ``unary``). An input's states count when they hold now or held then: OmniGibson checks its rules every
    simulation step, so a saucepan's applesauce recipe fires while the stove has not yet cooked the apples
    it needs uncooked. An input used up keeps its states of then."""
    import jax
    import jax.numpy as jnp

    start = unary if unary_start is None else unary_start
    existed = present & ~start[_FUTURE]                                              # existed then

    def one(r, carry, hot):
        b, u, p = carry
        o = present.shape[0]
        ex = present & ~u[_FUTURE]                                                    # exists now
        ins = b[_INSIDE]                                                              # x in v
        hold = b[_CONTAINS] | b[_FILLED]                                              # v holds s
        inp = jnp.asarray(ts.inp)[r]                                                  # [G, O]
        req, val = jnp.asarray(ts.inp_req)[r], jnp.asarray(ts.inp_val)[r]             # [G, NU]
        state_ok = (jnp.all(~req[:, :, None] | (u[None, :, :] == val[:, :, None]), axis=1)
                    | (jnp.all(~req[:, :, None] | (start[None, :, :] == val[:, :, None]), axis=1)
                       & existed[None, :]))                                          # [G, O]
        members = inp & ex[None, :] & state_ok
        # counts and "any" as elementwise reductions (an integer einsum is a slow dot on CPU, ~100x)
        cnt = jnp.sum(members[:, :, None] & ins[None, :, :], axis=1, dtype=jnp.int32)   # [G, V] inputs in v
        have_sys = jnp.any(inp[:, None, :] & hold[None, :, :], axis=2)                  # [G, V] v holds them
        have = jnp.where(jnp.asarray(ts.inp_sys)[r][:, None], have_sys, cnt >= jnp.asarray(ts.count)[r][:, None])
        have = jnp.all(have | ~jnp.asarray(ts.inp_used)[r][:, None], axis=0)        # [O] per vessel
        kind = jnp.asarray(ts.kind)[r]
        mixing = jnp.any(jnp.asarray(ts.mixing_tool)[:, None] & ex[:, None] & ins, axis=0)
        act = jnp.select([kind == KIND_MACHINE, kind == KIND_HEAT, kind == KIND_MIX],
                         [u[_TOGGLED], hot[r], mixing], jnp.zeros(o, bool))
        cut = (kind == KIND_CUT) & ex & u[_SLICED] & inp[0]                           # the cut object
        ok = jnp.where(kind == KIND_CUT, cut, jnp.asarray(ts.vessel)[r] & ex & act & have)
        out_obj = jnp.asarray(ts.out_obj)[r] & u[_FUTURE][None, :] & present[None, :]  # [H, O]
        rank = jnp.cumsum(out_obj, axis=1)
        made = jnp.any(out_obj & (rank <= jnp.asarray(ts.out_count)[r][:, None]), axis=0)   # [O]
        out_sys = jnp.asarray(ts.out_sys)[r] & present
        useful = jnp.any(made) | jnp.any(out_sys[None, :] & ~hold, axis=1)            # [O] per vessel
        ok = ok & useful
        fire_r = jnp.any(ok) & (kind != KIND_NONE)
        v = jnp.argmax(ok)
        vrow = jnp.arange(o) == v
        is_cut = kind == KIND_CUT
        used_obj = jnp.asarray(ts.inp_used)[r] & ~jnp.asarray(ts.inp_sys)[r]
        used_sys = jnp.asarray(ts.inp_used)[r] & jnp.asarray(ts.inp_sys)[r]
        consumed = jnp.where(is_cut, vrow, jnp.any(members & used_obj[:, None], axis=0) & ins[:, v])
        gone_sys = jnp.any(inp & used_sys[:, None], axis=0)                           # [O] systems used up
        # relations: outputs take their place, inputs leave
        sup = jnp.zeros(b.shape[0], bool).at[jnp.asarray(_SUPPORT_SLOTS)].set(True)
        where_cut = b[:, v, :] & sup[:, None]                                         # cut object's support
        nb = b & ~consumed[None, :, None] & ~consumed[None, None, :]
        in_v = jnp.broadcast_to(vrow[None, :], b[0].shape)                            # [x, y]: y == v (no scatter)
        placed = jnp.where(is_cut, where_cut[:, None, :], (jnp.arange(b.shape[0]) == _INSIDE)[:, None, None]
                           & in_v[None, :, :])
        nb = nb | (made[None, :, None] & placed)
        keep_sys = ~(vrow[:, None] & gone_sys[None, :] & ~is_cut)
        nb = nb.at[_CONTAINS].set(nb[_CONTAINS] & keep_sys).at[_FILLED].set(nb[_FILLED] & keep_sys)
        sys_in = jnp.where(is_cut, b[_INSIDE, v, :], vrow)                            # who gets the systems
        nb = nb.at[_CONTAINS].set(nb[_CONTAINS] | (sys_in[:, None] & out_sys[None, :]))
        # a vessel filled with an input system is filled with the outputs (boiled water fills the kettle)
        was_filled = jnp.any(inp & used_sys[:, None] & b[_FILLED, v][None, :]) & ~is_cut
        nb = nb.at[_FILLED].set(nb[_FILLED] | (vrow[:, None] & out_sys[None, :] & was_filled))
        nb = nb.at[_COVERED].set(nb[_COVERED] | ((b[_ONTOP, v, :] & is_cut)[:, None] & out_sys[None, :]))
        # unary: existence and output states
        nu = jnp.where((consumed & existed)[None, :], start, u)                       # used up as it was then
        nu = nu.at[_FUTURE].set((u[_FUTURE] | consumed) & ~made & ~out_sys).at[_REAL].set(
            (u[_REAL] & ~consumed) | made | out_sys)
        oreq, oval = jnp.asarray(ts.out_req)[r], jnp.asarray(ts.out_val)[r]
        nu = jnp.where(oreq[:, None] & made[None, :], oval[:, None], nu)
        np_ = jnp.where(made[:, None], p[v][None, :], p)
        return jax.tree_util.tree_map(lambda x, y: jnp.where(fire_r, x, y), (nb, nu, np_), (b, u, p))

    def run(carry):
        hot = heated(ts, th, present, *carry[:2])             # once, before any rule fires
        # up to the task's last rule (padding rules never fire): a trip count from the static tables, at most
        # MAX_RULES (a task has a few rules; running all 16 slots made this pass ~8x dearer for them)
        active = jnp.asarray(ts.kind) != KIND_NONE
        last = jnp.max(jnp.where(active, jnp.arange(1, active.shape[0] + 1), 0))
        return jax.lax.fori_loop(0, last, lambda r, c: one(r, c, hot), carry)   # one compiled body

    return jax.lax.cond(jnp.any(jnp.asarray(ts.kind) != KIND_NONE), run, lambda c: c, (binary, unary, pose))
