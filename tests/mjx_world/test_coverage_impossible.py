"""Four activities coverage counted runnable that no plan can reach (issue #15, "impossible means impossible";
the full planner run on the H100 host left them unsolved), each decided against bddl's own code:

- stacking_wood: bddl's ``forn`` holds when *exactly* n children do (``NQuantifier.evaluate``:
  ``sum(child_values) == self.N``), as mjx_world.goal and reference_goal compile it; the goal wants each of
  six logs on the table or on a log, exactly two on the table and exactly two on a log. No state satisfies
  it (``mjx_world.goal_sat``): ruled out by bddl's definitions, both profiles.
- clearing_table_after_breakfast: the goal says ``(inside ?electric_refrigerator.n.01_1 ?plate.n.04)`` in a
  ``forn (1)`` over the plates, and bddl evaluates ``inside a b`` as ``a.get_inside(b)``: the inroom (fixed)
  fridge inside a plate. ``coverage.fixed_placement_reasons`` now reads through ``exists`` / ``forn``: a
  world limit of strict.
- setting_up_for_an_event: three ``forpairs`` of ``nextto`` (hamburgers x beers, gift boxes x beers,
  hamburgers x gift boxes, four each) need 12 pairs over 12 objects, more than a forest has;
  ``coverage._pair_clauses`` now expands ``forpairs`` (a clause per row / column bddl's count needs):
  a world limit, both profiles.
- wrap_silverware: each napkin ``overlaid`` on a knife and on a spoon (two ``forpairs``); a placement gives
  a cloth one target (``coverage.one_target_reasons``): a world limit, both profiles (OmniGibson's Overlaid is
  geometric, one napkin can cover both).

None of the rules flags an activity the full planner runs solved."""
from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from mjx_world import bddl_io, coverage, goal_sat
from mjx_world.generator import canonical_state
from mjx_world.goal import compile_goal
from mjx_world.predicates import BINARY_SLOT
from mjx_world.reference_goal import GoalEvaluator
from mjx_world.task import load_task, thaw

DATA = Path(__file__).parents[1] / "data"
IMPOSSIBLE = ("clearing_table_after_breakfast", "setting_up_for_an_event", "stacking_wood", "wrap_silverware")


def _bddl_evaluate(task, binary, conditions=None):
    from tests.mjx_world.test_goal_vs_bddl import bddl_evaluate
    from mjx_world import predicates
    unary = np.zeros((len(predicates.UNARY), task.capacity), bool)
    return bddl_evaluate(task, np.asarray(task.default_present, bool), unary, binary, conditions)


def _with_forn(raw, n):
    """bddl's raw goal with every ``forn`` count set to n."""
    if isinstance(raw, list):
        if raw and raw[0] == "forn":
            return ["forn", [str(n)], raw[2], _with_forn(raw[3], n)]
        return [_with_forn(x, n) for x in raw]
    return raw


def _ours(task, binary):
    import jax.numpy as jnp
    s = canonical_state(task)
    s = s.replace(binary=jnp.asarray(binary))
    return bool(compile_goal(task)(s)[0])


def test_forn_is_exactly_n_in_bddl_in_the_compiled_goal_and_in_the_reference_goal():
    """stacking_wood with four logs on the table and two on log_1 (every log on the table or on a log): bddl's
    own evaluation rejects it (two of its forn conjuncts count 4 and 2, not 2 and 2), and so do both of ours."""
    task = load_task("stacking_wood")
    logs = [task.slot(f"log.n.01_{i}") for i in range(1, 7)]
    table = task.slot("table.n.02_1")
    b = np.zeros((len(BINARY_SLOT), task.capacity, task.capacity), bool)
    for x in logs[2:]:
        b[BINARY_SLOT["ontop"], x, table] = True
    for x in logs[:2]:
        b[BINARY_SLOT["ontop"], x, logs[0] if x != logs[0] else logs[1]] = True
    ok, sat = _bddl_evaluate(task, b)
    assert not ok and 0 in sat and 1 not in sat          # the forall holds, exactly-2-on-the-table does not
    assert not _ours(task, b)
    w = SimpleNamespace(binary=b, unary=np.zeros_like(np.asarray(canonical_state(task).unary)),
                        present=np.asarray(task.default_present, bool), capacity=task.capacity)
    assert not GoalEvaluator(task).holds(task.goal, w)
    # with the counts at 3, three logs on the table and three on log_1 / log_2 satisfy bddl's goal
    b3 = np.zeros_like(b)
    for x in logs[:3]:
        b3[BINARY_SLOT["ontop"], x, table] = True
    for x in logs[3:]:
        b3[BINARY_SLOT["ontop"], x, logs[0]] = True
    assert _bddl_evaluate(task, b3, _with_forn(thaw(task.goal_raw), 3))[0]


def test_a_goal_no_state_satisfies_is_ruled_out_by_bddl():
    """The 0/1 program finds no values of stacking_wood's atoms that satisfy its goal (two sets of two logs
    cover at most four of six); with counts of 3 (or 4) it finds some. Ruled out by bddl's definitions, in
    both profiles; over every activity of bddl 3.6 it is the only such goal."""
    task = load_task("stacking_wood")
    assert goal_sat.satisfiable(task) is False

    def setn(e, n):
        if isinstance(e, bddl_io.Quant) and e.kind == "forn":
            return dataclasses.replace(e, n=n)
        return bddl_io.And(tuple(setn(c, n) for c in e.children)) if isinstance(e, bddl_io.And) else e

    assert [goal_sat.satisfiable(dataclasses.replace(task, goal=setn(task.goal, n))) for n in (1, 2, 3, 4)] == [
        False, False, True, True]
    v = coverage.classify("stacking_wood", trace=False)
    assert not v.runnable and not v.runnable_omnigibson
    assert v.reasons == (coverage.CONTRADICTION,) and coverage.bddl_definition(v.reasons[0])


def test_the_program_counts_as_bddl_does():
    """Small goals over stacking_wood's objects, satisfiable or not by hand: exactly 0 / 6 of six, a forall with
    its own negation, forpairs of a log and the table (one row: satisfiable), fornpairs asking more pairs than
    rows (not)."""
    task = load_task("stacking_wood")
    logs = [bddl_io.Const(task.slot(f"log.n.01_{i}"), f"log.n.01_{i}") for i in range(1, 3)]
    on = lambda a, b: bddl_io.Atom("ontop", (a, b))
    v = bddl_io.Var("log.n.01")
    t = bddl_io.Var("table.n.02")
    q = lambda kind, body, n=0: bddl_io.Quant(kind, "log.n.01", "log.n.01", body, n)
    cases = {
        bddl_io.And((q("forn", on(v, logs[0]), 0), q("forn", on(v, logs[0]), 6))): False,
        bddl_io.And((q("forn", on(v, logs[0]), 5), bddl_io.Not(on(logs[1], logs[0])))): True,
        bddl_io.And((q("forall", on(v, logs[0])), q("exists", bddl_io.Not(on(v, logs[0]))))): False,
        bddl_io.Pairs("forpairs", "table.n.02", "table.n.02", "log.n.01", "log.n.01", on(v, t)): True,
        bddl_io.Pairs("fornpairs", "table.n.02", "table.n.02", "log.n.01", "log.n.01", on(v, t), 2): False,
        bddl_io.Imply(on(logs[0], logs[1]), bddl_io.Not(on(logs[0], logs[1]))): True,
    }
    for goal, want in cases.items():
        assert goal_sat.satisfiable(dataclasses.replace(task, goal=goal)) is want, goal


def test_the_fridge_inside_a_plate_is_what_bddl_says_and_a_fixed_placement():
    """bddl's ``inside a b`` is ``a.get_inside(b)`` (logic_base.BinaryAtomicFormula passes its arguments in
    order): with everything else of clearing_table_after_breakfast's goal true, bddl's evaluation is false
    when the plate with the french toast is inside the fridge, true when the fridge is inside that plate.
    The fridge is inroom (fixed); the reason is strict's (its GRASP fails on it), not bddl's."""
    task = load_task("clearing_table_after_breakfast")
    s = {n: task.slot(n) for n in ("banana.n.02_1", "french_toast.n.01_1", "french_toast.n.01_2", "plate.n.04_1",
                                   "plate.n.04_2", "plate.n.04_3", "mug.n.04_1", "mug.n.04_2", "pitcher.n.02_1",
                                   "chocolate_milk.n.01_1", "sink.n.01_1", "electric_refrigerator.n.01_1")}
    fridge = s["electric_refrigerator.n.01_1"]
    assert task.is_fixed[fridge]
    b = np.zeros((len(BINARY_SLOT), task.capacity, task.capacity), bool)
    b[BINARY_SLOT["inside"], s["banana.n.02_1"], fridge] = True
    b[BINARY_SLOT["ontop"], s["french_toast.n.01_1"], s["plate.n.04_2"]] = True
    b[BINARY_SLOT["ontop"], s["french_toast.n.01_2"], s["french_toast.n.01_1"]] = True
    b[BINARY_SLOT["filled"], s["pitcher.n.02_1"], s["chocolate_milk.n.01_1"]] = True
    b[BINARY_SLOT["inside"], s["pitcher.n.02_1"], fridge] = True
    for x in ("plate.n.04_1", "plate.n.04_3", "mug.n.04_1", "mug.n.04_2"):
        b[BINARY_SLOT["nextto"], s[x], s["sink.n.01_1"]] = True
    intended = b.copy()
    intended[BINARY_SLOT["inside"], s["plate.n.04_2"], fridge] = True
    as_written = b.copy()
    as_written[BINARY_SLOT["inside"], fridge, s["plate.n.04_2"]] = True
    assert not _bddl_evaluate(task, intended)[0] and not _ours(task, intended)
    assert _bddl_evaluate(task, as_written)[0] and _ours(task, as_written)
    reasons = coverage.fixed_placement_reasons(task)
    assert len(reasons) == 1 and reasons[0].startswith(
        "the goal places fixed furniture: inside electric_refrigerator.n.01_1 "
        "plate.n.04_1 / plate.n.04_2 / plate.n.04_3")
    v = coverage.classify("clearing_table_after_breakfast", trace=False)
    assert not v.runnable and v.runnable_omnigibson and not any(coverage.bddl_definition(r) for r in v.reasons)


def test_forpairs_of_nextto_give_a_clause_per_row_and_column():
    """setting_up_for_an_event: three forpairs over four hamburgers, beers and gift boxes give a clause for
    every row and every column (24, four pairs each); 12 of them share no pair, and a forest over the 12 objects
    has 11 pairs. One forpairs alone (a matching of four pairs over eight objects) is not flagged."""
    task = load_task("setting_up_for_an_event")
    clauses = coverage._nextto_clauses(task.goal, {}, task)
    assert len(clauses) == 24 and all(len(c) == 4 for c in clauses)
    assert coverage.nextto_partner_reasons(task)
    one = next(c for c in task.goal.children if isinstance(c, bddl_io.Pairs))
    assert coverage.nextto_partner_reasons(dataclasses.replace(task, goal=bddl_io.And((one,)))) == []
    v = coverage.classify("setting_up_for_an_event", trace=False)
    assert not v.runnable and not v.runnable_omnigibson and not any(coverage.bddl_definition(r) for r in v.reasons)


def test_a_napkin_gets_one_target(both_worlds):
    """wrap_silverware: in both worlds a napkin placed on a knife and then on a spoon is overlaid on the spoon
    only; the goal wants each napkin on a knife and on a spoon, which the rule flags. The knives' forpairs alone
    (one napkin per knife) is not flagged."""
    task, states, w = both_worlds("wrap_silverware", [
        (p, load_task("wrap_silverware").slot(x)) for p, x in (
            ("NAVIGATE_TO", "cabinet.n.01_1"), ("OPEN", "cabinet.n.01_1"), ("GRASP", "napkin.n.01_1"),
            ("PLACE_ON_TOP", "table_knife.n.01_1"), ("GRASP", "napkin.n.01_1"),
            ("PLACE_ON_TOP", "tablespoon.n.02_1"))])
    n, k, sp = (task.slot(x) for x in ("napkin.n.01_1", "table_knife.n.01_1", "tablespoon.n.02_1"))
    ov = np.asarray(states[3].binary)[BINARY_SLOT["overlaid"]]
    assert ov[n, k] and ov.sum() == 1
    ov = np.asarray(states[-1].binary)[BINARY_SLOT["overlaid"]]
    assert ov[n, sp] and not ov[n, k] and ov.sum() == 1
    assert coverage.one_target_reasons(task)
    knives = next(c for c in task.goal.children if isinstance(c, bddl_io.Pairs))
    assert coverage.one_target_reasons(dataclasses.replace(task, goal=bddl_io.And((knives,)))) == []
    v = coverage.classify("wrap_silverware", trace=False)
    assert not v.runnable and not v.runnable_omnigibson and not any(coverage.bddl_definition(r) for r in v.reasons)


def test_the_new_rules_flag_these_four_and_no_solved_activity():
    """Over every activity of bddl 3.6: the contradiction, the one-target rule, the nextto rule with forpairs and
    the fixed-placement rule through exists / forn flag, beyond what they flagged before, exactly the four;
    none of them is among the 911 the full planner run on the H100 host solved (nor the 862 of the run before)."""
    from bddl.activity import get_all_activities
    solved = set()
    for f in ("planner_solved_strict.txt", "planner_solved_strict_911.txt"):
        solved |= {x for x in (DATA / f).read_text().splitlines() if x and not x.startswith("#")}
    flagged = {}
    for a in sorted(get_all_activities()):
        try:
            t = load_task(a)
        except Exception:  # noqa: BLE001 - activities that do not load have their own reasons
            continue
        hits = [name for name, rule in (("contradiction", lambda: goal_sat.satisfiable(t) is False),
                                        ("one target", lambda: coverage.one_target_reasons(t)),
                                        ("nextto", lambda: coverage.nextto_partner_reasons(t)),
                                        ("fixed", lambda: coverage.fixed_placement_reasons(t))) if rule()]
        if hits:
            flagged[a] = hits
    assert flagged == {
        "clearing_table_after_breakfast": ["fixed"], "getting_organized_for_work": ["nextto"],
        "organizing_school_stuff": ["nextto"], "packing_moving_van": ["fixed"], "set_a_dinner_table": ["nextto"],
        "setting_up_for_an_event": ["nextto"], "setting_up_garden_furniture": ["nextto"],
        "stacking_wood": ["contradiction"], "vacuuming_vehicles": ["fixed"], "wrap_silverware": ["one target"]}
    assert not set(flagged) & solved
    assert set(IMPOSSIBLE) <= set(flagged)
