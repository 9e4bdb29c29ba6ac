"""What a sweep keeps on disk: ``samples.jsonl`` (:class:`SampleStore`, appended and fsynced, read back on
resume), the verdicts of a previous run that a resume reuses (:class:`StoredVerdicts`), ``trees.jsonl`` and the
parquet tables (:func:`write_episodes`)."""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Mapping, Sequence

import pandas as pd

from .sources import Sample, TaskRef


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
    def load(cls, out: Path, cfg, instances: int) -> "StoredVerdicts":
        try:
            old = json.loads((out / "config.json").read_text())
            new = {**cfg.as_dict(), "instances_used": instances}
            if cfg.world.noise > 0 or any(old.get(f) != new.get(f) for f in cls.FIELDS):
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
