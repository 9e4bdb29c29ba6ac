"""The ``btbatch`` console command: its subcommands are the ``python -m`` entry points, run unchanged."""
from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

from bench import cli

ROOT = Path(__file__).resolve().parents[2]


def _main_modules(*packages: str) -> set[str]:
    """Modules ``python -m`` runs: those with a ``__main__`` guard, and sub-packages with a ``__main__.py``."""
    out = set()
    for pkg in packages:
        for f in (ROOT / pkg).rglob("*.py"):
            if f.name == "__main__.py":
                out.add(".".join(f.parent.relative_to(ROOT).parts))
            elif 'if __name__ == "__main__"' in f.read_text(encoding="utf-8"):
                out.add(".".join(f.relative_to(ROOT).with_suffix("").parts))
    return out


def test_every_entry_point_has_a_subcommand():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    assert meta["project"]["scripts"]["btbatch"] == "bench.cli:main"
    vlm = meta["project"]["entry-points"][cli.COMMANDS_GROUP]
    assert set(cli.COMMANDS.values()) == _main_modules("bt_compile", "mjx_world", "bench") - {"bench.cli"}
    assert set(vlm.values()) == _main_modules("vlm")
    assert not set(vlm) & set(cli.COMMANDS)


def test_a_subcommand_prints_what_python_m_prints(capsys):
    assert cli.main(["profiles"]) == 0
    got = capsys.readouterr().out
    want = subprocess.run([sys.executable, "-m", "mjx_world.profiles"], capture_output=True, text=True,
                          check=True, cwd=ROOT).stdout
    assert got == want


def test_exit_codes_and_usage(capsys):
    assert cli.main(["no-such-command"]) == 2
    assert "unknown command" in capsys.readouterr().err
    assert cli.main([]) == 0 and "sweep" in capsys.readouterr().out
    assert cli.main(["replay", "--instances", "0", "/no/such/file"]) != 0
