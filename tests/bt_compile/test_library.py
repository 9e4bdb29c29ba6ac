"""bt_compile.library: PAL primitive ids, conditions, lexical variants, parameters (references: the thesis'
library files and the prompts in ../shared, docs/omnigibson-primitives.md)."""
import json
import re

import pytest

from bt_compile import library as L
from bt_compile import nodes
from tests.conftest import EPISODES, SHARED

LIB = EPISODES / "library"


def _shared_json(name):
    if not (LIB / name).exists():
        pytest.skip("../shared not available")
    return json.loads((LIB / name).read_text())


@pytest.mark.parametrize("name", ["pal_v1.json", "synonyms.json", "two_params.json", "solitary.json",
                                  "comment_templates.json"])
def test_package_data_equals_shared_copy(name):
    from importlib import resources
    shipped = resources.files("bt_compile").joinpath("data", name).read_bytes()
    if not (LIB / name).exists():
        pytest.skip("../shared not available")
    assert shipped == (LIB / name).read_bytes()


def test_notice_present():
    from importlib import resources
    text = resources.files("bt_compile").joinpath("data", "NOTICE.md").read_text()
    assert "MIT License" in text and "Battistini" in text


def test_primitive_ids_follow_pal_order():
    pal = list(_shared_json("pal_v1.json")["primitives"])
    assert len(pal) == 22
    assert list(L.PRIMITIVES[:22]) == pal
    assert L.PRIMITIVES[22:] == ("PLACE_UNDER", "ATTACH")
    assert len(set(L.PRIMITIVES)) == 24
    for i, p in enumerate(L.PRIMITIVES):
        assert L.leaf_id(p) == i and L.name_of(i) == p


def test_core_primitives_are_the_documented_15(shared_dir):
    doc = (shared_dir / "docs" / "omnigibson-primitives.md").read_text()
    m = re.search(r"There are 15:\s*\n(.*?)\.\n", doc, re.S)
    listed = [s.strip() for s in m.group(1).replace("\n", " ").split(",")]
    assert set(L.CORE_PRIMITIVES) == set(listed) == set(nodes.THESIS_EXECUTOR_COMPACT)
    assert len(L.CORE_PRIMITIVES) == 15
    assert set(L.GHOST_PRIMITIVES) == {"PUSH", "POUR", "FOLD", "UNFOLD", "SCREW", "HANG", "FLIP",
                                       "PLACE_UNDER", "ATTACH"}


def test_condition_ids():
    assert L.CONDITIONS[0] == "IS_OPEN" and len(L.CONDITIONS) == 10
    for i, c in enumerate(L.CONDITIONS):
        assert L.leaf_id(c) == 100 + i and L.name_of(100 + i) == c
    assert L.leaf_id("NOT_A_THING") == L.UNKNOWN_LEAF == -1
    assert L.name_of(-1) is None and L.name_of(99) is None


def test_every_synonym_and_solitary_variant_maps_to_its_primitive():
    syn = _shared_json("synonyms.json")["primitives"]
    sol = _shared_json("solitary.json")["primitives"]
    n = 0
    for canon, entry in syn.items():
        for s in entry["synonyms"]:
            rw = L.canonicalize(s)
            assert rw is not None and rw.canonical == canon and rw.kind == "synonym", s
            assert L.leaf_id(s, "lenient") == L.leaf_id(canon) and L.leaf_id(s, "exact") == -1
            n += 1
    for canon, variants in sol.items():
        for s in variants:
            rw = L.canonicalize(s)
            assert rw is not None and rw.canonical == canon and rw.kind == "solitary", s
            n += 1
    assert n == 22 * 3 + 22 * 2


def test_variant_tables_have_no_conflicts():
    """No spelling (case/separator-insensitive) names two different canonical leaves."""
    syn = _shared_json("synonyms.json")["primitives"]
    sol = _shared_json("solitary.json")["primitives"]
    seen = {}
    pairs = [(p, p) for p in L.PRIMITIVES] + [(c, c) for c in L.CONDITIONS]
    pairs += [(s, c) for c, e in syn.items() for s in e["synonyms"]]
    pairs += [(s, c) for c, vs in sol.items() for s in vs]
    for s, c in pairs:
        key = re.sub(r"[^A-Z0-9]", "", s.upper())
        assert seen.setdefault(key, c) == c, (s, c, seen[key])


@pytest.mark.parametrize("written,canon,kind", [
    ("GRASP", "GRASP", "exact"), ("grasp", "GRASP", "case"), ("Grasp", "GRASP", "case"),
    ("PlaceOnTop", "PLACE_ON_TOP", "case"), ("place-on-top", "PLACE_ON_TOP", "case"),
    ("GRAB", "GRASP", "synonym"), ("grab", "GRASP", "synonym"), ("SET_ON", "PLACE_ON_TOP", "synonym"),
    ("GO_TO", "NAVIGATE_TO", "synonym"), ("GoTo", "NAVIGATE_TO", "synonym"), ("CLAMP", "GRASP", "solitary"),
    ("is_open", "IS_OPEN", "case"), ("IsOnTop", "IS_ON_TOP", "case"), ("IS_ONTOP", "IS_ON_TOP", "synonym"),
    ("IS_NEXTTO", "IS_NEXT_TO", "synonym"),
])
def test_canonicalize(written, canon, kind):
    rw = L.canonicalize(written)
    assert rw == L.Rewrite(written, canon, kind)
    assert rw.changed == (kind != "exact")


@pytest.mark.parametrize("bad", ["", "STACK_ON_TOP", "RETURN_TO", "TOGOVERNER", "Sequence", "Inverter", None, 3])
def test_canonicalize_unknown(bad):
    assert L.canonicalize(bad) is None
    assert L.leaf_id(bad if isinstance(bad, str) else "", "lenient") == L.UNKNOWN_LEAF


def test_params():
    assert L.params("RELEASE") == L.ParamSpec((), ())
    g = L.params("GRASP")
    assert g.required == ("obj",) and "dest" not in g.accepted and "target" in g.accepted
    for p in ("PLACE_ON_TOP", "PLACE_INSIDE", "PLACE_NEXT_TO", "PLACE_NEAR_HEATING_ELEMENT", "PLACE_UNDER"):
        assert "dest" in L.params(p).accepted
    assert L.params("IS_INSIDE").required == ("obj", "dest")
    assert ("target", "dest") in L.params("IS_INSIDE").aliases
    assert L.params("IS_OPEN").required == ("obj",)
    assert L.params("IS_HAND_EMPTY").required == ()
    assert L.params("FOO") is None


def test_two_param_rewrite_uses_param2_as_destination():
    tp = _shared_json("two_params.json")["primitives"]
    for canon, entry in tp.items():
        attrs = ((entry["param1_name"], "held"), (entry["param2_name"], "place"))
        rw = L.two_param_rewrite(canon, attrs, canon)
        assert rw is not None and rw.kind == "two_param" and rw.params == (("obj", "place"),), canon
    rw = L.two_param_rewrite("PLACE_INSIDE", (("obj", "bottle"), ("dest", "fridge")), "PUT_IN")
    assert rw.original == "PUT_IN" and rw.params == (("obj", "fridge"),)
    assert L.two_param_rewrite("PLACE_INSIDE", (("obj", "fridge"),)) is None
    assert L.two_param_rewrite("GRASP", (("obj", "a"), ("dest", "b"))) is None


def test_normalize_allowed_on_every_prompt():
    path = EPISODES / "prompts.jsonl"
    if not path.exists():
        pytest.skip("../shared not available")
    for line in path.read_text().splitlines():
        p = json.loads(line)
        names = L.normalize_allowed(p["allowed_actions"])
        raw = re.findall(r"([A-Z_]+)\(", p["allowed_actions"])
        assert names == frozenset(raw) and names <= set(L.PRIMITIVES), p["allowed_actions"]
    assert L.normalize_allowed(["grasp", "IS_OPEN", "weird"]) == {"GRASP", "IS_OPEN", "weird"}
    assert L.normalize_allowed(None) == frozenset()
