"""One planned instance -> candidate records: the planner's plan, the prompt's object names, the rule-made
scene_analysis, the base tree and its augmentations, prompt and answer texts."""
from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from bench.planner import object_name, plan
from mjx_world.names import resolve_name
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from vlm.prompts import (SIMPLEST_SEQUENCE, assistant_text, display_names, generated_prompt, instruction,
                         needed_actions)

from .lexicon import allowed_action_list, lexical_augment
from .structure import Augmented, augment, choose_structure
from .tree import comment_for, linear_tree, to_xml
from .vocabulary import PLACEMENTS


def object_names_for_prompt(task, slots: Sequence[int], profile: str) -> dict[int, str]:
    """Slot -> the prompt's name for it (``vlm.prompts.display_names``) where the world resolves that name
    back to the slot, else the planner's resolvable name."""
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
