"""Where an evaluator call's host time goes: ``python bench/gpu/evaluate_profile.py [INSTANCES] [SAMPLES]``.

Runs :func:`mjx_world.evaluate.evaluate` on the planner trees of the default throughput task (``SAMPLES`` of
them on ``INSTANCES`` instances), once to compile, then profiles five more calls with cProfile and prints the
40 functions of largest cumulative time (the runner's wait shows in ``_value`` / ``device_get``). Used by
``bench/gpu/figures.sh whole``; on a GPU the host's share is what separates the evaluator from its runner.
"""
import cProfile
import pstats
import sys
import time

import jax

from bench.throughput import compile_trees, planner_trees
from bt_compile.program import stack
from mjx_world.evaluate import evaluate
from mjx_world.generator import sample_instances
from mjx_world.task import load_task


def main(argv) -> None:
    m = int(argv[0]) if argv else 65536
    s = int(argv[1]) if len(argv) > 1 else 8
    task = load_task("putting_away_Halloween_decorations")
    programs, _ = compile_trees(planner_trees(task, s, "omnigibson"), task, "omnigibson")
    batch = stack(programs)
    inst = sample_instances(task, jax.random.PRNGKey(0), m)
    key = jax.random.PRNGKey(1)
    call = lambda: evaluate(batch, task, inst, key, profile="omnigibson")
    call()
    t0 = time.perf_counter()
    call()
    print(f"one call: {time.perf_counter() - t0:.4f} s ({s} x {m} rows)")
    pr = cProfile.Profile()
    pr.enable()
    for _ in range(5):
        call()
    pr.disable()
    pstats.Stats(pr, stream=sys.stdout).sort_stats("cumulative").print_stats(40)


if __name__ == "__main__":
    main(sys.argv[1:])
