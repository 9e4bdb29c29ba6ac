"""POUR takes what it pours out of its source where the sizes decide it (mjx_world.quantity.poured_out), in
the JAX world and, independently, in the reference world: a bucket of wine (bddl: bigger than a bottle) fills
four bottles and stays filled; a bottle poured into the bigger bucket is empty afterwards."""
from __future__ import annotations

import numpy as np

from mjx_world.predicates import BINARY_SLOT
from mjx_world.primitives import statics_from_task
from mjx_world.task import load_task

_FILLED, _CONTAINS = BINARY_SLOT["filled"], BINARY_SLOT["contains"]


def test_a_bucket_of_wine_fills_four_bottles_and_a_bottle_empties_into_the_bucket(both_worlds):
    task = load_task("bottling_wine")
    i = {n: k for k, n in enumerate(task.object_names)}
    bucket, wine = i["bucket.n.01_1"], i["red_wine.n.01_1"]
    bottles = [i[f"wine_bottle.n.01_{k}"] for k in range(1, 5)]
    plan = [("NAVIGATE_TO", bucket), ("GRASP", bucket)] + [p for b in bottles for p in (("NAVIGATE_TO", b),
                                                                                        ("POUR", b))]
    task, states, _ = both_worlds("bottling_wine", plan)
    b = np.asarray(states[-1].binary)
    q = statics_from_task(task).quantity
    assert all(q.bigger[bucket, x] for x in bottles)           # bddl's bounding boxes
    assert all(b[_FILLED, x, wine] for x in bottles) and b[_FILLED, bucket, wine]
    back = plan + [("NAVIGATE_TO", bucket), ("RELEASE", -1), ("GRASP", bottles[0]), ("NAVIGATE_TO", bucket),
                   ("POUR", bucket)]
    task, states, _ = both_worlds("bottling_wine", back)
    b = np.asarray(states[-1].binary)
    assert not b[_FILLED, bottles[0], wine] and not b[_CONTAINS, bottles[0], wine]
    assert b[_FILLED, bucket, wine] and all(b[_FILLED, x, wine] for x in bottles[1:])
