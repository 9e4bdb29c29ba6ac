"""Where a sweep's verdicts come from (``--verdicts``): the simulator, or the thesis' recorded OmniGibson
verdicts. ``bench.sweep.run_sweep`` picks one stage from :data:`VERDICTS` and calls it the same way."""
from __future__ import annotations

from pathlib import Path

import pandas as pd

from .simulate import Simulator, recorded_rows
from .sources import Sample
from .store import StoredVerdicts, write_episodes, write_trees
from .sweep_config import SweepConfig, default_instances
from .task_select import LEXICAL


class SimulatedVerdicts:
    """``--verdicts sim``: every sample on M instances through :class:`bench.simulate.Simulator`; a rerun in the
    same ``--out`` reuses the stored verdicts that cannot differ (:class:`bench.store.StoredVerdicts`)."""

    def __init__(self, cfg: SweepConfig, out: Path):
        w = cfg.world
        self.instances = w.instances if w.instances is not None else default_instances()
        self.stored = StoredVerdicts.load(out, cfg, self.instances)       # before config.json is rewritten
        self.sim = Simulator(profile=w.profile, max_ticks=w.max_ticks, noise=w.noise, seed=cfg.seed,
                             devices=w.devices, outcomes=w.outcomes, lexical=LEXICAL[w.lexical])
        self.todo: dict[str, list[Sample]] = {}

    def prepare(self, tasks, by_task: dict[str, list[Sample]]) -> None:
        self.todo = {t: [s for s in g if not self.stored.has(s)] for t, g in by_task.items()}
        self.sim.prepare([(t, self.todo.get(t.task, [])) for t in tasks], self.instances)

    def rows(self, tref, group: list[Sample]) -> list[dict]:
        todo = self.todo[tref.task]
        fresh = self.sim.run_task(tref, todo, self.instances) if todo else []
        return self.stored.merge(group, fresh)

    def timings(self, samples: list[Sample]) -> dict[str, float]:
        simulated = sum(len(v) for v in self.todo.values())
        return {"simulated_samples": simulated, "reused_samples": len(samples) - simulated,
                **{f"world_{k}": v for k, v in self.sim.timings.items()}}

    def finish(self, out: Path, samples: list[Sample], tasks, episodes):
        """The episode table as written; trees.jsonl and instances.parquet beside it."""
        write_trees(out, samples, {t.task: t for t in tasks}, self.sim,
                    keep={s.key: self.stored.trees.get(s.key) for s in samples if self.stored.has(s)})
        if self.sim.instance_notes:
            write_episodes(pd.DataFrame(self.sim.instance_notes), out, name="instances")
        return episodes


class RecordedVerdicts:
    """``--verdicts recorded``: the thesis' OmniGibson verdicts (instance 0 only, no simulation), kept for the
    samples that have one."""

    instances = 1

    def __init__(self, cfg: SweepConfig, out: Path):
        pass

    def prepare(self, tasks, by_task) -> None:
        pass

    def rows(self, tref, group: list[Sample]) -> list[dict]:
        return recorded_rows(group)

    def timings(self, samples) -> dict[str, float]:
        return {"simulated_samples": 0, "reused_samples": 0}

    def finish(self, out: Path, samples, tasks, episodes):
        if episodes.empty:
            return episodes
        return episodes[episodes["recorded_available"]].reset_index(drop=True)


#: ``--verdicts`` -> where the verdicts come from
VERDICTS = {"sim": SimulatedVerdicts, "recorded": RecordedVerdicts}
