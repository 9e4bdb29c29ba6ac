"""JSON Lines input read the one way every command reads it: one object per non-empty line, a bad line is a
problem string, never an exception (``bench.replay``'s episodes, ``bench.thesis.corpus``'s user corpora)."""
from __future__ import annotations

import json
from typing import Iterable, Iterator


def json_objects(lines: Iterable[str]) -> Iterator[tuple[int, str, dict | None, str]]:
    """``(line number, raw line, object or None, problem)`` per non-empty line; ``problem`` is ``""`` for a
    JSON object, else ``"not JSON: <reason>"`` or ``"not a JSON object"``."""
    for n, raw in enumerate(lines, 1):
        if not raw.strip():
            continue
        try:
            d = json.loads(raw)
        except json.JSONDecodeError as e:
            yield n, raw, None, f"not JSON: {e.msg}"
            continue
        if not isinstance(d, dict):
            yield n, raw, None, "not a JSON object"
            continue
        yield n, raw, d, ""
