"""Greedy best-first search over the symbolic world state, and :func:`plan` (search + XML).

Only successful steps are edges (a plan is a Sequence: any failure fails the tree); states are deduplicated on
their symbolic facts (relations, hand, last navigation target). The frontier is ordered by the heuristic
(:func:`bench.planner.heuristic.goal_distance`), ties broken by depth, so plateaus (grasp-then-place) are
searched breadth-first. The goal test is the compiled BDDL goal (:func:`bench.planner.tables.goal_reached`).
"""
from __future__ import annotations

import functools
import heapq
import itertools
import time
from dataclasses import dataclass

import jax
import numpy as np

from mjx_world.bddl_io import atoms_with_polarity
from mjx_world.generator import canonical_state
from mjx_world.profiles import as_profile

from .candidates import candidate_steps
from .emit import VARIANTS, object_name, to_xml
from .expand import Expander
from .heuristic import goal_distance
from .tables import clock_matters, goal_reached
from .view import as_view, flip_sheds, grasp_carries, state_key, tool_wipes_itself


@dataclass(frozen=True)
class PlanResult:
    """A plan: ``xml`` (BT.CPP v4, ``None`` if unsolved), ``actions`` ((primitive, object name), ...) in
    execution order, ``expanded_states`` (search effort), ``solved`` (goal reached within the limits)."""

    xml: str | None
    actions: tuple[tuple[str, str | None], ...]
    expanded_states: int
    solved: bool
    slots: tuple[tuple[str, int], ...] = ()   # (primitive, object slot, -1 for none) in execution order


def _openable(task, profile) -> np.ndarray | None:
    """bool[O] openable objects where placing inside needs an open container (the heuristic charges an OPEN)."""
    if not as_profile(profile).places_inside_open_only:
        return None
    openable = np.zeros(task.capacity, bool)
    ab = np.asarray(task.abilities.get("openable", openable), bool)[: task.capacity]
    openable[: ab.shape[0]] = ab
    return openable


#: the primitive-count bound of a plan: at least this, and at least :data:`DEPTH_PER_ACTION` primitives per action
#: the heuristic counts at the start (twelve chips to place and cover three times need more than 96)
MIN_DEPTH, DEPTH_PER_ACTION = 96, 3


def search(task, state, *, profile: str = "omnigibson", max_depth: int | None = None, max_expansions: int = 5000,
           max_seconds: float | None = None):
    """Greedy best-first search from ``state``: ``(steps or None, expanded_states)``.

    ``steps`` are (primitive, slot) pairs including the NAVIGATE_TO of each macro step; ``max_depth`` bounds
    the primitive count of a plan (``None``: :data:`MIN_DEPTH`, or :data:`DEPTH_PER_ACTION` per action of the
    start's heuristic where that is more); ``max_seconds`` (wall clock from the call, compiles included, checked
    between expansions) the search time.

    Where the goal has ``covered`` atoms, two heuristics take turns (a queue each, one shared set of expanded
    states): the refined one (a stain costs its tool's grasp, switch-on and soak) and the plain one (one
    action per atom), so a task whose tool detour the refined estimate gets wrong is still found by the
    other. Elsewhere both would agree and one queue is searched. Where it has ``real`` atoms (a recipe), a
    further queue breaks ties deepest first: a recipe's plateaus (pour one input after another, the holders
    put down in between) are long, and breadth-first over them spends the time on equivalent orders.
    """
    deadline = None if max_seconds is None else time.perf_counter() + max_seconds
    state = jax.tree_util.tree_map(np.asarray, state)
    candidates = candidate_steps(task, profile, state)
    expander = Expander(task, profile, candidates)
    if goal_reached(task, state):
        return (), 0
    preds = _goal_preds(task)
    # (refined particle costs, ties deepest first) per queue
    modes = [(True, False)] + [(False, False)] * ("covered" in preds) + [(True, True)] * ("real" in preds)
    view = functools.partial(as_view, openable=_openable(task, profile), carry=grasp_carries(profile),
                             flip=flip_sheds(profile), wipes_self=tool_wipes_itself(profile))
    refined = [m for m, _deep in modes]
    sign = [-1 if deep else 1 for _m, deep in modes]

    def distances(st) -> list[float]:
        """The heuristic of each queue; queues that differ only in tie-breaking share one evaluation."""
        h = {m: goal_distance(task, view(st, refined=m)) for m in dict.fromkeys(refined)}
        return [h[m] for m in refined]

    counter = itertools.count()
    keep_clock = clock_matters(task)
    key0 = state_key(state, keep_clock)
    frontiers = [[(h, 0, next(counter), key0, state, (), 0)] for h in distances(state)]
    if max_depth is None:
        h0 = max(f[0][0] for f in frontiers)
        max_depth = max(MIN_DEPTH, int(DEPTH_PER_ACTION * h0) if np.isfinite(h0) else MIN_DEPTH)
    seen, done = {key0}, set()
    expanded = turn = 0
    while any(frontiers) and expanded < max_expansions and (deadline is None or time.perf_counter() < deadline):
        queue = frontiers[turn % len(frontiers)] or next(f for f in frontiers if f)
        turn += 1
        _h, _tie, _c, key, st, steps, depth = heapq.heappop(queue)
        if key in done:                 # expanded from the other queue already
            continue
        done.add(key)
        expanded += 1
        navigate = expander.navigates(st)
        idx, succ, ok = expander(st)
        for j in np.flatnonzero(ok):
            k = int(idx[j])
            length = 2 if navigate[k] else 1
            if depth + length > max_depth:
                continue
            nxt = jax.tree_util.tree_map(lambda x, j=j: x[j], succ)
            key = state_key(nxt, keep_clock)
            if key in seen:
                continue
            seen.add(key)
            prim, obj = candidates[k]
            new_steps = steps + ((("NAVIGATE_TO", obj),) if navigate[k] else ()) + ((prim, obj),)
            hs = distances(nxt)
            if min(hs) == 0 and goal_reached(task, nxt):
                return new_steps, expanded
            c = next(counter)
            for f, h, sg in zip(frontiers, hs, sign):
                heapq.heappush(f, (h, sg * (depth + length), c, key, nxt, new_steps, depth + length))
    return None, expanded


def _goal_preds(task) -> set[str]:
    return {atom.pred for atom, _pol in atoms_with_polarity(task.goal)}


def plan(task, state=None, *, profile: str = "omnigibson", variant: str = "plain", max_depth: int | None = None,
         max_expansions: int = 5000, max_seconds: float | None = None) -> PlanResult:
    """Plan ``task`` from ``state`` (its canonical instance when ``None``) under ``profile``.

    ``variant``: ``plain`` (a flat Sequence), ``retry`` (RetryUntilSuccessful num_attempts=3 around each
    GRASP) or ``fallback`` (each manipulation in a Fallback whose alternative re-navigates, and for a
    placement re-grasps, then tries again). The search is the same for every variant.
    """
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; expected one of {VARIANTS}")
    if state is None:
        state = canonical_state(task)
    steps, expanded = search(task, state, profile=profile, max_depth=max_depth, max_expansions=max_expansions,
                             max_seconds=max_seconds)
    if steps is None:
        return PlanResult(None, (), expanded, False)
    named = [(p, None if s < 0 else object_name(task, s, profile)) for p, s in steps]
    return PlanResult(to_xml(named, variant), tuple(named), expanded, True, tuple(steps))
