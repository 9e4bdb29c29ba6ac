"""QLoRA fine-tuning with the thesis' configuration (§4.2, Tables 5-6), through transformers' Trainer + peft.

    python -m vlm.finetune --model qwen|gemma|smolvlm --weights DIR --data TRAIN.jsonl --out ADAPTER_DIR

Defaults are the thesis': LoRA r=16, alpha=16, dropout 0 on every linear layer of the language backbone,
the vision encoder and the projector (vlm.families; Gemma 3's projector is a bare weight, adapted through
peft's `target_parameters`); lr 2e-4, 3 epochs, effective batch 16, weight decay 0.001, max grad norm 0.3,
max length 2048, and per family Table 6's split of the batch, optimizer and schedule (`thesis_config`):
Gemma 3 8 x 2, fused AdamW, cosine; Qwen2.5-VL 8 x 2, 8-bit AdamW, linear; SmolVLM2 4 x 4, AdamW, linear.
On a GPU the base is loaded in 4-bit NF4 with bf16 compute (QLoRA); on CPU in fp32 (or --quant bf16),
where the 8-bit optimizer (bitsandbytes) falls back to AdamW. The loss covers the assistant turn only
(scene_analysis YAML + BT XML and its end-of-turn token); prompt, image and padding tokens are masked.
TRL is not needed: the collator below does what its SFT trainer's assistant-only masking would.

Data (the contract with vlm.dataset): JSON lines, one two-turn conversation each:

    {"id": str,                       # unique; evaluate's resume key
     "image": str | null,             # path, relative to the JSONL file's directory (or absolute);
                                      # null: a text-only record (the user turn's image part is dropped;
                                      # a training batch is all-image or all-text)
     "messages": [
       {"role": "user", "content": [{"type": "image"}, {"type": "text", "text": PROMPT}]},
       {"role": "assistant", "content": [{"type": "text", "text": ANSWER}]}],
     ...}                             # any further fields (activity, split, augmentation, ...) are ignored

PROMPT is the model text of a `vlm.prompts.Prompt` (no `__RAW__` marker); ANSWER is
`vlm.prompts.assistant_text(scene_analysis, xml)`: the scene_analysis YAML, `Plan:`, the BT XML. A content
may also be a plain string. `vlm.prompts.chat_messages(prompt, answer)` builds exactly this `messages` list.

The saved directory is a PEFT adapter (adapter_config.json + adapter_model.safetensors) that
`load_model(family, weights, adapter=DIR)` (`--adapter DIR`) loads; `train_log.json` beside it holds the losses.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Sequence

from vlm.families import get_family
from vlm.prompts import render_chat, without_images
from vlm.load import QuantizationUnavailable, WeightsNotFound, load_model
from vlm.sample import batch_images


@dataclass
class FinetuneConfig:
    lora_r: int = 16
    lora_alpha: int = 16
    lora_dropout: float = 0.0
    learning_rate: float = 2e-4
    epochs: float = 3.0
    effective_batch: int = 16
    per_device_batch: int = 8
    weight_decay: float = 0.001
    max_grad_norm: float = 0.3
    lr_scheduler: str = "cosine"
    warmup_ratio: float = 0.0
    max_length: int = 2048
    optim: str = "adamw_torch"
    max_steps: int = -1
    seed: int = 0
    logging_steps: int = 1
    save_each_epoch: bool = False

    @property
    def grad_accum(self) -> int:
        return max(1, self.effective_batch // self.per_device_batch)


# Table 6, per family: (per-device batch, optimizer, LR schedule); the rest is shared (FinetuneConfig defaults).
THESIS_TABLE6 = {
    "gemma": (8, "adamw_torch_fused", "cosine"),
    "qwen": (8, "adamw_8bit", "linear"),
    "smolvlm": (4, "adamw_torch", "linear"),
}


def thesis_config(family: str, **overrides) -> FinetuneConfig:
    """The thesis' training configuration for `family` (Table 6), with `overrides` applied."""
    get_family(family)
    batch, optim, schedule = THESIS_TABLE6[family]
    return FinetuneConfig(**{"per_device_batch": batch, "optim": optim, "lr_scheduler": schedule, **overrides})


def _optimizer_for(optim: str, cuda: bool) -> str:
    """bitsandbytes optimizers need CUDA and bitsandbytes; elsewhere the same AdamW in full precision."""
    if "8bit" not in optim:
        return optim
    if cuda:
        try:
            import bitsandbytes  # noqa: F401

            return optim
        except ImportError:
            pass
    return "adamw_torch"


# -------------------------------------------------------------------------------------------------- data


def read_dataset(path: str | Path) -> list[dict]:
    """Two-turn records (module docstring); `image` paths are resolved against the file's directory."""
    path = Path(path)
    rows = []
    with open(path, encoding="utf-8") as fh:
        for line in fh:
            if not line.strip():
                continue
            row = json.loads(line)
            if row.get("image") and not Path(row["image"]).is_absolute():
                row["image"] = str(path.parent / row["image"])
            rows.append(row)
    return rows


def split_turns(row: dict) -> tuple[list[dict], str]:
    """(messages up to and including the user turn, assistant text) of a two-turn record."""
    msgs = row["messages"]
    users = [m for m in msgs if m["role"] != "assistant"]
    answer = next(m for m in msgs if m["role"] == "assistant")
    content = answer["content"]
    text = content if isinstance(content, str) else "".join(c.get("text", "") for c in content)
    return users, text


def user_text(row: dict) -> str:
    users, _ = split_turns(row)
    content = users[-1]["content"]
    return content if isinstance(content, str) else "".join(c.get("text", "") for c in content if c["type"] == "text")


class Collator:
    """Tokenizes (image, prompt, answer) rows with the family's processor; labels = assistant turn only."""

    def __init__(self, processor, max_length: int = 2048):
        self.processor = processor
        self.max_length = max_length

    def __call__(self, rows: Sequence[dict]) -> dict:
        import torch


        proc = self.processor
        pad_id = proc.tokenizer.pad_token_id
        images = batch_images([row.get("image") for row in rows])
        fulls, prompts = [], []
        for row in rows:
            users, answer = split_turns(row)
            if images is None:
                users = without_images(users)
            msgs = users + [{"role": "assistant", "content": [{"type": "text", "text": answer}]}]
            fulls.append(render_chat(proc, msgs, add_generation_prompt=False))
            prompts.append(render_chat(proc, users, add_generation_prompt=True))
        batch = proc(text=fulls, images=images, return_tensors="pt", padding=True, padding_side="right")
        prompt_batch = proc(text=prompts, images=images, return_tensors="pt", padding=True, padding_side="right")
        labels = batch["input_ids"].clone()
        for i in range(labels.shape[0]):
            n_prompt = int(prompt_batch["attention_mask"][i].sum())
            full_ids = batch["input_ids"][i]
            if not torch.equal(full_ids[:n_prompt], prompt_batch["input_ids"][i][:n_prompt]):
                raise ValueError("chat template: the generation prompt is not a prefix of the full conversation")
            labels[i, :n_prompt] = -100
        labels[batch["attention_mask"] == 0] = -100
        if pad_id is not None:
            labels[(batch["input_ids"] == pad_id) & (batch["attention_mask"] == 0)] = -100
        batch["labels"] = labels
        if batch["input_ids"].shape[1] > self.max_length:
            raise ValueError(f"example longer than max_length={self.max_length} tokens")
        return dict(batch)


class _Rows:
    def __init__(self, rows):
        self.rows = rows

    def __len__(self):
        return len(self.rows)

    def __getitem__(self, i):
        return self.rows[i]


# ------------------------------------------------------------------------------------------------- model


def lora_config(family: str, cfg: FinetuneConfig):
    from peft import LoraConfig

    fam = get_family(family)
    return LoraConfig(
        r=cfg.lora_r, lora_alpha=cfg.lora_alpha, lora_dropout=cfg.lora_dropout, bias="none",
        target_modules=fam.lora_target_regex(),
        target_parameters=list(fam.projector_parameters) or None,
    )


def prepare_model(family: str, weights: str, *, quant: str, device: str, cfg: FinetuneConfig):
    """Base model (4-bit on GPU, fp32/bf16 on CPU) with fresh LoRA adapters, plus its processor."""
    from peft import get_peft_model, prepare_model_for_kbit_training


    loaded = load_model(family, weights, quant=quant, device=device)
    model = loaded.model
    if quant == "4bit":
        model = prepare_model_for_kbit_training(model, use_gradient_checkpointing=True)
    model = get_peft_model(model, lora_config(family, cfg))
    return loaded, model


def finetune(family: str, weights: str, data: str | Path, out: str | Path, *, cfg: FinetuneConfig | None = None,
             quant: str | None = None, device: str = "auto", eval_data: str | Path | None = None) -> dict:
    """Train a LoRA adapter on `data` and save it to `out`; returns the training log."""
    import torch
    from transformers import Trainer, TrainingArguments

    cfg = cfg or thesis_config(family)
    cuda = torch.cuda.is_available() and (device in ("auto", "cuda") or device.startswith("cuda"))
    quant = quant or ("4bit" if cuda else "fp32")
    loaded, model = prepare_model(family, weights, quant=quant, device=device, cfg=cfg)
    rows = read_dataset(data)
    if not rows:
        raise ValueError(f"{data}: no training records")
    pbs = min(cfg.per_device_batch, cfg.effective_batch)
    cfg = FinetuneConfig(**{**asdict(cfg), "per_device_batch": pbs, "optim": _optimizer_for(cfg.optim, cuda)})
    out = Path(out)
    args = TrainingArguments(
        output_dir=str(out / "checkpoints"),
        per_device_train_batch_size=pbs,
        gradient_accumulation_steps=cfg.grad_accum,
        learning_rate=cfg.learning_rate,
        num_train_epochs=cfg.epochs,
        max_steps=cfg.max_steps,
        weight_decay=cfg.weight_decay,
        max_grad_norm=cfg.max_grad_norm,
        lr_scheduler_type=cfg.lr_scheduler,
        warmup_steps=cfg.warmup_ratio,  # transformers 5: a float below 1 is a fraction of the steps
        optim=cfg.optim,
        logging_steps=cfg.logging_steps,
        save_strategy="epoch" if cfg.save_each_epoch else "no",
        report_to=[],
        remove_unused_columns=False,
        dataloader_num_workers=0,
        bf16=quant in ("4bit", "bf16") and cuda,
        use_cpu=not cuda,
        seed=cfg.seed,
        disable_tqdm=True,
    )
    trainer = Trainer(
        model=model, args=args, train_dataset=_Rows(rows),
        eval_dataset=_Rows(read_dataset(eval_data)) if eval_data else None,
        data_collator=Collator(loaded.processor, cfg.max_length),
    )
    result = trainer.train()
    out.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(str(out))
    losses = [h["loss"] for h in trainer.state.log_history if "loss" in h]
    trainable, total = _param_counts(model)
    log = {
        "family": family, "weights": str(weights), "data": str(data), "quant": quant, "config": asdict(cfg),
        "steps": trainer.state.global_step, "train_loss": result.training_loss, "losses": losses,
        "trainable_params": trainable, "total_params": total, "examples": len(rows),
        "train_runtime_s": result.metrics.get("train_runtime"),
    }
    (out / "train_log.json").write_text(json.dumps(log, indent=2) + "\n", encoding="utf-8")
    return log


def _param_counts(model) -> tuple[int, int]:
    trainable = sum(p.numel() for p in model.parameters() if p.requires_grad)
    total = sum(p.numel() for p in model.parameters())
    return trainable, total


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlm.finetune", description="QLoRA fine-tuning (thesis §4.2)")
    ap.add_argument("--model", required=True, choices=["qwen", "gemma", "smolvlm"])
    ap.add_argument("--weights", default=None, help="base model directory (default: the family's hub id)")
    ap.add_argument("--data", required=True, help="two-turn JSONL (python -m vlm.dataset)")
    ap.add_argument("--eval-data", default=None)
    ap.add_argument("--out", required=True, help="adapter directory to write")
    ap.add_argument("--quant", default=None, choices=["4bit", "bf16", "fp32"], help="default: 4bit on GPU, fp32 on CPU")
    ap.add_argument("--device", default="auto")
    ap.add_argument("--lr", type=float, default=None, help="default 2e-4")
    ap.add_argument("--epochs", type=float, default=None, help="default 3")
    ap.add_argument("--max-steps", type=int, default=None, help="stop after N optimizer steps (default: epochs)")
    ap.add_argument("--effective-batch", type=int, default=None, help="default 16")
    ap.add_argument("--per-device-batch", type=int, default=None, help="default: Table 6 (8, 8, 4)")
    ap.add_argument("--lora-r", type=int, default=None, help="default 16")
    ap.add_argument("--lora-alpha", type=int, default=None, help="default 16")
    ap.add_argument("--scheduler", default=None, help="default: Table 6 (cosine for gemma, linear otherwise)")
    ap.add_argument("--optim", default=None, help="default: Table 6 (adamw_torch_fused / adamw_8bit / adamw_torch)")
    ap.add_argument("--max-length", type=int, default=None, help="default 2048")
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("--save-each-epoch", action="store_true", help="checkpoint at each epoch's end (as the thesis)")
    args = ap.parse_args(argv)
    given = {"lora_r": args.lora_r, "lora_alpha": args.lora_alpha, "learning_rate": args.lr, "epochs": args.epochs,
             "effective_batch": args.effective_batch, "per_device_batch": args.per_device_batch,
             "lr_scheduler": args.scheduler, "optim": args.optim, "max_steps": args.max_steps,
             "max_length": args.max_length, "seed": args.seed}
    cfg = thesis_config(args.model, save_each_epoch=args.save_each_epoch,
                        **{k: v for k, v in given.items() if v is not None})

    try:
        log = finetune(args.model, args.weights, args.data, args.out, cfg=cfg, quant=args.quant, device=args.device,
                       eval_data=args.eval_data)
    except (WeightsNotFound, QuantizationUnavailable) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(json.dumps({k: log[k] for k in ("steps", "train_loss", "trainable_params", "examples")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
