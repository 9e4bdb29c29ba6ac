"""Seeded random BehaviorTree.CPP trees with scripted leaves, for differential tests against BT.CPP.

Trees use every non-time-based builtin control and decorator (including Retry/Repeat -1 and RunOnce)
with valid child counts and Parallel thresholds, and leaves of three scripted kinds plus the builtin
AlwaysSuccess / AlwaysFailure. Leaf scripts are strings of status letters (``"RSF"``); sync actions
only get S/F (BT.CPP throws on RUNNING), conditions mostly S/F, stateful actions R/S/F.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from bt_compile import ast

CONTROLS = ("Sequence", "SequenceWithMemory", "ReactiveSequence", "Fallback", "ReactiveFallback",
            "AsyncSequence", "AsyncFallback", "Parallel", "ParallelAll", "IfThenElse", "WhileDoElse")
DECORATORS = ("Inverter", "ForceSuccess", "ForceFailure", "RetryUntilSuccessful", "Repeat",
              "KeepRunningUntilFailure", "RunOnce")
#: the node types of the flow class (bt_compile.flow): sync leaves only
FLOW_CONTROLS = ("Sequence", "ReactiveSequence", "Fallback", "ReactiveFallback", "IfThenElse", "WhileDoElse")
FLOW_DECORATORS = ("Inverter", "ForceSuccess", "ForceFailure", "RetryUntilSuccessful", "Repeat",
                   "KeepRunningUntilFailure")
#: scripted leaf kinds: compact tag in "name" mode, interpreter kind name
LEAF_TYPES = {"A": "action", "C": "condition", "R": "stateful"}


@dataclass(frozen=True)
class RandomCase:
    """A random tree, its leaf scripts and leaf kinds.

    With ``ids="name"`` leaves are ``<A|C|R name="nK"/>`` and ``scripts`` is keyed by instance name;
    with ``ids="id"`` every leaf is a stateful action with its own registered ID ``LK`` (IDs repeat
    sometimes: two instances of one ID share a script but not a cursor) and ``scripts`` is keyed by ID.
    """

    root: ast.Node
    scripts: dict[str, str]
    leaf_kinds: dict[str, str]  # leaf tag/ID -> action | condition | stateful

    @property
    def xml(self) -> str:
        return to_xml(self.root)


def _script(rng, letters: str) -> str:
    n = int(rng.integers(1, 5))
    return "".join(letters[int(rng.integers(len(letters)))] for _ in range(n))


def random_case(seed: int, *, max_nodes: int = 16, max_depth: int = 5, max_children: int = 4,
                ids: str = "name", allow_infinite: bool = True, flow: bool = False) -> RandomCase:
    """A random valid tree of at most ``max_nodes`` nodes (deterministic in ``seed``).

    ``allow_infinite=False`` excludes Retry/Repeat -1 (needed for ``tick_once``, which BT.CPP loops on
    forever around an always-failing child). ``flow=True`` draws only the node types of the flow class
    (:data:`FLOW_CONTROLS`, :data:`FLOW_DECORATORS`, AlwaysSuccess/AlwaysFailure, sync actions and conditions with
    S/F scripts); a loop decorator may still land under a reactive node (``bt_compile.flow.flow_ok`` says).
    """
    rng = np.random.default_rng(seed)
    while True:
        case = _attempt(rng, max_nodes, max_depth, max_children, ids, allow_infinite, flow)
        if size(case.root) <= max_nodes:
            return case


def _attempt(rng, max_nodes, max_depth, max_children, ids, allow_infinite, flow=False) -> RandomCase:
    controls, decorators = (FLOW_CONTROLS, FLOW_DECORATORS) if flow else (CONTROLS, DECORATORS)
    budget = [max_nodes]
    scripts: dict[str, str] = {}
    kinds: dict[str, str] = {}
    counter = [0]

    def leaf() -> ast.Node:
        budget[0] -= 1
        u = rng.random()
        if u < 0.06:
            return ast.Node(tag="AlwaysSuccess", id="AlwaysSuccess")
        if u < 0.12:
            return ast.Node(tag="AlwaysFailure", id="AlwaysFailure")
        k = counter[0]
        counter[0] += 1
        if ids == "id":
            reuse = scripts and rng.random() < 0.15
            lid = list(scripts)[int(rng.integers(len(scripts)))] if reuse else f"L{k}"
            if not reuse:
                scripts[lid] = _script(rng, "RRSF")
                kinds[lid] = "stateful"
            return ast.Node(tag=lid, id=lid)
        tag = "AC"[int(rng.choice(2, p=[0.6, 0.4]))] if flow else "ACR"[int(rng.choice(3, p=[0.3, 0.2, 0.5]))]
        name = f"n{k}"
        scripts[name] = _script(rng, {"A": "SF", "C": "SSFFR" if rng.random() < 0.1 and not flow else "SF", "R": "RRSF"}[tag])
        kinds[tag] = LEAF_TYPES[tag]
        return ast.Node(tag=tag, id=tag, attrs=(("name", name),))

    def node(depth: int) -> ast.Node:
        if depth >= max_depth or budget[0] <= 2 or (depth > 0 and rng.random() < 0.2 + 0.1 * depth):
            return leaf()
        budget[0] -= 1
        if rng.random() < 0.4:
            typ = decorators[int(rng.integers(len(decorators)))]
            attrs: tuple = ()
            lo = -1 if allow_infinite else 0
            if typ == "RetryUntilSuccessful":
                attrs = (("num_attempts", str(int(rng.integers(lo, 4)))),)
            elif typ == "Repeat":
                attrs = (("num_cycles", str(int(rng.integers(lo, 4)))),)
            elif typ == "RunOnce" and rng.random() < 0.5:
                attrs = (("then_skip", "false" if rng.random() < 0.5 else "true"),)
            return ast.Node(tag=typ, id=typ, attrs=attrs, children=(node(depth + 1),))
        typ = controls[int(rng.integers(len(controls)))]
        if typ in ("IfThenElse", "WhileDoElse"):
            n = int(rng.integers(2, 4))
        else:
            n = int(rng.integers(1, max_children + 1))
        n = max(1, min(n, budget[0])) if typ not in ("IfThenElse", "WhileDoElse") else n
        children = tuple(node(depth + 1) for _ in range(n))
        if typ == "ReactiveSequence":  # BT.CPP rejects more than one AsyncSequence child at build time
            first = next((i for i, c in enumerate(children) if c.tag == "AsyncSequence"), None)
            children = tuple(dataclasses.replace(c, tag="Sequence", id="Sequence")
                             if c.tag == "AsyncSequence" and i != first else c for i, c in enumerate(children))
        attrs = ()
        if typ == "Parallel":
            attrs = ()
            if rng.random() < 0.7:
                attrs += (("success_count", str(int(rng.integers(-n - 1, n + 1)))),)
            if rng.random() < 0.7:
                attrs += (("failure_count", str(int(rng.integers(-n - 1, n + 1)))),)
        elif typ == "ParallelAll" and rng.random() < 0.7:
            attrs = (("max_failures", str(int(rng.integers(-n - 1, n + 1)))),)
        return ast.Node(tag=typ, id=typ, attrs=attrs, children=children)

    root = node(0)
    return RandomCase(root=root, scripts=scripts, leaf_kinds=kinds)


def size(root: ast.Node) -> int:
    """Number of nodes."""
    return sum(1 for _ in root.walk())


def to_xml(root: ast.Node, tree_id: str = "Main") -> str:
    """A complete BT.CPP v4 document with ``root`` as the main tree (compact leaf form)."""

    def el(n: ast.Node) -> str:
        attrs = "".join(f" {k}={quoteattr(v)}" for k, v in n.attrs)
        if not n.children:
            return f"<{n.tag}{attrs}/>"
        return f"<{n.tag}{attrs}>" + "".join(el(c) for c in n.children) + f"</{n.tag}>"

    return f'<root BTCPP_format="4"><BehaviorTree ID="{tree_id}">{el(root)}</BehaviorTree></root>'
