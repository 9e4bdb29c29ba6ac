"""Plausible object sizes per OmniGibson category, read from bddl's own asset inventory.

bddl ships ``generated_data/object_inventory.json`` with the axis-aligned bounding-box extents (metres) of
every BEHAVIOR-1K object model (``bounding_box_sizes``: model id -> [x, y, z]); model ids map to categories
through ``providers`` (``category-modelid``), corrected by ``object_renames.csv`` and minus
``deletion_queue.csv``, exactly as bddl's knowledge base builds its ``Object.bounding_box_size``. A
category's size is the per-axis median over its models. Categories without any model (rare; e.g. ``sack``
after renames) fall back to a small documented model by object kind:

| kind | when | extents (m) |
|---|---|---|
| agent | ``task.is_agent`` | 0.5 x 0.5 x 1.6 (about Galaxea R1's base footprint and head height) |
| furniture | ``task.is_fixed`` | 1.0 x 0.6 x 0.8 |
| container | movable and ``openable``/``fillable`` | 0.35 x 0.35 x 0.3 |
| small object | any other movable object | 0.15 x 0.15 x 0.15 |

Every extent is clamped to ``[MIN_EXTENT, MAX_EXTENT]`` so thin objects (rugs, books) still make stable
collision boxes. Substances (water, stains) have no rigid body and get size 0.
"""
from __future__ import annotations

import csv
import functools
import json

import numpy as np

from mjx_world.knowledge import GENERATED

MIN_EXTENT = 0.02   # m; thinner boxes tunnel in MJX contacts
MAX_EXTENT = 6.0    # m; the largest movable-scale model (a car is ~5 m)

AGENT_SIZE = (0.5, 0.5, 1.6)
FURNITURE_SIZE = (1.0, 0.6, 0.8)
CONTAINER_SIZE = (0.35, 0.35, 0.3)
SMALL_SIZE = (0.15, 0.15, 0.15)

SOURCE_BDDL = "bddl"        # median of the category's models in bddl's inventory
SOURCE_KIND = "kind"        # fallback by object kind (table above)
SOURCE_NONE = "none"        # substance or padding slot: no body


@functools.lru_cache(maxsize=1)
def category_extents() -> dict[str, tuple[float, float, float]]:
    """Category -> median (x, y, z) bounding-box extents in metres over its models in bddl's inventory."""
    inventory = json.loads((GENERATED / "object_inventory.json").read_text())
    boxes = inventory["bounding_box_sizes"]
    renamed: dict[str, str] = {}
    with open(GENERATED / "object_renames.csv", newline="") as f:
        for row in csv.DictReader(f):
            if row.get("New Category"):
                renamed[row["ID (auto)"].strip()] = row["New Category"].strip()
    deleted: set[str] = set()
    with open(GENERATED / "deletion_queue.csv", newline="") as f:
        for row in csv.DictReader(f):
            deleted.add(row["Object"].strip().split("-")[-1])
    per_category: dict[str, list] = {}
    for name in inventory["providers"]:
        category, model_id = name.rsplit("-", 1)
        if model_id in deleted or model_id not in boxes:
            continue
        per_category.setdefault(renamed.get(model_id, category), []).append(boxes[model_id])
    return {
        cat: tuple(float(v) for v in np.median(np.asarray(b, np.float64), axis=0))
        for cat, b in sorted(per_category.items())
    }


def kind_extents(*, agent: bool = False, fixed: bool = False, container: bool = False) -> tuple:
    """The fallback size model by object kind (see the module table)."""
    if agent:
        return AGENT_SIZE
    if fixed:
        return FURNITURE_SIZE
    if container:
        return CONTAINER_SIZE
    return SMALL_SIZE


def object_extents(categories, *, agent=False, fixed=False, container=False) -> tuple[np.ndarray, str]:
    """Extents float32[3] for an object of the first known category among ``categories``, and its source."""
    table = category_extents()
    for cat in categories:
        if cat in table:
            return np.clip(np.asarray(table[cat], np.float32), MIN_EXTENT, MAX_EXTENT), SOURCE_BDDL
    size = kind_extents(agent=agent, fixed=fixed, container=container)
    return np.asarray(size, np.float32), SOURCE_KIND


def slot_extents(task) -> tuple[np.ndarray, tuple[str, ...]]:
    """float32[O, 3] extents per slot of ``task`` (a ``TaskSpec``) and the source of each (``bddl/kind/none``).

    The agent always gets :data:`AGENT_SIZE`; the chosen category is tried first, then the synset's other
    categories (``task.category_options``).
    """
    o = task.capacity
    out = np.zeros((o, 3), np.float32)
    sources = []
    openable = task.abilities.get("openable", np.zeros(o, bool))
    fillable = task.abilities.get("fillable", np.zeros(o, bool))
    for i in range(o):
        if not task.object_names[i] or task.is_substance[i]:
            sources.append(SOURCE_NONE)
            continue
        if task.is_agent[i]:
            out[i] = AGENT_SIZE
            sources.append(SOURCE_KIND)
            continue
        cats = (task.categories[i],) + tuple(task.category_options[i])
        out[i], src = object_extents(cats, fixed=bool(task.is_fixed[i]),
                                     container=bool(openable[i] or fillable[i]))
        sources.append(src)
    return out, tuple(sources)
