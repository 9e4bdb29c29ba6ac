"""The report's markdown as a standalone HTML page (a small markdown subset)."""
from __future__ import annotations

import html
import re


def to_html(markdown: str, snippets: list[str] | None = None) -> str:
    """A small markdown subset (headings, lists, pipe tables, images, bold/code) to standalone HTML; tables
    scroll sideways inside their box rather than run off the page; ``<!--html:N-->`` lines insert
    ``snippets[N]``, ``<!--md-->`` ... ``<!--/md-->`` blocks are for the markdown file only."""
    body, table = [], []
    snippets = snippets or []
    md_only = False

    def inline(s: str) -> str:
        s = html.escape(s)
        s = re.sub(r"!\[([^\]]*)\]\(([^)]+)\)", r'<img alt="\1" src="\2">', s)
        s = re.sub(r"\*\*([^*]+)\*\*", r"<b>\1</b>", s)
        s = re.sub(r"`([^`]+)`", r"<code>\1</code>", s)
        s = re.sub(r"_\(([^)]*)\)_", r"<i>(\1)</i>", s)
        return s

    def flush():
        if table:
            rows = [r for r in table if not re.fullmatch(r"\|(-+\|)+", r)]
            cells = [[c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", r.strip())[1:-1]] for r in rows]
            h = "".join(f"<th>{inline(c)}</th>" for c in cells[0])
            b = "".join("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in row) + "</tr>" for row in cells[1:])
            body.append(f"<div class='tw'><table><thead><tr>{h}</tr></thead><tbody>{b}</tbody></table></div>")
            table.clear()

    for line in markdown.splitlines():
        if line.startswith("<!--md-->"):
            md_only = True
        if md_only:
            md_only = not line.endswith("<!--/md-->")
            continue
        m = re.fullmatch(r"<!--html:(\d+)-->", line.strip())
        if m:
            flush()
            body.append(snippets[int(m.group(1))])
            continue
        if line.startswith("|"):
            table.append(line)
            continue
        flush()
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            body.append(f"<h{level}>{inline(line[level:].strip())}</h{level}>")
        elif line.startswith("- "):
            body.append(f"<ul><li>{inline(line[2:])}</li></ul>")
        elif line.strip():
            body.append(f"<p>{inline(line)}</p>")
    flush()
    style = ("body{font-family:sans-serif;max-width:1320px;margin:auto;padding:1em}table{border-collapse:collapse;"
             "font-size:12px;margin:0.5em 0}td,th{border:1px solid #ccc;padding:2px 6px;vertical-align:top}"
             "th{background:#eee}.tw{max-width:100%;overflow-x:auto}img{max-width:100%;height:auto}")
    return f"<!doctype html><html><head><meta charset='utf-8'><title>btbatch report</title><style>{style}</style>" \
           f"</head><body>{''.join(body)}</body></html>\n"
