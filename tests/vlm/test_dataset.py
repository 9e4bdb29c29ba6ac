"""vlm.dataset: a simulator-verified two-turn training set. Labels are re-verified here by an independent
route (the assistant text is extracted like a model output, compiled, and run on the regenerated instance),
augmentations keep their constructs and prompt cues, lexical variants map back to the canonical plan, and
vlm.finetune's reader accepts the files."""
from __future__ import annotations

import json
import os
import random

import jax
import numpy as np
import pytest

from bt_compile import library
from bt_compile.extract import extract
from bt_compile.parse import parse
from vlm import dataset as D

#: three activities (one per split) of one shape of the world's statics (all with an after-step pass: a fridge,
#: a sink), so that the planner and the evaluator compile once for all of them
ACTIVITIES = ("preparing_lunch_box", "carrying_in_groceries", "bringing_water")
PLAN = (("NAVIGATE_TO", "sack"), ("GRASP", "sack"), ("NAVIGATE_TO", "car"), ("PLACE_INSIDE", "car"),
        ("NAVIGATE_TO", "car"), ("CLOSE", "car"), ("NAVIGATE_TO", "radio"), ("TOGGLE_ON", "radio"))
#: the construct each structural template must put in the tree
CONSTRUCT = {"retry": "RetryUntilSuccessful", "fallback": "Fallback", "timeout": "Timeout", "condition": "Condition",
             "subtree": "SubTree"}


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("ds")
    summary = D.build(ACTIVITIES, out, instances=2, images=False, seed=0)
    rows = {s: [json.loads(l) for l in open(out / f"{s}.jsonl")] for s in D.SPLITS}
    return out, summary, rows


def _tags(xml: str) -> list[str]:
    doc = parse(xml).doc
    assert doc is not None, xml
    return [n.tag for t in doc.trees for n in t.root.walk()]


def _canonical_leaves(xml: str) -> list[tuple[str, str | None]]:
    """(canonical primitive, destination-or-obj) of every Action, two-parameter forms reduced as the
    validator does (library.two_param_rewrite)."""
    doc = parse(xml).doc
    trees = {t.id: t.root for t in doc.trees}

    def walk(n):  # execution order, SubTree calls expanded
        if n.tag == "SubTree":
            yield from walk(trees[n.id])
            return
        yield n
        for c in n.children:
            yield from walk(c)
    out = []
    for n in walk(trees["MainTree"]):
        if n.tag == "Action":
            rw = library.canonicalize(n.id)
            assert rw is not None and library.is_primitive(rw.canonical), n.id
            attrs = tuple((k, v) for k, v in n.attrs if k != "ID")
            two = library.two_param_rewrite(rw.canonical, attrs, n.id)
            out.append((rw.canonical, dict(two.params)["obj"] if two else n.attr("obj")))
    return out


# ------------------------------------------------------------------------------------------ pure parts
@pytest.mark.parametrize("structure", [(s,) for s in D.STRUCTURES] + list(D.MIXED))
def test_every_template_adds_its_construct_phrase_and_constraint(structure):
    aug = D.augment(PLAN, structure)
    xml = D.to_xml(aug.tree)
    tags = _tags(xml)
    for s in structure:
        assert CONSTRUCT[s] in tags, (s, xml)
    assert len(aug.phrases) == len(aug.constraints) == len(structure)
    assert aug.structure == tuple(sorted(structure, key=D._ORDER.index))
    # the original plan's steps still appear in order (plan-B branches and checks are additions)
    leaves = [(n.attr("ID"), n.attr("obj")) for n in D.leaves(aug.tree) if n.tag == "Action"]
    it = iter(leaves)
    assert all(step in it for step in PLAN), leaves
    if "condition" in structure:
        assert set(aug.conditions) == {"IS_INSIDE", "IS_CLOSED", "IS_TOGGLED_ON"}


def test_linear_base_is_one_sequence_of_commented_actions():
    xml = D.to_xml(D.linear_tree(PLAN))
    assert _tags(xml) == ["Sequence"] + ["Action"] * len(PLAN)
    assert "<!-- Navigate to sack -->" in xml and "<!-- Place inside car -->" in xml


def test_lexical_rewrite_resolves_back_to_the_canonical_plan():
    base = D.augment(PLAN, ("subtree",)).tree
    seen_kinds = set()
    for seed in range(12):
        tree, names, kinds, two = D.lexical_augment(base, random.Random(seed), p_synonym=0.7, p_solitary=0.2,
                                                    p_two_param=0.5)
        assert (two == {"PLACE_INSIDE"}) == ("two_param" in kinds)
        seen_kinds |= set(kinds)
        assert _canonical_leaves(D.to_xml(tree)) == list(PLAN)
        for canon, written in names.items():
            assert library.canonicalize(written).canonical == canon
    assert seen_kinds == {"synonym", "solitary", "two_param"}


def test_split_is_by_activity_and_fills_every_split():
    acts = [f"a{i}" for i in range(20)]
    split = D.split_activities(acts, seed=3)
    assert set(split) == set(acts)
    counts = {s: sum(v == s for v in split.values()) for s in D.SPLITS}
    assert counts == {"train": 16, "val": 2, "test": 2}
    assert D.split_activities(acts, seed=3) == split


# ------------------------------------------------------------------------------------------ built dataset
def test_dataset_splits_are_disjoint_by_activity(built):
    _out, summary, rows = built
    by_split = {s: {r["activity"] for r in rows[s]} for s in D.SPLITS}
    assert all(by_split[s] for s in D.SPLITS), by_split
    assert not (by_split["train"] & by_split["val"]) and not (by_split["train"] & by_split["test"])
    assert not (by_split["val"] & by_split["test"])
    assert set().union(*by_split.values()) == set(ACTIVITIES)
    assert sum(summary["records"].values()) == sum(len(v) for v in rows.values())
    assert all(r["split"] == s for s in D.SPLITS for r in rows[s])


def test_every_label_reverifies_in_the_simulator(built):
    """Independent of the builder: extract the XML from the assistant text like a model output, compile it,
    run it on the regenerated instance; SUCCESS and the BDDL goal must hold."""
    from bt_compile import status as S
    from bt_compile.program import pad, stack
    from mjx_world.evaluate import evaluate
    from mjx_world.task import load_task
    _out, _summary, rows = built
    recs = [r for s in D.SPLITS for r in rows[s]]
    assert {r["instance"] for r in recs} == {0, 1}
    for act in ACTIVITIES:
        task = load_task(act)
        inst = D.instances_for(task, 2, seed=0)
        for m in (0, 1):
            mine = [r for r in recs if r["activity"] == act and r["instance"] == m]
            assert mine, (act, m)
            progs = []
            for r in mine:
                text = r["messages"][1]["content"][0]["text"]
                ex = extract(text, mode="thesis")
                assert ex.xml is not None and ex.xml.strip() == r["bt_xml"].strip()
                assert ex.scene_analysis is not None and set(ex.scene_analysis) >= {"target", "expected_sequence"}
                c = D.compile_label(ex.xml, task, "omnigibson")
                assert c.program is not None, (r["id"], c.failure_class)
                progs.append(c.program)
            size = max([p.size for p in progs] + [64])
            one = jax.tree_util.tree_map(lambda x, m=m: np.asarray(x)[m:m + 1], inst)
            res = evaluate(stack([pad(p, size) for p in progs]), task, one, jax.random.PRNGKey(0))
            assert np.asarray(res.goal_satisfied)[:, 0].all(), [r["id"] for r in mine]
            assert (np.asarray(res.status)[:, 0] == S.SUCCESS).all()


def test_augmented_records_carry_their_constructs_and_prompt_cues(built):
    _out, _summary, rows = built
    recs = [r for s in D.SPLITS for r in rows[s]]
    augmented = [r for r in recs if r["structure"]]
    assert len(augmented) == len(recs) // 2  # one structural episode per base episode, all verified
    for r in augmented:
        prompt = r["messages"][0]["content"][1]["text"]
        tags = _tags(r["bt_xml"])
        for s in r["structure"]:
            assert CONSTRUCT[s] in tags, r["id"]
        assert prompt.count("CONSTRAINT: ") == len(r["structure"])
        assert "simplest Sequence" not in prompt
        if "condition" in r["structure"]:
            assert "Allowed Conditions: [" in prompt
    for r in recs:
        if not r["structure"]:
            assert set(_tags(r["bt_xml"])) == {"Sequence", "Action"}


def test_lexical_records_resolve_to_the_canonical_plan_and_prompt(built):
    _out, _summary, rows = built
    recs = [r for s in D.SPLITS for r in rows[s]]
    lexical = [r for r in recs if r["lexical"]]
    assert lexical and len(lexical) < len(recs)
    for r in recs:
        leaves = _canonical_leaves(r["bt_xml"])
        canonical = [tuple(a) for a in r["canonical_actions"]]
        if not r["structure"]:
            assert leaves == canonical, r["id"]
        # every leaf name written is offered (as written) in the prompt's Allowed Actions
        prompt = r["messages"][0]["content"][1]["text"]
        allowed = prompt.split("Allowed Actions: [", 1)[1].split("]", 1)[0]
        offered = {a.split("(")[0].strip() for a in allowed.split("),")}
        written = {n.id for t in parse(r["bt_xml"]).doc.trees for n in t.root.walk() if n.tag == "Action"}
        assert written <= offered, (r["id"], written, offered)


def test_finetune_reader_accepts_the_files(built):
    from vlm.finetune import read_dataset, split_turns, user_text
    out, _summary, rows = built
    got = read_dataset(out / "train.jsonl")
    assert [r["id"] for r in got] == [r["id"] for r in rows["train"]]
    users, answer = split_turns(got[0])
    assert users[0]["role"] == "user" and users[0]["content"][0] == {"type": "image"}
    assert answer.startswith("scene_analysis:\n") and "Plan:\n<root" in answer
    assert "Instruction: " in user_text(got[0])


def test_a_wrong_label_is_rejected_by_verification():
    """Verification can fail: a plan with its last step dropped never reaches the goal."""
    from bench.planner import plan
    from mjx_world.task import load_task
    task = load_task("carrying_in_groceries")
    state = jax.tree_util.tree_map(lambda x: x[0], D.instances_for(task, 1))
    res = plan(task, state)
    names = D.object_names_for_prompt(task, [s for _, s in res.slots if s >= 0], "omnigibson")
    acts = [(p, None if s < 0 else names[s]) for p, s in res.slots]
    good = D.to_xml(D.linear_tree(acts))
    bad = D.to_xml(D.linear_tree(acts[:-1]))
    assert D.verify(task, [good, bad], state, profile="omnigibson").tolist() == [True, False]


@pytest.mark.skipif(os.environ.get("MUJOCO_GL", "osmesa") not in ("osmesa", "egl"), reason="needs offscreen GL")
def test_images_are_rendered_and_referenced(tmp_path):
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    try:
        summary = D.build(["carrying_in_groceries"], tmp_path, instances=1, images=True, width=96, height=72,
                          structural_per_base=0)
    except Exception as e:  # rendering unavailable on this machine
        pytest.skip(f"rendering unavailable: {type(e).__name__}: {e}")
    rows = [json.loads(l) for s in D.SPLITS for l in open(tmp_path / f"{s}.jsonl")]
    assert len(rows) == 1 and sum(summary["records"].values()) == 1
    from PIL import Image
    with Image.open(tmp_path / rows[0]["image"]) as im:
        assert im.size == (96, 72)
        assert np.asarray(im.convert("RGB")).reshape(-1, 3).std(0).max() > 0  # not a blank frame


def test_help_description_is_the_package_docstring():
    from vlm.dataset.builder import DESCRIPTION
    assert DESCRIPTION == D.__doc__.splitlines()[0]
