"""What :func:`bt_compile.validate.validate` returns, and the names of its dialects and lexical modes."""
from __future__ import annotations

from dataclasses import dataclass

from .. import ast
from ..diagnostics import Diagnostic, first_class, has_blocking
from ..library import Rewrite


DIALECTS = ("btcpp", "thesis_executor")

LEXICAL = ("exact", "lenient")

BTCPP, THESIS = DIALECTS


@dataclass(frozen=True)
class Limits:
    """Bounds on the expanded tree (the largest TickProgram bucket is 256 nodes)."""

    max_nodes: int = 256
    max_depth: int = 64


@dataclass(frozen=True)
class Validation:
    """Result of :func:`validate`.

    ``ok``: no error at all. ``runnable``: the modelled executor would run ``expanded`` (no blocking
    error). ``main_tree``: the selected tree ID. ``expanded``: the main tree with SubTrees inlined and
    leaves canonicalised (``None`` when it cannot be built). ``rewrites``: lexical variants found.
    """

    ok: bool
    diagnostics: tuple[Diagnostic, ...]
    main_tree: str | None
    expanded: ast.Node | None
    rewrites: tuple[Rewrite, ...] = ()
    dialect: str = BTCPP
    lexical: str = "exact"

    @property
    def runnable(self) -> bool:
        return self.expanded is not None and not has_blocking(self.diagnostics)

    @property
    def failure_class(self) -> str | None:
        """Class of the most fundamental blocking error (``None`` when runnable)."""
        if self.runnable:
            return None
        return first_class(self.diagnostics, blocking_only=True) or "not_btcpp"

    @property
    def error_class(self) -> str | None:
        """Class of the most fundamental error, blocking or not (e.g. ``unknown_primitive`` of a runnable
        thesis tree whose ``<Action ID>`` is unknown)."""
        return first_class(self.diagnostics)

    def codes(self) -> tuple[str, ...]:
        return tuple(d.code for d in self.diagnostics)
