"""Step 3: judge a parsed document as a BehaviorTree.CPP program, expand its SubTrees, canonicalise leaves.

Why: a verdict needs to know not only *whether* a tree is broken but *how* (a stable failure class), and
the compiler needs one self-contained tree (no SubTrees, canonical leaf names and parameters).

Two dialects (the executor being modelled):

* ``"btcpp"``: BehaviorTree.CPP v4 (docs/btcpp-semantics.md §2; ``src/xml_parsing.cpp`` of 4.10): the
  ``verifyXML`` checks over EVERY ``<BehaviorTree>`` (registered node types, ID presence, child counts,
  the ReactiveSequence child rule), main-tree selection of §2.1, and only on the instantiated trees the
  build-time checks (ports, ``ID`` on a compact element, typed literals as BT.CPP's ``convertFromString``:
  ``num_attempts="abc"`` and ``msec="-5"`` rejected, ``"1.5"`` accepted) plus what BT.CPP checks at the
  first tick (required ports, IfThenElse/WhileDoElse child counts) and what the interpreter does not
  model (blackboard/script nodes and attributes). SubTree remapping per ``bt_compile.subtree``. Every
  error is blocking. The registered world leaves are the library's primitives and conditions (with
  ``lexical="lenient"`` also their variants). tests/bt_compile/test_validate.py checks this dialect differentially
  against BT.CPP 4.8.2 itself (behaviortreepy): whatever BT.CPP refuses to build is never runnable here.
* ``"thesis_executor"``: the thesis' Python executor (docs/omnigibson-semantics.md §d): ``main_tree_to_execute``
  defaults to ``MainTree`` (an explicitly named tree), only the first child element is used, the factory
  accepts Sequence, Fallback, Parallel, RetryUntilSuccessful, Timeout, Action, SubTree and the 15 core
  primitive tags; every other tag (Inverter/ForceSuccess/ForceFailure included: their construction raises)
  fails the whole parse, and so do non-numeric ``num_attempts``/``timeout_sec``/``success_threshold``
  (``int()``/``float()`` raise). Children of leaves are never built. SubTree ``{param}`` substitution as
  the executor does it (always falls through to the enclosing SubTree's parameters). Errors that the
  executor meets only at tick time (unknown ``<Action ID>``, missing ``obj``, unresolved object) are
  reported as non-blocking errors: the tree is runnable and the leaf fails when ticked.
  The expanded tree is rewritten into BT.CPP nodes with the executor's behaviour when actions complete
  synchronously (Timeout -> its child, Parallel -> ParallelAll / Sequence of ForceSuccess, empty
  controls -> AlwaysSuccess/AlwaysFailure). Elements in an XML namespace fail (xml.etree sees
  ``{uri}tag``). Its reference is the recorded verdicts: the trees it declares unrunnable are exactly the
  60 recorded ``ticks == 0`` parse failures (tests/bt_compile/test_thesis_outputs.py).

Lexical canonicalisation (``bt_compile.library``): synonyms (``GRAB`` -> GRASP), solitary variants,
case variants and two-parameter placements (``<PUT_IN obj="bottle" dest="fridge"/>`` -> ``PLACE_INSIDE
obj="fridge"``) are each reported as a ``lexical_rewrite`` info and a ``Rewrite``; with ``lexical="exact"``
(the omnigibson profile's default: the thesis executor knew no synonyms, so ``SET_ON`` failed at tick)
they are not applied, with ``"lenient"`` they are. The bridge's own parameter rules are always applied
to the expanded leaves: ``target`` stands for a missing ``obj``, ignored attributes are dropped, ports
are ordered ``obj`` then ``dest``.

Diagnostic codes: see the table in ``bt_compile.diagnostics`` (re-exported here as ``Diagnostic``).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Iterable, Sequence

from . import ast, library, nodes
from .diagnostics import (CODE_CLASS, Diagnostic, ERROR, INFO, WARNING, first_class, has_blocking,
                          has_errors)
from .library import Rewrite
from .subtree import ROOT, Scope, child_scope, is_ref

__all__ = ["Diagnostic", "Limits", "Validation", "validate", "CODE_CLASS", "DIALECTS", "LEXICAL"]

DIALECTS = ("btcpp", "thesis_executor")
LEXICAL = ("exact", "lenient")
BTCPP, THESIS = DIALECTS

#: Tag -> behaviour of the thesis executor's factory.
_THESIS_CONTROL = ("Sequence", "Fallback", "Parallel")
_THESIS_DECORATOR = ("RetryUntilSuccessful", "Timeout")
_THESIS_RAISING = ("ForceSuccess", "ForceFailure", "Inverter")
_UPPER_NAME = re.compile(r"^[A-Z][A-Z0-9_]*$")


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


class _Ctx:
    """Mutable accumulator of one validate() call (kept private; the result is immutable)."""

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


# ----------------------------------------------------------------------------------------------------
# registered names (btcpp dialect)

def _leaf_canonical(name: str, ctx: _Ctx) -> tuple[str | None, Rewrite | None]:
    """(registered canonical name or None, rewrite found) of a leaf name under ``ctx.lexical``."""
    rw = library.canonicalize(name)
    if rw is None:
        return None, None
    if rw.kind == library.EXACT:
        return rw.canonical, None
    return (rw.canonical if ctx.lexical == "lenient" else None), rw


def _type_name(n: ast.Node) -> str:
    return n.id if n.tag in nodes.EXPLICIT_TAGS else n.tag


# ----------------------------------------------------------------------------------------------------
# structural checks of BT.CPP (every tree)

def _check_structure_btcpp(n: ast.Node, ctx: _Ctx) -> None:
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
        name = _type_name(n)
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
        canon, rw = _leaf_canonical(name, ctx)
        if canon is not None:
            if kids:
                ctx.err("child_count", f"leaf {name} must not have any child", n.line)
            continue
        hint = f" (the {rw.kind} of {rw.canonical}; lexical='lenient' accepts it)" if rw else ""
        if kids or n.tag in ("Control", "Decorator") or not (_UPPER_NAME.match(name) or rw):
            ctx.err("unknown_node", f"node not recognized: {name}{hint}", n.line)
        else:
            ctx.err("unknown_leaf", f"node not recognized: {name}{hint}", n.line)


def _check_reactive_sequence(n: ast.Node, ctx: _Ctx) -> None:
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


# ----------------------------------------------------------------------------------------------------
# typed literals

_INT32 = 2 ** 31


def _btcpp_literal_ok(ptype: str, v: str) -> bool:
    """BT.CPP ``convertFromString`` at build time, as observed with behaviortreepy (BT.CPP 4.8.2): an
    ASCII-digit prefix with optional '-' (no leading space or '+'; the rest is ignored, so "1.5" passes),
    int32 range for int, [0, 2**32) for unsigned ("-0" passes, "-5" does not); bool: 0/1/true/false in
    three capitalisations; NodeStatus names."""
    if ptype in ("int", "unsigned"):
        m = re.match(r"-?[0-9]+", v)
        if not m:
            return False
        x = int(m.group(0))
        return (-_INT32 <= x < _INT32) if ptype == "int" else 0 <= x < 2 ** 32
    if ptype == "bool":
        return v in ("0", "1", "true", "TRUE", "True", "false", "FALSE", "False")
    if ptype == "status":
        return v in ("IDLE", "RUNNING", "SUCCESS", "FAILURE", "SKIPPED")
    return True


def _btcpp_canonical_literal(ptype: str, v: str) -> str:
    """The value BT.CPP's conversion yields, written canonically ("1.5" -> "1", "0x10" -> "0", "True" ->
    "true"), so that the compiler reads exactly what BT.CPP would."""
    if ptype in ("int", "unsigned"):
        return str(int(re.match(r"-?[0-9]+", v).group(0)))
    if ptype == "bool":
        return "true" if v in ("1", "true", "TRUE", "True") else "false"
    return v


def _py_int(v: str) -> int | None:
    try:
        return int(v)
    except (ValueError, TypeError):
        return None


def _py_float(v: str) -> float | None:
    try:
        return float(v)
    except (ValueError, TypeError, OverflowError):
        return None


#: Parameters the thesis executor converts when it builds the node: tag -> (attribute, Python conversion).
_THESIS_PARAM = {"RetryUntilSuccessful": ("num_attempts", _py_int), "Timeout": ("timeout_sec", _py_float),
                 "Parallel": ("success_threshold", _py_int)}


# ----------------------------------------------------------------------------------------------------
# expansion + per-node checks of instantiated trees

def _leaf_attrs(n: ast.Node) -> list[tuple[str, str]]:
    """Port-like attributes: not ``name``/``ID`` and not starting with ``_`` (BT.CPP ignores those)."""
    return [(k, v) for k, v in n.attrs if k not in ("name", "ID") and not k.startswith("_")]


def _expand(n: ast.Node, scope: Scope, stack: tuple[str, ...], ctx: _Ctx, depth: int) -> ast.Node | None:
    """The expanded copy of ``n`` in ``scope`` (``None`` when it cannot be built)."""
    if ctx.aborted:
        return None
    ctx.count += 1
    if ctx.count > ctx.limits.max_nodes:
        ctx.err("too_many_nodes", f"more than {ctx.limits.max_nodes} nodes after SubTree expansion", n.line,
                blocking=True)
        ctx.aborted = True
        return None
    if depth > ctx.limits.max_depth:
        ctx.err("too_deep", f"deeper than {ctx.limits.max_depth} levels after SubTree expansion", n.line,
                blocking=True)
        ctx.aborted = True
        return None
    if ctx.dialect == THESIS:
        return _expand_thesis(n, scope, stack, ctx, depth)
    return _expand_btcpp(n, scope, stack, ctx, depth)


def _subtree_scope(n: ast.Node, scope: Scope, ctx: _Ctx) -> Scope:
    """Child scope of a ``<SubTree>`` instance (``bt_compile.subtree``), diagnostics into ``ctx``."""
    child, diags = child_scope(n, scope, dialect=ctx.dialect, model=ctx.models.get(n.id))
    for d in diags:
        ctx.err(d.code, d.message, d.line)
    return child


def _inline_subtree(n: ast.Node, scope: Scope, stack: tuple[str, ...], ctx: _Ctx, depth: int):
    tid = n.id if (n.id or ctx.dialect == BTCPP) else "SubTree"  # thesis: elem.get('ID', tag)
    if tid in stack:
        ctx.err("subtree_recursion", "recursive behavior tree cycle: " + " -> ".join(stack + (tid,)), n.line,
                blocking=True)
        return None
    tree = ctx.trees.get(tid)
    if tree is None:
        ctx.err("subtree_not_found", f"SubTree {tid!r} is not defined", n.line, blocking=True)
        return None
    if ctx.dialect == THESIS:
        if not tree.nodes:
            ctx.err("tree_child_count", f"tree {tid!r} has no child element", tree.line, blocking=True)
            return None
        if len(tree.nodes) > 1:
            ctx.warn("ignored_children", f"tree {tid!r}: only its first child is used", tree.line)
        inner = tree.nodes[0]
    else:
        if tree.root is None:  # reported by the structural pass
            return None
        inner = tree.root
    child_scope = _subtree_scope(n, scope, ctx)
    return _expand(inner, child_scope, stack + (tid,), ctx, depth)


def _expand_children(n, scope, stack, ctx, depth):
    out = []
    ok = True
    for c in n.children:
        e = _expand(c, scope, stack, ctx, depth + 1)
        if e is None:
            ok = False
        else:
            out.append(e)
    return tuple(out), ok


def _instance_checks_btcpp(n: ast.Node, bt, ctx: _Ctx) -> None:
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


def _expand_btcpp(n, scope, stack, ctx, depth):
    if n.tag in nodes.EXPLICIT_TAGS and not n.id:
        return None  # missing_id reported structurally
    if n.tag == "SubTree":
        _instance_checks_btcpp(n, None, ctx)
        return _inline_subtree(n, scope, stack, ctx, depth)
    name = _type_name(n)
    bt = nodes.BUILTINS.get(name)
    _instance_checks_btcpp(n, bt, ctx)
    if bt is not None:
        attrs = _builtin_attrs(n, bt, scope, ctx)
        kids, ok = _expand_children(n, scope, stack, ctx, depth)
        if not ok or bt.kind is None:
            return None
        return ast.Node(tag=n.tag, id=name, attrs=attrs, children=kids, line=n.line)
    canon, rw = _leaf_canonical(name, ctx)
    if canon is None:
        if rw is not None:
            ctx.rewrites.append(rw)
            ctx.info("lexical_rewrite", f"{name} is the {rw.kind} variant of {rw.canonical} (not applied: "
                     "lexical='exact')", n.line)
        return None  # unknown_leaf / unknown_node / v3_node reported structurally
    return _leaf(n, name, scope, ctx)


def _builtin_attrs(n, bt, scope, ctx):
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
        elif not _btcpp_literal_ok(p.type, rv):
            ctx.err("bad_parameter_value", f"{bt.name} port [{k}]={rv!r} can not be converted to {p.type}",
                    n.line)
        else:
            rv = _btcpp_canonical_literal(p.type, rv)
        out.append((k, rv))
    for p in bt.ports:
        if p.default is None and n.attr(p.name) is None and p.type not in ("script",) and not bt.blackboard:
            ctx.err("missing_parameter", f"{bt.name} needs port [{p.name}] (BT.CPP throws 'Missing parameter' "
                    "at its first tick)", n.line)
    return tuple(out)


def name_is_parallel(bt) -> bool:
    return bt.name in ("Parallel", "ParallelAll")


def _leaf(n: ast.Node, written: str, scope: Scope, ctx: _Ctx) -> ast.Node:
    """Checks and canonical form of a world leaf (primitive / condition / unknown)."""
    canon = _leaf_name(n, written, ctx)
    resolved = [(k, scope.resolve(v)) for k, v in _leaf_attrs(n)]
    keep = (("name", n.attr("name")),) if n.attr("name") is not None else ()
    if canon is None:
        if ctx.dialect == THESIS:
            ctx.err("unknown_leaf", f"unknown primitive {written!r}: the action fails when ticked", n.line)
        # btcpp: already reported by the structural pass
        return ast.Node(tag="Action", id=written, attrs=keep + tuple(resolved), line=n.line)
    if ctx.dialect == THESIS and library.is_condition(canon):
        ctx.err("unknown_leaf", f"{canon} is a condition, not a primitive of the thesis bridge: the action "
                "fails when ticked", n.line)
    if ctx.allowed is not None and canon not in ctx.allowed:
        ctx.err("primitive_not_allowed", f"{canon} is not in the task's allowed set", n.line)
    resolved = _two_param(n, written, canon, resolved, ctx)
    ports = _leaf_ports(n, canon, resolved, ctx)
    _check_values(n, canon, ports, ctx)
    tag = n.tag if n.tag in nodes.EXPLICIT_TAGS else canon
    return ast.Node(tag=tag, id=canon, attrs=keep + tuple(ports), line=n.line)


def _leaf_name(n: ast.Node, written: str, ctx: _Ctx) -> str | None:
    """The canonical name the leaf runs as (``None``: unknown here), reporting lexical variants."""
    rw = library.canonicalize(written)
    if rw is None:
        return None
    if rw.kind == library.EXACT:
        return rw.canonical
    ctx.rewrites.append(rw)
    applied = ctx.lexical == "lenient"
    ctx.info("lexical_rewrite", f"{written} is the {rw.kind} variant of {rw.canonical}"
             + ("" if applied else " (not applied: lexical='exact')"), n.line)
    return rw.canonical if applied else None


def _two_param(n, written, canon, resolved, ctx):
    """Report (and with lexical='lenient' apply) a two-parameter placement form."""
    tp = library.two_param_rewrite(canon, tuple(resolved), written)
    if tp is None:
        return resolved
    ctx.rewrites.append(tp)
    applied = ctx.lexical == "lenient"
    ctx.info("lexical_rewrite", f"{written}({', '.join(f'{k}={v}' for k, v in resolved)}) is the two-parameter "
             f"form of {canon}(obj={tp.params[0][1]})" + ("" if applied else " (not applied: lexical='exact')"),
             n.line)
    return list(tp.params) if applied else resolved


def _leaf_ports(n, canon, resolved, ctx) -> list[tuple[str, str]]:
    """The leaf's parameters in canonical order (``obj``, ``dest``) after the bridge's fallbacks
    (``target`` for ``obj``; ``dest`` alone for a PLACE_* target); missing/unexpected ones reported."""
    spec = library.params(canon)
    given = dict(resolved)
    for k, _v in resolved:
        if k not in spec.accepted:
            if ctx.dialect == THESIS:
                ctx.warn("unexpected_parameter", f"{canon} ignores attribute [{k}]", n.line)
            else:
                ctx.err("unexpected_parameter", f"{canon} has no parameter [{k}]", n.line)
    alias = dict(spec.aliases)
    found: dict[str, str] = {}
    for p in spec.required + spec.optional:
        v = given.get(p)
        if v is None:
            v = next((given[a] for a, target in alias.items() if target == p and a in given), None)
        if v is not None:
            found[p] = v
    if canon in library.PLACE_PRIMITIVES and "obj" not in found and "dest" in found:
        found = {"obj": found["dest"]}  # the bridge reads a PLACE_* target from ``dest`` as well
    for p in spec.required:
        if p not in found:
            ctx.err("missing_parameter", f"{canon} needs parameter [{p}]", n.line)
    return [(p, found[p]) for p in spec.required + spec.optional if p in found]


def _check_values(n, canon, ports, ctx) -> None:
    """Empty values, unresolved blackboard references, objects not in the scene."""
    for p, v in ports:
        if not v.strip():
            ctx.err("empty_parameter", f"{canon} parameter [{p}] is empty", n.line)
        elif is_ref(v):
            if ctx.dialect == THESIS:
                ctx.err("blackboard_unsupported", f"{canon} {p}={v!r} is an unsubstituted blackboard reference; "
                        "the action fails when ticked", n.line)
            else:
                ctx.err("blackboard_unsupported", f"{canon} {p}={v!r} reads the blackboard, which the "
                        "interpreter does not model yet", n.line)
        elif ctx.scene is not None and v.strip() not in ctx.scene:
            ctx.err("unknown_object", f"{canon} {p}={v!r} is not an object of the scene", n.line)


def _thesis_param(n: ast.Node, key: str, conv, ctx: _Ctx):
    """The executor's ``int(params.get(key, default))`` / ``float(...)`` on the RAW attribute."""
    raw = n.attr(key)
    if raw is None:
        return None, True
    val = conv(raw)
    if val is None:
        fn = "int" if conv is _py_int else "float"
        ctx.err("bad_parameter_value", f"{n.tag} {key}={raw!r}: {fn}() raises, so the executor's parse fails",
                n.line, blocking=True)
        return None, False
    return val, True


def _expand_thesis(n, scope, stack, ctx, depth):
    tag = n.tag
    if tag == "SubTree":
        if n.children:
            ctx.warn("ignored_leaf_children", "children of <SubTree> are never built", n.line)
        return _inline_subtree(n, scope, stack, ctx, depth)
    if tag == "Action" or tag in nodes.THESIS_EXECUTOR_COMPACT:
        if n.children:
            ctx.warn("ignored_leaf_children", f"children of <{tag}> are never built by the executor", n.line)
        written = (n.id or "Action") if tag == "Action" else tag
        for k, _v in n.attrs:
            if k in nodes.SCRIPT_ATTRS:
                ctx.warn("blackboard_unsupported", f"{k} is ignored by the thesis executor", n.line)
        return _leaf(n, written, scope, ctx)
    if tag in _THESIS_RAISING:
        ctx.err("unsupported_node", f"<{tag}>: the thesis executor's factory raises when building it",
                n.line, blocking=True)
        return None
    if tag not in _THESIS_CONTROL + _THESIS_DECORATOR:
        hint = ""
        if tag in nodes.V3_NAMES:
            hint = f" (v3 name; v4: {nodes.V3_NAMES[tag]})"
        ctx.err("unsupported_node", f"unknown node type <{tag}> for the thesis executor{hint}", n.line,
                blocking=True)
        return None
    value, ok = None, True
    if tag in _THESIS_PARAM:
        key, conv = _THESIS_PARAM[tag]
        value, ok = _thesis_param(n, key, conv, ctx)
    kids, kids_ok = _expand_children(n, scope, stack, ctx, depth)
    if not (ok and kids_ok):
        return None
    keep = (("name", n.attr("name")),) if n.attr("name") is not None else ()
    return _thesis_equivalent(tag, value, kids, keep, n.line, ctx)


def _thesis_equivalent(tag, value, kids, keep, line, ctx) -> ast.Node:
    """The BT.CPP node(s) behaving like the thesis executor's ``tag`` when every action completes
    synchronously (its actions block the simulator), with ``value`` its converted parameter."""
    if tag in ("Sequence", "Fallback"):
        if not kids:
            ctx.warn("child_count", f"<{tag}> without children: the executor returns "
                     f"{'SUCCESS' if tag == 'Sequence' else 'FAILURE'}", line)
            return _always(tag == "Sequence", line)
        return ast.Node(tag=tag, id=tag, attrs=keep, children=kids, line=line)
    if tag in _THESIS_DECORATOR:
        if not kids:
            ctx.warn("child_count", f"<{tag}> without a child: the executor returns FAILURE", line)
            return _always(False, line)
        if len(kids) > 1:
            ctx.warn("ignored_children", f"<{tag}>: only the first child is ticked", line)
        if tag == "Timeout":
            if value is not None and not (value > 0 or value != value):
                ctx.warn("bad_parameter_value", f"Timeout timeout_sec={value}: fires before the child is ticked",
                         line)
                return _always(False, line)
            return kids[0]  # actions block, so the wall-clock check never fires: transparent
        n_att = value if value is not None and value > 0 else -1
        return ast.Node(tag=tag, id=tag, attrs=keep + (("num_attempts", str(n_att)),), children=kids[:1], line=line)
    # Parallel: ticks every child (actions block), then compares successes with the threshold
    forced = tuple(ast.Node(tag="ForceSuccess", id="ForceSuccess", children=(k,), line=k.line) for k in kids)
    if value is None or value <= 0:
        ctx.warn("thesis_parallel_threshold", "Parallel without success_threshold: the executor counts children "
                 "before they exist, so it always succeeds", line)
        return ast.Node(tag="Sequence", id="Sequence", attrs=keep, children=forced or (_always(True, line),),
                        line=line)
    if value > len(kids):
        return ast.Node(tag="Sequence", id="Sequence", attrs=keep, children=forced + (_always(False, line),),
                        line=line)
    return ast.Node(tag="ParallelAll", id="ParallelAll",
                    attrs=keep + (("max_failures", str(len(kids) - value + 1)),), children=kids, line=line)


def _always(success: bool, line: int) -> ast.Node:
    name = "AlwaysSuccess" if success else "AlwaysFailure"
    return ast.Node(tag=name, id=name, line=line)


# ----------------------------------------------------------------------------------------------------
# document level

def _select_main(doc: ast.Document, ctx: _Ctx) -> str | None:
    if ctx.dialect == THESIS:
        main = doc.main_tree_to_execute if doc.main_tree_to_execute is not None else "MainTree"
        if main not in ctx.trees:
            ctx.err("main_tree_not_found", f"main tree {main!r} not found (trees with an ID: "
                    f"{sorted(ctx.trees)[:8]})", doc.line, blocking=True)
            return None
        return main
    if doc.main_tree_to_execute is not None:
        main = doc.main_tree_to_execute
        if main not in ctx.trees:
            ctx.err("main_tree_not_found", f"can't find a tree with name: {main!r}", doc.line)
            return None
        return main
    if len(ctx.trees) == 1:
        return next(iter(ctx.trees))
    ctx.err("main_tree_ambiguous", "[main_tree_to_execute] was not specified correctly "
            f"({len(ctx.trees)} trees)", doc.line)
    return None


def _document_checks(doc: ast.Document, ctx: _Ctx) -> None:
    thesis = ctx.dialect == THESIS
    for line in doc.includes:
        if thesis:
            ctx.info("ignored_element", "<include> is ignored by the thesis executor", line)
        else:
            ctx.err("include_rejected", "<include> is not supported (no file access)", line)
    if doc.n_models > 1 and not thesis:
        ctx.err("duplicate_models", "only a single <TreeNodesModel> is supported", doc.line)
    for tag, line in doc.other_elements:
        ctx.info("ignored_element", f"<{tag}> under <root> is ignored", line)
    if thesis and doc.namespaced:
        ctx.err("unsupported_node", "elements in an XML namespace: the thesis executor's xml.etree sees "
                "'{uri}tag' names and rejects them", doc.namespaced[0], blocking=True)
    if not doc.trees:
        ctx.err("no_behavior_tree", "no <BehaviorTree> in <root>", doc.line, blocking=True)
        return
    seen: set[str] = set()
    for t in doc.trees:
        if t.explicit_id and t.id in seen:
            ctx.warn("duplicate_tree_id", f"tree {t.id!r} is defined twice; the last definition wins", t.line)
        seen.add(t.id)
        if thesis:
            continue
        if not t.explicit_id and doc.n_root_elements > 1:
            ctx.err("tree_id_missing", "<BehaviorTree> must have the attribute [ID] when <root> has several "
                    "elements", t.line)
        if t.id in nodes.BUILTINS or library.is_primitive(t.id) or library.is_condition(t.id):
            ctx.err("tree_id_is_node", f"tree ID {t.id!r} is the name of a registered node", t.line)
        if t.n_children != 1:
            ctx.err("tree_child_count", f"<BehaviorTree ID={t.id!r}> must have exactly 1 child (has "
                    f"{t.n_children})", t.line)
        else:
            _check_structure_btcpp(t.root, ctx)


def _dedupe(diags: Iterable[Diagnostic]) -> tuple[Diagnostic, ...]:
    seen, out = set(), []
    for d in diags:
        k = (d.code, d.message, d.line, d.severity, d.blocking)
        if k not in seen:
            seen.add(k)
            out.append(d)
    return tuple(out)


def _tree_depth(n: ast.Node) -> int:
    best, stack = 0, [(n, 1)]
    while stack:
        x, d = stack.pop()
        best = max(best, d)
        stack.extend((c, d + 1) for c in x.children)
    return best


def validate(doc: ast.Document | None, *, allowed: Iterable[str] | None = None,
             scene_objects: Sequence[str] | None = None, dialect: str = BTCPP, lexical: str = "exact",
             limits: Limits = Limits()) -> Validation:
    """Validate a parsed document, select and expand its main tree. Never raises.

    ``allowed``: the task's allowed primitives/conditions (names, ``"GRASP(obj)"`` spellings accepted);
    ``scene_objects``: object names the scene has (exact match; fuzzy resolution is the world's job);
    ``dialect``: ``"btcpp"`` or ``"thesis_executor"``; ``lexical``: ``"exact"`` or ``"lenient"``.
    """
    if dialect not in DIALECTS:
        dialect = BTCPP
    if lexical not in LEXICAL:
        lexical = "exact"
    try:
        ctx = _Ctx(doc, dialect, lexical, allowed, scene_objects, limits)
    except TypeError:  # allowed / scene_objects not iterable: treat as not given
        ctx = _Ctx(doc, dialect, lexical, None, None, limits)
        ctx.warn("unexpected_parameter", "validate(): allowed/scene_objects must be iterables of names; ignored")
    if doc is None:
        ctx.err("no_document", "no parsed document to validate", blocking=True)
        return Validation(False, _dedupe(ctx.diags), None, None, (), dialect, lexical)
    main = expanded = None
    try:
        _document_checks(doc, ctx)
        if doc.trees:
            main = _select_main(doc, ctx)
        if main is not None:
            tree = ctx.trees[main]
            if dialect == THESIS:
                if not tree.nodes:
                    ctx.err("tree_child_count", f"main tree {main!r} has no child element", tree.line,
                            blocking=True)
                else:
                    if len(tree.nodes) > 1:
                        ctx.warn("ignored_children", f"main tree {main!r} has {len(tree.nodes)} children; only "
                                 "the first is used", tree.line)
                    expanded = _expand(tree.nodes[0], ROOT, (main,), ctx, 1)
            elif tree.root is not None:
                expanded = _expand(tree.root, ROOT, (main,), ctx, 1)
        if expanded is not None and _tree_depth(expanded) > limits.max_depth:
            ctx.err("too_deep", f"deeper than {limits.max_depth} levels after SubTree expansion", blocking=True)
            expanded = None
    except RecursionError:
        ctx.err("too_deep", "tree too deep to validate", blocking=True)
        expanded = None
    except Exception as exc:  # a bug here must not stop a sweep; tests assert this never appears
        ctx.err("internal_error", f"{type(exc).__name__}: {exc}"[:300], blocking=True)
        expanded = None
    diags = _dedupe(ctx.diags)
    if any(d.code in ("too_many_nodes", "too_deep") for d in diags):
        expanded = None
    return Validation(not has_errors(diags), diags, main, expanded, tuple(dict.fromkeys(ctx.rewrites)),
                      dialect, lexical)
