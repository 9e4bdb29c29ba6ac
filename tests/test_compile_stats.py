"""tests/compile_stats.py (the opt-in plugin that says where the suite's time goes) counts a test's compile."""
import json
import os
import subprocess
import sys

from tests.conftest import ROOT


def test_a_jitted_test_reports_its_trace_and_backend_seconds(tmp_path):
    (tmp_path / "test_one.py").write_text(
        "import jax, jax.numpy as jnp\n"
        "def test_jit():\n    assert int(jax.jit(lambda x: (x * 2).sum())(jnp.arange(4))) == 12\n"
        "def test_nothing():\n    pass\n")
    env = dict(os.environ, BTBATCH_COMPILE_STATS=str(tmp_path / "stats"), JAX_PLATFORMS="cpu",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    for k in [k for k in env if k.startswith("PYTEST_XDIST")]:
        del env[k]                      # this suite's xdist worker: the inner run is a plain one (main.json)
    r = subprocess.run([sys.executable, "-m", "pytest", "-q", "-n0", "-p", "tests.compile_stats", "-s",
                        str(tmp_path / "test_one.py")], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-2000:]
    stats = json.loads((tmp_path / "stats" / "main.json").read_text())
    jit = next(v for k, v in stats["tests"].items() if k.endswith("::test_jit"))
    assert jit["trace"] > 0 and jit["backend"] > 0
    assert not any(k.endswith("::test_nothing") for k in stats["tests"])
    assert "compile seconds per test" in r.stdout and "test_jit" in r.stdout
