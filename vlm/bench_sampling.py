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


def measure(loaded, requests, *, k: int, batch_size: int, max_new_tokens: int, ignore_eos: bool,
            temperature: float, top_p: float, seed: int, repeats: int = 1) -> dict[str, Any]:
    """Warm up on one batch, then time `repeats` full passes of k samples per request."""
    import torch

    from vlm.sample import sample_requests

    kwargs = dict(temperature=temperature, top_p=top_p, max_new_tokens=max_new_tokens,
                  batch_size=batch_size, min_new_tokens=max_new_tokens if ignore_eos else None)
    list(sample_requests(loaded, requests[:1], k=min(k, batch_size), seed=seed, **kwargs))  # warm-up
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
        "repeat_wall_s": walls,
    }
    if loaded.device.startswith("cuda"):
        out["peak_memory_gib"] = torch.cuda.max_memory_allocated() / 2**30
    return out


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
    ap.add_argument("--batch-size", type=int, default=None, help="default: every sample in one batch (k x tasks)")
    ap.add_argument("--max-new-tokens", type=int, default=256)
    ap.add_argument("--ignore-eos", action=argparse.BooleanOptionalAction, default=True,
                    help="generate exactly --max-new-tokens per sample (default on)")
    ap.add_argument("--temperature", type=float, default=0.7)
    ap.add_argument("--top-p", type=float, default=0.9)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--image-dir", default=None)
    ap.add_argument("--image-size", default="320x240", help="WxH of the noise image when no --image-dir")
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
    batch_size = args.batch_size or args.k * len(tasks)
    result = measure(loaded, requests, k=args.k, batch_size=batch_size, max_new_tokens=args.max_new_tokens,
                     ignore_eos=args.ignore_eos, temperature=args.temperature, top_p=args.top_p, seed=args.seed,
                     repeats=args.repeats)
    import torch
    import transformers

    n_params = sum(p.numel() for p in loaded.model.parameters())
    report = {
        "family": args.family, "weights": loaded.weights, "adapter": loaded.adapter, "quant": quant,
        "device": _device_name(loaded), "k": args.k, "tasks": tasks, "prompt": args.prompt,
        "batch_size": batch_size, "max_new_tokens": args.max_new_tokens, "ignore_eos": args.ignore_eos,
        "image_size": [width, height], "params": n_params, "load_s": load_s,
        "torch": torch.__version__, "transformers": transformers.__version__, **result,
    }
    print(json.dumps(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())
