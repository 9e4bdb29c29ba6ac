"""``python -m bench.objects ACTIVITY [--profile P] [--json]``: the names a tree can use for an activity.

Lists every object of the activity's canonical instance (problem 0): the name to write in ``obj=...``
(the first of ``pumpkin_1``, the BDDL id ``pumpkin.n.02_1``, the category ``bottom_cabinet``, the generic
name that the profile's resolver maps back to that object: ``omnigibson`` resolves scene objects by category
as the thesis' executor did, ``strict`` also by BDDL name), its synset, its OmniGibson category,
its abilities (bddl's knowledge base: graspable, openable, toggleable, ...), whether it is fixed or a
distractor; then the goal as readable BDDL, the primitives a tree may call (the thesis prompt's "Allowed
Actions" for a thesis task, else the Primitive Action Library) and an example tree whose every name resolves
(checked with the same resolver the world uses: mjx_world.names).
"""
from __future__ import annotations

import difflib
import json
import sys

from bddl.activity import get_all_activities

from bt_compile import cli
from bt_compile.library import PRIMITIVES
from mjx_world import terms as T
from mjx_world.names import write_name
from bench.thesis import tasks as thesis_tasks
from mjx_world.task import load_task

#: bddl abilities worth showing (bddl has many more; these are the ones the primitives check); "graspable"
#: is added by the world's own rule
SHOWN_ABILITIES = ("openable", "toggleable", "fillable", "cookable", "sliceable", "heatSource",
                   "particleRemover", "cloth", "foldable", "drapeable", "attachable")


def describe(activity: str, profile: str = "omnigibson") -> dict:
    """The listing of one activity as a dict (see the module docstring)."""
    task = load_task(activity)
    short = T.object_names(task)
    objs = []
    for i, bddl_id in enumerate(task.object_names):
        if not bddl_id or task.is_agent[i] or short[i] in ("", ):
            continue
        abil = [a for a in SHOWN_ABILITIES if a in task.abilities and bool(task.abilities[a][i])]
        if not task.is_fixed[i] and not task.is_substance[i]:
            abil.insert(0, "graspable")   # the world's rule: neither fixed nor the agent (profiles.CHECKS)
        name = write_name(task, i, profile)
        objs.append({"name": name or short[i], "resolves": name is not None, "bddl": bddl_id, "synset": task.synsets[i], "category": task.categories[i],
                     "abilities": abil, "fixed": bool(task.is_fixed[i]), "distractor": bool(task.is_distractor[i]),
                     "present": bool(task.default_present[i])})
    tid = thesis_tasks.TASK_OF.get(activity)
    try:
        allowed = list(thesis_tasks.allowed_actions(tid)) if tid else list(PRIMITIVES)
    except KeyError:
        allowed = list(PRIMITIVES)
    return {"activity": activity, "thesis_task": tid, "profile": profile, "objects": objs,
            "goal": list(T.goal_terms(task)), "allowed_primitives": allowed,
            "example_tree": example_tree(objs, allowed)}


def example_tree(objs: list[dict], allowed: list[str]) -> str:
    """A small BT.CPP v4 tree using only listed names: navigate to and grasp a graspable task object, then
    place it on / inside a fixed one (what primitives are allowed decides which)."""
    task_objs = [o for o in objs if o["present"] and not o["distractor"] and o["resolves"]]
    grasp = next((o for o in task_objs if "graspable" in o["abilities"] and not o["fixed"]), None)
    fixed = [o for o in task_objs if o["fixed"] and o is not grasp and o["category"] not in ("floors", "door")]
    target = next((o for o in fixed if "fillable" in o["abilities"]), fixed[0] if fixed else None)
    steps = []
    if grasp is not None:
        steps += [("NAVIGATE_TO", grasp["name"]), ("GRASP", grasp["name"])]
        if target is not None:
            place = "PLACE_INSIDE" if "fillable" in target["abilities"] else "PLACE_ON_TOP"
            steps += [("NAVIGATE_TO", target["name"]), (place, target["name"])]
    elif task_objs:
        o = task_objs[0]
        steps += [("NAVIGATE_TO", o["name"])] + ([("TOGGLE_ON", o["name"])] if "toggleable" in o["abilities"] else [])
    steps = [(p, o) for p, o in steps if p in allowed]
    body = "\n".join(f'      <Action ID="{p}" obj="{o}"/>' for p, o in steps)
    return ('<root BTCPP_format="4" main_tree_to_execute="MainTree">\n  <BehaviorTree ID="MainTree">\n'
            f'    <Sequence>\n{body}\n    </Sequence>\n  </BehaviorTree>\n</root>')


def _text(d: dict) -> str:
    out = [f"{d['activity']}" + (f" (thesis task {d['thesis_task']})" if d["thesis_task"] else "")
           + f", profile {d['profile']}", "",
           "objects (write the name in obj=...; '?' marks one that no name reaches in this profile):"]
    w = max([len(o["name"]) for o in d["objects"]] + [4])
    for o in d["objects"]:
        flags = [f for f, on in (("fixed", o["fixed"]), ("distractor", o["distractor"]),
                                 ("optional", not o["present"])) if on]
        out.append(f"  {o['name'] + ('' if o['resolves'] else '?'):<{w + 1}}  {o['category']:<18} {','.join(o['abilities']) or '-':<28} "
                   f"{' '.join(flags)}")
    out += ["", "goal:"] + [f"  {g}" for g in d["goal"]]
    out += ["", "allowed primitives: " + ", ".join(d["allowed_primitives"]), "", "example tree:", d["example_tree"]]
    return "\n".join(out)


def main(argv=None) -> int:
    ap = cli.parser("python -m bench.objects", __doc__.split("\n\n")[0])
    ap.add_argument("activity", help="a BEHAVIOR-1K activity (turning_on_radio) or a thesis task id")
    ap.add_argument("--profile", choices=("omnigibson", "strict"), default="omnigibson",
                    help="name resolution and primitive semantics")
    ap.add_argument("--json", action="store_true", help="print JSON instead of text")
    args = ap.parse_args(argv)
    activity = thesis_tasks.prompt_tasks().get(args.activity, args.activity)
    try:
        d = describe(activity, args.profile)
    except Exception as e:   # bddl raises for an activity it does not know
        close = difflib.get_close_matches(activity, list(get_all_activities()), n=3)
        return cli.fail(f"unknown activity {activity!r}" + (f"; did you mean {', '.join(close)}?" if close else "")
                        + f" ({type(e).__name__})")
    print(json.dumps(d, indent=2) if args.json else _text(d))
    return 0


if __name__ == "__main__":
    sys.exit(main())
