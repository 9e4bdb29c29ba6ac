"""The sweep's simulation stage: :class:`Simulator` compiles every sample of the sweep once, fixes the shared
program / capacity / sample buckets (one compiled runner for every task), draws the instances and turns the
evaluator's :class:`mjx_world.evaluate.Verdict` into one explained row per sample x instance (never raising
for a sample's sake); :func:`recorded_rows` gives the rows of ``--verdicts recorded``."""
from __future__ import annotations

import sys
import time
import traceback
import zlib
from typing import Mapping, Sequence

import jax
import numpy as np

from bench.thesis import tasks as thesis_tasks
from bt_compile.pipeline import compile_output
from mjx_world import episodes, evaluate, terms as T
from mjx_world.failures import NOISE
from mjx_world.generator import FAST_COMPILE, canonical_state, make_generator
from mjx_world.outcomes import fitted
from mjx_world.primitives import NO_NOISE, NoiseConfig
from mjx_world.task import load_task

from . import explain, taxonomy
from .sources import Sample, TaskRef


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
        readable = T.goal_terms(task)
        try:
            host = jax.device_get(inst)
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
        key = jax.random.fold_in(jax.random.PRNGKey(self.seed), _stable_hash(tref.task))
        return jax.random.split(key, 3)

    def _draw_all(self, loaded, m: int) -> None:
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
            t0 = time.perf_counter()
            self._tasks[tref.activity] = load_task(tref.activity)
            self.timings["load_s"] += time.perf_counter() - t0
        return self._tasks[tref.activity]

    @staticmethod
    def _mapping(tref: TaskRef):
        try:
            return thesis_tasks.object_mappings().get(tref.task)
        except Exception:
            return None

    def compile(self, tref: TaskRef, s: Sample):
        """episodes.CompiledSample for one sample; the executed XML of a record is parsed as XML."""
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
        if (task.activity, m) in self._drawn:
            return self._drawn[(task.activity, m)]
        return evaluate.draw_instances(task, evaluate.Draw(m, key))

    def _noise(self):
        if self.noise <= 0:
            if self.outcomes == "fitted":
                return fitted()
            return NO_NOISE
        return NoiseConfig(prob=float(self.noise))

    def _run(self, task, comps, inst, key, noise):
        t0 = time.perf_counter()
        v = evaluate.evaluate(episodes.stack_samples(comps, self.program_bucket), task, inst, key,
                              profile=self.profile, max_ticks=self.max_ticks, noise=noise,
                              program_bucket=self.program_bucket, capacity=self.capacity,
                              sample_bucket=self.sample_bucket, devices=self.devices)
        self.timings["episodes_s"] += time.perf_counter() - t0
        return v

    def run_task(self, tref: TaskRef, samples: Sequence[Sample], instances: int) -> list[dict]:
        """Verdict rows for every sample x instance of one task (never raises for a sample's sake)."""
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


def _fast_compile() -> dict | None:
    """XLA options for executables that run once on little data (the per-task instance generators): no
    backend optimization on CPU (where compiling dominates); the defaults elsewhere."""
    return FAST_COMPILE if jax.default_backend() == "cpu" else None


def _stable_hash(text: str) -> int:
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
