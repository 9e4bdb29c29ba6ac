"""The thesis' BEHAVIOR-1K tasks: task ids <-> bddl activities, Table 9's fifteen, prompt objects, mappings.

Two task lists, both real: the thesis wrote prompts for 20 tasks (:func:`prompt_tasks`, ``00_turning_on_radio``
... ``19_outfit_a_basic_toolbox``) but recorded episodes for 16 of them (:func:`corpus_tasks`, :data:`TASKS`);
Table 9 evaluates 15 of those 16 (:data:`THESIS15`: task 11 has episodes but is not in Table 9).

Data shipped in ``bench/thesis/data`` (see NOTICE.md there): ``thesis_prompts.jsonl`` (the 40 prompts: 20 tasks
x CoT/zero-shot) and ``thesis_object_mapping.json`` (per task, the BDDL instance -> OmniGibson scene object map
recorded with the episodes). Rebuild both with ``python -m bench.thesis.tasks --rebuild THESIS_EPISODES_DIR``.
"""
from __future__ import annotations

import argparse
import collections
import functools
import json
import pathlib
import re
import shutil

DATA = pathlib.Path(__file__).parent / "data"
PROMPTS_FILE = DATA / "thesis_prompts.jsonl"
MAPPING_FILE = DATA / "thesis_object_mapping.json"

# Table 9 of the thesis (section 5.2.1) lists these fifteen activities, in its order. Task 11
# (putting_dishes_away_after_cleaning) has episodes in the corpus but is not in Table 9.
_TABLE9_ACTIVITIES = (
    "turning_on_radio", "picking_up_trash", "setting_mousetraps", "hiding_Easter_eggs", "bringing_in_wood",
    "moving_boxes_to_storage", "tidying_bedroom", "picking_up_toys", "putting_up_Christmas_decorations_inside",
    "preparing_lunch_box", "bringing_water", "outfit_a_basic_toolbox", "putting_away_Halloween_decorations",
    "loading_the_car", "carrying_in_groceries",
)


@functools.lru_cache(maxsize=1)
def prompts() -> tuple[dict, ...]:
    """The 40 recorded prompts (``task``, ``activity``, ``condition``, ``instruction``, ``allowed_actions``,
    ``available_objects``, ``prompt``)."""
    return tuple(json.loads(l) for l in PROMPTS_FILE.read_text().splitlines() if l.strip())


@functools.lru_cache(maxsize=1)
def object_mappings() -> dict[str, dict[str, str]]:
    """Task id -> recorded BDDL instance -> OmniGibson scene object (agent omitted: its name varies)."""
    return json.loads(MAPPING_FILE.read_text())


@functools.lru_cache(maxsize=1)
def prompt_tasks() -> dict[str, str]:
    """All 20 prompt task ids (``00_turning_on_radio`` ...) -> activity name."""
    return dict(sorted({p["task"]: p["activity"] for p in prompts()}.items()))


@functools.lru_cache(maxsize=1)
def corpus_tasks() -> dict[str, str]:
    """The 16 task ids with recorded episodes -> activity name (a subset of :func:`prompt_tasks`)."""
    return {t: prompt_tasks()[t] for t in sorted(object_mappings())}


def _table9() -> tuple[str, ...]:
    by_activity = {a: t for t, a in corpus_tasks().items()}
    return tuple(by_activity[a] for a in _TABLE9_ACTIVITIES)


_SHIPPED = PROMPTS_FILE.exists() and MAPPING_FILE.exists()   # False only before the first --rebuild
TASKS: dict[str, str] = corpus_tasks() if _SHIPPED else {}     # the 16 corpus task ids -> activity
ACTIVITY_OF = TASKS
TASK_OF = {a: t for t, a in TASKS.items()}
THESIS15: tuple[str, ...] = _table9() if _SHIPPED else ()     # task ids, Table 9 order
THESIS15_ACTIVITIES: tuple[str, ...] = _TABLE9_ACTIVITIES


def activity(task_or_activity: str) -> str:
    """``14_carrying_in_groceries`` or ``carrying_in_groceries`` -> ``carrying_in_groceries``."""
    return prompt_tasks().get(task_or_activity, task_or_activity)


def available_objects(task: str, condition: str = "cot") -> tuple[str, ...]:
    """The prompt's "Available Objects" list, as the model saw it."""
    for p in prompts():
        if p["task"] == task and p["condition"] == condition:
            return tuple(x.strip() for x in p["available_objects"].split(",") if x.strip())
    raise KeyError((task, condition))


def allowed_actions(task: str, condition: str = "cot") -> tuple[str, ...]:
    """The prompt's "Allowed Actions" names (without the ``(obj)`` parameter hint)."""
    for p in prompts():
        if p["task"] == task and p["condition"] == condition:
            return tuple(re.findall(r"\b([A-Z][A-Z_]*)\s*\(", p["allowed_actions"]))
    raise KeyError((task, condition))


def rebuild(episodes_dir: pathlib.Path) -> None:
    """Copy ``prompts.jsonl`` and derive the per-task object mapping from ``outputs.jsonl``."""
    DATA.mkdir(exist_ok=True)
    shutil.copyfile(episodes_dir / "prompts.jsonl", PROMPTS_FILE)
    votes: dict[str, dict[str, collections.Counter]] = collections.defaultdict(
        lambda: collections.defaultdict(collections.Counter))
    for line in (episodes_dir / "outputs.jsonl").read_text().splitlines():
        row = json.loads(line)
        for inst, obj in (row.get("object_mapping") or {}).items():
            if not inst.startswith("agent."):
                votes[row["task"]][inst][obj] += 1
    mapping = {t: {i: c.most_common(1)[0][0] for i, c in sorted(v.items())} for t, v in sorted(votes.items())}
    MAPPING_FILE.write_text(json.dumps(mapping, indent=1, sort_keys=True) + "\n")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rebuild", type=pathlib.Path, metavar="EPISODES_DIR")
    args = ap.parse_args(argv)
    if args.rebuild:
        rebuild(args.rebuild)
        for f in (prompts, object_mappings, prompt_tasks, corpus_tasks):
            f.cache_clear()
    for t in corpus_tasks():
        print(f"{t:48s} {corpus_tasks()[t]:45s} {'T9' if corpus_tasks()[t] in _TABLE9_ACTIVITIES else '  '} {', '.join(available_objects(t))}")


if __name__ == "__main__":
    main()
