"""Trees drawn (issue #16): an SVG of a behavior tree from its XML, every node coloured by how often it was
the failing node across instances, in pure Python (no graphviz binary needed, so CI never depends on it).

``tree_svg(xml, failures)``: ``failures`` maps (line, node ID) -> count (``episodes.parquet``'s
``failure_line`` / ``failure_node_id``); the colour runs from white (never failed) to red (failed in every
counted episode, ``total``). The main tree (``main_tree_to_execute``, else the only / last BehaviorTree) is
drawn with its SubTrees expanded in place (depth-limited, recursion-safe). Layout: leaves on consecutive
one row per node in pre-order, indented by depth (an outline). ``xml_lines_html(xml, lines)`` gives the
XML as HTML with the failing lines highlighted.
"""
from __future__ import annotations

import html
from dataclasses import dataclass, field
from typing import Mapping

from lxml import etree

_SKIP = {"TreeNodesModel", "include"}
BOX_W, BOX_H = 150, 32
MAX_NODES = 400


@dataclass
class _N:
    tag: str
    label: str
    line: int
    children: list = field(default_factory=list)
    x: float = 0.0
    depth: int = 0
    key: tuple = ()


def _label(el) -> tuple[str, str]:
    tag = el.tag if isinstance(el.tag, str) else "?"
    id_ = el.get("ID") or tag
    args = [f"{k}={v}" for k, v in el.attrib.items() if k not in ("ID", "name", "_autoremap")]
    name = el.get("name")
    text = id_ if tag in ("Action", "Condition", "SubTree") or id_ != tag else tag
    if name and name != id_:
        text += f" '{name}'"
    if args:
        text += "\n" + " ".join(args)
    return id_, text


def parse_tree(xml: str) -> _N | None:
    """The main tree as nested :class:`_N` (None if the XML does not parse or has no BehaviorTree)."""
    try:
        root = etree.fromstring(xml.encode("utf-8"), etree.XMLParser(resolve_entities=False, no_network=True,
                                                                    recover=False))
    except (etree.XMLSyntaxError, ValueError):
        return None
    trees = {t.get("ID"): t for t in root.iter("BehaviorTree")}
    if not trees:
        return None
    main = trees.get(root.get("main_tree_to_execute"))
    if main is None:
        main = list(trees.values())[-1]
    count = [0]

    def build(el, depth, stack):
        count[0] += 1
        id_, text = _label(el)
        n = _N(el.tag, text, int(el.sourceline or 0), depth=depth, key=(int(el.sourceline or 0), id_))
        kids = [c for c in el if isinstance(c.tag, str) and c.tag not in _SKIP]
        if el.tag == "SubTree" and id_ in trees and id_ not in stack and depth < 12:
            kids = [c for c in trees[id_] if isinstance(c.tag, str)]
            stack = stack | {id_}
        for c in kids:
            if count[0] >= MAX_NODES:
                n.children.append(_N("…", "… (more nodes)", 0, depth=depth + 1))
                break
            n.children.append(build(c, depth + 1, stack))
        return n

    kids = [c for c in main if isinstance(c.tag, str)]
    return build(kids[0], 0, {main.get("ID")}) if kids else None


def _layout(root: _N) -> list[_N]:
    """Pre-order rows, indented by depth (an outline: stays readable for wide Sequences of 30 actions and
    for trees of hundreds of nodes, where a top-down layout would shrink to nothing)."""
    nodes = []

    def walk(n):
        n.x = len(nodes)
        nodes.append(n)
        for c in n.children:
            walk(c)

    walk(root)
    return nodes


def _fill(frac: float) -> str:
    """white -> red by the failing fraction."""
    f = max(0.0, min(1.0, frac))
    g = int(255 - 150 * f)
    return f"rgb(255,{g},{g})" if f > 0 else "#ffffff"


def tree_svg(xml: str, failures: Mapping[tuple[int, str], int] | None = None, total: int | None = None,
             title: str = "") -> str | None:
    """The SVG text of the main tree of ``xml`` (module docstring), or None if it does not parse."""
    root = parse_tree(xml)
    if root is None:
        return None
    failures = dict(failures or {})
    total = total or max(failures.values(), default=0) or 1
    nodes = _layout(root)
    indent, row_h = 22, BOX_H + 6
    w = max(max(n.depth for n in nodes) * indent + BOX_W * 2 + 130, 20 + 7 * len(title))
    h = len(nodes) * row_h + 34
    pos = lambda n: (10 + n.depth * indent, 28 + n.x * row_h)
    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.0f}" height="{h:.0f}" viewBox="0 0 {w:.0f} {h:.0f}"'
           f' font-family="sans-serif" font-size="11">',
           f'<text x="10" y="16" font-size="12" font-weight="bold">{html.escape(title)}</text>']
    for n in nodes:
        x, y = pos(n)
        for c in n.children:
            cx, cy = pos(c)
            out.append(f'<path d="M{x + 8:.1f},{y + BOX_H:.1f} V{cy + BOX_H / 2:.1f} H{cx:.1f}" fill="none" stroke="#999"/>')
    for n in nodes:
        x, y = pos(n)
        k = failures.get(n.key, 0)
        leaf = not n.children
        stroke = "#c00" if k else ("#333" if leaf else "#557")
        lines = n.label.split("\n")
        bw = BOX_W * 2 - n.depth * 0
        tip = html.escape(f"{n.label.replace(chr(10), ' ')} (line {n.line})" + (f": failed in {k} episode(s)" if k else ""))
        out.append(f'<g><title>{tip}</title><rect x="{x:.1f}" y="{y:.1f}" width="{bw}" height="{BOX_H}" '
                   f'rx="{3 if leaf else 10}" fill="{_fill(k / total)}" stroke="{stroke}" stroke-width="{2 if k else 1}"/>')
        head = lines[0] if len(lines[0]) <= 40 else lines[0][:39] + "…"
        out.append(f'<text x="{x + 6:.1f}" y="{y + 14:.1f}" font-weight="bold">{html.escape(head)}'
                   f'<tspan font-weight="normal" fill="#666"> line {n.line}</tspan></text>')
        if len(lines) > 1:
            t = lines[1] if len(lines[1]) <= 48 else lines[1][:47] + "…"
            out.append(f'<text x="{x + 6:.1f}" y="{y + 27:.1f}">{html.escape(t)}</text>')
        if k:
            out.append(f'<text x="{x + bw + 6:.1f}" y="{y + 21:.1f}" fill="#c00" font-weight="bold">'
                       f'failed {k}×</text>')
        out.append("</g>")
    out.append("</svg>")
    return "\n".join(out)


def xml_lines_html(xml: str, lines: Mapping[int, int] | None = None) -> str:
    """The XML as an HTML ``<pre>`` with line numbers; lines in ``lines`` (line -> failing episodes) are
    highlighted and marked with their count."""
    lines = dict(lines or {})
    rows = []
    for i, text in enumerate(xml.splitlines(), 1):
        k = lines.get(i, 0)
        mark = ' style="background:#fdd"' if k else ""
        note = f"  ◀ failed in {k} episode(s)" if k else ""
        rows.append(f'<span{mark}>{i:4d}  {html.escape(text)}<b style="color:#c00">{note}</b></span>')
    return '<pre style="font-size:11px;line-height:1.3;overflow-x:auto;border:1px solid #ccc;padding:4px">' + \
        "\n".join(rows) + "</pre>"
