"""Fire (mjx_world.fire): bddl's on_fire as OmniGibson's OnFire models it, in the JAX world and in the reference
world (every step compared). The expectations are OmniGibson's: a lighter (1000 °C) lights a newspaper held to
it (ignition 250 °C), the burning newspaper lights the firewood stacked on it, the fire outlives the lighter,
and an oven at exactly the ignition temperature never lights what is in it."""
import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile import status as S
from mjx_world import failures as F
from mjx_world import fire as FI
from mjx_world.generator import canonical_state
from mjx_world.goal import compile_goal
from mjx_world.predicates import UNARY_SLOT
from mjx_world.primitives import PRIMITIVE_ID, make_step, statics_from_task
from mjx_world.reference import ReferenceWorld
from mjx_world.task import load_task

ON_FIRE = UNARY_SLOT["on_fire"]
#: the newspaper lit at the lighter, the lighter off again, the paper in the fireplace, one log on it, the
#: other log in hand
LIT_AND_STACKED = [("GRASP", "newspaper.n.03_1"), ("NAVIGATE_TO", "cigar_lighter.n.01_1"),
                   ("PLACE_NEAR_HEATING_ELEMENT", "cigar_lighter.n.01_1"),
                   ("TOGGLE_ON", "cigar_lighter.n.01_1"), ("TOGGLE_OFF", "cigar_lighter.n.01_1"),
                   ("GRASP", "newspaper.n.03_1"), ("NAVIGATE_TO", "wood_fireplace.n.01_1"),
                   ("PLACE_INSIDE", "wood_fireplace.n.01_1"), ("GRASP", "firewood.n.01_1"),
                   ("PLACE_ON_TOP", "newspaper.n.03_1"), ("GRASP", "firewood.n.01_2")]


def _run(task, plan, st=None, profile="strict"):
    st = statics_from_task(task) if st is None else st
    step = jax.jit(make_step(st, profile))
    s = canonical_state(task)
    ref = ReferenceWorld(task, profile, s, statics=st)
    n = {nm: i for i, nm in enumerate(task.object_names)}
    trace = []
    for p, o in plan:
        arg = n[o] if o else -1
        s, st_, code = step(s, jnp.int32(PRIMITIVE_ID[p]), jnp.array([arg, -1], jnp.int32), jax.random.PRNGKey(0))
        assert (int(st_), F.name(int(code))) == (S.SUCCESS, "none"), (p, o, F.name(int(code)))
        assert ref.step(p, (arg, -1)) == (S.SUCCESS, F.NONE), (p, o)
        assert np.array_equal(np.asarray(s.binary), ref.binary) and np.array_equal(np.asarray(s.unary), ref.unary), (p, o)
        trace.append(np.asarray(s.unary)[ON_FIRE].copy())
    return s, n, trace, ref


def test_fire_tables_come_from_bddl_and_only_fire_goals_track_it():
    t = load_task("setting_the_fire")
    fs = FI.tables_from_task(t)
    n = {nm: i for i, nm in enumerate(t.object_names)}
    assert fs.active and fs.flammable[n["newspaper.n.03_1"]] and fs.flammable[n["firewood.n.01_2"]]
    assert fs.ignition_c[n["firewood.n.01_1"]] == 250.0 and fs.fire_c[n["newspaper.n.03_1"]] == 1000.0
    assert not fs.flammable[n["wood_fireplace.n.01_1"]]
    assert not FI.tables_from_task(load_task("cool_cakes")).active


def test_a_lighter_lights_a_stack_in_one_step():
    """newspaper on the lighter's flame, a log on it, a second log on the first: toggling the lighter on
    lights the paper and the first log (exposed, through one holder) and the second log from them."""
    t = load_task("setting_the_fire")
    plan = [("GRASP", "newspaper.n.03_1"), ("NAVIGATE_TO", "cigar_lighter.n.01_1"),
            ("PLACE_NEAR_HEATING_ELEMENT", "cigar_lighter.n.01_1"),
            ("GRASP", "firewood.n.01_1"), ("PLACE_ON_TOP", "newspaper.n.03_1"),
            ("GRASP", "firewood.n.01_2"), ("PLACE_ON_TOP", "firewood.n.01_1"),
            ("NAVIGATE_TO", "cigar_lighter.n.01_1"), ("TOGGLE_ON", "cigar_lighter.n.01_1")]
    s, n, trace, _ = _run(t, plan)
    stack = [n["newspaper.n.03_1"], n["firewood.n.01_1"], n["firewood.n.01_2"]]
    assert not trace[-2][stack].any() and trace[-1][stack].all()


def test_the_fire_outlives_its_source_and_spreads_through_a_holder():
    t = load_task("setting_the_fire")
    plan = LIT_AND_STACKED + [("PLACE_ON_TOP", "firewood.n.01_1")]
    s, n, trace, ref = _run(t, plan)
    news = n["newspaper.n.03_1"]
    assert trace[3][news] and trace[4][news]                    # lit by the lighter, burning after it is off
    assert all(trace[-1][n[f"firewood.n.01_{i}"]] for i in (1, 2))   # directly on it, and on a burning log
    assert not ref.unary[UNARY_SLOT["toggled_on"], n["cigar_lighter.n.01_1"]]


def test_an_oven_at_the_ignition_temperature_never_lights_what_is_in_it():
    """cool_cakes: a fruitcake (flammable, 250 °C) in a running oven (250 °C): temperatures approach the
    source's from below, so it cooks but never burns; a hand-set hotter oven lights it."""
    t = load_task("cool_cakes")
    base = statics_from_task(t)
    st = base.replace(fire=FI.fire_tables(t.synsets, t.is_substance, t.capacity, active=True), dynamic=True)
    n = {nm: i for i, nm in enumerate(t.object_names)}
    cake, oven = n["fruitcake.n.02_1"], n["oven.n.01_1"]
    plan = [("NAVIGATE_TO", "oven.n.01_1"), ("CLOSE", "oven.n.01_1")]
    s, _, trace, _ = _run(t, plan, st)
    assert not trace[-1][cake] and bool(np.asarray(s.unary)[UNARY_SLOT["cooked"], cake])
    hotter = st.replace(thermal=st.thermal.replace(source_c=np.where(np.arange(t.capacity) == oven, 260.0,
                                                                      st.thermal.source_c).astype(np.float32)))
    _, _, trace, _ = _run(t, plan, hotter)
    assert trace[-1][cake]


def test_the_fire_terms_of_setting_the_fire_are_reachable():
    """The newspaper's on_fire term holds and every log burns; both worlds agree on the goal. (The forall also
    wants each log inside the fireplace while on the newspaper, which the world's single support relation
    does not give: a placement limit, not fire's.)"""
    t = load_task("setting_the_fire")
    goal = compile_goal(t)
    plan = LIT_AND_STACKED + [("PLACE_ON_TOP", "newspaper.n.03_1")]
    s, n, _, ref = _run(t, plan)
    sat, terms = goal(s)
    assert bool(np.asarray(terms)[t.goal_terms.index("on_fire(?newspaper.n.03_1)")])
    assert all(ref.unary[ON_FIRE, n[f"firewood.n.01_{i}"]] for i in (1, 2))
    assert bool(sat) == ref.goal_satisfied()


def test_coverage_counts_fire_from_the_tasks_own_sources():
    """setting_the_fire is runnable (the lighter is hotter than the newspaper's ignition temperature); without
    a source hotter than that, coverage names the bddl definition that rules it out."""
    from mjx_world import coverage
    assert coverage.classify("setting_the_fire").runnable
    t = load_task("setting_the_fire")
    assert coverage.fire_reasons(t) == []
    # the lighter replaced by a second table: nothing of the task lights anything
    cold = dataclasses.replace(t, synsets=tuple("table.n.02" if s == "cigar_lighter.n.01" else s for s in t.synsets))
    reasons = coverage.fire_reasons(cold)
    assert reasons and all(r.startswith("no heat source of the task ignites") for r in reasons)
    assert all(coverage.bddl_definition(r) for r in reasons)
