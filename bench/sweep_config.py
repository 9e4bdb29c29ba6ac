"""A sweep's settings (``python -m bench.sweep``'s flags, grouped): where the texts come from, how verdicts are
made, the summary's statistics and the output; ``SweepConfig.as_dict()`` is the flat ``config.json``."""
from __future__ import annotations

from dataclasses import dataclass, field, fields

import jax


@dataclass(frozen=True)
class SourceConfig:
    """Where the texts come from (:func:`bench.sources.make_source`) and how many: ``--model``, ``--k``,
    ``--tasks``, ``--prompt``, the replay options (``--corpus``, ``--text``) and the live-model options."""

    model: str
    k: int = 3
    tasks: str = "thesis15"
    prompt: tuple[str, ...] = ()
    corpus: str | None = None
    text: str = "executed"
    weights: str | None = None
    adapter: str | None = None
    quant: str | None = None
    image_dir: str | None = None
    constrained: str = "off"  # live models: off | on | both (vlm.source.constrain)


@dataclass(frozen=True)
class WorldConfig:
    """How verdicts are made: ``--verdicts`` (the simulator, or the thesis' recorded OmniGibson verdicts) and
    the simulator's instances, outcome model or noise, semantics profile, tick bound, lexicon and devices."""

    verdicts: str = "sim"
    instances: int | None = None
    noise: float = 0.0
    outcomes: str = "fitted"
    profile: str = "omnigibson"
    max_ticks: int = 1000
    lexical: str = "strict"
    devices: int | None = None   # local devices the rows are sharded over (None: all)


@dataclass(frozen=True)
class MetricConfig:
    """The statistics of the summary (bench.summary): bootstrap resamples of the intervals."""

    n_boot: int = 2000


@dataclass(frozen=True)
class OutputConfig:
    """Where and how the run is written: ``--out``, progress bars, the report."""

    out: str = "runs/sweep"
    progress: bool = True
    report: bool = True


@dataclass(frozen=True)
class SweepConfig:
    """One sweep: its source, world, metric and output settings, and the seed of the instances, noise, live
    sampling and bootstrap."""

    source: SourceConfig
    world: WorldConfig = field(default_factory=WorldConfig)
    metric: MetricConfig = field(default_factory=MetricConfig)
    output: OutputConfig = field(default_factory=OutputConfig)
    seed: int = 0

    #: ``config.json``'s keys, in its order (flat, as StoredVerdicts and bench.report read it)
    FLAT = ("model", "k", "tasks", "out", "prompt", "instances", "noise", "outcomes", "profile", "seed",
            "max_ticks", "verdicts", "corpus", "text", "weights", "adapter", "quant", "image_dir", "lexical",
            "constrained", "progress", "report", "n_boot", "devices")

    def as_dict(self) -> dict:
        """The flat settings (``config.json``)."""
        groups = (self.source, self.world, self.metric, self.output)
        values = {f.name: getattr(g, f.name) for g in groups for f in fields(g)}
        values["seed"] = self.seed
        values["prompt"] = list(self.source.prompt)
        return {k: values[k] for k in self.FLAT}


def default_instances() -> int:
    """4096 on an accelerator, 16 on CPU: the README command (``--model replay --k 3``, 214 samples x 15
    tasks) then stays under a minute on a fresh 2-core CPU; pass ``--instances`` for finer robustness."""
    try:
        return 16 if jax.default_backend() == "cpu" else 4096
    except Exception:  # pragma: no cover
        return 16
