"""Sample sources for a sweep: recorded outputs (replay / user corpora), the symbolic planner, live VLMs.

Why: a sweep scores *texts*; where they come from is a detail behind one interface. A source yields
:class:`Sample`s for one task and one prompt condition, attempt by attempt, and skips the attempts a
resumed sweep already has (``done``), so an expensive sampler is never asked twice.

``--model`` names (:func:`make_source`):

* ``replay`` / ``replay:<model>``: the embedded thesis corpus (all four models, or one: ``adapter``,
  ``qwen25``, ``smolvlm2``, ``gpt5``), or with ``--corpus FILE`` a user JSONL (bench.thesis.corpus); attempt i is the
  i-th recorded experiment in ``experiment`` order.
* ``planner``: ``bench.planner.plan(task)`` (imported lazily), variants plain/retry/fallback in turn.
* ``qwen``, ``gemma``, ``smolvlm``: live VLMs through ``vlm.sample`` (imported lazily; torch only there).
"""
from __future__ import annotations

import contextlib
import time
from dataclasses import dataclass, field
from typing import Iterable, Iterator, Mapping, Sequence

from .thesis import corpus as _corpus

LIVE_FAMILIES = {"qwen": "qwen", "gemma": "gemma", "smolvlm": "smolvlm"}


class SourceError(RuntimeError):
    """A source cannot start (missing weights, missing module): the message says what to pass."""


@dataclass(frozen=True)
class TaskRef:
    """A task of the sweep: the thesis task id where there is one (else the activity) and the activity."""

    task: str
    activity: str


@dataclass(frozen=True)
class Sample:
    """One model output for (task, model, condition, attempt ``index`` 1..k)."""

    task: str
    activity: str
    model: str
    condition: str
    index: int
    text: str
    source: str
    record_id: str | None = None
    recorded: Mapping | None = None
    inference_s: float | None = None
    meta: Mapping = field(default_factory=dict)

    @property
    def key(self) -> str:
        return sample_key(self.task, self.condition, self.model, self.index)

    def as_dict(self) -> dict:
        return {"key": self.key, "task": self.task, "activity": self.activity, "model": self.model,
                "condition": self.condition, "index": self.index, "text": self.text, "source": self.source,
                "record_id": self.record_id, "recorded": self.recorded, "inference_s": self.inference_s,
                "meta": dict(self.meta)}

    @classmethod
    def from_dict(cls, d: Mapping) -> "Sample":
        return cls(task=d["task"], activity=d["activity"], model=d["model"], condition=d["condition"],
                   index=int(d["index"]), text=d.get("text") or "", source=d.get("source", ""),
                   record_id=d.get("record_id"), recorded=d.get("recorded"), inference_s=d.get("inference_s"),
                   meta=d.get("meta") or {})


def sample_key(task: str, condition: str, model: str, index: int) -> str:
    return f"{task}/{condition}/{model}/{index}"


class Source:
    """Base: ``name`` (for the report), ``conditions(requested)``, ``samples(task, condition, k, done)``."""

    name = "source"
    default_conditions: tuple[str, ...] = ("cot",)

    def conditions(self, requested: Iterable[str] | None) -> tuple[str, ...]:
        return tuple(requested) if requested else self.default_conditions

    def models(self) -> tuple[str, ...]:
        return (self.name,)

    def samples(self, task: TaskRef, condition: str, k: int, done: set[str]) -> Iterator[Sample]:
        raise NotImplementedError

    def samples_many(self, jobs: Sequence[tuple[TaskRef, str]], k: int, done: set[str]) -> Iterator[Sample]:
        """The samples of every (task, condition) job in order; a source that batches across tasks (a live
        model on a GPU) overrides it. Samples come as they are made, so the sweep stores each at once."""
        for task, condition in jobs:
            yield from self.samples(task, condition, k, done)


class ReplaySource(Source):
    """Recorded outputs. ``text="executed"`` compiles the XML the thesis executed (its extraction, hand
    edits included), ``"output"`` the model's full text (re-extracted by bt_compile)."""

    default_conditions = _corpus.CONDITIONS

    def __init__(self, model: str | None = None, corpus_path: str | None = None, text: str = "executed"):
        self.corpus = _corpus.load_jsonl(corpus_path) if corpus_path else _corpus.load_thesis()
        if model is not None:
            if model not in self.corpus.models():
                raise SourceError(f"model {model!r} is not in the corpus (has: {', '.join(self.corpus.models())})")
            self.corpus = self.corpus.select(model=model)
        self.name = "replay" if model is None else f"replay:{model}"
        self.text = text
        self._groups = self.corpus.groups()

    @property
    def problems(self):
        return self.corpus.problems

    def models(self) -> tuple[str, ...]:
        return tuple(self.corpus.models())

    def tasks(self) -> list[str]:
        return sorted({r.task for r in self.corpus.records})

    def _is_xml(self, rec) -> bool:
        """The text is an executed XML string (parsed as is), not a model's full output (extracted)."""
        if self.text == "executed":
            return isinstance(rec.bt_xml, str)
        return not isinstance(rec.output, str) and isinstance(rec.bt_xml, str)

    def samples(self, task: TaskRef, condition: str, k: int, done: set[str]) -> Iterator[Sample]:
        for model in self.models():
            recs = self._groups.get((task.task, condition, model))
            if recs is None:  # a user corpus keyed by activity
                recs = self._groups.get((task.activity, condition, model), [])
            for i, rec in enumerate(recs[:k], 1):
                s = Sample(task=task.task, activity=task.activity, model=model, condition=condition, index=i,
                           text=rec.text(self.text), source=rec.source, record_id=rec.id, recorded=rec.recorded,
                           inference_s=rec.inference_s,
                           meta={"experiment": rec.experiment, "is_xml": self._is_xml(rec),
                                 "xml_edited": xml_edited(rec)})
                if s.key not in done:
                    yield s


def xml_edited(rec) -> bool | None:
    """Whether the XML a record executed differs (whitespace aside) from what the thesis' extraction takes
    from the model's output: the hand-edited episodes of the records (README: 4). None without both texts."""
    import re
    if not (isinstance(rec.output, str) and isinstance(rec.bt_xml, str)):
        return None
    from bt_compile.extract import extract
    norm = lambda x: re.sub(r"\s+", "", x or "")
    return norm(extract(rec.output, mode="thesis").xml) != norm(rec.bt_xml)


class PlannerSource(Source):
    """The symbolic planner (bench.planner, another engineer's): full state knowledge, no VLM."""

    name = "planner"
    default_conditions = ("planner",)

    def __init__(self, profile: str = "omnigibson"):
        try:
            from . import planner
        except ImportError as e:  # pragma: no cover - depends on the other module
            raise SourceError(f"bench.planner is not available: {e}") from e
        self._planner = planner
        self.profile = profile

    def conditions(self, requested):
        return self.default_conditions

    def samples(self, task: TaskRef, condition: str, k: int, done: set[str]) -> Iterator[Sample]:
        from mjx_world.task import load_task
        spec = None
        variants = getattr(self._planner, "VARIANTS", ("plain",))
        for i in range(1, k + 1):
            key = sample_key(task.task, condition, self.name, i)
            if key in done:
                continue
            variant = variants[(i - 1) % len(variants)]
            t0 = time.perf_counter()
            try:
                spec = spec or load_task(task.activity)
                res = self._planner.plan(spec, profile=self.profile, variant=variant)
                text = getattr(res, "xml", res) or ""
                meta = {"variant": variant, "solved": bool(text)}
            except Exception as e:  # a planner failure is a sample with no XML, never a stopped sweep
                text, meta = "", {"variant": variant, "error": f"{type(e).__name__}: {e}"}
            yield Sample(task=task.task, activity=task.activity, model=self.name, condition=condition, index=i,
                         text=text if isinstance(text, str) else "", source="planner",
                         inference_s=time.perf_counter() - t0, meta=meta)


class VLMSource(Source):
    """A live VLM through ``vlm.sample`` (torch is imported there only)."""

    default_conditions = ("cot",)

    def __init__(self, family: str, *, weights: str | None = None, adapter: str | None = None,
                 quant: str | None = None, seed: int = 0, max_new_tokens: int | None = None,
                 image_dir: str | None = None):
        self.family = LIVE_FAMILIES[family]
        self.name = family
        self.weights, self.adapter, self.quant, self.seed = weights, adapter, quant, seed
        self.image_dir = image_dir
        self.max_new_tokens = max_new_tokens
        try:
            from vlm import sample as vsample  # noqa: F401
        except ImportError as e:
            raise SourceError(f"live model {family!r} needs the vlm extras (pip install -e '.[vlm]') and "
                              f"vlm.sample: {e}") from e
        self._vsample = vsample
        self._sampler = None

    def _open(self):
        if self._sampler is not None:
            return self._sampler
        v = self._vsample
        not_found = _weights_not_found_types()
        kwargs = {"family": self.family, "weights": self.weights, "adapter": self.adapter, "quant": self.quant,
                  "image_dir": self.image_dir}
        try:
            opener = getattr(v, "open_sampler", None) or getattr(v, "Sampler", None)
            self._sampler = opener(**{k: x for k, x in kwargs.items() if x is not None}) if opener else None
        except not_found as e:
            raise SourceError(
                f"weights for {self.name!r} are not on this machine ({e}). Pass --weights DIR (a local model "
                f"directory; a tiny offline one: python -m vlm.tiny --family {self.family} --out DIR) and, for a "
                f"fine-tuned model, --adapter DIR") from e
        return self._sampler

    def samples_many(self, jobs: Sequence[tuple[TaskRef, str]], k: int, done: set[str]) -> Iterator[Sample]:
        """Every job's missing samples, batched across tasks (``vlm.sample.sample_requests``: the sampler's
        batch size of rows per generate call, not k), one condition after another; yields as batches finish."""
        conditions = list(dict.fromkeys(c for _, c in jobs))
        for cond in conditions:
            tasks = [t for t, c in jobs if c == cond]
            skip = {(t.task, i - 1) for t in tasks for i in range(1, k + 1)
                    if sample_key(t.task, cond, self.name, i) in done}
            if len(skip) == len(tasks) * k:
                continue
            by_task = {t.task: t for t in tasks}
            with self._one_line_errors():
                sampler = self._open()
                if sampler is None or not hasattr(sampler, "request"):
                    for t in tasks:
                        yield from self.samples(t, cond, k, done)
                    continue
                requests = [sampler.request(t.task, t.activity, cond) for t in tasks]
                gen = self._vsample.sample(sampler, requests, k=k, seed=self.seed, skip=skip)
                for out in gen:
                    yield self._sample(by_task[out.task], cond, out.index + 1, out)

    @contextlib.contextmanager
    def _one_line_errors(self):
        """vlm's setup errors (--quant 4bit without CUDA, a model that needs an image, missing weights) as a
        SourceError whose one line says what to pass."""
        try:
            yield
        except _vlm_setup_error_types() as e:
            raise SourceError(f"{self.name}: {e}") from e
        except _weights_not_found_types() as e:
            raise SourceError(
                f"weights for {self.name!r} are not on this machine ({e}). Pass --weights DIR (a local model "
                f"directory; a tiny offline one: python -m vlm.tiny --family {self.family} --out DIR)") from e

    def _sample(self, task: TaskRef, condition: str, index: int, out) -> Sample:
        text = getattr(out, "text", out if isinstance(out, str) else "")
        return Sample(task=task.task, activity=task.activity, model=self.name, condition=condition, index=index,
                      text=text or "", source=f"vlm:{self.family}", inference_s=getattr(out, "inference_s", None),
                      meta={k2: getattr(out, k2) for k2 in ("seed", "tokens", "prompt_id", "prompt_tokens",
                                                             "completion_tokens", "batch_size", "finished")
                            if hasattr(out, k2)})

    def samples(self, task: TaskRef, condition: str, k: int, done: set[str]) -> Iterator[Sample]:
        todo = [i for i in range(1, k + 1) if sample_key(task.task, condition, self.name, i) not in done]
        if not todo:
            return
        v = self._vsample
        with self._one_line_errors():
            sampler = self._open()
            gen = v.sample(sampler, task=task.task, activity=task.activity, condition=condition, n=len(todo),
                           seed=self.seed) if sampler is not None else v.sample(
                family=self.family, weights=self.weights, adapter=self.adapter, quant=self.quant,
                task=task.task, activity=task.activity, condition=condition, n=len(todo), seed=self.seed)
            for i, out in zip(todo, gen):
                yield self._sample(task, condition, i, out)


def _vlm_error_types(*names: str) -> tuple[type, ...]:
    """The exception classes ``names`` of vlm.load / vlm.sample / vlm that exist (vlm may be absent)."""
    types: list[type] = []
    for mod in ("vlm.load", "vlm.sample", "vlm"):
        try:
            m = __import__(mod, fromlist=list(names))
        except ImportError:
            continue
        for name in names:
            t = getattr(m, name, None)
            if isinstance(t, type) and t not in types:
                types.append(t)
    return tuple(types)


def _vlm_setup_error_types() -> tuple[type, ...]:
    """vlm's errors that mean "this run cannot sample as configured": a clear one-line sweep error."""
    return _vlm_error_types("QuantizationUnavailable", "ImageRequired") or (SourceError,)


def _weights_not_found_types() -> tuple[type, ...]:
    return _vlm_error_types("WeightsNotFound") or (FileNotFoundError,)


def make_source(model: str, *, corpus: str | None = None, text: str = "executed", profile: str = "omnigibson",
                weights: str | None = None, adapter: str | None = None, quant: str | None = None,
                seed: int = 0, image_dir: str | None = None) -> Source:
    """The source a ``--model`` name stands for (module docstring)."""
    if model == "replay" or model.startswith("replay:"):
        sub = model.split(":", 1)[1] if ":" in model else None
        return ReplaySource(sub or None, corpus, text=text)
    if model == "planner":
        return PlannerSource(profile)
    if model in LIVE_FAMILIES:
        return VLMSource(model, weights=weights, adapter=adapter, quant=quant, seed=seed, image_dir=image_dir)
    raise SourceError(f"unknown --model {model!r}: replay, replay:<model>, planner, qwen, gemma, smolvlm")
