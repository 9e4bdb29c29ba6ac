"""bench.sweep's `--constrained`: a live-model source whose samples are grammar-constrained (vlm.grammar).

`constrain(source, mode)` takes the sweep's live-model source (bench.sources' VLMSource, or any source
with the same `family` / `_open()` / `samples_many` shape) and returns

* mode "on": the same source sampling under the task grammar, its samples labelled `FAMILY+grammar`;
* mode "both": a source that samples each task unconstrained (label `FAMILY`) and constrained
  (`FAMILY+grammar`) from one loaded model, so that the sweep's summary, Table-10 view and report show
  the two side by side (they group by model label).

The label keeps the two kinds apart in samples.jsonl (a resumed run samples only what is missing) and
in every grouped output. The constrained sampler shares the loaded model of the unconstrained one.
"""

from __future__ import annotations

import copy
from dataclasses import replace
from typing import Iterator, Sequence

from bench.sources import Source, SourceError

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
        yield from self.plain.samples_many(jobs, k, done)
        yield from self.constrained.samples_many(jobs, k, done)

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
