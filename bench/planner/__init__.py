"""A classical symbolic planner over the btbatch world: the "full state knowledge" ceiling row.

``plan(task, state=None, *, profile, variant, max_depth, max_expansions, max_seconds)`` runs greedy best-first
search on the symbolic world state. Successors apply primitives with the world's own step
(:func:`mjx_world.primitives.step_with`, the function the episode runner ticks, under the same profile and no
noise), so a plan found is valid in the simulator by construction; the goal test is the compiled BDDL goal
(:func:`mjx_world.goal.compile_goal`). The plan is emitted as BehaviorTree.CPP v4 XML.

Modules, one concern each:

* :mod:`~bench.planner.view` - the symbolic facts of a state the planner reads, and its identity;
* :mod:`~bench.planner.tables` - per-task tables, computed once per task (thermal, transitions, particles,
  what the goal asks of single objects, the jitted goal test);
* :mod:`~bench.planner.candidates` - which (primitive, object) steps are tried (relevance pruning);
* :mod:`~bench.planner.expand` - successors through the world's batched step (hand pruning, one navigation
  per target, fixed chunks);
* :mod:`~bench.planner.heuristic` - the relaxed action count that orders the search;
* :mod:`~bench.planner.search` - the search and :func:`plan`;
* :mod:`~bench.planner.emit` - BT.CPP XML and the object names it uses;
* :mod:`~bench.planner.cli` - ``python -m bench.planner``: one plan, or the solve report per goal category.
"""
from .cli import GOAL_CATEGORIES, goal_category, main, runnable_activities, solve
from .emit import VARIANTS, object_name, to_xml
from .heuristic import cost, goal_distance
from .search import PlanResult, plan

__all__ = ["GOAL_CATEGORIES", "PlanResult", "VARIANTS", "cost", "goal_category", "goal_distance", "main",
           "object_name", "plan", "runnable_activities", "solve", "to_xml"]
