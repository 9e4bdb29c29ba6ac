"""The user docs live in the repository: generated parts are fresh, links resolve, nothing points outside."""
from __future__ import annotations

import re
from pathlib import Path

from mjx_world import profiles

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md"))


def test_primitives_doc_is_generated_from_the_profile_table():
    assert (ROOT / "docs" / "primitives.md").read_text(encoding="utf-8") == profiles.primitives_doc(), \
        "stale: python -m mjx_world.profiles --doc > docs/primitives.md"


def test_nothing_points_outside_the_repository():
    files = [ROOT / "README.md", *DOCS, *(f for d in ("bt_compile", "mjx_world", "bench", "vlm")
                                          for f in (ROOT / d).rglob("*") if f.suffix in (".py", ".md"))]
    bad = [f"{f.relative_to(ROOT)}:{i}" for f in files
           for i, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1)
           if re.search(r"\.\./shared|shared/docs|docs/internals\.md", line)]
    assert bad == []


def test_readme_is_short_and_its_links_resolve():
    readme = ROOT / "README.md"
    assert readme.stat().st_size <= 10 * 1024
    for f in (readme, *DOCS):
        for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", f.read_text(encoding="utf-8")):
            assert (f.parent / target).exists(), (f.name, target)
