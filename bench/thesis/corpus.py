"""Recorded model outputs: the thesis' 216 episodes (embedded) and user JSONL corpora.

Why: a sweep must be able to score outputs it did not sample itself, the thesis' recorded runs first of all
(``--model replay``), and any API model's outputs written to a JSONL file (``--corpus FILE``). Both become
the same :class:`Record`, grouped per task x condition x model with the attempts in ``experiment`` order
(the thesis' attempt number; README: experiment 1 is not always the first run in time, but it is the
attempt SR counts).

The embedded corpus ``bench/thesis/data/thesis_outputs.jsonl`` is ``outputs.jsonl`` of the thesis' repository (MIT,
see ``bench/thesis/data/NOTICE.md``) with the OmniGibson verdict merged in as ``recorded`` for the 8 tasks whose
verdicts were released (``verdicts-calibration.jsonl``). Rebuild it with
``python -m bench.thesis.corpus --rebuild THESIS_EPISODES_DIR``.

A user line needs ``task`` or ``activity``, ``model``, and ``output`` or ``bt_xml``; optional ``condition``
(default ``cot``), ``experiment`` (default: order of appearance within its group), ``id``,
``inference_s``. A line that is not a JSON object, or lacks a field, is kept as a :class:`Problem`, never an
exception; a line with an empty text is a record (it gets the verdict ``no_xml``).
"""
from __future__ import annotations

import argparse
import json
from collections import defaultdict
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Iterable, Mapping

from bench.jsonl import json_objects

#: Thesis model keys -> display names (Table 10's rows).
MODEL_NAMES: Mapping[str, str] = {
    "adapter": "Gemma-3-4B FT",
    "qwen25": "Qwen2.5-VL-3B FT",
    "smolvlm2": "SmolVLM2-500M FT",
    "gpt5": "GPT-5",
}
CONDITIONS = ("cot", "zero-shot")
EMBEDDED = "thesis_outputs.jsonl"


@dataclass(frozen=True)
class Record:
    """One recorded model output.

    ``task`` is the thesis task id (``14_carrying_in_groceries``) or, for user corpora without one, the
    activity name; ``activity`` the BEHAVIOR-1K activity. ``bt_xml`` is the XML that was executed (the
    thesis' extraction, hand-edited in 4 episodes), ``output`` the full model text (None for 9 thesis
    episodes). ``recorded`` is OmniGibson's verdict where released (``success``, ``bt_success``,
    ``ticks``, ``satisfied``, ``unsatisfied``, ``reason``).
    """

    id: str
    task: str
    activity: str
    condition: str
    model: str
    experiment: int
    output: str | None
    bt_xml: str | None
    recorded: Mapping | None = None
    object_mapping: Mapping | None = None
    inference_s: float | None = None
    source: str = "thesis"

    def text(self, which: str = "executed") -> str:
        """The text to compile: ``executed`` = the executed XML when known, else the output; ``output`` =
        the model's full text when known (raw extraction), else the executed XML."""
        first, second = (self.bt_xml, self.output) if which == "executed" else (self.output, self.bt_xml)
        for t in (first, second):
            if isinstance(t, str):
                return t
        return ""


@dataclass(frozen=True)
class Problem:
    """A corpus line that could not become a record (kept for the report)."""

    source: str
    line: int
    reason: str
    raw: str = ""


@dataclass
class Corpus:
    records: list[Record] = field(default_factory=list)
    problems: list[Problem] = field(default_factory=list)

    def groups(self) -> dict[tuple[str, str, str], list[Record]]:
        """(task, condition, model) -> records sorted by experiment."""
        return group(self.records)

    def models(self) -> list[str]:
        return sorted({r.model for r in self.records}, key=_model_order)

    def select(self, *, model: str | None = None, tasks: Iterable[str] | None = None,
               conditions: Iterable[str] | None = None) -> "Corpus":
        """Records of one model (``None``: all), of tasks named by task id or activity, of conditions."""
        keep_tasks = None if tasks is None else set(tasks)
        keep_conds = None if conditions is None else set(conditions)
        recs = [r for r in self.records
                if (model is None or r.model == model)
                and (keep_tasks is None or r.task in keep_tasks or r.activity in keep_tasks)
                and (keep_conds is None or r.condition in keep_conds)]
        return Corpus(recs, list(self.problems))


def display_name(model: str) -> str:
    """The one display name of a model key, used by the CSVs (``model_name``), the terminal and the report:
    the thesis' name for its model keys (:data:`MODEL_NAMES`), else the key itself."""
    return MODEL_NAMES.get(model, model)


def _model_order(m: str) -> tuple[int, str]:
    order = list(MODEL_NAMES)
    return (order.index(m) if m in order else len(order), m)


def group(records: Iterable[Record]) -> dict[tuple[str, str, str], list[Record]]:
    out: dict[tuple[str, str, str], list[Record]] = defaultdict(list)
    for r in records:
        out[(r.task, r.condition, r.model)].append(r)
    return {key: sorted(v, key=lambda r: (r.experiment, r.id)) for key, v in sorted(out.items())}


def _record_from_dict(d: dict, source: str) -> Record:
    return Record(
        id=str(d["id"]), task=str(d["task"]), activity=str(d["activity"]), condition=str(d["condition"]),
        model=str(d["model"]), experiment=int(d["experiment"]), output=d.get("output"), bt_xml=d.get("bt_xml"),
        recorded=d.get("recorded"), object_mapping=d.get("object_mapping"),
        inference_s=d.get("inference_s"), source=source,
    )


def load_thesis() -> Corpus:
    """The embedded 216 thesis episodes (with recorded verdicts for 8 tasks)."""
    text = resources.files("bench.thesis").joinpath("data", EMBEDDED).read_text(encoding="utf-8")
    recs = [_record_from_dict(json.loads(line), "thesis") for line in text.splitlines() if line.strip()]
    return Corpus(recs, [])


def load_jsonl(path: str | Path) -> Corpus:
    """A user corpus (module docstring for the fields). Bad lines become :class:`Problem` entries."""
    path = Path(path)
    records: list[Record] = []
    problems: list[Problem] = []
    counters: dict[tuple[str, str, str], int] = defaultdict(int)
    with open(path, encoding="utf-8", errors="replace") as fh:
        for lineno, raw, d, problem in json_objects(fh):
            if problem:
                problems.append(Problem(str(path), lineno, problem, raw[:200]))
                continue
            task = d.get("task") or d.get("activity")
            activity = d.get("activity") or _activity_of(task)
            model = d.get("model")
            if not task or not model:
                problems.append(Problem(str(path), lineno, "needs task or activity, and model", raw[:200]))
                continue
            output, bt_xml = d.get("output"), d.get("bt_xml")
            output = output if isinstance(output, str) else None
            bt_xml = bt_xml if isinstance(bt_xml, str) else None
            if output is None and bt_xml is None:
                problems.append(Problem(str(path), lineno, "no output/bt_xml text: scored as an empty output",
                                        raw[:200]))
                output = ""
            condition = str(d.get("condition") or "cot")
            key = (str(task), condition, str(model))
            counters[key] += 1
            try:
                experiment = int(d["experiment"]) if d.get("experiment") is not None else counters[key]
            except (TypeError, ValueError):
                experiment = counters[key]
            inf = d.get("inference_s")
            records.append(Record(
                id=str(d.get("id") or f"{task}/{condition}/{model}/{experiment}"), task=str(task),
                activity=str(activity), condition=condition, model=str(model), experiment=experiment,
                output=output, bt_xml=bt_xml, recorded=d.get("recorded"),
                inference_s=float(inf) if isinstance(inf, (int, float)) else None, source=str(path),
            ))
    return Corpus(records, problems)


def _activity_of(task: str | None) -> str | None:
    """``14_carrying_in_groceries`` -> ``carrying_in_groceries``; an activity name stays as it is."""
    if not task:
        return task
    head, _, rest = str(task).partition("_")
    return rest if head.isdigit() and rest else str(task)


def build_embedded(episodes_dir: str | Path, out: str | Path) -> int:
    """Write the embedded corpus from ``outputs.jsonl`` + ``verdicts-calibration.jsonl``; returns lines."""
    episodes_dir = Path(episodes_dir)
    verdicts = {}
    for line in (episodes_dir / "verdicts-calibration.jsonl").read_text(encoding="utf-8").splitlines():
        if line.strip():
            v = json.loads(line)
            verdicts[v.pop("id")] = v
    n = 0
    with open(out, "w", encoding="utf-8") as fh:
        for line in (episodes_dir / "outputs.jsonl").read_text(encoding="utf-8").splitlines():
            if not line.strip():
                continue
            d = json.loads(line)
            d["recorded"] = verdicts.get(d["id"])
            fh.write(json.dumps(d, ensure_ascii=False) + "\n")
            n += 1
    return n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.thesis.corpus", description=__doc__.split("\n\n")[0])
    ap.add_argument("--rebuild", metavar="EPISODES_DIR", help="rebuild the embedded corpus from this folder")
    args = ap.parse_args(argv)
    if args.rebuild:
        out = Path(__file__).resolve().parent / "data" / EMBEDDED
        print(f"wrote {build_embedded(args.rebuild, out)} records to {out}")
        return 0
    c = load_thesis()
    for (task, cond, model), recs in c.groups().items():
        print(task, cond, model, [r.experiment for r in recs])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
