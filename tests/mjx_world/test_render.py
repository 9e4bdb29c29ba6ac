"""mjx_world.render: headless robot-camera frames (MUJOCO_GL=osmesa on CPU, egl on a GPU machine)."""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

import jax  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from mjx_world import render  # noqa: E402
from mjx_world import scene as sl  # noqa: E402
from mjx_world.generator import canonical_state  # noqa: E402
from mjx_world.task import load_task  # noqa: E402

RADIO = "radio_receiver.n.01_1"


@pytest.fixture(scope="module")
def radio():
    task = load_task("turning_on_radio")
    state = jax.tree_util.tree_map(np.asarray, canonical_state(task))
    try:
        render.render(task, state, width=32, height=24)
    except render.RenderUnavailable as e:
        pytest.skip(f"no offscreen GL ({e}); on Debian install libosmesa6 and set MUJOCO_GL=osmesa")
    return task, state


def _near(task, state, name):
    return state.replace(agent_near=np.asarray(task.slot(name), np.int32))


def test_robot_camera_sees_its_target(radio):
    """Facing the radio, the robot camera's frame shows the radio's colour; without the radio it does not."""
    task, state = radio
    scene = sl.build_scene(task)
    r = task.slot(RADIO)
    colour = np.asarray(scene.model.geom_rgba[scene.geom_slot == r][0, :3])
    img = render.render(task, _near(task, state, RADIO), width=160, height=120)
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8 and img.std() > 5

    def radio_pixels(im):
        lit = im.astype(float) / 255.0
        # the radio's hue under lighting: pixels whose colour direction matches its rgba
        c = colour / np.linalg.norm(colour)
        n = np.linalg.norm(lit, axis=-1) + 1e-6
        return int(((lit @ c) / n > 0.995).sum())

    seen = radio_pixels(img)
    gone = state.replace(present=state.present.copy())
    gone.present[r] = False
    assert seen > 200 and radio_pixels(render.render(task, _near(task, gone, RADIO), width=160, height=120)) < seen / 10
    over = render.render(task, state, width=160, height=120, camera="overview")
    assert not np.array_equal(over, img)


def test_renderer_is_closed_explicitly(radio, monkeypatch):
    task, state = radio
    closed = []
    real_close = mujoco.Renderer.close
    monkeypatch.setattr(mujoco.Renderer, "close", lambda self: (closed.append(1), real_close(self))[1])
    render.render(task, state, width=32, height=24)
    assert closed    # render_data closes its Renderer in a finally block (its destructor errors at exit)
    with pytest.raises(ValueError):
        render.render(task, state, width=32, height=24, camera="nope")


def test_cli_writes_png(radio, tmp_path, capsys):
    from PIL import Image

    out = tmp_path / "frame.png"
    assert render.main(["turning_on_radio", "--instance", "0", "--out", str(out), "--width", "64",
                        "--height", "48", "--near", RADIO]) == 0
    with Image.open(out) as im:
        assert im.size == (64, 48) and im.mode == "RGB"
        assert np.asarray(im).std() > 5
    assert "turning_on_radio instance 0" in capsys.readouterr().out
