"""``python -m bench.sweep``: sample k outputs per task x model x prompt, compile them, run each task's
samples on M randomized instances in one batched call, and write verdicts, a summary and a report.

Contract (../shared/docs/architecture.md): ``python -m bench.sweep --model NAME --k K [--tasks ...]
[--instances M] [--prompt cot|zero-shot] --out DIR`` writes

* ``DIR/samples.jsonl``: every sample, appended (flush + fsync) as it is produced; a rerun with the same
  ``--out`` reads it back and samples only what is missing (resume);
* ``DIR/episodes.parquet`` (``.csv`` without pyarrow): one row per sample x instance with its verdict;
* ``DIR/summary.csv``: one row per task x model x condition (``bt_valid, success_rate, pass_at_k,
  robustness_mean`` and the rest, :func:`summarize`), ``DIR/table10.csv`` per model x condition;
* ``DIR/report.md``, ``DIR/report.html`` and their PNG plots (bench.report); ``DIR/config.json``.

Verdicts come from the simulator (``--verdicts sim``, default) or, for the thesis' 8 released tasks, from the
OmniGibson verdicts recorded with the outputs (``--verdicts recorded``: instance 0 only, no simulation).
Instance 0 is the canonical instance (BDDL init as OmniGibson samples it, never noised); instances 1..M-1
come from the task's generator (with ``--noise P`` action-failure noise).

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
import functools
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

from . import metrics, taxonomy
from .sources import Sample, Source, SourceError, TaskRef, make_source

SUMMARY_KEYS = ("task", "activity", "model", "condition")


# ------------------------------------------------------------------------------------------------ tasks
def resolve_tasks(spec: str) -> list[TaskRef]:
    """``thesis15`` | ``all`` | a comma list of thesis task ids / activity names | a file with one per line."""
    from mjx_world import thesis_tasks as tt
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
    out, seen = [], set()
    for n in names:
        ref = _task_ref(n)
        if ref.task not in seen:
            seen.add(ref.task)
            out.append(ref)
    return out


def _task_ref(name: str) -> TaskRef:
    from mjx_world import thesis_tasks as tt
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
    constrained: str = "off"  # live models: off | on | both (vlm.source.constrain)
    progress: bool = True
    report: bool = True
    n_boot: int = 2000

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
                                   image_dir=cfg.image_dir)
    if cfg.constrained != "off":  # grammar-constrained live sampling; vlm only imported for it
        from vlm.source import constrain
        source = constrain(source, cfg.constrained)
    tasks = resolve_tasks(cfg.tasks)
    conditions = source.conditions(cfg.prompt or None)
    instances = cfg.instances if cfg.instances is not None else default_instances()
    if cfg.verdicts == "recorded":
        instances = 1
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
        sim = Simulator(profile=cfg.profile, max_ticks=cfg.max_ticks, noise=cfg.noise, seed=cfg.seed)
        if cfg.verdicts != "recorded":
            sim.prepare([(t, by_task.get(t.task, [])) for t in tasks], instances)
        for tref in tasks:
            group = by_task.get(tref.task, [])
            if not group:
                continue
            if cfg.verdicts == "recorded":
                rows.extend(recorded_rows(group))
            else:
                rows.extend(sim.run_task(tref, group, instances))
            prog.advance(bar)
        timings["simulate_s"] = time.perf_counter() - t0
        timings.update({f"world_{k}": v for k, v in sim.timings.items()})

    episodes = pd.DataFrame(rows)
    if cfg.verdicts == "recorded" and not episodes.empty:
        episodes = episodes[episodes["recorded_available"]].reset_index(drop=True)
    summary = summarize(episodes, k=cfg.k, n_boot=cfg.n_boot, seed=cfg.seed)
    table10 = table10_view(summary, k=cfg.k)
    ep_path = write_episodes(episodes, out)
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


def write_episodes(episodes, out: Path) -> Path:
    """Parquet when pyarrow is importable, else CSV; list columns are stored as JSON strings."""
    df = episodes.copy()
    for c in df.columns:
        if df[c].map(lambda v: isinstance(v, (list, tuple, dict))).any():
            df[c] = df[c].map(lambda v: json.dumps(v) if isinstance(v, (list, tuple, dict)) else v)
    try:
        import pyarrow  # noqa: F401
        path = out / "episodes.parquet"
        df.to_parquet(path, index=False)
    except ImportError:  # pragma: no cover
        path = out / "episodes.csv"
        df.to_csv(path, index=False)
    return path


# ------------------------------------------------------------------------------------------------ world
_ROW_DEFAULTS = {"bt_status": None, "goal_satisfied": None, "ticks": None, "failure_code": None,
                 "failure_primitive": None, "failure_reason": None, "unmet_terms": None, "detail": ""}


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
    if failure.terms and instance == 0:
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
    """Compiles samples against a task and runs them on M instances in one ``run_episodes`` call.

    Built on mjx_world.episodes (compile_sample, stack_samples, run_episodes, verdict), so a sweep's
    verdicts are exactly bench.replay's. Compiled samples are cached by (task, text); task specs and
    instances per task. With ``noise > 0`` the canonical instance runs once more without noise (it stays the
    canonical, noise-free instance of SR), instances 1..M-1 run with action-failure noise.
    """

    def __init__(self, *, profile: str = "omnigibson", max_ticks: int = 1000, noise: float = 0.0, seed: int = 0):
        self.profile, self.max_ticks, self.noise, self.seed = profile, max_ticks, noise, seed
        self.timings: dict[str, float] = {"load_s": 0.0, "compile_s": 0.0, "episodes_s": 0.0, "verdict_s": 0.0}
        self._compiled: dict[tuple[str, str, bool], object] = {}
        self._tasks: dict[str, object] = {}
        self._drawn: dict[tuple[str, int], object] = {}   # (activity, M) -> instances drawn by prepare
        self.program_bucket: int | None = None   # common buckets of the sweep (prepare)
        self.capacity: int | None = None

    def prepare(self, groups: Sequence[tuple[TaskRef, Sequence[Sample]]], instances: int | None = None) -> None:
        """Load every task and compile every sample up front, then fix the sweep's common program bucket
        and capacity bucket (the largest ones), so that a single compiled episode runner serves all tasks.
        With ``instances``, also draw every task's M instances in ONE jitted call (one XLA compile for all
        the per-task generators instead of one each). Failures here are left for :meth:`run_task` to report
        as verdicts."""
        from mjx_world import episodes
        sizes, caps, loaded = [], [], []
        for tref, samples in groups:
            try:
                task = self.task_spec(tref)
            except Exception:
                continue
            if samples:
                loaded.append((tref, task))
            caps.append(episodes.capacity_bucket(task.capacity))
            for s in samples:
                try:
                    c = self.compile(tref, s)
                except Exception:
                    continue
                if c.runnable:
                    sizes.append(int(c.compiled.program.size))
        self.program_bucket = max(sizes, default=None)
        self.capacity = max(caps, default=None)
        if instances and instances > 1 and loaded:
            try:
                self._draw_all(loaded, instances)
            except Exception:   # run_task draws (and reports) per task
                traceback.print_exc(file=sys.stderr)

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
            from mjx_world import thesis_tasks
            return thesis_tasks.object_mappings().get(tref.task)
        except Exception:
            return None

    def compile(self, tref: TaskRef, s: Sample):
        """episodes.Sample (compiled) for one sample; the executed XML of a record is parsed as XML."""
        from mjx_world import episodes
        is_xml = bool(s.meta.get("is_xml", False))
        key = (tref.task, s.text, is_xml)
        if key not in self._compiled:
            t0 = time.perf_counter()
            self._compiled[key] = episodes.compile_sample(s.text, self.task_spec(tref), profile=self.profile,
                                                          is_xml=is_xml, mapping=self._mapping(tref), id=s.key)
            self.timings["compile_s"] += time.perf_counter() - t0
        return self._compiled[key]

    def instances(self, task, m: int, key):
        """``mjx_world.generator.sample_instances(task, key, m)``, compiled without XLA's optimizations.

        The generator is a per-task closure, so each task costs one XLA compile; it runs once for M
        instances, so an unoptimized executable is as fast to run and ~1/3 cheaper to build (the sweep's
        per-task cost on CPU). Same keys, same instances: instance 0 canonical, 1..M-1 from the generator.
        """
        import jax
        import jax.numpy as jnp
        from mjx_world.generator import canonical_state
        if (task.activity, m) in self._drawn:
            return self._drawn[(task.activity, m)]
        canon = canonical_state(task)
        if m == 1:
            return jax.tree_util.tree_map(lambda x: jnp.asarray(x)[None], canon)
        rest = _instance_fn(task)(jax.random.split(key, m - 1))
        return jax.tree_util.tree_map(lambda c, r: jnp.concatenate([jnp.asarray(c)[None], r]), canon, rest)

    def _noise(self):
        from mjx_world.primitives import NO_NOISE, NoiseConfig
        if self.noise <= 0:
            return NO_NOISE
        return NoiseConfig(prob=float(self.noise))

    def _run(self, task, comps, inst, key, noise):
        import jax
        from mjx_world import episodes
        t0 = time.perf_counter()
        res = episodes.run_episodes(episodes.stack_samples(comps, self.program_bucket), inst, key, task=task,
                                    profile=self.profile, max_ticks=self.max_ticks, noise=noise,
                                    program_bucket=self.program_bucket, capacity=self.capacity)
        host = {k: np.asarray(v) for k, v in res.__dict__.items()
                if k not in ("final", "trace_status", "trace_ticked")}
        self.timings["episodes_s"] += time.perf_counter() - t0
        return host

    def run_task(self, tref: TaskRef, samples: Sequence[Sample], instances: int) -> list[dict]:
        """Verdict rows for every sample x instance of one task (never raises for a sample's sake)."""
        import jax
        from mjx_world import episodes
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
            host = self._run(task, ok, inst, k_run, noise) if ok else None
            if host is not None and noise.active:
                canon = jax.tree_util.tree_map(lambda x: x[:1], inst)
                host0 = self._run(task, ok, canon, k_canon, NO_NOISE)
                for k2 in host:
                    host[k2][:, 0] = host0[k2][:, 0]
            g_sat, g_terms = (np.asarray(x) for x in episodes.goal_on_instances(task, inst))
        except Exception as e:
            traceback.print_exc(file=sys.stderr)
            return [_verdict_row(s, m, compile_class=None, bt_valid=False, success=False,
                                 failure=taxonomy.Failure("error", detail=f"simulation crashed: {type(e).__name__}: {e}"))
                    for s in samples for m in range(instances)]
        t0 = time.perf_counter()
        rows, j = [], 0
        terms_names = tuple(getattr(task, "goal_terms", ()))
        for s, c in zip(samples, comps):
            if isinstance(c, Exception):
                f = taxonomy.Failure("error", detail=f"compile crashed: {type(c).__name__}: {c}")
                rows.extend(_verdict_row(s, m, compile_class=None, bt_valid=False, failure=f, success=False)
                            for m in range(instances))
                continue
            front = c.compiled.failure_class
            for m in range(instances):
                v = episodes.verdict(c, task, {k2: a[j, m] for k2, a in host.items()}, (g_sat[m], g_terms[m]))
                rows.append(_row_from_verdict(s, m, c, v, terms_names))
            j += 1
        self.timings["verdict_s"] += time.perf_counter() - t0
        return rows


@functools.lru_cache(maxsize=64)
def _instance_fn(task):
    """The task's generator, vmapped and jitted once per process (``keys[M-1] -> WorldState[M-1]``)."""
    import jax
    from mjx_world.generator import make_generator
    return jax.jit(jax.vmap(make_generator(task, randomize=True)), compiler_options=_fast_compile())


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
    """A sweep row from mjx_world.episodes.verdict's dict."""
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


def _first_error(comp) -> str:
    for d in getattr(comp, "diagnostics", ()):
        if getattr(d, "severity", "") == "error":
            return f"{d.code}: {d.message}"[:300]
    return ""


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
                                 "first_failure"] + [f"fail_{c}" for c in taxonomy.CLASSES]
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
        out.append(row)
    return pd.DataFrame(out, columns=cols)


def table10_view(summary, *, k: int):
    """Per model x condition over tasks: BT Valid / SR / PASS@k counts (as Table 10, "x/N"), mean unbiased
    pass@k +- se, mean robustness."""
    import pandas as pd
    cols = ["model", "condition", "tasks", "bt_valid", "sr", "pass_at_k", "pass_at_k_unbiased", "pass_at_k_se",
            "tasks_with_k_samples", "robustness_mean", "robust_fraction"]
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
    from .corpus import _model_order
    df = pd.DataFrame(rows, columns=cols)
    return df.sort_values(["model", "condition"], key=lambda s: s.map(_model_order) if s.name == "model" else s
                          ).reset_index(drop=True)


# ------------------------------------------------------------------------------------------------ CLI
def print_summary(result: dict, console=None) -> None:
    """One screen: Table 10 (x/N per model x condition) next to robustness, timings, paths."""
    from rich.console import Console
    from rich.table import Table
    from .corpus import MODEL_NAMES
    if console is None:
        console = Console()
        if not console.is_terminal:       # piped or captured: wide enough for every column
            console = Console(width=170)
    t10 = result["table10"]
    k = int(result["summary"]["k"].iloc[0]) if len(result["summary"]) else 0
    from .report import THESIS_TABLE10
    thesis = str(result["source"]) .startswith("replay") and not result.get("corpus")
    table = Table(title=f"btbatch sweep ({result['source']}, {result['instances']} instances/sample)")
    cols = ["model", "prompt", "BT valid", "SR", f"PASS@{k}"]
    cols += ["thesis SR", "thesis PASS@3"] if thesis else []
    cols += [f"pass@{k} (unbiased)", "robustness", "robust ≥95%"]
    for c in cols:
        table.add_column(c, justify="left" if c in ("model", "prompt") else "right")
    for _, r in t10.iterrows():
        n = r["tasks"]
        th = THESIS_TABLE10.get((r["model"], r["condition"])) if thesis else None
        ref = ([f"{th[1]}/15", f"{th[2]}/15"] if th else ["-", "-"]) if thesis else []
        table.add_row(MODEL_NAMES.get(r["model"], r["model"]), r["condition"], f"{r['bt_valid']}/{n}",
                      f"{r['sr']}/{n}", f"{r['pass_at_k']}/{n}", *ref,
                      "-" if _nan(r["pass_at_k_unbiased"]) else f"{r['pass_at_k_unbiased']:.2f}±{r['pass_at_k_se']:.2f}",
                      "-" if _nan(r["robustness_mean"]) else f"{r['robustness_mean']:.2f}",
                      "-" if _nan(r["robust_fraction"]) else f"{r['robust_fraction']:.2f}")
    console.print(table)
    t = result["timings"]
    console.print(f"samples: {result['new_samples']} new, {result['resumed_samples']} resumed; "
                  f"time {t.get('total_s', 0):.1f}s (simulate {t.get('simulate_s', 0):.1f}s)  ->  {result['out']}")


def _nan(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m bench.sweep", description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", required=True, help="replay | replay:<model> | planner | qwen | gemma | smolvlm")
    ap.add_argument("--k", type=int, default=3, help="samples (attempts) per task x model x prompt")
    ap.add_argument("--tasks", default="thesis15", help="thesis15 | all | comma list of task ids/activities | FILE")
    ap.add_argument("--out", required=True, help="output directory (a rerun with the same one resumes)")
    ap.add_argument("--prompt", action="append", choices=("cot", "zero-shot"),
                    help="prompt condition (repeatable); default both for replay, cot for live models")
    ap.add_argument("--instances", type=int, default=None, help="instances per sample (default 4096 GPU / 16 CPU)")
    ap.add_argument("--noise", type=float, default=0.0, help="action-failure probability on instances 1..M-1")
    ap.add_argument("--profile", choices=("omnigibson", "strict"), default="omnigibson")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-ticks", type=int, default=1000)
    ap.add_argument("--verdicts", choices=("sim", "recorded"), default="sim",
                    help="sim: the simulator; recorded: the thesis' OmniGibson verdicts (8 tasks, no simulation)")
    ap.add_argument("--corpus", help="replay a user JSONL ({task|activity, model, output|bt_xml}) instead")
    ap.add_argument("--text", choices=("executed", "output"), default="executed",
                    help="replay: compile the executed XML (default) or re-extract from the full output")
    ap.add_argument("--weights", help="live models: local model directory")
    ap.add_argument("--adapter", help="live models: LoRA adapter directory")
    ap.add_argument("--quant", choices=("none", "4bit", "8bit", "bf16", "fp32"), help="live models: quantization")
    ap.add_argument("--image-dir", help="live models: one TASK.png (or ACTIVITY.png) per task, instead of a "
                                        "MuJoCo render of its canonical instance (a machine without OpenGL)")
    ap.add_argument("--constrained", nargs="?", const="on", default="off", choices=("off", "on", "both"),
                    help="live models: grammar-constrained decoding (label MODEL+grammar); both: side by side")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--no-report", action="store_true")
    return ap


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
    args = build_parser().parse_args(argv)
    cfg = SweepConfig(model=args.model, k=args.k, tasks=args.tasks, out=args.out, prompt=tuple(args.prompt or ()),
                      instances=args.instances, noise=args.noise, profile=args.profile, seed=args.seed,
                      max_ticks=args.max_ticks, verdicts=args.verdicts, corpus=args.corpus, text=args.text,
                      weights=args.weights, adapter=args.adapter, quant=args.quant, image_dir=args.image_dir,
                      constrained=args.constrained, progress=not args.no_progress, report=not args.no_report)
    _persistent_cache()
    try:
        result = run_sweep(cfg)
    except SourceError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print_summary(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
