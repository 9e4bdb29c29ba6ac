"""Batched sampling of k outputs per task from a loaded VLM, each yielded as soon as its batch finishes.

`sample(loaded, requests, k=..., ...)` expands every request (task, prompt, image) into k jobs, runs them
in batches (left padding, across samples and tasks), and yields a `Generation` per job with its wall-clock
time, prompt/completion token counts, seed, and the output parsed by `bt_compile.extract` (scene_analysis
YAML + XML). Callers append each sample to `samples.jsonl` right away (`SampleCache`: flush + fsync) and,
on a rerun, pass `skip=cache.done()` so finished (task, index) pairs are not sampled again.

Images: a user-supplied image per task (`image=` or `--image-dir DIR` holding `TASK.png` / `ACTIVITY.png`), or
else a MuJoCo render of the task's canonical instance (`mjx_world.render`). A placeholder image is never used:
with neither, `ImageRequired` says which flag to pass.

Seeds: each batch seeds torch with `seed + (index of its first job)`; a sample records that seed. Outputs
are reproducible for the same (requests, k, seed, batch_size, skip) on the same device.

Timing: `inference_s` is the wall clock of the sample's batch (tokenization to decoded text: the latency
a caller waits for it), `amortized_s` that divided by the batch size (the throughput share); token counts
are per sample (`prompt_tokens` without padding, `completion_tokens` up to its end-of-turn token).

CLI: `python -m vlm.sample --model F --weights DIR --tasks T1,T2 --k K --out DIR [--prompt cot|zero-shot]
[--image-dir DIR] [--adapter A] [--quant 4bit|bf16|fp32]` writes DIR/samples.jsonl (resumable: a rerun samples
only the (task, index) pairs that are missing).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Iterable, Iterator, Sequence

from vlm.load import (  # noqa: F401  (WeightsNotFound, QuantizationUnavailable re-exported for bench.sources)
    LoadedModel, QuantizationUnavailable, WeightsNotFound, default_quant, load_model,
)
from vlm.prompts import build_prompt, chat_messages, render_chat

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".webp")
DEFAULT_MAX_NEW_TOKENS = 1024  # the thesis' answers are 300-900 tokens
CACHES = ("dynamic", "static", "compile")


class ImageRequired(RuntimeError):
    """No image for a task: neither supplied nor renderable. str() is one line naming --image-dir."""


@dataclass(frozen=True)
class SampleRequest:
    task: str
    prompt: str  # the text the model is shown (Prompt.model_text)
    image: Any  # PIL.Image, HxWx3 uint8 array, or a path (None: text only, for image-less dataset records)
    meta: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Generation:
    task: str
    index: int  # 0..k-1 within its task
    text: str
    inference_s: float  # wall clock of the batch it was generated in: tokenization to decoded text
    prompt_tokens: int  # input tokens of this row (image tokens included, padding excluded)
    completion_tokens: int  # generated tokens up to and including the first end-of-turn token
    seed: int
    batch_size: int = 1
    amortized_s: float = 0.0  # inference_s / batch_size
    finished: bool = True  # stopped on an end-of-turn token (False: hit max_new_tokens)
    xml: str | None = None
    scene_analysis: dict | None = None
    meta: dict = field(default_factory=dict)

    @property
    def tokens(self) -> int:  # the name bench.sources reads
        return self.completion_tokens

    def as_dict(self) -> dict:
        return asdict(self)


class SampleCache:
    """`samples.jsonl` as an append-only, fsync'ed log keyed by (task, index); a torn last line is ignored."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._done: set[tuple[str, int]] = set()
        self.rows: list[dict] = []
        if self.path.exists():
            with open(self.path, encoding="utf-8") as fh:
                for line in fh:
                    try:
                        row = json.loads(line)
                    except json.JSONDecodeError:
                        continue
                    self.rows.append(row)
                    self._done.add((row["task"], int(row["index"])))

    def done(self) -> set[tuple[str, int]]:
        return set(self._done)

    def append(self, sample: dict | Generation) -> None:
        row = sample.as_dict() if isinstance(sample, Generation) else dict(sample)
        with open(self.path, "a", encoding="utf-8") as fh:
            fh.write(json.dumps(row, ensure_ascii=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        self._done.add((row["task"], int(row["index"])))
        self.rows.append(row)


# ----------------------------------------------------------------------------------------------- images


def to_pil(image: Any):
    from PIL import Image
    import numpy as np

    if isinstance(image, Image.Image):
        return image.convert("RGB")
    if isinstance(image, (str, os.PathLike)):
        with Image.open(image) as im:
            return im.convert("RGB")
    arr = np.asarray(image)
    if arr.dtype != np.uint8:
        arr = np.clip(arr * (255.0 if arr.max() <= 1.0 else 1.0), 0, 255).astype(np.uint8)
    return Image.fromarray(arr).convert("RGB")


def find_image(image_dir: str | os.PathLike, *names: str) -> Path | None:
    d = Path(image_dir)
    for name in names:
        for suf in IMAGE_SUFFIXES:
            p = d / f"{name}{suf}"
            if p.is_file():
                return p
    return None


def render_task_image(activity: str, *, instance: int = 0, width: int = 320, height: int = 240):
    """A MuJoCo render (robot camera) of the activity's canonical instance (mjx_world.render)."""
    from mjx_world import render, scene
    from mjx_world.task import load_task

    task = load_task(activity)
    return render.render(task, scene.initial_state(task, instance), width=width, height=height)


def resolve_image(task: str, activity: str | None = None, *, image: Any = None, image_dir=None, render: bool = True):
    """The image for a task: the one given, TASK/ACTIVITY.(png|jpg) in image_dir, else a render."""
    if image is not None:
        return to_pil(image)
    names = [task] + ([activity] if activity and activity != task else [])
    if image_dir is not None:
        path = find_image(image_dir, *names)
        if path is None:
            raise ImageRequired(f"no image for task {task!r} in --image-dir {image_dir} (expected {task}.png)")
        return to_pil(path)
    if render:
        try:
            return to_pil(render_task_image(activity or task))
        except Exception as exc:
            raise ImageRequired(
                f"cannot render task {task!r} ({type(exc).__name__}: {exc}); pass --image-dir DIR with {task}.png"
            ) from None
    raise ImageRequired(f"no image for task {task!r}: pass --image-dir DIR (one TASK.png per task)")


# --------------------------------------------------------------------------------------------- sampling


def _eos_ids(loaded: LoadedModel) -> set[int]:
    ids: set[int] = set()
    gen = getattr(loaded.model, "generation_config", None)
    for src in (getattr(gen, "eos_token_id", None), loaded.tokenizer.eos_token_id):
        if src is None:
            continue
        ids.update(src if isinstance(src, (list, tuple)) else [src])
    return ids


def parse_output(text: str) -> tuple[str | None, dict | None]:
    """(XML, scene_analysis dict) of a model output, by bt_compile's extraction in the thesis' mode."""
    from bt_compile.extract import extract

    ex = extract(text, mode="thesis")
    return ex.xml, ex.scene_analysis


def batch_images(images: Sequence[Any]) -> list | None:
    """The processor's `images=` for a batch: one image per row, or None when no row has one (text-only).

    A batch mixing rows with and without an image is refused: the processors need one or the other.
    """
    present = [im is not None for im in images]
    if not any(present):
        return None
    if not all(present):
        raise ValueError("a batch mixes rows with and without an image; give every row an image or none")
    return [[to_pil(im)] for im in images]


def prepare_inputs(loaded: LoadedModel, prompts: Sequence[str], images: Sequence[Any]):
    """Processor inputs for a batch of (prompt, image) user turns, left-padded, as generation prompts."""
    return prepare_inputs_cpu(loaded, prompts, images).to(loaded.device)


def grammar_budget(max_new_tokens: int, chars_per_token: float = 1.0) -> int:
    """The budget a task grammar is fitted to (vlm.grammar.fit_grammar: its scene-analysis text may take at
    most half): `max_new_tokens` x `chars_per_token`. At 1.0 (default) the analysis block cannot use more
    than half the tokens; trees are unbounded, and the processor's forced completion closes them in time."""
    return int(max_new_tokens * chars_per_token)


def _grammar_processor(loaded: LoadedModel, jobs, inputs, eos, *, max_new_tokens: int, chars_per_token: float):
    from vlm.constrained import GrammarProcessor
    from vlm.grammar import task_grammar

    budget = grammar_budget(max_new_tokens, chars_per_token)
    grammars = [task_grammar(r.prompt, max_chars=budget) for r, _ in jobs]
    return GrammarProcessor(loaded.tokenizer, grammars, prompt_len=inputs["input_ids"].shape[1], eos_ids=eos,
                            max_new_tokens=max_new_tokens)


def encode_request(loaded: LoadedModel, request: SampleRequest) -> dict:
    """One request's processor output (CPU tensors, batch of 1): its image is preprocessed once per task."""
    return dict(prepare_inputs_cpu(loaded, [request.prompt], [request.image]))


def prepare_inputs_cpu(loaded: LoadedModel, prompts: Sequence[str], images: Sequence[Any]):
    """`prepare_inputs` before the move to the model's device."""
    proc = loaded.processor
    imgs = batch_images(images)
    texts = [render_chat(proc, chat_messages(p, image=imgs is not None), add_generation_prompt=True)
             for p in prompts]
    return proc(text=texts, images=imgs, return_tensors="pt", padding=True, padding_side="left")


#: Per-token processor outputs (left-padded when rows of different lengths are collated) and their pad value
#: (None: the tokenizer's pad id).
_TOKEN_KEYS = {"input_ids": None, "attention_mask": 0, "token_type_ids": 0, "mm_token_type_ids": 0}


def collate(loaded: LoadedModel, rows: Sequence[dict]):
    """A left-padded batch from `encode_request` outputs, equal to the processor's own batch of those rows.

    Per-token tensors ([1, T]) are left-padded to the longest row; every other tensor (pixel values, image
    grids, pixel attention masks) is concatenated along its first axis, as the processors do for a batch.
    """
    import torch
    from transformers import BatchFeature

    width = max(r["input_ids"].shape[1] for r in rows)
    out = {}
    for key in rows[0]:
        if key in _TOKEN_KEYS:
            pad = loaded.tokenizer.pad_token_id if _TOKEN_KEYS[key] is None else _TOKEN_KEYS[key]
            parts = [torch.nn.functional.pad(r[key], (width - r[key].shape[1], 0), value=pad) for r in rows]
        else:
            parts = [r[key] for r in rows]
        out[key] = torch.cat(parts, dim=0)
    return BatchFeature(out).to(loaded.device)


def compile_mode(device: str) -> str:
    """torch.compile's mode for the decoding step with a static cache: "reduce-overhead" on CUDA (the
    step replayed as a CUDA graph: no per-kernel launch cost, the overhead that dominates small-batch
    decoding), "default" elsewhere (CUDA graphs do not exist on CPU; inductor still fuses the step)."""
    return "reduce-overhead" if str(device).startswith("cuda") else "default"


def compile_config(device: str):
    """transformers' CompileConfig for `cache="compile"`: fixed shapes (`dynamic=False`: the static cache
    keeps every decoding step's shapes equal, so the step compiles once per batch shape), `compile_mode`,
    and compiling on every device (transformers compiles only on accelerators unless told to)."""
    from transformers import CompileConfig

    cfg = CompileConfig(fullgraph=False, dynamic=False, mode=compile_mode(device))
    cfg._compile_all_devices = True
    return cfg


def _generate(loaded: LoadedModel, jobs, *, temperature, top_p, seed, max_new_tokens, parse,
              min_new_tokens=None, constrained=False, chars_per_token=1.0, encoded=None,
              cache: str = "dynamic") -> list[Generation]:
    import torch

    t0 = time.perf_counter()
    if encoded is None:
        inputs = prepare_inputs(loaded, [r.prompt for r, _ in jobs], [r.image for r, _ in jobs])
    else:  # the fast path: every request preprocessed once, batches collated from the cached rows
        inputs = collate(loaded, [encoded[id(r)] for r, _ in jobs])
    if "pixel_values" in inputs and loaded.dtype is not None:
        inputs["pixel_values"] = inputs["pixel_values"].to(loaded.dtype)
    torch.manual_seed(seed)
    tok = loaded.tokenizer
    eos = _eos_ids(loaded)
    gen_kwargs = dict(max_new_tokens=max_new_tokens, pad_token_id=tok.pad_token_id, eos_token_id=sorted(eos))
    if cache in ("static", "compile"):  # a preallocated KV cache: no per-step concatenation
        gen_kwargs["cache_implementation"] = "static"
        gen_kwargs["disable_compile"] = cache != "compile"
        if cache == "compile":  # the decoding step through torch.compile (transformers compiles the forward)
            gen_kwargs["compile_config"] = compile_config(loaded.device)
    grammar = None
    if constrained:
        from transformers import LogitsProcessorList

        grammar = _grammar_processor(loaded, jobs, inputs, eos, max_new_tokens=max_new_tokens,
                                     chars_per_token=chars_per_token)
        gen_kwargs["logits_processor"] = LogitsProcessorList([grammar])
    if min_new_tokens:
        gen_kwargs["min_new_tokens"] = min_new_tokens
    if temperature and temperature > 0:
        gen_kwargs.update(do_sample=True, temperature=temperature, top_p=top_p, top_k=0)
    else:
        gen_kwargs.update(do_sample=False)
    with torch.inference_mode():
        out = loaded.model.generate(**inputs, **gen_kwargs)
    quantizer = getattr(loaded.model, "hf_quantizer", None)  # some quantizations run eager (transformers)
    compiled = (cache == "compile" and getattr(loaded.model, "_compiled_call", None) is not None
                and (quantizer is None or quantizer.is_compileable))
    new = out[:, inputs["input_ids"].shape[1]:].tolist()
    texts, counts, finished = [], [], []
    for row in new:
        n = next((i + 1 for i, t in enumerate(row) if t in eos), None)
        finished.append(n is not None)
        n = len(row) if n is None else n
        counts.append(n)
        texts.append(tok.decode(row[:n], skip_special_tokens=True))
    wall = time.perf_counter() - t0
    prompt_tokens = inputs["attention_mask"].sum(dim=1).tolist()
    samples = []
    for (req, index), text, n, fin, pt in zip(jobs, texts, counts, finished, prompt_tokens):
        xml, analysis = parse_output(text) if parse else (None, None)
        samples.append(Generation(task=req.task, index=index, text=text, inference_s=wall, prompt_tokens=int(pt),
                              completion_tokens=int(n), seed=seed, batch_size=len(jobs),
                              amortized_s=wall / len(jobs), finished=fin, xml=xml, scene_analysis=analysis,
                              meta={**req.meta, **({"compiled": True} if compiled else {}),
                                    **({"constrained": True, "mask_s": grammar.stats["mask_s"],
                                        "mask_steps": grammar.stats["steps"],
                                        "forced_rows": grammar.stats["forced_rows"]} if grammar else {})}))
    return samples


def sample_requests(
    loaded: LoadedModel,
    requests: Sequence[SampleRequest],
    *,
    k: int = 1,
    temperature: float = 0.7,
    top_p: float = 0.9,
    seed: int = 0,
    max_new_tokens: int = 1024,
    batch_size: int | str = 8,
    skip: Iterable[tuple[str, int]] = (),
    parse: bool = True,
    min_new_tokens: int | None = None,
    constrained: bool = False,
    chars_per_token: float = 1.0,
    fast: bool = True,
    cache: str = "dynamic",
    encoded: dict | None = None,
) -> Iterator[Generation]:
    """k samples per request, batched across samples and tasks; yields each batch's samples when done.

    `min_new_tokens` suppresses end-of-turn tokens until that many were generated (vlm.bench_sampling's
    fixed-length runs); `parse=False` skips bt_compile's extraction. `constrained` decodes every row under
    its task's grammar (vlm.grammar, vlm.constrained), sized to `max_new_tokens` x `chars_per_token` chars.

    `fast` (default): every request is preprocessed once (its image too) and batches are collated from the
    cached rows, with jobs grouped by prompt length (shortest first) so a batch pads as little as possible;
    `fast=False` is the original path (the processor runs on every batch, jobs in request order).
    `encoded`: a dict (``id(request)`` -> processor row) the caller keeps to share the preprocessing between
    calls on the same requests and model (``vlm.source``'s ``--constrained both``); rows missing are added.
    `cache`: "dynamic" (transformers' default), "static" (preallocated KV cache) or "compile" (static plus
    transformers' torch.compile of the decoding step, `compile_config`; compiles once per batch shape).
    `batch_size="max"`: the largest batch that fits, every job in one batch first, halved (and the batch
    retried) on a CUDA out-of-memory error until it fits.
    """
    import torch

    shrink = batch_size == "max"
    if k < 1 or (not shrink and (not isinstance(batch_size, int) or batch_size < 1)):
        raise ValueError("k must be >= 1 and batch_size >= 1 or 'max'")
    skip = set(skip)
    if cache not in CACHES:
        raise ValueError(f"cache must be one of {CACHES}")
    jobs = [(r, i) for r in requests for i in range(k) if (r.task, i) not in skip]
    if not (fast and jobs):
        encoded = None
    else:
        encoded = {} if encoded is None else encoded
        for r, _ in jobs:
            if id(r) not in encoded:
                encoded[id(r)] = encode_request(loaded, r)
        position = {id(j): n for n, j in enumerate(jobs)}
        jobs.sort(key=lambda j: (encoded[id(j[0])]["input_ids"].shape[1], position[id(j)]))
    size, start = (max(1, len(jobs)) if shrink else batch_size), 0
    while start < len(jobs):
        chunk = jobs[start:start + size]
        if encoded is not None:  # within a batch, rows (and yielded samples) keep the request order
            chunk.sort(key=lambda j: position[id(j)])
        try:
            out = _generate(loaded, chunk, temperature=temperature, top_p=top_p, seed=seed + start,
                            max_new_tokens=max_new_tokens, parse=parse, min_new_tokens=min_new_tokens,
                            constrained=constrained, chars_per_token=chars_per_token, encoded=encoded,
                            cache=cache)
        except torch.OutOfMemoryError:
            if not shrink or size == 1:
                raise
            if torch.cuda.is_available():
                torch.cuda.empty_cache()
            size = max(1, size // 2)  # the largest batch that fits: halve and retry this batch
            continue
        yield from out
        start += len(chunk)


@dataclass
class Sampler:
    """A loaded model plus sampling defaults and where images come from (what bench.sources opens)."""

    loaded: LoadedModel
    image_dir: str | None = None
    render: bool = True
    temperature: float = 0.7
    top_p: float = 0.9
    max_new_tokens: int | None = None  # None: the checkpoint's generation_config.max_new_tokens, else 1024
    batch_size: int = 8
    constrained: bool = False  # grammar-constrained decoding (vlm.grammar): every sample a well-formed tree
    chars_per_token: float = 1.0  # grammar budget per new token (1.0: the analysis block takes at most half)
    cache: str = "dynamic"  # KV cache: dynamic | static | compile (static + torch.compile'd decoding step)

    def new_token_limit(self) -> int:
        if self.max_new_tokens is not None:
            return self.max_new_tokens
        gen = getattr(self.loaded.model, "generation_config", None)
        return int(getattr(gen, "max_new_tokens", None) or DEFAULT_MAX_NEW_TOKENS)

    def request(self, task: str, activity: str | None = None, condition: str = "cot", image: Any = None):
        from bench.thesis.tasks import prompt_tasks

        p = build_prompt(task if activity is None or task in prompt_tasks() else activity, condition)
        img = resolve_image(task, activity or p.activity, image=image, image_dir=self.image_dir, render=self.render)
        return SampleRequest(task=task, prompt=p.model_text, image=img,
                             meta={"activity": p.activity, "condition": condition, "prompt_source": p.source})


def open_sampler(family: str, weights: str | None = None, *, adapter: str | None = None, quant: str | None = None,
                 device: str = "auto", image_dir: str | None = None, merge_adapter: bool = True, **defaults) -> Sampler:
    """Load `family` (quant None = 4bit on a GPU with bitsandbytes, else bf16 on GPU / fp32 on CPU).

    Image source: `image_dir`, else $BTBATCH_IMAGE_DIR, else a MuJoCo render of the task's canonical instance.
    """
    if quant is None:
        quant = default_quant(device)
    loaded = load_model(family, weights, adapter=adapter, merge_adapter=merge_adapter, quant=quant, device=device)
    image_dir = image_dir or os.environ.get("BTBATCH_IMAGE_DIR")
    return Sampler(loaded=loaded, image_dir=image_dir, **defaults)


def sample(loaded, requests: Sequence[SampleRequest] | None = None, *, k: int | None = None,
           temperature: float | None = None, top_p: float | None = None, seed: int = 0,
           max_new_tokens: int | None = None, batch_size: int | None = None, skip=(), parse: bool = True,
           task: str | None = None, activity: str | None = None, condition: str = "cot", n: int | None = None,
           image: Any = None, encoded: dict | None = None) -> Iterator[Generation]:
    """Sample k outputs per request from a `LoadedModel` or `Sampler` (`encoded`: `sample_requests`).

    Two call forms: `sample(loaded, requests, k=...)`, or (bench.sources) `sample(sampler, task=..., activity=...,
    condition=..., n=..., seed=...)` which builds the request from the task's prompt and image.
    """
    sampler = loaded if isinstance(loaded, Sampler) else Sampler(loaded=loaded)
    if requests is None:
        if task is None:
            raise ValueError("sample() needs requests or task=")
        requests = [sampler.request(task, activity, condition, image=image)]
        k = n if n is not None else (k or 1)
    return sample_requests(
        sampler.loaded, requests, k=k or 1,
        temperature=sampler.temperature if temperature is None else temperature,
        top_p=sampler.top_p if top_p is None else top_p, seed=seed,
        max_new_tokens=sampler.new_token_limit() if max_new_tokens is None else max_new_tokens,
        batch_size=sampler.batch_size if batch_size is None else batch_size, skip=skip, parse=parse,
        constrained=sampler.constrained, chars_per_token=sampler.chars_per_token, cache=sampler.cache,
        encoded=encoded,
    )


# -------------------------------------------------------------------------------------------------- CLI


def _batch_size(text: str) -> int | str:
    if text == "max":
        return text
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError("must be >= 1 or 'max'")
    return value


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlm.sample", description="sample k BT outputs per task")
    ap.add_argument("--model", required=True, choices=["qwen", "gemma", "smolvlm"])
    ap.add_argument("--weights", default=None, help="model directory (default: the family's hub id)")
    ap.add_argument("--adapter", default=None)
    ap.add_argument("--quant", default=None, choices=["bf16", "fp32", "4bit", "8bit", "none"],
                    help="default: 4bit on a GPU with bitsandbytes, fp32 on CPU")
    ap.add_argument("--device", default="auto")
    ap.add_argument("--tasks", required=True, help="comma-separated thesis task ids or bddl activities")
    ap.add_argument("--prompt", default="cot", choices=["cot", "zero-shot"])
    ap.add_argument("--k", type=int, default=3)
    ap.add_argument("--temperature", type=float, default=0.7)
    ap.add_argument("--top-p", type=float, default=0.9)
    ap.add_argument("--max-new-tokens", type=int, default=None, help="default: the checkpoint's, else 1024")
    ap.add_argument("--batch-size", type=_batch_size, default=8,
                    help="rows per batch, or 'max': the largest batch that fits (halved on out-of-memory)")
    ap.add_argument("--cache", default="dynamic", choices=CACHES,
                    help="KV cache; compile: static cache and the decoding step through torch.compile")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--image-dir", default=None, help="TASK.png per task (default: MuJoCo render)")
    ap.add_argument("--constrained", action="store_true",
                    help="grammar-constrained decoding: every sample a BT.CPP tree of the task's actions/objects")
    ap.add_argument("--grammar-chars-per-token", type=float, default=1.0,
                    help="constrained: grammar size per new token (1.0 guarantees no sample is cut off)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    try:
        sampler = open_sampler(args.model, args.weights, adapter=args.adapter, quant=args.quant, device=args.device,
                               image_dir=args.image_dir, temperature=args.temperature, top_p=args.top_p,
                               max_new_tokens=args.max_new_tokens, batch_size=args.batch_size,
                               constrained=args.constrained, chars_per_token=args.grammar_chars_per_token,
                               cache=args.cache)
        requests = [sampler.request(t.strip(), None, args.prompt) for t in args.tasks.split(",") if t.strip()]
    except (WeightsNotFound, QuantizationUnavailable, ImageRequired) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.constrained:  # a prompt without Allowed Actions, or a limit too small for any tree: say so now
        from vlm.grammar import GrammarError, task_grammar

        try:
            for r in requests:
                task_grammar(r.prompt, max_chars=grammar_budget(sampler.new_token_limit(), args.grammar_chars_per_token))
        except GrammarError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    cache = SampleCache(Path(args.out) / "samples.jsonl")
    n = 0
    for s in sample(sampler, requests, k=args.k, seed=args.seed, skip=cache.done()):
        row = s.as_dict()
        row.update(model=args.model + ("+grammar" if args.constrained else ""), condition=args.prompt)
        cache.append(row)
        n += 1
    print(json.dumps({"new_samples": n, "total": len(cache.rows), "out": str(cache.path)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
