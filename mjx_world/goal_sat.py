"""Whether a bddl goal can hold in any state at all: its connectives and quantifiers with every ground atom free.

bddl's ``condition_evaluation`` gives each quantifier a count: ``forn`` holds when *exactly* n of its children
do (``NQuantifier.evaluate``: ``sum(child_values) == self.N``), ``forpairs`` when at least
``L = min(|S1|, |S2 \\ {s1_0}|)`` rows and columns have a satisfied pair, ``fornpairs`` when n of each. Counts
can contradict each other: stacking_wood wants each of its six logs on the table or on a log, exactly two logs
on the table and exactly two on a log, and two sets of two cover at most four logs. No world, OmniGibson's or
this one, has a state where such a goal holds, whatever its predicates mean.

:func:`satisfiable` decides it exactly with a 0/1 integer program (``scipy.optimize.milp``): one binary per
distinct ground atom, one per sub-expression, linear constraints that make each sub-expression's binary equal
its value (``and`` / ``or`` / ``not``, counts through big-M rows). Quantifiers range over the task's domains
(``TaskSpec.domain``) as :mod:`mjx_world.goal` does, over the objects that are ``present``; a slot the world
can make or unmake (not present in the canonical instance, or an input of one of the task's transition rules)
gets a free presence binary, and ``forpairs`` / ``fornpairs`` over such a slot are left free (unknown). Every
relaxation only adds solutions, so an infeasible program is a proof.
"""
from __future__ import annotations

import numpy as np

from mjx_world import bddl_io, knowledge
from mjx_world import transitions as TR


class _Program:
    """Rows ``lb <= a . x <= ub`` over binaries, built one sub-expression at a time."""

    def __init__(self):
        self.n = 0
        self.rows: list[tuple[dict, float, float]] = []
        self.atoms: dict[tuple, int] = {}

    def var(self) -> int:
        self.n += 1
        return self.n - 1

    def row(self, coefs: dict, lb: float, ub: float) -> None:
        self.rows.append((coefs, lb, ub))

    def const(self, value: bool) -> int:
        y = self.var()
        self.row({y: 1}, float(value), float(value))
        return y

    def conj(self, cs: list[int]) -> int:
        """y = and(cs)"""
        y = self.var()
        for c in cs:
            self.row({y: 1, c: -1}, -np.inf, 0)
        self.row({y: 1, **_sum(cs, -1)}, -(len(cs) - 1), np.inf)
        return y

    def disj(self, cs: list[int]) -> int:
        """y = or(cs)"""
        y = self.var()
        for c in cs:
            self.row({y: 1, c: -1}, 0, np.inf)
        self.row({y: 1, **_sum(cs, -1)}, -np.inf, 0)
        return y

    def neg(self, c: int) -> int:
        y = self.var()
        self.row({y: 1, c: 1}, 1, 1)
        return y

    def count_is(self, cs: list[int], n: int) -> int:
        """y = (sum(cs) == n)"""
        k, y, z = len(cs), self.var(), self.var()
        s = _sum(cs, 1)
        self.row({**s, y: k - n}, -np.inf, k)                    # y -> s <= n
        self.row({**s, y: -n}, 0, np.inf)                        # y -> s >= n
        self.row({**s, z: -(k - n + 1), y: -(k + 1)}, -np.inf, n - 1)   # not y, not z -> s <= n - 1
        self.row({**s, z: -(n + 1), y: n + 1}, 0, np.inf)        # not y, z -> s >= n + 1
        return y

    def at_least(self, cs: list[int], need: int) -> int:
        """y = (sum(cs) >= need)"""
        k, y = len(cs), self.var()
        s = _sum(cs, 1)
        self.row({**s, y: -need}, 0, np.inf)                     # y -> s >= need
        self.row({**s, y: -(k - need + 1)}, -np.inf, need - 1)   # not y -> s <= need - 1
        return y

    def feasible(self, root: int, time_limit: float) -> bool | None:
        """Whether some 0/1 assignment has ``root`` true (None: the solver gave no answer in time)."""
        from scipy.optimize import Bounds, LinearConstraint, milp
        from scipy.sparse import coo_matrix
        self.row({root: 1}, 1, 1)
        r, c, v = [], [], []
        for i, (coefs, _lb, _ub) in enumerate(self.rows):
            for j, a in coefs.items():
                r.append(i)
                c.append(j)
                v.append(a)
        a = coo_matrix((v, (r, c)), shape=(len(self.rows), self.n)).tocsr()
        lb = np.array([x[1] for x in self.rows], float)
        ub = np.array([x[2] for x in self.rows], float)
        res = milp(np.zeros(self.n), integrality=np.ones(self.n), bounds=Bounds(0, 1),
                   constraints=LinearConstraint(a, lb, ub), options={"time_limit": time_limit})
        if res.status == 0:
            return True
        if res.status == 2:
            return False
        return None


def _sum(cs, coef) -> dict:
    out: dict = {}
    for c in cs:
        out[c] = out.get(c, 0) + coef
    return out


def changing_presence(task) -> np.ndarray:
    """bool[O]: slots whose ``present`` the world can change: not present in the canonical instance (future,
    hidden), or an input of one of the task's transition rules (cut, cooked or mixed away)."""
    out = ~np.asarray(task.default_present, bool)
    inputs = {s for r in TR.select_rules(task) for s, _ in r.inputs}
    for i, syn in enumerate(task.synsets):
        if syn and any(knowledge.is_a(syn, s) for s in inputs):
            out[i] = True
    return out


def satisfiable(task, time_limit: float = 20.0) -> bool | None:
    """Whether some state could satisfy ``task.goal`` under bddl's connectives and quantifiers, every ground
    atom taking any value: False is a proof that none can (the goal contradicts itself), None that the solver
    gave no answer within ``time_limit`` seconds."""
    if _holds_with_all(task, True) or _holds_with_all(task, False):
        return True
    prog = _Program()
    free = changing_presence(task)
    presence: dict[int, int] = {}

    def present(x):
        if x not in presence:
            presence[x] = prog.var()
        return presence[x]

    def enc(e, env) -> int:
        if isinstance(e, bddl_io.Atom):
            key = (e.pred, *(a.slot if isinstance(a, bddl_io.Const) else env[a.name] for a in e.args))
            if key not in prog.atoms:
                prog.atoms[key] = prog.var()
            return prog.atoms[key]
        if isinstance(e, bddl_io.Not):
            return prog.neg(enc(e.child, env))
        if isinstance(e, bddl_io.And):
            return prog.conj([enc(c, env) for c in e.children])
        if isinstance(e, bddl_io.Or):
            return prog.disj([enc(c, env) for c in e.children])
        if isinstance(e, bddl_io.Imply):
            return prog.disj([prog.neg(enc(e.antecedent, env)), enc(e.consequent, env)])
        if isinstance(e, bddl_io.Quant):
            kids = []
            for x in (int(i) for i in np.flatnonzero(task.domain(e.type))):
                b = enc(e.body, {**env, e.var: x})
                if free[x]:         # an object that is not there satisfies a forall, counts for nothing else
                    b = prog.disj([prog.neg(present(x)), b]) if e.kind == "forall" else prog.conj([present(x), b])
                kids.append(b)
            if e.kind == "forall":
                return prog.conj(kids)
            if e.kind == "exists":
                return prog.disj(kids)
            return prog.count_is(kids, e.n)
        if isinstance(e, bddl_io.Pairs):
            d1 = [int(i) for i in np.flatnonzero(task.domain(e.type1))]
            d2 = [int(i) for i in np.flatnonzero(task.domain(e.type2))]
            if any(free[x] for x in d1 + d2):
                return prog.var()                                 # presence-dependent counts: left free
            hit = {(i, j): enc(e.body, {**env, e.var1: i, e.var2: j}) for i in d1 for j in d2 if i != j}
            rows = [prog.disj([hit[i, j] for j in d2 if j != i]) for i in d1]
            cols = [prog.disj([hit[i, j] for i in d1 if i != j]) for j in d2]
            need = e.n if e.kind == "fornpairs" else min(len(d1), sum(j != d1[0] for j in d2) if d1 else 0)
            return prog.conj([prog.at_least(rows, need), prog.at_least(cols, need)])
        raise TypeError(f"not an expression: {e!r}")

    return prog.feasible(enc(task.goal, {}), time_limit)


class _All(dict):
    """Every ground atom has one value (for :func:`mjx_world.coverage_reasons._kleene`)."""

    def __init__(self, value: bool):
        super().__init__()
        self.value = value

    def __contains__(self, key) -> bool:
        return True

    def __getitem__(self, key) -> bool:
        return self.value


def _holds_with_all(task, value: bool) -> bool:
    """The goal holds with every ground atom ``value`` and every slot present (a quick witness)."""
    from mjx_world.coverage_reasons import _T, _kleene
    return _kleene(task.goal, task, _All(value), {}) == _T
