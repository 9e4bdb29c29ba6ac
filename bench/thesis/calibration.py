"""Agreement of the symbolic world with the verdicts OmniGibson recorded for the thesis' episodes.

``python -m bench.thesis.calibration [--json] [--episodes DIR] [--profile omnigibson]`` replays every episode
that has a recorded verdict (``verdicts-calibration.jsonl`` joined by ``id`` with ``outputs.jsonl``): the
executed XML (``bt_xml``) is compiled in the thesis executor's dialect, names are resolved with the
episode's own ``object_mapping`` (the BDDL instance -> scene object table of that OmniGibson scene), and the
tree runs on the canonical instance (instance 0, no noise). It prints agreement on ``success`` (the BDDL
goal) and on ``bt_success`` (root status SUCCESS), overall and per task, and lists every disagreement.

Why: the thesis recorded real OmniGibson verdicts; a world whose verdicts differ from them cannot be
trusted to score new trees. The semantics are fitted to docs/omnigibson-semantics.md, never to episodes;
the remaining disagreements are listed with their explanation in ``tests/data/calibration_disagreements.json``.

By default the episodes come from the corpus embedded in ``bench`` (``bench/thesis/data/thesis_outputs.jsonl``,
verdicts merged as ``recorded``); ``--episodes DIR`` reads ``outputs.jsonl`` + ``verdicts-calibration.jsonl``
from a thesis-episodes folder instead. All samples of a task run in one batched call.
"""
from __future__ import annotations

import argparse
import collections
import json
import pathlib
import sys
from dataclasses import dataclass
from typing import Iterable, Sequence

import jax

from bench.thesis.corpus import load_thesis
from mjx_world import episodes as E, evaluate as V
from mjx_world import outcome_fit
from mjx_world.profiles import PROFILES, Profile
from mjx_world.task import load_task


@dataclass(frozen=True)
class RecordedEpisode:
    """One recorded episode: what was executed and what OmniGibson said about it."""

    id: str
    task: str          # thesis task id, e.g. 05_setting_mousetraps
    activity: str
    bt_xml: str
    object_mapping: dict
    recorded: dict     # success, bt_success, ticks, satisfied, unsatisfied, reason


@dataclass(frozen=True)
class Replayed:
    """One episode's recorded and replayed verdicts."""

    episode: RecordedEpisode
    ours: dict         # mjx_world.evaluate.classify(...)

    @property
    def agree_success(self) -> bool:
        return bool(self.ours["success"]) == bool(self.episode.recorded["success"])

    @property
    def agree_bt(self) -> bool:
        return bool(self.ours["bt_success"]) == bool(self.episode.recorded["bt_success"])

    def summary(self) -> dict:
        """Recorded vs ours in the form of ``tests/data/calibration_disagreements.json``."""
        rec, ours = self.episode.recorded, self.ours
        return dict(
            id=self.episode.id,
            recorded=dict(success=bool(rec["success"]), bt_success=bool(rec["bt_success"]), ticks=rec.get("ticks"),
                          unsatisfied=list(rec.get("unsatisfied") or [])),
            ours=dict(success=bool(ours["success"]), bt_success=bool(ours["bt_success"]),
                      failure=ours["failure"]["klass"], primitive=ours["failure"]["primitive"],
                      detail=ours["failure"]["detail"]),
        )


def _read_jsonl(path: pathlib.Path) -> list[dict]:
    return [json.loads(l) for l in path.read_text(encoding="utf-8").splitlines() if l.strip()]


def load_episodes(episodes_dir: str | pathlib.Path | None = None) -> list[RecordedEpisode]:
    """Episodes with a recorded verdict, in file order: from ``episodes_dir`` (a thesis-episodes folder) or,
    by default, from the corpus embedded in ``bench``."""
    if episodes_dir is None:
        rows = [dict(id=r.id, task=r.task, activity=r.activity, bt_xml=r.bt_xml, object_mapping=r.object_mapping,
                     recorded=r.recorded) for r in load_thesis().records]
    else:
        d = pathlib.Path(episodes_dir)
        verdicts = {v["id"]: v for v in _read_jsonl(d / "verdicts-calibration.jsonl")}
        rows = [dict(r, recorded=verdicts.get(r["id"])) for r in _read_jsonl(d / "outputs.jsonl")]
    return [RecordedEpisode(r["id"], r["task"], r["activity"], r["bt_xml"] or "", dict(r.get("object_mapping") or {}),
                    dict(r["recorded"])) for r in rows if r.get("recorded")]


def replay(eps: Sequence[RecordedEpisode], *, profile: str | Profile = "omnigibson",
           devices: int | None = None) -> list[Replayed]:
    """Replay ``eps`` on their canonical instances, one batched run per activity; result in input order."""
    by_activity: dict[str, list[int]] = collections.defaultdict(list)
    for i, e in enumerate(eps):
        by_activity[e.activity].append(i)
    out: list[Replayed | None] = [None] * len(eps)
    key = jax.random.PRNGKey(0)
    compiled = {}
    for activity, idx in by_activity.items():
        task = load_task(activity)
        compiled[activity] = (task, [E.compile_sample(eps[i].bt_xml, task, profile=profile, is_xml=True,
                                                      mapping=eps[i].object_mapping, id=eps[i].id) for i in idx])
    # one program bucket and groups of at most GROUP samples: every task shares one compiled runner
    bucket = max([s.compiled.program.size for _, ss in compiled.values() for s in ss if s.runnable] + [V.MIN_BUCKET])
    for activity, idx in by_activity.items():
        task, samples = compiled[activity]
        inst = E.canonical_instances(task, 1)
        for lo in range(0, len(idx), V.GROUP):
            group = samples[lo:lo + V.GROUP]
            v, goal0 = V.evaluate_samples(group, task, inst, key, profile=profile, bucket=bucket, devices=devices)
            verdicts = V.verdict_dicts(group, task, v, goal0)
            for i, v in zip(idx[lo:lo + V.GROUP], verdicts):
                out[i] = Replayed(eps[i], v[0])
    return out  # type: ignore[return-value]


def _pct(n: int, d: int) -> float:
    return round(100.0 * n / d, 1) if d else 0.0


def report(results: Iterable[Replayed]) -> dict:
    """Agreement counts overall and per task, and the disagreements (success or bt_success)."""
    results = list(results)
    per: dict[str, list[Replayed]] = collections.defaultdict(list)
    for r in results:
        per[r.episode.task].append(r)

    def agg(rs: list[Replayed]) -> dict:
        n, s, b = len(rs), sum(r.agree_success for r in rs), sum(r.agree_bt for r in rs)
        return dict(episodes=n, success_agree=s, success_pct=_pct(s, n), bt_success_agree=b, bt_success_pct=_pct(b, n))

    return dict(**agg(results), per_task={t: agg(rs) for t, rs in sorted(per.items())},
                disagreements=[dict(r.summary(), on=[k for k, ok in (("success", r.agree_success),
                                                                     ("bt_success", r.agree_bt)) if not ok])
                               for r in results if not (r.agree_success and r.agree_bt)])


def format_report(rep: dict, profile: str) -> str:
    lines = [f"calibration ({profile} profile, canonical instance): {rep['episodes']} recorded episodes",
             f"  success    agreement {rep['success_agree']}/{rep['episodes']} ({rep['success_pct']}%)",
             f"  bt_success agreement {rep['bt_success_agree']}/{rep['episodes']} ({rep['bt_success_pct']}%)", "",
             f"  {'task':40s} {'n':>3s} {'success':>12s} {'bt_success':>12s}"]
    for t, a in rep["per_task"].items():
        lines.append(f"  {t:40s} {a['episodes']:3d} {a['success_agree']:4d} ({a['success_pct']:5.1f}%)"
                     f" {a['bt_success_agree']:4d} ({a['bt_success_pct']:5.1f}%)")
    lines += ["", f"disagreements ({len(rep['disagreements'])}):"]
    for d in rep["disagreements"]:
        r, o = d["recorded"], d["ours"]
        lines.append(f"  {d['id']} [{', '.join(d['on'])}] recorded success={r['success']} bt={r['bt_success']}"
                     f" | ours success={o['success']} bt={o['bt_success']} {o['failure']}"
                     f"{'/' + o['primitive'] if o['primitive'] else ''} {o['detail'][:160]}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m bench.thesis.calibration", description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--episodes", metavar="DIR", help="thesis-episodes folder (default: the embedded corpus)")
    ap.add_argument("--profile", default="omnigibson", choices=PROFILES)
    ap.add_argument("--fit", action="store_true", help="fit the outcome model instead (mjx_world.outcome_fit; "
                    "options --mc N, --no-save)")
    args, rest = ap.parse_known_args(argv)
    if args.fit:
        return outcome_fit.main(list(argv if argv is not None else sys.argv[1:]), load_episodes=load_episodes)
    if rest:
        ap.error(f"unrecognized arguments: {' '.join(rest)}")
    profile = Profile.from_name(args.profile)
    rep = report(replay(load_episodes(args.episodes), profile=profile))
    rep["profile"] = profile.name
    print(json.dumps(rep, indent=1) if args.json else format_report(rep, profile.name))
    return 0


if __name__ == "__main__":
    sys.exit(main())
