"""The thesis' Table 10 against a replay of its corpus: counts per model x prompt over all, the released
(recorded) and the withheld tasks, each difference with its cause, and the samples where the simulator
disagrees with the recorded OmniGibson verdict."""
from __future__ import annotations

import math

import pandas as pd

from .. import metrics
from ..thesis.corpus import display_name
from ..thesis.table10 import THESIS_TABLE10
from .groups import model_groups
from .tables import isnan, md_table


#: The Table-10 comparison as three tables that fit a page (issue #16), column -> header.
COMPARISON_TABLES = (
    ("All tasks: the thesis' Table 10 and the simulator", {
        "model": "model", "condition": "prompt", "tasks": "tasks", "thesis_bt_valid": "BT valid thesis",
        "sim_bt_valid": "BT valid sim", "thesis_sr": "SR thesis", "sim_sr": "SR sim", "thesis_pass": "PASS@3 thesis",
        "sim_pass": "PASS@3 sim"}),
    ("Released tasks: OmniGibson's recorded verdicts and the simulator", {
        "model": "model", "condition": "prompt", "recorded_tasks": "tasks", "recorded_sr": "SR recorded",
        "sim_sr_on_recorded": "SR sim", "recorded_pass": "PASS@3 recorded", "sim_pass_on_recorded": "PASS@3 sim"}),
    ("Withheld tasks: the thesis (Table 10 minus recorded) and the simulator", {
        "model": "model", "condition": "prompt", "withheld_tasks": "tasks", "thesis_sr_on_withheld": "SR thesis",
        "sim_sr_on_withheld": "SR sim", "thesis_pass_on_withheld": "PASS@3 thesis",
        "sim_pass_on_withheld": "PASS@3 sim"}),
)


def _first_k_success(g, k: int, column: str) -> tuple[bool, bool, int]:
    """(SR, PASS@k, attempts) of one task x model x prompt from the canonical rows' ``column``."""
    g = g[g["instance"] == 0].sort_values("index")
    vals = [bool(v) for v in g[column].tolist()[:k]]
    return metrics.sr(vals), metrics.pass_at_k_early_stop(vals, k), len(vals)


def _first_valid(g, column: str) -> bool:
    """BT Valid of one task x model x prompt: ``column`` of its first attempt (canonical row)."""
    g = g[g["instance"] == 0].sort_values("index")
    if column not in g or not len(g):
        return False
    v = g[column].iloc[0]
    return bool(v) if v is not None and not (isinstance(v, float) and math.isnan(v)) else False


def thesis_comparison(episodes, k: int = 3):
    """Per (model, prompt): the thesis' Table 10, our simulator over all tasks, the recorded verdicts of the
    released tasks, our simulator on those same tasks, and the thesis minus recorded (= the thesis on the
    withheld tasks, since SR@1 over the 15 reproduces Table 10; README) against our simulator there."""
    rows = []
    if episodes is None or len(episodes) == 0 or "recorded_available" not in episodes:
        return pd.DataFrame(rows)
    canon = episodes[episodes["instance"] == 0]
    for m, c in model_groups(canon):
        g = canon[(canon["model"] == m) & (canon["condition"] == c)]
        tasks = list(dict.fromkeys(g["task"]))
        rec_tasks = [t for t in tasks if g[g["task"] == t]["recorded_available"].all()]
        other = [t for t in tasks if t not in rec_tasks]
        sim = {t: _first_k_success(g[g["task"] == t], k, "success") for t in tasks}
        rec = {t: _first_k_success(g[g["task"] == t], k, "recorded_success") for t in rec_tasks}
        th = THESIS_TABLE10.get((m, c))
        row = {"model": m, "condition": c, "tasks": len(tasks),
               "thesis_bt_valid": th[0] if th else None, "thesis_sr": th[1] if th else None,
               "thesis_pass": th[2] if th else None,
               "sim_bt_valid": int(sum(bool(g[(g["task"] == t) & (g["index"] == g[g["task"] == t]["index"].min())]
                                            ["bt_valid"].iloc[0]) for t in tasks)),
               "sim_sr": sum(v[0] for v in sim.values()), "sim_pass": sum(v[1] for v in sim.values()),
               "recorded_tasks": len(rec_tasks),
               "recorded_bt_valid": sum(_first_valid(g[g["task"] == t], "recorded_bt_valid") for t in rec_tasks),
               "sim_bt_valid_on_recorded": sum(_first_valid(g[g["task"] == t], "bt_valid") for t in rec_tasks),
               "recorded_sr": sum(v[0] for v in rec.values()), "recorded_pass": sum(v[1] for v in rec.values()),
               "sim_sr_on_recorded": sum(sim[t][0] for t in rec_tasks),
               "sim_pass_on_recorded": sum(sim[t][1] for t in rec_tasks),
               "withheld_tasks": len(other),
               "sim_sr_on_withheld": sum(sim[t][0] for t in other),
               "sim_pass_on_withheld": sum(sim[t][1] for t in other),
               "groups_short": sum(1 for t in tasks if sim[t][2] < k and not sim[t][1])}
        if th and len(tasks) == 15:
            row["thesis_sr_on_withheld"] = th[1] - row["recorded_sr"]
            row["thesis_pass_on_withheld"] = th[2] - row["recorded_pass"]
        rows.append(row)
    return pd.DataFrame(rows)


def disagreements(episodes):
    """Samples (canonical instance) where our simulator's verdict differs from the recorded OmniGibson one."""
    if episodes is None or len(episodes) == 0 or "recorded_success" not in episodes:
        return pd.DataFrame()
    canon = episodes[(episodes["instance"] == 0) & episodes["recorded_available"].astype(bool)]
    d = canon[canon["success"].astype(bool) != canon["recorded_success"].astype(bool)]
    cols = [c for c in ("task", "model", "condition", "index", "record_id", "recorded_success", "success",
                        "xml_edited", "failure_label", "failure_primitive", "detail", "unmet_terms") if c in d.columns]
    return d[cols].reset_index(drop=True)


def short_groups(episodes, k: int = 3):
    """Groups with fewer than k recorded attempts and no success among them: PASS@k may be understated by
    the records (the thesis stopped early only after a success)."""
    if episodes is None or len(episodes) == 0:
        return pd.DataFrame()
    canon = episodes[episodes["instance"] == 0]
    rows = []
    for (t, m, c), g in canon.groupby(["task", "model", "condition"], sort=False):
        if len(g) < k and not g["success"].astype(bool).any():
            rows.append({"task": t, "model": m, "condition": c, "attempts": len(g),
                         "recorded_any_success": bool(g["recorded_success"].fillna(False).astype(bool).any())
                         if "recorded_success" in g else None})
    return pd.DataFrame(rows)


def comparison_text(cmp, dis, short) -> str:
    """The Table-10 comparison as markdown: counts, then each difference with its cause."""
    if cmp is None or len(cmp) == 0:
        return ""
    lines = ["## Table 10 of the thesis against this run\n",
             "As in the thesis, attempts are its experiments in recorded order with early stopping: SR = "
             "attempt 1 succeeds on the canonical instance; PASS@3 = one of attempts 1-3 succeeds (the thesis "
             "stopped after the first success, so missing later attempts do not change it; a group with fewer "
             "than 3 attempts and no success lacks records). The simulator replays the XML the thesis executed, "
             "hand edits included (4 episodes; `--text output` re-extracts the model's own text). "
             "`recorded` = OmniGibson's verdicts released with the outputs (8 tasks); `withheld` = the other "
             "tasks, where the thesis' count is Table 10 minus the recorded count (README: SR@1 over the 15 "
             "reproduces Table 10).\n"]
    view = cmp.copy()
    view["model"] = view["model"].map(display_name)
    for title, cols in COMPARISON_TABLES:
        cols = {c: h for c, h in cols.items() if c in view.columns}
        if len(cols) > 3:
            lines.append(f"\n**{title}**\n")
            lines.append(md_table(view[list(cols)].rename(columns=cols)))
    lines.append("\n### Differences and their causes\n")
    any_diff = False
    for _, r in cmp.iterrows():
        name = f"{display_name(r['model'])} {r['condition']}"
        for metric, th, sim in (("BT valid", r.get("thesis_bt_valid"), r["sim_bt_valid"]),
                                ("SR", r.get("thesis_sr"), r["sim_sr"]), ("PASS@3", r.get("thesis_pass"), r["sim_pass"])):
            if th is None or isnan(th) or r["tasks"] != 15 or int(th) == int(sim):
                continue
            any_diff = True
            causes = []
            if metric != "BT valid":
                key = "sr" if metric == "SR" else "pass"
                d_rec = int(r[f"sim_{key}_on_recorded"]) - int(r[f"recorded_{key}"])
                if d_rec:
                    causes.append(f"{d_rec:+d} on the recorded tasks: the simulator's verdict differs from "
                                  f"OmniGibson's (samples listed below)")
                if f"thesis_{key}_on_withheld" in r and not isnan(r[f"thesis_{key}_on_withheld"]):
                    d_w = int(r[f"sim_{key}_on_withheld"]) - int(r[f"thesis_{key}_on_withheld"])
                    if d_w:
                        causes.append(f"{d_w:+d} on the withheld tasks: the simulator's verdict (no recorded "
                                      f"verdict to check it against)")
                if d_rec == 0 and int(r[f"recorded_{key}"]) + int(r.get(f"thesis_{key}_on_withheld", 0) or 0) != int(th):
                    causes.append("the records")
            if metric == "BT valid" and "recorded_bt_valid" in r:
                d_rec = int(r["sim_bt_valid_on_recorded"]) - int(r["recorded_bt_valid"])
                if d_rec:
                    causes.append(f"{d_rec:+d} on the recorded tasks: bt_compile's BT.CPP validity of attempt 1 "
                                  f"differs from the thesis' (the recorded run parsed the tree, ticks > 0)")
                d_w = (int(sim) - int(r["sim_bt_valid_on_recorded"])) - (int(th) - int(r["recorded_bt_valid"]))
                if d_w:
                    causes.append(f"{d_w:+d} on the withheld tasks: bt_compile's validity check against the "
                                  f"thesis' parse (no recorded verdict to check it against)")
            if metric == "PASS@3" and r.get("groups_short"):
                causes.append(f"{int(r['groups_short'])} task(s) with fewer than 3 recorded attempts and no "
                              f"success among them (records)")
            lines.append(f"- **{name} {metric}**: thesis {int(th)}/15, simulator {int(sim)}/15 — "
                         + ("; ".join(causes) if causes else "cause not attributed") + ".")
    if not any_diff and (cmp["tasks"] == 15).all():
        lines.append("- none: every count equals Table 10.")
    elif not any_diff:
        lines.append(f"- not compared: this run has {', '.join(map(str, sorted(set(cmp['tasks']))))} task(s), "
                     f"Table 10 counts 15.")
    lines.append("\n### Samples where the simulator disagrees with the recorded OmniGibson verdict\n")
    if "xml_edited" in dis and len(dis):
        n_ed = int(dis["xml_edited"].fillna(False).astype(bool).sum())
        lines.append(f"{len(dis)} sample(s); {n_ed} of them replay XML that was edited by hand after the model "
                     f"wrote it (`xml_edited`: the executed XML differs from the thesis' extraction of the output; "
                     f"the records, not the model).\n")
    lines.append(md_table(dis))
    if short is not None and len(short):
        lines.append("\n### Groups with fewer than 3 recorded attempts and no success (simulator)\n")
        lines.append(md_table(short))
    return "\n".join(lines) + "\n"
