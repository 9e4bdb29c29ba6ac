"""Small helpers shared by the command lines of btbatch (bt_compile.trace, bench.replay, bench.sweep): a
parser that shows every default, and one-line errors with a non-zero exit instead of tracebacks.

A usage error (a bad flag value, an input that cannot be read) prints ``error: ...`` on one line to stderr
and exits with :data:`USAGE` (2, argparse's own code); bad *content* of a readable input stays data (a
classified verdict), as the CLI contracts say.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

#: Exit code of a usage error (argparse's).
USAGE = 2


class CliError(Exception):
    """A usage error: ``main`` prints ``error: <message>`` (one line) and returns :data:`USAGE`."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    """Shows ``(default: ...)`` after every flag's help (unless the help already says its default, or there is
    none: an optional input); keeps the description's line breaks."""

    def _get_help_string(self, action):
        h = action.help or ""
        if "default" in h or action.default in (None, argparse.SUPPRESS) or isinstance(action.default, bool):
            return h
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error (``prog: error: ... (see --help)``) instead of usage + error."""

    def error(self, message):  # noqa: D401 - argparse's hook
        self.exit(USAGE, f"{self.prog}: error: {one_line(message)} (see --help)\n")


def parser(prog: str, description: str) -> Parser:
    return Parser(prog=prog, description=description, formatter_class=HelpFormatter)


def one_line(message: str) -> str:
    return " ".join(str(message).split())


def fail(message: str, code: int = USAGE) -> int:
    """Print ``error: message`` (collapsed to one line) to stderr; return the exit code."""
    print(f"error: {one_line(message)}", file=sys.stderr)
    return code


def read_text(path: str, what: str = "file", errors: str = "strict") -> str:
    """The text of ``path``, or :class:`CliError` naming it (missing, a directory, unreadable, not UTF-8 with
    ``errors="strict"``; ``"replace"`` keeps bad bytes as U+FFFD, for inputs whose lines are data)."""
    try:
        with open(path, encoding="utf-8", errors=errors) as fh:
            return fh.read()
    except FileNotFoundError:
        raise CliError(f"{what} {path!r} does not exist") from None
    except IsADirectoryError:
        raise CliError(f"{what} {path!r} is a directory") from None
    except PermissionError:
        raise CliError(f"{what} {path!r} is not readable (permission denied)") from None
    except UnicodeDecodeError as e:
        raise CliError(f"{what} {path!r} is not UTF-8 text ({e.reason} at byte {e.start})") from None
    except OSError as e:
        raise CliError(f"{what} {path!r} cannot be read: {e.strerror or e}") from None


def load_json(text: str, what: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise CliError(f"{what} is not JSON: {e.msg} (line {e.lineno}, column {e.colno})") from None


def positive_int(text: str) -> int:
    """argparse ``type`` for counts that must be >= 1."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def probability(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {v}")
    return v


#: The values of ``$BTBATCH_JAX_CACHE`` that turn the persistent compilation cache off.
CACHE_OFF = ("off", "0", "")


def persistent_cache(min_compile_s: float) -> str | None:
    """JAX's persistent compilation cache for a command-line process (repeated runs on one machine skip their
    compiles; a fresh machine compiles once per run anyway), in ``$BTBATCH_JAX_CACHE`` (default
    ``~/.cache/btbatch/jax``; ``off``, ``0`` or an empty value disable it, :data:`CACHE_OFF`), for compiles of at least ``min_compile_s``
    seconds. Returns the directory, or None when off (or a jax without the cache)."""
    path = os.environ.get("BTBATCH_JAX_CACHE", str(Path.home() / ".cache" / "btbatch" / "jax"))
    if path.strip().lower() in CACHE_OFF:
        return None
    try:
        import jax
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", float(min_compile_s))
    except Exception:  # pragma: no cover - an old jax without the cache: run without it
        return None
    return path
