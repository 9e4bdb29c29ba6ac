"""``python -m bench.report DIR``: re-render a finished sweep's report from its files."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from .compose import render


def load_run(out_dir):
    """(summary, episodes, table10, config) of a finished sweep directory."""
    out = Path(out_dir)
    summary = pd.read_csv(out / "summary.csv")
    ep = out / "episodes.parquet"
    episodes = pd.read_parquet(ep) if ep.exists() else pd.read_csv(out / "episodes.csv")
    table10 = pd.read_csv(out / "table10.csv")
    config = json.loads((out / "config.json").read_text()) if (out / "config.json").exists() else {}
    return summary, episodes, table10, config


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.report", description="re-render a sweep's report")
    ap.add_argument("out_dir")
    args = ap.parse_args(argv)
    summary, episodes, table10, config = load_run(args.out_dir)
    timings = {}
    tp = Path(args.out_dir) / "timings.json"
    if tp.exists():
        timings = json.loads(tp.read_text())
    paths = render(args.out_dir, summary=summary, episodes=episodes, table10=table10, config=config,
                   meta={"timings": timings, "instances": config.get("instances_used"),
                         "source": config.get("source")})
    print("\n".join(str(p) for p in paths.values()))
    return 0
