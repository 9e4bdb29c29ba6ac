"""vlm.tiny and vlm.load on tiny random-weight models of the three families (CPU, offline).

Sampling is tested in test_vlm_sampling.py, fine-tuning and offline evaluation in test_vlm_finetune.py.
"""
import hashlib

import pytest

from tests.conftest import VLM_FAMILIES as FAMS, noise_image, require_vlm

torch = require_vlm()

from vlm import prompts as P  # noqa: E402
from vlm import tiny  # noqa: E402
from vlm.families import FAMILIES  # noqa: E402
from vlm.load import QuantizationUnavailable, WeightsNotFound, load_model  # noqa: E402
from vlm.tiny import build_tiny  # noqa: E402

MODEL_CLASSES = {"qwen": "Qwen2_5_VLForConditionalGeneration", "gemma": "Gemma3ForConditionalGeneration",
                 "smolvlm": "SmolVLMForConditionalGeneration"}


@pytest.fixture(scope="session")
def loaded(tiny_dirs):
    return {f: load_model(f, tiny_dirs[f], quant="fp32", device="cpu") for f in FAMS}


_image = noise_image


# ------------------------------------------------------------------------------------------------ tiny + load


def test_tiny_dir_layout_and_determinism(tiny_dirs, tmp_path):
    d = tiny_dirs["qwen"]
    for name in ("config.json", "model.safetensors", "tokenizer.json", "tokenizer_config.json",
                 "preprocessor_config.json", "chat_template.jinja", "processor_config.json"):
        assert (d / name).is_file(), name
    again = build_tiny("qwen", tmp_path / "q2")  # same seed: byte-identical to the CLI's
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


def test_missing_weights_is_one_line(tmp_path, capsys):
    from vlm import bench_sampling, evaluate, finetune, sample

    missing = tmp_path / "nope"
    with pytest.raises(WeightsNotFound) as e:
        load_model("qwen", missing)
    assert "\n" not in str(e.value) and "--weights DIR" in str(e.value)
    with pytest.raises(WeightsNotFound) as e:  # hub id while offline, not cached
        load_model("gemma", None)
    assert "\n" not in str(e.value) and "--weights DIR" in str(e.value) and "google/gemma-3-4b-it" in str(e.value)
    (tmp_path / "empty").mkdir()
    with pytest.raises(WeightsNotFound, match="no config.json"):
        load_model("qwen", tmp_path / "empty")
    common = ["--weights", str(missing)]
    for main, argv in ((sample.main, ["--model", "smolvlm", "--tasks", "00_turning_on_radio", "--out", str(tmp_path)]),
                       (evaluate.main, ["--model", "qwen", "--data", "x.jsonl", "--out", str(tmp_path)]),
                       (finetune.main, ["--model", "gemma", "--data", "x.jsonl", "--out", str(tmp_path)]),
                       (bench_sampling.main, ["--family", "qwen"])):
        assert main(argv + common) == 2, main
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and "--weights DIR" in err and str(missing) in err, (main, err)


def test_quant_modes_on_cpu(tiny_dirs):
    """fp32 / bf16 / none load in that dtype on CPU; 4-bit and 8-bit (bitsandbytes) are a clear error."""
    if torch.cuda.is_available():
        pytest.skip("has a GPU")
    d = tiny_dirs["smolvlm"]
    dtypes = {q: load_model("smolvlm", d, quant=q, device="cpu").model.dtype for q in ("bf16", "fp32", "none")}
    assert dtypes == {"bf16": torch.bfloat16, "fp32": torch.float32, "none": torch.float32}
    for q in ("4bit", "8bit"):
        with pytest.raises(QuantizationUnavailable, match="CUDA") as e:
            load_model("qwen", tiny_dirs["qwen"], quant=q, device="cpu")
        assert f"--quant {q}" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ValueError, match="--quant"):
        load_model("qwen", tiny_dirs["qwen"], quant="int3", device="cpu")


def test_bf16_forward_matches_fp32(loaded, tiny_dirs):
    bf = load_model("qwen", tiny_dirs["qwen"], quant="bf16", device="cpu")
    ids = torch.tensor([[5, 6, 7, 8]])
    with torch.no_grad():
        a = loaded["qwen"].model(input_ids=ids).logits
        b = bf.model(input_ids=ids).logits.float()
    assert b.dtype == torch.float32 and (a - b).abs().max() < 0.1 * a.abs().max() + 0.05


def test_no_remote_code(tiny_dirs, monkeypatch):
    """Every from_pretrained call passes trust_remote_code=False."""
    import transformers

    seen = []
    real = transformers.PreTrainedModel.from_pretrained.__func__

    def spy(cls, *args, **kwargs):
        seen.append(kwargs.get("trust_remote_code"))
        return real(cls, *args, **kwargs)

    monkeypatch.setattr(transformers.PreTrainedModel, "from_pretrained", classmethod(spy))
    load_model("gemma", tiny_dirs["gemma"], quant="fp32", device="cpu")
    assert seen == [False]


@pytest.mark.parametrize("fam", FAMS)
def test_lora_adapter_round_trip(tiny_dirs, loaded, tmp_path, fam):
    """Table 5's LoRA on every linear layer of all three components; the saved adapter loads merged and not."""
    from peft import LoraConfig, PeftModel, get_peft_model

    from vlm.finetune import lora_config, FinetuneConfig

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
    if fam == "gemma":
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




@pytest.mark.parametrize("fam", ("qwen", "smolvlm"))
def test_processor_falls_back_to_its_parts(tiny_dirs, loaded, monkeypatch, fam):
    """Where AutoProcessor cannot build the video processor, the image-only processor is built from its parts."""
    from vlm import load as L

    monkeypatch.setattr(L, "_torchvision_available", lambda: True)  # take the AutoProcessor path first
    proc = L.load_processor(fam, str(tiny_dirs[fam]))
    assert type(proc).__name__ == FAMILIES[fam].processor_class_name
    text = P.render_chat(proc, P.chat_messages("hi"), add_generation_prompt=True)
    a = proc(text=[text], images=[[_image()]], return_tensors="pt")
    b = loaded[fam].processor(text=[text], images=[[_image()]], return_tensors="pt")
    assert torch.equal(a["input_ids"], b["input_ids"]) and torch.equal(a["pixel_values"], b["pixel_values"])
