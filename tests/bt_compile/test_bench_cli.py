"""``python -m bt_compile.bench``: its inputs are what it claims, its figures add up (tiny run, slow marker:
it compiles its own programs x instances executable)."""
import json

import numpy as np
import pytest

from bt_compile import bench
from bt_compile import status as st


def test_build_groups_and_scripts():
    groups = bench.build(5, 3, seed=2, max_nodes=40)
    assert sum(p.kind.shape[0] for p, _ in groups.values()) == 5
    for bucket, (progs, states) in groups.items():
        assert progs.size == bucket and states.script.shape[:3] == (progs.kind.shape[0], 3, bucket)
        leaves = np.isin(np.asarray(progs.kind), (1, 2, 3))
        assert ((states.length > 0) == leaves[:, None, :]).all()  # every user leaf has a script
        sync = np.asarray(progs.kind) == 1  # sync actions never script RUNNING (BT.CPP would throw)
        assert not (states.script[np.broadcast_to(sync[:, None, :], states.length.shape)] == st.RUNNING).any()


@pytest.mark.slow
def test_measure_counts(capsys):
    assert bench.main(["--trees", "3", "--instances", "4", "--max-ticks", "5", "--repeats", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["episodes"] == 12 and sum(out["final_status"].values()) == 12
    assert out["ticks"] <= 12 * 5 and out["micro_ticks"] == out["ticks"]  # exactly_once: one per tick
    assert out["ticks_per_s"] == round(out["ticks"] / out["run_s"]) and out["compile_s"] > 0


def test_build_flow_trees_compile_to_tables():
    from bt_compile import flow
    groups = bench.build(6, 2, seed=3, flow=True)
    assert sum(p.kind.shape[0] for p, _ in groups.values()) == 6
    for progs, _ in groups.values():
        host = {k: np.asarray(v) for k, v in progs.__dict__.items()}
        for i in range(progs.kind.shape[0]):
            assert flow.flow_ok(type(progs)(**{k: v[i] for k, v in host.items()}))


@pytest.mark.slow
def test_measure_flow_agrees(capsys):
    assert bench.main(["--trees", "3", "--instances", "4", "--max-ticks", "5", "--repeats", "1", "--flow"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["agree"] is True and out["flow"]["leaf_ticks"] == out["general"]["leaf_ticks"] > 0
    assert out["flow_over_general"] == out["flow"]["leaf_ticks_per_s"] / out["general"]["leaf_ticks_per_s"]


def test_corpus_paths_counts_each_path(tmp_path):
    """Every record is counted once: no program (a front-end verdict), flow tables or the general machine."""
    seq = ('<root BTCPP_format="4"><BehaviorTree ID="M"><Sequence><Action ID="OPEN" obj="a"/></Sequence>'
           '</BehaviorTree></root>')
    par = ('<root BTCPP_format="4"><BehaviorTree ID="M"><Parallel success_count="1" failure_count="1">'
           '<Action ID="OPEN" obj="a"/><Action ID="CLOSE" obj="a"/></Parallel></BehaviorTree></root>')
    path = tmp_path / "c.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in ({"bt_xml": seq}, {"bt_xml": par}, {"output": "no xml here"},
                                                      {"bt_xml": seq})) + "\n")
    out = bench.corpus_paths(str(path))
    assert (out["records"], out["no_program"], out["flow"], out["general"]) == (4, 1, 2, 1)
    assert out["flow_fraction"] == round(2 / 3, 4)


def test_cost_of_counts_the_compiled_hlo():
    """``--cost``'s figures come from the executable: bytes per lane scale with the array, a loop is a while."""
    import jax
    import jax.numpy as jnp
    x = jnp.zeros((8, 1000), jnp.float32)
    looped = jax.jit(lambda v, n: jax.lax.while_loop(lambda c: c[1] < n, lambda c: (c[0] * 2.0 + 1.0, c[1] + 1),
                                                     (v, 0))[0]).lower(x, 3).compile()
    out = bench.cost_of(looped, 8)
    assert out["whiles"] >= 1 and out["hlo_instructions"] > out["whiles"]
    assert out["bytes_accessed_per_lane"] >= 2 * 4 * 1000  # reads and writes its 1,000 floats at least once
    assert out["flops_per_lane"] > 0
