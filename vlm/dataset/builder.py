"""The dataset: activities split by activity, records written per split, ``python -m vlm.dataset``."""
from __future__ import annotations

import argparse
import json
import random
import sys
from pathlib import Path
from typing import Sequence

import jax
import numpy as np

from bench.thesis.tasks import THESIS15_ACTIVITIES, activity as to_activity
from mjx_world.task import load_task
from vlm.prompts import chat_messages

from .episode import Candidate, episodes_for
from .verification import instances_for, stable_seed, verify

#: ``--help``'s description: the first line of the package's docstring
DESCRIPTION = "A simulator-verified training set in the thesis' two-turn format (§4.1): ``python -m vlm.dataset``."


SPLITS = ("train", "val", "test")


def split_activities(activities: Sequence[str], seed: int = 0, val: float = 0.1, test: float = 0.1) -> dict[str, str]:
    """activity -> split; held out *by activity*. With three or more activities val and test get at least one."""
    acts = sorted(set(activities))
    random.Random(seed).shuffle(acts)
    n = len(acts)
    n_test = max(1, round(test * n)) if n >= 3 else 0
    n_val = max(1, round(val * n)) if n >= 3 else 0
    out = {a: "test" for a in acts[:n_test]}
    out.update({a: "val" for a in acts[n_test:n_test + n_val]})
    out.update({a: "train" for a in acts[n_test + n_val:]})
    return out


def record(ep: Candidate, split: str) -> dict:
    """The JSON line (``vlm.finetune.read_dataset``'s two-turn format plus provenance)."""
    return {"id": ep.id, "image": ep.image, "messages": chat_messages(ep.prompt, ep.answer),
            "activity": ep.activity, "instance": ep.instance, "split": split, "structure": list(ep.structure),
            "lexical": list(ep.lexical), "bt_xml": ep.xml,
            "canonical_actions": [list(a) for a in ep.canonical_actions], "verified": True}


def build(activities: Sequence[str], out: str | Path, *, instances: int = 2, images: bool = True,
          profile: str = "omnigibson", condition: str = "cot", seed: int = 0, structural_per_base: int = 1,
          p_lexical: float = 0.5, width: int = 320, height: int = 240, budget: int = 500, log=None) -> dict:
    """Build the dataset into ``out``; returns a summary (counts per split, rejected labels, skipped
    activities). Instance 0 of every activity is its canonical instance; the rest are randomized."""

    out = Path(out)
    (out / "images").mkdir(parents=True, exist_ok=True)
    acts = [to_activity(a) for a in activities]
    splits = split_activities(acts, seed)
    files = {s: open(out / f"{s}.jsonl", "w", encoding="utf-8") for s in SPLITS}
    summary = {"activities": {}, "records": {s: 0 for s in SPLITS}, "rejected": 0, "skipped": {}}
    try:
        for act in acts:
            try:
                task = load_task(act)
            except Exception as e:  # an activity that does not load is reported, not fatal
                summary["skipped"][act] = f"{type(e).__name__}: {e}"[:200]
                continue
            inst = instances_for(task, instances, seed)
            rng = random.Random(stable_seed(seed, act, "aug"))
            eps: list[Candidate] = []
            good: list[bool] = []
            unplanned = 0
            for m in range(instances):
                state = jax.tree_util.tree_map(lambda x, m=m: x[m], inst)
                new = episodes_for(task, state, m, rng, profile=profile, condition=condition,
                                   structural_per_base=structural_per_base, p_lexical=p_lexical, budget=budget)
                if not new:
                    unplanned += 1
                    continue
                if images:
                    from mjx_world.render import render, save_png
                    rel = f"images/{act}_{m}.png"
                    save_png(render(task, state, width=width, height=height), str(out / rel))
                    for e in new:
                        e.image = rel
                eps += new
                good += verify(task, [e.xml for e in new], state, profile=profile).tolist()
            if not eps:
                summary["skipped"][act] = "no plan"
                continue
            good = np.array(good)
            split = splits[act]
            for e, g in zip(eps, good):
                if g:
                    files[split].write(json.dumps(record(e, split), ensure_ascii=False) + "\n")
                    summary["records"][split] += 1
            summary["rejected"] += int((~good).sum())
            summary["activities"][act] = {"split": split, "episodes": len(eps), "verified": int(good.sum()),
                                          "unplanned_instances": unplanned}
            if log:
                log(f"{act}: {int(good.sum())}/{len(eps)} verified ({split})")
    finally:
        for f in files.values():
            f.close()
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlm.dataset", description=DESCRIPTION)
    ap.add_argument("--tasks", required=True, help="comma-separated activities / thesis task ids, 'thesis15', or a file")
    ap.add_argument("--instances", type=int, default=2, help="instances per activity (0 = canonical)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--no-images", action="store_true", help="skip rendering (records carry image: null)")
    ap.add_argument("--profile", default="omnigibson", choices=("omnigibson", "strict"))
    ap.add_argument("--prompt", default="cot", choices=("cot", "zero-shot"))
    ap.add_argument("--structural", type=int, default=1, help="structurally augmented episodes per base episode")
    ap.add_argument("--lexical", type=float, default=0.5, help="fraction of episodes rewritten lexically")
    ap.add_argument("--budget", type=int, default=500, help="planner: expanded states per instance")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.tasks == "thesis15":
        tasks = list(THESIS15_ACTIVITIES)
    elif Path(args.tasks).is_file():
        tasks = [t.strip() for t in Path(args.tasks).read_text().split() if t.strip()]
    else:
        tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]
    summary = build(tasks, args.out, instances=args.instances, images=not args.no_images, profile=args.profile,
                    condition=args.prompt, seed=args.seed, structural_per_base=args.structural,
                    p_lexical=args.lexical, budget=args.budget, log=lambda s: print(s, file=sys.stderr))
    print(json.dumps({"records": summary["records"], "rejected": summary["rejected"],
                      "skipped": summary["skipped"]}))
    return 0
