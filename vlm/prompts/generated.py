"""A prompt in the thesis' layout for any BEHAVIOR-1K activity, and ``build_prompt`` (recorded where the thesis
has one, else generated)."""
from __future__ import annotations

from typing import Sequence

from bench.thesis.tasks import prompt_tasks

from .actions import ground_goal, needed_actions, workflow_steps
from .goal_words import available_objects, instruction
from .layout import DEFAULT_EXAMPLE, Prompt, check_condition, render_prompt
from .thesis import thesis_prompt


def multi_instance_example(task) -> str:
    return DEFAULT_EXAMPLE


def generated_prompt(task, condition: str = "cot", *, task_id: str | None = None,
                     workflow: Sequence[str] | str | None = None, instruction_text: str | None = None,
                     allowed_actions: Sequence[str] | None = None, allowed_conditions: Sequence[str] = (),
                     constraints: Sequence[str] = ()) -> Prompt:
    """A prompt in the thesis' layout for any activity, from its TaskSpec (module docstring)."""
    check_condition(condition)
    atoms = ground_goal(task)
    acts = tuple(allowed_actions) if allowed_actions is not None else tuple(f"{a}(obj)" for a in needed_actions(task, atoms))
    objs = available_objects(task)
    rooms = tuple(sorted(task.rooms))
    instr = instruction_text or instruction(task)
    if condition == "cot" and workflow is None:
        workflow = workflow_steps(task, atoms)
    text = render_prompt(instruction=instr, allowed_actions=acts, available_objects=objs, rooms=rooms,
                         condition=condition, workflow=workflow, allowed_conditions=allowed_conditions,
                         constraints=constraints)
    return Prompt(text=text, task=task_id or task.activity, activity=task.activity, condition=condition,
                  instruction=instr, allowed_actions=acts, available_objects=objs, rooms=rooms,
                  source="generated", allowed_conditions=tuple(allowed_conditions), constraints=tuple(constraints))


def build_prompt(task_or_activity: str, condition: str = "cot", *, task_spec=None, generated: bool = False) -> Prompt:
    """The prompt for a thesis task id / activity (recorded text) or any bddl activity (generated).

    `generated=True` generates even for a thesis task (to compare against the recorded one).
    """
    check_condition(condition)
    if not generated:
        try:
            return thesis_prompt(task_or_activity, condition)
        except KeyError:
            pass
    spec = task_spec
    if spec is None:
        from mjx_world.task import load_task

        spec = load_task(prompt_tasks().get(task_or_activity, task_or_activity))
    return generated_prompt(spec, condition, task_id=task_or_activity)
