"""Lexical augmentation (in place): synonyms, solitary variants and two-parameter placement forms, with the
XML comments and the Allowed Actions list rewritten to match."""
from __future__ import annotations

import random
from dataclasses import replace
from typing import Sequence

from vlm.prompts import ACTION_ORDER

from .tree import Node, Tree, comment_for, leaves
from .vocabulary import PLACEMENTS, SOLITARY, SYNONYMS, TWO_PARAMS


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
        if r < p_solitary and SOLITARY.get(p):
            names[p] = rng.choice(SOLITARY[p])
            kinds.add("solitary")
        elif r < p_solitary + p_synonym and SYNONYMS.get(p):
            names[p] = rng.choice(SYNONYMS[p])
            kinds.add("synonym")
    two = {p for p in prims if p in PLACEMENTS and p in TWO_PARAMS and rng.random() < p_two_param}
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
            spec = TWO_PARAMS[p]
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
    order = {p: i for i, p in enumerate(ACTION_ORDER)}
    out = []
    for p in sorted(set(canonical), key=lambda p: (order.get(p, len(order)), p)):
        w = names.get(p, p)
        if p in two_param:
            out.append(f"{w}(obj, {TWO_PARAMS[p]['param2_name']})")
        elif p == "RELEASE":
            out.append(f"{w}()")
        else:
            out.append(f"{w}(obj)")
    return tuple(out)
