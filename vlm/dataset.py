"""A simulator-verified training set in the thesis' two-turn format (§4.1): ``python -m vlm.dataset``.

    python -m vlm.dataset --tasks carrying_in_groceries,picking_up_trash,... --instances N --out DIR
        [--no-images] [--profile omnigibson|strict] [--prompt cot|zero-shot] [--seed S]

Where the thesis asked GPT-5-mini for linear trees and accepted them on a schema check, here every label is
*executed*: for each activity and each of N instances (instance 0 = the canonical one, the others drawn by
``mjx_world.generator.sample_instances``) the symbolic planner (``bench.planner``) plans from that instance,
and the base tree plus its augmentations are compiled with bt_compile (BT.CPP v4 dialect, lenient lexicon)
and run by ``mjx_world.evaluate.evaluate`` on that very instance; a record is written only if the tree
returns SUCCESS and the BDDL goal holds.

Records (one JSON line each, ``train.jsonl`` / ``val.jsonl`` / ``test.jsonl``, split *by activity* so no
activity of val/test is seen in training) are what ``vlm.finetune.read_dataset`` reads::

    {"id", "image": "images/<id>.png" | null, "messages": [
        {"role": "user", "content": [{"type": "image"}, {"type": "text", "text": PROMPT}]},
        {"role": "assistant", "content": [{"type": "text", "text": SCENE_ANALYSIS_YAML + "Plan:\\n" + XML}]}],
     "activity", "instance", "split", "structure": [...], "lexical": [...], "bt_xml", "canonical_actions",
     "verified": true}

With ``--no-images`` records carry ``"image": null``: fine for text-only checks and vlm.evaluate, but
vlm.finetune's Collator opens every record's image, so train on a dataset built with images.

Augmentation is the thesis' (§4.1.4-4.1.5), done by rules instead of an LLM:

* structural (dual: tree *and* prompt change together): Retry (RetryUntilSuccessful around GRASP),
  Fallback (a placement or state change with a re-grasp / re-approach Plan B), Timeout (the plan under a
  Timeout), Condition (a ``Condition`` check before acting, with an ``Allowed Conditions`` list) and SubTree
  (each pick-and-place as its own BehaviorTree), singly or two combined; each adds its instruction phrase
  and its CONSTRAINT line;
* lexical (in place, on about half the episodes): synonyms, solitary variants (5 %) and two-parameter
  placement forms (the held object from the latest GRASP), from ``bt_compile/data`` (the thesis' library),
  with the XML comments and the Allowed Actions list rewritten to match.
"""
from __future__ import annotations

import argparse
import hashlib
import json
import random
import re
import sys
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Sequence
from xml.sax.saxutils import quoteattr

from bt_compile import library

SPLITS = ("train", "val", "test")
STRUCTURES = ("retry", "fallback", "timeout", "condition", "subtree")
#: the mixed templates (thesis Table 3: about a third of the augmented episodes combine constructs)
MIXED = (("condition", "retry"), ("timeout", "retry"), ("retry", "fallback"), ("timeout", "condition"),
         ("subtree", "retry"))
PLACEMENTS = frozenset({"PLACE_INSIDE", "PLACE_ON_TOP", "PLACE_NEXT_TO", "PLACE_UNDER"})
#: state-changing primitive -> the condition that says it is already done (Condition augmentation)
_DONE_CHECK = {"OPEN": "IS_OPEN", "CLOSE": "IS_CLOSED", "TOGGLE_ON": "IS_TOGGLED_ON"}
_RELATION_CHECK = {"PLACE_INSIDE": "IS_INSIDE", "PLACE_ON_TOP": "IS_ON_TOP", "PLACE_NEXT_TO": "IS_NEXT_TO"}


def _data(name: str) -> dict:
    return json.loads(resources.files("bt_compile").joinpath("data", name).read_text(encoding="utf-8"))


_COMMENTS = _data("comment_templates.json")["templates"]
_SYNONYMS = {k: tuple(v["synonyms"]) for k, v in _data("synonyms.json")["primitives"].items()}
_SOLITARY = {k: tuple(v) for k, v in _data("solitary.json")["primitives"].items()}
_TWO_PARAMS = _data("two_params.json")["primitives"]


# --------------------------------------------------------------------------------------------- the tree
@dataclass(frozen=True)
class Node:
    """A BT node as data: ``tag`` (Action, Condition, Sequence, ...), attributes, children, and the XML
    comment written above it (Action nodes carry the thesis' natural-language comment)."""

    tag: str
    attrs: tuple[tuple[str, str], ...] = ()
    children: tuple["Node", ...] = ()
    comment: str | None = None

    def attr(self, name: str) -> str | None:
        return dict(self.attrs).get(name)


@dataclass(frozen=True)
class Tree:
    """A document: the main tree's root plus named subtrees (SubTree augmentation)."""

    main: Node
    subtrees: tuple[tuple[str, Node], ...] = ()


def action(prim: str, obj: str | None, **extra: str) -> Node:
    attrs = (() if obj is None else (("obj", obj),)) + tuple(extra.items())
    return Node("Action", (("ID", prim),) + attrs, comment=comment_for(prim, obj, extra))


def comment_for(name: str, obj: str | None, extra: dict | None = None) -> str:
    """The thesis' XML comment for a leaf (``comment_templates.json``; two-parameter forms use their own)."""
    extra = extra or {}
    canon = library.canonicalize(name)
    canonical = canon.canonical if canon else name
    if extra and canonical in _TWO_PARAMS:
        spec = _TWO_PARAMS[canonical]
        return spec["comment_template"].format(**{spec["param1_name"]: obj, spec["param2_name"]:
                                                  extra.get(spec["param2_name"], "")})
    tmpl = _COMMENTS.get(name) or _COMMENTS.get(canonical) or name.replace("_", " ").capitalize() + " {obj}"
    return tmpl.replace("{obj}", obj or "").strip()


def _node_xml(n: Node, indent: str) -> list[str]:
    lines = [f"{indent}<!-- {n.comment} -->"] if n.comment else []
    attrs = "".join(f" {k}={quoteattr(v)}" for k, v in n.attrs)
    if not n.children:
        return lines + [f"{indent}<{n.tag}{attrs}/>"]
    lines.append(f"{indent}<{n.tag}{attrs}>")
    for c in n.children:
        lines += _node_xml(c, indent + "  ")
    return lines + [f"{indent}</{n.tag}>"]


def to_xml(tree: Tree) -> str:
    """BT.CPP v4 XML: ``MainTree`` first, then the subtrees."""
    lines = ['<root BTCPP_format="4" main_tree_to_execute="MainTree">', '  <BehaviorTree ID="MainTree">']
    lines += _node_xml(tree.main, "    ")
    lines.append("  </BehaviorTree>")
    for name, root in tree.subtrees:
        lines.append(f"  <BehaviorTree ID={quoteattr(name)}>")
        lines += _node_xml(root, "    ")
        lines.append("  </BehaviorTree>")
    return "\n".join(lines + ["</root>"]) + "\n"


def linear_tree(actions: Sequence[tuple[str, str | None]]) -> Tree:
    """The base label: one Sequence of Actions (the thesis' Architect stage output shape)."""
    return Tree(Node("Sequence", children=tuple(action(p, o) for p, o in actions)))


def leaves(tree: Tree) -> list[Node]:
    """Action/Condition leaves in execution order (SubTree calls expanded)."""
    subs = dict(tree.subtrees)

    def walk(n: Node):
        if n.tag == "SubTree":
            yield from walk(subs[n.attr("ID")])
        elif n.tag in ("Action", "Condition"):
            yield n
        for c in n.children:
            yield from walk(c)
    return list(walk(tree.main))


# --------------------------------------------------------------------------------------------- structure
@dataclass(frozen=True)
class Augmented:
    """A tree with the prompt changes that go with it (the thesis' dual augmentation)."""

    tree: Tree
    phrases: tuple[str, ...] = ()
    constraints: tuple[str, ...] = ()
    extra_actions: tuple[str, ...] = ()
    conditions: tuple[str, ...] = ()
    structure: tuple[str, ...] = ()


def _held_before(actions: Sequence[tuple[str, str | None]]) -> list[str | None]:
    """For each step, the object the plan holds when it runs (the latest GRASP, until a placement/RELEASE)."""
    held, out = None, []
    for p, o in actions:
        out.append(held)
        if p == "GRASP":
            held = o
        elif p in PLACEMENTS or p == "RELEASE":
            held = None
    return out


def _map_steps(aug: Augmented, fn) -> Augmented:
    """Rewrite the main Sequence's children with ``fn(index, node, children) -> [nodes]``."""
    kids = aug.tree.main.children
    out: list[Node] = []
    for i, n in enumerate(kids):
        out += fn(i, n, kids)
    return replace(aug, tree=replace(aug.tree, main=replace(aug.tree.main, children=tuple(out))))


def _first_action(n: Node) -> Node | None:
    """The plan step a top-level node stands for: the first Action in it (wrappers keep one step each)."""
    if n.tag == "Action":
        return n
    return next((a for a in map(_first_action, n.children) if a is not None), None)


def _steps(aug: Augmented) -> list[tuple[str, str | None]]:
    """(primitive, obj) of each top-level step of the main Sequence."""
    return [(a.attr("ID"), a.attr("obj")) for a in map(_first_action, aug.tree.main.children)]


def applicable(actions: Sequence[tuple[str, str | None]]) -> tuple[str, ...]:
    """The structural templates a linear plan admits (as the thesis selects templates by the actions)."""
    prims = {p for p, _ in actions}
    out = []
    if "GRASP" in prims:
        out.append("retry")
    if prims & (PLACEMENTS | set(_DONE_CHECK)):
        out += ["fallback", "condition"]
    out.append("timeout")
    if sum(p in PLACEMENTS for p, _ in actions) >= 1:
        out.append("subtree")
    return tuple(out)


def add_retry(aug: Augmented, attempts: int = 3) -> Augmented:
    """RetryUntilSuccessful(num_attempts) around every GRASP."""
    def fn(_i, n, _k):
        if n.tag == "Action" and n.attr("ID") == "GRASP":
            return [Node("RetryUntilSuccessful", (("num_attempts", str(attempts)),), (n,))]
        return [n]
    return replace(_map_steps(aug, fn), phrases=aug.phrases + (f"Retry grasping up to {attempts} times if it fails.",),
                   constraints=aug.constraints + (f"Wrap every GRASP in a RetryUntilSuccessful node with "
                                                  f"num_attempts=\"{attempts}\".",),
                   structure=aug.structure + ("retry",))


def add_fallback(aug: Augmented) -> Augmented:
    """The first placement (else the first state change) in a Fallback whose Plan B re-approaches (and for a
    placement re-grasps the held object) and tries again."""
    steps = _steps(aug)
    held = _held_before(steps)
    target = next((i for i, (p, _) in enumerate(steps) if p in PLACEMENTS), None)
    if target is None:
        target = next(i for i, (p, _) in enumerate(steps) if p in _DONE_CHECK)
    prim, obj = steps[target]
    plan_b = [action("NAVIGATE_TO", obj), action(prim, obj)]
    if prim in PLACEMENTS and held[target] is not None:
        plan_b = [action("NAVIGATE_TO", held[target]), action("GRASP", held[target])] + plan_b
    verb = "placing" if prim in PLACEMENTS else "the " + prim.lower().replace("_", " ") + " action"

    def fn(i, n, _k):
        return [Node("Fallback", children=(n, Node("Sequence", children=tuple(plan_b))))] if i == target else [n]
    out = _map_steps(aug, fn)
    return replace(out, phrases=aug.phrases + (f"If {verb} fails, use an alternative strategy as Plan B: "
                                               "approach again and retry.",),
                   constraints=aug.constraints + (f"Use a Fallback node around {prim}({obj}) with a Plan B "
                                                  "Sequence as its second child.",),
                   extra_actions=aug.extra_actions + tuple(c.attr("ID") for c in plan_b),
                   structure=aug.structure + ("fallback",))


def add_timeout(aug: Augmented, seconds: int = 120) -> Augmented:
    """The whole plan under a Timeout (BT.CPP ``msec``)."""
    main = Node("Timeout", (("msec", str(seconds * 1000)),), (aug.tree.main,))
    return replace(aug, tree=replace(aug.tree, main=main),
                   phrases=aug.phrases + (f"Abort if the task takes longer than {seconds} seconds.",),
                   constraints=aug.constraints + (f"Wrap the plan in a Timeout node with msec=\"{seconds * 1000}\".",),
                   structure=aug.structure + ("timeout",))


def add_condition(aug: Augmented) -> Augmented:
    """Condition checks before acting: ``Fallback(IS_OPEN(x), OPEN(x))`` for state changes (skip what is
    already done) and ``Fallback(IS_<REL>(held, dest), PLACE_<REL>(dest))`` for placements."""
    steps = _steps(aug)
    held = _held_before(steps)
    used: list[str] = []

    def fn(i, n, _k):
        prim, obj = steps[i]
        h = held[i]
        if n.tag != "Action":
            return [n]
        if prim in _DONE_CHECK:
            cond = Node("Condition", (("ID", _DONE_CHECK[prim]), ("obj", obj)))
        elif prim in _RELATION_CHECK and h is not None:
            cond = Node("Condition", (("ID", _RELATION_CHECK[prim]), ("obj", h), ("dest", obj)))
        else:
            return [n]
        used.append(cond.attr("ID"))
        return [Node("Fallback", children=(cond, n))]
    out = _map_steps(aug, fn)
    conds = tuple(dict.fromkeys(used))
    return replace(out, phrases=aug.phrases + ("Before each action, check whether its effect already holds and "
                                               "skip it if so.",),
                   constraints=aug.constraints + (f"Use Condition nodes ({', '.join(conds)}) in a Fallback before "
                                                  "the action they guard.",),
                   conditions=aug.conditions + conds, structure=aug.structure + ("condition",))


def add_subtree(aug: Augmented) -> Augmented:
    """Each pick-and-place (from the NAVIGATE_TO before its GRASP to the placement) as its own BehaviorTree
    called through ``<SubTree ID=.../>``."""
    kids = list(aug.tree.main.children)
    steps = _steps(aug)
    groups: list[tuple[int, int, str]] = []
    i = 0
    while i < len(kids):
        end = next((j for j in range(i + 1, len(kids)) if steps[j][0] in PLACEMENTS), None)
        if steps[i][0] == "GRASP" and end is not None:
            start = i - 1 if i > 0 and steps[i - 1][0] == "NAVIGATE_TO" and (not groups or groups[-1][1] < i - 1) else i
            groups.append((start, end, steps[i][1]))
            i = end + 1
        else:
            i += 1
    subtrees, main, last, names = [], [], 0, {}
    for start, end, obj in groups:
        main += kids[last:start]
        base = "Move_" + re.sub(r"\W+", "_", obj)
        names[base] = names.get(base, 0) + 1
        name = base if names[base] == 1 else f"{base}_{names[base]}"
        subtrees.append((name, Node("Sequence", children=tuple(kids[start:end + 1]))))
        main.append(Node("SubTree", (("ID", name),)))
        last = end + 1
    main += kids[last:]
    tree = Tree(replace(aug.tree.main, children=tuple(main)), aug.tree.subtrees + tuple(subtrees))
    return replace(aug, tree=tree, phrases=aug.phrases + ("Organize each pick-and-place as a reusable sub-plan.",),
                   constraints=aug.constraints + ("Define each pick-and-place as its own BehaviorTree and call it "
                                                  "with a SubTree node.",),
                   structure=aug.structure + ("subtree",))


_ADD = {"retry": add_retry, "fallback": add_fallback, "timeout": add_timeout, "condition": add_condition,
        "subtree": add_subtree}
#: order in which combined templates are applied (inner constructs first)
_ORDER = ("condition", "retry", "fallback", "subtree", "timeout")


def augment(actions: Sequence[tuple[str, str | None]], structure: Sequence[str]) -> Augmented:
    """The linear plan ``actions`` with the templates ``structure`` applied (in a fixed inner-to-outer order)."""
    aug = Augmented(linear_tree(actions))
    for s in sorted(structure, key=_ORDER.index):
        aug = _ADD[s](aug)
    return aug


def choose_structure(actions, rng: random.Random) -> tuple[str, ...]:
    """One template for a base tree: a single construct (2/3) or a mix of two (1/3), among the applicable."""
    ok = applicable(actions)
    mixes = [m for m in MIXED if all(s in ok for s in m)]
    if mixes and rng.random() < 1 / 3:
        return rng.choice(mixes)
    return (rng.choice(ok),)


# --------------------------------------------------------------------------------------------- lexicon
def lexical_augment(tree: Tree, rng: random.Random, *, p_synonym: float = 0.5, p_solitary: float = 0.05,
                    p_two_param: float = 0.5) -> tuple[Tree, dict[str, str], tuple[str, ...], frozenset[str]]:
    """Rewrite primitive names consistently across the episode (one surface form per primitive, so the
    Allowed Actions list can say it): a solitary variant with ``p_solitary``, else a synonym with
    ``p_synonym``; placements take the two-parameter form (held object + destination) with ``p_two_param``.
    Returns (tree, {canonical: written name}, kinds used, canonical placements written in two-parameter form)."""
    prims = sorted({n.attr("ID") for n in leaves(tree) if n.tag == "Action"})
    names: dict[str, str] = {}
    kinds: set[str] = set()
    for p in prims:
        r = rng.random()
        names[p] = p
        if r < p_solitary and _SOLITARY.get(p):
            names[p] = rng.choice(_SOLITARY[p])
            kinds.add("solitary")
        elif r < p_solitary + p_synonym and _SYNONYMS.get(p):
            names[p] = rng.choice(_SYNONYMS[p])
            kinds.add("synonym")
    two = {p for p in prims if p in PLACEMENTS and p in _TWO_PARAMS and rng.random() < p_two_param}
    if two:
        kinds.add("two_param")
    state = {"held": None}

    def rw(n: Node) -> Node:
        if n.tag == "SubTree":
            return n
        if n.tag != "Action":
            return replace(n, children=tuple(rw(c) for c in n.children))
        p, obj = n.attr("ID"), n.attr("obj")
        written = names.get(p, p)
        if p == "GRASP":
            state["held"] = obj
        if p in two and state["held"] is not None:
            spec = _TWO_PARAMS[p]
            attrs = (("ID", written), (spec["param1_name"], state["held"]), (spec["param2_name"], obj))
            return Node("Action", attrs, comment=comment_for(written, state["held"], {spec["param2_name"]: obj}))
        return replace(n, attrs=(("ID", written),) + n.attrs[1:], comment=comment_for(written, obj))

    # subtrees are self-contained pick-and-places (each starts with its own GRASP); SubTree calls stay as written
    subs = []
    for k, v in tree.subtrees:
        state["held"] = None
        subs.append((k, rw(v)))
    state["held"] = None
    return Tree(rw(tree.main), tuple(subs)), names, tuple(sorted(kinds)), frozenset(two)


def allowed_action_list(canonical: Sequence[str], names: dict[str, str], two_param) -> tuple[str, ...]:
    """``NAME(obj)`` entries in the thesis' ACTION_ORDER, written as the episode writes them."""
    from vlm.prompts import ACTION_ORDER
    order = {p: i for i, p in enumerate(ACTION_ORDER)}
    out = []
    for p in sorted(set(canonical), key=lambda p: (order.get(p, len(order)), p)):
        w = names.get(p, p)
        if p in two_param:
            out.append(f"{w}(obj, {_TWO_PARAMS[p]['param2_name']})")
        elif p == "RELEASE":
            out.append(f"{w}()")
        else:
            out.append(f"{w}(obj)")
    return tuple(out)


# --------------------------------------------------------------------------------------------- one episode
def object_names_for_prompt(task, slots: Sequence[int], profile: str) -> dict[int, str]:
    """Slot -> the prompt's name for it (``vlm.prompts.display_names``) where the world resolves that name
    back to the slot, else the planner's resolvable name."""
    from bench.planner import object_name
    from mjx_world.names import resolve_name
    from vlm.prompts import display_names
    disp = display_names(task)
    out = {}
    for s in slots:
        n = disp.get(s)
        out[s] = n if n is not None and int(resolve_name(task, n, profile=profile)) == s else object_name(task, s, profile)
    return out


def scene_analysis(task, state, actions: Sequence[tuple[str, str | None]], instruction: str,
                   names: dict[int, str]) -> dict:
    """The five scene_analysis fields from the instance's symbolic state and the plan (no LLM): target = the
    objects grasped (or acted on), destination = where they go, scene_context = the initial relations and
    states of the plan's objects, expected_sequence = the plan in words."""
    import numpy as np
    from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
    grasped = list(dict.fromkeys(o for p, o in actions if p == "GRASP"))
    acted = list(dict.fromkeys(o for p, o in actions if o is not None and p != "NAVIGATE_TO"))
    dests = list(dict.fromkeys(o for p, o in actions if p in PLACEMENTS))
    slot_of = {v: k for k, v in names.items()}
    facts = []
    binary, unary = np.asarray(state.binary), np.asarray(state.unary)
    words = {"inside": "is inside", "ontop": "is on top of", "nextto": "is next to"}
    for o in dict.fromkeys(grasped + acted + dests):
        s = slot_of.get(o)
        if s is None:
            continue
        for rel, w in words.items():
            for b in np.flatnonzero(binary[BINARY_SLOT[rel], s]):
                facts.append(f"{o} {w} {task.generic_names[b]}")
        if task.abilities.get("openable") is not None and bool(task.abilities["openable"][s]):
            facts.append(f"{o} is {'open' if unary[UNARY_SLOT['open'], s] else 'closed'}")
        if task.abilities.get("toggleable") is not None and bool(task.abilities["toggleable"][s]):
            facts.append(f"{o} is {'on' if unary[UNARY_SLOT['toggled_on'], s] else 'off'}")
    seq = ", ".join(comment_for(p, o).lower() if i else comment_for(p, o) for i, (p, o) in enumerate(actions))
    return {"target": ", ".join(grasped or acted[:1]), "destination": ", ".join(dests),
            "expanded_instruction": instruction, "scene_context": "; ".join(dict.fromkeys(facts)) + ".",
            "expected_sequence": seq + "."}


def workflow(actions: Sequence[tuple[str, str | None]], names: dict[str, str] | None = None) -> list[str]:
    """The CoT prompt's numbered workflow for this plan: one step per manipulation, its approach and grasp
    included (``NAVIGATE_TO(x) → GRASP(x) → NAVIGATE_TO(c) → PLACE_INSIDE(c)``), primitives written as the
    episode writes them."""
    names = names or {}
    steps, cur = [], []
    for p, o in actions:
        cur.append(f"{names.get(p, p)}({o or ''})")
        if p not in ("NAVIGATE_TO", "GRASP"):
            steps.append(" → ".join(cur))
            cur = []
    if cur:
        steps.append(" → ".join(cur))
    return steps


@dataclass
class Candidate:
    """One candidate record before verification."""

    id: str
    activity: str
    instance: int
    xml: str
    prompt: str
    answer: str
    canonical_actions: tuple[tuple[str, str | None], ...]
    structure: tuple[str, ...] = ()
    lexical: tuple[str, ...] = ()
    image: str | None = None
    extra: dict = field(default_factory=dict)


def episodes_for(task, state, instance: int, rng: random.Random, *, profile: str, condition: str,
                 structural_per_base: int = 1, p_lexical: float = 0.5, budget: int = 500) -> list[Candidate]:
    """The base episode of one planned instance plus ``structural_per_base`` augmented ones (lexical
    rewriting in place on about ``p_lexical`` of them); empty if the planner finds no plan within ``budget``
    expanded states."""
    from bench.planner import plan
    from vlm.prompts import SIMPLEST_SEQUENCE, assistant_text, generated_prompt, instruction, needed_actions
    res = plan(task, state, profile=profile, max_expansions=budget)
    if not res.solved:
        return []
    names = object_names_for_prompt(task, [s for _, s in res.slots if s >= 0], profile)
    actions = tuple((p, None if s < 0 else names[s]) for p, s in res.slots)
    instr = instruction(task)
    analysis = scene_analysis(task, state, actions, instr, names)
    variants = [Augmented(linear_tree(actions))]
    for _ in range(structural_per_base):
        variants.append(augment(actions, choose_structure(actions, rng)))
    out = []
    for k, aug in enumerate(variants):
        tree, lex_names, lex_kinds, two = aug.tree, {}, (), frozenset()
        if rng.random() < p_lexical:
            tree, lex_names, lex_kinds, two = lexical_augment(tree, rng)
        prims = set(needed_actions(task)) | {p for p, _ in actions} | set(aug.extra_actions)
        allowed = allowed_action_list(prims, lex_names, two)
        text = instr + ("" if not aug.phrases else " " + " ".join(aug.phrases))
        prompt = generated_prompt(task, condition, instruction_text=text, allowed_actions=allowed,
                                  allowed_conditions=tuple(f"{c}(obj)" if c in ("IS_OPEN", "IS_CLOSED", "IS_TOGGLED_ON")
                                                           else f"{c}(obj, dest)" for c in aug.conditions),
                                  constraints=aug.constraints, workflow=workflow(actions, lex_names))
        prompt_text = prompt.model_text
        if aug.structure:  # the CoT prompt's "simplest Sequence" line would contradict the construct asked for
            prompt_text = prompt_text.replace(SIMPLEST_SEQUENCE + "\n", "")
        xml = to_xml(tree)
        tag = "base" if k == 0 else "-".join(aug.structure)
        eid = f"{task.activity}/{instance}/{k}-{tag}"
        out.append(Candidate(eid, task.activity, instance, xml, prompt_text, assistant_text(analysis, xml),
                           actions, aug.structure, lex_kinds))
    return out


# --------------------------------------------------------------------------------------------- verification
def compile_label(xml: str, task, profile: str):
    """A label compiled as BT.CPP v4 with the lenient lexicon (synonyms, solitary and two-parameter forms map
    to canonical primitives) and the world's name resolution: ``bt_compile.pipeline.Compiled``."""
    from bt_compile.pipeline import compile_output
    from mjx_world.names import make_resolve_arg
    return compile_output(xml, dialect="btcpp", lexical="lenient", extraction="none",
                          resolve_arg=make_resolve_arg(task, profile=profile))


def verify(task, xmls: Sequence[str], state, *, profile: str, bucket: int = 64):
    """Run every label of ``xmls`` on the one instance ``state``: bool[S], True where it compiled, returned
    SUCCESS and satisfied the BDDL goal. Programs are padded to one size (at least ``bucket``) and one
    instance is run per call, so every activity and instance shares one compiled episode runner."""
    import jax
    import numpy as np
    from bt_compile import program as program_mod, status as S
    from mjx_world.evaluate import evaluate
    compiled = [compile_label(x, task, profile) for x in xmls]
    ok = np.array([c.program is not None for c in compiled])
    if not ok.any():
        return ok
    progs = [c.program for c in compiled if c.program is not None]
    size = max([p.size for p in progs] + [bucket])
    stacked = program_mod.stack([program_mod.pad(c.program if c.program is not None else progs[0], size)
                                 for c in compiled])
    one = jax.tree_util.tree_map(lambda x: np.asarray(x)[None], state)
    res = evaluate(stacked, task, one, jax.random.PRNGKey(0), profile=profile)
    good = (np.asarray(res.status)[:, 0] == S.SUCCESS) & np.asarray(res.goal_satisfied)[:, 0]
    return ok & good


def instances_for(task, n: int, seed: int = 0):
    """The ``n`` instances a dataset uses for ``task`` (numpy, leading axis n): instance 0 is the canonical
    one, the others ``mjx_world.generator.sample_instances`` draws with a key derived from (seed, activity)."""
    import jax
    import numpy as np
    from mjx_world.generator import canonical_state, sample_instances
    canon = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    drawn = jax.tree_util.tree_map(np.asarray, sample_instances(task, jax.random.PRNGKey(_seed(seed, task.activity) % 2**31),
                                                                max(n, 1)))
    return jax.tree_util.tree_map(lambda a, c: np.concatenate([c[None], a[1:]])[:n], drawn, canon)


# --------------------------------------------------------------------------------------------- dataset
def split_activities(activities: Sequence[str], seed: int = 0, val: float = 0.1, test: float = 0.1) -> dict[str, str]:
    """activity -> split; held out *by activity*. With three or more activities val and test get at least one."""
    acts = sorted(set(activities))
    random.Random(seed).shuffle(acts)
    n = len(acts)
    n_test = max(1, round(test * n)) if n >= 3 else 0
    n_val = max(1, round(val * n)) if n >= 3 else 0
    out = {a: "test" for a in acts[:n_test]}
    out.update({a: "val" for a in acts[n_test:n_test + n_val]})
    out.update({a: "train" for a in acts[n_test + n_val:]})
    return out


def _seed(*parts) -> int:
    return int.from_bytes(hashlib.sha256("/".join(map(str, parts)).encode()).digest()[:8], "little")


def record(ep: Candidate, split: str) -> dict:
    """The JSON line (``vlm.finetune.read_dataset``'s two-turn format plus provenance)."""
    from vlm.prompts import chat_messages
    return {"id": ep.id, "image": ep.image, "messages": chat_messages(ep.prompt, ep.answer),
            "activity": ep.activity, "instance": ep.instance, "split": split, "structure": list(ep.structure),
            "lexical": list(ep.lexical), "bt_xml": ep.xml,
            "canonical_actions": [list(a) for a in ep.canonical_actions], "verified": True}


def build(activities: Sequence[str], out: str | Path, *, instances: int = 2, images: bool = True,
          profile: str = "omnigibson", condition: str = "cot", seed: int = 0, structural_per_base: int = 1,
          p_lexical: float = 0.5, width: int = 320, height: int = 240, budget: int = 500, log=None) -> dict:
    """Build the dataset into ``out``; returns a summary (counts per split, rejected labels, skipped
    activities). Instance 0 of every activity is its canonical instance; the rest are randomized."""
    import jax
    import numpy as np
    from mjx_world.task import load_task
    from bench.thesis.tasks import activity as to_activity

    out = Path(out)
    (out / "images").mkdir(parents=True, exist_ok=True)
    acts = [to_activity(a) for a in activities]
    splits = split_activities(acts, seed)
    files = {s: open(out / f"{s}.jsonl", "w", encoding="utf-8") for s in SPLITS}
    summary = {"activities": {}, "records": {s: 0 for s in SPLITS}, "rejected": 0, "skipped": {}}
    try:
        for act in acts:
            try:
                task = load_task(act)
            except Exception as e:  # an activity that does not load is reported, not fatal
                summary["skipped"][act] = f"{type(e).__name__}: {e}"[:200]
                continue
            inst = instances_for(task, instances, seed)
            rng = random.Random(_seed(seed, act, "aug"))
            eps: list[Candidate] = []
            good: list[bool] = []
            unplanned = 0
            for m in range(instances):
                state = jax.tree_util.tree_map(lambda x, m=m: x[m], inst)
                new = episodes_for(task, state, m, rng, profile=profile, condition=condition,
                                   structural_per_base=structural_per_base, p_lexical=p_lexical, budget=budget)
                if not new:
                    unplanned += 1
                    continue
                if images:
                    from mjx_world.render import render, save_png
                    rel = f"images/{act}_{m}.png"
                    save_png(render(task, state, width=width, height=height), str(out / rel))
                    for e in new:
                        e.image = rel
                eps += new
                good += verify(task, [e.xml for e in new], state, profile=profile).tolist()
            if not eps:
                summary["skipped"][act] = "no plan"
                continue
            good = np.array(good)
            split = splits[act]
            for e, g in zip(eps, good):
                if g:
                    files[split].write(json.dumps(record(e, split), ensure_ascii=False) + "\n")
                    summary["records"][split] += 1
            summary["rejected"] += int((~good).sum())
            summary["activities"][act] = {"split": split, "episodes": len(eps), "verified": int(good.sum()),
                                          "unplanned_instances": unplanned}
            if log:
                log(f"{act}: {int(good.sum())}/{len(eps)} verified ({split})")
    finally:
        for f in files.values():
            f.close()
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlm.dataset", description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", required=True, help="comma-separated activities / thesis task ids, 'thesis15', or a file")
    ap.add_argument("--instances", type=int, default=2, help="instances per activity (0 = canonical)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--no-images", action="store_true", help="skip rendering (records carry image: null)")
    ap.add_argument("--profile", default="omnigibson", choices=("omnigibson", "strict"))
    ap.add_argument("--prompt", default="cot", choices=("cot", "zero-shot"))
    ap.add_argument("--structural", type=int, default=1, help="structurally augmented episodes per base episode")
    ap.add_argument("--lexical", type=float, default=0.5, help="fraction of episodes rewritten lexically")
    ap.add_argument("--budget", type=int, default=500, help="planner: expanded states per instance")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.tasks == "thesis15":
        from bench.thesis.tasks import THESIS15_ACTIVITIES
        tasks = list(THESIS15_ACTIVITIES)
    elif Path(args.tasks).is_file():
        tasks = [t.strip() for t in Path(args.tasks).read_text().split() if t.strip()]
    else:
        tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    summary = build(tasks, args.out, instances=args.instances, images=not args.no_images, profile=args.profile,
                    condition=args.prompt, seed=args.seed, structural_per_base=args.structural,
                    p_lexical=args.lexical, budget=args.budget, log=lambda s: print(s, file=sys.stderr))
    print(json.dumps({"records": summary["records"], "rejected": summary["rejected"],
                      "skipped": summary["skipped"]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
