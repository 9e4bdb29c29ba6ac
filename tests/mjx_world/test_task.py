"""mjx_world.task / knowledge, bench.thesis.tasks: BDDL activities -> TaskSpec, checked against bddl's own data."""
from __future__ import annotations

import random
import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from bddl.activity import Conditions, get_all_activities
from bddl.object_taxonomy import ObjectTaxonomy
from hypothesis import given, settings, strategies as st

from mjx_world import bddl_io, knowledge, predicates
from mjx_world.goal import UnsupportedPredicate, compile_condition, compile_goal, init_literal_fn
from mjx_world.state import empty_state
from mjx_world.task import STORED, TaskSpec, _load, load_task
from bench.thesis.tasks import (TASKS, THESIS15, THESIS15_ACTIVITIES, allowed_actions, available_objects,
                                    object_mappings, prompt_tasks)

THESIS_ACTIVITIES = tuple(TASKS.values())


def _state(task, **arrays):
    s = empty_state(task.capacity).replace(present=jnp.asarray(task.default_present))
    return s.replace(**arrays) if arrays else s


def _sample_activities(k=40, seed=3):
    return random.Random(seed).sample(sorted(get_all_activities()), k)


# ---------------------------------------------------------------------------------------------- thesis tables
def test_thesis_task_tables():
    assert len(TASKS) == 16 and len(prompt_tasks()) == 20
    assert len(THESIS15) == 15 and "11_putting_dishes_away_after_cleaning" not in THESIS15
    assert set(THESIS15) < set(TASKS)
    assert [TASKS[t] for t in THESIS15] == list(THESIS15_ACTIVITIES)
    assert all(re.fullmatch(r"\d\d_\w+", t) and t[3:] == a for t, a in TASKS.items())
    assert available_objects("13_loading_the_car") == ("car", "container", "digital_camera", "tennis_racket")
    assert allowed_actions("00_turning_on_radio") == ("NAVIGATE_TO", "TOGGLE_ON")


def test_thesis_tables_match_shared_corpus(shared_dir):
    import json

    rows = [json.loads(l) for l in (shared_dir / "data/thesis-episodes/outputs.jsonl").open()]
    assert {r["task"]: r["activity"] for r in rows} == TASKS
    prompts = [json.loads(l) for l in (shared_dir / "data/thesis-episodes/prompts.jsonl").open()]
    assert {p["task"]: p["activity"] for p in prompts} == prompt_tasks()


# ---------------------------------------------------------------------------------------------- loading
@pytest.mark.parametrize("activity", THESIS_ACTIVITIES)
def test_every_thesis_activity_loads(activity):
    t = load_task(activity)
    assert t.supported, t.unsupported_reasons
    conds = Conditions(activity, 0, "omnigibson")
    declared = [i for insts in conds.parsed_objects.values() for i in insts if not i.endswith("_*")]
    assert [n for n in t.object_names if n in declared] == declared          # :objects order kept
    assert t.capacity % 8 == 0 and t.capacity >= t.n_objects
    assert t.object_names[t.n_objects:] == ("",) * (t.capacity - t.n_objects)
    assert t.is_agent.sum() == 1 and t.object_names[int(np.argmax(t.is_agent))] == "agent.n.01_1"
    assert t.is_distractor.sum() == t.n_distractors == 4
    assert len(t.goal_terms) == len(t.goal_conjuncts) == len(conds.parsed_goal_conditions)
    for arr in [t.is_fixed, t.is_distractor, t.optional, *t.abilities.values()]:
        assert arr.shape == (t.capacity,) and arr.dtype == bool
        assert not arr[t.n_objects:].any()


def test_taskspec_key_and_cache():
    a, b = load_task("turning_on_radio"), load_task("turning_on_radio", 0, n_distractors=4)
    assert a is b and a == b and hash(a) == hash(("turning_on_radio", 0, 4))
    c = load_task("turning_on_radio", n_distractors=2)
    assert c != a and c.n_objects == a.n_objects - 2
    assert len({a, b, c}) == 2
    w = load_task("turning_on_radio", n_wildcard=5)
    assert w != a and w.object_names == a.object_names    # no wildcard in this task: same slots, other key


def test_names_and_categories():
    t = load_task("carrying_in_groceries")
    milk = t.slot("carton__of__milk.n.01_1")
    assert t.generic_names[milk] == "carton_of_milk" and t.categories[milk] == "carton_of_milk"
    assert milk in t.aliases["carton_of_milk"] and t.aliases["carton_of_milk_1"] == (milk,)
    r = load_task("turning_on_radio")
    radio = r.slot("radio_receiver.n.01_1")
    assert r.categories[radio] == "radio" and r.aliases["radio_receiver"] == (radio,)
    assert r.aliases["radio"][0] == radio


def _scene_category(options, scene_name):
    """The recorded scene object's category: ``radio_89`` / ``coffee_table_koagbh_0``."""
    return next((c for c in (re.sub(r"_\d+$", "", scene_name), re.sub(r"_[a-z]{6}_\d+$", "", scene_name))
                 if c in options), None)


def test_slots_and_categories_match_recorded_omnigibson_mapping():
    """OmniGibson's recorded instance -> scene object maps use our slot names (incl. expanded wildcards, with
    enough wildcard slots) and an OmniGibson category our category_options contain."""
    checked = agree = 0
    for task_id, mapping in object_mappings().items():
        t = load_task(TASKS[task_id], n_wildcard=32)
        for inst, scene_obj in mapping.items():
            i = t.slot(inst)
            cat = _scene_category(t.category_options[i], scene_obj)
            assert cat is not None, (task_id, inst, scene_obj, t.category_options[i])
            checked += 1
            agree += cat == t.categories[i]
    assert checked > 100 and agree / checked > 0.8, (agree, checked)


def test_abilities_agree_with_bddl_taxonomy():
    tax = ObjectTaxonomy()
    names = set(knowledge.all_abilities())
    assert {"openable", "toggleable", "fillable", "cookable", "freezable", "sliceable", "heatSource",
            "coldSource", "particleRemover", "sceneObject"} <= names
    n = 0
    for act in _sample_activities():
        t = load_task(act)
        for i in range(t.n_objects):
            syn = t.synsets[i]
            want = set(tax.get_abilities(syn)) if tax.is_valid_synset(syn) else set()
            have = {ab for ab, mask in t.abilities.items() if mask[i]}
            assert have == want, (act, syn)
            # furniture (bddl's sceneObject) is fixed unless the activity's init places it itself
            placed = any(lit.pred in ("ontop", "inside", "under", "nextto") and lit.args[0] == i and lit.positive
                         for lit in t.init)
            assert t.is_fixed[i] >= ("sceneObject" in want and syn != "agent.n.01" and not placed), (act, syn)
            n += 1
    assert n > 200
    g = load_task("carrying_in_groceries")
    assert g.abilities["openable"][g.slot("electric_refrigerator.n.01_2")]
    assert load_task("turning_on_radio").abilities["toggleable"][0]


# ---------------------------------------------------------------------------------------------- init
@pytest.mark.parametrize("activity", THESIS_ACTIVITIES + tuple(_sample_activities(24, seed=5)))
def test_init_literals_reference_valid_slots(activity):
    t = load_task(activity)
    conds = Conditions(activity, 0, "omnigibson")
    for lit in t.init:
        assert lit.pred in STORED
        if lit.pred == "inroom":
            obj, room = lit.args
            assert 0 <= room < len(t.rooms) and t.is_fixed[obj]
        else:
            obj = lit.args[0]
            assert len(lit.args) in (1, 2)
        assert all(0 <= a < t.n_objects and not t.is_distractor[a] for a in lit.args[:1 if lit.pred == "inroom" else 2])
    # every bddl init literal appears, wildcards expanded over all their slots
    rendered = {t.literal_str(l) for l in t.init}
    for raw in conds.parsed_initial_conditions:
        neg = raw[0] == "not"
        pred, *args = raw[1] if neg else raw
        expansions = [[t.object_names[s] for s in t.wildcards[a]] if a in t.wildcards else [a] for a in args]
        import itertools

        for combo in itertools.product(*expansions):
            body = f"({' '.join([pred, *combo])})"
            assert (f"(not {body})" if neg else body) in rendered, (activity, raw)


def test_init_literal_fn_checks_the_init():
    t = load_task("carrying_in_groceries")
    s = _state(t)
    unary, binary, room = np.zeros(s.unary.shape, bool), np.zeros(s.binary.shape, bool), np.full(t.capacity, -1)
    for lit in t.init:
        if lit.pred == "inroom":
            room[lit.args[0]] = lit.args[1]
        elif len(lit.args) == 1:
            unary[predicates.UNARY_SLOT[lit.pred], lit.args[0]] = lit.positive
        else:
            binary[predicates.BINARY_SLOT[lit.pred], lit.args[0], lit.args[1]] = lit.positive
    good = s.replace(unary=jnp.asarray(unary), binary=jnp.asarray(binary), room=jnp.asarray(room, jnp.int32))
    fn = jax.jit(init_literal_fn(t))
    assert bool(fn(good).all())
    assert not bool(fn(s).all())
    car = t.slot("car.n.01_1")
    closed = good.replace(unary=good.unary.at[predicates.UNARY_SLOT["open"], car].set(False))
    held = np.asarray(fn(closed))
    assert held.sum() == len(t.init) - 1
    assert t.init[int(np.argmin(held))].pred == "open"


def test_init_choices():
    t = load_task("carrying_in_groceries")
    wild = [c for c in t.init_choices if c.kind == "wildcard"]
    assert len(wild) == 1 and wild[0].detail == "electric_refrigerator.n.01_*"
    assert [t.object_names[s] for s in wild[0].slots] == ["electric_refrigerator.n.01_2", "electric_refrigerator.n.01_3"]
    assert t.optional[wild[0].slots[1]] and not t.optional[wild[0].slots[0]]
    assert t.rooms[wild[0].rooms[0]] == "kitchen"
    free = {(c.pred, t.object_names[c.slots[0]]) for c in t.init_choices if c.kind == "unary_free"}
    assert ("open", "electric_refrigerator.n.01_1") in free and ("open", "car.n.01_1") not in free  # init opens car
    cat = {t.object_names[c.slots[0]]: c for c in t.init_choices if c.kind == "category"}
    fridge = cat["electric_refrigerator.n.01_1"]
    assert set(fridge.options) == set(ObjectTaxonomy().get_categories("electric_refrigerator.n.01"))
    assert fridge.detail == t.categories[t.slot("electric_refrigerator.n.01_1")] in fridge.options
    assert "carton__of__milk.n.01_1" not in cat      # a single category: nothing to choose


def test_distractors_come_from_room_lists():
    for act in THESIS_ACTIVITIES:
        t = load_task(act)
        task_syns = {t.synsets[i] for i in np.flatnonzero(t.task_mask)}
        ds = [c for c in t.init_choices if c.kind == "distractor"]
        assert len(ds) == t.n_distractors
        in_rooms = 0
        for c in ds:
            i = c.slots[0]
            assert t.is_distractor[i] and t.synsets[i] not in task_syns
            assert not t.is_fixed[i] and not knowledge.is_substance(t.synsets[i])
            inv = dict(knowledge.room_inventories().get(t.rooms[c.rooms[0]], ()))
            in_rooms += t.categories[i] in inv
        assert in_rooms >= 1, act
    assert load_task("picking_up_toys").object_names == _load.__wrapped__("picking_up_toys", 0, 4, 2).object_names


# ---------------------------------------------------------------------------------------------- goals
@settings(max_examples=12, deadline=None)
@given(st.lists(st.booleans(), min_size=64, max_size=64), st.integers(0, 2**31 - 1))
def test_radio_goal_iff_radio_toggled_on(toggled, seed):
    t = load_task("turning_on_radio")
    toggled = toggled[: t.capacity]
    g = jax.jit(compile_goal(t))
    rng = np.random.default_rng(seed)
    s = _state(t, binary=jnp.asarray(rng.random((len(predicates.BINARY), t.capacity, t.capacity)) < 0.5))
    unary = np.asarray(rng.random((len(predicates.UNARY), t.capacity)) < 0.5)
    unary[predicates.UNARY_SLOT["toggled_on"]] = toggled
    sat, terms = g(s.replace(unary=jnp.asarray(unary)))
    radio = t.slot("radio_receiver.n.01_1")
    assert bool(sat) == toggled[radio] and terms.shape == (1,)
    assert t.goal_terms == ("toggled_on(?radio_receiver.n.01_1)",)


def test_groceries_exists_over_wildcard_fridges():
    t = load_task("carrying_in_groceries")
    g = jax.jit(compile_goal(t))
    tom, milk = t.slot("beefsteak_tomato.n.01_1"), t.slot("carton__of__milk.n.01_1")
    inside = predicates.BINARY_SLOT["inside"]
    base = _state(t)
    for fridge in ("electric_refrigerator.n.01_1", "electric_refrigerator.n.01_2", "electric_refrigerator.n.01_3"):
        f = t.slot(fridge)
        s = base.replace(binary=base.binary.at[inside, tom, f].set(True).at[inside, milk, f].set(True))
        sat, terms = g(s)
        assert bool(terms[0]) == bool(t.default_present[f]), fridge       # _3 is optional: off by default
        s_on = s.replace(present=s.present.at[f].set(True))
        assert bool(g(s_on)[1][0]) and bool(g(s_on)[0])                      # car and fridges closed
        assert not bool(g(s_on.replace(present=s_on.present.at[f].set(False)))[1][0])
        split = base.replace(binary=base.binary.at[inside, tom, f].set(True))
        assert not bool(g(split)[1][0])
    # a distractor never counts as a fridge
    d = int(np.flatnonzero(t.is_distractor)[0])
    s = base.replace(binary=base.binary.at[inside, tom, d].set(True).at[inside, milk, d].set(True))
    assert not bool(g(s)[1][0])


def test_goal_jit_vmap_equal_plain():
    t = load_task("setting_mousetraps")
    g = compile_goal(t)
    rng = np.random.default_rng(0)
    n = 16
    states = [
        _state(t, binary=jnp.asarray(rng.random((len(predicates.BINARY), t.capacity, t.capacity)) < p),
               present=jnp.asarray(t.default_present | (t.optional & (rng.random(t.capacity) < 0.5))))
        for p in np.linspace(0.05, 0.95, n)
    ]
    batch = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *states)
    vs, vt = jax.jit(jax.vmap(g))(batch)
    for k, s in enumerate(states):
        ps, pt = g(s)
        assert bool(ps) == bool(vs[k]) and np.array_equal(pt, vt[k])


def test_unstored_predicate_is_unsupported_not_false():
    t = load_task("turning_on_radio")
    atom = bddl_io.Atom("grasped", (bddl_io.Const(3, "agent.n.01_1"), bddl_io.Const(0, "radio_receiver.n.01_1")))
    with pytest.raises(UnsupportedPredicate):
        compile_condition(atom, t)
    with pytest.raises(UnsupportedPredicate):
        compile_condition(bddl_io.Not(bddl_io.Atom("inroom", (bddl_io.Const(1, "table.n.02_1"),))), t)
    ok = compile_condition(bddl_io.Not(atom.__class__("open", (bddl_io.Const(0, "x"),))), t)
    assert bool(ok(_state(t)))


def test_condition_compiles_quantifiers_over_descendants():
    """A quantifier whose type has no declared slots ranges over slots of descendant synsets."""
    t = load_task("picking_up_toys")
    game = next(i for i, s in enumerate(t.synsets) if s == "board_game.n.01")
    parent = next(p for p in knowledge.taxonomy().get_ancestors("board_game.n.01") if p not in t.synsets)
    e = bddl_io.Quant("exists", "x", parent, bddl_io.Atom("open", (bddl_io.Var("x"),)))
    fn = compile_condition(e, t)
    s = _state(t)
    assert not bool(fn(s))
    assert bool(fn(s.replace(unary=s.unary.at[predicates.UNARY_SLOT["open"], game].set(True))))


def test_compile_condition_accepts_bddl_text_and_lists():
    t = load_task("carrying_in_groceries")
    car = t.slot("car.n.01_1")
    s = _state(t)
    opened = s.replace(unary=s.unary.at[predicates.UNARY_SLOT["open"], car].set(True))
    for form in ("(not (open car.n.01_1))", ["not", ["open", "car.n.01_1"]]):
        fn = compile_condition(form, t)
        assert bool(fn(s)) and not bool(fn(opened))
    text = "(exists (?electric_refrigerator.n.01 - electric_refrigerator.n.01) (open ?electric_refrigerator.n.01))"
    fn = compile_condition(text, t)
    f3 = t.slot("electric_refrigerator.n.01_3")
    o3 = s.replace(unary=s.unary.at[predicates.UNARY_SLOT["open"], f3].set(True))
    assert not bool(fn(s)) and not bool(fn(o3)) and bool(fn(o3.replace(present=o3.present.at[f3].set(True))))
    with pytest.raises(bddl_io.ParseError):
        compile_condition("(open no_such_object.n.01_1)", t)
    gm = t.goal_mask
    assert gm[car] and gm[f3] and not gm[t.slot("sack.n.01_1")] and not gm[t.is_distractor].any()


def test_repeated_instance_is_one_slot():
    """passing_out_drinks lists ``beer_bottle.n.01_1`` twice in :objects; bddl's scope holds it once."""
    t = load_task("passing_out_drinks")
    assert t.object_names.count("beer_bottle.n.01_1") == 1
    assert t.object_names.count("wineglass.n.01_1") == 1
    assert len(set(t.object_names[:t.n_objects])) == t.n_objects
