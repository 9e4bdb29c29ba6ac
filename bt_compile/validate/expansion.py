"""Expansion of the main tree: SubTrees inlined (remapping per ``bt_compile.subtree``, recursion detected),
every instantiated node checked in its dialect, node count and depth bounded by :class:`Limits`."""
from __future__ import annotations

from .. import ast, nodes
from ..subtree import Scope, child_scope
from .btcpp import builtin_attrs, instance_checks
from .context import Ctx
from .leaves import leaf
from .result import BTCPP, THESIS
from .structure import leaf_canonical, type_name
from .thesis import (THESIS_CONTROL, THESIS_DECORATOR, THESIS_PARAM, THESIS_RAISING, thesis_equivalent,
                     thesis_param)


def expand(n: ast.Node, scope: Scope, stack: tuple[str, ...], ctx: Ctx, depth: int) -> ast.Node | None:
    """The expanded copy of ``n`` in ``scope`` (``None`` when it cannot be built)."""
    if ctx.aborted:
        return None
    ctx.count += 1
    if ctx.count > ctx.limits.max_nodes:
        ctx.err("too_many_nodes", f"more than {ctx.limits.max_nodes} nodes after SubTree expansion", n.line,
                blocking=True)
        ctx.aborted = True
        return None
    if depth > ctx.limits.max_depth:
        ctx.err("too_deep", f"deeper than {ctx.limits.max_depth} levels after SubTree expansion", n.line,
                blocking=True)
        ctx.aborted = True
        return None
    if ctx.dialect == THESIS:
        return _expand_thesis(n, scope, stack, ctx, depth)
    return _expand_btcpp(n, scope, stack, ctx, depth)


def _subtree_scope(n: ast.Node, scope: Scope, ctx: Ctx) -> Scope:
    """Child scope of a ``<SubTree>`` instance (``bt_compile.subtree``), diagnostics into ``ctx``."""
    child, diags = child_scope(n, scope, dialect=ctx.dialect, model=ctx.models.get(n.id))
    for d in diags:
        ctx.err(d.code, d.message, d.line)
    return child


def _inline_subtree(n: ast.Node, scope: Scope, stack: tuple[str, ...], ctx: Ctx, depth: int):
    tid = n.id if (n.id or ctx.dialect == BTCPP) else "SubTree"  # thesis: elem.get('ID', tag)
    if tid in stack:
        ctx.err("subtree_recursion", "recursive behavior tree cycle: " + " -> ".join(stack + (tid,)), n.line,
                blocking=True)
        return None
    tree = ctx.trees.get(tid)
    if tree is None:
        ctx.err("subtree_not_found", f"SubTree {tid!r} is not defined", n.line, blocking=True)
        return None
    if ctx.dialect == THESIS:
        if not tree.nodes:
            ctx.err("tree_child_count", f"tree {tid!r} has no child element", tree.line, blocking=True)
            return None
        if len(tree.nodes) > 1:
            ctx.warn("ignored_children", f"tree {tid!r}: only its first child is used", tree.line)
        inner = tree.nodes[0]
    else:
        if tree.root is None:  # reported by the structural pass
            return None
        inner = tree.root
    child_scope = _subtree_scope(n, scope, ctx)
    return expand(inner, child_scope, stack + (tid,), ctx, depth)


def _expand_children(n, scope, stack, ctx, depth):
    out = []
    ok = True
    for c in n.children:
        e = expand(c, scope, stack, ctx, depth + 1)
        if e is None:
            ok = False
        else:
            out.append(e)
    return tuple(out), ok


def _expand_btcpp(n, scope, stack, ctx, depth):
    if n.tag in nodes.EXPLICIT_TAGS and not n.id:
        return None  # missing_id reported structurally
    if n.tag == "SubTree":
        instance_checks(n, None, ctx)
        return _inline_subtree(n, scope, stack, ctx, depth)
    name = type_name(n)
    bt = nodes.BUILTINS.get(name)
    instance_checks(n, bt, ctx)
    if bt is not None:
        attrs = builtin_attrs(n, bt, scope, ctx)
        kids, ok = _expand_children(n, scope, stack, ctx, depth)
        if not ok or bt.kind is None:
            return None
        return ast.Node(tag=n.tag, id=name, attrs=attrs, children=kids, line=n.line)
    canon, rw = leaf_canonical(name, ctx)
    if canon is None:
        if rw is not None:
            ctx.rewrites.append(rw)
            ctx.info("lexical_rewrite", f"{name} is the {rw.kind} variant of {rw.canonical} (not applied: "
                     "lexical='exact')", n.line)
        return None  # unknown_leaf / unknown_node / v3_node reported structurally
    return leaf(n, name, scope, ctx)


def _expand_thesis(n, scope, stack, ctx, depth):
    tag = n.tag
    if tag == "SubTree":
        if n.children:
            ctx.warn("ignored_leaf_children", "children of <SubTree> are never built", n.line)
        return _inline_subtree(n, scope, stack, ctx, depth)
    if tag == "Action" or tag in nodes.THESIS_EXECUTOR_COMPACT:
        if n.children:
            ctx.warn("ignored_leaf_children", f"children of <{tag}> are never built by the executor", n.line)
        written = (n.id or "Action") if tag == "Action" else tag
        for k, _v in n.attrs:
            if k in nodes.SCRIPT_ATTRS:
                ctx.warn("blackboard_unsupported", f"{k} is ignored by the thesis executor", n.line)
        return leaf(n, written, scope, ctx)
    if tag in THESIS_RAISING:
        ctx.err("unsupported_node", f"<{tag}>: the thesis executor's factory raises when building it",
                n.line, blocking=True)
        return None
    if tag not in THESIS_CONTROL + THESIS_DECORATOR:
        hint = ""
        if tag in nodes.V3_NAMES:
            hint = f" (v3 name; v4: {nodes.V3_NAMES[tag]})"
        ctx.err("unsupported_node", f"unknown node type <{tag}> for the thesis executor{hint}", n.line,
                blocking=True)
        return None
    value, ok = None, True
    if tag in THESIS_PARAM:
        key, conv = THESIS_PARAM[tag]
        value, ok = thesis_param(n, key, conv, ctx)
    kids, kids_ok = _expand_children(n, scope, stack, ctx, depth)
    if not (ok and kids_ok):
        return None
    keep = (("name", n.attr("name")),) if n.attr("name") is not None else ()
    return thesis_equivalent(tag, value, kids, keep, n.line, ctx)
