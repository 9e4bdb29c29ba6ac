"""Step 1: from a model's raw text to the XML string that is parsed, plus its ``scene_analysis`` block.

Why: the verdict of a recorded episode depends on exactly which string the thesis pipeline handed to its
executor, so ``mode="thesis"`` reproduces that extraction rule character for character
(docs/omnigibson-semantics.md §d; the thesis' ``extract_last_bt_xml`` and ``VLMClient.generate_bt``):

1. If the text contains ``"State Analysis:"``, start from its last occurrence (the local-model server's
   rule; GPT-5 outputs never contain it).
2. Remove markdown fences: every ``"```xml"``, then every ``"```"``.
3. Take the LAST ``<root main_tree_to_execute=`` (else the last ``<root``; case-sensitive, so ``<Root>``
   does not count) up to the FIRST ``</root>`` after it, stripped.
4. If there is no such pair, the whole text of step 1 (fences included) is passed on, as the thesis did.

Decision on the verdict of case 4 (documented, tested): the text is still handed to the parser, so a
text that contains no XML element at all gets the error ``no_xml`` here (failure class ``no_xml``); a text
with elements but no ``<root>`` pair gets only a ``no_root_block`` warning and the parser classifies it
(``malformed_xml`` if it is not well-formed, ``not_root``/``not_btcpp`` if it is XML with another document
element).

``mode="lenient"`` applies the same rule and, where it finds no ``<root>`` pair, recovers a bare
``<BehaviorTree>…</BehaviorTree>`` or a lone control/decorator element (``<Sequence>…</Sequence>``) by
wrapping it into ``<root BTCPP_format="4">`` (warning ``lenient_recovered``).

The ``scene_analysis:`` YAML block (CoT prompts) ends at a ``Plan:`` line or where the XML starts; it is
read with ``yaml.safe_load`` and never raises.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import yaml

from . import nodes
from .diagnostics import Diagnostic, error, info, warning

STATE_ANALYSIS = "State Analysis:"
MAIN_ROOT = "<root main_tree_to_execute="
ANY_ROOT = "<root"
END_ROOT = "</root>"
#: Longest scene_analysis block that is handed to YAML (the rest is ignored).
MAX_SCENE_ANALYSIS = 64 * 1024

_ELEMENT = re.compile(r"<[A-Za-z_][\w.:-]*(\s|/?>)")
_SCENE = re.compile(r"(?m)^[ \t]*scene_analysis[ \t]*:")
_PLAN = re.compile(r"(?m)^[ \t]*Plan[ \t]*:")
_XML_START = re.compile(r"(?m)^[ \t]*(<|```)")


@dataclass(frozen=True)
class Extraction:
    """What extraction found: the XML string to parse (``None`` only for empty input), the
    ``scene_analysis`` mapping and its raw text (``None`` when absent), and diagnostics."""

    xml: str | None
    scene_analysis: dict | None = None
    scene_analysis_text: str | None = None
    diagnostics: tuple[Diagnostic, ...] = field(default=())
    recovered: bool = False  # lenient mode built the XML itself


def _as_text(text: Any) -> str:
    """Coerce any input to ``str`` (bytes are decoded as UTF-8 with replacement; ``None`` -> "")."""
    if text is None:
        return ""
    if isinstance(text, (bytes, bytearray)):
        return bytes(text).decode("utf-8", errors="replace")
    if not isinstance(text, str):
        return str(text)
    return text


def thesis_block(text: str) -> str | None:
    """The thesis' ``extract_last_bt_xml`` followed by ``generate_bt``'s check: the last complete
    ``<root …</root>`` block of the fence-stripped text, or ``None`` when there is none."""
    t = text.replace("```xml", "").replace("```", "")
    start = t.rfind(MAIN_ROOT)
    if start == -1:
        start = t.rfind(ANY_ROOT)
        if start == -1:
            return None
    end = t.find(END_ROOT, start)
    if end == -1:
        return None
    return t[start:end + len(END_ROOT)].strip()


def _balanced(text: str, tag: str) -> str | None:
    """From the first ``<tag`` to the last ``</tag>`` after it (a crude but total recovery)."""
    m = re.search(r"<%s(\s|/?>)" % re.escape(tag), text)
    if not m:
        return None
    start = m.start()
    if text[m.start():].split(">", 1)[0].endswith("/"):
        return text[start:text.find(">", start) + 1]
    end = text.rfind("</%s>" % tag)
    if end < start:
        return None
    return text[start:end + len(tag) + 3]


def _recover(text: str) -> str | None:
    """Lenient recovery: a bare BehaviorTree, else the first lone builtin control/decorator element."""
    t = text.replace("```xml", "").replace("```", "")
    bt = _balanced(t, "BehaviorTree")
    if bt is not None:
        return '<root BTCPP_format="4">\n' + bt + "\n</root>"
    best = None
    for name, nt in nodes.BUILTINS.items():
        if nt.category not in (nodes.CONTROL, nodes.DECORATOR):
            continue
        m = re.search(r"<%s(\s|>)" % re.escape(name), t)
        if m and (best is None or m.start() < best[0]):
            best = (m.start(), name)
    if best is None:
        return None
    body = _balanced(t[best[0]:], best[1])
    if body is None:
        return None
    return '<root BTCPP_format="4">\n<BehaviorTree ID="MainTree">\n' + body + "\n</BehaviorTree>\n</root>"


def scene_analysis_block(text: str, before: int | None = None) -> str | None:
    """Raw text of the ``scene_analysis:`` block: from the first header up to a ``Plan:`` line or the start
    of the XML (the recorded ``scene_analysis`` fields were cut the same way); ``None`` when absent.
    ``before`` is accepted for API stability and ignored."""
    head = _SCENE.search(text)
    if head is None:
        return None
    start = head.start()
    rest = text[start:]
    header_end = rest.find(":") + 1
    ends = [len(rest)]
    for pat in (_PLAN, _XML_START):
        m = pat.search(rest, header_end)
        if m:
            ends.append(m.start())
    block = rest[:min(ends)].strip()
    return block[:MAX_SCENE_ANALYSIS]


_LINE_KV = re.compile(r"^[ \t]+([A-Za-z_][\w-]*)[ \t]*:[ \t]*(.*?)[ \t]*$")


def _line_fallback(block: str) -> dict:
    """``key: value`` lines of the block, outer quotes removed (models write invalid YAML such as
    ``target: "["pumpkin", "candle"]"``)."""
    out = {}
    for line in block.splitlines()[1:]:
        m = _LINE_KV.match(line)
        if m:
            v = m.group(2)
            if len(v) >= 2 and v[0] == v[-1] and v[0] in "\"'":
                v = v[1:-1]
            out[m.group(1)] = v
    return out


def parse_scene_analysis(block: str) -> tuple[dict | None, tuple[Diagnostic, ...]]:
    """The mapping under ``scene_analysis:`` (YAML safe loader; never raises). When the block is not valid
    YAML, its ``key: value`` lines are read instead and a ``scene_analysis_invalid`` warning is given."""
    try:
        loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when present: same safe subset
        data = yaml.load(block, Loader=loader)
    except Exception as exc:  # malformed YAML is ordinary model output
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        fb = _line_fallback(block)
        return (fb or None), (warning("scene_analysis_invalid", f"scene_analysis is not valid YAML ({first}); "
                                      f"read {len(fb)} key: value lines instead"[:300]),)
    if isinstance(data, dict):
        inner = data.get("scene_analysis", data)
        if isinstance(inner, dict):
            return {str(k): v for k, v in inner.items()}, ()
        if inner is None:
            return {}, ()
    fb = _line_fallback(block)
    return (fb or None), (warning("scene_analysis_invalid", "scene_analysis is not a YAML mapping"),)


def extract(text: Any, mode: str = "thesis", *, cut_state_analysis: bool = True) -> Extraction:
    """Extract the XML to parse from raw model text (see the module docstring for the exact rule).

    ``mode``: ``"thesis"`` (the recorded pipeline) or ``"lenient"`` (also recovers a bare
    ``<BehaviorTree>`` or control node). ``cut_state_analysis=False`` skips step 1 (the thesis server
    applied it to local models only; GPT-5's text was returned as is). Never raises.
    """
    raw = _as_text(text)
    diags: list[Diagnostic] = []
    if not raw.strip():
        return Extraction(None, None, None, (error("no_xml", "empty model output"),))
    src = raw
    cut = raw.rfind(STATE_ANALYSIS) if cut_state_analysis else -1
    if cut != -1:
        src = raw[cut:]
        if cut > 0:
            diags.append(info("state_analysis_cut", f"started at the last '{STATE_ANALYSIS}' (offset {cut})"))
    if "```" in src:
        diags.append(info("fences_removed", "markdown code fences removed"))
    stripped = src.replace("```xml", "").replace("```", "")
    n_roots = stripped.count(ANY_ROOT)
    block = thesis_block(src)
    recovered = False
    if block is not None:
        xml = block
        if n_roots > 1:
            diags.append(info("several_root_blocks", f"{n_roots} '<root' occurrences; the last block was taken"))
    else:
        xml = src
        if mode == "lenient":
            rec = _recover(src)
            if rec is not None:
                xml, recovered = rec, True
                diags.append(warning("lenient_recovered", "no <root> block; wrapped a bare tree into <root>"))
        if not recovered:
            if not _ELEMENT.search(stripped):
                diags.append(error("no_xml", "the output contains no XML element"))
            else:
                what = "no '<root' in the output" if n_roots == 0 else "no '</root>' after the last '<root'"
                diags.append(warning("no_root_block", what + "; the whole text is passed on"))
    # scene_analysis: the block before the XML that was taken
    xml_at = stripped.rfind(MAIN_ROOT)
    if xml_at == -1:
        xml_at = stripped.rfind(ANY_ROOT)
    sa_text = scene_analysis_block(stripped, xml_at if xml_at >= 0 else None)
    sa = None
    if sa_text is None:
        diags.append(info("scene_analysis_missing", "no scene_analysis block"))
    else:
        sa, d = parse_scene_analysis(sa_text)
        diags.extend(d)
    return Extraction(xml, sa, sa_text, tuple(diags), recovered)
