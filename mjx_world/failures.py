"""Stable failure reason codes of the symbolic world (ints + names).

A primitive returns ``(state, status, failure_code)``; the code says *why* it failed (``NONE`` when it
succeeded). The ints are stable: reports, traces and ``bench`` store them, so only append new codes.
"""
from __future__ import annotations

#: (code name, one-line meaning); the index is the code.
_CODES = (
    ("none", "the primitive succeeded"),
    ("hand_full", "GRASP while the hand already holds a different object (OG: 'hand is already full')"),
    ("hand_empty", "the primitive needs a held object and the hand is empty"),
    ("not_openable", "OPEN/CLOSE on an object without an open state"),
    ("not_toggleable", "TOGGLE_ON/OFF on an object without a toggled-on state"),
    ("container_closed", "strict: placing into / grasping from a closed container"),
    ("object_unknown", "the argument names no object of the scene (unresolved name)"),
    ("not_reachable", "strict: the agent is not near the object it manipulates"),
    ("holding_blocks_action", "OPEN/CLOSE/TOGGLE while holding an object"),
    ("unknown_primitive", "the action ID is not an executable primitive"),
    ("not_implemented", "a declared primitive the executor cannot run (ghost primitive)"),
    ("missing_argument", "the primitive needs an object argument and none was given"),
    ("no_state_change", "reserved: OmniGibson's post-condition error; the symbolic world never produces it"),
    ("not_graspable", "strict: GRASP of a fixed object (furniture, floor) or of the agent"),
    ("noise", "injected action failure (NoiseConfig)"),
    ("placement_failed", "the placement target is the held object itself (nowhere to place)"),
    ("tool_required", "WIPE/CUT/SOAK_*: the held object is not a suitable tool"),
    ("target_lacks_ability", "WIPE/CUT/SOAK_*/PLACE_NEAR_HEATING_ELEMENT: the target lacks the ability"),
    ("no_particles", "WIPE: nothing covers the target; SOAK_UNDER: the source produces nothing now (toggle it "
                     "on); SOAK_INSIDE: the container holds no particles"),
    ("tool_cannot_remove", "WIPE/SOAK_*: the held tool cannot remove any of those particles"),
    ("tool_not_ready", "WIPE/SOAK_*: the tool could remove them but not in its current state (it must be "
                       "toggled on, or saturated with a cleaner first, or is already saturated with them)"),
    ("target_in_hand", "strict: WIPE/SOAK_*/CUT aimed at the object in hand (a rag cannot wipe itself)"),
)

NAMES: tuple[str, ...] = tuple(n for n, _ in _CODES)
DESCRIPTIONS: dict[str, str] = dict(_CODES)
BY_NAME: dict[str, int] = {n: i for i, n in enumerate(NAMES)}

NONE = BY_NAME["none"]
HAND_FULL = BY_NAME["hand_full"]
HAND_EMPTY = BY_NAME["hand_empty"]
NOT_OPENABLE = BY_NAME["not_openable"]
NOT_TOGGLEABLE = BY_NAME["not_toggleable"]
CONTAINER_CLOSED = BY_NAME["container_closed"]
OBJECT_UNKNOWN = BY_NAME["object_unknown"]
NOT_REACHABLE = BY_NAME["not_reachable"]
HOLDING_BLOCKS_ACTION = BY_NAME["holding_blocks_action"]
UNKNOWN_PRIMITIVE = BY_NAME["unknown_primitive"]
NOT_IMPLEMENTED = BY_NAME["not_implemented"]
MISSING_ARGUMENT = BY_NAME["missing_argument"]
NO_STATE_CHANGE = BY_NAME["no_state_change"]
NOT_GRASPABLE = BY_NAME["not_graspable"]
NOISE = BY_NAME["noise"]
PLACEMENT_FAILED = BY_NAME["placement_failed"]
TOOL_REQUIRED = BY_NAME["tool_required"]
TARGET_LACKS_ABILITY = BY_NAME["target_lacks_ability"]
NO_PARTICLES = BY_NAME["no_particles"]
TOOL_CANNOT_REMOVE = BY_NAME["tool_cannot_remove"]
TOOL_NOT_READY = BY_NAME["tool_not_ready"]
TARGET_IN_HAND = BY_NAME["target_in_hand"]


def name(code: int) -> str:
    """The stable name of an integer failure code."""
    return NAMES[int(code)]


#: Failure class (docs/architecture.md) of a world failure reason, for verdicts.
FAILURE_CLASS: dict[int, str] = {
    OBJECT_UNKNOWN: "unknown_object",
    UNKNOWN_PRIMITIVE: "unknown_primitive",
    MISSING_ARGUMENT: "bad_parameters",
}


def failure_class(code: int) -> str:
    """The verdict failure class of a failed primitive: ``precondition`` unless the reason is a naming one."""
    return FAILURE_CLASS.get(int(code), "precondition")
