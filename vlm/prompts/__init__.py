"""The thesis' two prompt styles (zero-shot and chain-of-thought) and the two-turn conversation format.

* For the thesis' 20 tasks (`00_turning_on_radio` ... `19_outfit_a_basic_toolbox`) `build_prompt` returns the
  recorded prompt byte for byte (bench/thesis/data/thesis_prompts.jsonl, MIT, see NOTICE.md there).
* For any other BEHAVIOR-1K activity it generates a prompt of the same structure from the bddl problem
  (an `mjx_world.task.TaskSpec`): the common header (role, output format, constraints), the rooms, an
  instruction rendered from the goal expression, the allowed actions derived from the goal's predicates
  and the states they need (inside(x, c) needs PLACE_INSIDE, plus OPEN/CLOSE when c is openable), the
  scene's objects, and for CoT a numbered `Workflow` and the "simplest Sequence" line.

Text only: importing this module needs neither torch nor the simulator (TaskSpec is duck-typed).
Every thesis prompt starts with the marker line `__RAW__` (the thesis' inference server passed such a prompt
through unwrapped); `Prompt.text` keeps it, `Prompt.model_text` (what the model is shown) drops it.

Modules: :mod:`~vlm.prompts.layout` (the thesis' prompt layout), :mod:`~vlm.prompts.thesis` (the recorded
prompts), :mod:`~vlm.prompts.goal_words` (object names and the goal in words), :mod:`~vlm.prompts.actions`
(the primitives a goal needs, the CoT workflow), :mod:`~vlm.prompts.generated` (a prompt for any activity),
:mod:`~vlm.prompts.chat` (the two-turn conversation format).
"""
from __future__ import annotations

from .actions import PREDICATE_ACTIONS, GroundAtom, ground_goal, needed_actions, workflow_steps
from .chat import SCENE_KEYS, assistant_text, chat_messages, render_chat, scene_analysis_yaml, without_images
from .generated import build_prompt, generated_prompt, multi_instance_example
from .goal_words import available_objects, display_names, goal_text, instruction
from .layout import (ACTION_ORDER, CONDITIONS, DEFAULT_EXAMPLE, HEADER, RAW_MARKER, SIMPLEST_SEQUENCE, Prompt,
                     render_prompt)
from .thesis import _split_list, thesis_prompt, thesis_records
