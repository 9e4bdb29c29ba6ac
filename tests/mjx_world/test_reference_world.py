"""The plain-Python reference world (mjx_world.reference) and the JAX world (mjx_world.primitives,
mjx_world.conditions, mjx_world.goal) are two implementations of one specification (the profiles table):
on seeded random action sequences over randomized instances of real activities, both profiles, with and
without action noise, and with random ability masks (so that every check of the table is reached), they must
give identical statuses, failure codes, condition values and symbolic states after every step, and the same
goal verdict at the end. A divergence points at one of the two (the message names the step and the action)."""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bt_compile import library
from bt_compile import status as S
from mjx_world import conditions, failures as F
from mjx_world.goal import compile_goal
from mjx_world.generator import sample_instances
from mjx_world.primitives import (NO_NOISE, PRIMITIVES, NoiseConfig, WorldStatics, compile_tables,
                                  statics_from_task, step_with)
from mjx_world.reference import ReferenceWorld
from mjx_world.state import WorldState
from mjx_world.particles import MAX_SOURCES as PARTICLE_SOURCES
from mjx_world.thermal import MAX_SOURCES
from mjx_world.task import load_task

ACTIVITIES = ("putting_away_Halloween_decorations", "carrying_in_groceries", "setting_mousetraps",
              "clean_a_baking_stone",     # WIPE / SOAK_* on real particle systems
              "can_beans",                # POUR from a filled stockpot, a sink that fills what is in it
              "slicing_vegetables",       # transition rules: CUT dices (slicing + dicing composed)
              "make_a_strawberry_slushie",  # a blender that blends what is in it when toggled on
              "clean_a_flat_panel_monitor",  # a rag soaked in front of a sprayer (strict)
              "setting_the_fire")         # fire (mjx_world.fire): a lighter lights paper, paper lights wood
CAPACITY = 32          # every activity is padded to it (absent slots), so one compiled program serves all
SEQUENCES = 24         # random action sequences per (activity, configuration)
STEPS = 64
CORE = ("NAVIGATE_TO", "GRASP", "RELEASE", "PLACE_ON_TOP", "PLACE_INSIDE", "PLACE_NEXT_TO", "OPEN", "CLOSE",
        "TOGGLE_ON", "TOGGLE_OFF", "WIPE", "CUT", "SOAK_UNDER", "SOAK_INSIDE", "PLACE_NEAR_HEATING_ELEMENT",
        "PLACE_UNDER", "POUR", "FOLD", "UNFOLD")
#: strict's attachment and flipping primitives: drawn among all primitives, and guided in the configurations
#: with random ability masks (attachables, hooks and screw-on parts on a third of the slots each)
ATTACHING = ("ATTACH", "HANG", "SCREW", "PUSH", "FLIP")
NOISE = NoiseConfig(per_primitive=(("PLACE_ON_TOP", 1.0), ("PLACE_INSIDE", 1.0), ("OPEN", 1.0),
                                   ("NAVIGATE_TO", 1.0)))
#: (profile, noise, random ability masks)
CONFIGS = [("omnigibson", NO_NOISE, False), ("strict", NO_NOISE, False), ("omnigibson", NOISE, False),
           ("strict", NO_NOISE, True), ("omnigibson", NO_NOISE, True)]
SYMBOLIC = ("present", "binary", "unary", "room", "held", "agent_near", "agent_room", "clock")


# ------------------------------------------------------------------------------------------ inputs
def _pad(x: np.ndarray, axes, fill, extra: int) -> np.ndarray:
    widths = [(0, 0)] * x.ndim
    for ax in axes:
        widths[ax] = (0, extra)
    return np.pad(x, widths, constant_values=fill)


def padded_state(state: WorldState, capacity: int) -> WorldState:
    """One numpy instance padded with absent slots up to ``capacity``."""
    s = jax.tree_util.tree_map(np.asarray, state)
    e = capacity - s.present.shape[0]
    return s.replace(present=_pad(s.present, [0], False, e), binary=_pad(s.binary, [1, 2], False, e),
                     unary=_pad(s.unary, [1], False, e), room=_pad(s.room, [0], -1, e),
                     pose=_pad(s.pose, [0], 0.0, e), clock=_pad(s.clock, [0], 0, e))


def random_statics(rng, capacity: int, base: WorldStatics) -> WorldStatics:
    """The task's fixedness/agent/floor with random ability masks (each ability on a third of the slots)."""
    abilities = {f: rng.random(capacity) < 1 / 3 for f in WorldStatics.__dataclass_fields__
                 if f not in ("fixed", "agent", "floor", "particles", "thermal", "transitions", "fire", "quantity",
                             "dynamic")}
    # particle tables: random tool/system abilities, so every particle check passes and fails somewhere
    parts = jax.tree_util.tree_map(lambda a: rng.random(np.shape(a)) < 1 / 3, base.particles)
    makes = np.asarray(parts.makes).copy()
    makes[np.flatnonzero(makes.any(axis=1))[PARTICLE_SOURCES:]] = False   # sources that fill, at most K
    parts = parts.replace(makes=makes)
    # thermal: random sources (stove-, oven- and fridge-like temperatures) and thresholds
    temps = np.array([-18.0, 4.0, 45.0, 100.0, 250.0, 1980.0], np.float32)
    therm = jax.tree_util.tree_map(
        lambda a: (rng.random(np.shape(a)) < 1 / 3) if np.asarray(a).dtype == bool
        else rng.choice(temps, np.shape(a)).astype(np.float32), base.thermal)
    src = np.asarray(therm.source).copy()
    src[np.flatnonzero(src)[MAX_SOURCES:]] = False          # the dynamics consider at most MAX_SOURCES
    fire = base.fire
    if fire.active:      # fire: random flammables and ignition / fire temperatures (only where it is tracked)
        fire = fire.replace(flammable=rng.random(capacity) < 1 / 2,
                            ignition_c=rng.choice(temps, capacity).astype(np.float32),
                            fire_c=rng.choice(temps, capacity).astype(np.float32))
    # ambient cooling on (mjx_world.ambient): objects the random sources heat or freeze count down afterwards
    return base.replace(**abilities, particles=parts, thermal=therm.replace(source=src, ambient=True), fire=fire,
                        dynamic=True)


def _pick(rng, items):
    """``rng.choice(items)`` for a 1-D ``items``: the same draw from the same stream, ~5x faster (Generator.choice
    draws one ``integers(len(items))``)."""
    return items[rng.integers(len(items))]


def random_argument(rng, world: ReferenceWorld) -> int:
    """Mostly a present object; sometimes the held object, the agent's target, no object, an unresolvable
    name (-2) or an absent slot."""
    u = rng.random()
    present = np.flatnonzero(world.present)
    if u < 0.6 or not present.size:
        return int(_pick(rng, present)) if present.size else -1
    if u < 0.72:
        return world.held
    if u < 0.8:
        return world.agent_near
    if u < 0.87:
        return -1
    if u < 0.93:
        return -2
    absent = np.flatnonzero(~world.present)
    return int(_pick(rng, absent)) if absent.size else -2


def random_primitive(rng) -> int:
    """A core primitive mostly; sometimes a ghost primitive or an unknown leaf (-1)."""
    u = rng.random()
    if u < 0.9:
        return PRIMITIVES.index(CORE[rng.integers(len(CORE))])
    if u < 0.96:
        return int(rng.integers(len(PRIMITIVES)))
    return -1


_PARTICLE_ROWS = {"WIPE": ("covered",), "SOAK_INSIDE": ("contains", "filled"), "SOAK_UNDER": ("insource",),
                  "POUR": ("contains", "filled", "insource")}


def transition_action(rng, world: ReferenceWorld, st: WorldStatics):
    """An action toward a transition rule: grasp a slicer or a rule input, CUT an input of a cutting rule,
    put the held object into a rule's vessel, or toggle a vessel (a blender) on."""
    tr = jax.tree_util.tree_map(np.asarray, st.transitions)
    r = int(_pick(rng, np.flatnonzero(tr.kind != 0)))
    inputs = np.flatnonzero(tr.inp[r].any(axis=0) & world.present)
    vessels = np.flatnonzero(tr.vessel[r] & world.present)
    u = rng.random()
    if tr.kind[r] == 1:                         # cut: hold a slicer, cut an input (near it in strict)
        slicers = np.flatnonzero(np.asarray(st.slicer) & world.present)
        if (world.held < 0 or not st.slicer[world.held]) and slicers.size:
            return PRIMITIVES.index("GRASP"), int(_pick(rng, slicers))
        if inputs.size:
            t = world.agent_near if (u < 0.4 and world.agent_near in inputs) else int(_pick(rng, inputs))
            return (PRIMITIVES.index("CUT") if u < 0.4 or world.agent_near == t else PRIMITIVES.index("NAVIGATE_TO")), int(t)
        return None
    if world.held >= 0 and vessels.size and u < 0.5:
        return PRIMITIVES.index(("PLACE_INSIDE", "POUR")[int(rng.random() < 0.3)]), int(_pick(rng, vessels))
    if u < 0.75 and inputs.size:
        return PRIMITIVES.index("GRASP"), int(_pick(rng, inputs))
    if vessels.size:
        return PRIMITIVES.index(("TOGGLE_ON", "OPEN", "NAVIGATE_TO")[rng.integers(3)]), int(_pick(rng, vessels))
    return None


def attach_action(rng, world: ReferenceWorld, st: WorldStatics):
    """An action toward ATTACH / HANG / SCREW (hold an attachable, join it to an attachable, a hook or a
    fixture) or FLIP / PUSH (at the agent's target); None if the task has no attachable."""
    attachable = np.flatnonzero(np.asarray(st.attachable) & world.present)
    if not attachable.size:
        return None
    u = rng.random()
    if u < 0.2 and world.agent_near >= 0:
        return PRIMITIVES.index(("FLIP", "PUSH")[int(rng.random() < 0.5)]), world.agent_near
    if world.held < 0 or not st.attachable[world.held]:
        return PRIMITIVES.index("GRASP"), int(_pick(rng, attachable))
    name = ("ATTACH", "HANG", "SCREW")[rng.integers(3)]
    if name == "HANG":
        hooks = np.flatnonzero((np.asarray(st.hook) | np.asarray(st.fixed)) & world.present)
        return PRIMITIVES.index(name), int(_pick(rng, hooks if hooks.size and u < 0.7 else attachable))
    return PRIMITIVES.index(name), int(_pick(rng, attachable))


def particle_action(rng, world: ReferenceWorld, st: WorldStatics):
    """A particle-directed action, so that WIPE / SOAK_* also get past their first checks: grasp a particle
    remover or something that holds particles, or a particle primitive on an object that has particles of its
    kind (POUR: onto a random object; None if there is none)."""
    from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
    removers = np.flatnonzero(np.asarray(st.particle_remover) & world.present)
    if rng.random() < 0.35 and removers.size:
        return PRIMITIVES.index("GRASP"), int(_pick(rng, removers))
    name = ("WIPE", "SOAK_INSIDE", "SOAK_UNDER", "POUR")[rng.integers(4)]
    if name == "POUR":
        holders = np.zeros(world.capacity, bool)
        for rel in _PARTICLE_ROWS[name]:
            holders |= world.binary[BINARY_SLOT[rel]].any(axis=1)
        holders |= np.asarray(st.particles.makes).any(axis=1) | np.asarray(st.particles.applies).any(axis=1)
        holders &= world.present
        if world.held < 0 or not holders[world.held]:
            return (PRIMITIVES.index("GRASP"), int(_pick(rng, np.flatnonzero(holders)))) if holders.any() else None
        near = world.agent_near >= 0 and rng.random() < 0.6          # strict: POUR needs the agent there
        return PRIMITIVES.index(name), int(world.agent_near if near else _pick(rng, np.flatnonzero(world.present)))
    has = np.zeros(world.capacity, bool)
    for rel in _PARTICLE_ROWS[name]:
        has |= world.binary[BINARY_SLOT[rel]].any(axis=1)
    if name == "SOAK_UNDER":
        has |= np.asarray(st.particles.makes).any(axis=1)
    cands = np.flatnonzero(has & world.present)
    if not cands.size:
        return None
    t = int(_pick(rng, cands))
    if name == "SOAK_UNDER":          # a sink / sprayer runs only when on, with a tool in hand; strict: go there
        off = np.asarray(st.toggleable)[t] and not world.unary[UNARY_SLOT["toggled_on"], t]
        if off and world.held < 0:
            return PRIMITIVES.index("TOGGLE_ON"), t
        if removers.size and world.held not in removers:
            return PRIMITIVES.index("GRASP"), int(_pick(rng, removers))
        if world.agent_near != t:
            return PRIMITIVES.index("NAVIGATE_TO"), t
    return PRIMITIVES.index(name), t


def fire_action(rng, world: ReferenceWorld, st: WorldStatics):
    """A step towards a fire (mjx_world.fire): grasp something flammable, go to a heat source, hold it to the
    source's element or put it on something burning, light the source."""
    from mjx_world.predicates import UNARY_SLOT
    flam = np.flatnonzero(np.asarray(st.fire.flammable) & world.present)
    src = np.flatnonzero(np.asarray(st.thermal.source) & world.present)
    if not len(flam) or not len(src):
        return None
    burning = np.flatnonzero(world.unary[UNARY_SLOT["on_fire"]] & world.present)
    u = rng.random()
    if world.held >= 0:
        if len(burning) and u < 0.4:
            return PRIMITIVES.index("PLACE_ON_TOP"), int(_pick(rng, burning))
        name = "NAVIGATE_TO" if u < 0.7 else "PLACE_NEAR_HEATING_ELEMENT"
        return PRIMITIVES.index(name), int(_pick(rng, src))
    name = "TOGGLE_ON" if u < 0.3 else "NAVIGATE_TO" if u < 0.5 else "GRASP"
    return PRIMITIVES.index(name), int(_pick(rng, src if u < 0.5 else flam))


def pour_action(rng, world: ReferenceWorld, st: WorldStatics):
    """strict: a step towards a POUR that takes something out of its source (mjx_world.quantity): hold an
    object that contains or is filled with a system, go to a fillable object, pour at it; None elsewhere."""
    from mjx_world.predicates import BINARY_SLOT
    if world.profile != "strict":
        return None
    holds = (world.binary[BINARY_SLOT["contains"]] | world.binary[BINARY_SLOT["filled"]]).any(axis=1)
    holders = np.flatnonzero(holds & world.present & ~np.asarray(st.fixed))
    targets = np.flatnonzero(np.asarray(st.fillable) & world.present)
    if world.held < 0 or not holds[world.held]:
        return (PRIMITIVES.index("GRASP"), int(_pick(rng, holders))) if holders.size else None
    if world.agent_near < 0 or world.agent_near == world.held or rng.random() < 0.4:
        return (PRIMITIVES.index("NAVIGATE_TO"), int(_pick(rng, targets))) if targets.size else None
    return PRIMITIVES.index("POUR"), world.agent_near


def _symbolic(world: ReferenceWorld) -> dict:
    """The :data:`SYMBOLIC` fields of ``world`` with the dtypes of its :meth:`~ReferenceWorld.state` (copies;
    without building and packing a WorldState per step, which took half of the rollouts' time)."""
    return dict(present=world.present.copy(), binary=world.binary.copy(), unary=world.unary.copy(),
                room=world.room.copy(), held=np.int32(world.held), agent_near=np.int32(world.agent_near),
                agent_room=np.int32(world.agent_room), clock=world.clock.astype(np.uint8))


def every_pass(st: WorldStatics) -> WorldStatics:
    """``st`` with every after-step pass traced (ambient clocks, fire, cut-fill quantities), for statics that
    have some (``dynamic``). Those passes are skipped at trace time where the task has nothing for them
    (static flags of :class:`WorldStatics`). A skipped pass is traced here over what makes it a no-op: the
    ambient pass as it is (without a source or an init hot / frozen object nothing cools), fire with nothing
    flammable (its tables hold bddl's flammables whether or not the goal names ``on_fire``), the cut-fill pass
    with nothing that dices. The JAX side runs every dynamic configuration this way against the reference
    world, which keeps the task's own flags: the comparison also checks that each skipped pass is a no-op, and
    the module compiles its rollout for two shapes of the statics instead of one per combination of flags
    (five)."""
    if not st.dynamic:
        return st
    fire, qu = st.fire, st.quantity
    if not fire.active:
        fire = fire.replace(flammable=np.zeros_like(np.asarray(fire.flammable)), active=True)
    if not qu.active:
        qu = qu.replace(dices_into=np.zeros_like(np.asarray(qu.dices_into)), active=True)
    return st.replace(thermal=st.thermal.replace(ambient=True), fire=fire, quantity=qu)


def reference_rollout(world: ReferenceWorld, rng, steps: int, st: WorldStatics, attaching: bool = False):
    """Drive the reference world with random actions chosen from its own state; after each step also query a
    random condition. Returns the actions (the JAX world replays them) and the per-step outcomes."""
    prims, args, cids, cargs = [], [], [], []
    out = {k: [] for k in ("status", "code", "cond", *SYMBOLIC)}
    for _ in range(steps):
        p = random_primitive(rng)
        a = (random_argument(rng, world), random_argument(rng, world) if rng.random() < 0.3 else -1)
        u = rng.random()
        guided = (particle_action(rng, world, st) if u < 0.15 else
                  transition_action(rng, world, st) if u < 0.3 and st.transitions.active else
                  attach_action(rng, world, st) if attaching and 0.3 <= u < 0.38 else
                  fire_action(rng, world, st) if st.fire.active and 0.38 <= u < 0.55 else
                  pour_action(rng, world, st) if 0.55 <= u < 0.62 else None)
        if guided is not None:
            p, a = guided[0], (guided[1], -1)
        status, code = world.step(p, a)
        c = int(rng.integers(len(library.CONDITIONS)))
        ca = (random_argument(rng, world), random_argument(rng, world) if rng.random() < 0.5 else -1)
        cond = world.condition(library.CONDITIONS[c], ca)
        prims.append(p), args.append(a), cids.append(library.CONDITION_BASE + c), cargs.append(ca)
        out["status"].append(status), out["code"].append(code)
        out["cond"].append(S.SUCCESS if cond else S.FAILURE)
        for k, v in _symbolic(world).items():
            out[k].append(v)
    actions = tuple(np.asarray(x, np.int32) for x in (prims, args, cids, cargs))
    final = world.state()
    assert all(np.array_equal(v, getattr(final, k)) for k, v in _symbolic(world).items())   # the same view
    return actions, {k: np.stack(v) for k, v in out.items()}, final


# ------------------------------------------------------------------------------------------ JAX side
@functools.lru_cache(maxsize=None)
def _jax_rollout():
    """jit(vmap(scan)): the JAX world replaying [B, L] actions from [B] initial states (one jitted function for the
    module: it compiles once per shape of the statics, 2 for the 45 configurations (:func:`every_pass`), not once
    per call)."""

    def one(state, prims, args, cids, cargs, keys, st, tb, probs):
        def body(s, x):
            p, a, c, ca, k = x
            s, status, code = step_with(s, p, a, k, st, tb, probs)
            cond = conditions.condition_status(s, c, ca)
            rec = dict(status=status, code=code, cond=cond, present=s.present, binary=s.binary, unary=s.unary,
                       room=s.room, held=s.held, agent_near=s.agent_near, agent_room=s.agent_room, clock=s.clock)
            return s, rec

        return jax.lax.scan(body, state, (prims, args, cids, cargs, keys))

    return jax.jit(jax.vmap(one, in_axes=(0, 0, 0, 0, 0, 0, None, None, None)))


def _stack(items):
    return jax.tree_util.tree_map(lambda *xs: np.stack(xs), *items)


@functools.lru_cache(maxsize=None)
def _instances(activity: str, n: int):
    task = load_task(activity)
    inst = sample_instances(task, jax.random.PRNGKey(7), n)
    return task, [padded_state(jax.tree_util.tree_map(lambda x, i=i: x[i], inst), CAPACITY) for i in range(n)]


def _compare(activity, config, ref, jx, actions):
    """Assert step-by-step equality; the message names the first diverging step, action and field."""
    prims, args = actions[0], actions[1]
    for k in ("status", "code", "cond", *SYMBOLIC):
        a, b = ref[k], np.asarray(jx[k])
        if a.shape != b.shape or not np.array_equal(a, b):
            bad = np.argwhere((a != b).reshape(a.shape[0], a.shape[1], -1).any(-1))
            seq, step = (int(v) for v in bad[0])
            p = int(prims[seq, step])
            name = PRIMITIVES[p] if 0 <= p < len(PRIMITIVES) else f"leaf {p}"
            pytest.fail(f"{activity} {config}: sequence {seq} step {step} {name}{tuple(args[seq, step])}: "
                        f"{k} differs (reference {a[seq, step].tolist() if a[seq, step].size < 8 else '...'}, "
                        f"jax {b[seq, step].tolist() if b[seq, step].size < 8 else '...'}; reference code "
                        f"{F.name(ref['code'][seq, step])}, jax code {F.name(int(np.asarray(jx['code'])[seq, step]))})")


@pytest.fixture(scope="module")
def rollouts():
    """Every (activity, configuration): the reference rollouts, the JAX replay and the final states."""
    out = []
    for ai, activity in enumerate(ACTIVITIES):
        task, states = _instances(activity, SEQUENCES)
        base = statics_from_task(task).padded(CAPACITY)
        for ci, (profile, noise, random_masks) in enumerate(CONFIGS):
            rng = np.random.default_rng(1000 * ai + ci)
            st = random_statics(rng, CAPACITY, base) if random_masks else base
            worlds = [ReferenceWorld(task, profile, s, noise=noise, statics=st) for s in states]
            runs = [reference_rollout(w, rng, STEPS, st, attaching=random_masks) for w in worlds]
            actions = tuple(np.stack(x) for x in zip(*(r[0] for r in runs)))
            ref = {k: np.stack([r[1][k] for r in runs]) for k in runs[0][1]}
            keys = jax.random.split(jax.random.PRNGKey(ci), SEQUENCES * STEPS).reshape(SEQUENCES, STEPS, -1)
            final_j, jx = _jax_rollout()(_stack(states), *actions, keys, every_pass(st), compile_tables(profile),
                                         jnp.asarray(noise.table()))
            out.append(dict(activity=activity, task=task, config=(profile, noise.active, random_masks),
                            ref=ref, jax=jx, actions=actions, worlds=worlds, final_jax=final_j))
    return out


def test_reference_and_jax_world_agree_step_by_step(rollouts):
    for r in rollouts:
        _compare(r["activity"], r["config"], r["ref"], r["jax"], r["actions"])


def test_final_poses_agree(rollouts):
    """Positions follow the relations in both worlds (agent and objects, float32 tolerance)."""
    for r in rollouts:
        for i, w in enumerate(r["worlds"]):
            np.testing.assert_allclose(w.pose, np.asarray(r["final_jax"].pose[i]), atol=1e-4,
                                       err_msg=f"{r['activity']} {r['config']} sequence {i}")
            np.testing.assert_allclose(w.agent_pos, np.asarray(r["final_jax"].agent_pos[i]), atol=1e-4)


def test_goal_of_the_reference_world_is_the_compiled_goal(rollouts):
    """The reference world's Python goal evaluation gives the JAX goal's terms on every final state."""
    for r in rollouts:
        task = r["task"]
        o = task.capacity
        goal = jax.jit(jax.vmap(compile_goal(task)))
        finals = _stack([jax.tree_util.tree_map(np.asarray, w.state()) for w in r["worlds"]])
        finals = finals.replace(present=finals.present[:, :o], binary=finals.binary[:, :, :o, :o],
                                unary=finals.unary[:, :, :o], room=finals.room[:, :o], pose=finals.pose[:, :o])
        sat, terms = (np.asarray(x) for x in goal(finals))
        ref = [w.goal() for w in r["worlds"]]
        assert sat.tolist() == [g[0] for g in ref], r["activity"]
        assert terms.tolist() == [list(g[1]) for g in ref], r["activity"]


def test_the_random_sequences_reach_the_whole_table(rollouts):
    """Not vacuous: every core primitive succeeds somewhere, and most failure codes occur."""
    succeeded, codes = set(), set()
    for r in rollouts:
        prims, ref = r["actions"][0], r["ref"]
        succeeded |= {PRIMITIVES[p] for p in prims[ref["status"] == S.SUCCESS] if p >= 0}
        codes |= set(ref["code"].ravel().tolist())
    assert set(CORE) - {"PLACE_UNDER"} <= succeeded, set(CORE) - succeeded
    assert set(ATTACHING) <= succeeded, set(ATTACHING) - succeeded
    assert {F.name(c) for c in codes} >= {
        "none", "hand_full", "hand_empty", "not_openable", "not_toggleable", "container_closed", "object_unknown",
        "not_reachable", "holding_blocks_action", "unknown_primitive", "not_implemented", "missing_argument",
        "not_graspable", "noise", "placement_failed", "tool_required", "target_lacks_ability", "no_particles",
        "tool_cannot_remove", "tool_not_ready"}


def test_the_random_sequences_fire_transition_rules(rollouts):
    """Not vacuous for transitions: in the rule activities some future slot becomes real (a blended smoothie,
    a diced vegetable) and some input leaves the scene."""
    from mjx_world.predicates import UNARY_SLOT
    made = used = 0
    for r in rollouts:
        if r["activity"] not in ("slicing_vegetables", "make_a_strawberry_slushie"):
            continue
        fut = r["ref"]["unary"][:, :, UNARY_SLOT["future"]]            # [sequences, steps, O]
        made += int((fut[:, :-1] & ~fut[:, 1:]).sum())
        used += int((~fut[:, :-1] & fut[:, 1:]).sum())
    assert made > 0 and used > 0, (made, used)


def test_the_random_sequences_start_fires(rollouts):
    """Not vacuous for fire: in setting_the_fire some object catches fire in both worlds (they agree step by
    step, checked above)."""
    from mjx_world.predicates import UNARY_SLOT
    lit = sum(int(r["ref"]["unary"][:, -1, UNARY_SLOT["on_fire"]].sum()) for r in rollouts
              if r["activity"] == "setting_the_fire")
    assert lit > 0


def test_the_random_sequences_shed(rollouts):
    """Not vacuous for shedding (strict FLIP, mjx_world.particles.shedding): some flipped object loses a system
    that falls off it, and keeps one that does not (the worlds agree step by step, checked above)."""
    from mjx_world.predicates import BINARY_SLOT
    cov, flip = BINARY_SLOT["covered"], PRIMITIVES.index("FLIP")
    shed = kept = 0
    for r in rollouts:
        prims, args, b = r["actions"][0], r["actions"][1], r["ref"]["binary"]
        sheds = np.asarray(r["worlds"][0]._pt.sheds, bool)
        for q, k in np.argwhere((prims == flip) & (r["ref"]["status"] == S.SUCCESS)):
            if k == 0:
                continue
            t = int(args[q, k, 0])
            before, after = b[q, k - 1, cov, t], b[q, k, cov, t]
            shed += int((before & ~after & sheds).any())
            kept += int((before & after & ~sheds).any())
    assert shed > 0 and kept > 0, (shed, kept)


def test_reference_world_reset_copies_and_restarts():
    task, (state, *_) = _instances(ACTIVITIES[1], SEQUENCES)
    before = np.array(state.binary)
    w = ReferenceWorld(task, "omnigibson", state)
    movable = int(np.flatnonzero(w.present & ~np.asarray(statics_from_task(task).padded(CAPACITY).fixed))[0])
    assert w.step("GRASP", (movable, -1)) == (S.SUCCESS, F.NONE) and w.held == movable
    assert np.array_equal(np.asarray(state.binary), before)          # the caller's instance is untouched
    w.reset(state)
    assert w.held == -1 and np.array_equal(w.binary, before)


def test_the_random_sequences_soak_tools_at_sprayers(rollouts):
    """Not vacuous for sprayers: in strict, some SOAK_UNDER aimed at an atomizer succeeds (and none does in
    omnigibson)."""
    from mjx_world.particles import tables_from_task
    done = {}
    for r in rollouts:
        if r["activity"] != "clean_a_flat_panel_monitor":
            continue
        applier = np.zeros(CAPACITY, bool)
        applier[: r["task"].capacity] = tables_from_task(r["task"]).applier
        prims, args = r["actions"][0], r["actions"][1]
        hit = (prims == PRIMITIVES.index("SOAK_UNDER")) & applier[np.clip(args[..., 0], 0, CAPACITY - 1)] \
            & (args[..., 0] >= 0) & (r["ref"]["status"] == S.SUCCESS)
        done[r["config"][0]] = done.get(r["config"][0], 0) + int(hit.sum())
    assert done["strict"] > 0 and done["omnigibson"] == 0, done


def test_the_random_sequences_cool_thaw_and_empty_sources(rollouts):
    """Not vacuous for ambient cooling (mjx_world.ambient: random sources with ambient on) and for POUR
    emptying its source (mjx_world.quantity): somewhere a hot or frozen object's count runs out and the state
    lapses, and somewhere a successful strict POUR leaves the held object without a system it contained."""
    from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
    lapsed = emptied = 0
    pour = PRIMITIVES.index("POUR")
    for r in rollouts:
        ref = r["ref"]
        clock, u = ref["clock"], ref["unary"]                      # [seq, step, O], [seq, step, NU, O]
        held = (u[:, :-1, UNARY_SLOT["hot"]] | u[:, :-1, UNARY_SLOT["frozen"]]) & (clock[:, :-1] == 1)
        lapsed += int((held & (clock[:, 1:] == 0) & ~u[:, 1:, UNARY_SLOT["hot"]] & ~u[:, 1:, UNARY_SLOT["frozen"]]).sum())
        if r["config"][0] != "strict":
            continue
        c = ref["binary"][:, :, BINARY_SLOT["contains"]] | ref["binary"][:, :, BINARY_SLOT["filled"]]
        for q, k in np.argwhere((r["actions"][0] == pour) & (ref["status"] == S.SUCCESS)):
            if k and ref["held"][q, k - 1] >= 0:
                h = ref["held"][q, k - 1]
                emptied += int((c[q, k - 1, h] & ~c[q, k, h]).any())
    assert lapsed > 0 and emptied > 0, (lapsed, emptied)


def test_the_random_sequences_soak_poured_removers_and_stack_in_containers(rollouts):
    """Not vacuous for issue #15's semantics: somewhere a successful strict POUR saturates its target (a
    particle remover takes up what is poured on it), and somewhere a successful strict PLACE_ON_TOP onto an
    object inside a container puts the placed object inside that container too."""
    from mjx_world.predicates import BINARY_SLOT
    pour, ontop = PRIMITIVES.index("POUR"), PRIMITIVES.index("PLACE_ON_TOP")
    sat, inside = BINARY_SLOT["saturated"], BINARY_SLOT["inside"]
    soaked = stacked = 0
    for r in rollouts:
        if r["config"][0] != "strict":
            continue
        ref = r["ref"]
        prims, args = r["actions"][0], r["actions"][1]
        for q, k in np.argwhere(((prims == pour) | (prims == ontop)) & (ref["status"] == S.SUCCESS)):
            t = int(args[q, k, 0])
            if not k or not 0 <= t < CAPACITY:
                continue
            b0, b1 = ref["binary"][q, k - 1], ref["binary"][q, k]
            if prims[q, k] == pour:
                soaked += int((b1[sat, t] & ~b0[sat, t]).any())
            else:
                h = int(ref["held"][q, k - 1])
                stacked += int(h >= 0 and b0[inside, t].any() and (b1[inside, h] & b0[inside, t]).any())
    assert soaked > 0 and stacked > 0, (soaked, stacked)
