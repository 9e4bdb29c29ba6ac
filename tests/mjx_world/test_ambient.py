"""Ambient cooling and thawing (mjx_world.ambient): a hot / frozen object away from every heat source / sink
returns to room temperature after the number of primitives OmniGibson's decay gives, in the JAX world and,
independently, in the reference world; coverage counts the cooling / thawing goals."""
from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

from mjx_world import ambient as AM
from mjx_world import coverage
from mjx_world.generator import canonical_state
from mjx_world.predicates import UNARY_SLOT
from mjx_world.reference_dynamics import primitives_until
from mjx_world.task import load_task

_HOT, _FROZEN = UNARY_SLOT["hot"], UNARY_SLOT["frozen"]


def closed_form(start, threshold):
    """The least n with |T(n) - 23| < |threshold - 23|, T(n) = 23 + (start - 23) exp(-0.02 * n * 5/3)."""
    n = 0
    while abs((start - 23.0) * math.exp(-0.02 * AM.PRIMITIVE_S * n)) >= abs(threshold - 23.0):
        n += 1
    return n


@pytest.mark.parametrize("start, threshold", [(55.0, 40.0), (250.0, 40.0), (-30.0, 0.0), (-18.0, 0.0),
                                              (1980.0, 40.0), (100.0, 70.0)])
def test_lapse_counts_follow_omnigibsons_decay(start, threshold):
    n = closed_form(start, threshold)
    assert int(AM.lapse(jnp.float32(start), jnp.float32(threshold))) == min(n, AM.CLOCK_MAX)
    assert primitives_until(start, threshold) == min(n, AM.CLOCK_MAX)


def test_lapse_edges():
    # not beyond the threshold: nothing to count; a threshold on the far side of room temperature never lapses
    assert int(AM.lapse(jnp.float32(30.0), jnp.float32(40.0))) == 0 == primitives_until(30.0, 40.0)
    assert int(AM.lapse(jnp.float32(50.0), jnp.float32(20.0))) == AM.CLOCK_MAX == primitives_until(50.0, 20.0)
    grid = np.array([-60, -18, -1, 0, 4, 22, 24, 39, 40, 45, 70, 100, 180, 250, 1980], np.float32)
    jx = np.asarray(AM.lapse(jnp.asarray(grid)[:, None], jnp.asarray(grid)[None, :]))
    ref = np.array([[primitives_until(a, b) for b in grid] for a in grid])
    assert np.array_equal(jx, ref)


def _run(both_worlds, activity, plan):
    """Per step (clock, unary); the two worlds agree on both after every step (conftest.run_both)."""
    task, states, _ = both_worlds(activity, plan, succeed=False)
    return task, [(np.asarray(x.clock), np.asarray(x.unary)) for x in states]


def test_a_cake_taken_out_of_the_oven_cools_after_the_count_of_the_ovens_temperature(both_worlds):
    task, steps = _run(both_worlds, "cool_cakes", [("NAVIGATE_TO", 1), ("OPEN", 1), ("GRASP", 0), ("NAVIGATE_TO", 2),
                                      ("PLACE_ON_TOP", 2)] + [("NAVIGATE_TO", 1), ("NAVIGATE_TO", 2)] * 40)
    assert task.synsets[0] == "fruitcake.n.02" and task.synsets[1] == "oven.n.01"
    n = closed_form(250.0, 40.0)                   # the oven's temperature (bddl), the cake's heat temperature
    hot = [bool(u[_HOT, 0]) for _, u in steps]
    # the first NAVIGATE_TO leaves it in the closed, running oven (count n); OPEN stops the oven
    assert steps[0][0][0] == n and hot[: n] == [True] * n and hot[n] is False


def test_a_cake_left_in_the_running_oven_stays_hot(both_worlds):
    _, steps = _run(both_worlds, "cool_cakes", [("NAVIGATE_TO", 2)] * 100)
    assert all(bool(u[_HOT, 0]) for _, u in steps)


def test_frozen_chicken_out_of_the_fridge_thaws(both_worlds):
    task = load_task("defrost_meat")
    chicken, fridge = task.synsets.index("chicken.n.01"), task.synsets.index("electric_refrigerator.n.01")
    task, steps = _run(both_worlds, "defrost_meat", [("NAVIGATE_TO", fridge), ("OPEN", fridge)] + [("NAVIGATE_TO", chicken)] * 40)
    n = closed_form(-18.0, 0.0)
    frozen = [bool(u[_FROZEN, chicken]) for _, u in steps]
    assert frozen[: n] == [True] * n and not any(frozen[n:])


def test_the_inits_hot_and_frozen_objects_start_counted():
    s = canonical_state(load_task("thawing_frozen_food"))
    task = load_task("thawing_frozen_food")
    frozen = np.flatnonzero(np.asarray(s.unary[_FROZEN]))
    assert frozen.size == 4
    assert (np.asarray(s.clock)[frozen] == closed_form(-30.0, 0.0)).all()
    assert not np.asarray(s.clock)[np.setdiff1d(np.arange(task.capacity), frozen)].any()


def test_coverage_counts_cooling_and_thawing():
    for a in ("cool_cakes", "defrost_meat", "thawing_frozen_food"):
        v = coverage.classify(a, trace=False)
        assert v.runnable and v.runnable_omnigibson, (a, v.reasons)
    v = coverage.classify("preserving_vegetables", trace=False)
    assert not v.runnable and all(coverage.bddl_definition(r) for r in v.reasons), v.reasons
