"""vlm.prompts: the 40 thesis prompts byte for byte, generated prompts for any activity, two-turn format."""
import json
import subprocess
import sys

import pytest

from tests.conftest import EPISODES, ROOT
from vlm import prompts as P


def _shared_prompts():
    path = EPISODES / "prompts.jsonl"
    if not path.exists():
        pytest.skip("../shared is not beside the repository")
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines() if line.strip()]


def test_all_40_thesis_prompts_reproduced_byte_for_byte():
    rows = _shared_prompts()
    assert len(rows) == 40
    for r in rows:
        p = P.build_prompt(r["task"], r["condition"])
        assert p.source == "thesis"
        assert p.text.encode("utf-8") == r["prompt"].encode("utf-8"), (r["task"], r["condition"])
        assert p.instruction == r["instruction"]
        assert ", ".join(p.allowed_actions) == r["allowed_actions"].strip().strip("[]")
        assert ", ".join(p.available_objects) == r["available_objects"]
        # the activity name selects the same prompt
        assert P.build_prompt(r["activity"], r["condition"]).text == r["prompt"]


def test_shipped_copy_is_the_thesis_file():
    shared = (EPISODES / "prompts.jsonl")
    if not shared.exists():
        pytest.skip("../shared is not beside the repository")
    assert (ROOT / "bench" / "thesis" / "data" / "thesis_prompts.jsonl").read_bytes() == shared.read_bytes()
    assert "MIT License" in (ROOT / "bench" / "thesis" / "data" / "NOTICE.md").read_text()


def test_standard_layout_renders_the_thesis_prompts_from_their_fields():
    """render_prompt is the thesis' layout: the recorded fields give back the recorded text."""
    import re

    same = set()
    for r in _shared_prompts():
        p = P.thesis_prompt(r["task"], r["condition"])
        wf = re.search(r"\nWorkflow: (.*)\n", r["prompt"])
        text = P.render_prompt(instruction=r["instruction"], allowed_actions=p.allowed_actions,
                               available_objects=p.available_objects, rooms=p.rooms, condition=r["condition"],
                               workflow=wf.group(1) if wf else None)
        if text == r["prompt"]:
            same.add((r["task"], r["condition"]))
    assert ("00_turning_on_radio", "cot") in same and ("01_picking_up_trash", "cot") in same
    assert ("13_loading_the_car", "zero-shot") in same
    assert len(same) >= 18  # the rest were hand-edited per task in the thesis (extra notes, step lists)


def test_model_text_drops_only_the_raw_marker():
    p = P.build_prompt("00_turning_on_radio", "zero-shot")
    assert p.text.startswith("__RAW__\nROLE: Embodied Planner")
    assert p.model_text == p.text[len("__RAW__\n"):]


def test_generated_prompt_loading_the_car():
    p = P.build_prompt("loading_the_car", "cot", generated=True)
    assert p.source == "generated" and p.text.startswith(P.HEADER.replace("{example}", P.DEFAULT_EXAMPLE))
    assert p.rooms == ("garage", "living_room")
    assert "The robot is in a scene with these rooms: garage, living_room.\n" in p.text
    # inside(x, car) with an openable car: PLACE_INSIDE plus OPEN/CLOSE, in the thesis' order
    assert p.action_names == ("NAVIGATE_TO", "GRASP", "PLACE_INSIDE", "OPEN", "CLOSE")
    assert {"car", "container", "digital_camera", "tennis_racket"} <= set(p.available_objects)
    assert "digital_camera is inside the container" in p.instruction
    wf = p.text.split("Workflow:\n")[1]
    lines = [l for l in wf.splitlines() if l[:1].isdigit()]
    # the camera goes into the container before the container goes into the car; the car is opened first
    cam = next(i for i, l in enumerate(lines) if "GRASP(digital_camera)" in l)
    cont = next(i for i, l in enumerate(lines) if "GRASP(container)" in l)
    opened = next(i for i, l in enumerate(lines) if "OPEN(car)" in l)
    assert cam < cont and opened < cont
    assert p.text.endswith(P.SIMPLEST_SEQUENCE + "\n")
    zs = P.build_prompt("loading_the_car", "zero-shot", generated=True)
    assert "Workflow" not in zs.text and P.SIMPLEST_SEQUENCE not in zs.text


def test_generated_prompt_actions_follow_goal_predicates():
    radio = P.build_prompt("turning_on_radio", "zero-shot", generated=True)
    assert radio.action_names == ("NAVIGATE_TO", "TOGGLE_ON")
    assert radio.available_objects == ("floor", "radio_receiver", "table")  # as the thesis listed them
    trash = P.build_prompt("picking_up_trash", "zero-shot", generated=True)
    assert trash.action_names == ("NAVIGATE_TO", "GRASP", "PLACE_INSIDE")  # the ashcan is not openable
    assert trash.available_objects == ("ashcan", "can_of_soda_1", "can_of_soda_2", "can_of_soda_3", "floor")


def test_generated_names_resolve_to_objects():
    from mjx_world.task import load_task

    task = load_task("putting_away_Halloween_decorations")
    p = P.generated_prompt(task, "cot")
    for name in p.available_objects:
        assert name.lower() in task.aliases, name


def test_generated_prompt_for_many_activities():
    from bddl.activity import get_all_activities
    from mjx_world.task import load_task

    acts = sorted(get_all_activities())[::97][:8]
    loaded = 0
    for a in acts:
        try:
            task = load_task(a)
        except Exception:
            continue
        loaded += 1
        for cond in P.CONDITIONS:
            p = P.generated_prompt(task, cond)
            assert "\nInstruction: Make sure that " in p.text, a
            assert p.allowed_actions[0] == "NAVIGATE_TO(obj)"
            assert set(p.action_names) <= set(P.ACTION_ORDER)
    assert loaded >= 6


def test_two_turn_format_round_trips_through_extract():
    from bt_compile.extract import extract

    analysis = {"target": "radio_receiver", "destination": "", "expanded_instruction": "Turn on the radio",
                "scene_context": 'radio "on" the table', "expected_sequence": "navigate, toggle"}
    xml = ('<root main_tree_to_execute="MainTree">\n  <BehaviorTree ID="MainTree">\n    <Sequence>\n'
           '      <Action ID="NAVIGATE_TO" obj="radio_receiver"/>\n    </Sequence>\n  </BehaviorTree>\n</root>')
    answer = P.assistant_text(analysis, xml)
    ex = extract(answer, mode="thesis")
    assert ex.xml == xml
    assert ex.scene_analysis == analysis
    msgs = P.chat_messages("PROMPT", answer)
    assert [m["role"] for m in msgs] == ["user", "assistant"]
    assert msgs[0]["content"][0] == {"type": "image"} and msgs[0]["content"][1]["text"] == "PROMPT"


def test_import_needs_no_torch():
    """vlm's text modules and bench's live-model source import without torch/transformers (lazy imports)."""
    code = ("import sys, vlm.prompts, vlm.families, vlm.evaluate, vlm.bench_sampling, bench.sources; "
            "bad = {'torch', 'transformers', 'peft'} & set(sys.modules); assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_torch_is_imported_only_inside_vlm():
    """No module outside vlm/ imports torch, transformers or peft (style.md, habit 8)."""
    import re

    pattern = re.compile(r"^\s*(import|from)\s+(torch|transformers|peft|bitsandbytes)\b", re.M)
    offenders = []
    for pkg in ("bt_compile", "mjx_world", "bench"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            if pattern.search(path.read_text(encoding="utf-8")):
                offenders.append(str(path.relative_to(ROOT)))
    assert not offenders
    assert pattern.search("    import torch\n") and pattern.search("from transformers import X\n")


def test_unknown_condition_is_an_error():
    with pytest.raises(ValueError, match="--prompt"):
        P.build_prompt("00_turning_on_radio", "few-shot")
