"""Observation images (issue #16): the ``task`` camera frames every present task object, labels name
them, and importing the scene prints no warp notice."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mjx_world import labels, render  # noqa: E402
from mjx_world import scene as sl  # noqa: E402
from mjx_world.task import load_task  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("activity", ["turning_on_radio", "putting_away_Halloween_decorations"])
def test_task_camera_frames_every_task_object_and_labels_it(activity):
    task = load_task(activity)
    state = sl.initial_state(task, 0, 0)
    try:
        plain = render.render(task, state, width=64, height=48)
    except render.RenderUnavailable as e:
        pytest.skip(f"no offscreen GL ({e})")
    assert plain.shape == (48, 64, 3)
    sc = sl.build_scene(task)
    st = render._jitted(sc)[0](state)
    data = render.host_data(sc, st)
    img, gl = render.render_data(sc.model, data, width=320, height=240, camera=labels.task_camera(sc, data, st),
                                 with_camera=True)
    slots = labels._task_slots(sc, st)
    assert slots
    for i in slots:
        uv = labels.project(gl, data.xpos[sc.body_of_slot[i]], 320, 240)
        assert uv is not None and 0 <= uv[0] < 320 and 0 <= uv[1] < 240, task.object_names[i]
    out = labels.draw_labels(img, gl, sc, data, st)
    assert out.shape == img.shape and (out != img).any()


def test_no_warp_notice_on_import():
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    p = subprocess.run([sys.executable, "-c", "import mjx_world.scene, mjx_world.settle"], capture_output=True,
                       text=True, env=env, cwd=ROOT, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    assert "Failed to import warp" not in p.stdout + p.stderr
