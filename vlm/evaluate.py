"""Offline evaluation on a two-turn dataset: the thesis' Table 7/8 metrics and BLEU/ROUGE (Figure 15).

    python -m vlm.evaluate --data DATASET.jsonl --model F --weights DIR [--adapter A] --out DIR

For every record the model answers the user turn (image + prompt); the answer is scored against the
assistant turn by bench's offline metrics (bench.offline: `offline_scores` per pair, `aggregate` over all):
inference time (mean ± std, seconds from tokenization to decoded text), XML valid %, BT-CPP valid %,
structural match % (linear / decorator counts), action Jaccard (mean ± std, n), BLEU, ROUGE-1/2/L/Lsum.

Writes DIR/predictions.jsonl (one row per record, appended as produced: a rerun resumes), DIR/metrics.json
(the aggregate plus run metadata) and DIR/metrics.md (the Table 7/8 layout). Decoding is greedy by default
(--temperature > 0 samples); --batch-size 1 (default) makes inference_s a per-example time as in Table 7.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Iterable

from vlm.finetune import read_dataset, split_turns, user_text
from bench import offline
from vlm.load import QuantizationUnavailable, WeightsNotFound, default_quant, load_model
from vlm.sample import SampleCache, SampleRequest, sample_requests, to_pil


def score_rows(rows: Iterable[dict]) -> tuple[list[dict], dict]:
    """Per-row offline scores and their aggregate for rows with `prediction`, `reference`, `inference_s`.

    The metrics are bench.offline's (shared with the sweep's reports), not recomputed here.
    """

    scored = []
    for r in rows:
        s = offline.offline_scores(r["prediction"], r["reference"], inference_s=r.get("inference_s"))
        s["id"] = r["id"]
        scored.append(s)
    return scored, offline.aggregate(scored)


def table_markdown(agg: dict, *, title: str) -> str:
    f = lambda v, d=2: "nan" if v is None or v != v else f"{v:.{d}f}"  # noqa: E731
    lines = [
        f"# {title}", "",
        f"n = {agg.get('n', 0)} examples ({agg.get('n_linear', 0)} linear, {agg.get('n_decorator', 0)} with decorators)", "",
        "| metric | value |", "|---|---|",
        f"| Inference time (s) | {f(agg.get('inference_s_mean'), 1)} ± {f(agg.get('inference_s_std'), 1)} |",
        f"| XML valid (%) | {f(agg.get('xml_valid_pct'))} |",
        f"| BT-CPP valid (%) | {f(agg.get('btcpp_valid_pct'))} |",
        f"| Structural match (%) | {f(agg.get('structural_match_pct'))} |",
        f"| Linear (of {agg.get('n_linear', 0)}) | {agg.get('structural_match_linear', 0)} |",
        f"| Decorator (of {agg.get('n_decorator', 0)}) | {agg.get('structural_match_decorator', 0)} |",
        f"| Action Jaccard (n) | {f(agg.get('action_jaccard_mean'), 3)} ± {f(agg.get('action_jaccard_std'), 3)} "
        f"({agg.get('action_jaccard_n', 0)}) |",
        f"| BLEU | {f(agg.get('bleu'))} |",
    ] + [f"| {k.upper()} | {f(agg.get(k), 4)} |" for k in ("rouge1", "rouge2", "rougeL", "rougeLsum")]
    return "\n".join(lines) + "\n"


def evaluate(loaded, data: str | Path, out: str | Path, *, temperature: float = 0.0, top_p: float = 1.0,
             max_new_tokens: int = 1024, batch_size: int = 1, seed: int = 0, limit: int | None = None) -> dict:
    """Generate for every record of `data` (resuming from out/predictions.jsonl) and score."""

    rows = read_dataset(data)[: limit or None]
    out = Path(out)
    cache = SampleCache(out / "predictions.jsonl")
    done = cache.done()
    refs = {r["id"]: split_turns(r)[1] for r in rows}
    requests = [SampleRequest(task=r["id"], prompt=user_text(r), image=to_pil(r["image"]) if r.get("image") else None)
                for r in rows if (r["id"], 0) not in done]
    for s in sample_requests(loaded, requests, k=1, temperature=temperature, top_p=top_p, seed=seed,
                             max_new_tokens=max_new_tokens, batch_size=batch_size, parse=False):
        cache.append({"task": s.task, "index": 0, "id": s.task, "prediction": s.text, "reference": refs[s.task],
                      "inference_s": s.inference_s, "prompt_tokens": s.prompt_tokens,
                      "completion_tokens": s.completion_tokens, "finished": s.finished, "batch_size": s.batch_size})
    wanted = set(refs)
    preds = [r for r in cache.rows if r["id"] in wanted]
    scored, agg = score_rows(preds)
    meta = {"family": loaded.family.name, "weights": loaded.weights, "adapter": loaded.adapter, "quant": loaded.quant,
            "device": loaded.device, "data": str(data), "temperature": temperature, "batch_size": batch_size,
            "max_new_tokens": max_new_tokens}
    result = {**meta, "metrics": agg}
    (out / "metrics.json").write_text(json.dumps(result, indent=2, default=str) + "\n", encoding="utf-8")
    title = f"{loaded.family.name} {'adapter' if loaded.adapter else 'base'} on {Path(data).name}"
    (out / "metrics.md").write_text(table_markdown(agg, title=title), encoding="utf-8")
    with open(out / "scores.jsonl", "w", encoding="utf-8") as fh:
        for s in scored:
            fh.write(json.dumps({k: v for k, v in s.items() if k not in ("bleu_hypothesis", "bleu_reference")},
                                default=str) + "\n")
    return result


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlm.evaluate", description="offline metrics (thesis Tables 7/8)")
    ap.add_argument("--data", required=True, help="two-turn JSONL (python -m vlm.dataset)")
    ap.add_argument("--model", required=True, choices=["qwen", "gemma", "smolvlm"])
    ap.add_argument("--weights", default=None)
    ap.add_argument("--adapter", default=None)
    ap.add_argument("--quant", default=None, choices=["bf16", "fp32", "4bit", "8bit", "none"])
    ap.add_argument("--device", default="auto")
    ap.add_argument("--out", required=True)
    ap.add_argument("--temperature", type=float, default=0.0)
    ap.add_argument("--top-p", type=float, default=1.0)
    ap.add_argument("--max-new-tokens", type=int, default=1024)
    ap.add_argument("--batch-size", type=int, default=1)
    ap.add_argument("--limit", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    try:
        loaded = load_model(args.model, args.weights, adapter=args.adapter, merge_adapter=True,
                            quant=args.quant or default_quant(args.device), device=args.device)
    except (WeightsNotFound, QuantizationUnavailable) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    result = evaluate(loaded, args.data, args.out, temperature=args.temperature, top_p=args.top_p,
                      max_new_tokens=args.max_new_tokens, batch_size=args.batch_size, seed=args.seed,
                      limit=args.limit)
    print(json.dumps({k: result["metrics"].get(k) for k in
                      ("n", "inference_s_mean", "xml_valid_pct", "btcpp_valid_pct", "structural_match_pct",
                       "action_jaccard_mean", "bleu", "rougeL")}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
