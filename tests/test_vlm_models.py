"""vlm.tiny / vlm.load / vlm.sample / vlm.finetune / vlm.evaluate on tiny random-weight models (CPU, offline)."""
import hashlib
import json
import os
import subprocess
import sys

import numpy as np
import pytest

os.environ["HF_HUB_OFFLINE"] = "1"
os.environ["TRANSFORMERS_OFFLINE"] = "1"

torch = pytest.importorskip("torch")
pytest.importorskip("transformers")
pytest.importorskip("peft")

from tests.conftest import ROOT  # noqa: E402
from vlm import prompts as P  # noqa: E402
from vlm.families import FAMILIES  # noqa: E402
from vlm.load import QuantizationUnavailable, WeightsNotFound, load_model  # noqa: E402
from vlm.tiny import build_tiny  # noqa: E402

FAMS = ("qwen", "gemma", "smolvlm")
MODEL_CLASSES = {"qwen": "Qwen2_5_VLForConditionalGeneration", "gemma": "Gemma3ForConditionalGeneration",
                 "smolvlm": "SmolVLMForConditionalGeneration"}


@pytest.fixture(scope="session")
def tiny_dirs(tmp_path_factory):
    """Each family's tiny checkpoint, built once per session (qwen through the CLI, the others in-process)."""
    root = tmp_path_factory.mktemp("tiny")
    out = {}
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    subprocess.run([sys.executable, "-m", "vlm.tiny", "--family", "qwen", "--out", str(root / "qwen")],
                   check=True, cwd=ROOT, env=env, capture_output=True)
    out["qwen"] = root / "qwen"
    for fam in ("gemma", "smolvlm"):
        out[fam] = build_tiny(fam, root / fam)
    return out


@pytest.fixture(scope="session")
def loaded(tiny_dirs):
    return {f: load_model(f, tiny_dirs[f], quant="fp32", device="cpu") for f in FAMS}


def _image(seed=0, h=70, w=90):
    return (np.random.RandomState(seed).rand(h, w, 3) * 255).astype("uint8")


# ------------------------------------------------------------------------------------------------ tiny + load


def test_tiny_dir_layout_and_determinism(tiny_dirs, tmp_path):
    d = tiny_dirs["qwen"]
    for name in ("config.json", "model.safetensors", "tokenizer.json", "tokenizer_config.json",
                 "preprocessor_config.json", "chat_template.jinja", "processor_config.json"):
        assert (d / name).is_file(), name
    again = build_tiny("qwen", tmp_path / "q2")  # same seed, in-process: byte-identical to the CLI's
    for name in ("model.safetensors", "tokenizer.json", "config.json"):
        assert hashlib.sha256((d / name).read_bytes()).digest() == hashlib.sha256((again / name).read_bytes()).digest()
    other = build_tiny("qwen", tmp_path / "q3", seed=1)
    assert (other / "model.safetensors").read_bytes() != (d / "model.safetensors").read_bytes()


@pytest.mark.parametrize("fam", FAMS)
def test_loads_with_the_family_classes(loaded, fam):
    lm = loaded[fam]
    assert type(lm.model).__name__ == MODEL_CLASSES[fam]
    assert type(lm.processor).__name__ == FAMILIES[fam].processor_class_name
    assert lm.model.config.model_type == FAMILIES[fam].model_type
    n = sum(p.numel() for p in lm.model.parameters())
    assert n < 2_000_000  # tiny
    text = P.render_chat(lm.processor, P.chat_messages("hello"), add_generation_prompt=True)
    assert text.endswith(FAMILIES[fam].assistant_prefix)
    inputs = lm.processor(text=[text], images=[[_image()]], return_tensors="pt")
    n_img = int((inputs["input_ids"] == lm.model.config.image_token_id).sum()) if fam != "gemma" else int(
        (inputs["input_ids"] == lm.model.config.image_token_index).sum())
    assert n_img > 0  # the image placeholder was expanded into vision tokens


def test_chat_template_quirks(loaded):
    msgs = P.chat_messages("  the prompt  ", "the answer", system="be brief")
    qwen = P.render_chat(loaded["qwen"].processor, msgs[1:], add_generation_prompt=False)
    assert qwen.startswith("<|im_start|>system\nYou are a helpful assistant.<|im_end|>")  # default system turn
    gemma = P.render_chat(loaded["gemma"].processor, msgs, add_generation_prompt=False)
    assert "<start_of_turn>user\nbe brief\n\n<start_of_image>the prompt<end_of_turn>" in gemma  # merged + trimmed
    assert "<start_of_turn>model\nthe answer<end_of_turn>" in gemma
    smol = P.render_chat(loaded["smolvlm"].processor, msgs[1:], add_generation_prompt=False)
    assert smol.startswith("<|im_start|>User:<image>  the prompt  <end_of_utterance>\nAssistant: the answer")


def test_missing_weights_is_one_line(tmp_path):
    missing = tmp_path / "nope"
    with pytest.raises(WeightsNotFound) as e:
        load_model("qwen", missing)
    assert "\n" not in str(e.value) and "--weights DIR" in str(e.value)
    with pytest.raises(WeightsNotFound) as e:  # hub id while offline, not cached
        load_model("gemma", None)
    assert "\n" not in str(e.value) and "--weights DIR" in str(e.value) and "google/gemma-3-4b-it" in str(e.value)
    r = subprocess.run([sys.executable, "-m", "vlm.sample", "--model", "smolvlm", "--weights", str(missing),
                        "--tasks", "00_turning_on_radio", "--out", str(tmp_path / "o")],
                       cwd=ROOT, capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "--weights DIR" in r.stderr


def test_4bit_on_cpu_is_a_clear_error(tiny_dirs):
    if torch.cuda.is_available():
        pytest.skip("has a GPU")
    with pytest.raises(QuantizationUnavailable, match="CUDA"):
        load_model("qwen", tiny_dirs["qwen"], quant="4bit", device="cpu")


def test_lora_adapter_round_trip(tiny_dirs, loaded, tmp_path):
    from peft import LoraConfig, PeftModel, get_peft_model

    from vlm.finetune import lora_config, FinetuneConfig

    fam = "gemma"
    base = load_model(fam, tiny_dirs[fam], quant="fp32", device="cpu").model
    cfg = lora_config(fam, FinetuneConfig())
    assert isinstance(cfg, LoraConfig) and cfg.r == 16 and cfg.lora_alpha == 16 and cfg.lora_dropout == 0
    cfg.init_lora_weights = False  # random B so the adapter changes the output
    linear = {n for n, m in base.named_modules() if isinstance(m, torch.nn.Linear) and "lm_head" not in n}
    peft_model = get_peft_model(base, cfg)
    adapted = {n.rsplit(".lora_A", 1)[0] for n, _ in peft_model.named_modules() if n.endswith("lora_A")}
    comps = {FAMILIES[fam].component_of(n) for n in adapted}
    assert comps == {"language", "vision", "projector"}  # all three components (Table 5)
    assert {n.removeprefix("base_model.model.") for n in adapted} >= linear  # every linear layer but lm_head
    assert "base_model.model.model.multi_modal_projector" in adapted  # Gemma's bare projector weight
    peft_model.save_pretrained(tmp_path / "adapter")
    ids = torch.tensor([[5, 6, 7, 8, 9, 10]])
    with torch.no_grad():
        ref = loaded[fam].model(input_ids=ids).logits
        on = load_model(fam, tiny_dirs[fam], adapter=tmp_path / "adapter", quant="fp32", device="cpu")
        merged = load_model(fam, tiny_dirs[fam], adapter=tmp_path / "adapter", merge_adapter=True, quant="fp32",
                            device="cpu")
        l_on, l_merged = on.model(input_ids=ids).logits, merged.model(input_ids=ids).logits
    assert isinstance(on.model, PeftModel) and not isinstance(merged.model, PeftModel)
    assert (l_on - ref).abs().max() > 1e-3
    torch.testing.assert_close(l_on, l_merged, rtol=1e-4, atol=1e-4)
    with pytest.raises(WeightsNotFound, match="--adapter"):
        load_model(fam, tiny_dirs[fam], adapter=tmp_path / "missing", quant="fp32", device="cpu")


# ---------------------------------------------------------------------------------------------------- sample


@pytest.mark.parametrize("fam", FAMS)
def test_batched_sampling_k_per_task(loaded, fam, tmp_path):
    from vlm.sample import SampleCache, SampleRequest, sample

    reqs = [SampleRequest(t, P.build_prompt(t, "zero-shot").model_text, _image(i)) for i, t in
            enumerate(["00_turning_on_radio", "13_loading_the_car"])]
    got = list(sample(loaded[fam], reqs, k=2, batch_size=3, max_new_tokens=6, seed=3, temperature=1.0))
    assert sorted((s.task, s.index) for s in got) == [(t, i) for t in ("00_turning_on_radio", "13_loading_the_car")
                                                      for i in range(2)]
    assert [s.batch_size for s in got] == [3, 3, 3, 1]
    for s in got:
        assert s.inference_s > 0 and 1 <= s.completion_tokens <= 6 and isinstance(s.text, str)
        assert s.prompt_tokens > 100
        assert s.xml is not None  # the thesis extraction hands on the text even without a <root> block
    # the longer prompt has more tokens; both rows of a task see the same prompt
    by = {(s.task, s.index): s for s in got}
    assert by[("13_loading_the_car", 0)].prompt_tokens > by[("00_turning_on_radio", 0)].prompt_tokens
    assert by[("00_turning_on_radio", 0)].prompt_tokens == by[("00_turning_on_radio", 1)].prompt_tokens
    if fam == "qwen":  # resume: what is on disk is skipped; the same seed reproduces the same batch
        cache = SampleCache(tmp_path / "samples.jsonl")
        for s in got[:3]:
            cache.append(s)
        again = SampleCache(tmp_path / "samples.jsonl")
        assert again.done() == {(s.task, s.index) for s in got[:3]}
        rest = list(sample(loaded[fam], reqs, k=2, batch_size=3, max_new_tokens=6, seed=3, temperature=1.0,
                           skip=again.done()))
        assert [(s.task, s.index) for s in rest] == [("13_loading_the_car", 1)]
        rerun = list(sample(loaded[fam], reqs, k=2, batch_size=3, max_new_tokens=6, seed=3, temperature=1.0))
        assert [s.text for s in rerun] == [s.text for s in got]


def test_greedy_batched_equals_single(loaded):
    """Left padding: a prompt decodes the same alone and in a batch with a longer one."""
    from vlm.sample import SampleRequest, sample

    lm = loaded["smolvlm"]
    short = SampleRequest("a", "Turn on the radio.", _image(1))
    long = SampleRequest("b", P.build_prompt("00_turning_on_radio", "cot").model_text, _image(2))
    alone = list(sample(lm, [short], k=1, temperature=0, max_new_tokens=8))[0]
    both = list(sample(lm, [long, short], k=1, temperature=0, max_new_tokens=8, batch_size=2))
    assert both[1].task == "a" and both[1].text == alone.text


def test_sampler_requires_an_image_source(loaded, tmp_path):
    from vlm.sample import ImageRequired, Sampler, sample

    s = Sampler(loaded=loaded["qwen"], image_dir=str(tmp_path), max_new_tokens=4)
    with pytest.raises(ImageRequired, match="--image-dir"):
        s.request("00_turning_on_radio")
    from PIL import Image

    Image.fromarray(_image()).save(tmp_path / "00_turning_on_radio.png")
    out = list(sample(s, task="00_turning_on_radio", activity="turning_on_radio", condition="cot", n=2, seed=0))
    assert [o.index for o in out] == [0, 1] and all(o.tokens >= 1 for o in out)
    assert out[0].meta["prompt_source"] == "thesis"


# ---------------------------------------------------------------------------------------- finetune + evaluate


def _dataset(tmp_path, n=4):
    from PIL import Image

    analysis = {"target": "radio_receiver", "destination": "", "expanded_instruction": "Turn on the radio.",
                "scene_context": "radio on the table", "expected_sequence": "navigate then toggle on"}
    xml = ('<root main_tree_to_execute="MainTree">\n  <BehaviorTree ID="MainTree">\n    <Sequence>\n'
           '      <Action ID="NAVIGATE_TO" obj="radio_receiver"/>\n      <Action ID="TOGGLE_ON" obj="radio_receiver"/>\n'
           '    </Sequence>\n  </BehaviorTree>\n</root>')
    path = tmp_path / "train.jsonl"
    with open(path, "w") as fh:
        for i in range(n):
            Image.fromarray(_image(i, 40, 40)).save(tmp_path / f"{i}.png")
            fh.write(json.dumps({"id": f"ex{i}", "image": f"{i}.png", "messages": P.chat_messages(
                f"Instruction: turn on radio {i}.\nAllowed Actions: [NAVIGATE_TO(obj), TOGGLE_ON(obj)]",
                P.assistant_text(analysis, xml))}) + "\n")
    return path


def test_collator_masks_everything_but_the_assistant_turn(loaded, tmp_path):
    from vlm.finetune import Collator, read_dataset, split_turns

    rows = read_dataset(_dataset(tmp_path, 2))
    for fam in FAMS:
        proc = loaded[fam].processor
        batch = Collator(proc)(rows)
        labels = batch["labels"][0]
        kept = labels[labels != -100].tolist()
        answer = split_turns(rows[0])[1]
        decoded = proc.tokenizer.decode(kept, skip_special_tokens=False)
        assert answer.strip() in decoded and "Instruction" not in decoded, fam
        assert decoded.startswith(answer[:20].strip()) or decoded.lstrip().startswith(answer[:20]), fam
        assert kept[-1] in (set([proc.tokenizer.eos_token_id]) | {proc.tokenizer.convert_tokens_to_ids(t) for t in
                                                                 ("<|im_end|>", "<end_of_turn>", "<end_of_utterance>")}
                            ) or decoded.endswith("\n"), fam


def test_finetune_loss_decreases_and_adapter_loads(tiny_dirs, tmp_path):
    from vlm.finetune import FinetuneConfig, finetune

    data = _dataset(tmp_path)
    cfg = FinetuneConfig(learning_rate=5e-3, max_steps=6, per_device_batch=2, effective_batch=2)
    log = finetune("qwen", str(tiny_dirs["qwen"]), data, tmp_path / "adapter", cfg=cfg, device="cpu")
    losses = log["losses"]
    assert len(losses) == 6 and losses[-1] < losses[0] - 0.05, losses
    assert (tmp_path / "adapter" / "adapter_config.json").is_file()
    cfgj = json.loads((tmp_path / "adapter" / "adapter_config.json").read_text())
    assert cfgj["r"] == 16 and cfgj["lora_alpha"] == 16 and cfgj["lora_dropout"] == 0.0
    lm = load_model("qwen", tiny_dirs["qwen"], adapter=tmp_path / "adapter", quant="fp32", device="cpu")
    assert lm.adapter is not None
    # thesis defaults
    d = FinetuneConfig()
    assert (d.lora_r, d.learning_rate, d.epochs, d.effective_batch, d.weight_decay, d.max_grad_norm,
            d.lr_scheduler) == (16, 2e-4, 3.0, 16, 0.001, 0.3, "cosine")
    assert d.per_device_batch * d.grad_accum == 16


def test_evaluate_end_to_end(loaded, tmp_path):
    from vlm.evaluate import evaluate, score_rows

    data = _dataset(tmp_path, 2)
    res = evaluate(loaded["smolvlm"], data, tmp_path / "ev", max_new_tokens=5)
    m = res["metrics"]
    assert m["n"] == 2 and m["inference_s_n"] == 2 and m["inference_s_mean"] > 0
    assert m["btcpp_valid_pct"] == 0.0  # 5 random tokens are no tree
    assert (tmp_path / "ev" / "metrics.md").read_text().count("|") > 20
    again = evaluate(loaded["smolvlm"], data, tmp_path / "ev", max_new_tokens=5)  # resumed: nothing regenerated
    assert len((tmp_path / "ev" / "predictions.jsonl").read_text().splitlines()) == 2
    assert again["metrics"]["n"] == 2
    rows = [json.loads(line) for line in (tmp_path / "ev" / "predictions.jsonl").read_text().splitlines()]
    perfect, agg = score_rows([{**r, "prediction": r["reference"]} for r in rows])
    assert agg["btcpp_valid_pct"] == 100.0 and agg["structural_match_pct"] == 100.0
    assert agg["action_jaccard_mean"] == 1.0 and agg["bleu"] > 99
