"""The per-task grammar of well-formed BT.CPP plans, for grammar-constrained decoding (vlm.constrained).

`task_grammar(prompt_text, max_chars=N)` reads the prompt's `Allowed Actions: [...]`, optional
`Allowed Conditions: [...]` and `Available Objects: ...` lines and builds a recursive context-free grammar
(Lark syntax, as llguidance reads it) whose every sentence is

    [scene_analysis block]            the CoT prompt's five keys; target/destination are task objects
    [Plan:]
    <root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"> CONTROL </BehaviorTree></root>

where CONTROL is a Sequence or Fallback with one or more children, and a child is a control, a
RetryUntilSuccessful (num_attempts 1-9) around one child, or a leaf `<Action ID="P" obj="O"/>` that uses
only the task's allowed primitives, their required parameters (bt_compile.library.params: `obj`; none
for RELEASE) and the task's objects. Nesting depth and the number of children are unbounded (the
planner's trees reach 4 levels, 36 children and 90 leaves; the thesis' recorded ones 36 children). These
are the nodes both compile dialects build (bt_compile.validate): the thesis executor (the `omnigibson`
profile) rejects the whole tree for Inverter/ForceSuccess/Reactive*/Condition, so the grammar leaves them
out and its trees run under either profile; an `Allowed Conditions:` line is read
(`TaskVocabulary.conditions`) but its conditions are not offered as leaves for the same reason.

Termination. The grammar is recursive, so its sentences have no longest one; a constrained sample is
still never cut off. Every token spells at least one character of the printable-ASCII sentence, the
scene-analysis block is bounded (`Grammar.analysis_chars`, its free-text length fitted to `max_chars`),
and `TreeTracker` follows the open elements of the tree as it is generated: once the tokens left are
no more than `TreeTracker.reserve()` (the longest tag that may still be under way plus the shortest
completion of the deepest tree it can leave open), vlm.constrained forces the shortest completion
(`TreeTracker.completion()`: a leaf where an element still needs a child, then the closing tags) at the
next tag boundary. Free text excludes `<` and `>`, so the first `<` opens the tree.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field

from bt_compile import library
from vlm.prompts import _split_list as _split  # '[A(obj), B(obj)]' -> items

CONTROL_NODES = ("Sequence", "Fallback")  # what the thesis executor and BT.CPP both build
RETRY = "RetryUntilSuccessful"
ANALYSIS_KEYS = ("target", "destination", "expanded_instruction", "scene_context", "expected_sequence")
#: Free-text lengths of a scene_analysis value, tried in order; the first whose block fits the budget is used.
TEXT_LADDER = (300, 200, 160, 120, 80, 60, 40, 24, 16, 0)
INDENT = 16  # most spaces after a newline (the planner's deepest trees indent 12)
ROOT_OPEN = '<root main_tree_to_execute="MainTree">'
TREE_OPEN = '<BehaviorTree ID="MainTree">'
RETRY_OPEN_MAX = f'<{RETRY} num_attempts="9">'
TEXT_CLASS = r"[ !#-;=?-~]"  # printable ASCII but '"', '<' and '>'


@dataclass(frozen=True)
class TaskVocabulary:
    actions: tuple[str, ...]
    conditions: tuple[str, ...]
    objects: tuple[str, ...]


class GrammarError(ValueError):
    """The prompt names no allowed action / object, or the budget is too small for any tree."""


_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")


def _names(line: str) -> tuple[str, ...]:
    out = []
    for item in _split(line):
        m = _NAME.match(item.strip())
        if m and m.group(0) not in out:
            out.append(m.group(0))
    return tuple(out)


def task_vocabulary(prompt_text: str) -> TaskVocabulary:
    """The allowed actions / conditions and the objects of a prompt (its last such lines win)."""

    def line(label):
        found = re.findall(rf"^{label}:[ \t]*(.*)$", prompt_text, flags=re.M)
        return found[-1] if found else ""

    actions = _names(line("Allowed Actions"))
    conditions = _names(line("Allowed Conditions"))
    objects = _names(line("Available Objects"))
    if not actions:
        raise GrammarError("the prompt has no 'Allowed Actions: [...]' line: no grammar to constrain to")
    if not objects and any(_params(a) for a in actions):
        raise GrammarError("the prompt has no 'Available Objects:' line but its actions take an object")
    return TaskVocabulary(actions, conditions, objects)


def _params(name: str) -> tuple[str, ...]:
    """Required parameters of a primitive / condition (an unknown allowed name: `obj`, as the prompt shows)."""
    spec = library.params(name)
    return spec.required if spec is not None else ("obj",)


def _leaf(action: str, obj: str) -> str:
    return f'<Action ID="{action}"' + "".join(f' {p}="{obj}"' for p in _params(action)) + "/>"


def _lit(text: str) -> str:
    return json.dumps(text)


@dataclass(frozen=True)
class Grammar:
    lark: str
    vocabulary: TaskVocabulary
    text_chars: int  # longest free-text value of a scene_analysis key (0: no scene_analysis block)
    analysis_chars: int  # longest text before the tree: the scene_analysis block and "Plan:\n"
    leaf: str  # the shortest leaf (what a forced completion adds where an element still needs a child)
    longest_tag: int  # longest leaf or opening tag, with the newline and indent before it

    def tracker(self) -> "TreeTracker":
        return TreeTracker(self)

    def min_tokens(self) -> int:
        """Fewest new tokens for which every sentence can be completed (reserve of an empty output)."""
        t = TreeTracker(self)
        return self.analysis_chars + t.reserve() + t.margin()


def build_grammar(voc: TaskVocabulary, text_chars: int) -> Grammar:
    nl = rf"/\n[ ]{{0,{INDENT}}}/"
    objs = " | ".join(_lit(o) for o in voc.objects) if voc.objects else _lit("")
    leaves = []
    for a in voc.actions:
        parts = [_lit(f'<Action ID="{a}"')]
        for p in _params(a):
            parts += [_lit(f' {p}="'), "obj", _lit('"')]
        leaves.append(" ".join(parts + [_lit("/>")]))
    rules = {
        "start": ("analysis? " if text_chars else "") + 'plan? tree',
        "plan": _lit("Plan:\n"),
        "tree": f"{_lit(ROOT_OPEN)} NL {_lit(TREE_OPEN)} NL control NL {_lit('</BehaviorTree>')} NL {_lit('</root>')}",
        "control": " | ".join(f"{_lit(f'<{c}>')} (NL node)+ NL {_lit(f'</{c}>')}" for c in CONTROL_NODES),
        "retry": f"{_lit(f'<{RETRY} num_attempts=')} /\"[1-9]\"/ {_lit('>')} NL node NL {_lit(f'</{RETRY}>')}",
        "node": "control | retry | leaf",
        "leaf": " | ".join(f"({x})" for x in leaves),
        "obj": objs,
        "NL": nl,
    }
    analysis = 0
    if text_chars:
        fields = []
        for key in ANALYSIS_KEYS:
            value = ("obj" if voc.objects else _lit("")) if key == "target" else (
                f"(obj | {_lit('')})" if key == "destination" and voc.objects else _lit("") if key == "destination"
                else f"/{TEXT_CLASS}{{0,{text_chars}}}/")
            fields.append(f"{_lit(f'  {key}: ' + chr(34))} {value} {_lit(chr(34) + chr(10))}")
        rules["analysis"] = f"{_lit('scene_analysis:' + chr(10))} " + " ".join(fields)
        longest_obj = max((len(o) for o in voc.objects), default=0)
        analysis = len("scene_analysis:\n") + sum(len(f'  {k}: ""\n') for k in ANALYSIS_KEYS) + 2 * longest_obj \
            + 3 * text_chars
    lark = "\n".join(f"{name}: {body}" for name, body in rules.items()) + "\n"
    first_obj = min(voc.objects, key=len) if voc.objects else ""
    shortest = min((_leaf(a, first_obj) for a in voc.actions), key=len)
    longest_leaf = max(len(_leaf(a, max(voc.objects, key=len) if voc.objects else "")) for a in voc.actions)
    longest_tag = 1 + INDENT + max(longest_leaf, len(RETRY_OPEN_MAX), max(len(f"<{c}>") for c in CONTROL_NODES),
                                   len(TREE_OPEN), len(ROOT_OPEN))
    return Grammar(lark=lark, vocabulary=voc, text_chars=text_chars, analysis_chars=analysis + len("Plan:\n"),
                   leaf=shortest, longest_tag=longest_tag)


def fit_grammar(voc: TaskVocabulary, max_chars: int) -> Grammar:
    """The grammar with the longest scene-analysis text (`TEXT_LADDER`) that leaves at least half of
    `max_chars` for the tree; `GrammarError` when not even a tree without analysis can be completed."""
    for text in TEXT_LADDER:
        g = build_grammar(voc, text)
        if g.analysis_chars <= max_chars // 2 and g.min_tokens() <= max_chars:
            return g
    g = build_grammar(voc, 0)
    if g.min_tokens() <= max_chars:
        return g
    raise GrammarError(f"a constrained tree needs up to {g.min_tokens()} new tokens; raise --max-new-tokens "
                       f"(given {max_chars})")


def task_grammar(prompt_text: str, *, max_chars: int) -> Grammar:
    """The grammar of a prompt's task, fitted to `max_chars` (vlm.sample.grammar_budget)."""
    return fit_grammar(task_vocabulary(prompt_text), max_chars)


# --- following a tree as it is generated: what is open, and its shortest completion ------------------------


@dataclass
class TreeTracker:
    """The open elements of a constrained output, fed its text piece by piece (`feed`).

    `stack` holds [tag name, children so far] per open element (root first). Only the tree contains
    `<` (free text excludes it), so the first `<` starts the tree. `at_boundary`: the text ends with a
    complete tag (a forced completion may start here, its first newline being the next separator).
    """

    grammar: Grammar
    stack: list = field(default_factory=list)
    tag: str | None = None  # the tag being read ("<..." until its ">"), None between tags
    started: bool = False
    closed: bool = False  # </root> read: the sentence is complete
    at_boundary: bool = False

    def feed(self, text: str) -> None:
        for ch in text:
            if self.tag is not None:
                self.tag += ch
                if ch == ">":
                    self._close_tag(self.tag)
                    self.tag = None
                    self.at_boundary = True
                continue
            self.at_boundary = False
            if ch == "<":
                self.started = True
                self.tag = "<"

    def _close_tag(self, tag: str) -> None:
        if tag.startswith("</"):
            if self.stack:
                self.stack.pop()
            self.closed = not self.stack
            return
        if self.stack:
            self.stack[-1][1] += 1
        if not tag.endswith("/>"):
            self.stack.append([re.match(r"<([A-Za-z_]+)", tag).group(1), 0])

    def completion(self) -> str:
        """The shortest text that completes the sentence from a tag boundary (the whole tree if none started)."""
        leaf = "\n" + self.grammar.leaf
        minimal_control = f"\n<Sequence>{leaf}\n</Sequence>"
        need = {"root": f"\n{TREE_OPEN}{minimal_control}\n</BehaviorTree>", "BehaviorTree": minimal_control}
        if not self.started:
            return ROOT_OPEN + need["root"] + "\n</root>"
        out = ""
        for name, children in reversed(self.stack):
            if children == 0:
                out += need.get(name, leaf)
            out += f"\n</{name}>"
        return out

    def reserve(self) -> int:
        """Tokens to keep for finishing the tag under way (which may open one more element) and then
        forcing the shortest completion (every token spells at least one character)."""
        if not self.started:
            return len(self.completion())
        top = self.stack[-1] if self.stack else None
        extra = ("root" if top is None else "BehaviorTree" if top[0] == "root" and top[1] == 0
                 else "Sequence" if top[0] == "BehaviorTree" and top[1] == 0 else RETRY)
        deeper = TreeTracker(self.grammar, [list(x) for x in self.stack] + [[extra, 0]], started=True)
        return self.grammar.longest_tag + len(deeper.completion())

    def margin(self) -> int:
        """How much `reserve()` may grow in one token (a token may close one tag and open the next)."""
        return 2 * (len(self.grammar.leaf) + len(f"\n\n</{RETRY}>"))
