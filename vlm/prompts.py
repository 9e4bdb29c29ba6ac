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
"""

from __future__ import annotations

import functools
import json
import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from bench.thesis.tasks import PROMPTS_FILE as THESIS_PROMPTS, prompt_tasks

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

# goal predicate -> (primitives when it must hold, primitives when it must not hold)
PREDICATE_ACTIONS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "inside": (("GRASP", "PLACE_INSIDE"), ("GRASP", "PLACE_ON_TOP")),
    "ontop": (("GRASP", "PLACE_ON_TOP"), ("GRASP", "PLACE_ON_TOP")),
    "nextto": (("GRASP", "PLACE_NEXT_TO"), ("GRASP", "PLACE_ON_TOP")),
    "under": ((), ()),  # the primitive library has no PLACE_UNDER
    "toggled_on": (("TOGGLE_ON",), ("TOGGLE_OFF",)),
    "open": (("OPEN",), ("CLOSE",)),
    "covered": (("GRASP", "SOAK_UNDER"), ("GRASP", "WIPE")),
    "saturated": (("GRASP", "SOAK_UNDER"), ()),
    "stained": ((), ("GRASP", "WIPE")),
    "dusty": ((), ("GRASP", "WIPE")),
    "sliced": (("GRASP", "CUT"), ()),
    "diced": (("GRASP", "CUT"), ()),
    "cooked": (("GRASP", "PLACE_NEAR_HEATING_ELEMENT"), ()),
    "hot": (("GRASP", "PLACE_NEAR_HEATING_ELEMENT"), ()),
    "filled": (("GRASP", "POUR"), ()),
    "contains": (("GRASP", "POUR"), ()),
    "folded": (("FOLD",), ("UNFOLD",)),
    "unfolded": (("UNFOLD",), ("FOLD",)),
    "draped": (("GRASP", "HANG"), ()),
    "attached": (("GRASP", "HANG"), ()),
}

_PHRASE = {
    "inside": "inside", "ontop": "on top of", "nextto": "next to", "under": "under", "overlaid": "laid over",
    "covered": "covered with", "filled": "filled with", "saturated": "soaked with",
    "attached": "attached to", "draped": "draped over",
}
_UNARY = {"toggled_on": ("turned on", "turned off"), "open": ("open", "closed"), "folded": ("folded", "unfolded"),
          "unfolded": ("unfolded", "folded")}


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


# --------------------------------------------------------------------------------------------- thesis prompts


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
    _check_condition(condition)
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


def _check_condition(condition: str) -> None:
    if condition not in CONDITIONS:
        raise ValueError(f"unknown prompt condition {condition!r}; choose one of {CONDITIONS} (--prompt)")


# ------------------------------------------------------------------------------------------------- rendering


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
    _check_condition(condition)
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


# ---------------------------------------------------------------------------------------- generated prompts


def _term_slot(task, term: str) -> int | None:
    name = term.lstrip("?")
    try:
        return task.object_names.index(name)
    except ValueError:
        return None


def display_names(task) -> dict[int, str]:
    """Slot -> the name the prompt uses: the generic name, `generic_<n>` where several share it.

    Fixed scenery that repeats (two floors) is listed once under its generic name. Every name is in the
    task's alias table, so `mjx_world.names` resolves it back to its slot.
    """
    structure = task.is_structure   # the scene's doors: not BDDL objects, not listed
    present = [i for i in range(task.n_objects)
               if task.object_names[i] and bool(task.default_present[i]) and not bool(task.is_agent[i])
               and not bool(structure[i])]
    counts: dict[str, int] = {}
    for i in present:
        counts[task.generic_names[i]] = counts.get(task.generic_names[i], 0) + 1
    out: dict[int, str] = {}
    for i in present:
        g = task.generic_names[i]
        num = re.search(r"_(\d+)$", task.object_names[i])
        if counts[g] > 1 and not bool(task.is_fixed[i]) and num:
            out[i] = f"{g}_{num.group(1)}"
        else:
            out[i] = g
    return out


def available_objects(task) -> tuple[str, ...]:
    """The scene's objects, sorted, each listed once (the thesis' "Available Objects")."""
    return tuple(sorted(set(display_names(task).values())))


def _generic_of_synset(synset: str) -> str:
    return synset.split(".")[0].replace("__", "_")


def _name(task, term: str, env: Mapping[str, str], names: Mapping[int, str]) -> str:
    if term in env:
        return env[term]
    slot = _term_slot(task, term)
    if slot is not None and slot in names:
        return f"the {names[slot]}"
    return term.lstrip("?").split(".")[0].replace("__", "_")


def _atom_text(task, atom: Sequence, env, names, positive: bool) -> str:
    pred, args = atom[0], atom[1:]
    a = _name(task, args[0], env, names) if args else ""
    if pred == "real" and len(args) == 1:
        return f"{a} {'exists' if positive else 'no longer exists'}"
    if pred == "contains" and len(args) == 2:
        return f"{a} {'contains' if positive else 'does not contain'} {_name(task, args[1], env, names)}"
    if len(args) == 1:
        if pred in _UNARY:
            return f"{a} is {_UNARY[pred][0 if positive else 1]}"
        return f"{a} is {'' if positive else 'not '}{pred.replace('_', ' ')}"
    b = _name(task, args[1], env, names)
    return f"{a} is {'' if positive else 'not '}{_PHRASE.get(pred, pred.replace('_', ' '))} {b}"


def goal_text(task, expr: Any = None, env: Mapping[str, str] | None = None, positive: bool = True) -> str:
    """English for a bddl goal expression (nested tuples, as in `TaskSpec.goal_raw`)."""
    names = display_names(task)
    env = dict(env or {})
    if expr is None:
        parts = [goal_text(task, e, env) for e in task.goal_raw]
        return _join(parts, "and")
    head = expr[0]
    if head == "and":
        return _join([goal_text(task, e, env, positive) for e in expr[1:]], "and" if positive else "or")
    if head == "or":
        return _join([goal_text(task, e, env, positive) for e in expr[1:]], "or" if positive else "and")
    if head == "not":
        return goal_text(task, expr[1], env, not positive)
    if head == "imply":
        return f"if {goal_text(task, expr[1], env)}, then {goal_text(task, expr[2], env, positive)}"
    if head in ("forall", "exists"):
        var, syn = expr[1][0], expr[1][2]
        generic = _generic_of_synset(syn)
        word = "every" if (head == "forall") == positive else ("an" if generic[:1] in "aeiou" else "a")
        env[var] = f"{word} {generic}"
        return goal_text(task, expr[2], env, positive)
    if head == "forn":
        n, var, syn = expr[1][0], expr[2][0], expr[2][2]
        env[var] = f"{n} {_generic_of_synset(syn)}(s)"
        return goal_text(task, expr[3], env, positive)
    if head in ("forpairs", "fornpairs"):
        off = 2 if head == "fornpairs" else 1
        count = f"{expr[1][0]} " if head == "fornpairs" else "each "
        v1, s1, v2, s2 = expr[off][0], expr[off][2], expr[off + 1][0], expr[off + 1][2]
        env[v1] = f"{count}{_generic_of_synset(s1)}"
        env[v2] = f"its own {_generic_of_synset(s2)}"
        return goal_text(task, expr[off + 2], env, positive)
    return _atom_text(task, expr, env, names, positive)


def _join(parts: list[str], word: str) -> str:
    parts = [p for p in parts if p]
    if len(parts) <= 1:
        return "".join(parts)
    return ", ".join(parts[:-1]) + f" {word} " + parts[-1]


def instruction(task) -> str:
    """The generated instruction: the goal in words."""
    text = goal_text(task)
    return f"Make sure that {text}." if text else "Explore the scene."


@dataclass(frozen=True)
class GroundAtom:
    pred: str
    args: tuple[int, ...]  # object slots
    positive: bool


def ground_goal(task, expr: Any = None, env: Mapping[str, int] | None = None, positive: bool = True) -> list[GroundAtom]:
    """One way to satisfy the goal as ground atoms: forall/forpairs expand over their domains, exists picks
    the first candidate, forn the first n, or its first branch (used for allowed actions and the workflow)."""
    env = dict(env or {})
    if expr is None:
        out: list[GroundAtom] = []
        for e in task.goal_raw:
            out.extend(ground_goal(task, e, env))
        return out
    head = expr[0]
    if head == "and" or (head == "or" and not positive):
        return [a for e in expr[1:] for a in ground_goal(task, e, env, positive)]
    if head == "or" or (head == "and" and not positive):
        branches = [ground_goal(task, e, env, positive) for e in expr[1:]]
        for atoms in branches:  # the first branch the primitive library can bring about
            if atoms and all(_actionable(a) for a in atoms):
                return atoms
        return branches[0]
    if head == "not":
        return ground_goal(task, expr[1], env, not positive)
    if head == "imply":
        return ground_goal(task, expr[2], env, positive)
    if head in ("forall", "exists", "forn"):
        var_decl = expr[2] if head == "forn" else expr[1]
        body = expr[3] if head == "forn" else expr[2]
        slots = [int(i) for i in _domain_slots(task, var_decl[2])]
        if head == "exists":
            slots = slots[:1]
        elif head == "forn":
            slots = slots[: int(expr[1][0])]
        return [a for s in slots for a in ground_goal(task, body, {**env, var_decl[0]: s}, positive)]
    if head in ("forpairs", "fornpairs"):
        off = 2 if head == "fornpairs" else 1
        d1 = [int(i) for i in _domain_slots(task, expr[off][2])]
        d2 = [int(i) for i in _domain_slots(task, expr[off + 1][2])]
        pairs = list(zip(d1, d2))
        if head == "fornpairs":
            pairs = pairs[: int(expr[1][0])]
        return [a for s1, s2 in pairs
                for a in ground_goal(task, expr[off + 2], {**env, expr[off][0]: s1, expr[off + 1][0]: s2}, positive)]
    args = []
    for term in expr[1:]:
        slot = env.get(term)
        if slot is None:
            slot = _term_slot(task, term)
        if slot is None:
            return []
        args.append(slot)
    return [GroundAtom(expr[0], tuple(args), positive)]


def _actionable(atom: GroundAtom) -> bool:
    return bool(PREDICATE_ACTIONS.get(atom.pred, ((), ()))[0 if atom.positive else 1])


def _domain_slots(task, synset: str):
    import numpy as np

    dom = np.asarray(task.domain(synset)) & np.asarray(task.default_present, dtype=bool)
    return np.flatnonzero(dom)


def _is_openable(task, slot: int) -> bool:
    ab = task.abilities.get("openable")
    return bool(ab is not None and ab[slot])


def _initially_inside(task) -> dict[int, int]:
    """Object slot -> container slot for the init's inside literals."""
    return {lit.args[0]: lit.args[1] for lit in task.init if lit.pred == "inside" and lit.positive}


def needed_actions(task, atoms: Sequence[GroundAtom] | None = None) -> tuple[str, ...]:
    """The allowed actions: NAVIGATE_TO, each goal predicate's primitives, and the states they need
    (OPEN/CLOSE for openable destinations and for openable containers a moved object starts in)."""
    atoms = ground_goal(task) if atoms is None else atoms
    acts = {"NAVIGATE_TO"}
    start_in = _initially_inside(task)
    for atom in atoms:
        acts.update(PREDICATE_ACTIONS.get(atom.pred, ((), ()))[0 if atom.positive else 1])
        if atom.pred == "inside" and atom.positive and len(atom.args) == 2 and _is_openable(task, atom.args[1]):
            acts.update(("OPEN", "CLOSE"))
        if len(atom.args) == 2 and atom.pred in ("inside", "ontop", "nextto"):
            src = start_in.get(atom.args[0])
            if src is not None and _is_openable(task, src):
                acts.update(("GRASP", "OPEN", "CLOSE"))
    return tuple(a for a in ACTION_ORDER if a in acts)


_PLACE = {"inside": "PLACE_INSIDE", "ontop": "PLACE_ON_TOP", "nextto": "PLACE_NEXT_TO"}


def workflow_steps(task, atoms: Sequence[GroundAtom] | None = None) -> list[str]:
    """A numbered CoT decomposition (like Figure 16's), one step per goal atom, in a feasible order:
    open closed containers first, fill inner containers before moving them, close at the end."""
    atoms = ground_goal(task) if atoms is None else atoms
    names = display_names(task)
    nm = lambda s: names.get(s, task.generic_names[s])  # noqa: E731
    steps: list[str] = []
    opened: list[int] = []
    start_in = _initially_inside(task)
    placements = [a for a in atoms if a.positive and a.pred in _PLACE and len(a.args) == 2]
    moved = {a.args[0] for a in placements}
    # fill a container before it is moved itself (camera into container, then container into car)
    inner_first = [a for a in placements if a.args[1] in moved]
    rest = [a for a in placements if a.args[1] not in moved]
    for a in inner_first + rest:
        obj, dest = a.args
        for c in (start_in.get(obj), dest if a.pred == "inside" else None):
            if c is not None and _is_openable(task, c) and c not in opened and c in names:
                steps.append(f"NAVIGATE_TO({nm(c)}) → OPEN({nm(c)})")
                opened.append(c)
        steps.append(f"NAVIGATE_TO({nm(obj)}) → GRASP({nm(obj)}) → NAVIGATE_TO({nm(dest)}) → {_PLACE[a.pred]}({nm(dest)})")
    for a in atoms:
        if a.pred in _PLACE or len(a.args) != 1 or a.args[0] not in names:
            continue
        prims = PREDICATE_ACTIONS.get(a.pred, ((), ()))[0 if a.positive else 1]
        if a.pred == "open" and not a.positive and a.args[0] in opened:
            continue  # closed below
        if prims:
            steps.append(f"NAVIGATE_TO({nm(a.args[0])}) → " + " → ".join(f"{p}({nm(a.args[0])})" for p in prims
                                                                          if p != "GRASP"))
    for c in opened:
        steps.append(f"NAVIGATE_TO({nm(c)}) → CLOSE({nm(c)})")
    return list(dict.fromkeys(steps))  # objects listed under one name (two cabinets) give one step


def multi_instance_example(task) -> str:
    return DEFAULT_EXAMPLE


def generated_prompt(task, condition: str = "cot", *, task_id: str | None = None,
                     workflow: Sequence[str] | str | None = None, instruction_text: str | None = None,
                     allowed_actions: Sequence[str] | None = None, allowed_conditions: Sequence[str] = (),
                     constraints: Sequence[str] = ()) -> Prompt:
    """A prompt in the thesis' layout for any activity, from its TaskSpec (module docstring)."""
    _check_condition(condition)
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
    _check_condition(condition)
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


# ------------------------------------------------------------------------------------- the two-turn format

SCENE_KEYS = ("target", "destination", "expanded_instruction", "scene_context", "expected_sequence")


def scene_analysis_yaml(analysis: Mapping[str, Any]) -> str:
    """The assistant's `scene_analysis:` block, keys in the prompt's order, values double-quoted."""
    lines = ["scene_analysis:"]
    for k in SCENE_KEYS:
        v = str(analysis.get(k, "") or "")
        lines.append(f"  {k}: {json.dumps(v, ensure_ascii=False)}")
    return "\n".join(lines) + "\n"


def assistant_text(analysis: Mapping[str, Any], xml: str) -> str:
    """The assistant turn: scene_analysis YAML, `Plan:`, the BT XML (the prompt's OUTPUT FORMAT)."""
    return scene_analysis_yaml(analysis) + "Plan:\n" + xml.strip() + "\n"


def chat_messages(prompt_text: str, answer: str | None = None, *, family: str | None = None,
                  system: str | None = None, image: bool = True) -> list[dict]:
    """The conversation as chat messages: user = [image, prompt text], then (training) assistant = answer.

    One structure for all three families; their chat templates apply the quirks (Qwen's default system
    turn, Gemma's 'model' role, trimming and system-into-first-user merge, SmolVLM's 'User:'/'Assistant:').
    The image part comes first, as the thesis' user turn (and SmolVLM's template expects it there);
    `image=False` leaves it out (a text-only conversation, for records without an image).
    """
    if family is not None:
        from vlm.families import get_family

        get_family(family)
    msgs: list[dict] = []
    if system:
        msgs.append({"role": "system", "content": [{"type": "text", "text": system}]})
    parts = [{"type": "image"}] if image else []
    msgs.append({"role": "user", "content": parts + [{"type": "text", "text": prompt_text}]})
    if answer is not None:
        msgs.append({"role": "assistant", "content": [{"type": "text", "text": answer}]})
    return msgs


def without_images(messages: list[dict]) -> list[dict]:
    """The messages with every image part removed (a record whose image is null is text-only)."""
    out = []
    for m in messages:
        content = m["content"]
        if not isinstance(content, str):
            content = [c for c in content if c.get("type") != "image"]
        out.append({**m, "content": content})
    return out


def render_chat(processor, messages: list[dict], *, add_generation_prompt: bool) -> str:
    """Apply the processor's chat template (through its tokenizer, which needs no video processor)."""
    template = getattr(processor, "chat_template", None)
    tok = getattr(processor, "tokenizer", processor)
    return tok.apply_chat_template(messages, chat_template=template, tokenize=False,
                                   add_generation_prompt=add_generation_prompt)
