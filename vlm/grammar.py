"""The per-task grammar of well-formed BT.CPP plans, for grammar-constrained decoding (vlm.constrained).

`task_grammar(prompt_text, max_chars=N)` reads the prompt's `Allowed Actions: [...]`, optional
`Allowed Conditions: [...]` and `Available Objects: ...` lines and builds a context-free grammar (Lark
syntax, as llguidance reads it) whose every sentence is

    [scene_analysis block]            the CoT prompt's five keys; target/destination are task objects
    [Plan:]
    <root main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree"> TREE </BehaviorTree></root>

where TREE nests Sequence / Fallback control nodes, the RetryUntilSuccessful decorator (num_attempts 1-9)
and leaves `<Action ID="P" obj="O"/>` that use only the task's allowed primitives, their required
parameters (bt_compile.library.params: `obj`; none for RELEASE) and the task's objects. These are the
nodes both compile dialects build (bt_compile.validate): the thesis executor (the `omnigibson` profile)
rejects the whole tree for Inverter/ForceSuccess/Reactive*/Condition, so the grammar leaves them out and
its trees run under either profile; an `Allowed Conditions:` line is read (`TaskVocabulary.conditions`)
but its conditions are not offered as leaves for the same reason.

Termination is part of the grammar: the grammar is built from an expression tree whose longest sentence
is computed exactly (`Grammar.max_chars`), the free text is printable ASCII (every token spells at least
one character), and `fit_limits` picks the largest nesting depth / children / free-text lengths whose
longest sentence fits `max_chars`. With `max_chars <= max_new_tokens` a constrained sample therefore
always closes its tree (and emits end-of-turn) before the token limit: no sample is cut off.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass

from bt_compile import library
from vlm.prompts import _split_list as _split  # '[A(obj), B(obj)]' -> items

# --- a small expression tree: rendered to Lark, and measured (longest sentence in characters) -----------


@dataclass(frozen=True)
class Lit:
    text: str


@dataclass(frozen=True)
class Rx:
    """A regex terminal with a known longest match (in characters)."""

    pattern: str
    longest: int


@dataclass(frozen=True)
class Ref:
    name: str


@dataclass(frozen=True)
class Seq:
    items: tuple


@dataclass(frozen=True)
class Alt:
    items: tuple


@dataclass(frozen=True)
class Rep:
    item: object
    lo: int
    hi: int


def _render(e) -> str:
    if isinstance(e, Lit):
        return json.dumps(e.text)
    if isinstance(e, Rx):
        return f"/{e.pattern}/"
    if isinstance(e, Ref):
        return e.name
    if isinstance(e, Seq):
        return " ".join(_render(x) for x in e.items)
    if isinstance(e, Alt):
        return "(" + " | ".join(_render(x) for x in e.items) + ")"
    if isinstance(e, Rep):
        inner = _render(e.item)
        return f"({inner}){{{e.lo},{e.hi}}}" if e.hi > e.lo else f"({inner}){{{e.lo}}}"
    raise TypeError(type(e))


def _longest(e, rules: dict, memo: dict) -> int:
    if isinstance(e, Lit):
        return len(e.text)
    if isinstance(e, Rx):
        return e.longest
    if isinstance(e, Ref):
        if e.name not in memo:
            memo[e.name] = None  # rules are acyclic by construction (depth-indexed); None flags a cycle
            memo[e.name] = _longest(rules[e.name], rules, memo)
        if memo[e.name] is None:
            raise ValueError(f"recursive rule {e.name}: no longest sentence")
        return memo[e.name]
    if isinstance(e, Seq):
        return sum(_longest(x, rules, memo) for x in e.items)
    if isinstance(e, Alt):
        return max(_longest(x, rules, memo) for x in e.items)
    if isinstance(e, Rep):
        return e.hi * _longest(e.item, rules, memo)
    raise TypeError(type(e))


# --- limits and the grammar ------------------------------------------------------------------------------


@dataclass(frozen=True)
class Limits:
    depth: int  # control/decorator levels above the leaves (>= 1)
    top_children: int  # children of the top control node
    children: int  # children of every other control node
    text_chars: int  # longest free-text value of a scene_analysis key (0: no scene_analysis block)
    indent: int = 12  # most spaces after a newline


#: Tried in order; the first whose longest sentence fits the budget is used.
LIMIT_LADDER = tuple(
    Limits(d, t, c, x)
    for d, t, c, x in [
        (3, 24, 6, 300), (3, 16, 6, 200), (3, 12, 4, 160), (2, 16, 4, 160), (2, 12, 4, 120), (2, 10, 3, 100),
        (2, 8, 3, 80), (2, 6, 3, 60), (2, 6, 2, 48), (1, 8, 1, 40), (1, 6, 1, 32), (1, 4, 1, 24),
        (1, 3, 1, 16), (1, 2, 1, 0),
    ]
) + (Limits(1, 2, 1, 0, indent=2), Limits(1, 1, 1, 0, indent=0))

CONTROL_NODES = ("Sequence", "Fallback")  # what the thesis executor and BT.CPP both build
ANALYSIS_KEYS = ("target", "destination", "expanded_instruction", "scene_context", "expected_sequence")


@dataclass(frozen=True)
class TaskVocabulary:
    actions: tuple[str, ...]
    conditions: tuple[str, ...]
    objects: tuple[str, ...]


@dataclass(frozen=True)
class Grammar:
    lark: str
    max_chars: int  # longest sentence, in characters
    limits: Limits
    vocabulary: TaskVocabulary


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


def _rules(voc: TaskVocabulary, lim: Limits) -> tuple[dict, Ref]:
    rules: dict[str, object] = {}
    nl = Rx(rf"\n[ ]{{0,{lim.indent}}}", 1 + lim.indent)
    rules["OBJ"] = Alt(tuple(Lit(o) for o in voc.objects)) if voc.objects else Lit("")

    def leaf(tag, name):
        parts = [Lit(f'<{tag} ID="{name}"')]
        for p in _params(name):
            parts += [Lit(f' {p}="'), Ref("OBJ"), Lit('"')]
        return Seq((*parts, Lit("/>")))

    rules["leaf"] = Alt(tuple(leaf("Action", a) for a in voc.actions))
    prev = "leaf"
    for d in range(1, lim.depth + 1):
        n_children = lim.top_children if d == lim.depth else lim.children
        child = Seq((nl, Ref(prev)))
        controls = tuple(Seq((Lit(f"<{c}>"), Rep(child, 1, n_children), nl, Lit(f"</{c}>"))) for c in CONTROL_NODES)
        retry = Seq((Lit('<RetryUntilSuccessful num_attempts="'), Rx("[1-9]", 1), Lit('">'), child, nl,
                     Lit("</RetryUntilSuccessful>")))
        name = f"node{d}"
        rules[name] = Alt((*controls, retry, Ref("leaf")) if d < lim.depth else controls)
        prev = name
    tree = Seq((Lit('<root main_tree_to_execute="MainTree">'), nl, Lit('<BehaviorTree ID="MainTree">'), nl,
                Ref(prev), nl, Lit("</BehaviorTree>"), nl, Lit("</root>")))
    rules["tree"] = tree
    body = [Rep(Lit("Plan:\n"), 0, 1), Ref("tree")]
    if lim.text_chars > 0:
        text = Rx(rf"[ !#-~]{{0,{lim.text_chars}}}", lim.text_chars)
        obj_or_empty = Alt((Ref("OBJ"), Lit(""))) if voc.objects else Lit("")
        fields = []
        for key in ANALYSIS_KEYS:
            value = Ref("OBJ") if key == "target" and voc.objects else obj_or_empty if key == "destination" else text
            fields += [Lit(f'  {key}: "'), value, Lit('"\n')]
        rules["analysis"] = Seq((Lit("scene_analysis:\n"), *fields))
        body = [Rep(Ref("analysis"), 0, 1), *body]
    rules["start"] = Seq(tuple(body))
    return rules, Ref("start")


def build_grammar(voc: TaskVocabulary, limits: Limits) -> Grammar:
    rules, start = _rules(voc, limits)
    text = "\n".join(f"{name}: {_render(expr)}" for name, expr in rules.items())
    return Grammar(lark=text + "\n", max_chars=_longest(start, rules, {}), limits=limits, vocabulary=voc)


def fit_limits(voc: TaskVocabulary, max_chars: int) -> Grammar:
    """The grammar of the first `LIMIT_LADDER` entry whose longest sentence has at most `max_chars` chars."""
    for lim in LIMIT_LADDER:
        g = build_grammar(voc, lim)
        if g.max_chars <= max_chars:
            return g
    smallest = build_grammar(voc, LIMIT_LADDER[-1]).max_chars
    raise GrammarError(f"a constrained tree needs up to {smallest} new tokens; raise --max-new-tokens "
                       f"(given {max_chars})")


def task_grammar(prompt_text: str, *, max_chars: int) -> Grammar:
    """The grammar of a prompt's task, sized so that every sentence fits `max_chars` characters."""
    return fit_limits(task_vocabulary(prompt_text), max_chars)
