"""World leaves (primitives, conditions, unknown names) of an instantiated tree: canonical name (lexical
variants reported, applied with ``lexical="lenient"``), the bridge's parameter rules (``target`` for ``obj``,
ports ordered ``obj`` then ``dest``), allowed set, values and scene objects."""
from __future__ import annotations

from .. import ast, library, nodes
from ..subtree import Scope, is_ref
from .context import Ctx
from .result import THESIS


def _leaf_attrs(n: ast.Node) -> list[tuple[str, str]]:
    """Port-like attributes: not ``name``/``ID`` and not starting with ``_`` (BT.CPP ignores those)."""
    return [(k, v) for k, v in n.attrs if k not in ("name", "ID") and not k.startswith("_")]


def leaf(n: ast.Node, written: str, scope: Scope, ctx: Ctx) -> ast.Node:
    """Checks and canonical form of a world leaf (primitive / condition / unknown)."""
    canon = _leaf_name(n, written, ctx)
    resolved = [(k, scope.resolve(v)) for k, v in _leaf_attrs(n)]
    keep = (("name", n.attr("name")),) if n.attr("name") is not None else ()
    if canon is None:
        if ctx.dialect == THESIS:
            ctx.err("unknown_leaf", f"unknown primitive {written!r}: the action fails when ticked", n.line)
        # btcpp: already reported by the structural pass
        return ast.Node(tag="Action", id=written, attrs=keep + tuple(resolved), line=n.line)
    if ctx.dialect == THESIS and library.is_condition(canon):
        ctx.err("unknown_leaf", f"{canon} is a condition, not a primitive of the thesis bridge: the action "
                "fails when ticked", n.line)
    if ctx.allowed is not None and canon not in ctx.allowed:
        ctx.err("primitive_not_allowed", f"{canon} is not in the task's allowed set", n.line)
    resolved = _two_param(n, written, canon, resolved, ctx)
    ports = _leaf_ports(n, canon, resolved, ctx)
    _check_values(n, canon, ports, ctx)
    tag = n.tag if n.tag in nodes.EXPLICIT_TAGS else canon
    return ast.Node(tag=tag, id=canon, attrs=keep + tuple(ports), line=n.line)


def _leaf_name(n: ast.Node, written: str, ctx: Ctx) -> str | None:
    """The canonical name the leaf runs as (``None``: unknown here), reporting lexical variants."""
    rw = library.canonicalize(written)
    if rw is None:
        return None
    if rw.kind == library.EXACT:
        return rw.canonical
    ctx.rewrites.append(rw)
    applied = ctx.lexical == "lenient"
    ctx.info("lexical_rewrite", f"{written} is the {rw.kind} variant of {rw.canonical}"
             + ("" if applied else " (not applied: lexical='exact')"), n.line)
    return rw.canonical if applied else None


def _two_param(n, written, canon, resolved, ctx):
    """Report (and with lexical='lenient' apply) a two-parameter placement form."""
    tp = library.two_param_rewrite(canon, tuple(resolved), written)
    if tp is None:
        return resolved
    ctx.rewrites.append(tp)
    applied = ctx.lexical == "lenient"
    ctx.info("lexical_rewrite", f"{written}({', '.join(f'{k}={v}' for k, v in resolved)}) is the two-parameter "
             f"form of {canon}(obj={tp.params[0][1]})" + ("" if applied else " (not applied: lexical='exact')"),
             n.line)
    return list(tp.params) if applied else resolved


def _leaf_ports(n, canon, resolved, ctx) -> list[tuple[str, str]]:
    """The leaf's parameters in canonical order (``obj``, ``dest``) after the bridge's fallbacks
    (``target`` for ``obj``; ``dest`` alone for a PLACE_* target); missing/unexpected ones reported."""
    spec = library.params(canon)
    given = dict(resolved)
    for k, _v in resolved:
        if k not in spec.accepted:
            if ctx.dialect == THESIS:
                ctx.warn("unexpected_parameter", f"{canon} ignores attribute [{k}]", n.line)
            else:
                ctx.err("unexpected_parameter", f"{canon} has no parameter [{k}]", n.line)
    alias = dict(spec.aliases)
    found: dict[str, str] = {}
    for p in spec.required + spec.optional:
        v = given.get(p)
        if v is None:
            v = next((given[a] for a, target in alias.items() if target == p and a in given), None)
        if v is not None:
            found[p] = v
    if canon in library.PLACE_PRIMITIVES and "obj" not in found and "dest" in found:
        found = {"obj": found["dest"]}  # the bridge reads a PLACE_* target from ``dest`` as well
    for p in spec.required:
        if p not in found:
            ctx.err("missing_parameter", f"{canon} needs parameter [{p}]", n.line)
    return [(p, found[p]) for p in spec.required + spec.optional if p in found]


def _check_values(n, canon, ports, ctx) -> None:
    """Empty values, unresolved blackboard references, objects not in the scene."""
    for p, v in ports:
        if not v.strip():
            ctx.err("empty_parameter", f"{canon} parameter [{p}] is empty", n.line)
        elif is_ref(v):
            if ctx.dialect == THESIS:
                ctx.err("blackboard_unsupported", f"{canon} {p}={v!r} is an unsubstituted blackboard reference; "
                        "the action fails when ticked", n.line)
            else:
                ctx.err("blackboard_unsupported", f"{canon} {p}={v!r} reads the blackboard, which the "
                        "interpreter does not model yet", n.line)
        elif ctx.scene is not None and v.strip() not in ctx.scene:
            ctx.err("unknown_object", f"{canon} {p}={v!r} is not an object of the scene", n.line)
