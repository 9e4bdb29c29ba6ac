"""Typed literals: BT.CPP's ``convertFromString`` at build time, and the thesis executor's ``int()`` /
``float()`` conversions."""
from __future__ import annotations

import re


_INT32 = 2 ** 31


def btcpp_literal_ok(ptype: str, v: str) -> bool:
    """BT.CPP ``convertFromString`` at build time, as observed with behaviortreepy (BT.CPP 4.8.2): an
    ASCII-digit prefix with optional '-' (no leading space or '+'; the rest is ignored, so "1.5" passes),
    int32 range for int, [0, 2**32) for unsigned ("-0" passes, "-5" does not); bool: 0/1/true/false in
    three capitalisations; NodeStatus names."""
    if ptype in ("int", "unsigned"):
        m = re.match(r"-?[0-9]+", v)
        if not m:
            return False
        x = int(m.group(0))
        return (-_INT32 <= x < _INT32) if ptype == "int" else 0 <= x < 2 ** 32
    if ptype == "bool":
        return v in ("0", "1", "true", "TRUE", "True", "false", "FALSE", "False")
    if ptype == "status":
        return v in ("IDLE", "RUNNING", "SUCCESS", "FAILURE", "SKIPPED")
    return True


def btcpp_canonical_literal(ptype: str, v: str) -> str:
    """The value BT.CPP's conversion yields, written canonically ("1.5" -> "1", "0x10" -> "0", "True" ->
    "true"), so that the compiler reads exactly what BT.CPP would."""
    if ptype in ("int", "unsigned"):
        return str(int(re.match(r"-?[0-9]+", v).group(0)))
    if ptype == "bool":
        return "true" if v in ("1", "true", "TRUE", "True") else "false"
    return v


def py_int(v: str) -> int | None:
    try:
        return int(v)
    except (ValueError, TypeError):
        return None


def py_float(v: str) -> float | None:
    try:
        return float(v)
    except (ValueError, TypeError, OverflowError):
        return None
