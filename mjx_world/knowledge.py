"""BEHAVIOR-1K object knowledge from the ``bddl`` package: taxonomy, abilities, categories, room inventories.

Everything here is read from bddl's own data (``ObjectTaxonomy`` over ``output_hierarchy_properties.json`` and
``generated_data/combined_room_object_list.json``); nothing is tabulated by hand. Results are cached, since the
taxonomy takes a few hundred milliseconds to build.
"""
from __future__ import annotations

import collections
import functools
import json
import pathlib
import re
import types
from typing import Any, Mapping

import bddl
from bddl.object_taxonomy import ObjectTaxonomy

GENERATED = pathlib.Path(bddl.__file__).parent / "generated_data"

# Structural scene parts that make no sense as distractor objects.
_STRUCTURAL_ABILITIES = ("substance",)


@functools.lru_cache(maxsize=1)
def taxonomy() -> ObjectTaxonomy:
    """bddl's object taxonomy (a networkx DAG of synsets with categories, substances and abilities)."""
    return ObjectTaxonomy()


@functools.lru_cache(maxsize=1)
def all_abilities() -> tuple[str, ...]:
    """Every ability name that occurs anywhere in the taxonomy, sorted."""
    g = taxonomy().taxonomy
    names = set()
    for n in g.nodes:
        names.update(g.nodes[n]["abilities"].keys())
    return tuple(sorted(names))


def is_valid_synset(synset: str) -> bool:
    return taxonomy().is_valid_synset(synset)


@functools.lru_cache(maxsize=None)
def abilities(synset: str) -> frozenset[str]:
    """The abilities bddl annotates on ``synset`` (empty for synsets outside the taxonomy, e.g. ``agent.n.01``
    has its own node; unknown ones give the empty set)."""
    return frozenset(ability_params(synset).keys())


def _frozen(x: Any) -> Any:
    if isinstance(x, dict):
        return types.MappingProxyType({k: _frozen(v) for k, v in x.items()})
    if isinstance(x, list):
        return tuple(_frozen(v) for v in x)
    return x


@functools.lru_cache(maxsize=None)
def ability_params(synset: str) -> Mapping[str, Mapping[str, Any]]:
    """bddl's abilities of ``synset`` with their parameters (``{"heatSource": {"temperature": ...}, ...}``),
    read once and frozen: bddl's ``get_abilities`` deep-copies the node's dict on every call, which was two
    thirds of a coverage report's time. Empty for synsets outside the taxonomy."""
    t = taxonomy()
    if not t.is_valid_synset(synset):
        return types.MappingProxyType({})
    return _frozen(t.get_abilities(synset))


@functools.lru_cache(maxsize=None)
def categories(synset: str) -> tuple[str, ...]:
    """OmniGibson object categories for ``synset``: its own, else those of its leaf descendants (sorted)."""
    t = taxonomy()
    if not t.is_valid_synset(synset):
        return ()
    own = tuple(t.get_categories(synset))
    if own:
        return own
    return tuple(sorted(set(t.get_subtree_categories(synset))))


@functools.lru_cache(maxsize=None)
def substances(synset: str) -> tuple[str, ...]:
    t = taxonomy()
    if not t.is_valid_synset(synset):
        return ()
    own = tuple(t.get_substances(synset))
    if own:
        return own
    return tuple(sorted(set(t.get_subtree_substances(synset))))


def is_substance(synset: str) -> bool:
    """A particle system (water, stain, ...) rather than a rigid/soft object."""
    return "substance" in abilities(synset)


def is_scene_object(synset: str) -> bool:
    """Fixed furniture / structure according to the taxonomy's ``sceneObject`` ability."""
    return "sceneObject" in abilities(synset)


@functools.lru_cache(maxsize=None)
def descendants_or_self(synset: str) -> frozenset[str]:
    t = taxonomy()
    if not t.is_valid_synset(synset):
        return frozenset({synset})
    return frozenset(t.get_descendants(synset)) | {synset}


def is_a(synset: str, ancestor: str) -> bool:
    """``synset`` equals ``ancestor`` or descends from it in the taxonomy."""
    return synset in descendants_or_self(ancestor)


@functools.lru_cache(maxsize=1)
def category_to_synset() -> dict[str, str]:
    """OmniGibson category (or substance) name -> its synset (first in topological order if ambiguous)."""
    g = taxonomy().taxonomy
    out: dict[str, str] = {}
    for n in taxonomy().get_all_synsets():
        for c in g.nodes[n].get("categories", []):
            out.setdefault(c, n)
        for s in g.nodes[n].get("substances", []):
            out.setdefault(s, n)
    return out


def generic_name(synset: str) -> str:
    """The readable generic name of a synset: ``carton__of__milk.n.01`` -> ``carton_of_milk``."""
    base = synset.split(".")[0]
    return base.replace("__", "_")


_ROOM_INSTANCE = re.compile(r"_\d+$")


@functools.lru_cache(maxsize=1)
def scene_rooms() -> tuple[tuple[str, dict[str, int]], ...]:
    """(room type, category -> count) for every room of every scene in bddl's
    ``combined_room_object_list.json`` (scene -> room instance -> ``category-model`` -> count)."""
    data = json.loads((GENERATED / "combined_room_object_list.json").read_text())
    out = []
    for rooms in data["scenes"].values():
        for room_inst, objs in rooms.items():
            cats: collections.Counter = collections.Counter()
            for cat_model, n in objs.items():
                cats[cat_model.rsplit("-", 1)[0]] += int(n)
            out.append((_ROOM_INSTANCE.sub("", room_inst), dict(cats)))
    return tuple(out)


@functools.lru_cache(maxsize=1)
def room_inventories() -> dict[str, tuple[tuple[str, int], ...]]:
    """Room type -> ((category, count summed over every scene's rooms of that type), ...), most frequent first."""
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    for room_type, cats in scene_rooms():
        counts[room_type].update(cats)
    return {
        room: tuple(sorted(c.items(), key=lambda kv: (-kv[1], kv[0])))
        for room, c in sorted(counts.items())
    }


@functools.lru_cache(maxsize=1)
def all_rooms_inventory() -> tuple[tuple[str, int], ...]:
    """(category, count over every room of every scene), most frequent first."""
    total: collections.Counter = collections.Counter()
    for inv in room_inventories().values():
        total.update(dict(inv))
    return tuple(sorted(total.items(), key=lambda kv: (-kv[1], kv[0])))


#: Categories of a room's structure (its doors), present in every instance of a room type whose scenes
#: usually have one; models name them ("NAVIGATE_TO door", "OPEN door") though BDDL never lists them.
STRUCTURE_CATEGORIES = ("door",)


#: Hypernyms of a room's shell: walls and partitions, doors, gates and fences, windows, ceilings, roofs. They
#: are parts of the building, not furniture standing in the room (and so not ``ontop`` its floor).
ROOM_SHELL_SYNSETS = ("partition.n.01", "barrier.n.01", "window.n.01", "ceiling.n.01", "roof.n.01")


def is_room_shell(synset: str) -> bool:
    """``synset`` is part of a room's shell (:data:`ROOM_SHELL_SYNSETS` or below it in the taxonomy)."""
    return any(is_a(synset, h) for h in ROOM_SHELL_SYNSETS)


@functools.lru_cache(maxsize=None)
def structure_of_room(room_type: str) -> tuple[tuple[str, str], ...]:
    """(category, synset) of :data:`STRUCTURE_CATEGORIES` found in at least half of the rooms of
    ``room_type`` across bddl's scenes (``combined_room_object_list.json``): the doors OmniGibson's house
    scene would contain around the activity."""
    rooms = [cats for rt, cats in scene_rooms() if rt == room_type]
    c2s = category_to_synset()
    return tuple((cat, c2s[cat]) for cat in STRUCTURE_CATEGORIES
                 if cat in c2s and rooms and 2 * sum(cat in r for r in rooms) >= len(rooms))


@functools.lru_cache(maxsize=None)
def distractor_candidates(room_type: str | None) -> tuple[tuple[str, str], ...]:
    """Movable, non-substance (category, synset) pairs seen in rooms of ``room_type`` (``None``: any room),
    most frequent first, one per synset."""
    c2s = category_to_synset()
    out, seen = [], set()
    inventory = all_rooms_inventory() if room_type is None else room_inventories().get(room_type, ())
    for cat, _ in inventory:
        syn = c2s.get(cat)
        if syn is None or syn in seen or is_scene_object(syn) or is_substance(syn):
            continue
        seen.add(syn)
        out.append((cat, syn))
    return tuple(out)


# ---------------------------------------------------------------------------------------------- particles
#: A particle modifier's requirement for one system, read from bddl's ``particleRemover`` /
#: ``particleSource`` ability parameters: ``toggled`` (the modifier must be toggled on) and ``saturated``
#: (the modifier must be saturated with one of these systems; empty: no such condition).
@functools.lru_cache(maxsize=None)
def _ability_params(synset: str, ability: str) -> tuple[dict, ...]:
    """The parameter dicts of ``ability`` on ``synset``: its own, else (for a non-leaf synset, which
    OmniGibson instantiates as one of its leaf categories) those of every descendant that has them."""
    t = taxonomy()
    if not t.is_valid_synset(synset):
        return ()
    g = t.taxonomy
    own = g.nodes[synset]["abilities"].get(ability)
    if own is None:
        return ()
    if "conditions" in own:
        return (own,)
    return tuple(g.nodes[d]["abilities"][ability] for d in sorted(t.get_descendants(synset))
                 if "conditions" in g.nodes[d]["abilities"].get(ability, {}))


def _substance_kind(system: str) -> str:
    ab = abilities(system)
    return ("default_fluid_conditions" if "liquid" in ab else
            "default_non_fluid_conditions" if "physicalSubstance" in ab else "default_visual_conditions")


def _requirement(conds) -> tuple[bool, frozenset[str]] | None:
    """bddl condition list -> (needs toggled on, saturated-with alternatives); None when the list is None
    ("never"). bddl writes the annotation "saturated with A or B" as one ``["saturated", X]`` entry per
    alternative (its ``parse_conditions_entry`` splits on " or "), so the saturated entries are alternatives;
    OmniGibson's ``check_conditions_for_system`` ANDs every entry, which would require a tool saturated with
    all eleven cleaners at once to remove a stain. We follow the annotation (see docs/architecture.md, known limitations)."""
    if conds is None:
        return None
    toggled = any(k == "toggled_on" and bool(v) for k, v in conds)
    sat = frozenset(v for k, v in conds if k == "saturated")
    return toggled, sat


@functools.lru_cache(maxsize=None)
def remover_requirement(tool: str, system: str) -> tuple[bool, frozenset[str]] | None:
    """What ``tool`` (a ``particleRemover``) needs to remove ``system`` (WIPE, SOAK_*): (toggled on,
    saturated-with alternatives), or None if it cannot remove it at all. Systems the tool does not list use
    its default for the system's kind (liquid / physical / visual substance), as OmniGibson does. For a
    non-leaf synset every leaf category must support the system (toggle and saturation needs are merged)."""
    params = _ability_params(tool, "particleRemover")
    if not params:
        return None
    reqs = []
    for p in params:
        conds = p["conditions"][system] if system in p["conditions"] else p.get(_substance_kind(system))
        r = _requirement(conds)
        if r is None:
            return None
        reqs.append(r)
    toggled = any(t for t, _ in reqs)
    sats = [s for _, s in reqs if s]
    sat = frozenset.intersection(*sats) if sats else frozenset()
    if sats and not sat:
        return None          # the leaves need disjoint saturations: no single tool state serves them all
    return toggled, sat


@functools.lru_cache(maxsize=None)
def source_requirement(source: str, system: str, ability: str = "particleSource") -> tuple[bool, frozenset[str]] | None:
    """What ``source`` (a ``particleSource``, e.g. a sink) needs to produce ``system`` (SOAK_UNDER), or None
    if it never produces it. ``ability="particleApplier"``: the same for an applier (a salt shaker, a
    sprayer), which applies the system to what it is pointed at."""
    params = _ability_params(source, ability)
    reqs = [_requirement(p["conditions"][system]) for p in params if system in p["conditions"]]
    if not params or len(reqs) < len(params) or any(r is None for r in reqs):
        return None
    return any(t for t, _ in reqs), frozenset()


def is_leaf(synset: str) -> bool:
    """``synset`` is a leaf of bddl's taxonomy (no descendants; the synsets OmniGibson's categories belong to)."""
    t = taxonomy()
    return not t.is_valid_synset(synset) or not list(t.taxonomy.successors(synset))


def removes_with(tool: str, system: str, held) -> bool:
    """``tool`` removes ``system`` freely or once saturated with one of the systems ``held`` (synsets, or what
    they descend from: :func:`remover_requirement`'s alternatives)."""
    r = remover_requirement(tool, system)
    return r is not None and (not r[1] or any(is_a(h, alt) for h in held for alt in r[1]))


@functools.lru_cache(maxsize=None)
def leaf_removers(synset: str, system: str, held: frozenset[str]) -> tuple[str, ...]:
    """The leaf synsets below ``synset`` (sorted) that remove ``system`` with what ``held`` offers
    (:func:`removes_with`): the categories BEHAVIOR's sampler may instantiate a non-leaf synset as, that
    would do it. Empty for a leaf synset."""
    t = taxonomy()
    if is_leaf(synset):
        return ()
    return tuple(d for d in sorted(t.get_descendants(synset)) if is_leaf(d) and removes_with(d, system, held))
