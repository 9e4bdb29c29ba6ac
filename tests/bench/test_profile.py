"""bench.profile --leaf: the world leaf alone on random calls (the command behind the world side's refactors)."""
import json

from bench import profile


def test_leaf_prints_cost_fusions_and_an_output_digest(capsys):
    assert profile.main(["--leaf", "--activity", "turning_on_radio", "--instances", "8", "--calls", "3",
                         "--repeats", "1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["activity"] == "turning_on_radio" and out["instances"] == 8 and out["calls"] == 3
    assert out["us_per_lane_call"] > 0 and out["bytes_accessed_per_lane_call"] > 0 and out["fusions"] > 0
    assert len(out["outputs_sha256"]) == 64 and int(out["outputs_sha256"], 16) >= 0
