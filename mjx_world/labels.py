"""Labels on rendered frames (issue #16): each present object's name (the one a tree writes in the
``omnigibson`` profile, as ``python -m bench.objects`` lists it) in a box coloured by its OmniGibson category, projected from its
body position; a legend of the categories; and a ``task`` camera aimed so every present task object is
in the frame. Host-side NumPy + PIL, off the hot path.
"""
from __future__ import annotations

import colorsys
import zlib

import mujoco
import numpy as np

from mjx_world import terms as T
from mjx_world.names import write_name


def category_colour(category: str) -> tuple[int, int, int]:
    """A stable colour per category (hue from a hash of the name)."""
    h = (zlib.crc32(category.encode("utf-8")) % 360) / 360.0
    r, g, b = colorsys.hsv_to_rgb(h, 0.65, 0.95)
    return int(255 * r), int(255 * g), int(255 * b)


def _task_slots(scene, state) -> list[int]:
    task = scene.task
    pres = np.asarray(state.present)
    return [i for i in range(len(task.object_names))
            if task.object_names[i] and pres[i] and not task.is_agent[i] and not task.is_distractor[i]
            and not task.is_substance[i] and scene.body_of_slot[i] >= 0
            and task.categories[i] not in ("floors",)]


def task_camera(scene, data, state, *, elevation: float = -50.0, azimuth: float = 90.0) -> mujoco.MjvCamera:
    """A free camera looking at the centre of the present task objects from far enough that all of them
    (their bounding boxes) fit in the vertical field of view."""
    slots = _task_slots(scene, state)
    pts = np.array([data.xpos[scene.body_of_slot[i]] for i in slots]) if slots else np.zeros((1, 3))
    ext = np.array([np.asarray(scene.size)[i] for i in slots]) if slots else np.ones((1, 3))
    lo, hi = (pts - ext / 2).min(0), (pts + ext / 2).max(0)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = (lo + hi) / 2
    radius = float(np.linalg.norm(hi - lo) / 2) + 0.3
    fovy = float(scene.model.vis.global_.fovy)
    cam.distance = radius / np.tan(np.radians(fovy) / 2) * 1.05
    cam.elevation, cam.azimuth = elevation, azimuth
    return cam


def project(gl: dict, p: np.ndarray, width: int, height: int) -> tuple[float, float] | None:
    """Pixel (u, v) of world point ``p`` for the GL camera ``gl`` (render.render_data's), None if behind."""
    f = gl["forward"] / np.linalg.norm(gl["forward"])
    up = gl["up"] / np.linalg.norm(gl["up"])
    right = np.cross(f, up)
    v = np.asarray(p, float) - gl["pos"]
    z = float(v @ f)
    if z <= 1e-6:
        return None
    x, y = float(v @ right) * gl["frustum_near"] / z, float(v @ up) * gl["frustum_near"] / z
    half_w = gl["frustum_width"] if gl["frustum_width"] > 0 else \
        (gl["frustum_top"] - gl["frustum_bottom"]) / 2 * width / height
    u = (x - (gl["frustum_center"] - half_w)) / (2 * half_w) * width
    vv = (gl["frustum_top"] - y) / (gl["frustum_top"] - gl["frustum_bottom"]) * height
    return u, vv


def draw_labels(img: np.ndarray, gl: dict, scene, data, state) -> np.ndarray:
    """``img`` with a name box per present object in the frame (task objects bold-bordered, distractors
    plain) and a category legend in the bottom-left corner."""
    from PIL import Image, ImageDraw, ImageFont
    task = scene.task
    h, w = img.shape[:2]
    im = Image.fromarray(img)
    dr = ImageDraw.Draw(im)
    size = max(10, h // 40)
    try:
        font = ImageFont.truetype("DejaVuSans.ttf", size)
    except OSError:
        font = ImageFont.load_default()
    short = T.object_names(task)
    names = [(write_name(task, i, "omnigibson") or short[i]) if short[i] else "" for i in range(len(short))]
    pres = np.asarray(state.present)
    placed: list[tuple[float, float, float, float]] = []
    cats: dict[str, tuple[int, int, int]] = {}
    for i in range(len(task.object_names)):
        if not task.object_names[i] or not pres[i] or task.is_agent[i] or scene.body_of_slot[i] < 0 \
                or task.categories[i] in ("floors",) or task.is_substance[i]:
            continue
        ext = np.asarray(scene.size)[i]
        top = np.asarray(data.xpos[scene.body_of_slot[i]]) + np.array([0, 0, float(ext[2]) / 2])
        # the top face's centre, else a point of it that is in the frame (a rug reaching past the edge)
        cands = [top] + [top + np.array([sx * ext[0], sy * ext[1], 0]) * 0.4 for sx in (-1, 1) for sy in (-1, 1)]
        uv = next((q for q in (project(gl, c, w, h) for c in cands)
                   if q is not None and 0 <= q[0] < w and 0 <= q[1] < h), None)
        if uv is None:
            continue
        col = category_colour(task.categories[i])
        cats[task.categories[i]] = col
        text = names[i]
        x0, y0, x1, y1 = dr.textbbox((0, 0), text, font=font)
        tw, th = x1 - x0 + 6, y1 - y0 + 4
        u, v = uv[0] - tw / 2, uv[1] - th - 4
        for _ in range(8):    # nudge up past labels already drawn
            if not any(u < a2 and u + tw > a1 and v < b2 and v + th > b1 for a1, b1, a2, b2 in placed):
                break
            v -= th + 1
        u, v = min(max(u, 0), w - tw), min(max(v, 0), h - th)
        placed.append((u, v, u + tw, v + th))
        dr.line([(uv[0], uv[1]), (u + tw / 2, v + th)], fill=col, width=1)
        dr.rectangle([u, v, u + tw, v + th], fill=(255, 255, 255), outline=col,
                     width=1 if task.is_distractor[i] else 3)
        dr.text((u + 3, v + 1), text, fill=(0, 0, 0), font=font)
    y = h - 4
    for cat, col in sorted(cats.items(), reverse=True):
        x0, y0, x1, y1 = dr.textbbox((0, 0), cat, font=font)
        y -= (y1 - y0) + 5
        dr.rectangle([4, y, 4 + (y1 - y0), y + (y1 - y0)], fill=col)
        dr.text((8 + (y1 - y0), y - 1), cat, fill=(0, 0, 0), font=font, stroke_width=2, stroke_fill=(255, 255, 255))
    return np.asarray(im)
