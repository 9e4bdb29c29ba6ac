"""Classified diagnostics of the bt_compile front end (extract -> parse -> validate).

Why: bad model output is normal input. Every problem becomes a ``Diagnostic`` with a STABLE ``code``
(bench, reports and tests key on it) instead of an exception. Each code has one failure class (the
stable classes of docs/architecture.md) that the pipeline turns into a verdict.

Codes (stable; add, never rename). "class" is the failure class an *error* of that code implies.

| code | stage | class | meaning |
|---|---|---|---|
| ``no_xml`` | extract/parse | no_xml | no ``<root`` (thesis) / no XML element at all; or empty input |
| ``no_root_block`` | extract | - | no complete ``<root ...</root>`` block: the whole text is passed on (thesis rule) |
| ``fences_removed`` | extract | - | markdown code fences were stripped (info) |
| ``state_analysis_cut`` | extract | - | text before the last "State Analysis:" dropped (local-model server rule, info) |
| ``several_root_blocks`` | extract | - | more than one ``<root`` block; the last one was taken (info) |
| ``lenient_recovered`` | extract | - | lenient mode wrapped a bare ``<BehaviorTree>`` / control node into ``<root>`` (warning) |
| ``scene_analysis_missing`` | extract | - | no ``scene_analysis:`` block (info) |
| ``scene_analysis_invalid`` | extract | - | the block is not a YAML mapping (warning) |
| ``input_too_large`` | parse | too_large | XML text over the size bound |
| ``malformed_xml`` | parse | malformed_xml | not well-formed XML (message and line from the XML parser) |
| ``dtd_rejected`` | parse | malformed_xml | a DOCTYPE / entity declarations (never expanded) |
| ``xml_too_deep`` | parse | too_large | element nesting deeper than the bound |
| ``not_root`` | parse | not_btcpp | document element is not ``<root>`` (BT.CPP and the thesis executor require it) |
| ``btcpp_format_missing`` | parse | - | no ``BTCPP_format`` attribute (BT.CPP warns; info) |
| ``btcpp_format_v3`` | parse | - | ``BTCPP_format`` other than "4" (accepted, never checked by BT.CPP; warning) |
| ``include_rejected`` | parse | unsupported_node | ``<include>``: no file access |
| ``duplicate_models`` | parse | not_btcpp | more than one ``<TreeNodesModel>`` |
| ``ignored_element`` | parse | - | an unknown child of ``<root>`` (ignored by BT.CPP; info) |
| ``text_content`` | parse | - | text inside an element (ignored by BT.CPP and the thesis executor; warning) |
| ``no_document`` | validate | malformed_xml | nothing parsed to validate |
| ``no_behavior_tree`` | validate | not_btcpp | no ``<BehaviorTree>`` |
| ``tree_child_count`` | validate | not_btcpp | a ``<BehaviorTree>`` without exactly one child element |
| ``tree_id_missing`` | validate | not_btcpp | ``<BehaviorTree>`` without ID where BT.CPP needs one (``<root>`` has several elements) |
| ``tree_id_is_node`` | validate | not_btcpp | a tree ID equal to a registered node name |
| ``duplicate_tree_id`` | validate | - | two trees with one ID: the last wins (warning) |
| ``main_tree_not_found`` | validate | not_btcpp | ``main_tree_to_execute`` names no tree (thesis executor: default ``MainTree``) |
| ``main_tree_ambiguous`` | validate | not_btcpp | no ``main_tree_to_execute`` and not exactly one tree |
| ``ignored_children`` | validate | - | thesis executor: tree children after the first are ignored (warning) |
| ``missing_id`` | validate | not_btcpp | ``<Action/Condition/Control/Decorator/SubTree>`` without ``ID`` |
| ``id_on_compact`` | validate | not_btcpp | an ``ID`` attribute on a compact element (``<GRASP ID=...>``) |
| ``v3_node`` | validate | unsupported_node | a BT.CPP v3 / misspelled node name; message names the v4 replacement |
| ``unknown_node`` | validate | unsupported_node | an unregistered control/decorator (or unknown tag with children) |
| ``unsupported_node`` | validate | unsupported_node | thesis executor: a tag its factory rejects (ReactiveSequence, Inverter, Condition...) |
| ``blackboard_unsupported`` | validate | unsupported_node | blackboard/script node, ``_skipIf``-style attribute, or an unresolved ``{key}`` |
| ``unknown_leaf`` | validate | unknown_primitive | a leaf that is no primitive/condition (thesis executor: fails at tick) |
| ``primitive_not_allowed`` | validate | unknown_primitive | a primitive outside the task's allowed set |
| ``lexical_rewrite`` | validate | - | a synonym/solitary/case/two-parameter variant; applied only with ``lexical="lenient"`` (info) |
| ``missing_parameter`` | validate | bad_parameters | a required parameter/port is absent |
| ``unexpected_parameter`` | validate | bad_parameters | a parameter the node does not declare (thesis executor: ignored, warning) |
| ``bad_parameter_value`` | validate | bad_parameters | a literal that does not convert to the port type (``num_attempts="abc"``) |
| ``empty_parameter`` | validate | bad_parameters | an empty object parameter |
| ``unknown_object`` | validate | unknown_object | an object name not in the scene |
| ``child_count`` | validate | not_btcpp | decorator without exactly 1 child, control without children, leaf with children |
| ``reactive_sequence_child`` | validate | not_btcpp | BT.CPP rejects ``<Action ID>``/``<Condition ID>`` children of ReactiveSequence (it looks up element names) and more than one AsyncSequence child |
| ``child_count_tick`` | validate | not_btcpp | a count BT.CPP checks only at tick time (IfThenElse/WhileDoElse 2-3, SwitchN) |
| ``ignored_leaf_children`` | validate | - | thesis executor: children of an Action are never built (warning) |
| ``subtree_not_found`` | validate | not_btcpp | ``<SubTree ID>`` names no tree |
| ``subtree_recursion`` | validate | not_btcpp | a tree that includes itself directly or indirectly |
| ``subtree_missing_port`` | validate | bad_parameters | a TreeNodesModel port without default that is not remapped |
| ``thesis_parallel_threshold`` | validate | - | thesis executor: Parallel without ``success_threshold`` always succeeds (warning) |
| ``too_many_nodes`` | validate | too_large | more nodes than the bound after SubTree expansion |
| ``too_deep`` | validate | too_large | deeper than the bound after SubTree expansion |
| ``compile_failed`` | pipeline | (the compiler's) | ``program.compile_tree`` refused a validated tree |
| ``internal_error`` | validate | - | a bug in the validator, caught so a sweep goes on (blocking; tests assert it never occurs) |

``blocking`` says whether the diagnostic stops the tree from running (a parse failure of the executor
being modelled). In the thesis executor dialect e.g. ``unknown_leaf`` is an error but not blocking: the
leaf fails when ticked.
"""
from __future__ import annotations

from dataclasses import dataclass

ERROR, WARNING, INFO = "error", "warning", "info"

#: code -> failure class its errors imply (None: never a failure by itself).
CODE_CLASS: dict[str, str | None] = {
    "no_xml": "no_xml", "no_root_block": None, "fences_removed": None, "state_analysis_cut": None,
    "several_root_blocks": None, "lenient_recovered": None, "scene_analysis_missing": None,
    "scene_analysis_invalid": None,
    "input_too_large": "too_large", "malformed_xml": "malformed_xml", "dtd_rejected": "malformed_xml",
    "xml_too_deep": "too_large", "not_root": "not_btcpp", "btcpp_format_missing": None,
    "btcpp_format_v3": None, "include_rejected": "unsupported_node", "duplicate_models": "not_btcpp",
    "ignored_element": None, "text_content": None,
    "no_document": "malformed_xml", "no_behavior_tree": "not_btcpp", "tree_child_count": "not_btcpp",
    "tree_id_missing": "not_btcpp", "tree_id_is_node": "not_btcpp", "duplicate_tree_id": None,
    "main_tree_not_found": "not_btcpp", "main_tree_ambiguous": "not_btcpp", "ignored_children": None,
    "missing_id": "not_btcpp", "id_on_compact": "not_btcpp", "v3_node": "unsupported_node",
    "unknown_node": "unsupported_node", "unsupported_node": "unsupported_node",
    "blackboard_unsupported": "unsupported_node", "unknown_leaf": "unknown_primitive",
    "primitive_not_allowed": "unknown_primitive", "lexical_rewrite": None,
    "missing_parameter": "bad_parameters", "unexpected_parameter": "bad_parameters",
    "bad_parameter_value": "bad_parameters", "empty_parameter": "bad_parameters",
    "unknown_object": "unknown_object", "child_count": "not_btcpp", "child_count_tick": "not_btcpp",
    "reactive_sequence_child": "not_btcpp",
    "ignored_leaf_children": None, "subtree_not_found": "not_btcpp", "subtree_recursion": "not_btcpp",
    "subtree_missing_port": "bad_parameters", "thesis_parallel_threshold": None,
    "too_many_nodes": "too_large", "too_deep": "too_large", "internal_error": None,
    "compile_failed": None,
}
CODES: frozenset[str] = frozenset(CODE_CLASS)

#: Failure classes in the order a verdict picks them (earliest stage first).
CLASS_ORDER: tuple[str, ...] = ("no_xml", "malformed_xml", "too_large", "not_btcpp", "unsupported_node",
                                "unknown_primitive", "bad_parameters", "unknown_object")


@dataclass(frozen=True)
class Diagnostic:
    """One finding: stable ``code``, human ``message``, 1-based source ``line`` (0 = unknown), severity.

    ``blocking`` (errors only): the modelled executor would refuse the tree (no program).
    """

    code: str
    message: str
    line: int = 0
    severity: str = ERROR
    blocking: bool = True

    @property
    def failure_class(self) -> str | None:
        """The failure class this diagnostic implies (``None`` for warnings/infos and neutral codes)."""
        if self.severity != ERROR:
            return None
        return CODE_CLASS.get(self.code)

    def __str__(self) -> str:
        where = f"line {self.line}: " if self.line else ""
        return f"{self.severity} [{self.code}] {where}{self.message}"


def error(code: str, message: str, line: int = 0, blocking: bool = True) -> Diagnostic:
    return Diagnostic(code, message, int(line or 0), ERROR, blocking)


def warning(code: str, message: str, line: int = 0) -> Diagnostic:
    return Diagnostic(code, message, int(line or 0), WARNING, False)


def info(code: str, message: str, line: int = 0) -> Diagnostic:
    return Diagnostic(code, message, int(line or 0), INFO, False)


def has_errors(diags) -> bool:
    return any(d.severity == ERROR for d in diags)


def has_blocking(diags) -> bool:
    return any(d.severity == ERROR and d.blocking for d in diags)


def first_class(diags, *, blocking_only: bool = False) -> str | None:
    """The failure class of the most fundamental error (CLASS_ORDER), or ``None`` when there is none."""
    found = {d.failure_class for d in diags
             if d.severity == ERROR and (d.blocking or not blocking_only) and d.failure_class}
    for c in CLASS_ORDER:
        if c in found:
            return c
    return None
