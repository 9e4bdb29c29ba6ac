"""Import ``mujoco.mjx`` without its "Failed to import warp" / "Failed to import mujoco_warp" lines:
mujoco 4's mjx prints them to stdout whenever the optional NVIDIA Warp backend is not installed, which
btbatch never uses. Anything else printed during the import is passed through."""
from __future__ import annotations

import contextlib
import io
import sys


def import_mjx():
    if "mujoco.mjx" in sys.modules:
        return sys.modules["mujoco.mjx"]
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        from mujoco import mjx
    rest = [ln for ln in buf.getvalue().splitlines()
            if ln and not ln.startswith(("Failed to import warp", "Failed to import mujoco_warp"))]
    if rest:
        print("\n".join(rest))
    return mjx
