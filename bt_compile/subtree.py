"""SubTree remapping at compile time: which value an attribute ``{key}`` stands for inside a SubTree instance.

Why: the interpreter has no blackboard, so ``bt_compile.validate`` inlines every ``<SubTree>`` and replaces
each whole-value reference ``{key}`` by what the instance passes in. Two rule sets:

* BehaviorTree.CPP v4 (btcpp-semantics.md §2.3): ``inner="{outer}"`` connects to the parent's key,
  ``inner="literal"`` stores a literal, ``inner="{=}"`` means ``inner="{inner}"``, ``_autoremap="true"``
  lets unmapped keys fall through to the parent, a TreeNodesModel default fills an unmapped port, and a
  model port without default that is not remapped is an error (unless autoremapped). ``{@key}`` always
  names the root blackboard and is left as is.
* The thesis executor: every attribute of the ``<SubTree>`` element (except ``name``) is a parameter, and
  unknown keys always fall through to the enclosing SubTree's parameters (its substitution is applied
  again by every enclosing SubTree).

A reference that no scope resolves stays ``{key}``: a read of the main tree's blackboard, which validation
reports (``blackboard_unsupported``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from . import ast
from .diagnostics import Diagnostic, error


def is_ref(value: str) -> bool:
    """BT.CPP's blackboard-pointer test: the whole value is ``{key}`` (at least 3 characters)."""
    return len(value) >= 3 and value[0] == "{" and value[-1] == "}"


@dataclass(frozen=True)
class Scope:
    """Blackboard scope of one tree instance: explicit remaps, and whether unknown keys fall through."""

    values: tuple[tuple[str, str], ...] = ()
    parent: "Scope | None" = None
    autoremap: bool = False
    _map: dict = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "_map", dict(self.values))

    def resolve(self, value: str) -> str:
        """The value an attribute has in this scope: literals unchanged, ``{k}`` through the remaps."""
        if not is_ref(value):
            return value
        key = value[1:-1]
        if key.startswith("@"):
            return value
        scope = self
        while scope is not None:
            if key in scope._map:
                return scope._map[key]
            if not scope.autoremap:
                return value
            scope = scope.parent
        return value


ROOT = Scope()


def _truthy(v: str | None) -> bool:
    return (v or "").strip() in ("true", "True", "TRUE", "1")


def child_scope(node: ast.Node, outer: Scope, *, dialect: str = "btcpp",
                model: ast.SubTreeModel | None = None) -> tuple[Scope, tuple[Diagnostic, ...]]:
    """Scope of the tree a ``<SubTree>`` element instantiates, and remapping diagnostics.

    ``model``: the TreeNodesModel entry of that tree (btcpp dialect only)."""
    if dialect == "thesis_executor":
        vals = tuple((k, outer.resolve(v)) for k, v in node.attrs if k != "name")
        return Scope(vals, outer, autoremap=True), ()
    auto = _truthy(node.attr("_autoremap"))
    vals: dict[str, str] = {}
    for k, v in node.attrs:
        if k in ("name", "ID") or k.startswith("_"):
            continue
        vals[k] = outer.resolve("{%s}" % k if v == "{=}" else v)
    diags = []
    if model is not None:
        for port, default in model.ports:
            if port in vals:
                continue
            if default is not None:
                vals[port] = outer.resolve(default) if is_ref(default) else default
            elif not auto:
                diags.append(error("subtree_missing_port", f"SubTree {node.id!r} defines the mandatory port "
                                   f"[{port}], but it is not remapped", node.line))
    return Scope(tuple(vals.items()), outer, autoremap=auto), tuple(diags)
