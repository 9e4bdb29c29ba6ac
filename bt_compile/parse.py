"""Step 2: XML text -> ``bt_compile.ast.Document``, safely, with source lines.

Why: model output is untrusted. The XML parser (lxml) is configured so that nothing outside the string is
ever read and nothing expands: ``resolve_entities=False, no_network=True, load_dtd=False,
huge_tree=False``; a DOCTYPE (the vehicle of entity bombs) is rejected before parsing; input size and
nesting depth are bounded. BT.CPP 4.9+ limits nesting to 256; the default bound here is 64, far above any
plan.

What parse decides: well-formedness (``malformed_xml``), size (``input_too_large``, ``xml_too_deep``), the
document element (``not_root``), ``BTCPP_format`` (info/warning), text inside elements (warning). It builds
the AST for every ``<BehaviorTree>`` (a tree without ``ID`` is auto-named ``BehaviorTree_<n>`` as in BT.CPP
§2.1) and ``<TreeNodesModel><SubTree>`` port models, and RECORDS the other structural facts
(``<include>`` lines, number of TreeNodesModels, other root children) on the Document; whether they are
errors depends on the executor modelled, so ``bt_compile.validate`` judges them.

Element forms: ``<Action|Condition|Control|Decorator|SubTree ID="X" ...>`` gives ``Node(tag, id="X")``
with the other attributes (a missing ID gives ``id=""``); any other element is the compact form
``Node(tag=T, id=T)`` and keeps ALL its attributes, including an ``ID`` one (forbidden by BT.CPP:
validation reports it). Comments and processing instructions are dropped.
"""
from __future__ import annotations

import re
import threading
from dataclasses import dataclass, field

from lxml import etree

from . import ast
from .diagnostics import Diagnostic, error, info, warning
from .nodes import EXPLICIT_TAGS

MAX_BYTES = 256 * 1024
MAX_DEPTH = 64

_DOCTYPE = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)
_XML_DECL = re.compile(r"^\s*<\?xml[^>]*\?>")


@dataclass(frozen=True)
class ParseResult:
    """The parsed document (``None`` when the text is not a usable ``<root>`` document) and diagnostics."""

    doc: ast.Document | None
    diagnostics: tuple[Diagnostic, ...] = field(default=())

    @property
    def ok(self) -> bool:
        return self.doc is not None


_LOCAL = threading.local()


def _parser():
    """One safe lxml parser per thread (lxml parsers are reusable but not thread-safe)."""
    p = getattr(_LOCAL, "parser", None)
    if p is None:
        p = _LOCAL.parser = _new_parser()
    return p


def _new_parser():
    return etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False,
                           remove_comments=True, remove_pis=True, recover=False, dtd_validation=False,
                           collect_ids=False)


def _tag(el) -> str | None:
    """Element name as BT.CPP's tinyxml2 would see it (``prefix:local``); ``None`` for non-elements."""
    tag = el.tag
    if not isinstance(tag, str):
        return None
    if tag.startswith("{"):
        local = tag.split("}", 1)[1]
        return f"{el.prefix}:{local}" if el.prefix else local
    return tag


def _depth(root) -> int:
    """Maximum element depth (root = 1), iteratively."""
    best, stack = 0, [(root, 1)]
    while stack:
        el, d = stack.pop()
        best = max(best, d)
        stack.extend((c, d + 1) for c in el if isinstance(c.tag, str))
    return best


def _attrs(el) -> list[tuple[str, str]]:
    out = []
    for k, v in el.attrib.items():
        if k.startswith("{"):
            k = k.split("}", 1)[1]
        out.append((str(k), str(v)))
    return out


def _node(el, diags: list[Diagnostic]) -> ast.Node:
    tag = _tag(el) or ""
    attrs = _attrs(el)
    if tag in EXPLICIT_TAGS:
        node_id = next((v for k, v in attrs if k == "ID"), "")
        attrs = [(k, v) for k, v in attrs if k != "ID"]
    else:
        node_id = tag
    text = (el.text or "").strip()
    if text:
        diags.append(warning("text_content", f"text inside <{tag}> is ignored: {text[:60]!r}", el.sourceline or 0))
    for c in el:
        tail = (c.tail or "").strip()
        if tail:
            diags.append(warning("text_content", f"text inside <{tag}> is ignored: {tail[:60]!r}",
                                 c.sourceline or 0))
    children = tuple(_node(c, diags) for c in el if isinstance(c.tag, str))
    return ast.Node(tag=tag, id=node_id, attrs=tuple(attrs), children=children, line=el.sourceline or 0)


def _models(el) -> tuple[ast.SubTreeModel, ...]:
    out = []
    for m in el:
        if _tag(m) != "SubTree":
            continue
        ports = []
        for p in m:
            if _tag(p) in ("input_port", "output_port", "inout_port") and p.get("name"):
                ports.append((p.get("name"), p.get("default")))
        out.append(ast.SubTreeModel(id=m.get("ID", ""), ports=tuple(ports)))
    return tuple(out)


def parse(xml: str, *, max_bytes: int = MAX_BYTES, max_depth: int = MAX_DEPTH) -> ParseResult:
    """Parse BT XML text into an ``ast.Document``. Never raises; problems are diagnostics."""
    if isinstance(xml, (bytes, bytearray)):
        xml = bytes(xml).decode("utf-8", errors="replace")
    if not isinstance(xml, str) or not xml.strip():
        return ParseResult(None, (error("no_xml", "nothing to parse"),))
    if len(xml) > max_bytes:
        return ParseResult(None, (error("input_too_large", f"{len(xml)} characters > {max_bytes}"),))
    if _DOCTYPE.search(xml):
        line = xml[:_DOCTYPE.search(xml).start()].count("\n") + 1
        return ParseResult(None, (error("dtd_rejected", "DOCTYPE/ENTITY declarations are not accepted", line),))
    text = _XML_DECL.sub(lambda m: re.sub(r"encoding\s*=\s*(['\"]).*?\1", 'encoding="UTF-8"', m.group(0)),
                         xml, count=1)
    try:
        data = text.encode("utf-8")
    except UnicodeEncodeError as exc:
        return ParseResult(None, (error("malformed_xml", f"not encodable text: {exc.reason}"),))
    try:
        root = etree.fromstring(data, _parser())
    except etree.XMLSyntaxError as exc:
        msg = str(exc.msg if getattr(exc, "msg", None) else exc)
        code = "xml_too_deep" if "depth" in msg.lower() else "malformed_xml"
        return ParseResult(None, (error(code, msg[:300], getattr(exc, "lineno", 0) or 0),))
    except Exception as exc:  # lxml raises ValueError etc. on odd input; all are malformed XML here
        return ParseResult(None, (error("malformed_xml", f"{type(exc).__name__}: {exc}"[:300]),))
    if root is None:
        return ParseResult(None, (error("malformed_xml", "no document element"),))
    depth = _depth(root)
    if depth > max_depth:
        return ParseResult(None, (error("xml_too_deep", f"element nesting {depth} > {max_depth}"),))
    diags: list[Diagnostic] = []
    rtag = _tag(root)
    if rtag != "root":
        return ParseResult(None, (error("not_root", f"the document element is <{rtag}>, not <root>",
                                        root.sourceline or 0),))
    fmt = root.get("BTCPP_format")
    if fmt is None:
        diags.append(info("btcpp_format_missing", "no BTCPP_format attribute (BT.CPP assumes 4)", root.sourceline))
    elif fmt.strip() != "4":
        diags.append(warning("btcpp_format_v3", f"BTCPP_format={fmt!r}; parsed as version 4", root.sourceline))
    trees, models, includes, others = [], (), [], []
    n_models = n_elements = auto = 0
    for child in root:
        tag = _tag(child)
        if tag is None:
            continue
        n_elements += 1
        line = child.sourceline or 0
        if tag == "BehaviorTree":
            tid = child.get("ID")
            explicit = tid is not None
            if not explicit:
                tid = f"BehaviorTree_{auto}"
                auto += 1
            kids = tuple(_node(c, diags) for c in child if isinstance(c.tag, str))
            trees.append(ast.TreeDef(id=tid, root=kids[0] if len(kids) == 1 else None, n_children=len(kids),
                                     line=line, nodes=kids, explicit_id=explicit))
        elif tag == "TreeNodesModel":
            n_models += 1
            if n_models == 1:
                models = _models(child)
        elif tag == "include":
            includes.append(line)
        else:
            others.append((tag, line))
    namespaced = tuple(el.sourceline or 0 for el in root.iter() if isinstance(el.tag, str) and el.tag.startswith("{"))
    doc = ast.Document(trees=tuple(trees), main_tree_to_execute=root.get("main_tree_to_execute"),
                       btcpp_format=fmt, models=models, includes=tuple(includes), n_models=n_models,
                       n_root_elements=n_elements, other_elements=tuple(others), line=root.sourceline or 0,
                       namespaced=namespaced)
    return ParseResult(doc, tuple(diags))
