import os
from pathlib import Path

import pytest

# MuJoCo picks its GL backend when it is first imported (brax imports it too): headless before anything else.
os.environ.setdefault("MUJOCO_GL", "egl" if os.path.exists("/dev/nvidia0") else "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("BTBATCH_SHARED", ROOT.parent / "shared"))
EPISODES = SHARED / "data" / "thesis-episodes"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED.exists():
        pytest.skip("../shared is not beside the repository")
    return SHARED
