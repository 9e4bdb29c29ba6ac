"""Document-level checks: ``<include>``, models, tree IDs and child counts (then the structural pass over
every tree), main-tree selection per dialect, and the result's diagnostics deduplicated."""
from __future__ import annotations

from typing import Iterable

from .. import ast, library, nodes
from ..diagnostics import Diagnostic
from .context import Ctx
from .result import THESIS
from .structure import check_structure


def select_main(doc: ast.Document, ctx: Ctx) -> str | None:
    if ctx.dialect == THESIS:
        main = doc.main_tree_to_execute if doc.main_tree_to_execute is not None else "MainTree"
        if main not in ctx.trees:
            ctx.err("main_tree_not_found", f"main tree {main!r} not found (trees with an ID: "
                    f"{sorted(ctx.trees)[:8]})", doc.line, blocking=True)
            return None
        return main
    if doc.main_tree_to_execute is not None:
        main = doc.main_tree_to_execute
        if main not in ctx.trees:
            ctx.err("main_tree_not_found", f"can't find a tree with name: {main!r}", doc.line)
            return None
        return main
    if len(ctx.trees) == 1:
        return next(iter(ctx.trees))
    ctx.err("main_tree_ambiguous", "[main_tree_to_execute] was not specified correctly "
            f"({len(ctx.trees)} trees)", doc.line)
    return None


def document_checks(doc: ast.Document, ctx: Ctx) -> None:
    thesis = ctx.dialect == THESIS
    for line in doc.includes:
        if thesis:
            ctx.info("ignored_element", "<include> is ignored by the thesis executor", line)
        else:
            ctx.err("include_rejected", "<include> is not supported (no file access)", line)
    if doc.n_models > 1 and not thesis:
        ctx.err("duplicate_models", "only a single <TreeNodesModel> is supported", doc.line)
    for tag, line in doc.other_elements:
        ctx.info("ignored_element", f"<{tag}> under <root> is ignored", line)
    if thesis and doc.namespaced:
        ctx.err("unsupported_node", "elements in an XML namespace: the thesis executor's xml.etree sees "
                "'{uri}tag' names and rejects them", doc.namespaced[0], blocking=True)
    if not doc.trees:
        ctx.err("no_behavior_tree", "no <BehaviorTree> in <root>", doc.line, blocking=True)
        return
    seen: set[str] = set()
    for t in doc.trees:
        if t.explicit_id and t.id in seen:
            ctx.warn("duplicate_tree_id", f"tree {t.id!r} is defined twice; the last definition wins", t.line)
        seen.add(t.id)
        if thesis:
            continue
        if not t.explicit_id and doc.n_root_elements > 1:
            ctx.err("tree_id_missing", "<BehaviorTree> must have the attribute [ID] when <root> has several "
                    "elements", t.line)
        if t.id in nodes.BUILTINS or library.is_primitive(t.id) or library.is_condition(t.id):
            ctx.err("tree_id_is_node", f"tree ID {t.id!r} is the name of a registered node", t.line)
        if t.n_children != 1:
            ctx.err("tree_child_count", f"<BehaviorTree ID={t.id!r}> must have exactly 1 child (has "
                    f"{t.n_children})", t.line)
        else:
            check_structure(t.root, ctx)


def dedupe(diags: Iterable[Diagnostic]) -> tuple[Diagnostic, ...]:
    seen, out = set(), []
    for d in diags:
        k = (d.code, d.message, d.line, d.severity, d.blocking)
        if k not in seen:
            seen.add(k)
            out.append(d)
    return tuple(out)


def tree_depth(n: ast.Node) -> int:
    best, stack = 0, [(n, 1)]
    while stack:
        x, d = stack.pop()
        best = max(best, d)
        stack.extend((c, d + 1) for c in x.children)
    return best
