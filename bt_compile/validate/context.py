"""The mutable accumulator of one validate() call: the document's trees and models, the options, and the
diagnostics and rewrites found so far (the result, :class:`~bt_compile.validate.result.Validation`, is
immutable)."""
from __future__ import annotations

from .. import library
from ..diagnostics import Diagnostic, ERROR, INFO, WARNING
from ..library import Rewrite
from .result import BTCPP, THESIS


class Ctx:
    """Mutable accumulator of one validate() call (internal to bt_compile.validate; the result is immutable)."""

    def __init__(self, doc, dialect, lexical, allowed, scene_objects, limits):
        self.doc = doc
        self.dialect = dialect
        self.lexical = lexical
        self.allowed = None if allowed is None else frozenset(library.normalize_allowed(allowed))
        self.scene = None if scene_objects is None else frozenset(str(s).strip() for s in scene_objects)
        self.limits = limits
        self.diags: list[Diagnostic] = []
        self.rewrites: list[Rewrite] = []
        self.count = 0
        self.aborted = False
        self.models = {m.id: m for m in doc.models} if doc is not None else {}
        if doc is not None and dialect == THESIS:
            self.trees = {t.id: t for t in doc.trees if t.explicit_id and t.id}
        elif doc is not None:
            self.trees = {t.id: t for t in doc.trees}
        else:
            self.trees = {}

    # blocking is decided by dialect: BT.CPP rejects at build time; the thesis executor only where it raises
    def err(self, code, msg, line=0, blocking=None):
        if blocking is None:
            blocking = self.dialect == BTCPP
        self.diags.append(Diagnostic(code, msg, int(line or 0), ERROR, bool(blocking)))

    def warn(self, code, msg, line=0):
        self.diags.append(Diagnostic(code, msg, int(line or 0), WARNING, False))

    def info(self, code, msg, line=0):
        self.diags.append(Diagnostic(code, msg, int(line or 0), INFO, False))
