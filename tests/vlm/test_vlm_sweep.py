"""End to end: `python -m bench.sweep --model qwen --weights DIR` on a tiny checkpoint, two tasks (slow).

The sampling side alone (bench.sources' live-model source) is tested fast in test_vlm_sampling.py; this
runs the whole sweep CLI, whose simulation step compiles the JAX world (minutes on 2 CPU cores).
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("transformers")

from tests.conftest import ROOT  # noqa: E402

TASKS = ("00_turning_on_radio", "01_picking_up_trash")


@pytest.mark.slow
def test_two_task_sweep_with_a_tiny_model(tmp_path):
    from PIL import Image

    from vlm.tiny import build_tiny

    weights = build_tiny("qwen", tmp_path / "qwen")
    gen = json.loads((weights / "generation_config.json").read_text())
    (weights / "generation_config.json").write_text(json.dumps({**gen, "max_new_tokens": 8}))
    (tmp_path / "img").mkdir()
    for i, t in enumerate(TASKS):
        Image.fromarray((np.random.RandomState(i).rand(60, 80, 3) * 255).astype("uint8")).save(
            tmp_path / "img" / f"{t}.png")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HF_HUB_OFFLINE": "1", "BTBATCH_IMAGE_DIR": str(tmp_path / "img"),
           "OMP_NUM_THREADS": "1"}
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "bench.sweep", "--model", "qwen", "--weights", str(weights), "--tasks",
           ",".join(TASKS), "--k", "2", "--instances", "4", "--out", str(out), "--no-progress"]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stderr[-2000:]
    rows = [json.loads(line) for line in (out / "samples.jsonl").read_text().splitlines()]
    assert sorted((s["task"], s["index"]) for s in rows) == [(t, i) for t in TASKS for i in (1, 2)]
    assert all(s["source"] == "vlm:qwen" and s["meta"]["tokens"] <= 8 for s in rows)
    import pandas as pd

    summary = pd.read_csv(out / "summary.csv")
    assert sorted(summary["task"]) == sorted(TASKS) and set(summary["model"]) == {"qwen"}
    assert (summary["n_samples"] == 2).all() and (summary["n_instances"] == 4).all()
    assert (summary["bt_valid"] == 0).all()  # 8 random tokens are no tree: a verdict, not a crash
    assert (out / "report.md").is_file()
    r2 = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=1200)  # resume
    assert r2.returncode == 0 and len((out / "samples.jsonl").read_text().splitlines()) == 4
