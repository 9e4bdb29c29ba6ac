"""mjx_world.coverage: the CLI contract and the classification of activities."""
from __future__ import annotations

import json
import re

import pytest
from bddl.activity import Conditions, get_all_activities

from mjx_world import bddl_io, coverage
from mjx_world.task import load_task
from bench.thesis.tasks import THESIS15_ACTIVITIES


@pytest.fixture(scope="module")
def rep():
    return coverage.report(0, trace=False, subsets={"thesis15": THESIS15_ACTIVITIES})


@pytest.fixture
def cli_report(rep, monkeypatch):
    """The CLI over the module's report (one report is ~15 s): checks the arguments it passes on."""
    calls = []

    def report(problem=0, *, trace=True, subsets=None):
        calls.append((problem, trace, subsets))
        return {k: v for k, v in rep.items() if k != "thesis15"}

    monkeypatch.setattr(coverage, "report", report)
    return calls


def test_cli_json_contract(capsys, cli_report):
    assert coverage.main(["--json", "--no-trace"]) == 0
    assert cli_report == [(0, False, None)]
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1
    d = json.loads(out[0])
    for k in ("activities", "loaded", "runnable", "reasons"):
        assert k in d
    assert d["activities"] == len(get_all_activities()) >= 1016
    assert d["loaded"] == d["activities"]
    assert 0 < d["runnable"] < d["activities"]
    assert all(isinstance(v, int) and v > 0 for v in d["reasons"].values())


def test_cli_table(capsys, cli_report):
    assert coverage.main(["--no-trace", "--problem", "0"]) == 0
    assert cli_report == [(0, False, None)]
    text = capsys.readouterr().out
    assert "runnable" in text and "no primitive makes" in text


def test_issue_targets_reached(rep):
    """Every activity whose goal uses only the ten relational/open/toggle predicates (333 in bddl 3.6's
    problem0) is runnable (store_vodka too: strict's PLACE_NEXT_TO stands the bottle in the cabinet) but
    packing_moving_van, whose goal puts two inroom (fixed) chairs onto the pickup, and three whose nextto pairs
    no sequence of placements gives (getting_organized_for_work, organizing_school_stuff,
    setting_up_garden_furniture), and all 15 thesis tasks are
    runnable; the world limits are sorting_clothes (coverage.PLACEMENT_LIMITS), the two goals that place
    fixed furniture (coverage.fixed_placement_reasons: packing_moving_van, vacuuming_vehicles), the five goals that need more nextto partners
    than placements give (coverage.nextto_partner_reasons; four of them relational), the four that need
    a contained system on more objects than it can be poured on (coverage_reasons.amount_reasons), and
    (branch cov9) clearing_table_after_breakfast (the fixed fridge inside a plate, through a forn),
    wrap_silverware (a napkin overlaid on two objects, coverage.one_target_reasons); stacking_wood's goal holds
    in no state (forn is exactly n: ruled out by bddl)."""
    assert rep["target_relational"] == {"activities": 333, "runnable": 326}
    assert set(coverage.PLACEMENT_LIMITS) == {"sorting_clothes"}
    assert set(rep["world_limits"]) == {"sorting_clothes", "packing_moving_van",
                                        "vacuuming_vehicles", "getting_organized_for_work",
                                        "organizing_school_stuff", "set_a_dinner_table",
                                        "setting_up_garden_furniture", "cook_corn", "cooking_breakfast",
                                        "make_chicken_and_waffles", "saute_vegetables",
                                        # branch cov9: tests/mjx_world/test_coverage_impossible.py
                                        "clearing_table_after_breakfast", "setting_up_for_an_event",
                                        "wrap_silverware"}
    assert "stacking_wood" in rep["ruled_out"]
    assert rep["runnable"] >= 939          # branch leaf10: washing_fabrics (task.objects.instantiate_removers)
    assert "washing_fabrics" in rep["runnable_activities"]
    assert rep["thesis15"]["activities"] == 15 and rep["thesis15"]["runnable"] == 15
    assert set(THESIS15_ACTIVITIES) <= set(rep["runnable_activities"])


def test_only_washing_fabrics_has_a_slot_instantiated_as_a_leaf(rep):
    """The leaf instantiation (mjx_world.task.objects.instantiate_removers) changes one activity of bddl 3.6:
    washing_fabrics' garments are boxers; the thesis' 15 and every other activity keep their nodes'
    abilities (the runnable set is the one before plus washing_fabrics)."""
    assert {a for a in get_all_activities() if load_task(a).instantiated} == {"washing_fabrics"}
    assert not any(load_task(a).instantiated for a in THESIS15_ACTIVITIES)


def test_runnable_is_consistent_with_bddl_goals(rep):
    """Recount from bddl's raw parse: an activity is runnable iff its goal atoms (with polarity) are all
    producible by the primitive set, and (for cleaning / soaking goals) its own objects include a tool and
    cleaner that can do it."""
    runnable = set(rep["runnable_activities"])

    def atoms(e, pol, out):
        if e[0] == "not":
            atoms(e[1], not pol, out)
        elif e[0] in ("and", "or"):
            for c in e[1:]:
                atoms(c, pol, out)
        elif e[0] == "imply":
            atoms(e[1], not pol, out)
            atoms(e[2], pol, out)
        elif e[0] in ("forall", "exists"):
            atoms(e[2], pol, out)
        elif e[0] == "forn":
            atoms(e[3], pol, out)
            atoms(e[3], not pol, out)
        elif e[0] == "forpairs":
            atoms(e[3], pol, out)
        elif e[0] == "fornpairs":
            atoms(e[4], pol, out)
        else:
            out.add((e[0], pol, tuple(e[1:])))

    def matches(arg, name):     # a goal argument ("?bowl.n.01" variable or "?bowl.n.01_1" constant)
        arg = arg.lstrip("?")
        return name == arg or (re.fullmatch(r".*\.n\.\d+", arg) is not None and name.rsplit("_", 1)[0] == arg)

    mismatch = []
    for a in sorted(get_all_activities()):
        cond = Conditions(a, 0, "omnigibson")
        init = [tuple(x) for x in cond.parsed_initial_conditions if x[0] != "not"]
        init += [("contains", *x[1:]) for x in init if x[0] == "filled"]
        need = set()
        for g in cond.parsed_goal_conditions:
            atoms(g, True, need)
        # a negated atom no init literal makes true is avoided, not undone: it needs no primitive
        need = {(p, pol) for p, pol, args in need
                if pol or any(x[0] == p and len(x) == len(args) + 1 and all(map(matches, args, x[1:]))
                              for x in init)}
        particle_only = all(r.startswith(("no tool of the task", "nothing of the task", "no heat source",
                                          "the world does not fill", "no amount of the task's objects fills",
                                          "the world's rules do not make"))
                            or r.startswith("no transition rule of the task")
                            or r in coverage.PLACEMENT_LIMITS.values()
                            or r.startswith("the goal places fixed furniture")   # coverage.fixed_placement_reasons
                            or r.startswith("the goal needs more nextto partners")  # coverage.nextto_partner_reasons
                            or r.startswith("the goal needs one object")            # coverage.one_target_reasons
                            or r == coverage.CONTRADICTION                           # mjx_world.goal_sat
                            or (r.startswith("the goal needs ") and "pour" in r)    # coverage_reasons.amount_reasons
                            or r.endswith(("not cookable", "not heatable", "not freezable", "not fillable"))
                            for r in rep["kept_out"].get(a, ()))
        if (need <= coverage.CHANGEABLE) != (a in runnable) and not (a not in runnable and particle_only):
            mismatch.append(a)
    assert not mismatch
    tool_less = [a for a, r in rep["kept_out"].items() if any(x.startswith("no tool of the task") for x in r)]
    assert tool_less and all(("covered", False) in coverage.goal_needs(load_task(a)) for a in tool_less)


def test_reasons_name_the_blocking_state():
    v = coverage.classify("turning_on_radio")
    assert v.loaded and v.runnable and v.reasons == () and v.goal_predicates == ("toggled_on",)
    folded = next(a for a in sorted(get_all_activities())
                  if {p for p, _ in coverage.goal_needs(load_task(a))} == {"folded"})
    v = coverage.classify(folded)       # FOLD: a ghost primitive of the thesis' bridge, implemented in strict
    assert v.runnable and not v.runnable_omnigibson and "no primitive makes folded" in v.omnigibson_reasons
    missing = coverage.classify("no_such_activity_xyz")
    assert not missing.loaded and missing.reasons[0].startswith("load:")


def test_negative_goal_needs_the_inverse_primitive():
    t = load_task("carrying_in_groceries")
    assert ("open", False) in coverage.goal_needs(t) and ("inside", True) in coverage.goal_needs(t)
    # strict FLIP empties a graspable holder, so a pill bottle filled in the init can end up without pills
    # (omnigibson has no FLIP); a goal that a vessel must not contain what nothing puts there in the
    # init only asks the plan to avoid it
    pills = coverage.classify("dispose_of_medication", trace=False)
    assert pills.runnable and "no primitive makes not contains" in pills.omnigibson_reasons
    for a in ("set_up_a_bird_cage", "make_a_small_vegetable_garden"):
        t = load_task(a)
        assert ("contains", False) in coverage.goal_needs(t) and "contains" not in coverage.preds_true_at_init(t)
        assert coverage.classify(a, trace=False).runnable
    # drying needs a clothes dryer of the task (OmniGibson's DryerRule, mjx_world.particles.launder)
    from mjx_world.particles import tables_from_task
    drying = [a for a in sorted(get_all_activities()) if ("saturated", False) in coverage.goal_needs(load_task(a))]
    dried = {a: bool(tables_from_task(load_task(a)).dryer.any()) for a in drying}
    assert dried and coverage.classify("clean_a_sauna_suit", trace=False).runnable
    for a, has_dryer in dried.items():
        reasons = coverage.classify(a, trace=False).reasons
        assert has_dryer != any(r.startswith("nothing of the task dries") for r in reasons), (a, reasons)


def test_cleaning_needs_a_tool_and_cleaner_of_the_task():
    """WIPE / SOAK_* make cleaning goals runnable when the task's objects can do it (bddl's particleRemover
    parameters): a sponge and a detergent bottle clean a stained tent; a glass pipe's stain needs a rag soaked
    in rubbing alcohol, which only comes from an atomizer (a particle applier: strict's SOAK_UNDER soaks a
    tool in front of it, OmniGibson's takes particle sources only); saddle soap is none of the cleaners bddl
    lists for a stain."""
    assert coverage.classify("clean_a_dirty_tent").runnable
    v = coverage.classify("clean_a_glass_pipe")
    assert v.runnable and v.omnigibson_reasons == ("no tool of the task removes stain.n.01",)
    v = coverage.classify("clean_a_purse")
    assert not v.runnable and v.reasons == ("no tool of the task removes stain.n.01",)
    assert coverage.particle_reasons(load_task("clean_a_computer_monitor")) == []


def test_heating_and_freezing_need_a_source_of_the_task_hot_or_cold_enough():
    """cooked / hot / frozen goals are reachable through the task's heat sources and sinks (mjx_world.thermal):
    an oven cooks a pie; a toaster (149 °C) never reaches a bread slice's cook temperature (180 °C, bddl)."""
    assert coverage.classify("cook_a_frozen_pie").runnable
    v = coverage.classify("make_toast")
    assert not v.runnable and "no heat source or sink of the task cooks bread_slice.n.01" in v.reasons
    assert coverage.thermal_reasons(load_task("thaw_frozen_fish")) == []


def test_pouring_needs_something_that_holds_the_system():
    """contains / filled / covered goals (strict: POUR; both profiles: a running sink fills what is in it): wine
    is poured from the filled bucket into the bottles; a lawn is sprayed from the fertilizer atomizer (insource)
    and the herbicide bottle; a pool fills with water only from a source, and none of adding_chemicals_to_pool's
    objects holds water to pour (it is already filled)."""
    for a in ("bottling_wine", "adding_chemicals_to_lawn", "adding_chemicals_to_pool"):
        v = coverage.classify(a)
        assert v.runnable and not v.runnable_omnigibson, (a, v.reasons)
        assert v.omnigibson_reasons, a
    t = load_task("bottling_wine")
    assert coverage.pour_reasons(t, "strict") == []
    assert coverage.pour_reasons(t, "omnigibson") == ["nothing of the task fills wine_bottle.n.01 with red_wine.n.01"] * 4, \
        "no sink makes red wine, and POUR is a ghost there"
    rep = coverage.report(trace=False)
    assert rep["runnable_by_profile"]["strict"] == rep["runnable"] >= rep["runnable_by_profile"]["omnigibson"]


def test_classify_traces_the_goal():
    for a in THESIS15_ACTIVITIES[:3]:
        assert coverage.classify(a, trace=True).runnable
    assert bddl_io.predicates_of(load_task("loading_the_car").goal) == {"inside"}   # bddl 3.6: no "not open car" (Table 9 lists one)


def test_ruled_out_activities_are_ruled_out_by_bddls_definitions(rep):
    """Every kept-out activity is either ruled out by bddl's own definitions (``ruled_out``, each reason with
    the definition that decides it) or kept out by a named limit of the world (``world_limits``), and the
    bddl verdicts are re-derived here from bddl's raw files: the taxonomy's particleRemover conditions, the
    transition map's recipes."""
    import json
    import pathlib

    import bddl
    from bddl.object_taxonomy import ObjectTaxonomy

    assert set(rep["ruled_out"]) | set(rep["world_limits"]) == set(rep["kept_out"])
    assert not set(rep["ruled_out"]) & set(rep["world_limits"])
    assert all(d for reasons in rep["ruled_out"].values() for _, d in reasons)
    tax = ObjectTaxonomy()
    g = tax.taxonomy
    ab = lambda s: g.nodes[s]["abilities"] if tax.is_valid_synset(s) else {}
    tm = pathlib.Path(bddl.__file__).parent / "generated_data" / "transition_map" / "tm_jsons"
    recipes = {f.stem: [r for r in json.loads(f.read_text()) if isinstance(r, dict)] for f in tm.glob("*.json")
               if isinstance(json.loads(f.read_text()), list)}
    # nothing in bddl makes a broken object whole
    assert not any(["broken", False] in v or ["broken", 0] in v for rs in recipes.values() for r in rs
                   for v in (r.get("output_states") or {}).values())
    kinds = lambda s: ("default_fluid_conditions" if "liquid" in ab(s) else
                       "default_non_fluid_conditions" if "physicalSubstance" in ab(s) else "default_visual_conditions")
    checked = 0
    for a, reasons in rep["ruled_out"].items():
        cond = Conditions(a, 0, "omnigibson")
        objs = [s for s, names in cond.parsed_objects.items() for _ in names]
        init = [x for x in cond.parsed_initial_conditions if x[0] in ("contains", "filled", "insource")]
        held = {x[2].rsplit("_", 1)[0] for x in init}
        held |= {s for o in objs for k in ("particleSource", "particleApplier")
                 for s in (ab(o).get(k) or {}).get("conditions", {})}
        for reason, _ in reasons:
            if reason.startswith("no tool of the task removes"):
                system = reason.split()[-1]
                for tool in objs:
                    params = ab(tool).get("particleRemover")
                    if not params or "conditions" not in params:
                        continue
                    conds = params["conditions"].get(system, params.get(kinds(system)))
                    assert conds is None or any(k == "saturated" for k, _ in conds), (a, tool, system)
                    if conds is not None:       # it needs a cleaner: none of the task holds or makes one
                        assert not {v for k, v in conds if k == "saturated"} & held, (a, tool, system)
                checked += 1
            elif reason.startswith("no transition rule of the task makes"):
                out = reason.split()[-1]
                count = lambda s: sum(tax.is_valid_synset(o) and (o == s or o in tax.get_descendants(s)) for o in objs)
                for fam, rs in recipes.items():
                    for r in rs:
                        if not any(tax.is_valid_synset(s) and (out == s or out in tax.get_descendants(s))
                                   for s in (r.get("output_synsets") or {})):
                            continue
                        tools = [*(r.get("container") or r.get("machine") or {}), *(r.get("heat_source") or {})]
                        need = lambda s, n: 1 if {"liquid", "physicalSubstance", "visualSubstance"} & set(ab(s)) else int(n)
                        lacking = [s for s, n in (r.get("input_synsets") or {}).items() if count(s) < need(s, n)]
                        # an input missing from the task must itself be unmakeable from the task's objects
                        makeable = lambda s: any(
                            s in (q.get("output_synsets") or {})
                            and all(count(y) >= need(y, m) for y, m in (q.get("input_synsets") or {}).items())
                            for qs in recipes.values() for q in qs)
                        assert (any(not count(t) for t in tools) or any(not makeable(s) for s in lacking)
                                or (fam in ("slicing", "dicing") and not any("slicer" in ab(o) for o in objs))
                                or (fam == "mixing_stick" and not any("mixingTool" in ab(o) for o in objs))
                                ), (a, r.get("rule_name"))
                checked += 1
    assert checked >= 40


def test_ruled_out_heat_fire_and_holdings_are_decided_by_bddl(rep):
    """The other bddl verdicts, re-derived from bddl's raw files: for "no heat source ... cooks / heats X",
    every heatSource / coldSource of the activity is below X's cookable / heatable temperature and none is
    hotter than any flammable object's ignition temperature (so no fire could heat it either); for "nothing
    of the task pours / gives / fills ... S", no init literal holds S, no object of the activity is a
    particleSource / particleApplier of S, and the activity's goal does not already hold in its init."""
    from bddl.object_taxonomy import ObjectTaxonomy
    tax = ObjectTaxonomy()
    ab = lambda s: tax.get_abilities(s) if tax.is_valid_synset(s) else {}
    checked = 0
    for a, reasons in rep["ruled_out"].items():
        cond = Conditions(a, 0, "omnigibson")
        objs = [s for s, names in cond.parsed_objects.items() for _ in names]
        init = [tuple(x) for x in cond.parsed_initial_conditions]
        sources = [float((ab(o).get("heatSource") or ab(o).get("coldSource"))["temperature"]) for o in objs
                   if "temperature" in (ab(o).get("heatSource") or ab(o).get("coldSource") or {})]
        ignition = [float(ab(o)["flammable"].get("ignition_temperature", 250.0)) for o in objs if "flammable" in ab(o)]
        for reason, _ in reasons:
            m = re.match(r"no heat source or sink of the task (cooks|heats) (\S+)$", reason)
            if m:
                verb, obj = m.groups()
                key, default = {"cooks": ("cookable", 70.0), "heats": ("heatable", 40.0)}[verb]
                need = float(ab(obj)[key].get(f"{key[:-4]}_temperature", default))
                assert all(t < need for t in sources), (a, reason, sources)
                assert not ignition or all(t <= min(ignition) for t in sources), (a, sources)
                checked += 1
            m = re.match(r"nothing of the task (pours|gives|fills) (?:(\S+) with )?(\S+)$", reason)
            if m:
                verb, holder, system = m.groups()
                holds = {x[-1].rsplit("_", 1)[0] for x in init if x[0] in ("contains", "filled", "insource")}
                makes = {s for o in objs for k in ("particleSource", "particleApplier")
                         for s in (ab(o).get(k) or {}).get("conditions", {})}
                if verb == "fills":      # filling needs something filled with it or a source of it
                    holds = {x[-1].rsplit("_", 1)[0] for x in init if x[0] in ("filled", "insource")}
                    makes = {s for o in objs for s in (ab(o).get("particleSource") or {}).get("conditions", {})}
                assert system not in holds | makes, (a, reason)
                if holder:               # the goal's atom is not already true in the init
                    assert not any(x[0] in ("filled", "contains") and x[1].rsplit("_", 1)[0] == holder
                                   and x[2].rsplit("_", 1)[0] == system for x in init), (a, reason)
                checked += 1
    assert checked >= 8


def test_goals_already_true_in_the_init_need_no_pour_or_heat():
    """A hot tub filled with water that must stay filled, a chicken covered with gravy that must stay covered:
    runnable (they were counted as ruled out before)."""
    for a in ("adding_chemicals_to_hot_tub", "putting_roast_in_oven"):
        v = coverage.classify(a, trace=False)
        assert v.runnable, (a, v.reasons)
    t = load_task("putting_roast_in_oven")
    assert coverage.pour_reasons(t) == []
