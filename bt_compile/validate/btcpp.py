"""Checks of the ``btcpp`` dialect that BT.CPP makes when it instantiates a node (main tree and its
SubTrees): ``ID`` on a compact element, script attributes, blackboard nodes, ports and typed literals, and the
child counts it checks at the first tick."""
from __future__ import annotations

from .. import ast, nodes
from ..subtree import is_ref
from .context import Ctx
from .literals import btcpp_canonical_literal, btcpp_literal_ok


def instance_checks(n: ast.Node, bt, ctx: Ctx) -> None:
    """Checks BT.CPP makes only when it instantiates a node (main tree and its SubTrees): ``ID`` on a
    compact element, script attributes, blackboard nodes, and the counts it checks at the first tick."""
    if n.tag not in nodes.EXPLICIT_TAGS and n.attr("ID") is not None:
        ctx.err("id_on_compact", f"attribute [ID] is not allowed in <{n.tag}>", n.line)
    for k, _v in n.attrs:
        if k in nodes.SCRIPT_ATTRS:
            ctx.err("blackboard_unsupported", f"<{n.tag}> {k}: script pre/post-conditions need the "
                    "blackboard model, which the interpreter does not run yet", n.line)
    if bt is None:
        return
    if bt.blackboard:
        ctx.err("blackboard_unsupported", f"{bt.name} needs the blackboard/script model, which the "
                "interpreter does not run yet", n.line)
    kids = len(n.children)
    if bt.category == nodes.CONTROL and kids and not (
            bt.min_children <= kids and (bt.max_children is None or kids <= bt.max_children)):
        hi = "" if bt.max_children is None else f"-{bt.max_children}"
        ctx.err("child_count_tick", f"{bt.name} needs {bt.min_children}{hi} children (has {kids}); "
                "BT.CPP throws at the first tick", n.line)


def builtin_attrs(n, bt, scope, ctx):
    """Port checks of a builtin node (btcpp dialect) and its attributes with remaps resolved."""
    ports = {p.name: p for p in bt.ports}
    out = []
    for k, v in n.attrs:
        if k in nodes.RESERVED_ATTRS or k.startswith("_") or k == "ID":
            out.append((k, v))
            continue
        p = ports.get(k)
        if p is None:
            hint = ""
            if name_is_parallel(bt) and k in ("success_threshold", "failure_threshold"):
                hint = " (v3 port; v4 uses success_count / failure_count)"
            ctx.err("unexpected_parameter", f"{bt.name} has no port [{k}]{hint}", n.line)
            continue
        rv = scope.resolve(v)
        if is_ref(rv):
            ctx.err("blackboard_unsupported", f"{bt.name} {k}={v!r} reads the blackboard, which the interpreter "
                    "does not model yet", n.line)
        elif not btcpp_literal_ok(p.type, rv):
            ctx.err("bad_parameter_value", f"{bt.name} port [{k}]={rv!r} can not be converted to {p.type}",
                    n.line)
        else:
            rv = btcpp_canonical_literal(p.type, rv)
        out.append((k, rv))
    for p in bt.ports:
        if p.default is None and n.attr(p.name) is None and p.type not in ("script",) and not bt.blackboard:
            ctx.err("missing_parameter", f"{bt.name} needs port [{p.name}] (BT.CPP throws 'Missing parameter' "
                    "at its first tick)", n.line)
    return tuple(out)


def name_is_parallel(bt) -> bool:
    return bt.name in ("Parallel", "ParallelAll")
