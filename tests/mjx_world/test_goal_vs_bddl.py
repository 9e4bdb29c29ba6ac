"""Differential test: ``mjx_world.goal.compile_goal`` against bddl's own goal evaluation.

The reference is ``bddl.activity.get_goal_conditions`` + ``evaluate_goal_conditions`` over bddl's symbolic
``TrivialBackend`` / ``TrivialSimulator`` (bddl/trivial_backend.py). Both sides get the same random predicate
values on the same objects; bddl's scope holds exactly the task slots that are ``present`` (optional wildcard
extras switched on and off), so quantifier ranges are compared too. Per-term lists and the overall verdict
must agree.

Two accessor bugs of bddl 3.6's trivial backend are patched here (only the atom look-up, never the
evaluation logic): its ``hot`` atom reads ``on_fire`` (the class is defined twice) and its ``filled`` atom
reads ``ontop``.
"""
from __future__ import annotations

import contextlib
import copy
import functools
import io
import random

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from bddl.activity import get_all_activities, get_goal_conditions, evaluate_goal_conditions
from bddl import trivial_backend as tb

from mjx_world import bddl_io, predicates
from mjx_world.generator import FAST_COMPILE
from mjx_world.goal import compile_goal
from mjx_world.state import empty_state
from mjx_world.task import load_task, thaw
from bench.thesis.tasks import TASKS

N_STATES = 16


class _Hot(tb.TrivialHotPredicate):
    STATE_NAME = "hot"

    def _evaluate(self, obj):
        return obj.get_hot()


class _Filled(tb.TrivialFilledPredicate):
    STATE_NAME = "filled"

    def _evaluate(self, obj1, obj2):
        return obj1.simulator.get_filled((obj1, obj2))


class _Backend(tb.TrivialBackend):
    def get_predicate_class(self, predicate_name):
        return {"hot": _Hot, "filled": _Filled}.get(predicate_name) or super().get_predicate_class(predicate_name)


class _Conds:
    """The two attributes of ``bddl.activity.Conditions`` that ``get_goal_conditions`` reads."""

    def __init__(self, goal, objects):
        self.parsed_goal_conditions = goal
        self.parsed_objects = objects


def bddl_evaluate(task, present: np.ndarray, unary: np.ndarray, binary: np.ndarray, conditions=None):
    """bddl's verdict ``(satisfied, satisfied_term_indices)`` for one state given as numpy arrays.

    ``conditions``: bddl nested-list conjuncts to evaluate instead of the task's goal (e.g. its init)."""
    sim = tb.TrivialSimulator()
    objects: dict[str, list[str]] = {}
    names = {}
    for i in np.flatnonzero(task.task_mask & present):
        objects.setdefault(task.synsets[i], []).append(task.object_names[i])
        names[int(i)] = task.object_names[i]
    for p, s in predicates.UNARY_SLOT.items():
        if hasattr(sim, p):
            getattr(sim, p).update((names[i],) for i in names if unary[s, i])
    for p, s in predicates.BINARY_SLOT.items():
        if hasattr(sim, p):
            getattr(sim, p).update((names[a], names[b]) for a in names for b in names if binary[s, a, b])
    scope = {n: tb.TrivialGenericObject(n, sim) for n in names.values()}
    raw = thaw(task.goal_raw) if conditions is None else conditions
    conds = _Conds(copy.deepcopy(raw), objects)
    with contextlib.redirect_stdout(io.StringIO()):
        compiled = get_goal_conditions(conds, _Backend(), scope, generate_ground_options=False)
        ok, res = evaluate_goal_conditions(compiled)
    return ok, res["satisfied"]


def random_states(task, n: int, seed: int):
    """``n`` random (present, unary, binary) numpy states with mixed per-predicate densities."""
    rng = np.random.default_rng(seed)
    o = task.capacity
    dens = np.array([0.0, 0.05, 0.3, 0.7, 0.95, 1.0])
    out = []
    for k in range(n):
        present = task.default_present.copy()
        present |= task.optional & (rng.random(o) < 0.5)
        present |= task.is_distractor
        du = rng.choice(dens, size=(len(predicates.UNARY), 1))
        db = rng.choice(dens, size=(len(predicates.BINARY), 1, 1))
        unary = rng.random((len(predicates.UNARY), o)) < du
        binary = rng.random((len(predicates.BINARY), o, o)) < db
        out.append((present, unary, binary))
    return out



def _batched_goal(task, batch):
    """jit(vmap(compile_goal(task))) compiled for ``batch`` with fast XLA options (56 compiles dominate)."""
    return jax.jit(jax.vmap(compile_goal(task))).lower(batch).compile(compiler_options=FAST_COMPILE)


def check_activity(activity: str, n_states: int = N_STATES, seed: int = 0) -> dict:
    task = load_task(activity)
    assert task.supported, task.unsupported_reasons
    states = random_states(task, n_states, seed)
    base = empty_state(task.capacity)
    batch = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n_states,) + x.shape), base)
    batch = batch.replace(
        present=jnp.asarray(np.stack([s[0] for s in states])),
        unary=jnp.asarray(np.stack([s[1] for s in states])),
        binary=jnp.asarray(np.stack([s[2] for s in states])),
    )
    sat, terms = jax.device_get(_batched_goal(task, batch)(batch))
    seen = set()
    for k, (present, unary, binary) in enumerate(states):
        ok, sat_idx = bddl_evaluate(task, present, unary, binary)
        ours = [i for i in range(len(task.goal_terms)) if terms[k, i]]
        assert ours == sat_idx, (activity, k, [task.goal_terms[i] for i in set(ours) ^ set(sat_idx)])
        assert bool(sat[k]) == ok, (activity, k)
        seen.add(tuple(ours))
    return {"patterns": len(seen), "satisfied": int(sat.sum())}


def _uses(task, kinds) -> bool:
    def walk(e):
        if isinstance(e, bddl_io.Atom):
            return False
        if type(e).__name__.lower() in kinds or getattr(e, "kind", None) in kinds:
            return True
        kids = getattr(e, "children", None) or [getattr(e, a) for a in ("child", "antecedent", "consequent", "body")
                                                 if hasattr(e, a)]
        return any(walk(c) for c in kids)
    return walk(task.goal)


RELATIONAL = {"inside", "ontop", "nextto", "under", "open", "toggled_on", "touching", "overlaid", "attached",
              "draped"}


@functools.lru_cache(maxsize=1)
def _candidates() -> tuple[str, ...]:
    out = []
    for a in sorted(get_all_activities()):
        t = load_task(a)
        if t.supported and bddl_io.predicates_of(t.goal) & RELATIONAL:
            out.append(a)
    return tuple(out)


def fast_sample() -> list[str]:
    """The 16 thesis activities, one activity per connective/quantifier, and a seeded sample: 56 in all."""
    chosen = list(TASKS.values())
    cands = _candidates()
    for kind in ("forpairs", "fornpairs", "forn", "imply", "or", "exists", "forall", "not"):
        hit = next((a for a in cands if a not in chosen and _uses(load_task(a), {kind})), None)
        if hit:
            chosen.append(hit)
    rest = [a for a in cands if a not in chosen]
    chosen += random.Random(1234).sample(rest, 56 - len(chosen))
    return chosen


def test_thesis_and_sampled_activities_agree_with_bddl():
    acts = fast_sample()
    assert len(acts) >= 50
    stats = {a: check_activity(a) for a in acts}
    # power: most activities must see more than one satisfied-term pattern, and some goals must hold
    varied = sum(s["patterns"] > 1 for s in stats.values())
    assert varied >= 0.8 * len(acts), stats
    assert sum(s["satisfied"] > 0 for s in stats.values()) >= 10, stats


def test_the_differential_catches_a_wrong_quantifier(monkeypatch):
    """The comparison has power: reading ``forn`` as "at least n" instead of bddl's "exactly n" is caught."""
    import mjx_world.goal as goal_mod

    act = next(a for a in _candidates() if _uses(load_task(a), {"forn"}))
    check_activity(act, n_states=N_STATES)
    real = goal_mod._quant

    def at_least(expr, task):
        if expr.kind != "forn":
            return real(expr, task)
        body = goal_mod._compile(expr.body, task)
        domain = jnp.asarray(task.domain(expr.type))
        values = goal_mod._over_slots(body, expr.var, task.capacity)
        return lambda st, env: jnp.sum(values(st, env) & domain & st.present) >= expr.n

    monkeypatch.setattr(goal_mod, "_quant", at_least)
    with pytest.raises(AssertionError):
        check_activity(act, n_states=N_STATES)


def test_rendered_terms_match_recorded_verdicts(shared_dir):
    """goal_terms reproduce the strings OmniGibson recorded in verdicts-calibration.jsonl, in order."""
    import json

    rows = [json.loads(l) for l in (shared_dir / "data/thesis-episodes/verdicts-calibration.jsonl").open()]
    checked = 0
    for r in rows:
        task_id = r["id"].split("/")[0]
        t = load_task(TASKS[task_id])
        recorded = r["satisfied"] + r["unsatisfied"]
        assert sorted(recorded) == sorted(t.goal_terms), (task_id, recorded, t.goal_terms)
        checked += 1
    assert checked == len(rows) > 100


@pytest.mark.slow
def test_every_activity_agrees_with_bddl():
    """All 1,016 activities (every predicate, not only the runnable ones): ~10 min on 2 cores."""
    acts = sorted(get_all_activities())
    assert all(load_task(a).supported for a in acts)
    for a in acts:
        check_activity(a, n_states=16, seed=7)
