"""mjx_world.generator: instance 0 is the canonical init; other keys vary what the init leaves open and keep
every init literal true, as bddl's own evaluation (TrivialBackend) judges it."""
from __future__ import annotations

import functools
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from bddl.activity import Conditions

from mjx_world import generator as gen
from mjx_world.goal import init_literal_fn
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.primitives import statics_from_task
from mjx_world.task import load_task
from test_goal_vs_bddl import bddl_evaluate

M = 64
# 10 thesis activities: one and two rooms, wildcards, free open/toggled states, multi-room distractors.
ACTIVITIES = (
    "turning_on_radio", "picking_up_trash", "putting_away_Halloween_decorations", "setting_mousetraps",
    "hiding_Easter_eggs", "putting_up_Christmas_decorations_inside", "loading_the_car", "carrying_in_groceries",
    "bringing_water", "tidying_bedroom",
)


@functools.lru_cache(maxsize=None)
def _instances(activity: str):
    task = load_task(activity)
    batch = gen.sample_instances(task, jax.random.PRNGKey(7), M)
    return task, jax.tree_util.tree_map(np.asarray, batch)


def _at(batch, k):
    return jax.tree_util.tree_map(lambda x: x[k], batch)


def bddl_init_conjuncts(task, present: np.ndarray) -> list:
    """bddl's parsed ``:init`` (minus ``inroom``, which bddl's trivial backend skips) with each wildcard
    ``X_*`` expanded over its slots present in the instance, as OmniGibson binds it."""
    out = []
    for lit in Conditions(task.activity, task.problem, "omnigibson").parsed_initial_conditions:
        neg = lit[0] == "not"
        pred, *args = lit[1] if neg else lit
        if pred == "inroom":
            continue
        options = [[task.object_names[s] for s in task.wildcards[a] if present[s]] if a in task.wildcards else [a]
                   for a in args]
        for combo in itertools.product(*options):
            atom = [pred, *combo]
            out.append(["not", atom] if neg else atom)
    return out


def _bddl_holds(task, state) -> tuple[bool, int]:
    conj = bddl_init_conjuncts(task, state.present)
    ok, sat = bddl_evaluate(task, state.present, state.unary, state.binary, conditions=conj)
    return ok, len(conj) - len(sat)


@pytest.mark.parametrize("activity", ACTIVITIES)
def test_every_init_literal_holds_in_every_instance(activity):
    """64 instances (the canonical one and 63 sampled): the goal compiler's init check and bddl's evaluation
    of the init (wildcards expanded over present slots) both say every literal holds."""
    task, batch = _instances(activity)
    ours = np.asarray(jax.jit(jax.vmap(init_literal_fn(task)))(batch))
    assert ours.shape == (M, len(task.init)) and ours.all(), [task.literal_str(task.init[i])
                                                             for i in np.flatnonzero(~ours.all(0))]
    for k in range(M):
        ok, n_false = _bddl_holds(task, _at(batch, k))
        assert ok, (activity, k, n_false)
    # canonical poses and rooms agree with the relations: objects share their support's room
    s = _at(batch, 0)
    for lit in task.init:
        if lit.positive and lit.pred in ("ontop", "inside") and s.room[lit.args[1]] >= 0:
            assert s.room[lit.args[0]] == s.room[lit.args[1]], task.literal_str(lit)


def test_the_checks_can_fail():
    """Breaking one positive and one negative init literal is caught by both checks."""
    task, batch = _instances("carrying_in_groceries")
    s = _at(batch, 5)
    pos = next(l for l in task.init if l.positive and l.pred == "inside")
    binary = np.array(s.binary)            # state.binary is an unpacked copy of the bit rows
    binary[BINARY_SLOT[pos.pred], pos.args[0], pos.args[1]] = False
    broken = s.replace(binary=binary)
    assert _bddl_holds(task, broken) == (False, 1)
    assert np.asarray(init_literal_fn(task)(broken)).sum() == len(task.init) - 1
    task, batch = next(_instances(a) for a in ACTIVITIES
                       if any(not l.positive and len(l.args) == 1 for l in load_task(a).init))
    s = _at(batch, 5)
    neg = next(l for l in task.init if not l.positive and len(l.args) == 1)
    u = s.unary.copy()
    u[UNARY_SLOT[neg.pred], neg.args[0]] = True
    flipped = s.replace(unary=u)
    assert _bddl_holds(task, flipped) == (False, 1)
    assert not np.asarray(init_literal_fn(task)(flipped)).all()


def test_instance0_is_the_canonical_state():
    for activity in ("carrying_in_groceries", "setting_mousetraps"):
        task, batch = _instances(activity)
        canon = gen.canonical_state(task)
        for name, a, b in zip(canon.__dataclass_fields__, jax.tree_util.tree_leaves(canon),
                              jax.tree_util.tree_leaves(_at(batch, 0))):
            np.testing.assert_array_equal(np.asarray(a), b, err_msg=name)
        fixed = gen.make_generator(task, randomize=False)(jax.random.PRNGKey(3))
        assert all(np.array_equal(a, b) for a, b in zip(jax.tree_util.tree_leaves(canon),
                                                        jax.tree_util.tree_leaves(fixed)))
        # canonical = OmniGibson's load defaults: every optional wildcard slot off, everything free closed/off
        assert not np.asarray(canon.present)[task.optional].any()
        for c in task.init_choices:
            if c.kind == "unary_free":
                assert not bool(canon.unary[UNARY_SLOT[c.pred], c.slots[0]]), (c.pred, c.slots)


def test_sampled_instances_vary_what_the_init_leaves_open():
    task, batch = _instances("carrying_in_groceries")
    rest = jax.tree_util.tree_map(lambda x: x[1:], batch)
    # different keys give different instances
    flat = np.concatenate([rest.present, rest.unary.reshape(M - 1, -1), rest.binary.reshape(M - 1, -1),
                           rest.room, rest.pose.reshape(M - 1, -1)], axis=1)
    assert len({r.tobytes() for r in flat}) == M - 1
    # wildcard extras: the optional fridge is on in some instances and off in others
    extra = task.wildcards["electric_refrigerator.n.01_*"][1]
    assert 0.2 < rest.present[:, extra].mean() < 0.8
    # free open states are fair coins; closed is always the complement for openables
    st = statics_from_task(task)
    for c in task.init_choices:
        if c.kind == "unary_free" and c.pred == "open" and task.default_present[c.slots[0]]:
            assert 0.2 < rest.unary[:, UNARY_SLOT["open"], c.slots[0]].mean() < 0.8, task.object_names[c.slots[0]]
    np.testing.assert_array_equal(rest.unary[:, UNARY_SLOT["closed"]],
                                  st.openable[None] & ~rest.unary[:, UNARY_SLOT["open"]])
    # the agent starts at different places of its room
    assert np.unique(rest.agent_pos[:, :2].round(3), axis=0).shape[0] == M - 1
    assert (np.abs(rest.agent_pos - batch.agent_pos[0]) <= gen.AGENT_JITTER_M + 1e-6).all()


def test_distractors_stand_in_allowed_rooms_on_their_supports():
    task, batch = _instances("bringing_water")
    st = statics_from_task(task)
    rooms_seen = set()
    for c in (c for c in task.init_choices if c.kind == "distractor"):
        d = c.slots[0]
        pres = batch.present[1:, d]
        assert 0.5 < pres.mean() < 0.95
        for k in range(1, M):
            r = int(batch.room[k, d])
            assert r in c.rooms, (task.object_names[d], r, c.rooms)
            # on its support, or inside it when the support is furniture with an interior
            holds = batch.binary[k, BINARY_SLOT["ontop"], d] | batch.binary[k, BINARY_SLOT["inside"], d]
            support = np.flatnonzero(holds)
            assert support.size == 1 and (st.fixed | st.floor)[support[0]] and batch.present[k, support[0]]
            assert batch.room[k, support[0]] == r
            rooms_seen.add((d, r))
        if len(c.rooms) > 1:
            assert {r for dd, r in rooms_seen if dd == d} == set(c.rooms)   # every allowed room gets used
    supports = {int(np.argmax(batch.binary[k, BINARY_SLOT["ontop"], d] | batch.binary[k, BINARY_SLOT["inside"], d]))
                for k in range(M)
                for d in (c.slots[0] for c in task.init_choices if c.kind == "distractor")}
    assert any(st.fixed[s] and not st.floor[s] for s in supports) and any(st.floor[s] for s in supports)


def test_single_instance_equals_its_batch_row():
    """jit(generator)(key_k) equals row k of the vmapped batch (vmap vs loop); same key, same instance."""
    task, batch = _instances("setting_mousetraps")
    g = jax.jit(gen.make_generator(task))
    keys = jax.random.split(jax.random.PRNGKey(7), M - 1)
    for k in (0, 17, M - 2):
        one = g(keys[k])
        for name, x, y in zip(one.__dataclass_fields__, jax.tree_util.tree_leaves(one),
                              jax.tree_util.tree_leaves(_at(batch, k + 1))):
            np.testing.assert_allclose(np.asarray(x), y, atol=1e-6, err_msg=name)
    assert one.pose.dtype == jnp.float32 and one.present.shape == (task.capacity,)
    again = gen.sample_instances(task, jax.random.PRNGKey(7), M)
    np.testing.assert_array_equal(np.asarray(again.binary), batch.binary)


def _ontop(state, task, a: str, b: str) -> bool:
    return bool(np.asarray(state.binary)[BINARY_SLOT["ontop"], task.slot(a), task.slot(b)])


def test_fixed_furniture_stands_on_its_rooms_ground():
    """An inroom-bound piece of furniture is ontop every ground object of its room (a garden's floor and
    driveway), in the canonical and in every sampled instance, as bddl judges it; a goal that says so
    (``ontop ?car ?driveway``) holds from the start. No ground of another room, none for the room's shell."""
    task = load_task("packing_cleaning_suppies_into_car")   # car, floor, driveway: all inroom garden
    batch = jax.tree_util.tree_map(np.asarray, gen.sample_instances(task, jax.random.PRNGKey(1), 8))
    for k in range(8):
        s = _at(batch, k)
        assert _ontop(s, task, "car.n.01_1", "driveway.n.01_1") and _ontop(s, task, "car.n.01_1", "floor.n.01_1")
        ok, _ = bddl_evaluate(task, s.present, s.unary, s.binary,
                              conditions=[["ontop", "car.n.01_1", "driveway.n.01_1"]])
        assert ok and _bddl_holds(task, s)[0]
    assert bool(np.asarray(jax.jit(init_literal_fn(task))(_at(batch, 0))).all())
    # vacuuming_vehicles binds the car to the garden and its only floor to the garage: the car is not on it
    task = load_task("vacuuming_vehicles")
    assert not _ontop(gen.canonical_state(task), task, "car.n.01_1", "floor.n.01_1")
    # opening_windows: windows and doors are the room's shell, not furniture on its floor
    task = load_task("opening_windows")
    st = statics_from_task(task)
    pairs = gen._ground_pairs(task, st, task.init)
    shell = [i for i in range(task.n_objects) if "window" in task.synsets[i] or "door" in task.synsets[i]]
    assert shell and not {i for i, _ in pairs} & set(shell)


def test_ground_support_yields_to_the_init():
    """A piece the init puts on or in something else is not also on the floor, and a negative init literal
    ``(not (ontop x floor))`` keeps it off that floor (bddl's activities have neither for inroom furniture
    today; the rule must not contradict one that did)."""
    from mjx_world.task import Literal
    task = load_task("putting_food_in_fridge")
    st = statics_from_task(task)
    pairs = gen._ground_pairs(task, st, task.init)
    fridge, floor = task.slot("electric_refrigerator.n.01_1"), task.slot("floor.n.01_1")
    cabinet = task.slot("cabinet.n.01_1")
    assert (fridge, floor) in pairs and (cabinet, floor) in pairs
    on_cabinet = gen._ground_pairs(task, st, task.init + (Literal("ontop", (fridge, cabinet), True),))
    assert (fridge, floor) not in on_cabinet and (cabinet, floor) in on_cabinet
    negated = gen._ground_pairs(task, st, task.init + (Literal("ontop", (fridge, floor), False),))
    assert (fridge, floor) not in negated and (cabinet, floor) in negated
    assert not any(task.is_agent[i] or st.floor[i] or not st.fixed[i] for i, _ in pairs)


def test_distractors_may_start_inside_furniture_with_an_interior():
    """Across the 10 activities' sampled instances some distractor starts inside a fixed receptacle (a cabinet,
    a fridge), never inside anything else, and never both inside and on top of something; the canonical
    instance keeps them on the floor."""
    seen = 0
    for activity in ACTIVITIES:
        task, batch = _instances(activity)
        st = statics_from_task(task)
        dis = np.flatnonzero(np.asarray(task.is_distractor, bool))
        if not dis.size:
            continue
        inside = batch.binary[:, BINARY_SLOT["inside"]][:, dis]          # [M, D, O]
        ontop = batch.binary[:, BINARY_SLOT["ontop"]][:, dis]
        assert not inside[0].any()
        holders = np.flatnonzero(inside.any(axis=(0, 1)))
        assert all(st.receptacle[h] and st.fixed[h] for h in holders), (activity, holders)
        assert not (inside.any(-1) & ontop.any(-1)).any()
        seen += int(inside[1:].any())
    assert seen >= 1
