"""What ``--tasks`` names: thesis task ids, bddl activities, ``thesis15``, ``runnable``, ``all`` or a file of
names (:func:`resolve_tasks`); an unknown name is refused with the closest valid ones (:class:`TaskError`)."""
from __future__ import annotations

import difflib
from pathlib import Path
from typing import Sequence

from bddl.activity import get_all_activities

from bench.thesis import tasks as tt
from mjx_world import coverage

from .sources import TaskRef


# ------------------------------------------------------------------------------------------------ tasks
def resolve_tasks(spec: str) -> list[TaskRef]:
    """``thesis15`` | ``all`` | a comma list of thesis task ids / activity names | a file with one per line."""
    spec = (spec or "thesis15").strip()
    if spec == "thesis15":
        return [TaskRef(t, tt.ACTIVITY_OF[t]) for t in tt.THESIS15]
    if spec == "all":
        return [_task_ref(a) for a in _runnable_activities()]
    p = Path(spec)
    if p.is_file():
        names = [ln.split("#", 1)[0].strip() for ln in p.read_text(encoding="utf-8").splitlines()]
        names = [n for n in names if n]
    else:
        names = [n.strip() for n in spec.split(",") if n.strip()]
    if not names:
        raise TaskError(f"--tasks {spec!r} names no task")
    check_task_names(names)
    out, seen = [], set()
    for n in names:
        ref = _task_ref(n)
        if ref.task not in seen:
            seen.add(ref.task)
            out.append(ref)
    return out


#: --lexical -> bt_compile's lexical mode of primitive names
LEXICAL = {"strict": "exact", "lenient": "lenient"}


class TaskError(ValueError):
    """``--tasks`` names something that is no task (the message says which, and what is close)."""


def known_task_names() -> list[str]:
    """Every name ``--tasks`` accepts: the thesis task ids and their activities, and bddl's activities."""
    names = set(tt.prompt_tasks()) | set(tt.prompt_tasks().values())
    try:
        names |= set(get_all_activities())
    except Exception:  # pragma: no cover - a bddl without its activity list: thesis names only
        pass
    return sorted(names)


def check_task_names(names: Sequence[str]) -> None:
    """:class:`TaskError` for the first name that is no task, with the closest valid names (difflib)."""
    known = known_task_names()
    known_set = set(known)
    for n in names:
        if n not in known_set:
            close = difflib.get_close_matches(n, known, n=3, cutoff=0.6)
            hint = f"; did you mean {', '.join(close)}?" if close else "; give a BEHAVIOR-1K activity (turning_on_radio) or a thesis task id (00_turning_on_radio)"
            raise TaskError(f"unknown task {n!r}{hint}")


def _task_ref(name: str) -> TaskRef:
    prompt_tasks = tt.prompt_tasks()
    if name in prompt_tasks:
        return TaskRef(name, prompt_tasks[name])
    by_activity = {a: t for t, a in prompt_tasks.items()}
    if name in by_activity:
        return TaskRef(by_activity[name], name)
    return TaskRef(name, name)


def _runnable_activities() -> list[str]:
    """Every activity mjx_world.coverage reports as loading and running (problem 0)."""
    return list(coverage.report(0)["runnable_activities"])
