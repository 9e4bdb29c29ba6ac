"""The thesis' 40 recorded prompts (20 tasks x 2 conditions), returned byte for byte."""
from __future__ import annotations

import functools
import json
import re

from bench.thesis.tasks import PROMPTS_FILE as THESIS_PROMPTS

from .layout import Prompt, check_condition


@functools.lru_cache(maxsize=1)
def thesis_records() -> tuple[dict, ...]:
    """The 40 recorded prompts as dicts (task, activity, condition, prompt, instruction, ...)."""
    with open(THESIS_PROMPTS, encoding="utf-8") as fh:
        return tuple(json.loads(line) for line in fh if line.strip())


def _split_list(text: str) -> tuple[str, ...]:
    """'[A(obj), B(obj)]' or 'a, b' -> items (commas inside parentheses do not split)."""
    body = text.strip()
    if body.startswith("[") and body.endswith("]"):
        body = body[1:-1]
    items, depth, cur = [], 0, ""
    for ch in body:
        depth += ch == "("
        depth -= ch == ")"
        if ch == "," and depth == 0:
            items.append(cur.strip())
            cur = ""
        else:
            cur += ch
    if cur.strip():
        items.append(cur.strip())
    return tuple(items)


def thesis_prompt(task: str, condition: str = "cot") -> Prompt:
    """The recorded prompt of a thesis task id (or its activity name) and condition, unchanged."""
    check_condition(condition)
    for r in thesis_records():
        if (r["task"] == task or r["activity"] == task) and r["condition"] == condition:
            rooms = re.search(r"The robot is in a scene with these rooms: (.*)\.\n", r["prompt"])
            return Prompt(
                text=r["prompt"], task=r["task"], activity=r["activity"], condition=condition,
                instruction=r["instruction"], allowed_actions=_split_list(r["allowed_actions"]),
                available_objects=_split_list(r["available_objects"]),
                rooms=tuple(x.strip() for x in rooms.group(1).split(",")) if rooms else (), source="thesis",
            )
    raise KeyError(f"no thesis prompt for task {task!r} ({condition})")
