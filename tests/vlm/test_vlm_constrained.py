"""Grammar-constrained decoding (vlm.grammar, vlm.constrained), the fast sampling path, the reduced
real-architecture builders (vlm.tiny --size reduced) and bench_sampling's bandwidth bound, on CPU."""
import json
import os
import subprocess
import sys

import pytest

from tests.conftest import ROOT, VLM_FAMILIES as FAMS, noise_image, require_vlm

torch = require_vlm("llguidance")

from vlm import grammar as G  # noqa: E402
from vlm.prompts import build_prompt  # noqa: E402

TASKS = ("00_turning_on_radio", "01_picking_up_trash")


# ------------------------------------------------------------------------------------------------ grammar


def test_vocabulary_from_the_prompt():
    voc = G.task_vocabulary(build_prompt("13_loading_the_car", "cot").model_text)
    assert voc.actions == ("NAVIGATE_TO", "GRASP", "PLACE_INSIDE", "OPEN", "CLOSE")
    assert voc.objects == ("car", "container", "digital_camera", "tennis_racket")
    with pytest.raises(G.GrammarError):
        G.task_vocabulary("no lists here")


@pytest.mark.parametrize("budget", [400, 700, 1024, 4096])
def test_fitted_grammar_fits_the_budget_and_grows_with_it(budget):
    voc = G.task_vocabulary(build_prompt("13_loading_the_car", "cot").model_text)
    g = G.fit_grammar(voc, budget)
    assert g.min_tokens() <= budget and g.analysis_chars <= budget // 2
    assert G.fit_grammar(voc, 2 * budget).text_chars >= g.text_chars
    with pytest.raises(G.GrammarError):
        G.fit_grammar(voc, 50)


def _matcher(lark, tok):
    import llguidance
    import llguidance.hf

    m = llguidance.LLMatcher(llguidance.hf.from_tokenizer(tok), llguidance.LLMatcher.grammar_from_lark(lark))
    assert not m.is_error(), m.get_error()
    return m


def _accepts(lark, tok, text):
    m = _matcher(lark, tok)
    return all(m.consume_token(t) for t in tok.encode(text)) and m.is_accepting()


RADIO_TREE = ('<root main_tree_to_execute="MainTree">\n  <BehaviorTree ID="MainTree">\n    <Sequence>\n'
              '      <Action ID="NAVIGATE_TO" obj="radio_receiver"/>\n      <RetryUntilSuccessful num_attempts="3">\n'
              '        <Action ID="TOGGLE_ON" obj="radio_receiver"/>\n      </RetryUntilSuccessful>\n    </Sequence>\n'
              '  </BehaviorTree>\n</root>')


@pytest.fixture(scope="module")
def qwen_tok(tiny_dirs):
    from transformers import AutoTokenizer

    return AutoTokenizer.from_pretrained(tiny_dirs["qwen"])


def test_grammar_accepts_task_trees_and_rejects_other_actions_and_objects(qwen_tok):
    tok, tree = qwen_tok, RADIO_TREE
    lark = G.task_grammar(build_prompt("00_turning_on_radio", "cot").model_text, max_chars=2048).lark
    analysis = ('scene_analysis:\n  target: "radio_receiver"\n  destination: ""\n  expanded_instruction: "turn it on"\n'
                '  scene_context: "on the table"\n  expected_sequence: "go, toggle"\nPlan:\n')
    assert _accepts(lark, tok, tree) and _accepts(lark, tok, analysis + tree)
    assert not _accepts(lark, tok, tree.replace("TOGGLE_ON", "TOGGLE_OFF"))  # not an allowed action
    assert not _accepts(lark, tok, tree.replace('obj="radio_receiver"/>\n      <Retry', 'obj="sofa"/>\n      <Retry'))
    assert not _accepts(lark, tok, tree.replace("<Sequence>", "<Inverter>"))  # the thesis executor rejects it
    assert not _accepts(lark, tok, tree[:-3])  # an unclosed tree is no sentence


def _big_tree(voc, depth=5, children=40, seed=0):
    """A tree larger than any recorded or planned one (those: 4 levels, 36 children, 90 leaves, 6,102 chars)."""
    import random

    rng = random.Random(seed)
    leaves = [0]

    def node(level, n_children, indent):
        pad, inner = ("\n" + " " * min(i, G.INDENT) for i in (indent, indent + 2))
        if level == depth:
            leaves[0] += 1
            return G._leaf(rng.choice(voc.actions), rng.choice(voc.objects))
        if level % 2 == 1:  # a retry around a control, inside the nesting
            return (f'<RetryUntilSuccessful num_attempts="{rng.randint(1, 9)}">{inner}'
                    + node(level + 1, n_children, indent + 2) + f"{pad}</RetryUntilSuccessful>")
        c = rng.choice(G.CONTROL_NODES)
        n = n_children if level == 0 else 2
        return f"<{c}>" + "".join(inner + node(level + 1, n_children, indent + 2) for _ in range(n)) + f"{pad}</{c}>"

    body = node(0, children, 4)
    return (f'<root main_tree_to_execute="MainTree">\n  <BehaviorTree ID="MainTree">\n    {body}\n'
            f'  </BehaviorTree>\n</root>'), leaves[0]


def test_grammar_accepts_trees_larger_than_real_ones_and_rejects_malformed(qwen_tok):
    prompt = build_prompt("13_loading_the_car", "cot").model_text
    voc = G.task_vocabulary(prompt)
    lark = G.task_grammar(prompt, max_chars=1024).lark  # the size of the tree is not bounded by the budget
    tree, leaves = _big_tree(voc)
    assert leaves >= 100 and len(tree) > 6102 and tree.count("<Sequence>") + tree.count("<Fallback>") > 40
    assert _accepts(lark, qwen_tok, tree)
    leaf = G._leaf("OPEN", "car")
    wrap = lambda body: (f'<root main_tree_to_execute="MainTree">\n<BehaviorTree ID="MainTree">\n{body}\n'
                         '</BehaviorTree>\n</root>')
    assert _accepts(lark, qwen_tok, wrap(f"<Fallback>\n{leaf}\n{leaf}\n</Fallback>"))
    for bad in [
        f"<Sequence>\n{leaf}\n</Fallback>",  # mismatched closing tag
        "<Sequence>\n</Sequence>",  # a control without children
        f'<Sequence>\n<RetryUntilSuccessful num_attempts="3">\n{leaf}\n{leaf}\n</RetryUntilSuccessful>\n</Sequence>',
        f'<Sequence>\n<RetryUntilSuccessful num_attempts="0">\n{leaf}\n</RetryUntilSuccessful>\n</Sequence>',
        f"<Sequence>\n<!-- open the car -->\n{leaf}\n</Sequence>",  # comments are not offered
        f'<Sequence>\n<Condition ID="IS_OPEN" obj="car"/>\n</Sequence>',
        leaf,  # the top node is a control
        f"<Sequence>\n{leaf}\n</Sequence>\n<Sequence>\n{leaf}\n</Sequence>",  # two roots in one tree
    ]:
        assert not _accepts(lark, qwen_tok, wrap(bad)), bad
    assert not _accepts(lark, qwen_tok, tree.replace("</Sequence>", "", 1))


def test_tracker_completes_every_prefix_within_its_reserve(qwen_tok):
    prompt = build_prompt("13_loading_the_car", "cot").model_text
    g = G.task_grammar(prompt, max_chars=1024)
    tree, _ = _big_tree(g.vocabulary, depth=4, children=6)
    cuts = [i + 1 for i, ch in enumerate(tree) if ch == ">"]
    for cut in cuts[::3] + [0]:
        t = g.tracker()
        t.feed(tree[:cut])
        assert t.at_boundary == (cut > 0) and not t.closed or cut == len(tree)
        done = tree[:cut] + t.completion()
        assert _accepts(g.lark, qwen_tok, done), done[-300:]
        assert len(t.completion()) <= t.reserve()
    t = g.tracker()
    t.feed(tree)
    assert t.closed and t.completion() == ""


# ------------------------------------------------------------------------------- constrained sampling


@pytest.fixture(scope="module")
def qwen(tiny_dirs):
    from vlm.load import load_model

    return load_model("qwen", tiny_dirs["qwen"], quant="fp32", device="cpu")


def _requests():
    from vlm.sample import SampleRequest

    return [SampleRequest(t, build_prompt(t, "cot").model_text, noise_image(i), meta={"activity": build_prompt(
        t, "cot").activity}) for i, t in enumerate(TASKS)]


def _runnable(sample):
    from mjx_world import episodes
    from mjx_world.task import load_task

    return episodes.compile_sample(sample.text, load_task(sample.meta["activity"])).runnable


def test_constrained_samples_are_runnable_trees_and_unconstrained_are_not(qwen):
    from vlm.sample import sample_requests

    kw = dict(k=2, batch_size=4, max_new_tokens=400, seed=0)
    grammar = list(sample_requests(qwen, _requests(), constrained=True, **kw))
    assert len(grammar) == 4 and all(s.finished and s.xml for s in grammar)
    assert all(_runnable(s) for s in grammar), [s.text[-200:] for s in grammar]
    assert all(s.meta["constrained"] and s.meta["mask_steps"] > 0 for s in grammar)
    assert all(s.completion_tokens <= 400 for s in grammar)
    assert any(s.meta["forced_rows"] for s in grammar)  # 400 tokens: the trees were closed by the forced completion
    plain = list(sample_requests(qwen, _requests(), **kw))
    assert not any(_runnable(s) for s in plain)


def test_collated_batches_equal_the_processor_batch(tiny_dirs):
    from vlm.load import load_model
    from vlm.sample import collate, encode_request, prepare_inputs

    for fam in FAMS:
        lm = load_model(fam, tiny_dirs[fam], quant="fp32", device="cpu")
        rows = _requests() + _requests()[1:]  # two prompt lengths: left padding
        want = prepare_inputs(lm, [r.prompt for r in rows], [r.image for r in rows])
        got = collate(lm, [encode_request(lm, r) for r in rows])
        assert set(got) == set(want) and all(torch.equal(got[k], want[k]) for k in want), fam


def test_fast_path_groups_by_prompt_length_and_matches_legacy_greedy(qwen):
    from vlm.sample import sample_requests

    reqs = list(reversed(_requests()))  # the longer prompt first
    kw = dict(k=2, batch_size=2, max_new_tokens=6, temperature=0, parse=False)
    fast = list(sample_requests(qwen, reqs, **kw))
    lens = [s.prompt_tokens for s in fast]
    assert lens == sorted(lens) and fast[0].task == TASKS[0]  # shortest prompts batched first
    legacy = {(s.task, s.index): s.text for s in sample_requests(qwen, reqs, fast=False, **kw)}
    assert {(s.task, s.index): s.text for s in fast} == legacy  # same rows per batch: greedy text identical
    static = {(s.task, s.index): s.text for s in sample_requests(qwen, reqs, cache="static", **kw)}
    assert static == legacy


# ---------------------------------------------------------------------- reduced real-size architectures


@pytest.mark.parametrize("fam", FAMS)
def test_reduced_architecture_builds_loads_and_samples(fam, tmp_path):
    from vlm.load import load_model
    from vlm.sample import sample_requests
    from vlm.tiny import FULL_ARCH, build_tiny, reduced_arch

    out = build_tiny(fam, tmp_path / fam, size="reduced")
    cfg = json.loads((out / "config.json").read_text())
    tc, full = cfg["text_config"], FULL_ARCH[fam]
    assert tc["num_attention_heads"] // tc["num_key_value_heads"] == full["heads"] // full["kv_heads"]
    assert tc["num_hidden_layers"] == reduced_arch(fam)["layers"]
    lm = load_model(fam, out, quant="fp32", device="cpu")
    got = list(sample_requests(lm, _requests()[:1], k=2, batch_size=2, max_new_tokens=300, constrained=True))
    assert all(s.finished and _runnable(s) for s in got)


PUBLISHED = json.loads((ROOT / "tests" / "vlm" / "data" / "published_configs.json").read_text())


def _text_value(tc, key):
    rope = tc.rope_parameters or {}
    if key == "head_dim":
        return getattr(tc, "head_dim", None) or tc.hidden_size // tc.num_attention_heads
    if key == "mrope_section":
        return rope["mrope_section"]
    if key == "rope_theta":
        return rope.get("full_attention", rope).get("rope_theta")
    if key == "rope_local_base_freq":
        return rope["sliding_attention"]["rope_theta"]
    if key == "rope_scaling":
        full = rope["full_attention"]
        return {"factor": full["factor"], "rope_type": full["rope_type"]}
    if key == "sliding_window_pattern":  # every 6th layer global, the others sliding
        types = tc.layer_types
        pattern = [i for i, t in enumerate(types) if t == "full_attention"]
        assert set(types) == {"sliding_attention", "full_attention"}
        assert pattern == list(range(5, len(types), 6)), pattern
        return 6
    return getattr(tc, key)


@pytest.mark.parametrize("fam", FAMS)
def test_full_architectures_are_the_published_configs(fam, tmp_path):
    """vlm.tiny --size full: every cited number of the published config (tests/vlm/data), and the parameter
    count of the published checkpoint (built on the meta device: no memory)."""
    from vlm.families import get_family
    from vlm.tiny import FULL_ARCH, _ARCH_BUILDERS

    want = PUBLISHED[fam]
    config, image_processor, processor_kwargs = _ARCH_BUILDERS[fam](tmp_path, FULL_ARCH[fam])
    tc, vc = config.text_config, config.vision_config
    got_text = {k: _text_value(tc, k) for k in want["text"]}
    assert got_text == want["text"]
    assert {k: getattr(vc, k) for k in want["vision"]} == want["vision"]
    for key in ("tie_word_embeddings", "scale_factor", "mm_tokens_per_image"):
        if key in want:
            assert getattr(config, key) == want[key], key
    proc = {**image_processor.to_dict(), **processor_kwargs}
    if "min_pixels" not in proc and "shortest_edge" in proc["size"]:  # transformers 5 keeps them in `size`
        proc.update(min_pixels=proc["size"]["shortest_edge"], max_pixels=proc["size"]["longest_edge"])
    assert {k: proc[k] for k in want["processor"]} == want["processor"]
    with torch.device("meta"):
        model = get_family(fam).model_class()(config)
    assert sum(p.numel() for p in model.parameters()) == want["params"]


# --------------------------------------------------------------------------------- bandwidth bound


def test_kv_bytes_count_sliding_layers_up_to_their_window():
    from transformers import Gemma3TextConfig

    from vlm.bench_sampling import kv_bytes_per_row

    cfg = Gemma3TextConfig(num_hidden_layers=6, num_key_value_heads=4, head_dim=256, sliding_window=1024,
                           layer_types=["sliding_attention"] * 5 + ["full_attention"])
    per_token = 2 * 4 * 256 * 2  # K and V, kv heads x head_dim, bf16
    assert kv_bytes_per_row(cfg, 512) == 6 * 512 * per_token
    assert kv_bytes_per_row(cfg, 4096) == (5 * 1024 + 4096) * per_token


# --------------------------------------------------------------------------------------- end to end


@pytest.mark.slow
def test_sweep_constrained_both_side_by_side(tiny_dirs, tmp_path):
    """bench.sweep --constrained both: 100% bt_valid under the grammar, not without it, in one report."""
    import pandas as pd
    from PIL import Image

    (tmp_path / "img").mkdir()
    for i, t in enumerate(TASKS):
        Image.fromarray(noise_image(i)).save(tmp_path / "img" / f"{t}.png")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HF_HUB_OFFLINE": "1", "BTBATCH_IMAGE_DIR": str(tmp_path / "img"),
           "OMP_NUM_THREADS": "1"}
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "bench.sweep", "--model", "qwen", "--weights", str(tiny_dirs["qwen"]), "--tasks",
           ",".join(TASKS), "--k", "3", "--instances", "4", "--out", str(out), "--no-progress", "--constrained", "both"]
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=1500)
    assert r.returncode == 0, r.stderr[-2000:]
    summary = pd.read_csv(out / "summary.csv")
    by = summary.groupby("model")["bt_valid_rate"].mean()
    assert by["qwen+grammar"] == 1.0 and by["qwen"] < 1.0
    assert "qwen+grammar" in (out / "report.md").read_text()
