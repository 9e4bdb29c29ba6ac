"""bench.variation: the report of two sweeps (with and without the outcome model) from their episode tables."""
import pandas as pd

from bench import variation as V


def _table(success, modelled=None, labels=None):
    rows = []
    for s, row in enumerate(success):
        for m, ok in enumerate(row):
            rows.append(dict(task="t", model="replay", condition="cot", index=s, instance=m, success=bool(ok),
                             modelled_failure=bool(modelled[s][m]) if modelled else False,
                             failure_label=(labels[s][m] if labels else ("none" if ok else "goal_unmet"))))
    return pd.DataFrame(rows)


def test_analyse_separates_instance_and_model_variation():
    with_model = _table([[1, 0, 1, 1], [1, 1, 1, 1], [0, 0, 0, 0]],
                        modelled=[[0, 1, 1, 0], [0, 0, 0, 0], [0, 0, 0, 0]],
                        labels=[["none", "drift", "none", "none"], ["none"] * 4, ["goal_unmet"] * 4])
    without = _table([[1, 1, 1, 1], [1, 0, 1, 1], [0, 0, 0, 0]])
    rep = V.analyse(with_model, without)
    assert rep["n_samples"] == 3 and rep["n_instances"] == 4
    assert rep["varying"] == 1 and rep["varying_instances_alone"] == 1
    assert [s["id"] for s in rep["samples"]] == ["t/replay/cot/0", "t/replay/cot/1"]
    s0, s1 = rep["samples"]
    assert s0["success_probability"] == 0.75 and not s0["varies_with_instances_alone"]
    assert s0["modelled_failures"] == 2 and s0["recovered_after_modelled_failure"] == 1
    assert s0["outcomes"] == {"none": 3, "drift": 1}
    assert s1["varies_with_instances_alone"] and s1["success_probability"] == 1.0
    assert rep["samples_recovering"] == 1
    assert abs(sum(rep["variance_shares"][k] for k in ("samples", "instances", "outcomes")) - 1) < 1e-9
    assert "t/replay/cot/0" in V.format_report(dict(profile="omnigibson", **rep))
