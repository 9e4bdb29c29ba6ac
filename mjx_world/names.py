"""Model-written object names -> object slots, the way the recorded pipeline resolved them.

``omnigibson`` follows the thesis bridge's ``_get_object`` (docs/omnigibson-semantics.md §c), in order:

1. the name is a BDDL instance id of the task (``carton__of__milk.n.01_1``);
2. the task alias table (generic name -> BDDL ids, generated from the task's synsets, see :func:`alias_table`).
   ``<base>_<n>`` whose base maps to a *list* picks the element ending in ``_<n>``, else element n-1 clamped;
   a base alone gives the first element;
3. an exact scene-object name (only with an optional BDDL id -> scene name ``mapping``, e.g. ``radio_89``);
4. the category fallback: drop a trailing ``_<digits>``/``_*``, a ``.n.NN``/``.v.NN`` suffix and turn ``__``
   into ``_``; the first object of that OmniGibson category, a distractor included;
5. otherwise unresolved (:data:`UNRESOLVED`): the action fails with ``object_unknown`` when ticked.

``strict`` accepts only unambiguous names: an instance id, a generic/category name with exactly one object, or
``<generic>_<n>`` naming instance n.

Resolution is static per task: :func:`make_resolve_arg` gives the ``resolve_arg(attr, value) -> int`` that
``bt_compile`` uses to turn port values into argument ids.
"""
from __future__ import annotations

import re
from functools import lru_cache
from typing import Callable, Mapping

from mjx_world.profiles import Profile, as_profile
from mjx_world.terms import short_name

UNRESOLVED = -2
ABSENT = -1
#: Port names the bridge reads an object from (``obj``, falling back to ``target``; ``dest`` for PLACE_*).
OBJECT_PORTS = ("obj", "target", "dest")

_INDEXED = re.compile(r"^(.+)_(\d+)$")
_SCENE_SUFFIX = re.compile(r"(_[a-z]{6})?_\d+$")


def _instance_number(bddl_id: str) -> str | None:
    m = re.match(r"^.+_(\d+)$", bddl_id)
    return m.group(1) if m else None


def extract_category(name: str) -> str:
    """The bridge's ``_extract_category``: ``can__of__soda.n.01_1`` -> ``can_of_soda``, ``car_1`` -> ``car``."""
    result = name
    if "_" in result:
        head, tail = result.rsplit("_", 1)
        if tail.isdigit() or tail == "*":
            result = head
    if ".n." in result:
        result = result.split(".n.")[0]
    elif ".v." in result:
        result = result.split(".v.")[0]
    return result.replace("__", "_")


def scene_category(scene_name: str) -> str:
    """OmniGibson category of a scene object name: ``radio_89`` -> ``radio``, ``fridge_petcxr_0`` -> ``fridge``."""
    return _SCENE_SUFFIX.sub("", scene_name)


def _head_tokens(generic: str) -> list[str]:
    """Short names a model uses for a multi-word generic name: the head noun of each ``_of_`` part
    (``bottle_of_tea`` -> bottle, tea; ``tennis_ball`` -> ball; ``electric_refrigerator`` -> refrigerator)."""
    parts = [p for p in generic.split("_of_") if p]
    out = []
    for p in parts:
        toks = p.split("_")
        if len(toks) > 1 or len(parts) > 1:
            out.append(toks[-1])
    return out


def _bddl_slots(task) -> list[int]:
    """Slots of the task's numbered BDDL instances (no padding, distractors or wildcard expansions)."""
    expanded = {i for slots in task.wildcards.values() for i in slots}
    return [i for i, bddl in enumerate(task.task_mask)
            if bddl and not task.optional[i] and not task.is_agent[i] and i not in expanded]


@lru_cache(maxsize=None)
def _alias_table_cached(task) -> dict[str, tuple[int, ...]]:
    by_synset: dict[str, list[int]] = {}
    for i in sorted(_bddl_slots(task)):
        by_synset.setdefault(task.synsets[i], []).append(i)
    table: dict[str, tuple[int, ...]] = {}
    generics = {syn: task.generic_names[slots[0]] for syn, slots in by_synset.items()}
    slots_set = {i for slots in by_synset.values() for i in slots}
    for syn, slots in by_synset.items():         # generic names and their plurals first
        table.setdefault(generics[syn], tuple(slots))
    for syn, slots in by_synset.items():
        table.setdefault(generics[syn] + "s", tuple(slots))
    for lit in task.init:                         # room-qualified names of room-bound objects: garage_floor
        if lit.pred == "inroom" and lit.positive and lit.args[0] in slots_set:
            table.setdefault(f"{task.rooms[lit.args[1]]}_{task.generic_names[lit.args[0]]}", (lit.args[0],))
    for syn, slots in by_synset.items():         # then short head nouns, if still free
        for tok in _head_tokens(generics[syn]):
            table.setdefault(tok, tuple(slots))
    return table


def alias_table(task) -> dict[str, tuple[int, ...]]:
    """The task alias table, generated from the task's synsets (never hand-written per task).

    ``generic`` (``carton_of_milk``), its plural ``generic + "s"`` and the head nouns of multi-word names
    (``milk``, ``carton``; ``refrigerator`` for ``electric_refrigerator``) map to the slots of that synset's
    numbered instances, first instance first; a room-bound object is also ``<room>_<generic>``
    (``garage_floor``, from its ``inroom`` literal). A value with one slot is a single id (the bridge's ``str``
    entries), more than one a list. Category names (``fridge``, ``radio``) are not here: they resolve by the
    category fallback.
    """
    return _alias_table_cached(task)


def _categories(task, mapping: Mapping[str, str] | None) -> list[str]:
    """Per-slot OmniGibson category: from the scene names of ``mapping`` when given, else the task's choice."""
    cats = list(task.categories)
    if mapping:
        for bddl_id, scene in mapping.items():
            if bddl_id in task.object_names:
                cats[task.object_names.index(bddl_id)] = scene_category(scene)
    return cats


def _present_default(task, i: int) -> bool:
    return bool(task.object_names[i]) and bool(task.default_present[i] or task.is_distractor[i]
                                               or task.is_hidden[i])   # a recipe's intermediate, by its name


def resolve_omnigibson(task, name: str, mapping: Mapping[str, str] | None = None) -> int:
    """Slot of ``name`` by the bridge's order (module docstring), or :data:`UNRESOLVED`."""
    if not isinstance(name, str) or not name:
        return UNRESOLVED
    names = task.object_names
    if name in names and not task.is_agent[names.index(name)]:
        return names.index(name)
    table = alias_table(task)
    lookup, num = name, None
    m = _INDEXED.match(name)
    if m and len(table.get(m.group(1), ())) > 1:
        lookup, num = m.group(1), m.group(2)
    if lookup in table:
        slots = table[lookup]
        if len(slots) > 1 and num is not None:
            hit = [s for s in slots if _instance_number(names[s]) == num]
            return hit[0] if hit else slots[max(0, min(int(num) - 1, len(slots) - 1))]
        return slots[0]
    if mapping:
        for bddl_id, scene in mapping.items():
            if scene == name and bddl_id in names:
                return names.index(bddl_id)
    cat = extract_category(name).lower()
    cats = _categories(task, mapping)
    for i, c in enumerate(cats):
        if c and c.lower() == cat and _present_default(task, i) and not task.is_agent[i]:
            return i
    return UNRESOLVED


def resolve_strict(task, name: str, mapping: Mapping[str, str] | None = None) -> int:
    """Slot of ``name`` when it designates exactly one object, else :data:`UNRESOLVED`."""
    if not isinstance(name, str) or not name:
        return UNRESOLVED
    names = task.object_names
    if name in names and not task.is_agent[names.index(name)]:
        return names.index(name)
    bddl = sorted(_bddl_slots(task))
    if mapping:
        for bddl_id, scene in mapping.items():
            if scene == name and bddl_id in names:
                return names.index(bddl_id)
    m = _INDEXED.match(name)
    if m:
        hit = [i for i in bddl if task.generic_names[i] == m.group(1) and _instance_number(names[i]) == m.group(2)]
        if len(hit) == 1:
            return hit[0]
    cats = _categories(task, mapping)
    hit = [i for i in range(len(names)) if names[i] and _present_default(task, i) and not task.is_agent[i]
           and (task.generic_names[i] == name or cats[i] == name)]
    return hit[0] if len(hit) == 1 else UNRESOLVED


#: ``Profile.name_resolution`` -> resolver
RESOLVERS = {"omnigibson": resolve_omnigibson, "strict": resolve_strict}


def resolve_name(task, name: str, *, profile: str | Profile = "omnigibson",
                 mapping: Mapping[str, str] | None = None) -> int:
    """Model-written ``name`` -> object slot under ``profile`` (:data:`UNRESOLVED` if it names nothing)."""
    return RESOLVERS[as_profile(profile).name_resolution](task, name, mapping)


def make_resolve_arg(task, *, profile: str = "omnigibson", mapping: Mapping[str, str] | None = None
                     ) -> Callable[[str, str], int]:
    """``resolve_arg(attr, value) -> int`` for ``bt_compile``: object ports (:data:`OBJECT_PORTS`) resolve
    to a slot or :data:`UNRESOLVED`; every other attribute is ignored (:data:`ABSENT`), as the bridge ignores
    ``object=``, ``destination=``, ... ."""
    cache: dict[str, int] = {}

    def resolve_arg(attr: str, value: str) -> int:
        if attr not in OBJECT_PORTS:
            return ABSENT
        if value not in cache:
            cache[value] = resolve_name(task, value, profile=profile, mapping=mapping)
        return cache[value]

    return resolve_arg


def write_name(task, i: int, profile: str) -> str | None:
    """The first of the slot's names that the profile's resolver maps back to slot ``i``: the short BDDL
    name (``cabinet_1``), the BDDL id, the OmniGibson category (``bottom_cabinet``), the generic name; None if
    none does (the object cannot be named in this profile)."""
    cands = [short_name(task.object_names[i]), task.object_names[i], task.categories[i], task.generic_names[i]]
    for c in dict.fromkeys(x for x in cands if x):
        try:
            if resolve_name(task, c, profile=profile) == i:
                return c
        except Exception:
            continue
    return None
