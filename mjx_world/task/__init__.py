"""A BEHAVIOR-1K activity (bddl problem file) as static, typed task data: ``load_task(...) -> TaskSpec``.

Parsing happens here, at the edge: bddl's own parser (``bddl.activity.Conditions``) reads the problem, and its
objects, init literals and goal become frozen dataclasses and numpy arrays indexed by object slot. The goal
compiler (``mjx_world.goal``) and the instance generator build JAX arrays from this, never from strings.

Slot layout (``object_names``): the BDDL instances in ``:objects`` order (the agent where BDDL lists it);
a wildcard instance ``X_*`` expands in place to ``n_wildcard`` slots named with the next free instance numbers
of its synset (the first one on by default, the others ``optional`` for the generator to switch on); then
``n_distractors`` distractor slots; then padding up to ``capacity`` (a multiple of 8).

Modules: :mod:`~mjx_world.task.spec` (``TaskSpec``, ``Literal``, ``InitChoice``), :mod:`~mjx_world.task.load`
(``load_task``: the slots, per-slot knowledge and init choices), :mod:`~mjx_world.task.objects` (instances,
wildcards, distractors, scene structure, categories, abilities, aliases), :mod:`~mjx_world.task.literals`
(rooms, init literals, the goal).
"""
from __future__ import annotations

from .literals import thaw
from .load import _load, load_task
from .spec import (AGENT_SYNSET, DEFAULT_DISTRACTORS, DEFAULT_WILDCARD, FREE_UNARY_ABILITY, STORED, InitChoice,
                   Literal, TaskSpec)

__all__ = ["AGENT_SYNSET", "DEFAULT_DISTRACTORS", "DEFAULT_WILDCARD", "FREE_UNARY_ABILITY", "InitChoice",
           "Literal", "STORED", "TaskSpec", "load_task", "thaw"]
