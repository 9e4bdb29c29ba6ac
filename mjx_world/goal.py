"""Compile a BDDL goal (or any BDDL condition) into a pure JAX predicate over ``WorldState``.

``compile_goal(task)(state) -> (satisfied: bool[], terms: bool[T])`` with T = ``len(task.goal_terms)``. The
expression tree (``mjx_world.bddl_io``) is walked once at compile time in Python; the returned function only
does array reads, reductions and ``vmap`` over object slots, so it is jit- and vmap-safe and its shape depends
only on the task's capacity.

Semantics follow bddl's ``condition_evaluation`` exactly: quantifiers range over the task slots declared with
the variable's type (``TaskSpec.domain``) that are ``present``; ``forn`` means *exactly* n; ``forpairs`` /
``fornpairs`` count the rows and the columns that have some satisfied pair (``>= min(|S1|, |S2 \\ {s1_0}|)``
resp. ``>= n``), pairs of an object with itself excluded.
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Mapping

import jax
import jax.numpy as jnp
import numpy as np
from bddl.parsing import scan_tokens

from mjx_world import bddl_io, predicates
from mjx_world.bddl_io import And, Atom, Const, Expr, Imply, Not, Or, Pairs, Quant
from mjx_world.state import WorldState, flag, test
from mjx_world.task import thaw

Env = Mapping[str, jax.Array]          # variable name -> int32[] slot
CondFn = Callable[[WorldState], jax.Array]


class UnsupportedPredicate(ValueError):
    """The expression uses a predicate ``WorldState`` does not store (the task is unsupported)."""


@dataclasses.dataclass(frozen=True)
class GoalFn:
    """A compiled goal: call it on a state; ``terms`` names the entries of the per-term vector."""
    fn: Callable[[WorldState], tuple[jax.Array, jax.Array]]
    terms: tuple[str, ...]

    def __call__(self, state: WorldState) -> tuple[jax.Array, jax.Array]:
        return self.fn(state)


def _atom(expr: Atom) -> Callable[[WorldState, Env], jax.Array]:
    pred = expr.pred
    if pred in predicates.BINARY_SLOT and len(expr.args) == 2:
        slot = predicates.BINARY_SLOT[pred]
    elif pred in predicates.UNARY_SLOT and len(expr.args) == 1:
        slot = predicates.UNARY_SLOT[pred]
    else:
        raise UnsupportedPredicate(f"predicate not stored: {pred}/{len(expr.args)}")
    getters = []
    for a in expr.args:
        if isinstance(a, Const):
            getters.append(lambda env, s=a.slot: jnp.asarray(s, jnp.int32))
        else:
            getters.append(lambda env, n=a.name: env[n])
    if len(getters) == 2:
        g0, g1 = getters
        return lambda st, env: test(st, slot, g0(env), g1(env))
    (g0,) = getters
    return lambda st, env: flag(st, slot, g0(env))


def _compile(expr: Expr, task) -> Callable[[WorldState, Env], jax.Array]:
    """Expression -> ``f(state, env) -> bool[]``."""
    if isinstance(expr, Atom):
        return _atom(expr)
    if isinstance(expr, Not):
        f = _compile(expr.child, task)
        return lambda st, env: ~f(st, env)
    if isinstance(expr, (And, Or)):
        fs = [_compile(c, task) for c in expr.children]
        empty = isinstance(expr, And)  # and() is true, or() is false
        red = jnp.all if isinstance(expr, And) else jnp.any
        if not fs:
            return lambda st, env: jnp.asarray(empty)
        return lambda st, env: red(jnp.stack([f(st, env) for f in fs]))
    if isinstance(expr, Imply):
        fa, fc = _compile(expr.antecedent, task), _compile(expr.consequent, task)
        return lambda st, env: ~fa(st, env) | fc(st, env)
    if isinstance(expr, Quant):
        return _quant(expr, task)
    if isinstance(expr, Pairs):
        return _pairs(expr, task)
    raise TypeError(f"not an expression: {expr!r}")


def _over_slots(body, var: str, capacity: int):
    """``vals[i] = body(state, env + {var: i})`` for every slot i (bool[O])."""
    slots = jnp.arange(capacity, dtype=jnp.int32)

    def run(st, env):
        return jax.vmap(lambda i: body(st, {**env, var: i}))(slots)

    return run


def _quant(expr: Quant, task):
    body = _compile(expr.body, task)
    domain = jnp.asarray(task.domain(expr.type))          # bool[O]
    values = _over_slots(body, expr.var, task.capacity)
    n = expr.n

    def run(st, env):
        mask = domain & st.present                          # bool[O]
        vals = values(st, env)                              # bool[O]
        if expr.kind == "forall":
            return jnp.all(vals | ~mask)
        if expr.kind == "exists":
            return jnp.any(vals & mask)
        return jnp.sum(vals & mask) == n                    # forn: exactly n

    return run


def _pairs(expr: Pairs, task):
    body = _compile(expr.body, task)
    o = task.capacity
    d1 = jnp.asarray(task.domain(expr.type1))              # bool[O]
    d2 = jnp.asarray(task.domain(expr.type2))
    slots = jnp.arange(o, dtype=jnp.int32)
    eye = jnp.eye(o, dtype=bool)

    def run(st, env):
        m1, m2 = d1 & st.present, d2 & st.present
        vals = jax.vmap(lambda i: jax.vmap(
            lambda j: body(st, {**env, expr.var1: i, expr.var2: j}))(slots))(slots)   # bool[O, O]
        valid = m1[:, None] & m2[None, :] & ~eye                                      # bool[O, O]
        hit = vals & valid
        rows = jnp.sum(jnp.any(hit, axis=1) & m1)
        cols = jnp.sum(jnp.any(hit, axis=0) & m2)
        if expr.kind == "forpairs":
            first = jnp.argmax(m1)                       # bddl: L = min(|S1|, len(children[0]))
            n_first_row = jnp.sum(m2 & (slots != first))
            need = jnp.minimum(jnp.sum(m1), n_first_row)
        else:
            need = expr.n
        return (rows >= need) & (cols >= need)

    return run


def as_expr(expr, task) -> Expr:
    """A BDDL condition as an ``Expr``: already one, bddl's nested lists, or BDDL text like
    ``"(not (open car.n.01_1))"``; object constants are resolved to ``task``'s slots."""
    if isinstance(expr, str):
        expr = scan_tokens(string=expr)
    if isinstance(expr, (list, tuple)):
        def resolve(name: str) -> int:
            try:
                return task.slot(name)
            except ValueError:
                raise bddl_io.ParseError(f"unknown object: {name}") from None

        expr = bddl_io.to_expr(thaw(tuple(expr)) if isinstance(expr, tuple) else expr, resolve)
    return expr


def compile_condition(expr, task) -> CondFn:
    """Any BDDL expression over ``task``'s slots -> ``fn(state) -> bool[]`` (raises UnsupportedPredicate).

    ``expr``: an ``Expr``, bddl's nested lists or BDDL text (see :func:`as_expr`).
    """
    f = _compile(as_expr(expr, task), task)
    return lambda st: f(st, {})


def compile_goal(task) -> GoalFn:
    """The task's goal as ``GoalFn``: ``(state) -> (satisfied bool[], terms bool[T])``, T = top-level conjuncts.

    Raises ``UnsupportedPredicate`` when a goal predicate is not stored in ``WorldState``, and ``ValueError``
    when the goal itself could not be parsed (see ``task.unsupported_reasons``).
    """
    goal_reasons = [r for r in task.unsupported_reasons if r.startswith("goal")]
    if goal_reasons or len(task.goal_conjuncts) != len(task.goal_terms):
        raise UnsupportedPredicate("; ".join(goal_reasons) or "goal could not be parsed")
    fs = [_compile(c, task) for c in task.goal_conjuncts]

    def goal_fn(st: WorldState):
        if not fs:
            terms = jnp.zeros((0,), bool)
        else:
            terms = jnp.stack([f(st, {}) for f in fs])      # bool[T]
        return jnp.all(terms), terms

    return GoalFn(goal_fn, tuple(task.goal_terms))


# ------------------------------------------------------------------------------------- host (NumPy) goal
HostFn = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def _host(expr: Expr, task) -> Callable[[np.ndarray, np.ndarray, np.ndarray, dict], np.ndarray]:
    """Expression -> ``f(present, unary, binary, env) -> bool[...]`` over NumPy arrays with any leading batch
    shape; ``env`` binds variables to Python ints (quantifiers are unrolled over the static domain slots)."""
    if isinstance(expr, Atom):
        if expr.pred in predicates.BINARY_SLOT and len(expr.args) == 2:
            slot, binary = predicates.BINARY_SLOT[expr.pred], True
        elif expr.pred in predicates.UNARY_SLOT and len(expr.args) == 1:
            slot, binary = predicates.UNARY_SLOT[expr.pred], False
        else:
            raise UnsupportedPredicate(f"predicate not stored: {expr.pred}/{len(expr.args)}")
        get = [(lambda env, s=a.slot: s) if isinstance(a, Const) else (lambda env, n=a.name: env[n])
               for a in expr.args]
        if binary:
            return lambda pr, un, bi, env: bi[..., slot, get[0](env), get[1](env)]
        return lambda pr, un, bi, env: un[..., slot, get[0](env)]
    if isinstance(expr, Not):
        f = _host(expr.child, task)
        return lambda pr, un, bi, env: ~f(pr, un, bi, env)
    if isinstance(expr, (And, Or)):
        fs = [_host(c, task) for c in expr.children]
        is_and = isinstance(expr, And)
        red = np.logical_and.reduce if is_and else np.logical_or.reduce

        def andor(pr, un, bi, env):
            if not fs:
                return np.full(pr.shape[:-1], is_and)
            return red([f(pr, un, bi, env) for f in fs])
        return andor
    if isinstance(expr, Imply):
        fa, fc = _host(expr.antecedent, task), _host(expr.consequent, task)
        return lambda pr, un, bi, env: ~fa(pr, un, bi, env) | fc(pr, un, bi, env)
    if isinstance(expr, Quant):
        body = _host(expr.body, task)
        dom = [int(i) for i in np.flatnonzero(np.asarray(task.domain(expr.type)))]

        def quant(pr, un, bi, env):
            vals = [body(pr, un, bi, {**env, expr.var: i}) & pr[..., i] for i in dom]    # present & body
            if expr.kind == "forall":
                return np.logical_and.reduce([v | ~pr[..., i] for v, i in zip(vals, dom)] or [np.full(pr.shape[:-1], True)])
            count = np.sum(vals, axis=0) if vals else np.zeros(pr.shape[:-1], int)
            return count > 0 if expr.kind == "exists" else count == expr.n             # forn: exactly n
        return quant
    if isinstance(expr, Pairs):
        body = _host(expr.body, task)
        d1 = np.flatnonzero(np.asarray(task.domain(expr.type1)))
        d2 = np.flatnonzero(np.asarray(task.domain(expr.type2)))

        def pairs(pr, un, bi, env):
            batch = pr.shape[:-1]
            m1, m2 = pr[..., d1], pr[..., d2]                                            # bool[..., n1], [..., n2]
            hit = np.zeros(batch + (len(d1), len(d2)), bool)
            for a, i in enumerate(d1):
                for b, j in enumerate(d2):
                    if i != j:
                        hit[..., a, b] = body(pr, un, bi, {**env, expr.var1: int(i), expr.var2: int(j)})
            hit &= m1[..., :, None] & m2[..., None, :]
            rows = np.sum(hit.any(axis=-1), axis=-1)
            cols = np.sum(hit.any(axis=-2), axis=-1)
            if expr.kind == "forpairs":
                # bddl: L = min(|S1|, |S2 minus the first object of S1|); the first is the lowest present slot
                first = d1[np.argmax(m1, axis=-1)] if len(d1) else np.zeros(batch, int)
                n_first_row = np.sum(m2 & (d2 != first[..., None]), axis=-1)
                need = np.minimum(np.sum(m1, axis=-1), n_first_row)
            else:
                need = expr.n
            return (rows >= need) & (cols >= need)
        return pairs
    raise TypeError(f"not an expression: {expr!r}")


def compile_goal_host(task) -> Callable[[WorldState], tuple[np.ndarray, np.ndarray]]:
    """The task's goal evaluated on the host with NumPy: ``fn(states) -> (satisfied bool[...], terms
    bool[..., T])`` for states with any leading batch shape (arrays converted with ``np.asarray``).

    Why: the same semantics as :func:`compile_goal` without an XLA compile per task. A sweep evaluates the
    goal once per episode on the final states, outside the tick loop, so one compiled episode runner serves
    every task and the per-task cost is a few NumPy reads per ground atom.
    """
    goal_reasons = [r for r in task.unsupported_reasons if r.startswith("goal")]
    if goal_reasons or len(task.goal_conjuncts) != len(task.goal_terms):
        raise UnsupportedPredicate("; ".join(goal_reasons) or "goal could not be parsed")
    fs = [_host(c, task) for c in task.goal_conjuncts]

    def fn(states: WorldState):
        pr, un, bi = (np.asarray(x) for x in (states.present, states.unary, states.binary))
        pr = pr.astype(bool)
        if fs:
            terms = np.stack([np.broadcast_to(f(pr, un, bi, {}), pr.shape[:-1]) for f in fs], axis=-1)
        else:
            terms = np.zeros(pr.shape[:-1] + (0,), bool)
        return terms.all(axis=-1), terms

    return fn


def init_literal_fn(task, literals=None) -> CondFn:
    """``fn(state) -> bool[L]``: which init literals hold (``inroom`` via ``state.room``).

    A literal naming a slot that is not ``present`` in the state counts as holding (an optional wildcard slot
    or distractor switched off), so the check is about the objects an instance actually has.
    """
    lits = task.init if literals is None else literals
    if not lits:
        return lambda st: jnp.zeros((0,), bool)
    kind, p, a0, a1, pos = [], [], [], [], []
    for lit in lits:
        if lit.pred == "inroom":
            k, s = 2, 0
        elif lit.pred in predicates.BINARY_SLOT and len(lit.args) == 2:
            k, s = 1, predicates.BINARY_SLOT[lit.pred]
        elif lit.pred in predicates.UNARY_SLOT and len(lit.args) == 1:
            k, s = 0, predicates.UNARY_SLOT[lit.pred]
        else:
            raise UnsupportedPredicate(f"predicate not stored: {lit.pred}/{len(lit.args)}")
        kind.append(k)
        p.append(s)
        a0.append(lit.args[0])
        a1.append(lit.args[1] if len(lit.args) > 1 else lit.args[0])
        pos.append(lit.positive)
    kind, p = jnp.asarray(kind), jnp.asarray(p)                      # int32[L]
    a0, a1 = jnp.asarray(a0), jnp.asarray(a1)                        # int32[L]
    pos = jnp.asarray(pos)                                           # bool[L]
    rooms_arg = a1                                                   # inroom: second arg is a room index

    def fn(st: WorldState) -> jax.Array:
        n_b, n_u = st.rel.shape[0], st.flags.shape[0]
        unary = flag(st, jnp.clip(p, 0, n_u - 1), a0)
        binary = test(st, jnp.clip(p, 0, n_b - 1), a0, jnp.clip(a1, 0, st.capacity - 1))
        inroom = st.room[a0] == rooms_arg
        val = jnp.where(kind == 0, unary, jnp.where(kind == 1, binary, inroom))
        present = st.present[a0] & jnp.where(kind == 1, st.present[jnp.clip(a1, 0, st.capacity - 1)], True)
        return jnp.where(present, val == pos, True)

    return fn


def used_predicates(task) -> set[str]:
    """Every predicate in the task's goal."""
    return bddl_io.predicates_of(task.goal)


__all__ = ["GoalFn", "UnsupportedPredicate", "as_expr", "compile_goal", "compile_goal_host", "compile_condition", "init_literal_fn",
           "used_predicates"]
