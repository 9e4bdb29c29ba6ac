"""POUR takes what it pours out of its source where the sizes decide it (mjx_world.quantity.poured_out), in
the JAX world and, independently, in the reference world: a bucket of wine (bddl: bigger than a bottle) fills
four bottles and stays filled; a bottle poured into the bigger bucket is empty afterwards."""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile import status as S
from mjx_world.generator import canonical_state
from mjx_world.predicates import BINARY_SLOT
from mjx_world.primitives import PRIMITIVES, compile_tables, statics_from_task, step_with
from mjx_world.reference import ReferenceWorld
from mjx_world.task import load_task

_FILLED, _CONTAINS = BINARY_SLOT["filled"], BINARY_SLOT["contains"]


def _run(activity, plan, profile="strict"):
    task = load_task(activity)
    st, s = statics_from_task(task), canonical_state(task)
    tb = compile_tables(profile)
    step = jax.jit(lambda s, p, a: step_with(s, p, a, jax.random.PRNGKey(0), st, tb, jnp.zeros(len(PRIMITIVES))))
    w = ReferenceWorld(task, profile, s)
    for name, obj in plan:
        s, status, code = step(s, jnp.int32(PRIMITIVES.index(name)), jnp.array([obj, -1], jnp.int32))
        assert (int(status), int(code)) == w.step(name, (obj, -1)), (name, obj)
        assert int(status) == S.SUCCESS, (name, obj, int(code))
        assert np.array_equal(np.asarray(s.binary), w.binary), (name, obj)
    return task, np.asarray(s.binary), st


def test_a_bucket_of_wine_fills_four_bottles_and_a_bottle_empties_into_the_bucket():
    task = load_task("bottling_wine")
    i = {n: k for k, n in enumerate(task.object_names)}
    bucket, wine = i["bucket.n.01_1"], i["red_wine.n.01_1"]
    bottles = [i[f"wine_bottle.n.01_{k}"] for k in range(1, 5)]
    plan = [("NAVIGATE_TO", bucket), ("GRASP", bucket)] + [p for b in bottles for p in (("NAVIGATE_TO", b),
                                                                                        ("POUR", b))]
    task, b, st = _run("bottling_wine", plan)
    q = st.quantity
    assert all(q.bigger[bucket, x] for x in bottles)           # bddl's bounding boxes
    assert all(b[_FILLED, x, wine] for x in bottles) and b[_FILLED, bucket, wine]
    back = plan + [("NAVIGATE_TO", bucket), ("RELEASE", -1), ("GRASP", bottles[0]), ("NAVIGATE_TO", bucket),
                   ("POUR", bucket)]
    task, b, _ = _run("bottling_wine", back)
    assert not b[_FILLED, bottles[0], wine] and not b[_CONTAINS, bottles[0], wine]
    assert b[_FILLED, bucket, wine] and all(b[_FILLED, x, wine] for x in bottles[1:])
