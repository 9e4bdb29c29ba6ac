"""The live VLMs as sweep sources: ``bench.sweep --model qwen|gemma|smolvlm``.

bench does not import vlm (layers: bt_compile <- mjx_world <- bench <- vlm); this module registers
:class:`VLMSource` under each family name in the entry-point group ``btbatch.sources`` (pyproject.toml), and
``bench.sources.make_source`` finds it there (:func:`live_source`). Sampling goes through :mod:`vlm.sample`
(torch only there).

``--constrained MODE`` (:func:`constrain`): mode "on" samples under the task grammar (vlm.grammar), labelled
``FAMILY+grammar``; "both" samples each task unconstrained (``FAMILY``) and constrained (``FAMILY+grammar``)
from one loaded model, so that the sweep's summary, Table-10 view and report show the two side by side (they
group by model label; samples.jsonl keeps them apart, so a resumed run samples only what is missing).
"""
from __future__ import annotations

import contextlib
import copy
from dataclasses import replace
from typing import Iterator, Sequence

from bench.sources import Sample, Source, SourceError, TaskRef, sample_key
from vlm import sample as vsample
from vlm.load import QuantizationUnavailable, WeightsNotFound
from vlm.sample import ImageRequired

FAMILIES = ("qwen", "gemma", "smolvlm")


class VLMSource(Source):
    """A live VLM through ``vlm.sample``; the factory the ``btbatch.sources`` entry points name."""

    default_conditions = ("cot",)

    def __init__(self, family: str, *, weights: str | None = None, adapter: str | None = None,
                 quant: str | None = None, seed: int = 0, max_new_tokens: int | None = None,
                 image_dir: str | None = None):
        if family not in FAMILIES:
            raise SourceError(f"unknown VLM family {family!r}; expected one of {', '.join(FAMILIES)}")
        self.family = self.name = family
        self.weights, self.adapter, self.quant, self.seed = weights, adapter, quant, seed
        self.image_dir = image_dir
        self.max_new_tokens = max_new_tokens
        self._vsample = vsample
        self._sampler = None
        # requests and their processor rows of the condition being sampled, shared with the constrained copy
        # of ``--constrained both`` (copy.copy keeps the same dict), so each task's image is rendered and
        # preprocessed once for both labels; emptied when a condition is done
        self._inputs: dict = {"requests": {}, "rows": {}}

    def _open(self) -> vsample.Sampler:
        if self._sampler is None:
            kwargs = {"weights": self.weights, "adapter": self.adapter, "quant": self.quant,
                      "image_dir": self.image_dir}
            self._sampler = self._vsample.open_sampler(self.family, **{k: x for k, x in kwargs.items()
                                                                      if x is not None})
        return self._sampler

    def samples_many(self, jobs: Sequence[tuple[TaskRef, str]], k: int, done: set[str], *,
                     keep_inputs: bool = False) -> Iterator[Sample]:
        """Every job's missing samples, batched across tasks (``vlm.sample.sample_requests``: the sampler's
        batch size of rows per generate call, not k), one condition after another; yields as batches finish.
        `keep_inputs`: keep the condition's requests and processor rows for a second source sharing them."""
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
                requests = [self._request(sampler, t, cond) for t in tasks]
                for out in self._vsample.sample(sampler, requests, k=k, seed=self.seed, skip=skip,
                                                encoded=self._inputs["rows"]):
                    yield self._sample(by_task[out.task], cond, out.index + 1, out)
            if not keep_inputs:
                self.release_inputs()

    def _request(self, sampler, t: TaskRef, cond: str):
        key = (t.task, t.activity, cond)
        if key not in self._inputs["requests"]:
            self._inputs["requests"][key] = sampler.request(t.task, t.activity, cond)
        return self._inputs["requests"][key]

    def release_inputs(self) -> None:
        """Forget the kept requests and processor rows (images and pixel tensors)."""
        self._inputs["requests"].clear()
        self._inputs["rows"].clear()

    def samples(self, task: TaskRef, condition: str, k: int, done: set[str]) -> Iterator[Sample]:
        yield from self.samples_many([(task, condition)], k, done)

    @contextlib.contextmanager
    def _one_line_errors(self):
        """vlm's setup errors (--quant 4bit without CUDA, a model that needs an image, missing weights) as a
        SourceError whose one line says what to pass."""
        try:
            yield
        except (QuantizationUnavailable, ImageRequired) as e:
            raise SourceError(f"{self.name}: {e}") from e
        except WeightsNotFound as e:
            raise SourceError(
                f"weights for {self.name!r} are not on this machine ({e}). Pass --weights DIR (a local model "
                f"directory; a tiny offline one: python -m vlm.tiny --family {self.family} --out DIR) and, for a "
                f"fine-tuned model, --adapter DIR") from e

    def _sample(self, task: TaskRef, condition: str, index: int, out: vsample.Generation) -> Sample:
        return Sample(task=task.task, activity=task.activity, model=self.name, condition=condition, index=index,
                      text=out.text or "", source=f"vlm:{self.family}", inference_s=out.inference_s,
                      meta={k2: getattr(out, k2) for k2 in ("seed", "tokens", "prompt_id", "prompt_tokens",
                                                             "completion_tokens", "batch_size", "finished")
                            if hasattr(out, k2)})

SUFFIX = "+grammar"
MODES = ("off", "on", "both")


def _constrained_copy(source):
    """A shallow copy of a live source that opens a constrained Sampler sharing `source`'s model."""
    dup = copy.copy(source)
    dup.name = f"{source.name}{SUFFIX}"
    base_open = source._open

    def _open():
        sampler = base_open()
        if sampler is None:
            return None
        if getattr(dup, "_constrained_sampler", None) is None:
            dup._constrained_sampler = replace(sampler, constrained=True)
        return dup._constrained_sampler

    dup._open = _open
    dup._constrained_sampler = None
    return dup


class PairedSource(Source):
    """Unconstrained then constrained samples of one live model (models(): both labels)."""

    def __init__(self, plain, constrained):
        self.plain, self.constrained = plain, constrained
        self.name = f"{plain.name},{constrained.name}"
        self.default_conditions = plain.default_conditions

    def conditions(self, requested):
        return self.plain.conditions(requested)

    def models(self) -> tuple[str, ...]:
        return (self.plain.name, self.constrained.name)

    def samples_many(self, jobs: Sequence, k: int, done: set[str]) -> Iterator:
        """Per condition, the plain samples then the constrained ones, on the same rendered and preprocessed
        inputs (the two sources share them: :meth:`VLMSource.release_inputs` after both)."""
        for cond in dict.fromkeys(c for _, c in jobs):
            part = [j for j in jobs if j[1] == cond]
            yield from self.plain.samples_many(part, k, done, keep_inputs=True)
            yield from self.constrained.samples_many(part, k, done, keep_inputs=True)
            self.plain.release_inputs()

    @property
    def problems(self):
        return list(getattr(self.plain, "problems", []) or [])


def constrain(source, mode: str = "on"):
    """The sweep source for `--constrained MODE` (module docstring); "off" returns `source` unchanged."""
    if mode not in MODES:
        raise ValueError(f"--constrained {mode!r}: choose one of {MODES}")
    if mode == "off":
        return source
    if not (hasattr(source, "family") and hasattr(source, "_open")):
        raise SourceError(f"--constrained applies to live models (qwen, gemma, smolvlm), not {source.name!r}")
    grammar = _constrained_copy(source)
    return grammar if mode == "on" else PairedSource(source, grammar)


def live_source(family: str, *, constrained: str = "off", **kwargs) -> Source:
    """The factory the ``btbatch.sources`` entry points name: a :class:`VLMSource` of ``family`` (``kwargs``:
    weights, adapter, quant, seed, image_dir), grammar-constrained as ``constrained`` says (:func:`constrain`)."""
    return constrain(VLMSource(family, **kwargs), constrained)
