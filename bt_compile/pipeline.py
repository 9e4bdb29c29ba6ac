"""One call from a model's raw text (or an XML string) to a compiled ``TickProgram`` or a classified verdict.

Why: bench, replay and the sweep must all turn model output into programs the same way, and every failure
must end as one stable failure class (docs/architecture.md), never as an exception.

``compile_output`` = extract (``bt_compile.extract``) -> parse -> validate -> ``program.compile_tree``.
``Compiled.runnable`` says whether the modelled executor would run the tree; ``failure_class`` is the class
of the blocking problem when it would not (``None`` when runnable). ``error_class`` is the class of the
most fundamental error even when the tree runs (in the thesis executor dialect an unknown ``<Action ID>``
compiles to a leaf with ``UNKNOWN_LEAF`` that fails when ticked: runnable, ``error_class ==
"unknown_primitive"``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Iterable, Sequence

from . import ast, library, nodes
from . import program as program_mod
from .diagnostics import Diagnostic, error, first_class
from .extract import Extraction, extract
from .parse import ParseResult, parse
from .validate import Limits, Validation, validate


@dataclass(frozen=True)
class Compiled:
    """Everything the front end learned about one model output.

    ``xml``: the string that was parsed. ``program``: the TickProgram (``None`` unless runnable and
    compiled). ``failure_class``: stable class of the blocking failure (``None`` when runnable).
    ``diagnostics``: extraction + parse + validation (+ compilation) diagnostics in that order.
    """

    xml: str | None
    extraction: Extraction
    validation: Validation | None
    program: Any | None
    failure_class: str | None
    diagnostics: tuple[Diagnostic, ...] = field(default=())
    parse_result: ParseResult | None = None
    info: Any | None = None  # program.ProgramInfo when compiled

    @property
    def runnable(self) -> bool:
        return self.program is not None

    @property
    def has_diagnostics(self) -> bool:
        """Any error at all, blocking or not."""
        return any(d.severity == "error" for d in self.diagnostics)

    @property
    def error_class(self) -> str | None:
        return first_class(self.diagnostics)

    @property
    def expanded(self) -> ast.Node | None:
        return self.validation.expanded if self.validation is not None else None


def make_resolve_leaf(lexical: str = "exact", dialect: str = "btcpp") -> Callable[[ast.Node], tuple[int, int]]:
    """``resolve_leaf(node) -> (Kind, leaf_id)`` for world leaves: primitives -> ACTION, conditions ->
    CONDITION, anything else -> ACTION with ``UNKNOWN_LEAF`` (it fails when ticked). In the thesis executor
    dialect a condition name can only appear as ``<Action ID="IS_OPEN">``, which the bridge does not know:
    ACTION with ``UNKNOWN_LEAF``."""

    def resolve_leaf(node: ast.Node) -> tuple[int, int]:
        lid = library.leaf_id(node.id, lexical)
        if lid >= library.CONDITION_BASE:
            if dialect == "thesis_executor":
                return nodes.Kind.ACTION, library.UNKNOWN_LEAF
            return nodes.Kind.CONDITION, lid
        return nodes.Kind.ACTION, lid

    return resolve_leaf


def compile_output(text_or_xml: Any, *, allowed: Iterable[str] | None = None,
                   scene_objects: Sequence[str] | None = None, dialect: str = "btcpp", lexical: str = "exact",
                   extraction: str = "thesis", resolve_arg: Callable[[str, str], int] | None = None,
                   bucket: int | None = None, limits: Limits = Limits(), compile_program: bool = True
                   ) -> Compiled:
    """Raw model text (or XML) -> ``Compiled``. Never raises.

    ``extraction``: ``"thesis"`` / ``"lenient"`` (see ``bt_compile.extract``), or ``"none"`` to parse the
    input as XML directly. ``resolve_arg(attr_name, value) -> int`` maps leaf arguments to object ids (the
    world's name resolution; default: every argument absent). ``compile_program=False`` stops after
    validation (no JAX import).
    """
    if extraction == "none":
        raw = text_or_xml if isinstance(text_or_xml, str) else (
            bytes(text_or_xml).decode("utf-8", "replace") if isinstance(text_or_xml, (bytes, bytearray)) else
            ("" if text_or_xml is None else str(text_or_xml)))
        ex = Extraction(raw if raw.strip() else None, None, None, () if raw.strip() else
                        (error("no_xml", "empty input"),))
    else:
        ex = extract(text_or_xml, mode="lenient" if extraction == "lenient" else "thesis")
    diags = list(ex.diagnostics)
    if ex.xml is None or any(d.code == "no_xml" and d.severity == "error" for d in ex.diagnostics):
        return Compiled(ex.xml, ex, None, None, "no_xml", tuple(diags))
    pr = parse(ex.xml)
    diags.extend(pr.diagnostics)
    val = validate(pr.doc, allowed=allowed, scene_objects=scene_objects, dialect=dialect, lexical=lexical,
                   limits=limits) if pr.doc is not None else None
    if val is None:
        return Compiled(ex.xml, ex, None, None, first_class(diags) or "malformed_xml", tuple(diags), pr)
    diags.extend(val.diagnostics)
    if not val.runnable:
        return Compiled(ex.xml, ex, val, None, val.failure_class, tuple(diags), pr)
    if not compile_program:
        return Compiled(ex.xml, ex, val, None, None, tuple(diags), pr)
    kwargs = {"resolve_leaf": make_resolve_leaf(lexical, val.dialect), "bucket": bucket}
    if resolve_arg is not None:
        kwargs["resolve_arg"] = resolve_arg
    try:
        prog, info = program_mod.compile_with_info(val.expanded, **kwargs)
    except Exception as exc:  # CompileError carries a stable class in .code
        code = getattr(exc, "code", None)
        klass = code if code in ("unsupported_node", "bad_parameters", "too_large", "not_btcpp") else "not_btcpp"
        diags.append(Diagnostic("compile_failed", f"{type(exc).__name__}: {exc}"[:300],
                                int(getattr(exc, "line", 0) or 0), "error", True))
        return Compiled(ex.xml, ex, val, None, klass, tuple(diags), pr)
    return Compiled(ex.xml, ex, val, prog, None, tuple(diags), pr, info)
