"""Render a world instance the way the robot's camera (or an overview camera) sees it, with MuJoCo.

``render(task, state) -> uint8[H, W, 3]`` builds (cached) the activity's scene (:mod:`mjx_world.scene`),
lays the instance's poses out from its symbolic relations (``relayout=True``, the default: the symbolic
world is authoritative and primitives only keep poses roughly right), and renders with ``mujoco.Renderer``,
which is always closed explicitly. Rendering is off the hot path: it runs on the host, one frame at a time.

GL backend: ``MUJOCO_GL`` is respected when set; otherwise it defaults to ``egl`` when an NVIDIA GPU is
visible and ``osmesa`` (Debian/Ubuntu package ``libosmesa6``) otherwise. It must be chosen before mujoco
creates a GL context, so import this module (or set the variable) before rendering elsewhere.

CLI::

    python -m mjx_world.render ACTIVITY --instance I --out FILE.png [--width 640 --height 480 --seed 0]
                               [--camera task|robot|overview] [--problem 0] [--poses layout|state]
                               [--near OBJECT] [--no-labels]

The CLI draws labels and aims the ``task`` camera at every task object by default; :func:`render` keeps
the robot camera without labels unless asked (the frames live models were prompted with).
"""
from __future__ import annotations

import os


def default_gl_backend() -> str:
    """``egl`` where an NVIDIA device node exists, else ``osmesa``."""
    return "egl" if os.path.exists("/dev/nvidia0") or os.path.exists("/proc/driver/nvidia") else "osmesa"


os.environ.setdefault("MUJOCO_GL", default_gl_backend())
if os.environ["MUJOCO_GL"] in ("osmesa", "egl"):
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import argparse  # noqa: E402
import functools  # noqa: E402
import sys  # noqa: E402

import jax  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from mjx_world import labels as labels_lib  # noqa: E402
from mjx_world import scene as scene_lib  # noqa: E402
from mjx_world.generator import FAST_COMPILE  # noqa: E402
from mjx_world.state import WorldState  # noqa: E402
from mjx_world.task import load_task

CAMERAS = ("robot", "overview", "task")
#: default frame size (the robot camera's aspect); 320 x 240 was too coarse to tell objects apart
WIDTH, HEIGHT = 640, 480


class RenderUnavailable(RuntimeError):
    """No GL backend could create an offscreen context (e.g. libosmesa6 not installed)."""


@functools.lru_cache(maxsize=32)
def _jitted(scene: scene_lib.Scene):
    """(layout, poses_to_data) of ``scene`` under jit, compiled once per scene with fast XLA options
    (op-by-op execution of these small functions costs far more than one compile)."""
    def layout(state):
        return scene_lib.layout_state(scene, state)

    def to_data(state):
        return scene_lib.poses_to_data(scene, state, kinematics=False)

    def compiled(fn):
        cache = {}

        def run(state):
            key = str(jax.tree_util.tree_map(lambda x: (np.shape(x), np.asarray(x).dtype), state))
            if key not in cache:
                cache[key] = jax.jit(fn).lower(state).compile(compiler_options=FAST_COMPILE)
            return cache[key](state)
        return run

    return compiled(layout), compiled(to_data)


def host_data(scene: scene_lib.Scene, state: WorldState) -> mujoco.MjData:
    """A CPU ``MjData`` with ``state``'s poses (via :func:`scene.poses_to_data`), forward kinematics done."""
    d = _jitted(scene)[1](state)
    data = mujoco.MjData(scene.model)
    data.qpos[:] = np.asarray(d.qpos)
    data.mocap_pos[:] = np.asarray(d.mocap_pos)
    data.mocap_quat[:] = np.asarray(d.mocap_quat)
    mujoco.mj_forward(scene.model, data)
    return data


def render_data(model: mujoco.MjModel, data: mujoco.MjData, *, width: int, height: int,
                camera="robot", with_camera: bool = False):
    """uint8[H, W, 3] from ``camera`` (a camera name or a ``mujoco.MjvCamera``) of ``model`` in ``data``;
    the Renderer is closed before returning. ``with_camera``: also return the GL camera the frame was
    drawn with (for projecting labels)."""
    if isinstance(camera, str) and camera not in CAMERAS:
        raise ValueError(f"unknown camera {camera!r}; choose from {CAMERAS}")
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as e:  # mujoco raises a plain Exception / FatalError when GL is missing
        raise RenderUnavailable(f"MUJOCO_GL={os.environ.get('MUJOCO_GL')}: {e}") from e
    try:
        renderer.update_scene(data, camera=camera)
        img = renderer.render().copy()
        if not with_camera:
            return img
        gl = renderer.scene.camera[0]
        cam = {k: np.array(getattr(gl, k), dtype=float) for k in ("pos", "forward", "up")}
        cam.update({k: float(getattr(gl, k)) for k in ("frustum_center", "frustum_width", "frustum_bottom",
                                                        "frustum_top", "frustum_near")})
        return img, cam
    finally:
        renderer.close()


def render(task, state: WorldState, *, width: int = WIDTH, height: int = HEIGHT, camera: str = "robot",
           relayout: bool = True, scene: scene_lib.Scene | None = None, labels: bool = False) -> np.ndarray:
    """uint8[H, W, 3]: what ``camera`` sees in instance ``state`` of ``task`` (``robot``: the agent's head
    camera facing ``agent_near``; ``overview``: the whole house from above the front; ``task``: a camera
    aimed so that every present task object is in the frame). ``labels``: draw each visible object's name
    (the name a tree writes) in a box coloured by its category, and a legend of the categories
    (mjx_world.labels)."""
    sc = scene_lib.build_scene(task) if scene is None else scene
    if relayout:
        state = _jitted(sc)[0](state)
    data = host_data(sc, state)
    cam = labels_lib.task_camera(sc, data, state) if camera == "task" else camera
    if not labels:
        return render_data(sc.model, data, width=width, height=height, camera=cam)
    img, gl = render_data(sc.model, data, width=width, height=height, camera=cam, with_camera=True)
    return labels_lib.draw_labels(img, gl, sc, data, state)


def save_png(image: np.ndarray, path: str) -> None:
    from PIL import Image

    Image.fromarray(image).save(path)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m mjx_world.render", description=__doc__.split("\n")[0])
    p.add_argument("activity")
    p.add_argument("--instance", type=int, default=0, help="generator instance (0 = canonical init)")
    p.add_argument("--out", required=True, help="PNG file to write")
    p.add_argument("--width", type=int, default=WIDTH)
    p.add_argument("--height", type=int, default=HEIGHT)
    p.add_argument("--no-labels", action="store_true", help="no object names and category legend")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--problem", type=int, default=0)
    p.add_argument("--camera", choices=CAMERAS, default="task",
                   help="task: every task object in view; robot: the agent's head camera; overview: the house")
    p.add_argument("--poses", choices=("layout", "state"), default="layout",
                   help="layout: poses from the symbolic relations; state: the instance's own poses")
    p.add_argument("--near", default=None, metavar="OBJECT",
                   help="BDDL instance the agent stands at and faces (as after NAVIGATE_TO OBJECT)")
    args = p.parse_args(argv)

    task = load_task(args.activity, args.problem)
    state = scene_lib.initial_state(task, args.instance, args.seed)
    if args.near:
        state = state.replace(agent_near=np.asarray(task.slot(args.near), np.int32))
    try:
        img = render(task, state, width=args.width, height=args.height, camera=args.camera,
                     relayout=args.poses == "layout", labels=not args.no_labels)
    except RenderUnavailable as e:
        print(f"render: no GL backend: {e}", file=sys.stderr)
        return 2
    save_png(img, args.out)
    print(f"{args.out}: {args.activity} instance {args.instance} ({args.camera}, {img.shape[1]}x{img.shape[0]})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
