"""The thesis' Primitive Action Library (PAL v1) as data: primitive ids, parameters, lexical variants.

Why: every model-written leaf name must map to one stable integer (the ``primitive`` a ``TickProgram``
stores) or to ``UNKNOWN_LEAF``; and the lexical variants the thesis trained on (synonyms such as
``GRAB``, rare "solitary" variants such as ``CLAMP``, case variants, two-parameter placement forms) must be
recognised so that validation can report, and optionally apply, the canonical form.

Data: ``bt_compile/data/*.json`` (copied from the thesis repository, MIT; see ``data/NOTICE.md``).

Ids (stable; append only):

* ``PRIMITIVES[i]`` has id ``i``: the 22 primitives of ``pal_v1.json`` in file order, then
  ``PLACE_UNDER`` (22) and ``ATTACH`` (23), which are not PAL primitives but names the project's
  world models (``PLACE_UNDER`` is the task-05 behaviour of PLACE_NEXT_TO; the thesis' executor fails it as
  an unknown primitive).
* ``CONDITIONS[i]`` has id ``100 + i``.
* ``UNKNOWN_LEAF = -1``: a leaf whose name is none of the above (it fails when ticked).
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from typing import Mapping

UNKNOWN_LEAF = -1
CONDITION_BASE = 100

#: Rewrite kinds, most to least literal.
EXACT, CASE, SYNONYM, SOLITARY, TWO_PARAM = "exact", "case", "synonym", "solitary", "two_param"


def _load(name: str) -> dict:
    """One JSON file of ``bt_compile/data`` (package data)."""
    return json.loads(resources.files("bt_compile").joinpath("data", name).read_text(encoding="utf-8"))


_PAL = _load("pal_v1.json")["primitives"]
_SYNONYMS = _load("synonyms.json")["primitives"]
_SOLITARY = _load("solitary.json")["primitives"]
_TWO_PARAMS = _load("two_params.json")["primitives"]

#: Canonical primitive names; index = primitive id.
PRIMITIVES: tuple[str, ...] = tuple(_PAL) + ("PLACE_UNDER", "ATTACH")

#: The 15 primitives the thesis' bridge can execute (BR ``CORE_PRIMITIVES``), in that file's order.
CORE_PRIMITIVES: tuple[str, ...] = (
    "NAVIGATE_TO", "GRASP", "RELEASE", "PLACE_ON_TOP", "PLACE_INSIDE", "PLACE_NEXT_TO", "OPEN", "CLOSE",
    "TOGGLE_ON", "TOGGLE_OFF", "WIPE", "CUT", "SOAK_UNDER", "SOAK_INSIDE", "PLACE_NEAR_HEATING_ELEMENT",
)

#: Declared by PAL but not executable by the thesis' bridge (fail when ticked there).
GHOST_PRIMITIVES: tuple[str, ...] = tuple(p for p in PRIMITIVES if p not in CORE_PRIMITIVES)

#: Condition leaves; index + 100 = condition id.
CONDITIONS: tuple[str, ...] = (
    "IS_OPEN", "IS_CLOSED", "IS_HOLDING", "IS_HAND_EMPTY", "IS_INSIDE", "IS_ON_TOP", "IS_NEXT_TO",
    "IS_NEAR", "IS_UNDER", "IS_TOGGLED_ON",
)
#: Conditions relating the object to a second one (``dest``, spelled ``target`` too).
RELATIONAL_CONDITIONS: frozenset[str] = frozenset({"IS_INSIDE", "IS_ON_TOP", "IS_NEXT_TO", "IS_NEAR", "IS_UNDER"})

#: Primitives that take a destination (the bridge reads ``dest`` for PLACE_* actions).
PLACE_PRIMITIVES: frozenset[str] = frozenset(p for p in PRIMITIVES if p.startswith("PLACE_"))

#: BDDL predicate spellings models use for conditions (``IS_ONTOP`` = ``ontop``, ``IS_NEXTTO``...).
_CONDITION_ALIASES = {
    "IS_ONTOP": "IS_ON_TOP", "IS_NEXTTO": "IS_NEXT_TO", "IS_TOGGLEDON": "IS_TOGGLED_ON",
    "IS_TOGGLED": "IS_TOGGLED_ON", "IS_GRASPING": "IS_HOLDING", "IS_EMPTY_HANDED": "IS_HAND_EMPTY",
    "IS_HANDEMPTY": "IS_HAND_EMPTY",
}


@dataclass(frozen=True)
class Rewrite:
    """A lexical canonicalisation: ``original`` (as written) -> ``canonical`` (a PRIMITIVES/CONDITIONS name).

    ``kind`` is one of exact / case / synonym / solitary / two_param. ``params`` is set only for
    two_param rewrites: the canonical attribute tuple (``(("obj", destination),)``).
    """

    original: str
    canonical: str
    kind: str
    params: tuple[tuple[str, str], ...] | None = None

    @property
    def changed(self) -> bool:
        return self.kind != EXACT


def _key(name: str) -> str:
    """Case- and separator-insensitive key: ``Grasp``, ``grasp``, ``GRASP``, ``Place-On-Top`` -> one key."""
    s = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", name.strip())  # CamelCase -> Camel_Case
    return re.sub(r"[^A-Z0-9]+", "_", s.upper()).strip("_")


def _build_variants() -> dict[str, tuple[str, str]]:
    """variant (exact spelling) -> (canonical, kind); canonical names map to themselves."""
    table: dict[str, tuple[str, str]] = {}
    for p in PRIMITIVES:
        table[p] = (p, EXACT)
    for c in CONDITIONS:
        table[c] = (c, EXACT)
    for canon, entry in _SYNONYMS.items():
        for syn in entry["synonyms"]:
            table.setdefault(syn, (canon, SYNONYM))
    for canon, variants in _SOLITARY.items():
        for v in variants:
            table.setdefault(v, (canon, SOLITARY))
    for alias, canon in _CONDITION_ALIASES.items():
        table.setdefault(alias, (canon, SYNONYM))
    return table


_VARIANTS = _build_variants()
_BY_KEY: dict[str, tuple[str, str]] = {}
for _v, (_c, _k) in _VARIANTS.items():
    _BY_KEY.setdefault(_key(_v), (_c, _k))

#: Every recognised spelling (exact) -> canonical name, for documentation and tests.
VARIANTS: Mapping[str, str] = {v: c for v, (c, _k) in _VARIANTS.items()}


@lru_cache(maxsize=4096)
def canonicalize(name: str) -> Rewrite | None:
    """Map a written leaf name to its canonical primitive/condition, or ``None`` if unrecognised.

    Exact names give ``kind="exact"``; a synonym or solitary variant written exactly gives that kind; any
    other spelling that differs only in case/separators (``grasp``, ``Grasp``, ``PlaceOnTop``,
    ``grab``) gives ``case`` when it reaches a canonical name directly, else the variant's kind.
    """
    if not isinstance(name, str) or not name:
        return None
    hit = _VARIANTS.get(name)
    if hit is not None:
        return Rewrite(name, hit[0], hit[1])
    hit = _BY_KEY.get(_key(name))
    if hit is None:
        return None
    canon, kind = hit
    return Rewrite(name, canon, CASE if kind == EXACT else kind)


def leaf_id(name: str, lexical: str = "exact") -> int:
    """Integer id of a leaf name: primitive index, 100 + condition index, or ``UNKNOWN_LEAF``.

    ``lexical="exact"`` accepts canonical names only (the thesis executor knew no synonyms);
    ``"lenient"`` accepts every variant :func:`canonicalize` recognises.
    """
    if lexical == "exact":
        canon = name if isinstance(name, str) else None
    else:
        rw = canonicalize(name)
        canon = rw.canonical if rw else None
    if canon in _PRIMITIVE_IDS:
        return _PRIMITIVE_IDS[canon]
    if canon in _CONDITION_IDS:
        return _CONDITION_IDS[canon]
    return UNKNOWN_LEAF


_PRIMITIVE_IDS = {p: i for i, p in enumerate(PRIMITIVES)}
_CONDITION_IDS = {c: CONDITION_BASE + i for i, c in enumerate(CONDITIONS)}


def name_of(leaf: int) -> str | None:
    """Inverse of :func:`leaf_id` (``None`` for UNKNOWN_LEAF or out of range)."""
    if 0 <= leaf < len(PRIMITIVES):
        return PRIMITIVES[leaf]
    if 0 <= leaf - CONDITION_BASE < len(CONDITIONS):
        return CONDITIONS[leaf - CONDITION_BASE]
    return None


def is_primitive(name: str) -> bool:
    return name in _PRIMITIVE_IDS


def is_condition(name: str) -> bool:
    return name in _CONDITION_IDS


@dataclass(frozen=True)
class ParamSpec:
    """Parameters of a canonical leaf: ``required`` must be present, ``optional`` may be.

    ``aliases`` maps an accepted alternative spelling to the parameter it stands for (the thesis bridge
    reads ``obj`` falling back to ``target``).
    """

    required: tuple[str, ...]
    optional: tuple[str, ...] = ()
    aliases: tuple[tuple[str, str], ...] = ()

    @property
    def accepted(self) -> frozenset[str]:
        return frozenset(self.required) | frozenset(self.optional) | frozenset(a for a, _ in self.aliases)


@lru_cache(maxsize=None)
def params(name: str) -> ParamSpec | None:
    """Parameter spec of a canonical primitive or condition (``None`` for an unknown name).

    Primitives: ``obj`` required except RELEASE (none); PLACE_* accept ``dest`` (the bridge does);
    ``target`` is accepted as the bridge's fallback spelling of ``obj``. Conditions: ``obj`` (not
    IS_HAND_EMPTY), plus ``dest`` (or ``target``) for the relational ones.
    """
    if name in _PRIMITIVE_IDS:
        declared = _PAL.get(name, {"params": {"obj": "string"}, "required": ["obj"]})
        req = tuple(declared.get("required", ()))
        opt = tuple(p for p in declared.get("params", {}) if p not in req)
        if name in PLACE_PRIMITIVES:
            opt = opt + ("dest",)
        aliases = (("target", "obj"),) if "obj" in req else ()
        return ParamSpec(req, opt, aliases)
    if name in _CONDITION_IDS:
        if name == "IS_HAND_EMPTY":
            return ParamSpec((), ())
        if name in RELATIONAL_CONDITIONS:
            return ParamSpec(("obj", "dest"), (), (("target", "dest"),))
        return ParamSpec(("obj",), ())
    return None


#: Two-parameter placement forms (two_params.json): canonical -> name of the destination parameter.
TWO_PARAM_DEST: Mapping[str, str] = {k: v["param2_name"] for k, v in _TWO_PARAMS.items()}
#: ... and the name of the held-object parameter.
TWO_PARAM_HELD: Mapping[str, str] = {k: v["param1_name"] for k, v in _TWO_PARAMS.items()}
#: Destination spellings accepted for any two-parameter form besides the file's own names.
_DEST_SPELLINGS = ("dest", "destination", "surface", "container", "reference", "target", "hook", "location")


def two_param_rewrite(canonical: str, attrs: tuple[tuple[str, str], ...], original: str | None = None
                      ) -> Rewrite | None:
    """The canonical one-parameter form of a two-parameter placement, or ``None`` if ``attrs`` is not one.

    Per two_params.json param1 is the held object and param2 the destination; the executable primitive takes
    only the destination, as ``obj``: ``PLACE_INSIDE(obj=bottle, container=fridge)`` -> ``obj=fridge``.
    Recognised when the leaf has a held-object parameter plus a destination parameter (the file's
    ``param2_name`` or a common spelling such as ``dest``/``destination``), e.g.
    ``<PUT_IN obj="bottle" dest="fridge"/>``.
    """
    if canonical not in TWO_PARAM_DEST:
        return None
    d = dict(attrs)
    held_name = TWO_PARAM_HELD[canonical]
    held_names = (held_name, "obj", "object")
    dest_names = (TWO_PARAM_DEST[canonical],) + _DEST_SPELLINGS
    held = next((d[k] for k in held_names if k in d), None)
    dest_key = next((k for k in dest_names if k in d and k not in held_names), None)
    if held is None or dest_key is None:
        return None
    return Rewrite(original or canonical, canonical, TWO_PARAM, (("obj", d[dest_key]),))


def normalize_allowed(allowed) -> frozenset[str]:
    """A task's allowed set as canonical names: accepts a prompt string ``"[NAVIGATE_TO(obj), RELEASE()]"``
    or an iterable of names (``"GRASP(obj)"``, ``"grasp"``, ``"IS_OPEN"``). Unrecognised names are kept as
    written (so that a leaf of that exact name still counts as allowed)."""
    if allowed is None:
        return frozenset()
    if isinstance(allowed, str):
        items = re.split(r"[,\n]", allowed.strip().strip("[]"))
    else:
        items = [str(a) for a in allowed]
    out = set()
    for it in items:
        name = it.split("(", 1)[0].strip().strip("[]'\" ")
        if not name:
            continue
        rw = canonicalize(name)
        out.add(rw.canonical if rw is not None and rw.kind in (EXACT, CASE) else name)
    return frozenset(out)
