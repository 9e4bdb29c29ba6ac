"""The label trees: nodes, a linear plan as a Sequence, XML with the thesis' action comments."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence
from xml.sax.saxutils import quoteattr

from bt_compile import library

from .vocabulary import COMMENTS, TWO_PARAMS


@dataclass(frozen=True)
class Node:
    """A BT node as data: ``tag`` (Action, Condition, Sequence, ...), attributes, children, and the XML
    comment written above it (Action nodes carry the thesis' natural-language comment)."""

    tag: str
    attrs: tuple[tuple[str, str], ...] = ()
    children: tuple["Node", ...] = ()
    comment: str | None = None

    def attr(self, name: str) -> str | None:
        return dict(self.attrs).get(name)


@dataclass(frozen=True)
class Tree:
    """A document: the main tree's root plus named subtrees (SubTree augmentation)."""

    main: Node
    subtrees: tuple[tuple[str, Node], ...] = ()


def action(prim: str, obj: str | None, **extra: str) -> Node:
    attrs = (() if obj is None else (("obj", obj),)) + tuple(extra.items())
    return Node("Action", (("ID", prim),) + attrs, comment=comment_for(prim, obj, extra))


def comment_for(name: str, obj: str | None, extra: dict | None = None) -> str:
    """The thesis' XML comment for a leaf (``comment_templates.json``; two-parameter forms use their own)."""
    extra = extra or {}
    canon = library.canonicalize(name)
    canonical = canon.canonical if canon else name
    if extra and canonical in TWO_PARAMS:
        spec = TWO_PARAMS[canonical]
        return spec["comment_template"].format(**{spec["param1_name"]: obj, spec["param2_name"]:
                                                  extra.get(spec["param2_name"], "")})
    tmpl = COMMENTS.get(name) or COMMENTS.get(canonical) or name.replace("_", " ").capitalize() + " {obj}"
    return tmpl.replace("{obj}", obj or "").strip()


def _node_xml(n: Node, indent: str) -> list[str]:
    lines = [f"{indent}<!-- {n.comment} -->"] if n.comment else []
    attrs = "".join(f" {k}={quoteattr(v)}" for k, v in n.attrs)
    if not n.children:
        return lines + [f"{indent}<{n.tag}{attrs}/>"]
    lines.append(f"{indent}<{n.tag}{attrs}>")
    for c in n.children:
        lines += _node_xml(c, indent + "  ")
    return lines + [f"{indent}</{n.tag}>"]


def to_xml(tree: Tree) -> str:
    """BT.CPP v4 XML: ``MainTree`` first, then the subtrees."""
    lines = ['<root BTCPP_format="4" main_tree_to_execute="MainTree">', '  <BehaviorTree ID="MainTree">']
    lines += _node_xml(tree.main, "    ")
    lines.append("  </BehaviorTree>")
    for name, root in tree.subtrees:
        lines.append(f"  <BehaviorTree ID={quoteattr(name)}>")
        lines += _node_xml(root, "    ")
        lines.append("  </BehaviorTree>")
    return "\n".join(lines + ["</root>"]) + "\n"


def linear_tree(actions: Sequence[tuple[str, str | None]]) -> Tree:
    """The base label: one Sequence of Actions (the thesis' Architect stage output shape)."""
    return Tree(Node("Sequence", children=tuple(action(p, o) for p, o in actions)))


def leaves(tree: Tree) -> list[Node]:
    """Action/Condition leaves in execution order (SubTree calls expanded)."""
    subs = dict(tree.subtrees)

    def walk(n: Node):
        if n.tag == "SubTree":
            yield from walk(subs[n.attr("ID")])
        elif n.tag in ("Action", "Condition"):
            yield n
        for c in n.children:
            yield from walk(c)
    return list(walk(tree.main))
