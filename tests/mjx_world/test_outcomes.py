"""mjx_world.outcomes: every parameter of the outcome model changes a verdict where it should and nowhere it
should not; the reference world implements the same model and agrees with the JAX world in distribution;
the fit recovers known parameters and its saved figures are consistent."""
from __future__ import annotations

import functools
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bt_compile import status as S
from mjx_world import failures as F
from mjx_world import outcome_fit as FIT
from mjx_world import outcomes as OC
from mjx_world.generator import canonical_state
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.primitives import PRIMITIVE_ID, compile_tables, statics_from_task, step_with
from mjx_world.reference import ReferenceWorld
from mjx_world.task import load_task

INSIDE, ONTOP, OPEN = BINARY_SLOT["inside"], BINARY_SLOT["ontop"], UNARY_SLOT["open"]


@functools.lru_cache(maxsize=None)
def _task(activity):
    return load_task(activity)


PLAN_LEN = 8   # plans are padded with unknown leaves (they change nothing), so one compile serves them all


@functools.lru_cache(maxsize=None)
def _stepper(activity, profile):
    task = _task(activity)
    st, tb, s0 = statics_from_task(task), compile_tables(profile), canonical_state(task)

    def run(table, prims, args, key):
        def body(s, xs):
            p, a, k = xs
            s, status, code = step_with(s, p, jnp.stack([a, jnp.int32(-1)]), k, st, tb, table)
            return s, (status, code)
        s, (status, code) = jax.lax.scan(body, s0, (prims, args, jax.random.split(key, PLAN_LEN)))
        return s, status, code

    return jax.jit(run)


def _arrays(task, plan_names):
    prims = np.full(PLAN_LEN, -1, np.int32)
    args = np.full(PLAN_LEN, -1, np.int32)
    for i, (p, n) in enumerate(plan_names):
        prims[i], args[i] = PRIMITIVE_ID[p], _slot(task, n)
    return jnp.asarray(prims), jnp.asarray(args)


def _slot(task, name):
    return task.object_names.index(name)


def _run(activity, profile, model, plan_names, key=0):
    task = _task(activity)
    table = model.outcome_table(task, profile)
    s, status, code = _stepper(activity, profile)(table, *_arrays(task, plan_names), jax.random.PRNGKey(key))
    k = len(plan_names)
    return jax.tree_util.tree_map(np.asarray, s), np.asarray(status)[:k], np.asarray(code)[:k]


TOYS = "picking_up_toys"
BOX, BALL, GAME1, GAME2, BED = ("toy_box.n.01_1", "tennis_ball.n.01_1", "board_game.n.01_1", "board_game.n.01_2",
                                "bed.n.01_1")
#: a small ball into the empty box (fill ~0.15), then two board games (the second one crowds it: fill ~1.4),
#: then a board game on the bed
TOY_PLAN = (("GRASP", BALL), ("PLACE_INSIDE", BOX), ("GRASP", GAME1), ("PLACE_INSIDE", BOX),
            ("GRASP", GAME2), ("PLACE_INSIDE", BOX), ("GRASP", "board_game.n.01_3"), ("PLACE_ON_TOP", BED))
LUNCH = "preparing_lunch_box"
FRIDGE, PACK, SANDWICH, COUNTER = ("electric_refrigerator.n.01_1", "packing_box.n.02_1", "club_sandwich.n.01_1",
                                   "countertop.n.01_1")


def _inside(activity, s, a, b):
    task = _task(activity)
    return bool(s.binary[INSIDE, _slot(task, a), _slot(task, b)])


def test_no_model_is_the_deterministic_world():
    base = _run(TOYS, "omnigibson", OC.NO_OUTCOMES, TOY_PLAN)
    assert (base[1] == S.SUCCESS).all() and (base[2] == F.NONE).all()
    assert all(_inside(TOYS, base[0], x, BOX) for x in (BALL, GAME1, GAME2))
    assert not OC.NO_OUTCOMES.active and OC.OutcomeModel((("grasp", 0.0),)).active


@pytest.mark.parametrize("profile", ["omnigibson", "strict"])
def test_inside_bias_fails_placements_into_receptacles_only(profile):
    model = OC.OutcomeModel((("inside_bias", 30.0),))
    s, status, code = _run(TOYS, profile, model, TOY_PLAN)
    assert not any(_inside(TOYS, s, x, BOX) for x in (BALL, GAME1, GAME2))
    assert status[0] == S.SUCCESS
    if profile == "omnigibson":   # drift: OmniGibson's fallback reports success, the object lies on the floor
        assert (status == S.SUCCESS).all() and (code == F.NONE).all()
        assert s.held == -1
    else:                         # strict: the placement fails, the hand keeps the ball; the next GRASP fails
        assert status[1] == S.FAILURE and code[1] == F.NOISE
        assert status[2] == S.FAILURE and code[2] not in (F.NONE, F.NOISE)
    # placing on top and grasping are untouched by it, and so is the same plan under ON_TOP's bias
    task = _task(TOYS)
    on_bed = (("GRASP", "board_game.n.01_3"), ("PLACE_ON_TOP", BED))
    s, status, _ = _run(TOYS, profile, model, on_bed)
    assert (status == S.SUCCESS).all() and s.binary[ONTOP, _slot(task, "board_game.n.01_3"), _slot(task, BED)]
    s2, _, _ = _run(TOYS, profile, OC.OutcomeModel((("ontop_bias", 30.0),)), TOY_PLAN[:6])
    assert all(_inside(TOYS, s2, x, BOX) for x in (BALL, GAME1, GAME2))
    s3, _, _ = _run(TOYS, profile, OC.OutcomeModel((("ontop_bias", 30.0),)), on_bed)
    assert not s3.binary[ONTOP, _slot(task, "board_game.n.01_3"), _slot(task, BED)]


def test_inside_fill_fails_crowded_placements_not_roomy_ones():
    """bias 0 and a steep fill slope: p ~ 1 above fill 1, ~ 0 below. The ball (fill 0.15) and the first board
    game (0.86) stay; the second board game (fill 1.57) does not."""
    model = OC.OutcomeModel((("inside_bias", 0.0), ("inside_fill", 60.0)))
    s, _, _ = _run(TOYS, "omnigibson", model, TOY_PLAN)
    assert _inside(TOYS, s, BALL, BOX) and _inside(TOYS, s, GAME1, BOX) and not _inside(TOYS, s, GAME2, BOX)
    # a negative slope inverts it: the roomy placements fail (the box stays empty, so every one is roomy)
    s, _, _ = _run(TOYS, "omnigibson", OC.OutcomeModel((("inside_bias", 0.0), ("inside_fill", -60.0))), TOY_PLAN)
    assert not any(_inside(TOYS, s, x, BOX) for x in (BALL, GAME1, GAME2))


LUNCH_PLAN = (("GRASP", SANDWICH), ("PLACE_INSIDE", FRIDGE), ("OPEN", FRIDGE), ("GRASP", SANDWICH),
              ("PLACE_INSIDE", FRIDGE), ("GRASP", "half__apple.n.01_1"), ("PLACE_INSIDE", PACK))


def test_inside_closed_fails_placements_into_closed_containers_only():
    """omnigibson never checks that a container is open; the model makes the closed fridge lose the object,
    while the open fridge and the (not openable) packing box keep theirs."""
    model = OC.OutcomeModel((("inside_bias", -14.0), ("inside_closed", 40.0)))
    base = _run(LUNCH, "omnigibson", OC.NO_OUTCOMES, LUNCH_PLAN[:2])
    assert _inside(LUNCH, base[0], SANDWICH, FRIDGE)
    s, status, _ = _run(LUNCH, "omnigibson", model, LUNCH_PLAN[:2])
    assert not _inside(LUNCH, s, SANDWICH, FRIDGE) and (status == S.SUCCESS).all()
    s, status, _ = _run(LUNCH, "omnigibson", model, LUNCH_PLAN)
    assert _inside(LUNCH, s, SANDWICH, FRIDGE) and _inside(LUNCH, s, "half__apple.n.01_1", PACK)


def test_ontop_fill_fails_crowded_surfaces_not_large_ones():
    """A board game on the bed (fill 0.007) stays, on the small toy box (0.7 + what is on it) it does not."""
    model = OC.OutcomeModel((("ontop_bias", 0.0), ("ontop_fill", 60.0)))
    plan = (("GRASP", GAME1), ("PLACE_ON_TOP", BED), ("GRASP", GAME2), ("PLACE_ON_TOP", BOX),
            ("GRASP", "board_game.n.01_3"), ("PLACE_ON_TOP", BOX))
    s, _, _ = _run(TOYS, "omnigibson", model, plan)
    task = _task(TOYS)
    on = lambda a, b: bool(s.binary[ONTOP, _slot(task, a), _slot(task, b)])
    assert on(GAME1, BED) and on(GAME2, BOX) and not on("board_game.n.01_3", BOX)


@pytest.mark.parametrize("profile", ["omnigibson", "strict"])
def test_grasp_fails_grasps_only(profile):
    s, status, code = _run(TOYS, profile, OC.OutcomeModel((("grasp", 30.0),)), TOY_PLAN[:2])
    assert status[0] == S.FAILURE and code[0] == F.NOISE and s.held == -1
    # the placement then fails for its own reason (nothing held), not by the model
    assert code[1] not in (F.NONE, F.NOISE)
    s, status, _ = _run(TOYS, profile, OC.OutcomeModel((("grasp", 30.0),)), (("NAVIGATE_TO", BOX),))
    assert status[0] == S.SUCCESS


def test_articulate_fails_open_and_close_only():
    model = OC.OutcomeModel((("articulate", 30.0),))
    s, status, code = _run(LUNCH, "omnigibson", model, (("OPEN", FRIDGE), ("GRASP", SANDWICH)))
    assert status[0] == S.FAILURE and code[0] == F.NOISE and not s.unary[OPEN, _slot(_task(LUNCH), FRIDGE)]
    assert status[1] == S.SUCCESS
    s, status, _ = _run(LUNCH, "omnigibson", OC.OutcomeModel((("grasp", 30.0),)), (("OPEN", FRIDGE),))
    assert status[0] == S.SUCCESS and s.unary[OPEN, _slot(_task(LUNCH), FRIDGE)]


MODERATE = OC.OutcomeModel((("inside_bias", 0.0), ("inside_fill", 1.0), ("inside_closed", 1.0),
                            ("ontop_bias", -1.0), ("ontop_fill", 0.5), ("grasp", -2.0), ("articulate", -1.5)))


@pytest.mark.parametrize("profile", ["omnigibson", "strict"])
def test_reference_world_agrees_in_distribution(profile):
    """N episodes of one plan with moderate probabilities in both worlds (JAX keys, NumPy rng; fixed seeds):
    the frequency of every step's outcome (status) and of every final inside relation agree within 4.5
    standard errors of the difference of two proportions, and both match the product formula's success
    probability of the placements."""
    n = 600
    activity, plan = LUNCH, (("NAVIGATE_TO", FRIDGE), ("OPEN", FRIDGE), ("GRASP", SANDWICH), ("PLACE_INSIDE", FRIDGE),
                             ("GRASP", "half__apple.n.01_1"), ("PLACE_INSIDE", PACK))
    task = _task(activity)
    slots = tuple((p, _slot(task, a)) for p, a in plan)
    table = MODERATE.outcome_table(task, profile)
    run = _stepper(activity, profile)
    keys = jax.random.split(jax.random.PRNGKey(11), n)
    prims, args = _arrays(task, plan)
    s, status, _ = jax.vmap(lambda k: run(table, prims, args, k))(keys)
    jax_status = np.asarray(status)[:, :len(plan)] == S.SUCCESS
    pairs = [(SANDWICH, FRIDGE), ("half__apple.n.01_1", PACK)]
    jax_rel = np.stack([np.asarray(s.binary)[:, INSIDE, _slot(task, a), _slot(task, b)] for a, b in pairs], -1)
    rng = np.random.default_rng(5)
    ref_status, ref_rel = [], []
    for _ in range(n):
        w = ReferenceWorld(task, profile, canonical_state(task), noise=MODERATE, rng=rng)
        ref_status.append([w.execute(p, (a, -1))[0] == S.SUCCESS for p, a in slots])
        ref_rel.append([bool(w.binary[INSIDE, _slot(task, a), _slot(task, b)]) for a, b in pairs])
    for a, b in ((jax_status, np.array(ref_status)), (jax_rel, np.array(ref_rel))):
        pa, pb = a.mean(0), b.mean(0)
        pooled = (pa + pb) / 2
        se = np.sqrt(np.maximum(pooled * (1 - pooled) * 2 / n, 1e-12))
        assert (np.abs(pa - pb) <= 4.5 * se + 1e-9).all(), (pa, pb)
    assert jax_rel.any(0).all() and (~jax_rel).any(0).all()     # both outcomes occur: the test can fail
    # NAVIGATE_TO is never affected; the grasp (the hand is free whatever OPEN did) fails with sigmoid(-2)
    assert jax_status[:, 0].all()
    assert abs(jax_status[:, 2].mean() - (1 - OC.sigmoid(-2.0))) < 4.5 * np.sqrt(0.1 / n)


def test_reference_world_disagreeing_model_is_detected():
    """The same comparison between the JAX world and a reference world with a different parameter fails."""
    n = 600
    task = _task(TOYS)
    slots = tuple((p, _slot(task, a)) for p, a in TOY_PLAN[:4])
    m1 = OC.OutcomeModel((("inside_bias", 0.0), ("inside_fill", 1.0)))
    m2 = OC.OutcomeModel((("inside_bias", 0.8), ("inside_fill", 1.0)))
    prims, args = _arrays(task, TOY_PLAN[:4])
    table = m1.outcome_table(task, "omnigibson")
    s, _, _ = jax.vmap(lambda k: _stepper(TOYS, "omnigibson")(table, prims, args, k))(
        jax.random.split(jax.random.PRNGKey(3), n))
    pj = np.asarray(s.binary)[:, INSIDE, _slot(task, GAME1), _slot(task, BOX)].mean()
    rng = np.random.default_rng(1)
    hits = 0
    for _ in range(n):
        w = ReferenceWorld(task, "omnigibson", canonical_state(task), noise=m2, rng=rng)
        for p, a in slots:
            w.execute(p, (a, -1))
        hits += bool(w.binary[INSIDE, _slot(task, GAME1), _slot(task, BOX)])
    pr = hits / n
    se = np.sqrt(((pj + pr) / 2) * (1 - (pj + pr) / 2) * 2 / n)
    assert abs(pj - pr) > 4.5 * se


def _synthetic_rows(theta, n=400, seed=0):
    """Exposure rows drawn from the model ``theta``: random numbers of steps per family and fills."""
    rng = np.random.default_rng(seed)
    m = OC.OutcomeModel.from_theta(theta)
    rows = []
    for i in range(n):
        xs = []
        for fam in (OC.INSIDE, OC.ONTOP, OC.GRASP, OC.ARTICULATE):
            for _ in range(rng.integers(0, 4)):
                xs.append(OC.features(fam, float(rng.normal(-1.0, 1.0)), bool(rng.random() < 0.3)))
        p = np.prod([1 - OC.sigmoid(m.logit(x)) for x in xs]) if xs else 1.0
        rows.append(dict(task=f"t{i % 5}", det=True, recorded=bool(rng.random() < p), x=[list(x) for x in xs]))
    return rows


def test_fit_recovers_parameters_and_beats_a_wrong_model_held_out():
    truth = np.array([-0.5, 1.5, 0.0, -2.0, 0.0, -3.0, -4.0])
    rows = _synthetic_rows(truth)
    theta = FIT.fit(rows)
    assert abs(theta[0] - truth[0]) < 0.8 and abs(theta[1] - truth[1]) < 1.0 and abs(theta[3] - truth[3]) < 1.0
    p_loto, thetas = FIT.loto(rows)
    assert set(thetas) == {f"t{i}" for i in range(5)}
    y = [r["recorded"] for r in rows]
    det = FIT.scores(np.ones(len(rows)), y)
    assert FIT.scores(p_loto, y)["brier"] < det["brier"]
    assert FIT.scores(p_loto, y)["log_loss"] < det["log_loss"]


def test_scores_by_hand():
    s = FIT.scores([1.0, 0.0, 0.5], [1, 1, 0])
    assert s["brier"] == pytest.approx((0 + 1 + 0.25) / 3)
    pc = lambda p: FIT.EPS + (1 - 2 * FIT.EPS) * p
    assert s["log_loss"] == pytest.approx(-(np.log(pc(1.0)) + np.log(pc(0.0)) + np.log(1 - pc(0.5))) / 3)


def test_saved_parameters_are_complete_and_their_figures_consistent():
    d = json.loads(OC.DATA.read_text())
    assert set(d["params"]) == set(OC.PARAMS)
    assert OC.fitted().active
    for k in ("deterministic", "loto", "fitted_in_sample"):
        assert 0 <= d[k]["brier"] <= 1 and d[k]["n"] == d["used"]
    assert set(d["loto_params"]) == set(d["per_task"])
    assert sum(t["n"] for t in d["per_task"].values()) == d["used"]


@pytest.mark.slow
def test_fit_command_reproduces_the_saved_parameters(shared_dir, capsys):
    from bench.thesis import calibration as C
    assert C.main(["--fit", "--no-save", "--json", "--episodes", str(shared_dir / "data" / "thesis-episodes")]) == 0
    rep = json.loads(capsys.readouterr().out)
    saved = json.loads(OC.DATA.read_text())
    assert rep["params"] == pytest.approx(saved["params"], abs=1e-3)
    assert rep["loto"]["brier"] < rep["deterministic"]["brier"]


def test_uniform_noise_through_the_outcome_table_is_the_noise_table():
    """make_context always carries an OutcomeTable: for a NoiseConfig its probabilities are exactly the noise
    table's (bit for bit), never silent; the sweep's default is the fitted model, ``--noise`` replaces it."""
    from bench import simulate, sweep
    from mjx_world.primitives import NoiseConfig
    task = _task(TOYS)
    st = statics_from_task(task)
    noise = NoiseConfig(prob=0.1, per_primitive=(("PLACE_INSIDE", 0.3),))
    tab = OC.uniform_table(noise, task, "omnigibson")
    s = canonical_state(task)
    probs = [float(tab.prob(s, st, jnp.int32(r), jnp.int32(_slot(task, BOX)))) for r in range(len(noise.table()))]
    assert probs == [float(x) for x in noise.table()]
    assert not np.asarray(tab.silent).any() and bool(tab.active)
    assert not bool(OC.uniform_table(NoiseConfig(), task, "omnigibson").active)
    assert sweep.SweepConfig(sweep.SourceConfig(model="replay")).world.outcomes == "fitted"
    assert sweep.build_parser().parse_args(["--model", "replay", "--out", "x"]).outcomes == "fitted"
    assert simulate.Simulator(outcomes="fitted")._noise() == OC.fitted()
    assert simulate.Simulator(noise=0.1, outcomes="fitted")._noise() == NoiseConfig(prob=0.1)
    assert not simulate.Simulator(outcomes="none")._noise().active
