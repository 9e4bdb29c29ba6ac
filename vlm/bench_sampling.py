"""Sampling throughput of one model family: samples/s and generated tokens/s, printed as one JSON object.

    python -m vlm.bench_sampling --family qwen|gemma|smolvlm --weights DIR [--quant 4bit] [--k 8]
                                 [--tasks T1,T2] [--batch-size B] [--max-new-tokens N] [--repeats R]

It times the sampling path the sweep uses (`vlm.sample.sample_requests`: thesis prompt + image per task,
k samples per task, batched across samples and tasks, outputs parsed by bt_compile's extraction) after one
untimed warm-up batch. Only generation is timed, not loading (reported apart as `load_s`).

`--ignore-eos` (default on) makes every sample generate exactly `--max-new-tokens` tokens, so the figures
do not depend on when a random-weight tiny model (vlm.tiny) happens to emit an end-of-turn token; with
`--no-ignore-eos` samples stop at their end-of-turn token as in a sweep.

Images: `--image-dir` (TASK.png per task) or, by default, a seeded noise image of `--image-size` (320x240,
the size of mjx_world's renders): throughput depends on the image's size, not its content, and a GPU host
need not render.

`--batch-sizes 8,32,128` runs one measurement per batch size (k = B / tasks, one batch of B) and adds the
memory-bandwidth bound of a decoding step, (decode weight bytes + the batch's mean KV-cache bytes) / HBM
bandwidth (`--hbm-tb-s`, default 3.35 for H100 SXM), with `bound_fraction` = measured tokens/s over the
bound's tokens/s. `--legacy` times the original sampling path (for before/after), `--cache static|compile`
a preallocated (and torch.compile'd: vlm.sample.compile_config) KV cache, `--constrained` grammar-constrained
decoding, `--batch-size max` the largest batch that fits (halved on out-of-memory; `batch_size_used`).

Runs anywhere `vlm.load` does: `--quant 4bit` (bitsandbytes NF4, bf16 compute) needs a CUDA GPU;
`--quant fp32 --device cpu` measures a tiny model on CPU. Build a tiny model with
`python -m vlm.tiny --family F --out DIR` first.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from typing import Any, Sequence

DEFAULT_TASKS = ("00_turning_on_radio", "13_loading_the_car")


def noise_image(width: int, height: int, seed: int = 0):
    """A seeded uint8 noise image (benchmark input: the processor's cost depends only on the size)."""
    import numpy as np

    return (np.random.RandomState(seed).rand(height, width, 3) * 255).astype("uint8")


def build_requests(tasks: Sequence[str], condition: str, *, image_dir: str | None, image_size: tuple[int, int]):
    """One `SampleRequest` per task: its prompt (recorded for thesis tasks, generated otherwise) and image."""
    from vlm.prompts import build_prompt
    from vlm.sample import SampleRequest, resolve_image

    reqs = []
    for i, task in enumerate(tasks):
        prompt = build_prompt(task, condition)
        if image_dir:
            image = resolve_image(task, prompt.activity, image_dir=image_dir, render=False)
        else:
            image = noise_image(*image_size, seed=i)
        reqs.append(SampleRequest(task=task, prompt=prompt.model_text, image=image))
    return reqs


def _device_name(loaded) -> str:
    import torch

    if loaded.device.startswith("cuda"):
        return torch.cuda.get_device_name(torch.device(loaded.device))
    return f"cpu ({platform.processor() or platform.machine()}, {torch.get_num_threads()} threads)"


def _sync(device: str) -> None:
    import torch

    if device.startswith("cuda"):
        torch.cuda.synchronize()


H100_SXM_HBM_BYTES_PER_S = 3.35e12  # H100 SXM5 HBM3 peak bandwidth (NVIDIA datasheet)


def decode_weight_bytes(loaded) -> int:
    """Bytes of the parameters a decoding step reads: everything but the vision tower and projector
    (stored sizes: bf16 2 bytes, bitsandbytes NF4 packed uint8 plus its absmax/quant-state tensors)."""
    fam = loaded.family
    total = 0
    for name, p in list(loaded.model.named_parameters()) + list(loaded.model.named_buffers()):
        if fam.vision_prefix.split(".")[0] in name or fam.projector_prefix in name:
            continue
        total += p.numel() * p.element_size()
        state = getattr(p, "quant_state", None)
        if state is not None and getattr(state, "absmax", None) is not None:
            total += state.absmax.numel() * state.absmax.element_size()
    return total


def kv_bytes_per_row(config, context: float, dtype_bytes: int = 2) -> float:
    """KV-cache bytes one row's decoding step reads at `context` cached tokens (sliding layers: <= window)."""
    tc = getattr(config, "text_config", config)
    layers = tc.num_hidden_layers
    kv = tc.num_key_value_heads
    head_dim = getattr(tc, "head_dim", None) or tc.hidden_size // tc.num_attention_heads
    types = getattr(tc, "layer_types", None) or ["full_attention"] * layers
    window = getattr(tc, "sliding_window", None)
    total = 0.0
    for t in types[:layers]:
        n = min(context, window) if (t == "sliding_attention" and window) else context
        total += 2 * kv * head_dim * dtype_bytes * n
    return total


def bandwidth_bound(loaded, *, batch_size: int, prompt_tokens: float, new_tokens: int,
                    hbm_bytes_per_s: float = H100_SXM_HBM_BYTES_PER_S) -> dict[str, float]:
    """The memory-bandwidth bound of decoding: every step reads the decode weights once and each row's KV
    cache (mean context prompt + (new_tokens + 1) / 2); bound step time = bytes / HBM bandwidth."""
    w = decode_weight_bytes(loaded)
    kv = batch_size * kv_bytes_per_row(loaded.model.config, prompt_tokens + (new_tokens + 1) / 2)
    step_s = (w + kv) / hbm_bytes_per_s
    return {"weight_bytes": w, "kv_bytes_mean": kv, "bound_step_ms": step_s * 1e3,
            "bound_tokens_per_s": batch_size / step_s, "hbm_bytes_per_s": hbm_bytes_per_s}


def measure(loaded, requests, *, k: int, batch_size: int, max_new_tokens: int, ignore_eos: bool,
            temperature: float, top_p: float, seed: int, repeats: int = 1, fast: bool = True,
            cache: str = "dynamic", constrained: bool = False) -> dict[str, Any]:
    """Warm up on one batch, then time `repeats` full passes of k samples per request."""
    import torch

    from vlm.sample import sample_requests

    kwargs = dict(temperature=temperature, top_p=top_p, max_new_tokens=max_new_tokens,
                  batch_size=batch_size, min_new_tokens=max_new_tokens if ignore_eos else None, fast=fast,
                  cache=cache, constrained=constrained)
    short = min(max_new_tokens, 16)  # a short warm-up; static/compiled caches and grammars need the real length
    warm = dict(kwargs, max_new_tokens=short, min_new_tokens=short if ignore_eos else None) if (
        cache == "dynamic" and not constrained) else kwargs
    list(sample_requests(loaded, requests, k=k, seed=seed, **warm))  # warm-up
    if loaded.device.startswith("cuda"):
        torch.cuda.reset_peak_memory_stats()
    walls, samples = [], []
    for r in range(repeats):
        _sync(loaded.device)
        t0 = time.perf_counter()
        got = list(sample_requests(loaded, requests, k=k, seed=seed + 1000 * (r + 1), **kwargs))
        _sync(loaded.device)
        walls.append(time.perf_counter() - t0)
        samples.extend(got)
    wall = sum(walls)
    completion = sum(s.completion_tokens for s in samples)
    batch_latency = sorted({(s.seed, s.inference_s) for s in samples})
    out = {
        "samples": len(samples),
        "wall_s": wall,
        "samples_per_s": len(samples) / wall,
        "tokens_per_s": completion / wall,
        "completion_tokens": completion,
        "completion_tokens_mean": completion / len(samples),
        "prompt_tokens_mean": statistics.fmean(s.prompt_tokens for s in samples),
        "batch_latency_s_mean": statistics.fmean(t for _, t in batch_latency),
        "batches": len(batch_latency),
        "finished_fraction": sum(s.finished for s in samples) / len(samples),
        "batch_size_used": max(s.batch_size for s in samples),
        "compiled": any(s.meta.get("compiled") for s in samples),
        "step_ms": 1e3 * wall / (len(batch_latency) * max(1, max_new_tokens)),  # prefill included
        "repeat_wall_s": walls,
    }
    masked = {(s.seed, s.inference_s): s.meta for s in samples if s.meta.get("constrained")}
    if masked:  # the grammar's cost: host mask time per decoding step (all rows) and per generated token
        out["forced_completions"] = sum(m.get("forced_rows", 0) for m in masked.values())
        steps = sum(m["mask_steps"] for m in masked.values())
        mask_s = sum(m["mask_s"] for m in masked.values())
        out.update(mask_ms_per_step=1e3 * mask_s / max(1, steps), mask_ms_per_token=1e3 * mask_s / max(1, completion),
                   mask_fraction_of_wall=mask_s / wall)
    if loaded.device.startswith("cuda"):
        out["peak_memory_gib"] = torch.cuda.max_memory_allocated() / 2**30
    return out


def _batch_size(text: str):
    from vlm.sample import _batch_size as parse

    return parse(text)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlm.bench_sampling", description=__doc__.splitlines()[0])
    ap.add_argument("--family", "--model", dest="family", required=True, choices=["qwen", "gemma", "smolvlm"])
    ap.add_argument("--weights", default=None, help="model directory (python -m vlm.tiny --family F --out DIR)")
    ap.add_argument("--adapter", default=None, help="PEFT LoRA directory (kept separate, as a sweep would load it)")
    ap.add_argument("--quant", default=None, choices=["4bit", "8bit", "bf16", "fp32", "none"],
                    help="default: 4bit on a GPU with bitsandbytes, fp32 on CPU")
    ap.add_argument("--device", default="auto")
    ap.add_argument("--k", type=int, default=8, help="samples per task")
    ap.add_argument("--tasks", default=",".join(DEFAULT_TASKS), help="comma-separated thesis task ids / activities")
    ap.add_argument("--prompt", default="cot", choices=["cot", "zero-shot"])
    ap.add_argument("--batch-size", type=_batch_size, default=None,
                    help="default: every sample in one batch (k x tasks); 'max': the largest batch that fits "
                         "(halved on out-of-memory)")
    ap.add_argument("--max-new-tokens", type=int, default=256)
    ap.add_argument("--ignore-eos", action=argparse.BooleanOptionalAction, default=True,
                    help="generate exactly --max-new-tokens per sample (default on)")
    ap.add_argument("--temperature", type=float, default=0.7)
    ap.add_argument("--top-p", type=float, default=0.9)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--image-dir", default=None)
    ap.add_argument("--image-size", default="320x240", help="WxH of the noise image when no --image-dir")
    ap.add_argument("--batch-sizes", default=None,
                    help="comma list (e.g. 8,32,128): one JSON line per batch size, k = B / tasks, one batch each")
    ap.add_argument("--legacy", action="store_true",
                    help="the original sampling path (processor per batch, request order) for before/after")
    ap.add_argument("--cache", default="dynamic", choices=["dynamic", "static", "compile"],
                    help="compile: static KV cache and the decoding step through torch.compile "
                         "(mode reduce-overhead on CUDA, default on CPU; vlm.sample.compile_config)")
    ap.add_argument("--constrained", action="store_true", help="grammar-constrained decoding (cost per token)")
    ap.add_argument("--hbm-tb-s", type=float, default=H100_SXM_HBM_BYTES_PER_S / 1e12,
                    help="HBM bandwidth for the bound (default 3.35, H100 SXM)")
    args = ap.parse_args(argv)

    from vlm.load import QuantizationUnavailable, WeightsNotFound, default_quant, load_model
    from vlm.sample import ImageRequired

    tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    width, height = (int(x) for x in args.image_size.lower().split("x"))
    quant = args.quant or default_quant(args.device)
    try:
        t0 = time.perf_counter()
        loaded = load_model(args.family, args.weights, adapter=args.adapter, quant=quant, device=args.device)
        load_s = time.perf_counter() - t0
        requests = build_requests(tasks, args.prompt, image_dir=args.image_dir, image_size=(width, height))
    except (WeightsNotFound, QuantizationUnavailable, ImageRequired) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    import torch
    import transformers

    if args.batch_sizes:
        plan = [(b // len(tasks), b) for b in (int(x) for x in args.batch_sizes.split(","))]
    else:
        plan = [(args.k, args.batch_size or args.k * len(tasks))]
    n_params = sum(p.numel() for p in loaded.model.parameters())
    for k, batch_size in plan:
        try:
            result = measure(loaded, requests, k=k, batch_size=batch_size, max_new_tokens=args.max_new_tokens,
                             ignore_eos=args.ignore_eos, temperature=args.temperature, top_p=args.top_p,
                             seed=args.seed, repeats=args.repeats, fast=not args.legacy, cache=args.cache,
                             constrained=args.constrained)
        except torch.OutOfMemoryError as exc:  # the largest batch that fits is smaller: say so, go on
            print(json.dumps({"family": args.family, "quant": quant, "batch_size": batch_size,
                              "error": f"out of memory: {str(exc)[:200]}"}))
            torch.cuda.empty_cache()
            continue
        bound = bandwidth_bound(loaded, batch_size=result["batch_size_used"],
                                prompt_tokens=result["prompt_tokens_mean"], new_tokens=args.max_new_tokens,
                                hbm_bytes_per_s=args.hbm_tb_s * 1e12)
        report = {
            "family": args.family, "weights": loaded.weights, "adapter": loaded.adapter, "quant": quant,
            "device": _device_name(loaded), "k": k, "tasks": tasks, "prompt": args.prompt,
            "batch_size": batch_size, "max_new_tokens": args.max_new_tokens, "ignore_eos": args.ignore_eos,
            "image_size": [width, height], "params": n_params, "load_s": load_s, "path":
            "legacy" if args.legacy else "fast", "cache": args.cache, "constrained": args.constrained,
            "torch": torch.__version__, "transformers": transformers.__version__, **result, **bound,
            "bound_fraction": result["tokens_per_s"] / bound["bound_tokens_per_s"],
        }
        print(json.dumps(report), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
