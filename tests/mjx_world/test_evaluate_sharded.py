"""Sharded evaluation: rows split over 4 (forced host) CPU devices give the verdicts of one device, verdict for
verdict, also when the row count does not divide evenly. XLA_FLAGS must be set before jax is imported, so the
check runs in a subprocess."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = textwrap.dedent('''
    import json, jax, numpy as np
    from mjx_world import episodes as E, evaluate as V
    from mjx_world.primitives import NoiseConfig
    from mjx_world.task import load_task
    assert len(jax.local_devices()) == 4, jax.local_devices()
    task = load_task("turning_on_radio")
    xmls = ['<root BTCPP_format="4"><BehaviorTree ID="MainTree"><Sequence><Action ID="NAVIGATE_TO" obj="radio_receiver"/>'
            '<Action ID="TOGGLE_ON" obj="radio_receiver"/></Sequence></BehaviorTree></root>',
            '<root BTCPP_format="4"><BehaviorTree ID="MainTree"><RetryUntilSuccessful num_attempts="-1">'
            '<Action ID="GRASP" obj="nothing_here"/></RetryUntilSuccessful></BehaviorTree></root>',
            '<root BTCPP_format="4"><BehaviorTree ID="MainTree"><RetryUntilSuccessful num_attempts="4"><Sequence>'
            '<Action ID="NAVIGATE_TO" obj="radio_receiver"/><Action ID="TOGGLE_ON" obj="radio_receiver"/></Sequence>'
            '</RetryUntilSuccessful></BehaviorTree></root>']
    progs = E.stack_samples([E.compile_sample(x, task, is_xml=True) for x in xmls], V.MIN_BUCKET)
    inst = E.canonical_instances(task, 5)          # 3 x 5 = 15 rows: not a multiple of 4 devices
    noise = NoiseConfig(prob=0.4)                  # rows differ through their fold_in(key, row) keys
    out = {}
    for d in (1, 4):
        v = V.evaluate(progs, task, inst, jax.random.PRNGKey(7), noise=noise, devices=d, chunk=4)
        out[d] = {k: np.asarray(x).tolist() for k, x in v.__dict__.items()}
    print(json.dumps(out))
''')


@pytest.mark.timeout(900)
def test_four_devices_give_the_verdicts_of_one():
    flags = os.environ.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count=4"   # the suite's own kept
    env = dict(os.environ, XLA_FLAGS=flags.strip(), JAX_PLATFORMS="cpu",
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    r = subprocess.run([sys.executable, "-c", SCRIPT], cwd=ROOT, env=env, capture_output=True, text=True, timeout=880)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.strip().splitlines()[-1])
    one, four = out["1"], out["4"]
    assert one == four
    assert len(one["status"]) == 3 and len(one["status"][0]) == 5
    assert set(one["bound"][1]) == {3}                 # the endless retry: wake-ups, on every instance
    assert len(set(one["fail_code"][0] + one["fail_code"][2])) > 1, one   # the noise made rows differ


def test_split_host_presents_the_cpu_as_n_devices():
    """split_host(n) before JAX starts: n CPU devices; after (as in this process): a clear error; n <= 1: no-op."""
    import jax    # this process' backend starts below, after the subprocess check

    from mjx_world.evaluate import split_host

    code = "from mjx_world.evaluate import split_host; split_host(3); import jax; print(len(jax.devices('cpu')))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.strip() == "3", r.stderr[-1000:]
    assert split_host(None) is False and split_host(1) is False
    jax.devices()
    with pytest.raises(RuntimeError, match="before JAX"):
        split_host(2)
