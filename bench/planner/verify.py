"""A solved plan checked where it has to hold, apart from the search that found it: its XML executed through
the episode pipeline (``mjx_world.episodes.compile_sample`` -> ``mjx_world.evaluate``) on the canonical
instance, and its primitives stepped one by one in the reference world (``mjx_world.reference``: NumPy, its own
code)."""
from __future__ import annotations

import jax
import numpy as np

#: the smallest program bucket of a check: plans up to 64 nodes share one compiled runner
PROGRAM_SIZE = 64


def pipeline(task, xmls, profile: str = "omnigibson") -> tuple[np.ndarray, np.ndarray]:
    """XML plans [S] through the real pipeline on the canonical instance: (goal bool[S], root status int[S])."""
    from bt_compile.program import pad, stack
    from mjx_world.episodes import canonical_instances, compile_sample
    from mjx_world.evaluate import evaluate
    compiled = [compile_sample(x, task, profile=profile, is_xml=True).compiled for x in xmls]
    if any(c.program is None for c in compiled):
        raise ValueError(f"a plan does not compile: {[c.failure_class for c in compiled]}")
    size = max([c.program.size for c in compiled] + [PROGRAM_SIZE])
    res = evaluate(stack([pad(c.program, size) for c in compiled]), task, canonical_instances(task, 1),
                   jax.random.PRNGKey(0), profile=profile)
    return np.asarray(res.goal_satisfied)[:, 0], np.asarray(res.status)[:, 0]


def reference(task, res, profile: str = "omnigibson") -> tuple[bool, bool]:
    """The plan's primitives (``res.slots``) stepped in the reference world from the canonical instance:
    (every step succeeded, the goal holds at the end)."""
    from bt_compile import status as S
    from mjx_world.generator import canonical_state
    from mjx_world.reference import ReferenceWorld
    world = ReferenceWorld(task, profile, canonical_state(task))
    ok = all(world.step(prim, [slot] if slot >= 0 else [])[0] == S.SUCCESS for prim, slot in res.slots)
    return ok, bool(world.goal_satisfied())


def check(task, res, profile: str = "omnigibson") -> dict:
    """Both checks of a solved plan: ``pipeline`` (goal and SUCCESS through the evaluator; for an empty plan the
    goal of the untouched canonical instance), ``reference`` (every step succeeded and the goal holds in the
    reference world), ``error`` where a check raised."""
    from bt_compile import status as S
    out = {"pipeline": False, "reference": False}
    try:
        if res.slots:
            goal, status = pipeline(task, [res.xml], profile)
            out["pipeline"] = bool(goal[0]) and int(status[0]) == S.SUCCESS
        else:   # the goal holds at the start: an empty Sequence is no BT.CPP tree, the evaluator's start goal decides
            from mjx_world.episodes import canonical_instances
            from mjx_world.evaluate import initial_goal
            out["pipeline"] = bool(initial_goal(task, canonical_instances(task, 1))[0][0])
        steps, goal_ref = reference(task, res, profile)
        out["reference"] = steps and goal_ref
    except Exception as e:  # noqa: BLE001 - a check that crashes is that plan's verdict, not a stop
        out["error"] = f"{type(e).__name__}: {e}"[:200]
    return out
