"""Interchangeable objects: candidate steps that only differ by which of two interchangeable objects they act on.

Two slots ``a`` and ``b`` are *interchangeable in a state* when swapping them is a symmetry of everything a step
and the goal read: the task's statics (every object axis of :class:`mjx_world.statics.WorldStatics`, recipes
included), the goal (neither is named by a constant, and both have the same synset, so every quantifier
domain holds both or neither), and the state's symbolic facts (relations, unary states, presence, room, the
ambient clock; neither is held or the navigation target; poses are ignored, as the search's deduplication
ignores them: :func:`bench.planner.view.state_key`). Then the world's step maps ``(p, a)``'s successor to
``(p, b)``'s by the swap, and the goal holds in one exactly when it holds in the other, so only one of them
is worth evaluating: the search keeps the step on the class's first slot (its representative) and drops the
others (six prawns to grasp are one step, not six). Every step still comes from the world, so plans stay
valid by construction; what is pruned is only a mirror image of what is kept.

:func:`static_classes` groups the slots once per task (statics and goal); :func:`state_classes` splits those
groups per state.
"""
from __future__ import annotations

import jax
import numpy as np

from mjx_world.bddl_io import Const, atoms_with_polarity


def _swap_invariant(leaves: list[np.ndarray], capacity: int, a: int, b: int) -> bool:
    """Every array of ``leaves`` is unchanged when slots ``a`` and ``b`` are swapped along each of its axes of
    length ``capacity`` (an axis of that length that is no object axis only makes the test stricter)."""
    perm = np.arange(capacity)
    perm[[a, b]] = [b, a]
    for x in leaves:
        y = x
        for ax, n in enumerate(x.shape):
            if n == capacity:
                y = np.take(y, perm, axis=ax)
        if not np.array_equal(x, y):
            return False
    return True


def static_classes(task, statics) -> list[list[int]]:
    """Groups (two or more slots each, ascending) of slots whose swap is a symmetry of the task: same synset
    and category (and the same roles: fixed, substance, task object or distractor, hidden intermediate, so
    every quantifier domain, :meth:`TaskSpec.domain`, holds both or neither), neither a goal constant, and ``statics`` (the world's per-task tables)
    invariant under the swap. Each group is checked against its first slot (swaps with one slot compose)."""
    named = {a.slot for atom, _pol in atoms_with_polarity(task.goal) for a in atom.args if isinstance(a, Const)}
    leaves = [np.asarray(x) for x in jax.tree_util.tree_leaves(statics)]
    cap = int(task.capacity)
    keys: dict[tuple, list[int]] = {}
    for o in range(task.n_objects):
        if o in named or task.is_agent[o] or not task.synsets[o]:
            continue
        keys.setdefault((task.synsets[o], task.categories[o], bool(task.is_fixed[o]), bool(task.is_substance[o]),
                         bool(task.task_mask[o]), bool(task.is_distractor[o]), bool(task.is_hidden[o])),
                        []).append(o)
    out = []
    for slots in keys.values():
        if len(slots) < 2:
            continue
        group = [slots[0]] + [o for o in slots[1:] if _swap_invariant(leaves, cap, slots[0], o)]
        if len(group) > 1:
            out.append(group)
    return out


def _state_swap_invariant(view, a: int, b: int) -> bool:
    """The symbolic facts of a state (:class:`SymView`) are unchanged by swapping ``a`` and ``b``."""
    if a in (view.held, view.near) or b in (view.held, view.near):
        return False
    for x in view.rows:                                   # bool[..., O] per-object facts
        if not np.array_equal(x[..., a], x[..., b]):
            return False
    perm = np.arange(view.binary.shape[-1])
    perm[[a, b]] = [b, a]
    B = view.binary                                       # bool[NB, O, O]
    return bool(np.array_equal(B[:, a, perm], B[:, b, :]) and np.array_equal(B[:, perm, a], B[:, :, b]))


class SymView:
    """The facts :func:`state_classes` compares (numpy, from a ``WorldState``)."""

    def __init__(self, state):
        self.binary = np.asarray(state.binary, bool)
        self.rows = [np.asarray(state.unary, bool), np.asarray(state.present, bool),
                     np.asarray(state.room), np.asarray(state.clock)]
        self.held, self.near = int(state.held), int(state.agent_near)


def representatives(classes: list[list[int]], state, capacity: int) -> np.ndarray:
    """int32[capacity]: each slot's representative in ``state`` (itself unless a lower slot of its static class
    is interchangeable with it there)."""
    rep = np.arange(capacity, dtype=np.int32)
    if not classes:
        return rep
    view = SymView(state)
    for group in classes:
        reps: list[int] = []
        for o in group:
            r = next((r for r in reps if _state_swap_invariant(view, r, o)), None)
            if r is None:
                reps.append(o)
            else:
                rep[o] = r
    return rep
