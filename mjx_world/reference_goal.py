"""bddl's goal semantics over a reference world (``condition_evaluation`` for ``mjx_world.bddl_io`` expressions).
Internal to :mod:`mjx_world.reference`."""
from __future__ import annotations

import numpy as np

from mjx_world.bddl_io import And, Atom, Const, Imply, Not, Or, Pairs, Quant
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT


class GoalEvaluator:
    """bddl's ``condition_evaluation`` over a :class:`ReferenceWorld`, for ``mjx_world.bddl_io`` expressions."""

    def __init__(self, task):
        self.task = task
        self._domains: dict[str, np.ndarray] = {}

    def _domain(self, synset: str, w) -> list[int]:
        if synset not in self._domains:   # the task's slots, padded to the world's capacity
            d = np.asarray(self.task.domain(synset), bool)
            self._domains[synset] = np.pad(d, (0, max(0, w.capacity - d.shape[0])))[: w.capacity]
        return [int(i) for i in np.flatnonzero(self._domains[synset] & w.present)]

    def holds(self, expr, w, env: dict | None = None) -> bool:
        env = {} if env is None else env
        if isinstance(expr, Atom):
            slots = [a.slot if isinstance(a, Const) else env[a.name] for a in expr.args]
            if len(slots) == 2:
                return bool(w.binary[BINARY_SLOT[expr.pred], slots[0], slots[1]])
            return bool(w.unary[UNARY_SLOT[expr.pred], slots[0]])
        if isinstance(expr, Not):
            return not self.holds(expr.child, w, env)
        if isinstance(expr, And):
            return all(self.holds(c, w, env) for c in expr.children)
        if isinstance(expr, Or):
            return any(self.holds(c, w, env) for c in expr.children)
        if isinstance(expr, Imply):
            return (not self.holds(expr.antecedent, w, env)) or self.holds(expr.consequent, w, env)
        if isinstance(expr, Quant):
            dom = self._domain(expr.type, w)
            vals = (self.holds(expr.body, w, {**env, expr.var: i}) for i in dom)
            if expr.kind == "forall":
                return all(vals)
            if expr.kind == "exists":
                return any(vals)
            return sum(vals) == expr.n                      # forn: exactly n
        if isinstance(expr, Pairs):
            return self._pairs(expr, w, env)
        raise TypeError(f"not an expression: {expr!r}")

    def _pairs(self, expr: Pairs, w, env: dict) -> bool:
        """forpairs / fornpairs: enough rows and enough columns with a satisfied pair (no object with itself)."""
        d1, d2 = self._domain(expr.type1, w), self._domain(expr.type2, w)
        rows, cols = set(), set()
        for i in d1:
            for j in d2:
                if i != j and self.holds(expr.body, w, {**env, expr.var1: i, expr.var2: j}):
                    rows.add(i)
                    cols.add(j)
        if expr.kind == "forpairs":
            need = min(len(d1), len([j for j in d2 if not d1 or j != d1[0]]))
        else:
            need = expr.n
        return len(rows) >= need and len(cols) >= need
