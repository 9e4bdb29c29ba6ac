import os
from pathlib import Path

import pytest

# MuJoCo picks its GL backend when it is first imported (brax imports it too): headless before anything else.
os.environ.setdefault("MUJOCO_GL", "egl" if os.path.exists("/dev/nvidia0") else "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
# The suite is bound by XLA compiles (about half of its CPU time goes to XLA's backend). LLVM at -O1 instead of
# XLA's default compiles ~18 % faster and runs these small batches about as fast; the HLO passes are the same and
# no fast-math is on, so results are bit for bit those of the default level (checked on the reference-world
# rollouts). Benchmarks and users' runs keep XLA's default; a level set in XLA_FLAGS is kept.
if "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=1").strip()

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("BTBATCH_SHARED", ROOT.parent / "shared"))
EPISODES = SHARED / "data" / "thesis-episodes"


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED.exists():
        pytest.skip("../shared is not beside the repository")
    return SHARED



#: bench.planner's plan for carrying_in_groceries (omnigibson), written out for the tests that need a planner tree
#: of a real task but not the planner (planning compiles its step, ~25-40 s on a 2-core CPU);
#: tests/bench/test_planner.py checks that the planner still finds exactly this plan
GROCERIES_PLAN = (("NAVIGATE_TO", "beefsteak_tomato"), ("GRASP", "beefsteak_tomato"),
                  ("NAVIGATE_TO", "electric_refrigerator"), ("PLACE_INSIDE", "electric_refrigerator"),
                  ("NAVIGATE_TO", "carton_of_milk"), ("GRASP", "carton_of_milk"),
                  ("NAVIGATE_TO", "electric_refrigerator"), ("PLACE_INSIDE", "electric_refrigerator"),
                  ("NAVIGATE_TO", "car"), ("CLOSE", "car"))

VLM_FAMILIES = ("qwen", "gemma", "smolvlm")


def require_vlm(*modules: str):
    """Skip the calling test module unless torch, transformers, peft (and ``modules``) import; then run the hub
    offline and torch on one thread (tiny matrices: threads only contend on a 2-core CI machine). -> torch"""
    os.environ["HF_HUB_OFFLINE"] = "1"
    os.environ["TRANSFORMERS_OFFLINE"] = "1"
    torch = pytest.importorskip("torch")
    for mod in ("transformers", "peft", *modules):
        pytest.importorskip(mod)
    torch.set_num_threads(1)
    return torch


@pytest.fixture(scope="session")
def tiny_dirs(tmp_path_factory):
    """Each family's tiny checkpoint, built once per session (qwen through the CLI's main, the others directly)."""
    require_vlm()
    from vlm import tiny
    root = tmp_path_factory.mktemp("tiny")
    assert tiny.main(["--family", "qwen", "--out", str(root / "qwen")]) == 0
    return {"qwen": root / "qwen", **{f: tiny.build_tiny(f, root / f) for f in VLM_FAMILIES[1:]}}


def noise_image(seed=0, h=70, w=90):
    """An HxWx3 uint8 image of uniform noise (the tiny models' observation)."""
    import numpy as np
    return (np.random.RandomState(seed).rand(h, w, 3) * 255).astype("uint8")
