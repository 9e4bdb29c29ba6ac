"""Sample sources for a sweep: recorded outputs (replay / user corpora), the symbolic planner, live VLMs.

Why: a sweep scores *texts*; where they come from is a detail behind one interface. A source yields
:class:`Sample`s for one task and one prompt condition, attempt by attempt, and skips the attempts a
resumed sweep already has (``done``), so an expensive sampler is never asked twice.

``--model`` names (:func:`make_source`):

* ``replay`` / ``replay:<model>``: the embedded thesis corpus (all four models, or one: ``adapter``,
  ``qwen25``, ``smolvlm2``, ``gpt5``), or with ``--corpus FILE`` a user JSONL (bench.thesis.corpus); attempt i is the
  i-th recorded experiment in ``experiment`` order.
* ``planner``: ``bench.planner.plan(task)``, variants plain/retry/fallback in turn.
* any name registered in the entry-point group ``btbatch.sources`` (:func:`registered_sources`): ``vlm``
  registers the live VLMs ``qwen``, ``gemma``, ``smolvlm`` (``vlm.source.VLMSource``; torch only there), so
  bench never imports vlm.
"""
from __future__ import annotations

import re
import time
from dataclasses import dataclass, field
from importlib import metadata
from typing import Iterable, Iterator, Mapping, Sequence

from bt_compile.extract import extract
from mjx_world.task import load_task

from . import planner
from .thesis import corpus as _corpus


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
    from the model's output: the hand-edited episodes of the records (4 of the thesis corpus). None without
    both texts."""
    if not (isinstance(rec.output, str) and isinstance(rec.bt_xml, str)):
        return None
    norm = lambda x: re.sub(r"\s+", "", x or "")
    return norm(extract(rec.output, mode="thesis").xml) != norm(rec.bt_xml)


class PlannerSource(Source):
    """The symbolic planner (bench.planner): full state knowledge, no VLM."""

    name = "planner"
    default_conditions = ("planner",)

    def __init__(self, profile: str = "omnigibson"):
        self._planner = planner
        self.profile = profile

    def conditions(self, requested):
        return self.default_conditions

    def samples(self, task: TaskRef, condition: str, k: int, done: set[str]) -> Iterator[Sample]:
        spec = None
        variants = self._planner.VARIANTS
        for i in range(1, k + 1):
            key = sample_key(task.task, condition, self.name, i)
            if key in done:
                continue
            variant = variants[(i - 1) % len(variants)]
            t0 = time.perf_counter()
            try:
                spec = spec or load_task(task.activity)
                res = self._planner.plan(spec, profile=self.profile, variant=variant)
                text = res.xml or ""
                meta = {"variant": variant, "solved": bool(text)}
            except Exception as e:  # a planner failure is a sample with no XML, never a stopped sweep
                text, meta = "", {"variant": variant, "error": f"{type(e).__name__}: {e}"}
            yield Sample(task=task.task, activity=task.activity, model=self.name, condition=condition, index=i,
                         text=text, source="planner",
                         inference_s=time.perf_counter() - t0, meta=meta)


#: the entry-point group through which other packages register sources (pyproject.toml)
SOURCES_GROUP = "btbatch.sources"


def registered_sources() -> dict[str, metadata.EntryPoint]:
    """``--model`` name -> the entry point of its factory, for the sources other packages register (the
    live VLMs of ``vlm``: ``[project.entry-points."btbatch.sources"]`` in pyproject.toml). A factory is called
    as ``factory(name, weights=..., adapter=..., quant=..., seed=..., image_dir=..., constrained=...)`` and returns a
    :class:`Source`."""
    return {ep.name: ep for ep in metadata.entry_points(group=SOURCES_GROUP)}


def make_source(model: str, *, corpus: str | None = None, text: str = "executed", profile: str = "omnigibson",
                weights: str | None = None, adapter: str | None = None, quant: str | None = None,
                seed: int = 0, image_dir: str | None = None, constrained: str = "off") -> Source:
    """The source a ``--model`` name stands for (module docstring). ``constrained`` (``off`` | ``on`` |
    ``both``): grammar-constrained decoding, for the live models of a plugin only."""
    if constrained != "off" and model not in registered_sources():
        raise SourceError(f"--constrained applies to live models ({', '.join(sorted(registered_sources()))}), "
                          f"not {model!r}")
    if model == "replay" or model.startswith("replay:"):
        sub = model.split(":", 1)[1] if ":" in model else None
        return ReplaySource(sub or None, corpus, text=text)
    if model == "planner":
        return PlannerSource(profile)
    plugins = registered_sources()
    if model in plugins:
        try:
            factory = plugins[model].load()
        except ImportError as e:
            raise SourceError(f"--model {model!r} needs the vlm extras (pip install -e '.[vlm]'): {e}") from e
        return factory(model, weights=weights, adapter=adapter, quant=quant, seed=seed, image_dir=image_dir,
                       constrained=constrained)
    names = ", ".join(["replay", "replay:<model>", "planner", *sorted(plugins)])
    raise SourceError(f"unknown --model {model!r}: {names} (sources of other packages register in the "
                      f"entry-point group {SOURCES_GROUP!r}; after a change to it, reinstall: pip install -e .)")
