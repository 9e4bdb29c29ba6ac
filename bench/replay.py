"""``python -m bench.replay EPISODES.jsonl --out OUT.jsonl [--instances M --seed S] [--profile P]``.

Replays recorded (or any) model outputs in the world and writes one verdict line per input line, in input
order (contract: docs/cli.md). An input line is ``{"id", "activity", "bt_xml" or "output"}``:
``bt_xml`` is compiled as the executed XML, ``output`` (raw model text) is extracted the way the sweep
does (the thesis' last ``<root>`` block). Optional: ``task`` (thesis task id) and ``object_mapping`` (BDDL
instance -> scene object name of the recorded scene, used to resolve scene names like ``radio_89``).

Output line: ``{"id", "success", "bt_status", "goal_satisfied", "failure": {"class", "primitive",
"detail"}, "ticks"}`` for instance 0, the canonical instance (the BDDL init as OmniGibson samples it, no
noise); with ``--instances M`` > 1 also ``"success_rate"`` over the M instances (1..M-1 drawn by the
instance generator from ``--seed``). Added fields (:func:`explain_line`): ``unmet_terms`` (readable BDDL)
and, with M > 1, ``failure_histogram``: why the instances failed, cause by cause. Bad input is data: a line that is not a JSON object, lacks fields,
or names an activity bddl does not know gets ``failure.class = "bad_input"``; garbage XML gets the front
end's class (``no_xml``, ``malformed_xml``, ...). The run never stops for one line's sake.

All lines of one activity run in batched calls of the evaluator (``mjx_world.evaluate.evaluate_samples``), rows
sharded over ``--devices`` local devices (default all).
"""
from __future__ import annotations

import collections
import json
import sys
from typing import Iterable

import jax
import numpy as np

from bench import explain
from bench.jsonl import json_objects
from bt_compile import cli
from mjx_world import episodes as E, evaluate as V
from bench.thesis import tasks as thesis_tasks
from mjx_world.task import load_task
from mjx_world.terms import goal_terms, unmet

#: Failure class of lines that are not a runnable episode description (not JSON, missing fields, unknown activity).
BAD_INPUT = "bad_input"


def _bad(id_, detail: str) -> dict:
    return dict(id=id_, success=False, bt_status="IDLE", goal_satisfied=False,
                failure={"class": BAD_INPUT, "primitive": None, "detail": detail[:300]}, ticks=0)


def _mapping(line: dict):
    """The object mapping of a line: its own, else the recorded one of its thesis task (if any)."""
    if isinstance(line.get("object_mapping"), dict):
        return line["object_mapping"]
    task = line.get("task") or thesis_tasks.TASK_OF.get(line.get("activity"))
    return thesis_tasks.object_mappings().get(task) if task else None


def _out(id_, verdicts: list[dict], task=None) -> dict:
    v = verdicts[0]
    f = v["failure"]
    row = dict(id=id_, success=bool(v["success"]), bt_status=v["bt_status"], goal_satisfied=bool(v["goal_satisfied"]),
               failure={"class": f["klass"], "primitive": f["primitive"], "detail": f["detail"]}, ticks=int(v["ticks"]))
    if len(verdicts) > 1:
        row["success_rate"] = float(np.mean([bool(x["success"]) for x in verdicts]))
    if task is not None:
        row.update(explain_line(verdicts, task))
    return row


def explain_line(verdicts: list[dict], task) -> dict:
    """The added fields of an output line (issue #16; the contract's fields stay as they are):
    ``unmet_terms`` (readable BDDL, instance 0) and, with several instances, ``failure_histogram``: the
    failure causes over the M instances, most frequent first, ``[{"cause", "count", "instances"}]``
    (bench.explain.histogram; ``instances``: the first instance indices with that cause)."""
    names = goal_terms(task)
    causes = []
    for x in verdicts:
        f = x["failure"]
        u = unmet(names, x.get("terms") or []) if not x["success"] else []
        causes.append("" if x["success"] else explain.cause(f["klass"], primitive=f.get("primitive"),
                                                            reason=f.get("detail"), unmet_terms=u))
        if len(causes) == 1:
            first_unmet = u
    out = {"unmet_terms": first_unmet}
    if len(verdicts) > 1:
        out["failure_histogram"] = explain.histogram(causes)
    return out


def parse_lines(lines: Iterable[str]) -> list[tuple[object, dict | None, str]]:
    """(id, line dict or None, problem) per non-empty input line; ``problem`` is empty for usable lines."""
    out = []
    for n, _raw, d, problem in json_objects(lines):
        if problem:
            out.append((f"line{n}", None, problem))
            continue
        id_ = d.get("id", f"line{n}")
        if not isinstance(d.get("activity"), str) or not d["activity"]:
            out.append((id_, None, "no activity"))
        elif not isinstance(d.get("bt_xml"), str) and not isinstance(d.get("output"), str):
            out.append((id_, None, "neither bt_xml nor output"))
        else:
            out.append((id_, d, ""))
    return out


def replay_lines(lines: Iterable[str], *, instances: int = 1, seed: int = 0, profile: str = "omnigibson",
                 devices: int | None = None) -> list[dict]:
    """Verdict dicts (output lines) for the input ``lines``, in order."""

    parsed = parse_lines(lines)
    result: list[dict | None] = [None] * len(parsed)
    by_activity: dict[str, list[int]] = collections.defaultdict(list)
    for i, (id_, d, problem) in enumerate(parsed):
        if problem:
            result[i] = _bad(id_, problem)
        else:
            by_activity[d["activity"]].append(i)
    base = jax.random.PRNGKey(int(seed))
    for a_i, (activity, idx) in enumerate(sorted(by_activity.items())):
        try:
            task = load_task(activity)
        except Exception as e:   # bddl raises for an activity it does not have
            for i in idx:
                result[i] = _bad(parsed[i][0], f"unknown activity {activity!r}: {type(e).__name__}: {e}")
            continue
        samples, keep = [], []
        for i in idx:
            id_, d, _ = parsed[i]
            is_xml = isinstance(d.get("bt_xml"), str)
            try:
                samples.append(E.compile_sample(d["bt_xml"] if is_xml else d["output"], task, profile=profile,
                                                is_xml=is_xml, mapping=_mapping(d), id=str(id_)))
                keep.append(i)
            except Exception as e:   # a crash in btbatch's front end: visible as "error", never the run's end
                result[i] = dict(_bad(id_, f"compile crashed: {type(e).__name__}: {e}"),
                                 failure={"class": "error", "primitive": None, "detail": f"{type(e).__name__}: {e}"[:300]})
        if not keep:
            continue
        idx = keep
        k_inst, k_run = jax.random.split(jax.random.fold_in(base, a_i))
        inst = V.draw_instances(task, V.Draw(int(instances), k_inst))
        bucket = max([s.compiled.program.size for s in samples if s.runnable] + [V.MIN_BUCKET])
        for lo in range(0, len(samples), V.GROUP):
            group = samples[lo:lo + V.GROUP]
            padded = group + [group[-1]] * (V.GROUP - len(group))   # fixed shapes: one compile for every group
            v, goal0 = V.evaluate_samples(padded, task, inst, jax.random.fold_in(k_run, lo), profile=profile,
                                          bucket=bucket, devices=devices)
            verdicts = V.verdict_dicts(padded, task, v, goal0)
            for i, v in zip(idx[lo:lo + V.GROUP], verdicts):
                result[i] = _out(parsed[i][0], v, task)
    return result  # type: ignore[return-value]


def main(argv: list[str] | None = None) -> int:
    """The CLI: an input that cannot be read (missing, a directory, unreadable, not UTF-8) or an output that
    cannot be written is one ``error:`` line and exit 2; bad *lines* of a readable input are verdicts."""
    ap = cli.parser("python -m bench.replay", __doc__.split("\n\n")[0])
    ap.add_argument("episodes", help="input JSONL: {id, activity, bt_xml or output}")
    ap.add_argument("--out", required=True, help="output JSONL, one verdict per input line")
    ap.add_argument("--instances", type=cli.positive_int, default=1,
                    help="instances per episode (1 = the canonical one only)")
    ap.add_argument("--seed", type=int, default=0, help="seed of instances 1..M-1")
    ap.add_argument("--profile", default="omnigibson", choices=("omnigibson", "strict"),
                    help="primitive semantics (python -m mjx_world.profiles)")
    ap.add_argument("--devices", type=int, default=None, help="local devices the rows are sharded over (default all)")
    args = ap.parse_args(argv)
    try:
        text = cli.read_text(args.episodes, "episodes file", errors="replace")
        out_fh = open(args.out, "w", encoding="utf-8")
    except cli.CliError as e:
        return cli.fail(str(e))
    except OSError as e:
        return cli.fail(f"cannot write --out {args.out!r}: {e.strerror or e}")
    V.initialize_distributed()
    rows = replay_lines(text.splitlines(), instances=args.instances, seed=args.seed, profile=args.profile,
                        devices=args.devices)
    with out_fh as fh:
        for r in rows:
            if args.instances > 1:
                r.setdefault("success_rate", 0.0)
            fh.write(json.dumps(r) + "\n")
    ok = sum(r["success"] for r in rows)
    print(f"{len(rows)} episodes, {ok} successful ({args.profile} profile, {args.instances} instance(s))", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
