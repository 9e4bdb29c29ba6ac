"""The most-failing samples of a run: their causes, their trees drawn as SVG (nodes shaded by how often they
failed) and their XML with the failing lines marked."""
from __future__ import annotations

import json
from pathlib import Path

from .. import explain, taxonomy, trees
from ..thesis.corpus import display_name


MAX_FAILING_SAMPLES = 8


def _read_trees(out: Path) -> dict[str, str]:
    p = Path(out) / "trees.jsonl"
    if not p.exists():
        return {}
    got = {}
    for line in p.read_text(encoding="utf-8").splitlines():
        try:
            d = json.loads(line)
        except json.JSONDecodeError:
            continue
        if d.get("xml"):
            got[d["sample_key"]] = d["xml"]
    return got


def failing_samples_section(out: Path, episodes, snippets: list[str]) -> list[str]:
    """The most-failing samples (most failing instances first, at most :data:`MAX_FAILING_SAMPLES`): each
    with its causes, its tree (``trees/*.svg``: nodes red by how often they failed across instances) and
    its XML with the failing lines marked. HTML parts go to ``snippets`` (``<!--html:N-->`` markers)."""
    xml_of = _read_trees(out)
    if not len(episodes) or "failure_cause" not in episodes.columns or not xml_of:
        return []
    f = episodes[~episodes["success"].astype(bool)]
    if f.empty:
        return []
    n_inst = episodes.groupby("sample_key")["instance"].nunique()
    # trees that ran first (their failing node can be shown), then by failing instances
    ran = f.assign(_ran=~f["failure_class"].isin(taxonomy.FRONT_END)).groupby("sample_key").agg(
        n=("instance", "size"), ran=("_ran", "any"))
    ran = ran.sort_values(["ran", "n"], ascending=[False, False], kind="stable")
    order = [k for k in ran.index if k in xml_of][:MAX_FAILING_SAMPLES]
    (Path(out) / "trees").mkdir(exist_ok=True)
    md = ["\n## Failing samples: trees and XML\n",
          f"{len(order)} failing samples: trees that ran first, then by failing instances. Tree nodes are shaded red by the number of "
          f"instances in which that node was the failing action (darkest = every failing instance); the XML's "
          f"failing lines are highlighted.\n"]
    for key in order:
        g = f[f["sample_key"] == key]
        r0 = g.iloc[0]
        lines = g["failure_line"].dropna().astype(int).value_counts().to_dict() if "failure_line" in g else {}
        nodes = {}
        if "failure_node_id" in g:
            for (ln, nid), cnt in g.dropna(subset=["failure_line", "failure_node_id"]).groupby(
                    ["failure_line", "failure_node_id"]).size().items():
                nodes[(int(ln), str(nid))] = int(cnt)
        hist = explain.histogram(g["failure_cause"].fillna(g["failure_class"]).tolist(),
                                 examples=g["instance"].tolist(), top=3)
        title = f"{r0['task']} / {display_name(r0['model'])} / {r0['condition']} / attempt {r0['index']}"
        md.append(f"### {title}\n")
        md.append(f"- failed on {len(g)} of {int(n_inst.get(key, len(g)))} instances")
        for h in hist:
            md.append(f"- {h['count']}×: `{h['cause']}` (instances {', '.join(map(str, h['instances']))})")
        svg = trees.tree_svg(xml_of[key], nodes, total=len(g), title=title)
        name = "".join(ch if ch.isalnum() else "_" for ch in key)[:120] + ".svg"
        if svg:
            (Path(out) / "trees" / name).write_text(svg, encoding="utf-8")
            md.append(f"\n![tree](trees/{name})\n")
        snippets.append(trees.xml_lines_html(xml_of[key], lines))
        md.append(f"<!--html:{len(snippets) - 1}-->")
        md.append("<!--md-->\n```xml\n" + "\n".join(
            t + ("   <!-- ◀ failed here -->" if i in lines else "") for i, t in enumerate(xml_of[key].splitlines(), 1))
                  + "\n```\n<!--/md-->")
    return md
