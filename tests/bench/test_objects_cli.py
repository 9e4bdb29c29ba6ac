"""``python -m bench.objects ACTIVITY``: the names a user can write, and an example tree that compiles
with every name resolved (issue #16)."""
import json

from bench import objects
from mjx_world import episodes
from mjx_world.task import load_task


def test_listing_and_example_tree_resolve(capsys):
    assert objects.main(["putting_away_Halloween_decorations", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    names = {o["name"]: o for o in d["objects"]}
    assert "pumpkin_1" in names and "graspable" in names["pumpkin_1"]["abilities"]
    cab = next(o for o in d["objects"] if o["bddl"] == "cabinet.n.01_1")
    assert cab["fixed"] and "openable" in cab["abilities"] and cab["resolves"]
    assert d["goal"][0].startswith("(forall (?pumpkin - pumpkin)")
    assert "PLACE_INSIDE" in d["allowed_primitives"]
    c = episodes.compile_sample(d["example_tree"], load_task("putting_away_Halloween_decorations"), is_xml=True)
    assert c.runnable and c.compiled.failure_class is None
    assert "GRASP" in d["example_tree"] and "PLACE_INSIDE" in d["example_tree"]


def test_text_listing_and_unknown_activity(capsys):
    assert objects.main(["00_turning_on_radio"]) == 0
    out = capsys.readouterr().out
    assert "radio_receiver_1" in out and "(toggled_on radio_receiver_1)" in out and "TOGGLE_ON" in out
    assert objects.main(["turning_on_radoi"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err and "turning_on_radio" in err
