"""The thesis' prompt layout: the common header, the conditions, the allowed-actions order, :class:`Prompt`
and ``render_prompt``."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence


CONDITIONS = ("cot", "zero-shot")

RAW_MARKER = "__RAW__\n"

HEADER = (
    RAW_MARKER
    + "ROLE: Embodied Planner\n"
    "GOAL: Analyze the scene and generate a valid BehaviorTree.CPP XML plan.\n"
    "INPUTS:\n"
    "- Scene Image: The current visual observation of the robot workspace\n"
    "- Instruction: plain text description of the task to perform\n"
    "- Allowed Actions: the ONLY actions you can use. Do NOT invent or use actions outside this list.\n"
    "- Allowed Conditions (optional): list of conditions for precondition checks, if provided.\n"
    "OUTPUT FORMAT:\n"
    "scene_analysis:\n"
    '  target: "<main object to manipulate, snake_case>"\n'
    '  destination: "<where to place object, snake_case or empty>"\n'
    '  expanded_instruction: "<instruction with scene details>"\n'
    '  scene_context: "<initial state observations>"\n'
    '  expected_sequence: "<action plan in natural language>"\n'
    "Plan:\n"
    '<root main_tree_to_execute="MainTree">\n'
    "  ...\n"
    "</root>\n"
    "CONSTRAINTS:\n"
    "1. Analysis First: You MUST output the scene_analysis block before the XML.\n"
    "2. Consistency: The XML must follow the analysis (target/destination).\n"
    "3. Schema: Output ONLY the keys shown above; do NOT add extra keys.\n"
    "4. Strict Compliance: Use ONLY actions from Allowed Actions. Never hallucinate or invent actions not in the list.\n"
    "5. Multiple Instances: When manipulating multiple objects of the same type, use numbered suffixes "
    "(e.g., {example}) to distinguish each instance in the XML plan."
)

DEFAULT_EXAMPLE = "object_1, object_2, object_3"

SIMPLEST_SEQUENCE = "Generate the simplest Sequence plan without Fallback nodes."

# Canonical order of the allowed-actions list (the thesis prompts list them in this order).
ACTION_ORDER = (
    "NAVIGATE_TO", "GRASP", "PLACE_INSIDE", "PLACE_ON_TOP", "PLACE_NEXT_TO", "OPEN", "CLOSE", "TOGGLE_ON",
    "TOGGLE_OFF", "WIPE", "CUT", "SOAK_UNDER", "SOAK_INSIDE", "PLACE_NEAR_HEATING_ELEMENT", "POUR", "FOLD",
    "UNFOLD", "HANG", "SCREW", "PUSH", "FLIP", "RELEASE",
)


@dataclass(frozen=True)
class Prompt:
    """One prompt and the fields it was built from."""

    text: str  # full text, starting with the __RAW__ marker line like the thesis' files
    task: str  # thesis task id or the activity name
    activity: str
    condition: str  # "cot" or "zero-shot"
    instruction: str
    allowed_actions: tuple[str, ...]  # "NAVIGATE_TO(obj)", ...
    available_objects: tuple[str, ...]
    rooms: tuple[str, ...] = ()
    source: str = "generated"  # "thesis" (recorded text) or "generated"
    allowed_conditions: tuple[str, ...] = ()
    constraints: tuple[str, ...] = ()

    @property
    def model_text(self) -> str:
        """What the model is shown: the text without the __RAW__ marker line."""
        return self.text[len(RAW_MARKER):] if self.text.startswith(RAW_MARKER) else self.text

    @property
    def action_names(self) -> tuple[str, ...]:
        return tuple(a.split("(")[0].strip() for a in self.allowed_actions)


def check_condition(condition: str) -> None:
    if condition not in CONDITIONS:
        raise ValueError(f"unknown prompt condition {condition!r}; choose one of {CONDITIONS} (--prompt)")


def render_prompt(
    *,
    instruction: str,
    allowed_actions: Sequence[str],
    available_objects: Sequence[str],
    rooms: Sequence[str] = (),
    condition: str = "cot",
    workflow: str | Sequence[str] | None = None,
    allowed_conditions: Sequence[str] = (),
    constraints: Sequence[str] = (),
    example: str = DEFAULT_EXAMPLE,
    simplest_sequence: bool = True,
) -> str:
    """The thesis' standard prompt layout (tasks 00, 01, 05, 08, 10-12 use exactly this layout).

    `workflow` (CoT only) is one line, or a list of steps that is numbered 1., 2., ...; `constraints` become
    CONSTRAINT lines (structural augmentation), `allowed_conditions` an `Allowed Conditions:` list.
    """
    check_condition(condition)
    parts = [HEADER.replace("{example}", example)]
    if rooms:
        parts.append(f"\n\nThe robot is in a scene with these rooms: {', '.join(rooms)}.")
    parts.append(f"\n\nInstruction: {instruction}\n")
    parts.append(f"\nAllowed Actions: [{', '.join(allowed_actions)}]\n")
    if allowed_conditions:
        parts.append(f"Allowed Conditions: [{', '.join(allowed_conditions)}]\n")
    parts.append(f"Available Objects: {', '.join(available_objects)}\n")
    for c in constraints:
        parts.append(f"CONSTRAINT: {c}\n")
    if condition == "cot":
        if workflow:
            if isinstance(workflow, str):
                parts.append(f"\nWorkflow: {workflow}\n")
            else:
                steps = "".join(f"{i}. {s}\n" for i, s in enumerate(workflow, 1))
                parts.append(f"\nWorkflow:\n{steps}")
        if simplest_sequence:
            parts.append(f"{SIMPLEST_SEQUENCE}\n")
    return "".join(parts)
