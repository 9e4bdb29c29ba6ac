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

Settings: :mod:`bench.sweep_config` (``SweepConfig`` and its groups). Stages, one module each:
:mod:`bench.task_select` (``--tasks``), :mod:`bench.sources` (where texts come
from), :mod:`bench.store` (samples.jsonl, stored verdicts, tables), :mod:`bench.simulate` (compile every sample
once, one shared compiled runner for every task through :mod:`mjx_world.evaluate`, explained rows),
:mod:`bench.verdicts` (``--verdicts``: the simulator or the recorded verdicts), :mod:`bench.summary` (tables,
terminal) and :mod:`bench.report`.

Nothing a sample contains stops the sweep: compile errors are verdicts; a crash in btbatch's own code for
one sample or task is recorded as the class ``error`` with its message.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Sequence

import pandas as pd
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from bt_compile import cli
from mjx_world.evaluate import initialize_distributed

from . import report
from .sources import Sample, Source, SourceError, make_source
from .store import SampleStore, write_episodes
from .summary import print_summary, summarize, table10_view
from .sweep_config import (MetricConfig, OutputConfig, SourceConfig, SweepConfig, WorldConfig,  # noqa: F401
                           default_instances)
from .task_select import LEXICAL, TaskError, resolve_tasks
from .verdicts import VERDICTS, RecordedVerdicts, SimulatedVerdicts  # noqa: F401


# ------------------------------------------------------------------------------------------------ progress
class _Progress:
    """A rich progress display (or nothing): one bar for sampling, one for simulation."""

    def __init__(self, enabled: bool):
        self.p = None
        if enabled:
            self.p = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                              TimeElapsedColumn(), transient=False)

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


# ------------------------------------------------------------------------------------------------ verdicts
# ------------------------------------------------------------------------------------------------ run
def run_sweep(cfg: SweepConfig, *, source: Source | None = None, console=None) -> dict:
    """The whole sweep; returns ``{"summary": DataFrame, "episodes": DataFrame, "table10": DataFrame,
    "timings": {...}, "out": Path}``."""
    t_start = time.perf_counter()
    src, out = cfg.source, Path(cfg.output.out)
    out.mkdir(parents=True, exist_ok=True)
    source = source or make_source(src.model, corpus=src.corpus, text=src.text, profile=cfg.world.profile,
                                   weights=src.weights, adapter=src.adapter, quant=src.quant, seed=cfg.seed,
                                   image_dir=src.image_dir, constrained=src.constrained)
    tasks = resolve_tasks(src.tasks)
    conditions = source.conditions(src.prompt or None)
    verdicts = VERDICTS[cfg.world.verdicts](cfg, out)
    instances = verdicts.instances
    (out / "config.json").write_text(json.dumps({**cfg.as_dict(), "instances_used": instances,
                                                 "conditions": list(conditions), "source": source.name,
                                                 "tasks_resolved": [t.task for t in tasks]}, indent=2))
    store = SampleStore(out / "samples.jsonl")
    resumed = len(store.samples)
    new = 0
    timings: dict[str, float] = {}

    with _Progress(cfg.output.progress) as prog:
        # 1. sampling (appended as produced)
        t0 = time.perf_counter()
        jobs = [(tref, cond) for tref in tasks for cond in conditions]
        bar = prog.bar("sampling", len(jobs))
        try:
            # live models batch across tasks (Source.samples_many); every sample is stored as it comes
            seen: set[tuple[str, str]] = set()
            for s in source.samples_many(jobs, src.k, set(store.samples)):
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
                   if (s.task, s.condition) in wanted and s.model in models and s.index <= src.k]
        samples.sort(key=lambda s: ([t.task for t in tasks].index(s.task), s.model, s.condition, s.index))

        # 2. verdicts, one batched call per task
        t0 = time.perf_counter()
        by_task: dict[str, list[Sample]] = {}
        for s in samples:
            by_task.setdefault(s.task, []).append(s)
        rows: list[dict] = []
        bar = prog.bar("simulating", len(by_task))
        verdicts.prepare(tasks, by_task)
        for tref in tasks:
            group = by_task.get(tref.task, [])
            if not group:
                continue
            rows.extend(verdicts.rows(tref, group))
            prog.advance(bar)
        timings.update(verdicts.timings(samples))
        timings["simulate_s"] = time.perf_counter() - t0

    episodes = verdicts.finish(out, samples, tasks, pd.DataFrame(rows))
    summary = summarize(episodes, k=src.k, n_boot=cfg.metric.n_boot, seed=cfg.seed)
    table10 = table10_view(summary, k=src.k)
    ep_path = write_episodes(episodes, out)
    summary.to_csv(out / "summary.csv", index=False)
    table10.to_csv(out / "table10.csv", index=False)
    timings["total_s"] = time.perf_counter() - t_start
    result = {"summary": summary, "episodes": episodes, "table10": table10, "timings": timings, "out": out,
              "episodes_path": ep_path, "new_samples": new, "resumed_samples": resumed,
              "instances": instances, "source": source.name, "conditions": conditions,
              "problems": list(getattr(source, "problems", []) or []), "torn_lines": store.torn_lines,
              "corpus": src.corpus}
    if cfg.output.report:
        t0 = time.perf_counter()
        report.render(out, summary=summary, episodes=episodes, table10=table10, config=cfg.as_dict(),
                      meta={k: v for k, v in result.items() if k in ("timings", "instances", "source",
                                                                       "new_samples", "resumed_samples",
                                                                       "problems", "torn_lines")})
        timings["report_s"] = time.perf_counter() - t0
    (out / "timings.json").write_text(json.dumps(timings, indent=2))
    return result


def build_parser() -> argparse.ArgumentParser:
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


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        check_args(args)
    except cli.CliError as e:
        return cli.fail(str(e))
    cfg = SweepConfig(
        source=SourceConfig(model=args.model, k=args.k, tasks=args.tasks, prompt=tuple(args.prompt or ()),
                            corpus=args.corpus, text=args.text, weights=args.weights, adapter=args.adapter,
                            quant=args.quant, image_dir=args.image_dir, constrained=args.constrained),
        world=WorldConfig(verdicts=args.verdicts, instances=args.instances, noise=args.noise,
                          outcomes=args.outcomes, profile=args.profile, max_ticks=args.max_ticks,
                          lexical=args.lexical, devices=args.devices),
        output=OutputConfig(out=args.out, progress=not args.no_progress, report=not args.no_report),
        seed=args.seed)
    cli.persistent_cache(0.5)
    initialize_distributed()
    try:
        result = run_sweep(cfg)
    except SourceError as e:
        return cli.fail(str(e))
    print_summary(result, wide=args.wide)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
