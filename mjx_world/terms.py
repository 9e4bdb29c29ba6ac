"""Readable BDDL for goal terms and instances (issue #16): what a researcher reads in ``episodes.parquet``,
``bench.replay`` and the report, instead of Python list reprs.

``readable(raw)`` renders one parsed bddl expression (nested lists) as BDDL with short object names:
``['inside', '?pumpkin.n.02_1', '?cabinet.n.01_1']`` -> ``(inside pumpkin_1 cabinet_1)``,
``['forall', ['?pumpkin.n.02', '-', 'pumpkin.n.02'], [...]]`` -> ``(forall (?pumpkin - pumpkin) ...)``.
An instance ``?syn.n.NN_K`` prints as ``generic_K`` (the name a tree uses), a bound variable ``?syn.n.NN``
as ``?generic``, a type as its generic name. :func:`goal_terms` gives one string per top-level goal conjunct
of a task, in the order of ``TaskSpec.goal_terms`` (the recorded OmniGibson format, kept for calibration).

:func:`instance_changes` says what the generator randomized in an instance: the literals (presence,
unary and placement relations, rooms) where it differs from the canonical instance 0.
"""
from __future__ import annotations

import re
from typing import Sequence

import numpy as np

from mjx_world import predicates

_INSTANCE = re.compile(r"^\??(.+?)\.[nv]\.\d+_(\d+|\*)$")
_SYNSET = re.compile(r"^\??(.+?)\.[nv]\.\d+$")
_QUANT1 = ("forall", "exists")
#: relations the generator places (the contact relations ``touching`` etc. follow from these).
PLACEMENT = ("inside", "ontop", "nextto", "under", "overlaid", "draped", "covered", "filled", "saturated",
             "contains", "attached")


def short_name(token: str) -> str:
    """``?carton__of__milk.n.01_2`` -> ``carton_of_milk_2``; ``?pumpkin.n.02`` -> ``?pumpkin``;
    ``pumpkin.n.02`` -> ``pumpkin``; anything else unchanged."""
    t = str(token)
    m = _INSTANCE.match(t)
    if m:
        return f"{m.group(1).replace('__', '_')}_{m.group(2)}"
    m = _SYNSET.match(t)
    if m:
        return ("?" if t.startswith("?") else "") + m.group(1).replace("__", "_")
    return t


def _param(p) -> str:
    if isinstance(p, (list, tuple)) and len(p) == 3 and p[1] == "-":
        return f"({short_name(p[0])} - {short_name(p[2])})"
    return readable(p)


def readable(raw) -> str:
    """One bddl expression (nested lists / tuples) as BDDL text with short names (module docstring)."""
    if isinstance(raw, str):
        return short_name(raw)
    if not isinstance(raw, (list, tuple)) or not raw:
        return str(raw)
    head, rest = raw[0], list(raw[1:])
    if not isinstance(head, str):
        return "(" + " ".join(readable(r) for r in raw) + ")"
    if head in _QUANT1 and len(rest) == 2:
        return f"({head} {_param(rest[0])} {readable(rest[1])})"
    if head == "forn" and len(rest) == 3:
        n = rest[0][0] if isinstance(rest[0], (list, tuple)) and rest[0] else rest[0]
        return f"(forn {n} {_param(rest[1])} {readable(rest[2])})"
    if head == "forpairs" and len(rest) == 3:
        return f"(forpairs {_param(rest[0])} {_param(rest[1])} {readable(rest[2])})"
    if head == "fornpairs" and len(rest) == 4:
        n = rest[0][0] if isinstance(rest[0], (list, tuple)) and rest[0] else rest[0]
        return f"(fornpairs {n} {_param(rest[1])} {_param(rest[2])} {readable(rest[3])})"
    return "(" + " ".join([head] + [readable(r) for r in rest]) + ")"


def goal_terms(task) -> tuple[str, ...]:
    """Readable BDDL of each top-level goal conjunct of ``task`` (same order and length as
    ``task.goal_terms``)."""
    raw = tuple(task.goal_raw)
    if len(raw) == 1 and isinstance(raw[0], (list, tuple)) and raw[0] and raw[0][0] == "and":
        raw = tuple(raw[0][1:])
    out = tuple(readable(r) for r in raw)
    return out if len(out) == len(task.goal_terms) else tuple(task.goal_terms)


def unmet(names: Sequence[str], terms) -> list[str]:
    """The names of the false entries of the bool vector ``terms``."""
    return [n for n, ok in zip(names, np.asarray(terms, bool).tolist()) if not ok]


def object_names(task) -> tuple[str, ...]:
    """Short name of every slot (``""`` for padding)."""
    return tuple(short_name(n) if n else "" for n in task.object_names)


def instance_changes(instances, m: int, names: Sequence[str], rooms: Sequence[str] = (), limit: int = 12
                     ) -> list[str]:
    """What instance ``m`` of the batched ``instances`` (a WorldState of host arrays [M, ...]) changes from
    instance 0: ``+pumpkin_3`` / ``-pumpkin_3`` (present or not), ``+(ontop candle_1 table_2)`` /
    ``-(ontop candle_1 table_1)``, ``+(open cabinet_1)``, ``(inroom caldron_1 kitchen)``. At most ``limit``
    entries, then ``... N more``; an empty list for the canonical instance itself."""
    if m == 0:
        return []
    pres = np.asarray(instances.present)
    out: list[str] = []
    o = min(len(names), pres.shape[-1])
    nm = lambda i: names[i] or f"slot{i}"
    for i in range(o):
        if pres[m, i] != pres[0, i]:
            out.append(("+" if pres[m, i] else "-") + nm(i))
    both = pres[0, :o] & pres[m, :o]
    un = np.asarray(instances.unary)
    for p, pred in enumerate(predicates.UNARY):
        if pred in ("real", "future"):
            continue
        for i in np.flatnonzero((un[m, p, :o] != un[0, p, :o]) & both):
            out.append(("+" if un[m, p, i] else "-") + f"({pred} {nm(i)})")
    bi = np.asarray(instances.binary)
    for pred in PLACEMENT:
        p = predicates.BINARY_SLOT[pred]
        diff = (bi[m, p, :o, :o] != bi[0, p, :o, :o]) & both[:, None] & both[None, :]
        for a, b in zip(*np.nonzero(diff)):
            out.append(("+" if bi[m, p, a, b] else "-") + f"({pred} {nm(a)} {nm(b)})")
    room = np.asarray(instances.room)
    for i in np.flatnonzero((room[m, :o] != room[0, :o]) & both):
        r = int(room[m, i])
        out.append(f"(inroom {nm(i)} {rooms[r] if 0 <= r < len(rooms) else r})")
    if len(out) > limit:
        out = out[:limit] + [f"... {len(out) - limit} more"]
    return out
