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


VLM_FAMILIES = ("qwen", "gemma", "smolvlm")


@pytest.fixture(scope="session")
def tiny_model_dirs(tmp_path_factory):
    """family -> a tiny random-weight model directory built offline by ``vlm.tiny`` (once per session)."""
    for mod in ("torch", "transformers", "peft"):
        pytest.importorskip(mod)
    from vlm.tiny import build_tiny
    root = tmp_path_factory.mktemp("tiny_models")
    return {f: build_tiny(f, root / f) for f in VLM_FAMILIES}


def noise_image(seed=0, h=70, w=90):
    """An HxWx3 uint8 image of uniform noise (the tiny models' observation)."""
    import numpy as np
    return (np.random.RandomState(seed).rand(h, w, 3) * 255).astype("uint8")
