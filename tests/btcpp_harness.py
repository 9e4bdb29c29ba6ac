"""Drive the real BehaviorTree.CPP (behaviortreepy = BT.CPP 4.8.2) with scripted leaves.

Each leaf type is registered once per harness: ``action`` with ``register_simple_action``,
``condition`` with ``register_simple_condition``, ``stateful`` with
``register_simple_stateful_action``. Every call of a tick function / ``onStart`` / ``onRunning``
consumes the next status of that instance's script (cursor per node uid; the last status repeats) and
is recorded with the instance's label (its registered ID, or its ``name``). Halts are not calls.
A BT.CPP exception ends the trace with an ``ERROR`` row.
"""
from __future__ import annotations

import behaviortreepy as bt

from bt_compile import scripted
from bt_compile import status as st

_TO_BT = {st.RUNNING: bt.NodeStatus.RUNNING, st.SUCCESS: bt.NodeStatus.SUCCESS, st.FAILURE: bt.NodeStatus.FAILURE,
          st.SKIPPED: bt.NodeStatus.SKIPPED, st.IDLE: bt.NodeStatus.IDLE}
_FROM_BT = {v: k for k, v in _TO_BT.items()}


class Harness:
    """A behaviortreepy factory with scripted leaf types ``{leaf ID: action|condition|stateful}``."""

    def __init__(self, leaf_types: dict[str, str]):
        self.factory = bt.BehaviorTreeFactory()
        self.types = dict(leaf_types)
        self.by = "name"
        self.script: dict[str, list[int]] = {}
        self.cursor: dict[int, int] = {}
        self.calls: list[str] = []
        for lid, kind in self.types.items():
            self._register(lid, kind)

    def _call(self, lid: str, node) -> "bt.NodeStatus":
        label = lid if self.by == "id" else node.name()
        seq = self.script.get(label, [st.SUCCESS])
        k = self.cursor.get(node.uid(), 0)
        self.cursor[node.uid()] = k + 1
        self.calls.append(label)
        return _TO_BT[seq[min(k, len(seq) - 1)]]

    def _register(self, lid: str, kind: str):
        call = lambda node, lid=lid: self._call(lid, node)  # noqa: E731
        if kind in ("action", "sync"):
            self.factory.register_simple_action(lid, call)
        elif kind == "condition":
            self.factory.register_simple_condition(lid, call)
        elif kind == "stateful":
            self.factory.register_simple_stateful_action(lid, call, call, lambda node: None)
        else:
            raise ValueError(kind)

    def run(self, xml: str, script: dict, n_ticks: int, *, mode: str = "exactly_once", by: str = "name",
            stop_at_done: bool = False) -> list[tuple[str, list[str]]]:
        """Rows ``(root status name, [labels called])`` for ``n_ticks`` ticks (fewer after ERROR or, with
        ``stop_at_done``, after the first non-RUNNING status)."""
        self.by = by
        self.script = {k: scripted.parse_script(v) for k, v in script.items()}
        self.cursor = {}
        tree = self.factory.create_tree_from_text(xml)
        tick = tree.tick_exactly_once if mode == "exactly_once" else tree.tick_once
        rows = []
        for _ in range(n_ticks):
            self.calls = []
            try:
                status = st.name(_FROM_BT[tick()])
            except Exception:  # BT.CPP LogicError / RuntimeError
                rows.append(("ERROR", self.calls))
                break
            rows.append((status, self.calls))
            if stop_at_done and status != "RUNNING":
                break
        del tree
        return rows
