"""The packages import one way: bt_compile <- mjx_world <- bench <- vlm.

Every import of every module is walked with ``ast`` (function-level imports included, relative imports
resolved), so a cycle cannot hide inside a function. Live-model sources reach bench through the entry-point
group ``btbatch.sources`` (pyproject.toml), which is checked here too.
"""
from __future__ import annotations

import ast
import tomllib
from importlib import import_module
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: package -> its layer; a module may import its own layer and the layers below it
LAYERS = {"bt_compile": 0, "mjx_world": 1, "bench": 2, "vlm": 3}


def _imported(f: Path, root: Path) -> list[tuple[int, str]]:
    """(line, absolute module name) of every import statement in ``f``."""
    parts = list(f.relative_to(root).with_suffix("").parts)
    package = parts if parts[-1] == "__init__" else parts[:-1]
    package = [p for p in package if p != "__init__"]
    out = []
    for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"), str(f))):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                if node.module:
                    out.append((node.lineno, ".".join(base + [node.module])))
                else:  # from .. import x: x is a module of that package
                    out += [(node.lineno, ".".join(base + [a.name])) for a in node.names]
            else:
                out.append((node.lineno, node.module))
    return out


def layer_violations(root: Path = ROOT) -> list[str]:
    bad = []
    for pkg in LAYERS:
        for f in sorted((root / pkg).rglob("*.py")):
            for line, mod in _imported(f, root):
                top = mod.split(".")[0]
                if top in LAYERS and LAYERS[top] > LAYERS[pkg]:
                    bad.append(f"{f.relative_to(root)}:{line} imports {mod} ({pkg} may not import {top})")
    return bad


def test_no_import_against_the_layers():
    assert layer_violations() == []


def test_the_walk_sees_function_level_and_relative_imports(tmp_path):
    """The checker itself: an import inside a function and a relative one above the package are caught."""
    (tmp_path / "mjx_world" / "sub").mkdir(parents=True)
    (tmp_path / "mjx_world" / "sub" / "m.py").write_text(
        "import jax\n\ndef f():\n    from bench import sweep\n    from ... import vlm\n    from . import n\n")
    f = tmp_path / "mjx_world" / "sub" / "m.py"
    assert [m for _, m in _imported(f, tmp_path)] == ["jax", "bench", "vlm", "mjx_world.sub.n"]
    assert [v.split(" imports ")[1].split()[0] for v in layer_violations(tmp_path)] == ["bench", "vlm"]


def _entry_points(group: str) -> dict[str, str]:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    return meta["project"]["entry-points"][group]


def test_live_model_sources_are_registered_by_vlm():
    """pyproject.toml registers the live VLMs in ``btbatch.sources``; each entry names a factory in vlm."""
    eps = _entry_points("btbatch.sources")
    assert set(eps) == {"qwen", "gemma", "smolvlm"}
    for value in eps.values():
        mod, _, attr = value.partition(":")
        assert mod.split(".")[0] == "vlm"
        pytest.importorskip("torch")
        from bench.sources import Source
        factory = getattr(import_module(mod), attr)
        for name in eps:
            src = factory(name, weights=None, adapter=None, quant=None, seed=0, image_dir=None)
            assert isinstance(src, Source) and src.name == name


def test_sweep_looks_sources_up_by_name(monkeypatch):
    """make_source finds a registered name through importlib.metadata; an unknown one is a SourceError
    that lists what is registered."""
    from importlib import metadata

    from bench import sources

    ep = metadata.EntryPoint(name="echo", value="bench.sources:ReplaySource", group=sources.SOURCES_GROUP)
    monkeypatch.setattr(sources, "registered_sources", lambda: {"echo": ep})
    calls = []
    monkeypatch.setattr(metadata.EntryPoint, "load", lambda self: lambda name, **kw: calls.append((name, kw)) or name)
    assert sources.make_source("echo", seed=3) == "echo" and calls[0][1]["seed"] == 3
    with pytest.raises(sources.SourceError, match="echo"):
        sources.make_source("no-such-model")
