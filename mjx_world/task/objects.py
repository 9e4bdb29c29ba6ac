"""The task's object slots: BDDL instances and wildcards, distractors and scene structure from the room
inventories, each slot's category, its ability masks and the names a model might write for it."""
from __future__ import annotations

import re
from typing import Mapping

import numpy as np

from mjx_world import knowledge


_INSTANCE = re.compile(r"^(?P<synset>.+)_(?P<num>\d+|\*)$")


def pad8(n: int) -> int:
    return max(8, -(-n // 8) * 8)


def instance_number(name: str) -> int | None:
    m = _INSTANCE.match(name)
    if m and m.group("num") != "*":
        return int(m.group("num"))
    return None


def choose_category(options: tuple[str, ...], room_types: list[str]) -> str:
    """Among a synset's categories pick the one most frequent in its rooms' inventories (then overall)."""
    if len(options) <= 1:
        return options[0] if options else ""
    inv = knowledge.room_inventories()

    def score(cat: str) -> tuple:
        in_room = sum(dict(inv.get(r, ())).get(cat, 0) for r in room_types)
        overall = sum(dict(v).get(cat, 0) for v in inv.values())
        return (in_room, overall)

    return max(options, key=lambda c: (score(c), -options.index(c)))


def instantiate_removers(syns, n_task: int, removed, cat_opts, room_types_of) -> dict[int, tuple[str, str]]:
    """Slot -> (leaf synset, category): the task slots of a non-leaf synset that the world instantiates as one
    of its leaf categories, to give them the ``particleRemover`` ability their taxonomy node lacks.

    bddl annotates abilities per synset; OmniGibson's sampler imports a non-leaf synset as one of its leaf
    categories (``BDDLSampler._import_sampleable_objects``: a shuffled subtree category), whose model carries
    that category's synset's abilities. The world gives a slot its own node's abilities (the default category
    :func:`choose_category` picks is a name, not a source of abilities) except here, where the goal needs it:
    for each system ``removed`` (the goal says it must stop covering something) that no object of the
    activity removes by its own node's particleRemover (:func:`knowledge.removes_with`, saturated with one of
    the activity's systems where it needs that), every activity slot of a non-leaf synset without the ability
    whose leaves include some that remove it (:func:`knowledge.leaf_removers`) is instantiated as the
    category :func:`choose_category` picks among those leaves' categories (the synset's own category order).
    It takes that leaf's particleRemover with its parameters; its other abilities stay its node's. No
    distractor or scene structure, and no activity where an object already removes the system, is changed."""
    held = frozenset(s for s in syns[:n_task] if s and knowledge.is_substance(s))
    objs = [s for s in dict.fromkeys(syns[:n_task]) if s and not knowledge.is_substance(s)]
    tax = knowledge.taxonomy()
    out: dict[int, tuple[str, str]] = {}
    for system in removed:
        if not knowledge.is_substance(system) or any(knowledge.removes_with(o, system, held) for o in objs) \
                or any(knowledge.removes_with(leaf, system, held) for leaf, _ in out.values()):
            continue
        for i, s in enumerate(syns[:n_task]):
            if not s or i in out or knowledge.is_substance(s) or "particleRemover" in knowledge.abilities(s):
                continue
            leaves = knowledge.leaf_removers(s, system, held)
            options = tuple(c for c in cat_opts[i] if tax.get_synset_from_category(c) in leaves)
            if options:
                cat = choose_category(options, room_types_of[i])
                out[i] = (tax.get_synset_from_category(cat), cat)
    return out


def expand_objects(parsed_objects: Mapping[str, list[str]], n_wildcard: int):
    """:objects -> (names, synsets, optional, wildcards) with each ``X_*`` expanded in place to
    ``n_wildcard`` slots numbered after the synset's highest explicit instance (as OmniGibson names them)."""
    names: list[str] = []
    syns: list[str] = []
    optional: list[bool] = []
    wildcards: dict[str, tuple[int, ...]] = {}
    for synset, insts in parsed_objects.items():
        next_num = max((n for n in map(instance_number, insts) if n is not None), default=0) + 1
        for inst in dict.fromkeys(insts):   # a repeated instance is one object (bddl's scope is a dict)
            if not inst.endswith("_*"):
                names.append(inst)
                syns.append(synset)
                optional.append(False)
                continue
            wildcards[inst] = tuple(range(len(names), len(names) + n_wildcard))
            for k in range(n_wildcard):
                names.append(f"{synset}_{next_num + k}")
                syns.append(synset)
                optional.append(k > 0)
            next_num += n_wildcard
    return names, syns, optional, wildcards


def scene_structure(task_syns: set[str], rooms: list[str]) -> list[tuple[str, str, int]]:
    """(category, synset, room index) of each room's structure (a door, :func:`knowledge.structure_of_room`),
    unless the activity lists that synset itself. They are not BDDL objects: marked like distractors, but
    always present and fixed in their room."""
    return [(cat, syn, ri) for ri, room in enumerate(rooms) for cat, syn in knowledge.structure_of_room(room)
            if syn not in task_syns]


def pick_distractors(task_syns: set[str], rooms: list[str], n: int) -> list[tuple[str, str, int]]:
    """``n`` (category, synset, room index): movable objects from bddl's room lists of the activity's rooms,
    round-robin over the rooms, most frequent first; rooms with too few fall back to all rooms' lists."""
    out: list[tuple[str, str, int]] = []
    if not rooms:
        return out
    taken = set(task_syns)
    queues = {r: list(knowledge.distractor_candidates(r)) for r in rooms}
    ri = 0
    while len(out) < n and any(queues.values()):
        room = rooms[ri % len(rooms)]
        ri += 1
        while queues[room]:
            cat, syn = queues[room].pop(0)
            if syn not in taken:
                taken.add(syn)
                out.append((cat, syn, rooms.index(room)))
                break
    for cat, syn in knowledge.distractor_candidates(None):
        if len(out) >= n:
            break
        if syn not in taken:
            taken.add(syn)
            out.append((cat, syn, len(out) % len(rooms)))
    return out


def distractor_rooms(category: str, default_room: int, rooms: list[str]) -> tuple[int, ...]:
    """Rooms a distractor may stand in: its default room first, then every other room of the activity whose
    bddl room inventory lists its category (the generator picks one)."""
    inv = knowledge.room_inventories()
    others = [r for r, name in enumerate(rooms)
              if r != default_room and category in dict(inv.get(name, ()))]
    return (default_room, *others)


def ability_masks(syns_p: tuple[str, ...], instantiated: Mapping[int, str] | None = None) -> dict[str, np.ndarray]:
    """ability -> read-only bool[O], for every ability bddl's taxonomy knows; ``instantiated`` (slot -> leaf
    synset, :func:`instantiate_removers`): those slots are particle removers too."""
    slot_abilities = [knowledge.abilities(s) if s else frozenset() for s in syns_p]
    for i in instantiated or {}:
        slot_abilities[i] = slot_abilities[i] | {"particleRemover"}
    out = {}
    for ab in knowledge.all_abilities():
        arr = np.array([ab in a for a in slot_abilities], bool)
        arr.setflags(write=False)
        out[ab] = arr
    return out


def aliases(names, cats, generic) -> dict[str, tuple[int, ...]]:
    """Lower-case names a model might write -> slots: instance ids, ``generic_k``, ``generic``, categories."""
    out: dict[str, list[int]] = {}

    def add(key: str, slot: int) -> None:
        lst = out.setdefault(key.lower(), [])
        if slot not in lst:
            lst.append(slot)

    for i, n in enumerate(names):
        add(n, i)
    for i, n in enumerate(names):
        num = instance_number(n)
        add(generic[i], i)
        if cats[i]:
            add(cats[i], i)
        if num is not None:
            add(f"{generic[i]}_{num}", i)
            if cats[i]:
                add(f"{cats[i]}_{num}", i)
    return {k: tuple(v) for k, v in out.items()}
