"""Parse bddl's nested-list expressions into typed frozen dataclasses, and render them like the thesis records.

bddl's parser (``bddl.parsing.parse_problem``) yields lists such as
``['exists', ['?fridge.n.01', '-', 'fridge.n.01'], ['inside', '?milk.n.01_1', '?fridge.n.01']]``. Here they
become ``Exists(var, type, body)`` etc., with object constants resolved to slot indices, so the goal compiler
never sees a list or an unresolved string.
"""
from __future__ import annotations

import dataclasses
from typing import Callable, Union

CONNECTIVES = ("and", "or", "not", "imply")
QUANTIFIERS = ("forall", "exists", "forn", "forpairs", "fornpairs")


@dataclasses.dataclass(frozen=True)
class Const:
    """An object constant: a BDDL instance bound to a slot."""
    slot: int
    name: str


@dataclasses.dataclass(frozen=True)
class Var:
    """A quantified variable (name without the leading ``?``)."""
    name: str


Term = Union[Const, Var]


@dataclasses.dataclass(frozen=True)
class Atom:
    pred: str
    args: tuple  # tuple[Term, ...]


@dataclasses.dataclass(frozen=True)
class Not:
    child: "Expr"


@dataclasses.dataclass(frozen=True)
class And:
    children: tuple


@dataclasses.dataclass(frozen=True)
class Or:
    children: tuple


@dataclasses.dataclass(frozen=True)
class Imply:
    antecedent: "Expr"
    consequent: "Expr"


@dataclasses.dataclass(frozen=True)
class Quant:
    """``forall`` / ``exists`` / ``forn`` (``n`` = the required exact count) over objects of ``type``."""
    kind: str
    var: str
    type: str
    body: "Expr"
    n: int = 0


@dataclasses.dataclass(frozen=True)
class Pairs:
    """``forpairs`` / ``fornpairs`` (``n`` pairs) over two object types."""
    kind: str
    var1: str
    type1: str
    var2: str
    type2: str
    body: "Expr"
    n: int = 0


Expr = Union[Atom, Not, And, Or, Imply, Quant, Pairs]


class ParseError(ValueError):
    """A BDDL expression this module cannot represent (malformed, or an unknown object)."""


def _param(p: list) -> tuple[str, str]:
    if not (isinstance(p, list) and len(p) == 3 and p[1] == "-"):
        raise ParseError(f"bad quantifier parameter {p!r}")
    return p[0].lstrip("?"), p[2]


def to_expr(raw: list, resolve: Callable[[str], int], bound: frozenset = frozenset()) -> Expr:
    """Convert one bddl nested-list expression; ``resolve(instance_name) -> slot`` for constants."""
    if not isinstance(raw, list) or not raw or not isinstance(raw[0], str):
        raise ParseError(f"bad expression {raw!r}")
    head, rest = raw[0], raw[1:]
    if head == "and":
        return And(tuple(to_expr(r, resolve, bound) for r in rest))
    if head == "or":
        return Or(tuple(to_expr(r, resolve, bound) for r in rest))
    if head == "not":
        if len(rest) != 1:
            raise ParseError(f"not with {len(rest)} children")
        return Not(to_expr(rest[0], resolve, bound))
    if head == "imply":
        if len(rest) != 2:
            raise ParseError("imply needs two children")
        return Imply(to_expr(rest[0], resolve, bound), to_expr(rest[1], resolve, bound))
    if head in ("forall", "exists"):
        var, typ = _param(rest[0])
        return Quant(head, var, typ, to_expr(rest[1], resolve, bound | {var}))
    if head == "forn":
        var, typ = _param(rest[1])
        return Quant(head, var, typ, to_expr(rest[2], resolve, bound | {var}), n=int(rest[0][0]))
    if head == "forpairs":
        (v1, t1), (v2, t2) = _param(rest[0]), _param(rest[1])
        return Pairs(head, v1, t1, v2, t2, to_expr(rest[2], resolve, bound | {v1, v2}))
    if head == "fornpairs":
        (v1, t1), (v2, t2) = _param(rest[1]), _param(rest[2])
        return Pairs(head, v1, t1, v2, t2, to_expr(rest[3], resolve, bound | {v1, v2}), n=int(rest[0][0]))
    args = []
    for a in rest:
        if not isinstance(a, str):
            raise ParseError(f"nested argument in atom {raw!r}")
        name = a.lstrip("?")
        args.append(Var(name) if name in bound else Const(resolve(name), name))
    return Atom(head, tuple(args))


def render_term(raw: list) -> str:
    """Render a top-level goal conjunct the way the thesis' OmniGibson records print it.

    ``['toggled_on', '?radio_receiver.n.01_1']`` -> ``toggled_on(?radio_receiver.n.01_1)``; nested children
    print as Python lists: ``not(['open', '?toolbox.n.01_1'])``.
    """
    head, rest = raw[0], raw[1:]
    return f"{head}({', '.join(str(r) for r in rest)})"


def predicates_of(expr: Expr) -> set[str]:
    """Every atom predicate that occurs in ``expr``."""
    out: set[str] = set()
    for atom, _ in atoms_with_polarity(expr):
        out.add(atom.pred)
    return out


def atoms_with_polarity(expr: Expr, positive: bool = True):
    """Yield ``(atom, polarity)`` pairs; polarity flips under ``not`` and in an ``imply`` antecedent."""
    for atom, pol, _ in atoms_in_scope(expr, positive):
        yield atom, pol


def atoms_in_scope(expr: Expr, positive: bool = True, types: dict | None = None):
    """Yield ``(atom, polarity, types)``: :func:`atoms_with_polarity`'s pairs, in the same order, with the
    synset each enclosing quantifier's variable ranges over (``types``: variable name -> synset)."""
    types = types or {}
    if isinstance(expr, Atom):
        yield expr, positive, types
    elif isinstance(expr, Not):
        yield from atoms_in_scope(expr.child, not positive, types)
    elif isinstance(expr, (And, Or)):
        for c in expr.children:
            yield from atoms_in_scope(c, positive, types)
    elif isinstance(expr, Imply):
        yield from atoms_in_scope(expr.antecedent, not positive, types)
        yield from atoms_in_scope(expr.consequent, positive, types)
    elif isinstance(expr, Quant):
        # forn counts exactly: both making and unmaking the body can matter.
        inner = {**types, expr.var: expr.type}
        yield from atoms_in_scope(expr.body, positive, inner)
        if expr.kind == "forn":
            yield from atoms_in_scope(expr.body, not positive, inner)
    elif isinstance(expr, Pairs):
        yield from atoms_in_scope(expr.body, positive, {**types, expr.var1: expr.type1, expr.var2: expr.type2})
    else:
        raise TypeError(f"not an expression: {expr!r}")


def quantified_types(expr: Expr) -> set[str]:
    """Every synset a quantifier in ``expr`` ranges over."""
    if isinstance(expr, Atom):
        return set()
    if isinstance(expr, Not):
        return quantified_types(expr.child)
    if isinstance(expr, (And, Or)):
        return set().union(*(quantified_types(c) for c in expr.children)) if expr.children else set()
    if isinstance(expr, Imply):
        return quantified_types(expr.antecedent) | quantified_types(expr.consequent)
    if isinstance(expr, Quant):
        return {expr.type} | quantified_types(expr.body)
    if isinstance(expr, Pairs):
        return {expr.type1, expr.type2} | quantified_types(expr.body)
    raise TypeError(f"not an expression: {expr!r}")
