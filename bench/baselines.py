"""Throughput baselines: the same compiled trees and world semantics, one episode at a time in Python.

Both drivers execute exactly what the JAX path executes: they are built from the compiled
:class:`bt_compile.program.TickProgram` (node kinds, child order, decorator parameters, leaf ids and resolved
argument slots), so name resolution and leaf classification cannot differ. The leaves call the plain-Python
reference world (:class:`mjx_world.reference.ReferenceWorld`, driven by the same semantics table as the JAX
world):

* ``btcpp``: the real BehaviorTree.CPP 4.8 through ``behaviortreepy``. Every leaf ID is registered as a simple
  action (condition, stateful action) whose callback calls ``ReferenceWorld.execute``. The binding cannot
  declare ports, so the XML given to BT.CPP names each leaf instance ``L<n>`` (``n`` = its program index) and
  the callback looks its primitive and argument slots up by that name. One BT.CPP tree is built per program
  and reused across episodes (BT.CPP resets finished nodes itself), the most favourable setting for it.
* ``py_trees``: py_trees 2.6 behaviours (Sequence/Selector with memory, Retry, Inverter, ...) whose leaves
  call the same world. py_trees' ``Retry`` retries on the next tick where BT.CPP loops within the tick: the
  leaf sequence and the verdict are the same, the tick count is not.

An episode: a fresh reference world from the instance's initial state (the reset), then root ticks until the
status is not RUNNING or ``max_ticks`` is reached; the verdict is the BDDL goal (the thesis' success rule)
plus the root status.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from bt_compile import library
from bt_compile import status as S
from bt_compile.nodes import BUILTINS, Kind
from mjx_world.reference import ReferenceWorld

DRIVERS = ("btcpp", "py_trees")

#: interpreter kind -> BT.CPP v4 builtin name (first registered name of that kind)
_BUILTIN_NAME: dict[int, str] = {}
for _name, _t in BUILTINS.items():
    if _t.kind is not None:
        _BUILTIN_NAME.setdefault(int(_t.kind), _name)
_LEAF_KINDS = (int(Kind.ACTION), int(Kind.CONDITION), int(Kind.STATEFUL_ACTION))


@dataclass(frozen=True)
class TreeNode:
    """One node of a program, rebuilt as a tree: kind, leaf id, argument slots, params, children."""

    index: int
    kind: int
    leaf_id: int
    args: tuple[int, ...]
    param: tuple[int, int]
    children: tuple["TreeNode", ...]

    @property
    def is_leaf(self) -> bool:
        return self.kind in _LEAF_KINDS

    @property
    def primitive(self) -> str:
        """Leaf name the world executes (``UNKNOWN`` for an unknown leaf, which fails when ticked)."""
        return library.name_of(self.leaf_id) or "UNKNOWN"


@dataclass(frozen=True)
class EpisodeOutcome:
    """Outcome of one episode: root status (``bt_compile.status`` int), goal, ticks, leaf calls (conditions
    included), primitive executions (the JAX path's ``n_actions``) and the last failing primitive's code."""

    bt_status: int
    goal_satisfied: bool
    ticks: int
    leaf_executions: int
    primitive_executions: int = 0
    fail_code: int = 0

    @property
    def success(self) -> bool:
        return self.goal_satisfied


@dataclass(frozen=True)
class BaselineRun:
    """Episodes of one driver over M instances, with the wall time of the episode loop (resets included)."""

    driver: str
    episodes: tuple[EpisodeOutcome, ...]
    seconds: float

    @property
    def episodes_per_s(self) -> float:
        return len(self.episodes) / self.seconds

    @property
    def leaf_executions_per_s(self) -> float:
        """Primitive executions (world steps) per second: the JAX path's ``leaf_executions`` (``n_actions``)."""
        return sum(e.primitive_executions for e in self.episodes) / self.seconds

    @property
    def leaf_calls_per_s(self) -> float:
        """Leaf callbacks per second, condition leaves included."""
        return sum(e.leaf_executions for e in self.episodes) / self.seconds

    def figures(self) -> dict:
        return {"episodes_per_s": self.episodes_per_s, "leaf_executions_per_s": self.leaf_executions_per_s,
                "leaf_calls_per_s": self.leaf_calls_per_s, "instances": len(self.episodes), "seconds": self.seconds,
                "success_rate": float(np.mean([e.success for e in self.episodes])) if self.episodes else 0.0}


# ------------------------------------------------------------------------------------------ program -> tree
def program_tree(program) -> TreeNode:
    """Rebuild the node tree of one unbatched ``TickProgram`` (pre-order arrays -> nested nodes)."""
    kind = np.asarray(program.kind)
    parent = np.asarray(program.parent)
    position = np.asarray(program.position)
    leaf_id = np.asarray(program.leaf_id)
    args = np.asarray(program.args)
    param = np.asarray(program.param)
    n = int(np.asarray(program.n_nodes))
    if kind.ndim != 1:
        raise ValueError("program_tree needs an unbatched program")

    def build(i: int) -> TreeNode:
        kids = sorted((j for j in range(n) if parent[j] == i), key=lambda j: position[j])
        return TreeNode(i, int(kind[i]), int(leaf_id[i]), tuple(int(a) for a in args[i]),
                        (int(param[i, 0]), int(param[i, 1])), tuple(build(j) for j in kids))

    return build(0)


def leaves(root: TreeNode) -> list[TreeNode]:
    """User leaves of ``root`` in pre-order."""
    out, stack = [], [root]
    while stack:
        node = stack.pop()
        if node.is_leaf:
            out.append(node)
        stack.extend(reversed(node.children))
    return out


class WorldSlot:
    """The world the leaves act on; the episode loop swaps it (:meth:`start`), the leaf callbacks read it.
    Counts leaf calls and primitive executions and keeps the last failing primitive's code, as the JAX world
    leaf does."""

    def __init__(self):
        self.start(None)

    def start(self, world) -> None:
        self.world = world
        self.leaf_executions = 0
        self.primitive_executions = 0
        self.fail_code = 0

    def execute(self, node: TreeNode) -> int:
        self.leaf_executions += 1
        status, code = self.world.execute(node.primitive, node.args)
        if node.kind != int(Kind.CONDITION):
            self.primitive_executions += 1
            if code:
                self.fail_code = int(code)
        return int(status)

    def episode(self, bt_status: int, ticks: int) -> EpisodeOutcome:
        """The finished episode's record (the goal is evaluated on the world now)."""
        return EpisodeOutcome(bt_status, bool(self.world.goal_satisfied()), ticks, self.leaf_executions,
                       self.primitive_executions, self.fail_code)


class DictWorld:
    """The smallest world a leaf can act on: a dict counting (primitive, first argument); every primitive
    succeeds, every condition holds, no goal. BehaviorTree.CPP over it (``btcpp_dict``) measures what the tree
    machinery costs per episode with no world semantics at all (issue 13's reference: the JAX path should run
    at least as many episodes per second as that)."""

    def __init__(self):
        self.facts: dict = {}

    def execute(self, primitive, args):
        key = (primitive, args[0] if len(args) else -1)
        self.facts[key] = self.facts.get(key, 0) + 1
        return S.SUCCESS, 0

    def goal_satisfied(self) -> bool:
        return False


# ------------------------------------------------------------------------------------------ BT.CPP
_PARAM_PORTS = {int(Kind.RETRY): ("num_attempts",), int(Kind.REPEAT): ("num_cycles",),
                int(Kind.PARALLEL): ("success_count", "failure_count"), int(Kind.PARALLEL_ALL): ("max_failures",),
                int(Kind.TIMEOUT): ("msec",), int(Kind.DELAY): ("delay_msec",), int(Kind.SLEEP): ("msec",)}


def btcpp_xml(root: TreeNode) -> str:
    """BT.CPP v4 XML of a rebuilt program: builtins with their parameters, leaves ``<ID name="L<index>"/>``."""
    def emit(node: TreeNode) -> str:
        if node.is_leaf:   # compact v4 form (behaviortreepy rejects <Condition ID=..> under ReactiveSequence)
            return f'<{_leaf_type(node)} name="L{node.index}"/>'
        name = _BUILTIN_NAME[node.kind]
        ports = _PARAM_PORTS.get(node.kind, ())
        if node.kind == int(Kind.RUN_ONCE):
            attrs = f' then_skip="{"true" if node.param[0] else "false"}"'
        else:
            attrs = "".join(f' {p}="{node.param[k]}"' for k, p in enumerate(ports))
        inner = "".join(emit(c) for c in node.children)
        return f"<{name}{attrs}>{inner}</{name}>" if node.children else f"<{name}{attrs}/>"

    return ('<root BTCPP_format="4" main_tree_to_execute="MainTree"><BehaviorTree ID="MainTree">'
            f"{emit(root)}</BehaviorTree></root>")


def _leaf_type(node: TreeNode) -> str:
    return node.primitive if node.leaf_id >= 0 else "UNKNOWN"


class BtcppDriver:
    """One program as a BehaviorTree.CPP tree whose leaves call the world in ``slot``."""

    def __init__(self, program):
        import behaviortreepy as bt
        self._bt = bt
        root = program_tree(program)
        self.slot = WorldSlot()
        table = {f"L{n.index}": n for n in leaves(root)}
        to_bt = {S.SUCCESS: bt.NodeStatus.SUCCESS, S.FAILURE: bt.NodeStatus.FAILURE,
                 S.RUNNING: bt.NodeStatus.RUNNING}
        slot = self.slot

        def tick(node):
            return to_bt.get(slot.execute(table[node.name()]), bt.NodeStatus.FAILURE)

        factory = bt.BehaviorTreeFactory()
        for leaf_type, kind in {(_leaf_type(n), n.kind) for n in table.values()}:
            if kind == int(Kind.CONDITION):
                factory.register_simple_condition(leaf_type, tick)
            elif kind == int(Kind.STATEFUL_ACTION):
                factory.register_simple_stateful_action(leaf_type, tick, tick)
            else:
                factory.register_simple_action(leaf_type, tick)
        self.xml = btcpp_xml(root)
        self.tree = factory.create_tree_from_text(self.xml)
        self._factory = factory  # keeps the callbacks alive
        self._running = bt.NodeStatus.RUNNING
        self._from_bt = {bt.NodeStatus.SUCCESS: S.SUCCESS, bt.NodeStatus.FAILURE: S.FAILURE,
                         bt.NodeStatus.RUNNING: S.RUNNING, bt.NodeStatus.IDLE: S.IDLE,
                         bt.NodeStatus.SKIPPED: S.SKIPPED}

    def run(self, world, max_ticks: int) -> EpisodeOutcome:
        self.slot.start(world)
        status, ticks = self._running, 0
        while status == self._running and ticks < max_ticks:
            status = self.tree.tick_once()
            ticks += 1
        if status == self._running:
            self.tree.halt_tree()
        return self.slot.episode(self._from_bt[status], ticks)


# ------------------------------------------------------------------------------------------ py_trees
class PyTreesDriver:
    """One program as a py_trees tree whose leaves call the world in ``slot``."""

    def __init__(self, program):
        import py_trees
        self._pt = py_trees
        self.slot = WorldSlot()
        self.root = self._build(program_tree(program))
        self.root.setup_with_descendants()
        st = py_trees.common.Status
        self._from_pt = {st.SUCCESS: S.SUCCESS, st.FAILURE: S.FAILURE, st.RUNNING: S.RUNNING, st.INVALID: S.IDLE}

    def _build(self, node: TreeNode):
        pt = self._pt
        name = f"n{node.index}"
        kids = [self._build(c) for c in node.children]
        k = node.kind
        if node.is_leaf:
            return _pt_leaf(pt, self.slot, node)
        if k in (int(Kind.SEQUENCE), int(Kind.SEQUENCE_WITH_MEMORY)):
            return pt.composites.Sequence(name, memory=True, children=kids)
        if k == int(Kind.REACTIVE_SEQUENCE):
            return pt.composites.Sequence(name, memory=False, children=kids)
        if k == int(Kind.FALLBACK):
            return pt.composites.Selector(name, memory=True, children=kids)
        if k == int(Kind.REACTIVE_FALLBACK):
            return pt.composites.Selector(name, memory=False, children=kids)
        if k == int(Kind.RETRY):
            n = node.param[0] if node.param[0] >= 0 else 2**31 - 1
            return pt.decorators.Retry(name, kids[0], num_failures=max(n, 1))
        if k == int(Kind.REPEAT):
            return pt.decorators.Repeat(name, kids[0], num_success=node.param[0])
        if k == int(Kind.INVERTER):
            return pt.decorators.Inverter(name, kids[0])
        if k == int(Kind.FORCE_SUCCESS):
            return pt.decorators.FailureIsSuccess(name, kids[0])
        if k == int(Kind.FORCE_FAILURE):
            return pt.decorators.SuccessIsFailure(name, kids[0])
        if k == int(Kind.ALWAYS_SUCCESS):
            return pt.behaviours.Success(name)
        if k == int(Kind.ALWAYS_FAILURE):
            return pt.behaviours.Failure(name)
        raise NotImplementedError(f"py_trees baseline: no mapping for {_BUILTIN_NAME.get(k, k)}")

    def run(self, world, max_ticks: int) -> EpisodeOutcome:
        self.slot.start(world)
        running = self._pt.common.Status.RUNNING
        ticks = 0
        while ticks < max_ticks:
            self.root.tick_once()
            ticks += 1
            if self.root.status != running:
                break
        if self.root.status == running:
            self.root.stop(self._pt.common.Status.INVALID)
        return self.slot.episode(self._from_pt[self.root.status], ticks)


def _pt_leaf(pt, slot: WorldSlot, node: TreeNode):
    to_pt = {S.SUCCESS: pt.common.Status.SUCCESS, S.FAILURE: pt.common.Status.FAILURE,
             S.RUNNING: pt.common.Status.RUNNING}

    class WorldLeaf(pt.behaviour.Behaviour):
        def update(self):
            return to_pt.get(slot.execute(node), pt.common.Status.FAILURE)

    return WorldLeaf(f"L{node.index}")


# ------------------------------------------------------------------------------------------ episodes
def reference_world(task, profile: str, state, statics=None):
    """A fresh :class:`mjx_world.reference.ReferenceWorld` of ``task`` under ``profile`` in ``state`` (a
    ``WorldState``, e.g. one instance of the JAX generator): the baselines' reset. ``statics``: the task's
    ``WorldStatics``, built once per task by the caller (building them is ~15x the rest of a reset)."""
    return ReferenceWorld(task, profile, state, statics=statics)


def make_driver(driver: str, program):
    """A driver (``btcpp`` or ``py_trees``) for one unbatched program."""
    if driver == "btcpp":
        return BtcppDriver(program)
    if driver == "py_trees":
        return PyTreesDriver(program)
    raise ValueError(f"unknown driver {driver!r}; expected one of {DRIVERS}")


def run_baseline(driver: str, program, initial_states: Sequence, new_world: Callable, *,
                 max_ticks: int = 1000) -> BaselineRun:
    """Run ``program`` on every initial state, one episode at a time; ``new_world(state)`` is the reset.

    The timed loop covers the resets and the episodes, not building the tree.
    """
    drv = make_driver(driver, program)
    t0 = time.perf_counter()
    episodes = tuple(drv.run(new_world(s), max_ticks) for s in initial_states)
    return BaselineRun(driver, episodes, time.perf_counter() - t0)
