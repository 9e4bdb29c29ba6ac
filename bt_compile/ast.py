"""Typed, immutable representation of a parsed BehaviorTree.CPP document.

Parsing (``bt_compile.parse``) turns XML into these objects; validation reads them; compilation
(``bt_compile.program``) turns them into padded integer arrays. Nothing downstream sees lxml.
"""
from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Node:
    """One XML element of a tree, before SubTree expansion.

    ``tag`` is the element name (``Sequence``, ``Action``, ``GRASP``...). ``id`` is the registered node
    type the element names: the ``ID`` attribute for ``<Action|Condition|Control|Decorator|SubTree>``
    and the tag itself for the compact form. ``attrs`` holds every attribute except ``ID`` in document
    order (``name``, ports, ``_autoremap``, ``_skipIf``...). ``line`` is the 1-based source line.
    """

    tag: str
    id: str
    attrs: tuple[tuple[str, str], ...] = ()
    children: tuple["Node", ...] = ()
    line: int = 0

    def attr(self, key: str, default: str | None = None) -> str | None:
        for k, v in self.attrs:
            if k == key:
                return v
        return default

    @property
    def name(self) -> str:
        """BT.CPP instance name: the ``name`` attribute, else the ID."""
        return self.attr("name") or self.id

    def walk(self):
        """Pre-order iteration over this node and its descendants."""
        yield self
        for c in self.children:
            yield from c.walk()


@dataclass(frozen=True)
class TreeDef:
    """One ``<BehaviorTree ID=...>``: its single root node (``None`` if it had zero or several)."""

    id: str
    root: Node | None
    n_children: int
    line: int = 0
    #: every child element in document order (the thesis executor uses the first even when there are
    #: several); added for bt_compile.validate.
    nodes: tuple[Node, ...] = ()
    #: False when the ``ID`` attribute was absent and ``id`` is BT.CPP's auto-name ``BehaviorTree_<n>``.
    explicit_id: bool = True


@dataclass(frozen=True)
class SubTreeModel:
    """A ``<TreeNodesModel><SubTree ID>`` declaration: port name -> default (``None`` = mandatory)."""

    id: str
    ports: tuple[tuple[str, str | None], ...] = ()


@dataclass(frozen=True)
class Document:
    """A parsed ``<root>`` document."""

    trees: tuple[TreeDef, ...]
    main_tree_to_execute: str | None = None
    btcpp_format: str | None = None
    models: tuple[SubTreeModel, ...] = field(default=())
    #: structural facts recorded by bt_compile.parse and judged by bt_compile.validate (per dialect):
    #: source lines of ``<include>`` elements, number of ``<TreeNodesModel>`` elements, number of child
    #: elements of ``<root>``, other (ignored) child elements as (tag, line), line of ``<root>``.
    includes: tuple[int, ...] = ()
    n_models: int = 0
    n_root_elements: int = 0
    other_elements: tuple[tuple[str, int], ...] = ()
    line: int = 0
    #: source lines of elements in an XML namespace (tinyxml2 ignores namespaces, xml.etree does not)
    namespaced: tuple[int, ...] = ()

    def tree(self, tree_id: str) -> TreeDef | None:
        """The tree with this ID; the last definition wins, as in BT.CPP."""
        found = None
        for t in self.trees:
            if t.id == tree_id:
                found = t
        return found
