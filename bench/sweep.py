"""``python -m bench.sweep``: sample k outputs per task x model x prompt, compile them, run each task's
samples on M randomized instances in one batched call, and write verdicts, a summary and a report.

Contract (docs/cli.md): ``python -m bench.sweep --model NAME --k K [--tasks ...]
[--instances M] [--prompt cot|zero-shot] --out DIR`` writes

* ``DIR/samples.jsonl``: every sample, appended (flush + fsync) as it is produced; a rerun with the same
  ``--out`` reads it back and samples only what is missing (resume);
* ``DIR/episodes.parquet`` (``.csv`` without pyarrow): one row per sample x instance with its verdict and,
  for every failing episode of every instance, its explanation (bench.explain: readable unmet BDDL terms,
  failing node / primitive / failure code / XML line, ``failure_cause``);
* ``DIR/instances.parquet``: per task x instance, what the generator randomized (mjx_world.terms);
  ``DIR/trees.jsonl``: the XML each sample compiled from (the report draws failing samples' trees);
* ``DIR/summary.csv``: one row per task x model x condition (``bt_valid, success_rate, pass_at_k,
  robustness_mean`` and the rest, :func:`summarize`), ``DIR/table10.csv`` per model x condition;
* ``DIR/report.md``, ``DIR/report.html`` and their PNG plots (bench.report); ``DIR/config.json``.

Verdicts come from the simulator (``--verdicts sim``, default) or, for the thesis' 8 released tasks, from the
OmniGibson verdicts recorded with the outputs (``--verdicts recorded``: instance 0 only, no simulation).
Instance 0 is the canonical instance (BDDL init as OmniGibson samples it, never noised); instances 1..M-1
come from the task's generator and run with the fitted outcome model (``mjx_world.outcomes``, docs/robustness.md;
``--outcomes none`` switches it off); ``--noise P`` replaces it by explicit uniform action-failure noise.

Speed (the README command, 214 samples x 15 tasks, must finish in under a minute on a fresh 2-core CPU):
almost all the time was per-task XLA compilation. Now :meth:`Simulator.prepare` compiles every sample first
and fixes the sweep's largest program and capacity buckets, so ONE compiled episode runner (fixed-size chunks
of flattened sample x instance rows, task tables as traced arguments; mjx_world.episodes) serves all tasks;
it draws every task's instances in one jitted call; the goal is evaluated on the host (NumPy) on the final
states. JAX's persistent compilation cache (``_persistent_cache``) is only an extra for repeated runs.

Nothing a sample contains stops the sweep: compile errors are verdicts; a crash in btbatch's own code for
one sample or task is recorded as the class ``error`` with its message.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Mapping, Sequence

import numpy as np

from . import explain, metrics, taxonomy
from .thesis.corpus import display_name
from .sources import Sample, Source, SourceError, TaskRef, make_source

SUMMARY_KEYS = ("task", "activity", "model", "condition")


# ------------------------------------------------------------------------------------------------ tasks
def resolve_tasks(spec: str) -> list[TaskRef]:
    """``thesis15`` | ``all`` | a comma list of thesis task ids / activity names | a file with one per line."""
    from bench.thesis import tasks as tt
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
    from bddl.activity import get_all_activities
    from bench.thesis import tasks as tt
    names = set(tt.prompt_tasks()) | set(tt.prompt_tasks().values())
    try:
        names |= set(get_all_activities())
    except Exception:  # pragma: no cover - a bddl without its activity list: thesis names only
        pass
    return sorted(names)


def check_task_names(names: Sequence[str]) -> None:
    """:class:`TaskError` for the first name that is no task, with the closest valid names (difflib)."""
    import difflib
    known = known_task_names()
    known_set = set(known)
    for n in names:
        if n not in known_set:
            close = difflib.get_close_matches(n, known, n=3, cutoff=0.6)
            hint = f"; did you mean {', '.join(close)}?" if close else "; give a BEHAVIOR-1K activity (turning_on_radio) or a thesis task id (00_turning_on_radio)"
            raise TaskError(f"unknown task {n!r}{hint}")


def _task_ref(name: str) -> TaskRef:
    from bench.thesis import tasks as tt
    prompt_tasks = tt.prompt_tasks()
    if name in prompt_tasks:
        return TaskRef(name, prompt_tasks[name])
    by_activity = {a: t for t, a in prompt_tasks.items()}
    if name in by_activity:
        return TaskRef(by_activity[name], name)
    return TaskRef(name, name)


def _runnable_activities() -> list[str]:
    """Every activity mjx_world.coverage reports as loading and running (problem 0)."""
    from mjx_world import coverage
    return list(coverage.report(0)["runnable_activities"])


# ------------------------------------------------------------------------------------------------ samples
class SampleStore:
    """``samples.jsonl``: append-only, fsync'ed per sample, read back on resume (a torn last line is
    skipped and kept in the file as it is, after a newline, so nothing written is lost)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.samples: dict[str, Sample] = {}
        self.torn_lines = 0
        if self.path.exists():
            for line in self.path.read_text(encoding="utf-8", errors="replace").splitlines():
                if not line.strip():
                    continue
                try:
                    s = Sample.from_dict(json.loads(line))
                except (json.JSONDecodeError, KeyError, TypeError, ValueError):
                    self.torn_lines += 1
                    continue
                self.samples.setdefault(s.key, s)
        self._fh = None

    def append(self, s: Sample) -> None:
        if self._fh is None:
            needs_newline = self.path.exists() and self.path.stat().st_size > 0 and not self.path.read_bytes().endswith(b"\n")
            self._fh = open(self.path, "a", encoding="utf-8")
            if needs_newline:
                self._fh.write("\n")
        self._fh.write(json.dumps(s.as_dict(), ensure_ascii=False) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())
        self.samples[s.key] = s

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None


# ------------------------------------------------------------------------------------------------ config
@dataclass
class SweepConfig:
    model: str
    k: int = 3
    tasks: str = "thesis15"
    out: str = "runs/sweep"
    prompt: tuple[str, ...] = ()
    instances: int | None = None
    noise: float = 0.0
    outcomes: str = "fitted"
    profile: str = "omnigibson"
    seed: int = 0
    max_ticks: int = 1000
    verdicts: str = "sim"
    corpus: str | None = None
    text: str = "executed"
    weights: str | None = None
    adapter: str | None = None
    quant: str | None = None
    image_dir: str | None = None
    lexical: str = "strict"
    constrained: str = "off"  # live models: off | on | both (vlm.source.constrain)
    progress: bool = True
    report: bool = True
    n_boot: int = 2000
    devices: int | None = None   # local devices the rows are sharded over (None: all)

    def as_dict(self) -> dict:
        d = dict(self.__dict__)
        d["prompt"] = list(self.prompt)
        return d


def default_instances() -> int:
    """4096 on an accelerator, 16 on CPU: the README command (``--model replay --k 3``, 214 samples x 15
    tasks) then stays under a minute on a fresh 2-core CPU; pass ``--instances`` for finer robustness."""
    try:
        import jax
        return 16 if jax.default_backend() == "cpu" else 4096
    except Exception:  # pragma: no cover
        return 16


# ------------------------------------------------------------------------------------------------ progress
class _Progress:
    """A rich progress display (or nothing): one bar for sampling, one for simulation."""

    def __init__(self, enabled: bool):
        self.p = None
        if enabled:
            try:
                from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
                self.p = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                  TimeElapsedColumn(), transient=False)
            except ImportError:  # pragma: no cover
                self.p = None

    def __enter__(self):
        if self.p:
            self.p.start()
        return self

    def __exit__(self, *exc):
        if self.p:
            self.p.stop()

    def bar(self, desc: str, total: int | None):
        return self.p.add_task(desc, total=total) if self.p else None

    def advance(self, bar, n: int = 1, **kw):
        if self.p and bar is not None:
            self.p.update(bar, advance=n, **kw)


# ------------------------------------------------------------------------------------------------ run
def run_sweep(cfg: SweepConfig, *, source: Source | None = None, console=None) -> dict:
    """The whole sweep; returns ``{"summary": DataFrame, "episodes": DataFrame, "table10": DataFrame,
    "timings": {...}, "out": Path}``."""
    import pandas as pd
    t_start = time.perf_counter()
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    source = source or make_source(cfg.model, corpus=cfg.corpus, text=cfg.text, profile=cfg.profile,
                                   weights=cfg.weights, adapter=cfg.adapter, quant=cfg.quant, seed=cfg.seed,
                                   image_dir=cfg.image_dir, constrained=cfg.constrained)
    tasks = resolve_tasks(cfg.tasks)
    conditions = source.conditions(cfg.prompt or None)
    instances = cfg.instances if cfg.instances is not None else default_instances()
    if cfg.verdicts == "recorded":
        instances = 1
    stored = StoredVerdicts.load(out, cfg, instances)       # before config.json is rewritten
    (out / "config.json").write_text(json.dumps({**cfg.as_dict(), "instances_used": instances,
                                                 "conditions": list(conditions), "source": source.name,
                                                 "tasks_resolved": [t.task for t in tasks]}, indent=2))
    store = SampleStore(out / "samples.jsonl")
    resumed = len(store.samples)
    new = 0
    timings: dict[str, float] = {}

    with _Progress(cfg.progress) as prog:
        # 1. sampling (appended as produced)
        t0 = time.perf_counter()
        jobs = [(tref, cond) for tref in tasks for cond in conditions]
        bar = prog.bar("sampling", len(jobs))
        try:
            # live models batch across tasks (Source.samples_many); every sample is stored as it comes
            seen: set[tuple[str, str]] = set()
            for s in source.samples_many(jobs, cfg.k, set(store.samples)):
                store.append(s)
                new += 1
                if (s.task, s.condition) not in seen:
                    seen.add((s.task, s.condition))
                    prog.advance(bar)
            prog.advance(bar, len(jobs) - len(seen))
        finally:
            store.close()
        timings["sampling_s"] = time.perf_counter() - t0

        wanted = {(t.task, c) for t in tasks for c in conditions}
        models = set(source.models())
        samples = [s for s in store.samples.values()
                   if (s.task, s.condition) in wanted and s.model in models and s.index <= cfg.k]
        samples.sort(key=lambda s: ([t.task for t in tasks].index(s.task), s.model, s.condition, s.index))

        # 2. compile + simulate, one batched call per task
        t0 = time.perf_counter()
        by_task: dict[str, list[Sample]] = {}
        for s in samples:
            by_task.setdefault(s.task, []).append(s)
        rows: list[dict] = []
        bar = prog.bar("simulating", len(by_task))
        sim = Simulator(profile=cfg.profile, max_ticks=cfg.max_ticks, noise=cfg.noise, seed=cfg.seed,
                        devices=cfg.devices, outcomes=cfg.outcomes, lexical=LEXICAL[cfg.lexical])
        todo = {t: [s for s in g if not stored.has(s)] for t, g in by_task.items()}
        if cfg.verdicts != "recorded":
            sim.prepare([(t, todo.get(t.task, [])) for t in tasks], instances)
        for tref in tasks:
            group = by_task.get(tref.task, [])
            if not group:
                continue
            if cfg.verdicts == "recorded":
                rows.extend(recorded_rows(group))
            else:
                fresh = sim.run_task(tref, todo[tref.task], instances) if todo[tref.task] else []
                rows.extend(stored.merge(group, fresh))
            prog.advance(bar)
        timings["simulated_samples"] = sum(len(v) for v in todo.values()) if cfg.verdicts != "recorded" else 0
        timings["reused_samples"] = len(samples) - timings["simulated_samples"] if cfg.verdicts != "recorded" else 0
        timings["simulate_s"] = time.perf_counter() - t0
        timings.update({f"world_{k}": v for k, v in sim.timings.items()})

    episodes = pd.DataFrame(rows)
    if cfg.verdicts != "recorded":
        write_trees(out, samples, {t.task: t for t in tasks}, sim,
                    keep={s.key: stored.trees.get(s.key) for s in samples if stored.has(s)})
    if cfg.verdicts == "recorded" and not episodes.empty:
        episodes = episodes[episodes["recorded_available"]].reset_index(drop=True)
    summary = summarize(episodes, k=cfg.k, n_boot=cfg.n_boot, seed=cfg.seed)
    table10 = table10_view(summary, k=cfg.k)
    ep_path = write_episodes(episodes, out)
    if sim.instance_notes:
        write_episodes(pd.DataFrame(sim.instance_notes), out, name="instances")
    summary.to_csv(out / "summary.csv", index=False)
    table10.to_csv(out / "table10.csv", index=False)
    timings["total_s"] = time.perf_counter() - t_start
    result = {"summary": summary, "episodes": episodes, "table10": table10, "timings": timings, "out": out,
              "episodes_path": ep_path, "new_samples": new, "resumed_samples": resumed,
              "instances": instances, "source": source.name, "conditions": conditions,
              "problems": list(getattr(source, "problems", []) or []), "torn_lines": store.torn_lines,
              "corpus": cfg.corpus}
    if cfg.report:
        from . import report
        t0 = time.perf_counter()
        report.render(out, summary=summary, episodes=episodes, table10=table10, config=cfg.as_dict(),
                      meta={k: v for k, v in result.items() if k in ("timings", "instances", "source",
                                                                       "new_samples", "resumed_samples",
                                                                       "problems", "torn_lines")})
        timings["report_s"] = time.perf_counter() - t0
    (out / "timings.json").write_text(json.dumps(timings, indent=2))
    return result


class StoredVerdicts:
    """Resume without re-simulating: the episode rows of a previous run in the same ``--out`` whose verdicts
    cannot differ from a new simulation's (same instances, profile, seed, max ticks, verdict source and
    text mode, and no action noise: with noise an episode's key depends on its sample's position in the
    task's batch, so noisy sweeps simulate everything again). A sample is reused when it has a row for
    every instance and none of them is a crash (``error``) and its text is unchanged (the key includes it)."""

    FIELDS = ("instances_used", "profile", "seed", "max_ticks", "verdicts", "text", "noise", "lexical")

    def __init__(self, rows: dict | None = None, trees: dict | None = None, shas: dict | None = None):
        self.rows: dict[str, list[dict]] = rows or {}
        self.trees: dict[str, str | None] = trees or {}
        self.shas: dict[str, str | None] = shas or {}

    @classmethod
    def load(cls, out: Path, cfg: SweepConfig, instances: int) -> "StoredVerdicts":
        import pandas as pd
        try:
            old = json.loads((out / "config.json").read_text())
            new = {**cfg.as_dict(), "instances_used": instances}
            if cfg.noise > 0 or any(old.get(f) != new.get(f) for f in cls.FIELDS):
                return cls()
            ep = out / "episodes.parquet"
            df = pd.read_parquet(ep) if ep.exists() else pd.read_csv(out / "episodes.csv")
            trees, shas = {}, {}
            for line in (out / "trees.jsonl").read_text(encoding="utf-8").splitlines():
                d = json.loads(line)
                trees[d["sample_key"]], shas[d["sample_key"]] = d.get("xml"), d.get("text_sha")
        except (OSError, ValueError, KeyError, ImportError):
            return cls()
        df = df.astype(object).where(df.notna(), None)
        rows: dict[str, list[dict]] = {}
        for key, g in df.groupby("sample_key", sort=False):
            recs = g.sort_values("instance").to_dict("records")
            if len(recs) == instances and all(r.get("failure_class") != "error" for r in recs) and key in trees:
                for r in recs:
                    for c, v in r.items():
                        if isinstance(v, str) and v[:1] == "[" and c in ("unmet_terms",):
                            r[c] = json.loads(v)
                rows[key] = recs
        return cls(rows, {k: v for k, v in trees.items() if k in rows}, shas)

    def has(self, s: Sample) -> bool:
        return s.key in self.rows and self.shas.get(s.key) == _text_sha(s)

    def merge(self, group: Sequence[Sample], fresh: Sequence[dict]) -> list[dict]:
        """The rows of ``group`` in its order: stored ones where reused, else the fresh simulation's."""
        by_key: dict[str, list[dict]] = {}
        for r in fresh:
            by_key.setdefault(r["sample_key"], []).append(r)
        out = []
        for s in group:
            out.extend(by_key[s.key] if s.key in by_key else self.rows.get(s.key, []))
        return out


def write_trees(out: Path, samples: Sequence[Sample], trefs: Mapping[str, TaskRef], sim,
                keep: Mapping[str, str | None] | None = None) -> None:
    """``trees.jsonl``: the XML each sample compiled from (``{sample_key, xml}``; the report draws failing
    samples' trees from it, and ``failure_line`` counts lines of this XML). From the simulator's compile
    cache (nothing is compiled twice), or ``keep`` (a resumed run's stored XML)."""
    keep = keep or {}
    with open(out / "trees.jsonl", "w", encoding="utf-8") as fh:
        for s in samples:
            try:
                xml = keep[s.key] if s.key in keep else sim.compile(trefs[s.task], s).compiled.xml
            except Exception:
                xml = None
            fh.write(json.dumps({"sample_key": s.key, "text_sha": _text_sha(s), "xml": xml}, ensure_ascii=False)
                     + "\n")


def _text_sha(s: Sample) -> str:
    import hashlib
    return hashlib.sha1(f"{bool(s.meta.get('is_xml', False))}:{s.text or ''}".encode("utf-8")).hexdigest()[:16]


def write_episodes(episodes, out: Path, name: str = "episodes") -> Path:
    """``NAME.parquet`` when pyarrow is importable, else ``NAME.csv``; list columns are stored as JSON
    strings."""
    df = episodes.copy()
    for c in df.columns:
        if df[c].map(lambda v: isinstance(v, (list, tuple, dict))).any():
            df[c] = df[c].map(lambda v: json.dumps(v) if isinstance(v, (list, tuple, dict)) else v)
    try:
        import pyarrow  # noqa: F401
        path = out / f"{name}.parquet"
        df.to_parquet(path, index=False)
    except ImportError:  # pragma: no cover
        path = out / f"{name}.csv"
        df.to_csv(path, index=False)
    return path


# ------------------------------------------------------------------------------------------------ world
_ROW_DEFAULTS = {"bt_status": None, "goal_satisfied": None, "ticks": None, "failure_code": None,
                 "failure_primitive": None, "failure_reason": None, "unmet_terms": None, "detail": "",
                 "modelled_failure": False}


def _base_row(s: Sample, instance: int) -> dict:
    rec = s.recorded or None
    return {"task": s.task, "activity": s.activity, "model": s.model, "condition": s.condition, "index": s.index,
            "instance": instance, "sample_key": s.key, "record_id": s.record_id,
            "recorded_available": rec is not None,
            "xml_edited": s.meta.get("xml_edited"),
            "recorded_success": (bool(rec.get("success")) if rec is not None and instance == 0 else None),
            # the thesis' BT Valid of a released episode: the recorded run parsed the tree (README: ticks > 0)
            "recorded_bt_valid": (int(rec.get("ticks") or 0) > 0 if rec is not None and instance == 0 else None)}


def _verdict_row(s: Sample, instance: int, *, compile_class, bt_valid, failure: taxonomy.Failure, success,
                 **extra) -> dict:
    row = _base_row(s, instance)
    row.update(_ROW_DEFAULTS)
    row.update({"compile_class": compile_class, "bt_valid": bool(bt_valid), "success": bool(success),
                "failure_class": failure.cls, "failure_label": failure.label})
    if failure.primitive is not None:
        row["failure_primitive"] = failure.primitive
    if failure.reason is not None:
        row["failure_reason"] = failure.reason
    if failure.terms:
        row["unmet_terms"] = list(failure.terms)
    if failure.detail:
        row["detail"] = failure.detail[:300]
    row.update(extra)
    return row


def recorded_rows(samples: Sequence[Sample]) -> list[dict]:
    """Verdict rows from the thesis' recorded OmniGibson verdicts (instance 0 only; no simulation).

    BT Valid is "the recorded run parsed the tree" (ticks > 0, README; 2 runs with a simulator exception
    also have ticks 0); the failure class of an unsuccessful run is the front-end class of our compiler
    where it has one, else goal_unmet with the recorded unsatisfied terms (the reason is a hand annotation,
    kept as detail).
    """
    from bt_compile.pipeline import compile_output
    rows = []
    for s in samples:
        rec = s.recorded
        if rec is None:
            row = _verdict_row(s, 0, compile_class=None, bt_valid=False,
                               failure=taxonomy.Failure("error", detail="no recorded verdict"), success=False)
            rows.append(row)
            continue
        comp_class = compile_output(s.text, compile_program=False).failure_class
        ticks = int(rec.get("ticks") or 0)
        success = bool(rec.get("success"))
        if success:
            failure = taxonomy.Failure("none")
        elif ticks == 0 and comp_class in taxonomy.FRONT_END:
            failure = taxonomy.Failure(comp_class, detail=str(rec.get("reason") or ""))
        else:
            failure = taxonomy.Failure("goal_unmet", terms=tuple(rec.get("unsatisfied") or ()),
                                       detail=str(rec.get("reason") or ""))
        rows.append(_verdict_row(s, 0, compile_class=comp_class, bt_valid=ticks > 0, failure=failure,
                                 success=success, ticks=ticks, goal_satisfied=bool(rec.get("bddl_goal")),
                                 bt_status=2 if rec.get("bt_success") else 3))
    return rows


class Simulator:
    """Compiles samples against a task and runs them on M instances in one ``mjx_world.evaluate.evaluate`` call.

    Built on mjx_world.episodes (compile_sample, stack_samples) and mjx_world.evaluate (evaluate, classify), so a sweep's
    verdicts are exactly bench.replay's. Compiled samples are cached by (task, text); task specs and
    instances per task. With ``noise > 0`` the canonical instance runs once more without noise (it stays the
    canonical, noise-free instance of SR), instances 1..M-1 run with action-failure noise.
    """

    def __init__(self, *, profile: str = "omnigibson", max_ticks: int = 1000, noise: float = 0.0, seed: int = 0,
                 devices: int | None = None, outcomes: str = "none", lexical: str = "exact"):
        self.profile, self.max_ticks, self.noise, self.seed = profile, max_ticks, noise, seed
        self.devices = devices   # local devices the rows are sharded over (None: all)
        self.outcomes = outcomes   # "fitted": mjx_world.outcomes.fitted() on instances 1..M-1 (unless noise > 0)
        self.lexical = lexical
        self.timings: dict[str, float] = {"load_s": 0.0, "compile_s": 0.0, "episodes_s": 0.0, "verdict_s": 0.0}
        self._compiled: dict[tuple[str, str, bool], object] = {}
        self._tasks: dict[str, object] = {}
        self._drawn: dict[tuple[str, int], object] = {}   # (activity, M) -> instances drawn by prepare
        self.instance_notes: list[dict] = []    # (task, instance, randomized literals), note_task
        self.program_bucket: int | None = None   # common buckets of the sweep (prepare)
        self.capacity: int | None = None
        self.sample_bucket: int | None = None

    def prepare(self, groups: Sequence[tuple[TaskRef, Sequence[Sample]]], instances: int | None = None) -> None:
        """Load every task and compile every sample up front, then fix the sweep's common program bucket
        and capacity bucket (the largest ones), so that a single compiled episode runner serves all tasks.
        With ``instances``, also draw every task's M instances in ONE jitted call (one XLA compile for all
        the per-task generators instead of one each). Failures here are left for :meth:`run_task` to report
        as verdicts."""
        from mjx_world import evaluate
        sizes, caps, loaded = [], [], []
        for tref, samples in groups:
            try:
                task = self.task_spec(tref)
            except Exception:
                continue
            if samples:
                loaded.append((tref, task))
            caps.append(evaluate.capacity_bucket(task.capacity))
            for s in samples:
                try:
                    c = self.compile(tref, s)
                except Exception:
                    continue
                if c.runnable:
                    sizes.append(int(c.compiled.program.size))
        self.program_bucket = max(sizes, default=None)
        self.capacity = max(caps, default=None)
        self.sample_bucket = evaluate.pow2(max((len(s) for _, s in groups), default=1), 8)
        if instances and instances > 1 and loaded:
            try:
                self._draw_all(loaded, instances)
            except Exception:   # run_task draws (and reports) per task
                traceback.print_exc(file=sys.stderr)

    def note_task(self, tref: TaskRef, task, inst) -> tuple[str, ...]:
        """Remember what each instance of the task randomized (:attr:`instance_notes`, written to
        ``instances.parquet``) and return the task's readable goal terms (mjx_world.terms)."""
        from mjx_world import terms as T
        readable = T.goal_terms(task)
        try:
            host = jax_host(inst)
            names = T.object_names(task)
            m_count = int(np.asarray(host.present).shape[0])
            for m in range(m_count):
                self.instance_notes.append({"task": tref.task, "activity": tref.activity, "instance": m,
                                            "randomized": T.instance_changes(host, m, names, task.rooms)})
        except Exception:   # the notes are an extra; the verdicts never depend on them
            traceback.print_exc(file=sys.stderr)
        return readable

    def task_keys(self, tref: TaskRef):
        """(instances, run, canonical-run) keys of a task: a function of the seed and the task id only."""
        import jax
        key = jax.random.fold_in(jax.random.PRNGKey(self.seed), _stable_hash(tref.task))
        return jax.random.split(key, 3)

    def _draw_all(self, loaded, m: int) -> None:
        import jax
        from mjx_world.generator import canonical_state, make_generator
        gens = tuple(make_generator(task, randomize=True) for _, task in loaded)
        keys = np.stack([np.asarray(jax.random.split(self.task_keys(tref)[0], m - 1)) for tref, _ in loaded])
        fn = jax.jit(lambda ks: tuple(jax.vmap(g)(k) for g, k in zip(gens, ks)), compiler_options=_fast_compile())
        rests = jax.device_get(fn(tuple(keys)))
        for (tref, task), rest in zip(loaded, rests):
            canon = jax.tree_util.tree_map(np.asarray, canonical_state(task))
            self._drawn[(task.activity, m)] = jax.tree_util.tree_map(
                lambda c, r: np.concatenate([c[None], r]), canon, rest)

    def task_spec(self, tref: TaskRef):
        if tref.activity not in self._tasks:
            from mjx_world.task import load_task
            t0 = time.perf_counter()
            self._tasks[tref.activity] = load_task(tref.activity)
            self.timings["load_s"] += time.perf_counter() - t0
        return self._tasks[tref.activity]

    @staticmethod
    def _mapping(tref: TaskRef):
        try:
            from bench.thesis import tasks as thesis_tasks
            return thesis_tasks.object_mappings().get(tref.task)
        except Exception:
            return None

    def compile(self, tref: TaskRef, s: Sample):
        """episodes.CompiledSample for one sample; the executed XML of a record is parsed as XML."""
        from mjx_world import episodes
        is_xml = bool(s.meta.get("is_xml", False))
        key = (tref.task, s.text, is_xml)
        if key not in self._compiled:
            t0 = time.perf_counter()
            self._compiled[key] = episodes.compile_sample(s.text, self.task_spec(tref), profile=self.profile,
                                                          is_xml=is_xml, mapping=self._mapping(tref), id=s.key,
                                                          lexical=self.lexical)
            self.timings["compile_s"] += time.perf_counter() - t0
        return self._compiled[key]

    def instances(self, task, m: int, key):
        """The task's M instances: the evaluator's ``Draw(m, key)`` (``generator.sample_instances``: instance 0
        canonical, 1..M-1 from the generator, compiled without XLA's optimizations), or the same states drawn
        for every task at once by :meth:`prepare`."""
        from mjx_world import evaluate
        if (task.activity, m) in self._drawn:
            return self._drawn[(task.activity, m)]
        return evaluate.draw_instances(task, evaluate.Draw(m, key))

    def _noise(self):
        from mjx_world.primitives import NO_NOISE, NoiseConfig
        if self.noise <= 0:
            if self.outcomes == "fitted":
                from mjx_world.outcomes import fitted
                return fitted()
            return NO_NOISE
        return NoiseConfig(prob=float(self.noise))

    def _run(self, task, comps, inst, key, noise):
        from mjx_world import episodes, evaluate
        t0 = time.perf_counter()
        v = evaluate.evaluate(episodes.stack_samples(comps, self.program_bucket), task, inst, key,
                              profile=self.profile, max_ticks=self.max_ticks, noise=noise,
                              program_bucket=self.program_bucket, capacity=self.capacity,
                              sample_bucket=self.sample_bucket, devices=self.devices)
        self.timings["episodes_s"] += time.perf_counter() - t0
        return v

    def run_task(self, tref: TaskRef, samples: Sequence[Sample], instances: int) -> list[dict]:
        """Verdict rows for every sample x instance of one task (never raises for a sample's sake)."""
        import jax
        from mjx_world import evaluate
        from mjx_world.failures import NOISE
        from mjx_world.primitives import NO_NOISE
        try:
            task = self.task_spec(tref)
        except Exception as e:
            return [_verdict_row(s, m, compile_class=None, bt_valid=False, success=False,
                                 failure=taxonomy.Failure("error", detail=f"task does not load: {type(e).__name__}: {e}"))
                    for s in samples for m in range(instances)]
        comps = []
        for s in samples:
            try:
                comps.append(self.compile(tref, s))
            except Exception as e:  # a crash in the compiler is this sample's verdict, not the sweep's end
                comps.append(e)
        ok = [c for c in comps if not isinstance(c, Exception)]
        k_inst, k_run, k_canon = self.task_keys(tref)
        try:
            inst = self.instances(task, instances, k_inst)
            noise = self._noise()
            v = self._run(task, ok, inst, k_run, noise) if ok else None
            if v is not None and noise.active:
                canon = jax.tree_util.tree_map(lambda x: x[:1], inst)
                v0 = self._run(task, ok, canon, k_canon, NO_NOISE)
                for a, a0 in zip(jax.tree_util.tree_leaves(v), jax.tree_util.tree_leaves(v0)):
                    a[:, 0] = a0[:, 0]
            g_sat, g_terms = evaluate.initial_goal(task, inst)
        except Exception as e:
            traceback.print_exc(file=sys.stderr)
            return [_verdict_row(s, m, compile_class=None, bt_valid=False, success=False,
                                 failure=taxonomy.Failure("error", detail=f"simulation crashed: {type(e).__name__}: {e}"))
                    for s in samples for m in range(instances)]
        t0 = time.perf_counter()
        rows, j = [], 0
        terms_names = tuple(getattr(task, "goal_terms", ()))
        readable = self.note_task(tref, task, inst)
        for s, c in zip(samples, comps):
            if isinstance(c, Exception):
                f = taxonomy.Failure("error", detail=f"compile crashed: {type(c).__name__}: {c}")
                rows.extend(_verdict_row(s, m, compile_class=None, bt_valid=False, failure=f, success=False)
                            for m in range(instances))
                continue
            front = c.compiled.failure_class
            notes = explain.name_notes(c.compiled.xml, task, self.profile, self._mapping(tref))
            for m in range(instances):
                r = evaluate.row(v, j, m) if c.runnable else {}
                d = evaluate.classify(c, task, r, (g_sat[m], g_terms[m]))
                row = _explained(_row_from_verdict(s, m, c, d, terms_names), r if c.runnable else None,
                                 d, c, readable, notes)
                # the outcome model (or uniform noise) failed a step of this episode (code ``noise``)
                row["modelled_failure"] = bool(c.runnable and NOISE in (r["first_fail_code"], r["fail_code"]))
                rows.append(row)
            j += 1
        self.timings["verdict_s"] += time.perf_counter() - t0
        return rows


def jax_host(tree):
    import jax
    return jax.device_get(tree)


def _fast_compile() -> dict | None:
    """XLA options for executables that run once on little data (the per-task instance generators): no
    backend optimization on CPU (where compiling dominates); the defaults elsewhere."""
    import jax
    if jax.default_backend() != "cpu":
        return None
    return {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}


def _stable_hash(text: str) -> int:
    import zlib
    return zlib.crc32(text.encode("utf-8")) & 0x7FFFFFFF


def _row_from_verdict(s: Sample, m: int, c, v: Mapping, terms_names: Sequence[str]) -> dict:
    """A sweep row from mjx_world.evaluate.classify's dict."""
    fail = v.get("failure", {})
    klass = fail.get("klass") or "error"
    klass = klass if klass in taxonomy.CLASSES else "error"
    front = c.compiled.failure_class
    unmet = tuple(t for t, ok in zip(terms_names, v.get("terms", ())) if not ok)
    world_reason = klass in ("precondition", "unknown_object", "unknown_primitive", "bad_parameters") and fail.get("primitive")
    f = taxonomy.Failure(klass, primitive=fail.get("primitive") if world_reason else None,
                         reason=fail.get("detail") if world_reason else None,
                         terms=unmet if klass != "none" else (), detail=str(fail.get("detail") or ""))
    return _verdict_row(s, m, compile_class=front, bt_valid=taxonomy.bt_valid(front), failure=f,
                        success=bool(v.get("success")), bt_status=v.get("bt_status"),
                        goal_satisfied=bool(v.get("goal_satisfied")), ticks=int(v.get("ticks") or 0))


def _explained(row: dict, r: Mapping | None, v: Mapping, c, readable: Sequence[str],
               notes: "explain.NameNotes | None" = None) -> dict:
    """``row`` with bench.explain's columns (readable unmet terms, failing node / primitive / code / line,
    the cause label) for every failing episode; a value already in the row is kept unless explain has one.
    ``notes``: the sample's name resolution: ``renames`` on every row (``radio -> radio_receiver_1``), and
    for an unknown object the name and its closest valid ones (``failure_hint``, also in the cause)."""
    fields = explain.episode_fields(r, klass=row["failure_class"], success=bool(row["success"]),
                                    terms=v.get("terms"), term_names=readable, info=c.compiled.info,
                                    diagnostics=c.compiled.diagnostics)
    for k2, val in fields.items():
        if val is not None or row.get(k2) is None:
            row[k2] = val
    row["renames"] = list(notes.renames) if notes is not None and notes.renames else None
    hint = explain.unknown_hint(notes, row.get("failure_line"), row.get("failure_node_id")) \
        if notes is not None and row.get("failure_reason") == "object_unknown" else ""
    row["failure_hint"] = hint or None
    if hint:
        row["failure_cause"] = f"{row['failure_cause']}: {hint}"
    return row


# ------------------------------------------------------------------------------------------------ summary
def summarize(episodes, *, k: int, n_boot: int = 2000, seed: int = 0):
    """One row per task x model x condition from the episode rows (module docstring of bench.metrics).

    Columns: n_samples, n_instances, bt_valid (first attempt, 0/1), bt_valid_rate (all samples), sr (first
    attempt on the canonical instance), pass_at_k (any of the first k, the thesis' early-stop PASS@k),
    success_rate (c / n over samples on the canonical instance), pass_at_k_unbiased (Chen et al., n >= k) and
    pass_at_k_se (exact bootstrap over samples), robustness_mean / _ci_low / _ci_high (two-stage bootstrap,
    95 %), robust_fraction (samples with >= 95 % instance success), first_failure (class of attempt 1) and
    fail_<class> counts over samples (canonical instance).
    """
    import pandas as pd
    cols = list(SUMMARY_KEYS) + ["n_samples", "n_instances", "k", "bt_valid", "bt_valid_rate", "sr", "pass_at_k",
                                 "attempts_used", "success_rate", "pass_at_k_unbiased", "pass_at_k_se",
                                 "robustness_mean", "robustness_ci_low", "robustness_ci_high", "robust_fraction",
                                 "first_failure"] + [f"fail_{c}" for c in taxonomy.CLASSES] + [
                                 "model_name", "success_rate_ci_low", "success_rate_ci_high"]
    if episodes is None or len(episodes) == 0:
        return pd.DataFrame(columns=cols)
    out = []
    for (task, activity, model, cond), g in episodes.groupby(list(SUMMARY_KEYS), sort=False):
        g = g.sort_values(["index", "instance"])
        idx = sorted(g["index"].unique())
        canon = g[g["instance"] == 0].set_index("index").reindex(idx)
        success0 = canon["success"].fillna(False).astype(bool).tolist()
        valid = canon["bt_valid"].fillna(False).astype(bool).tolist()
        n, c = len(success0), int(sum(success0))
        mat = g.pivot_table(index="index", columns="instance", values="success", aggfunc="first")
        mat = mat.reindex(idx).fillna(False).astype(bool).to_numpy()
        rob = metrics.robustness(mat, n_boot=n_boot, seed=seed)
        fails = canon["failure_class"].fillna("error").value_counts()
        row = {"task": task, "activity": activity, "model": model, "condition": cond, "n_samples": n,
               "n_instances": mat.shape[1], "k": k,
               "bt_valid": int(metrics.bt_valid(valid)), "bt_valid_rate": float(np.mean(valid)) if valid else math.nan,
               "sr": int(metrics.sr(success0)), "pass_at_k": int(metrics.pass_at_k_early_stop(success0, k)),
               "attempts_used": metrics.attempts_used(success0, k),
               "success_rate": c / n if n else math.nan,
               "pass_at_k_unbiased": metrics.pass_at_k(n, c, k) if n else math.nan,
               "pass_at_k_se": metrics.pass_at_k_se(n, c, k) if n else math.nan,
               "robustness_mean": rob.mean, "robustness_ci_low": rob.ci_low, "robustness_ci_high": rob.ci_high,
               "robust_fraction": rob.robust_fraction,
               "first_failure": canon["failure_class"].iloc[0] if n else None}
        for cls in taxonomy.CLASSES:
            row[f"fail_{cls}"] = int(fails.get(cls, 0))
        row["model_name"] = display_name(model)
        row["success_rate_ci_low"], row["success_rate_ci_high"] = metrics.wilson(c, n)
        out.append(row)
    return pd.DataFrame(out, columns=cols)


def table10_view(summary, *, k: int):
    """Per model x condition over tasks: BT Valid / SR / PASS@k counts (as Table 10, "x/N"), mean unbiased
    pass@k +- se, mean robustness."""
    import pandas as pd
    cols = ["model", "condition", "tasks", "bt_valid", "sr", "pass_at_k", "pass_at_k_unbiased", "pass_at_k_se",
            "tasks_with_k_samples", "robustness_mean", "robust_fraction",
            # 95 % intervals (issue #16): Wilson over tasks for the counts, mean ± 1.96 se for unbiased pass@k,
            # a bootstrap over tasks for robustness
            "model_name", "sr_ci_low", "sr_ci_high", "pass_at_k_ci_low", "pass_at_k_ci_high",
            "pass_at_k_unbiased_ci_low", "pass_at_k_unbiased_ci_high", "robustness_ci_low", "robustness_ci_high"]
    if summary is None or summary.empty:
        return pd.DataFrame(columns=cols)
    rows = []
    for (model, cond), g in summary.groupby(["model", "condition"], sort=False):
        mean, se = metrics.mean_with_se(g["pass_at_k_unbiased"].tolist(), g["pass_at_k_se"].tolist())
        rows.append({"model": model, "condition": cond, "tasks": len(g), "bt_valid": int(g["bt_valid"].sum()),
                     "sr": int(g["sr"].sum()), "pass_at_k": int(g["pass_at_k"].sum()),
                     "pass_at_k_unbiased": mean, "pass_at_k_se": se,
                     "tasks_with_k_samples": int((g["n_samples"] >= k).sum()),
                     "robustness_mean": float(g["robustness_mean"].mean()),
                     "robust_fraction": float(g["robust_fraction"].mean())})
        n_t = len(g)
        rows[-1].update(model_name=display_name(model))
        rows[-1]["sr_ci_low"], rows[-1]["sr_ci_high"] = metrics.wilson(int(g["sr"].sum()), n_t)
        rows[-1]["pass_at_k_ci_low"], rows[-1]["pass_at_k_ci_high"] = metrics.wilson(int(g["pass_at_k"].sum()), n_t)
        (rows[-1]["pass_at_k_unbiased_ci_low"], rows[-1]["pass_at_k_unbiased_ci_high"]) = metrics.normal_ci(mean, se)
        # one task: its own two-stage bootstrap interval (a bootstrap over one task has no spread)
        (rows[-1]["robustness_ci_low"], rows[-1]["robustness_ci_high"]) = (
            metrics.bootstrap_mean_ci(g["robustness_mean"].tolist(), seed=0) if n_t > 1 else
            (float(g["robustness_ci_low"].iloc[0]), float(g["robustness_ci_high"].iloc[0])))
    from .thesis.corpus import _model_order
    df = pd.DataFrame(rows, columns=cols)
    return df.sort_values(["model", "condition"], key=lambda s: s.map(_model_order) if s.name == "model" else s
                          ).reset_index(drop=True)


# ------------------------------------------------------------------------------------------------ CLI
def print_summary(result: dict, console=None, *, wide: bool = False) -> None:
    """One screen: Table 10 (x/N per model x condition) next to robustness, timings, paths. By default the
    table fits 80 columns (the thesis' numbers in brackets next to ours); ``wide`` adds the unbiased
    pass@k (with the number of tasks it covers) and the robust fraction as columns of their own."""
    from rich.console import Console
    from rich.table import Table
    if console is None:
        console = Console()
        if not console.is_terminal:       # piped or captured: 80 columns, or wide enough for every column
            console = Console(width=170 if wide else 80)
    t10 = result["table10"]
    k = int(result["summary"]["k"].iloc[0]) if len(result["summary"]) else 0
    from .thesis.table10 import THESIS_TABLE10
    thesis = str(result["source"]) .startswith("replay") and not result.get("corpus")
    table = Table(title=f"btbatch sweep ({result['source']}, {result['instances']} instances/sample)")
    cols = ["model", "prompt", "BT valid", "SR", f"PASS@{k}"]
    cols += ["thesis SR", "thesis PASS@3"] if thesis and wide else []
    cols += [f"pass@{k} (unbiased)", "tasks n≥k"] if wide else []
    cols += ["robustness", "robust ≥95%"] if wide else ["robust"]
    for c in cols:
        table.add_column(c, justify="left" if c in ("model", "prompt") else "right",
                         overflow="fold", no_wrap=c not in ("model",))
    for _, r in t10.iterrows():
        n = r["tasks"]
        th = THESIS_TABLE10.get((r["model"], r["condition"])) if thesis else None
        sr, pk = f"{r['sr']}/{n}", f"{r['pass_at_k']}/{n}"
        if thesis and not wide:
            sr += f" ({th[1]})" if th else " (-)"
            pk += f" ({th[2]})" if th else " (-)"
        row = [display_name(r["model"]), r["condition"], f"{r['bt_valid']}/{n}", sr, pk]
        if thesis and wide:
            row += [f"{th[1]}/15", f"{th[2]}/15"] if th else ["-", "-"]
        if wide:
            row += ["-" if _nan(r["pass_at_k_unbiased"]) else f"{r['pass_at_k_unbiased']:.2f}±{r['pass_at_k_se']:.2f}",
                    f"{r['tasks_with_k_samples']}/{n}"]
        row.append("-" if _nan(r["robustness_mean"]) else f"{r['robustness_mean']:.2f}")
        if wide:
            row.append("-" if _nan(r["robust_fraction"]) else f"{r['robust_fraction']:.2f}")
        table.add_row(*row)
    console.print(table)
    if thesis and not wide:
        console.print("(n): the thesis' Table 10 (15 tasks). --wide: unbiased pass@k, robust fraction")
    t = result["timings"]
    console.print(f"samples: {result['new_samples']} new, {result['resumed_samples']} resumed; "
                  f"time {t.get('total_s', 0):.1f}s (simulate {t.get('simulate_s', 0):.1f}s)  ->  {result['out']}")


def _nan(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def build_parser() -> argparse.ArgumentParser:
    from bt_compile import cli
    ap = cli.parser("python -m bench.sweep", __doc__.split("\n\n")[0])
    ap.add_argument("--model", required=True, help="replay | replay:<model> | planner | qwen | gemma | smolvlm")
    ap.add_argument("--k", type=cli.positive_int, default=3, help="samples (attempts) per task x model x prompt")
    ap.add_argument("--tasks", default="thesis15", help="thesis15 | all | comma list of task ids/activities | FILE")
    ap.add_argument("--out", required=True, help="output directory (a rerun with the same one resumes)")
    ap.add_argument("--prompt", action="append", choices=("cot", "zero-shot"),
                    help="prompt condition (repeatable); default both for replay, cot for live models")
    ap.add_argument("--instances", type=cli.positive_int, default=None,
                    help="instances per sample (default 4096 GPU / 16 CPU)")
    ap.add_argument("--noise", type=cli.probability, default=0.0,
                    help="explicit uniform action-failure probability on instances 1..M-1 (replaces --outcomes)")
    ap.add_argument("--outcomes", choices=("fitted", "none"), default="fitted",
                    help="outcome model on instances 1..M-1: the fitted one (docs/robustness.md) or none")
    ap.add_argument("--profile", choices=("omnigibson", "strict"), default="omnigibson",
                    help="primitive semantics (python -m mjx_world.profiles)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the instances, noise and live sampling")
    ap.add_argument("--max-ticks", type=cli.positive_int, default=1000, help="root ticks per episode at most")
    ap.add_argument("--verdicts", choices=("sim", "recorded"), default="sim",
                    help="sim: the simulator; recorded: the thesis' OmniGibson verdicts (8 tasks, no simulation)")
    ap.add_argument("--corpus", help="replay a user JSONL ({task|activity, model, output|bt_xml}) instead "
                                     "of the thesis corpus")
    ap.add_argument("--text", choices=("executed", "output"), default="executed",
                    help="replay: compile the executed XML or re-extract from the full output")
    ap.add_argument("--weights", help="live models: local model directory")
    ap.add_argument("--adapter", help="live models: LoRA adapter directory")
    ap.add_argument("--quant", choices=("none", "4bit", "8bit", "bf16", "fp32"),
                    help="live models: quantization (default: the family's)")
    ap.add_argument("--image-dir", help="live models: one TASK.png (or ACTIVITY.png) per task, instead of a "
                                        "MuJoCo render of its canonical instance (a machine without OpenGL)")
    ap.add_argument("--lexical", choices=tuple(LEXICAL), default="strict",
                    help="primitive names: strict = canonical only (the thesis executor); lenient = synonyms and "
                         "case variants rewritten (GRAB -> GRASP)")
    ap.add_argument("--wide", action="store_true", help="terminal summary with every column (default: fits 80)")
    ap.add_argument("--constrained", nargs="?", const="on", default="off", choices=("off", "on", "both"),
                    help="live models: grammar-constrained decoding (label MODEL+grammar); both: side by side")
    ap.add_argument("--no-progress", action="store_true", help="no progress bars")
    ap.add_argument("--no-report", action="store_true", help="no report.md / report.html / plots")
    ap.add_argument("--devices", type=int, default=None, help="local devices the rows are sharded over (default all)")
    return ap


def check_args(args) -> None:
    """:class:`bt_compile.cli.CliError` for arguments that cannot work, before anything runs: unknown tasks
    (with the closest names), a --tasks / --corpus file or directory that cannot be read, an --out that is
    a file."""
    from bt_compile import cli
    spec = (args.tasks or "").strip()
    if spec not in ("thesis15", "all"):
        looks_like_file = os.sep in spec or spec.endswith((".txt", ".lst", ".list"))
        if Path(spec).exists() and not Path(spec).is_file():
            raise cli.CliError(f"--tasks {spec!r} is a directory, not a task list file")
        if Path(spec).is_file():
            cli.read_text(spec, "--tasks file")
        elif looks_like_file:
            raise cli.CliError(f"--tasks file {spec!r} does not exist")
        try:
            resolve_tasks(spec)
        except TaskError as e:
            raise cli.CliError(str(e)) from None
    if args.corpus:
        cli.read_text(args.corpus, "--corpus file", errors="replace")
    for flag in ("weights", "adapter", "image_dir"):
        v = getattr(args, flag, None)
        if v and not Path(v).is_dir():
            raise cli.CliError(f"--{flag.replace('_', '-')} {v!r} is not a directory")
    if Path(args.out).exists() and not Path(args.out).is_dir():
        raise cli.CliError(f"--out {args.out!r} is a file, not a directory")


def _persistent_cache() -> None:
    """An extra for repeated runs on one machine (a fresh machine compiles once per sweep anyway): JAX's
    persistent compilation cache in ``$BTBATCH_JAX_CACHE`` (default ``~/.cache/btbatch/jax``; ``off``
    disables it)."""
    path = os.environ.get("BTBATCH_JAX_CACHE", str(Path.home() / ".cache" / "btbatch" / "jax"))
    if path.lower() == "off":
        return
    try:
        import jax
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    except Exception:  # pragma: no cover - an old jax without the cache: run without it
        pass


def main(argv: Sequence[str] | None = None) -> int:
    from bt_compile import cli
    args = build_parser().parse_args(argv)
    try:
        check_args(args)
    except cli.CliError as e:
        return cli.fail(str(e))
    cfg = SweepConfig(model=args.model, k=args.k, tasks=args.tasks, out=args.out, prompt=tuple(args.prompt or ()),
                      instances=args.instances, noise=args.noise, outcomes=args.outcomes, profile=args.profile,
                      seed=args.seed,
                      max_ticks=args.max_ticks, verdicts=args.verdicts, corpus=args.corpus, text=args.text,
                      weights=args.weights, adapter=args.adapter, quant=args.quant, image_dir=args.image_dir,
                      lexical=args.lexical, constrained=args.constrained, progress=not args.no_progress,
                      report=not args.no_report, devices=args.devices)
    _persistent_cache()
    from mjx_world.evaluate import initialize_distributed
    initialize_distributed()
    try:
        result = run_sweep(cfg)
    except SourceError as e:
        return cli.fail(str(e))
    print_summary(result, wide=args.wide)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
