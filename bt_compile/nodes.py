"""Registry of BehaviorTree.CPP v4 builtin node types: category, ports, child counts, interpreter kind.

The integer ``kind`` is what a ``TickProgram`` stores per node; the interpreter dispatches on it.
User leaves (primitives, conditions, scripted test leaves) are not registered here: they compile to
one of the three leaf kinds ``ACTION`` (sync), ``CONDITION`` and ``STATEFUL_ACTION``.
"""
from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum


class Kind(IntEnum):
    NONE = 0  # padding slot
    # leaves
    ACTION = 1  # SyncAction: may not return RUNNING
    CONDITION = 2
    STATEFUL_ACTION = 3
    ALWAYS_SUCCESS = 4
    ALWAYS_FAILURE = 5
    SLEEP = 6
    # controls
    SEQUENCE = 10
    SEQUENCE_WITH_MEMORY = 11
    REACTIVE_SEQUENCE = 12
    FALLBACK = 13
    REACTIVE_FALLBACK = 14
    PARALLEL = 15
    PARALLEL_ALL = 16
    IF_THEN_ELSE = 17
    WHILE_DO_ELSE = 18
    ASYNC_SEQUENCE = 19
    ASYNC_FALLBACK = 20
    # decorators
    INVERTER = 30
    FORCE_SUCCESS = 31
    FORCE_FAILURE = 32
    RETRY = 33
    REPEAT = 34
    KEEP_RUNNING_UNTIL_FAILURE = 35
    RUN_ONCE = 36
    TIMEOUT = 37
    DELAY = 38


LEAF, CONTROL, DECORATOR, SUBTREE = "leaf", "control", "decorator", "subtree"


@dataclass(frozen=True)
class Port:
    name: str
    type: str  # "int" | "unsigned" | "bool" | "status" | "string" | "script"
    default: str | None = None  # None: required (BT.CPP checks it only at first tick)


@dataclass(frozen=True)
class NodeType:
    name: str
    category: str
    kind: Kind | None  # None: recognised but not executable yet (blackboard nodes)
    ports: tuple[Port, ...] = ()
    min_children: int = 0
    max_children: int | None = 0  # None: unbounded
    blackboard: bool = False  # needs the blackboard model (rejected with a clear diagnostic for now)


def _control(name, kind, ports=(), lo=1, hi=None, bb=False):
    return NodeType(name, CONTROL, kind, tuple(ports), lo, hi, bb)


def _decorator(name, kind, ports=(), bb=False):
    return NodeType(name, DECORATOR, kind, tuple(ports), 1, 1, bb)


def _leaf(name, kind, ports=(), bb=False):
    return NodeType(name, LEAF, kind, tuple(ports), 0, 0, bb)


BUILTINS: dict[str, NodeType] = {t.name: t for t in (
    _control("Sequence", Kind.SEQUENCE),
    _control("SequenceWithMemory", Kind.SEQUENCE_WITH_MEMORY),
    _control("ReactiveSequence", Kind.REACTIVE_SEQUENCE),
    _control("Fallback", Kind.FALLBACK),
    _control("ReactiveFallback", Kind.REACTIVE_FALLBACK),
    _control("AsyncSequence", Kind.ASYNC_SEQUENCE),
    _control("AsyncFallback", Kind.ASYNC_FALLBACK),
    _control("Parallel", Kind.PARALLEL, (Port("success_count", "int", "-1"), Port("failure_count", "int", "1"))),
    _control("ParallelAll", Kind.PARALLEL_ALL, (Port("max_failures", "int", "1"),)),
    _control("IfThenElse", Kind.IF_THEN_ELSE, lo=2, hi=3),
    _control("WhileDoElse", Kind.WHILE_DO_ELSE, lo=2, hi=3),
    *[_control(f"Switch{n}", None, (Port("variable", "string"),) + tuple(Port(f"case_{i}", "string") for i in range(1, n + 1)),
               lo=n + 1, hi=n + 1, bb=True) for n in range(2, 7)],
    _decorator("Inverter", Kind.INVERTER),
    _decorator("ForceSuccess", Kind.FORCE_SUCCESS),
    _decorator("ForceFailure", Kind.FORCE_FAILURE),
    _decorator("RetryUntilSuccessful", Kind.RETRY, (Port("num_attempts", "int"),)),
    _decorator("Repeat", Kind.REPEAT, (Port("num_cycles", "int"),)),
    _decorator("KeepRunningUntilFailure", Kind.KEEP_RUNNING_UNTIL_FAILURE),
    _decorator("RunOnce", Kind.RUN_ONCE, (Port("then_skip", "bool", "true"),)),
    _decorator("Timeout", Kind.TIMEOUT, (Port("msec", "unsigned"),)),
    _decorator("Delay", Kind.DELAY, (Port("delay_msec", "unsigned"),)),
    _decorator("Precondition", None, (Port("if", "script"), Port("else", "status", "FAILURE")), bb=True),
    _decorator("SkipUnlessUpdated", None, (Port("entry", "string"),), bb=True),
    _decorator("WaitValueUpdate", None, (Port("entry", "string"),), bb=True),
    *[_decorator(f"Loop{t}", None, (Port("queue", "string"), Port("value", "string"), Port("if_empty", "status", "SUCCESS")), bb=True)
      for t in ("Int", "Bool", "Double", "String")],
    _leaf("AlwaysSuccess", Kind.ALWAYS_SUCCESS),
    _leaf("AlwaysFailure", Kind.ALWAYS_FAILURE),
    _leaf("Sleep", Kind.SLEEP, (Port("msec", "unsigned"),)),
    _leaf("Script", None, (Port("code", "script"),), bb=True),
    _leaf("ScriptCondition", None, (Port("code", "script"),), bb=True),
    _leaf("SetBlackboard", None, (Port("value", "string"), Port("output_key", "string")), bb=True),
    _leaf("UnsetBlackboard", None, (Port("key", "string"),), bb=True),
    _leaf("WasEntryUpdated", None, (Port("entry", "string"),), bb=True),
)}

#: Explicit-form tags: ``<Action ID="X">`` etc. The category is not checked against the type (BT.CPP).
EXPLICIT_TAGS = ("Action", "Condition", "Control", "Decorator", "SubTree")

#: v3 / misspelled names models write, with the v4 node BT.CPP would need (all rejected by BT.CPP v4
#: unless built with USE_V3_COMPATIBLE_NAMES; reported with the suggested replacement).
V3_NAMES = {
    "SequenceStar": "SequenceWithMemory",
    "FallbackStar": "Fallback",
    "RetryUntilSuccesful": "RetryUntilSuccessful",
    "SubTreePlus": "SubTree",
    "BlackboardCheckInt": "Precondition",
    "BlackboardCheckDouble": "Precondition",
    "BlackboardCheckString": "Precondition",
    "BlackboardCheckBool": "Precondition",
}

#: Attributes BT.CPP reserves on every node (never ports).
RESERVED_ATTRS = ("name", "ID", "_autoremap", "_failureIf", "_successIf", "_skipIf", "_while",
                  "_onSuccess", "_onFailure", "_onHalted", "_post")
#: Reserved attributes that need the blackboard/script model.
SCRIPT_ATTRS = ("_failureIf", "_successIf", "_skipIf", "_while", "_onSuccess", "_onFailure", "_onHalted", "_post")

#: The thesis' executor (docs/omnigibson-semantics.md §d) accepts only these control/decorator tags;
#: any other tag (and Inverter/ForceSuccess/ForceFailure, whose construction raises) fails its parse.
THESIS_EXECUTOR_NODES = ("Sequence", "Fallback", "Parallel", "RetryUntilSuccessful", "Timeout", "Action", "SubTree")
THESIS_EXECUTOR_COMPACT = ("NAVIGATE_TO", "GRASP", "RELEASE", "PLACE_ON_TOP", "PLACE_INSIDE", "PLACE_NEXT_TO",
                           "OPEN", "CLOSE", "TOGGLE_ON", "TOGGLE_OFF", "WIPE", "CUT", "SOAK_UNDER", "SOAK_INSIDE",
                           "PLACE_NEAR_HEATING_ELEMENT")


def lookup(name: str) -> NodeType | None:
    return BUILTINS.get(name)
