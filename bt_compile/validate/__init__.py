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

from typing import Iterable, Sequence

from .. import ast
from ..diagnostics import CODE_CLASS, Diagnostic, has_errors
from ..subtree import ROOT
from .context import Ctx
from .document import dedupe, document_checks, select_main, tree_depth
from .expansion import expand
from .result import BTCPP, DIALECTS, LEXICAL, THESIS, Limits, Validation

__all__ = ["Diagnostic", "Limits", "Validation", "validate", "CODE_CLASS", "DIALECTS", "LEXICAL"]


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
        ctx = Ctx(doc, dialect, lexical, allowed, scene_objects, limits)
    except TypeError:  # allowed / scene_objects not iterable: treat as not given
        ctx = Ctx(doc, dialect, lexical, None, None, limits)
        ctx.warn("unexpected_parameter", "validate(): allowed/scene_objects must be iterables of names; ignored")
    if doc is None:
        ctx.err("no_document", "no parsed document to validate", blocking=True)
        return Validation(False, dedupe(ctx.diags), None, None, (), dialect, lexical)
    main = expanded = None
    try:
        document_checks(doc, ctx)
        if doc.trees:
            main = select_main(doc, ctx)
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
                    expanded = expand(tree.nodes[0], ROOT, (main,), ctx, 1)
            elif tree.root is not None:
                expanded = expand(tree.root, ROOT, (main,), ctx, 1)
        if expanded is not None and tree_depth(expanded) > limits.max_depth:
            ctx.err("too_deep", f"deeper than {limits.max_depth} levels after SubTree expansion", blocking=True)
            expanded = None
    except RecursionError:
        ctx.err("too_deep", "tree too deep to validate", blocking=True)
        expanded = None
    except Exception as exc:  # a bug here must not stop a sweep; tests assert this never appears
        ctx.err("internal_error", f"{type(exc).__name__}: {exc}"[:300], blocking=True)
        expanded = None
    diags = dedupe(ctx.diags)
    if any(d.code in ("too_many_nodes", "too_deep") for d in diags):
        expanded = None
    return Validation(not has_errors(diags), diags, main, expanded, tuple(dict.fromkeys(ctx.rewrites)),
                      dialect, lexical)
