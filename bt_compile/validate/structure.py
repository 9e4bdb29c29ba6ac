"""BT.CPP's ``verifyXML`` checks, which run over every ``<BehaviorTree>`` of the document (not only the
instantiated ones): ID presence, registered node names, child counts, the ReactiveSequence child rule."""
from __future__ import annotations

import re

from .. import ast, library, nodes
from ..library import Rewrite
from .context import Ctx


_UPPER_NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")


def leaf_canonical(name: str, ctx: Ctx) -> tuple[str | None, Rewrite | None]:
    """(registered canonical name or None, rewrite found) of a leaf name under ``ctx.lexical``."""
    rw = library.canonicalize(name)
    if rw is None:
        return None, None
    if rw.kind == library.EXACT:
        return rw.canonical, None
    return (rw.canonical if ctx.lexical == "lenient" else None), rw


def type_name(n: ast.Node) -> str:
    return n.id if n.tag in nodes.EXPLICIT_TAGS else n.tag


def check_structure(n: ast.Node, ctx: Ctx) -> None:
    """BT.CPP's ``verifyXML`` checks, which run over every tree: ID presence, registered node names,
    child counts, the ReactiveSequence child rule."""
    stack = [n]
    while stack:
        n = stack.pop()
        stack.extend(reversed(n.children))
        kids = len(n.children)
        if n.tag in nodes.EXPLICIT_TAGS and not n.id:
            ctx.err("missing_id", f"<{n.tag}> must have the attribute [ID]", n.line)
            continue
        if n.tag == "SubTree":
            if kids:
                ctx.err("child_count", f"<SubTree ID={n.id!r}> should not have any child", n.line)
            if n.id in nodes.BUILTINS or library.is_primitive(n.id) or library.is_condition(n.id):
                ctx.err("tree_id_is_node", f"SubTree ID {n.id!r} is the name of a registered node", n.line)
            continue
        name = type_name(n)
        bt = nodes.BUILTINS.get(name)
        if bt is None and name in nodes.V3_NAMES:
            ctx.err("v3_node", f"{name} is a BT.CPP v3 (or misspelled) name, not registered in v4; "
                    f"use {nodes.V3_NAMES[name]}", n.line)
            continue
        if bt is not None:
            if name == "ReactiveSequence":
                _check_reactive_sequence(n, ctx)
            if bt.category == nodes.DECORATOR and kids != 1:
                ctx.err("child_count", f"decorator {name} must have exactly 1 child (has {kids})", n.line)
            elif bt.category == nodes.CONTROL and kids == 0:
                ctx.err("child_count", f"control {name} must have 1 or more children", n.line)
            elif bt.category == nodes.LEAF and kids:
                ctx.err("child_count", f"leaf {name} must not have any child", n.line)
            continue
        canon, rw = leaf_canonical(name, ctx)
        if canon is not None:
            if kids:
                ctx.err("child_count", f"leaf {name} must not have any child", n.line)
            continue
        hint = f" (the {rw.kind} of {rw.canonical}; lexical='lenient' accepts it)" if rw else ""
        if kids or n.tag in ("Control", "Decorator") or not (_UPPER_NAME.match(name) or rw):
            ctx.err("unknown_node", f"node not recognized: {name}{hint}", n.line)
        else:
            ctx.err("unknown_leaf", f"node not recognized: {name}{hint}", n.line)


def _check_reactive_sequence(n: ast.Node, ctx: Ctx) -> None:
    """BT.CPP's extra ReactiveSequence check (observed in 4.8.2, still in 4.10): it looks every child's
    ELEMENT name up among registered nodes, so ``<Action ID="X"/>`` / ``<Condition ID="X"/>`` children are
    "Unknown node type: Action"; and at most one AsyncSequence child is allowed."""
    n_async = 0
    for c in n.children:
        if c.tag in ("Action", "Condition", "Control", "Decorator"):
            ctx.err("reactive_sequence_child", f"BT.CPP rejects <{c.tag}> directly under ReactiveSequence "
                    f"('Unknown node type: {c.tag}'); write the compact form <{c.id or 'ID'}/>", c.line)
        n_async += c.tag == "AsyncSequence"
    if n_async > 1:
        ctx.err("reactive_sequence_child", "a ReactiveSequence cannot have more than one async child", n.line)
