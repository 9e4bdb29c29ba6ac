"""vlm.finetune (LoRA/QLoRA through transformers' Trainer) and vlm.evaluate on tiny random-weight models (CPU)."""
import json

import numpy as np
import pytest

from tests.conftest import VLM_FAMILIES as FAMS, noise_image, require_vlm

torch = require_vlm()

from vlm import prompts as P  # noqa: E402
from vlm.load import load_model  # noqa: E402



@pytest.fixture(scope="session")
def loaded(tiny_dirs):
    return {f: load_model(f, tiny_dirs[f], quant="fp32", device="cpu") for f in FAMS}


_image = noise_image


def _dataset(tmp_path, n=4, images=True):
    """A two-turn JSONL in vlm.dataset's format: a radio task, n prompt variants, images as relative paths."""
    from PIL import Image

    analysis = {"target": "radio_receiver", "destination": "", "expanded_instruction": "Turn on the radio.",
                "scene_context": "radio on the table", "expected_sequence": "navigate then toggle on"}
    xml = ('<root main_tree_to_execute="MainTree">\n  <BehaviorTree ID="MainTree">\n    <Sequence>\n'
           '      <Action ID="NAVIGATE_TO" obj="radio_receiver"/>\n      <Action ID="TOGGLE_ON" obj="radio_receiver"/>\n'
           '    </Sequence>\n  </BehaviorTree>\n</root>')
    path = tmp_path / ("train.jsonl" if images else "train_text.jsonl")
    (tmp_path / "images").mkdir(exist_ok=True)
    with open(path, "w") as fh:
        for i in range(n):
            if images:
                Image.fromarray(_image(i, 40, 40)).save(tmp_path / "images" / f"{i}.png")
            fh.write(json.dumps({"id": f"ex{i}", "image": f"images/{i}.png" if images else None,
                                 "activity": "turning_on_radio", "messages": P.chat_messages(
                f"Instruction: turn on radio {i}.\nAllowed Actions: [NAVIGATE_TO(obj), TOGGLE_ON(obj)]",
                P.assistant_text(analysis, xml))}) + "\n")
    return path


@pytest.mark.parametrize("images", [True, False], ids=["image", "text_only"])
def test_collator_masks_everything_but_the_assistant_turn(loaded, tmp_path, images):
    from vlm.finetune import Collator, read_dataset, split_turns

    rows = read_dataset(_dataset(tmp_path, 2, images=images))
    ends = {"qwen": "<|im_end|>", "gemma": "<end_of_turn>", "smolvlm": "<end_of_utterance>"}
    for fam in FAMS:
        proc = loaded[fam].processor
        batch = Collator(proc)(rows)
        assert ("pixel_values" in batch) == images, fam
        for i, row in enumerate(rows):
            labels = batch["labels"][i]
            kept = labels[labels != -100].tolist()
            answer = split_turns(row)[1]
            decoded = proc.tokenizer.decode(kept, skip_special_tokens=False)
            assert decoded.strip().startswith(answer.strip()), (fam, decoded[:60])
            assert "Instruction" not in decoded, fam
            assert kept[-1] == proc.tokenizer.convert_tokens_to_ids(ends[fam]) or decoded.endswith("\n"), fam
            # the loss covers exactly the tokens after the generation prompt
            n_target = int((labels != -100).sum())
            assert n_target == len(proc.tokenizer(decoded, add_special_tokens=False)["input_ids"]), fam
    mixed = [rows[0], {**rows[1], "image": None}] if images else None
    if mixed:
        with pytest.raises(ValueError, match="mixes"):
            Collator(loaded["qwen"].processor)(mixed)


def test_thesis_training_configuration():
    """Section 4.2 and Table 6: shared LoRA and optimisation settings, per-family batch split and schedule."""
    from vlm.finetune import FinetuneConfig, lora_config, thesis_config

    d = FinetuneConfig()
    assert (d.lora_r, d.lora_alpha, d.lora_dropout, d.learning_rate, d.epochs, d.effective_batch, d.weight_decay,
            d.max_grad_norm, d.max_length) == (16, 16, 0.0, 2e-4, 3.0, 16, 0.001, 0.3, 2048)
    table6 = {f: (c.per_device_batch, c.grad_accum, c.optim, c.lr_scheduler)
              for f in FAMS for c in [thesis_config(f)]}
    assert table6 == {"gemma": (8, 2, "adamw_torch_fused", "cosine"), "qwen": (8, 2, "adamw_8bit", "linear"),
                      "smolvlm": (4, 4, "adamw_torch", "linear")}
    assert thesis_config("qwen", learning_rate=1e-3).learning_rate == 1e-3
    for f in FAMS:
        cfg = lora_config(f, thesis_config(f))
        assert (cfg.r, cfg.lora_alpha, cfg.lora_dropout, cfg.bias) == (16, 16, 0.0, "none")


def test_finetune_loss_decreases_and_adapter_loads(tiny_dirs, loaded, tmp_path, capsys):
    """A few Trainer steps through the CLI: the loss falls, and the saved adapter loads and changes the model."""
    from peft import PeftModel

    from vlm.finetune import main

    data = _dataset(tmp_path)
    out = tmp_path / "adapter"
    assert main(["--model", "qwen", "--weights", str(tiny_dirs["qwen"]), "--data", str(data), "--out", str(out),
                 "--device", "cpu", "--lr", "5e-3", "--max-steps", "6", "--per-device-batch", "2",
                 "--effective-batch", "2"]) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert summary["steps"] == 6 and summary["examples"] == 4
    log = json.loads((out / "train_log.json").read_text())
    losses = log["losses"]
    assert len(losses) == 6 and losses[-1] < losses[0] - 0.05, losses
    assert log["config"]["lr_scheduler"] == "linear" and log["config"]["optim"] == "adamw_torch"  # 8-bit: no CUDA
    assert log["quant"] == "fp32" and 0 < log["trainable_params"] < log["total_params"]
    cfgj = json.loads((out / "adapter_config.json").read_text())
    assert cfgj["r"] == 16 and cfgj["lora_alpha"] == 16 and cfgj["lora_dropout"] == 0.0
    assert (out / "adapter_model.safetensors").is_file()
    lm = load_model("qwen", tiny_dirs["qwen"], adapter=out, quant="fp32", device="cpu")
    assert isinstance(lm.model, PeftModel) and lm.adapter == str(out)
    ids = torch.tensor([[5, 6, 7, 8, 9]])
    with torch.no_grad():
        assert (lm.model(input_ids=ids).logits - loaded["qwen"].model(input_ids=ids).logits).abs().max() > 1e-4


def test_finetune_text_only_records(tiny_dirs, tmp_path):
    """Records with `"image": null` (vlm.dataset --no-images) train as text-only conversations."""
    from vlm.finetune import FinetuneConfig, finetune

    cfg = FinetuneConfig(learning_rate=5e-3, max_steps=2, per_device_batch=2, effective_batch=2)
    log = finetune("smolvlm", str(tiny_dirs["smolvlm"]), _dataset(tmp_path, 2, images=False), tmp_path / "a",
                   cfg=cfg, device="cpu")
    assert log["steps"] == 2 and all(np.isfinite(log["losses"]))


def test_evaluate_end_to_end(tiny_dirs, tmp_path, capsys):
    """`python -m vlm.evaluate`: predictions appended (resumable), metrics are bench.offline's aggregate."""
    from bench import offline
    from vlm.evaluate import main, score_rows

    data = _dataset(tmp_path, 2)
    argv = ["--data", str(data), "--model", "smolvlm", "--weights", str(tiny_dirs["smolvlm"]), "--quant", "fp32",
            "--device", "cpu", "--max-new-tokens", "5", "--out", str(tmp_path / "ev")]
    assert main(argv) == 0
    printed = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    res = json.loads((tmp_path / "ev" / "metrics.json").read_text())
    m = res["metrics"]
    assert m["n"] == 2 and m["inference_s_n"] == 2 and m["inference_s_mean"] > 0
    assert m["btcpp_valid_pct"] == 0.0  # 5 random tokens are no tree
    assert printed["n"] == 2 and printed["btcpp_valid_pct"] == 0.0
    rows = [json.loads(line) for line in (tmp_path / "ev" / "predictions.jsonl").read_text().splitlines()]
    assert [r["id"] for r in rows] == ["ex0", "ex1"] and all(r["completion_tokens"] <= 5 for r in rows)
    expected = offline.aggregate([offline.offline_scores(r["prediction"], r["reference"],
                                                         inference_s=r["inference_s"]) for r in rows])
    assert json.loads(json.dumps(expected, default=str)) == m
    md = (tmp_path / "ev" / "metrics.md").read_text()
    assert "| XML valid (%) |" in md and "| Action Jaccard (n) |" in md and "| ROUGEL |" in md
    assert main(argv) == 0  # resumed: nothing regenerated
    assert len((tmp_path / "ev" / "predictions.jsonl").read_text().splitlines()) == 2
    perfect, agg = score_rows([{**r, "prediction": r["reference"]} for r in rows])
    assert agg["btcpp_valid_pct"] == 100.0 and agg["structural_match_pct"] == 100.0
    assert agg["action_jaccard_mean"] == 1.0 and agg["bleu"] > 99
