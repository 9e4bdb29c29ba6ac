"""``load_task``: bddl's parse of a problem file into a :class:`TaskSpec` (slot layout, per-slot knowledge,
the generator's init choices), cached."""
from __future__ import annotations

import contextlib
import functools
import sys
import types

import numpy as np
from bddl.activity import Conditions

from mjx_world import knowledge

from .literals import freeze, goal_of, init_literals, removed_systems, rooms_of_init
from .objects import (ability_masks, aliases, choose_category, distractor_rooms, expand_objects,
                      instantiate_removers, pad8, pick_distractors, scene_structure)
from .spec import AGENT_SYNSET, DEFAULT_DISTRACTORS, DEFAULT_WILDCARD, FREE_UNARY_ABILITY, InitChoice, TaskSpec


def _transitions():
    from mjx_world import transitions   # imports bddl's recipe files; only tasks with future objects need it
    return transitions


def _options(options: tuple[str, ...], leaf: str | None) -> tuple[str, ...]:
    """The categories a slot may be realised by: every option, or for a slot instantiated as a leaf synset
    (``TaskSpec.instantiated``) the options of that leaf's categories."""
    if leaf is None:
        return options
    own = set(knowledge.taxonomy().get_categories(leaf))
    return tuple(c for c in options if c in own)


@functools.lru_cache(maxsize=None)
def _conditions(activity: str, problem: int) -> Conditions:
    """bddl's parse of the problem; bddl's parser prints warnings to stdout, which go to stderr here."""
    with contextlib.redirect_stdout(sys.stderr):
        return Conditions(activity, problem, "omnigibson")


def load_task(activity: str, problem: int = 0, *, n_distractors: int = DEFAULT_DISTRACTORS,
              n_wildcard: int = DEFAULT_WILDCARD) -> TaskSpec:
    """Load ``activity``'s ``problem{problem}.bddl`` from the bddl package into a :class:`TaskSpec` (cached:
    equal arguments give the same object).

    ``n_wildcard``: slots a wildcard instance ``X_*`` expands to (OmniGibson binds it to every remaining scene
    object of the synset in its room; the thesis' scenes had 1-26). Raises whatever bddl raises for a
    missing/malformed file; representational gaps (predicates the world does not store, ...) do not raise but
    set ``supported=False`` with ``unsupported_reasons``.
    """
    return _load(activity, int(problem), int(n_distractors), int(n_wildcard))


@functools.lru_cache(maxsize=None)
def _load(activity: str, problem: int, n_distractors: int, n_wildcard: int) -> TaskSpec:
    conds = _conditions(activity, problem)
    reasons: list[str] = []
    rooms, inroom_of = rooms_of_init(conds.parsed_initial_conditions)
    names, syns, optional, wildcards = expand_objects(conds.parsed_objects, n_wildcard)
    n_task = len(names)
    distractors = pick_distractors(set(syns), rooms, n_distractors)
    if len(distractors) < n_distractors:
        reasons.append(f"distractors: only {len(distractors)} of {n_distractors} found")
    names += [f"{syn}_1" for _, syn, _ in distractors]
    syns += [syn for _, syn, _ in distractors]
    optional += [False] * len(distractors)
    structure = scene_structure(set(syns), rooms)
    n_extra = len(names)
    names += [f"{syn}_{k + 1}" for k, (_, syn, _) in enumerate(structure)]
    syns += [syn for _, syn, _ in structure]
    optional += [False] * len(structure)
    structure_slots = set(range(n_extra, len(names)))
    # hidden intermediates of chained recipes (mjx_world.transitions): future slots no prompt lists
    raw_init = list(conds.parsed_initial_conditions)
    task_syn_of = dict(zip(names[:n_task], syns[:n_task]))
    future_syns = tuple(dict.fromkeys(task_syn_of[x[1]] for x in raw_init if x[0] == "future" and x[1] in task_syn_of))
    counted = _transitions().hidden_slots(syns[:n_task], future_syns) if future_syns else ()
    hidden = [h for h, n in counted for _ in range(n)]
    n_shown = len(names)
    names += [f"{h}_{k + 1}" for h, n in counted for k in range(n)]
    syns += list(hidden)
    optional += [False] * len(hidden)
    raw_init += [["future", n] for n in names[n_shown:]]
    n_objects = len(names)
    capacity = pad8(n_objects)
    names_p = tuple(names) + ("",) * (capacity - n_objects)
    syns_p = tuple(syns) + ("",) * (capacity - n_objects)
    name_to_slot = {n: i for i, n in enumerate(names)}

    # --- per-slot knowledge
    wildcard_of = {s: w for w, slots in wildcards.items() for s in slots}
    room_types_of = [inroom_of.get(wildcard_of.get(i, n), rooms) for i, n in enumerate(names[:n_task])]
    room_types_of += [[rooms[r]] for _, _, r in distractors]
    room_types_of += [[rooms[r]] for _, _, r in structure]
    room_types_of += [rooms for _ in hidden]
    cat_opts = tuple(knowledge.categories(s) or ((knowledge.generic_name(s),) if s else ()) for s in syns_p)
    cats = tuple(choose_category(cat_opts[i], room_types_of[i]) if i < n_objects else ""
                 for i in range(capacity))
    goal_reasons: list[str] = []
    goal, conjuncts, terms = goal_of(conds.parsed_goal_conditions, name_to_slot, set(syns[:n_task]), goal_reasons)
    # a non-leaf slot instantiated as a leaf category for a particleRemover the goal needs (objects.instantiate_removers)
    leaf_of = instantiate_removers(syns_p, n_task, removed_systems(goal, syns_p), cat_opts, room_types_of)
    cats = tuple(leaf_of[i][1] if i in leaf_of else c for i, c in enumerate(cats))
    instantiated = types.MappingProxyType({i: leaf for i, (leaf, _) in leaf_of.items()})
    generic = tuple(knowledge.generic_name(s) if s else "" for s in syns_p)
    in_room = {i for i, n in enumerate(names[:n_task]) if wildcard_of.get(i, n) in inroom_of}
    # a sceneObject (bddl: furniture a scene can hold) is fixed unless the activity itself places it with
    # ontop / inside / under / nextto / attached instead of binding it to a room: such an object is one the
    # activity's sampler imports and the goal may move (carrying_out_garden_furniture's lawn chairs;
    # remove_a_wall_mirror's mirror, attached to its wall nail: OmniGibson's AttachedTo is a breakable joint,
    # 1,000 N / 1,000 N m by default, so pulling the mirror off detaches it)
    placed = {name_to_slot[x[1]] for x in raw_init if x[0] in ("ontop", "inside", "under", "nextto", "attached")
              and x[1] in name_to_slot and name_to_slot[x[1]] < n_task}
    is_fixed = np.array([bool(s) and s != AGENT_SYNSET and ((knowledge.is_scene_object(s) and i not in placed)
                                                                  or i in in_room or i in structure_slots)
                         for i, s in enumerate(syns_p)], bool)
    is_distractor = np.zeros(capacity, bool)
    is_distractor[n_task:n_extra] = True
    optional_a = np.zeros(capacity, bool)
    optional_a[:n_objects] = optional
    default_present = np.zeros(capacity, bool)
    default_present[:n_task] = ~optional_a[:n_task]
    default_present[sorted(structure_slots)] = True
    abilities = ability_masks(syns_p, instantiated)

    init, fixed_unary = init_literals(raw_init, name_to_slot, wildcards, rooms, reasons)
    choices = [InitChoice("wildcard", slots, rooms=tuple(rooms.index(r) for r in inroom_of.get(w, ())), detail=w)
               for w, slots in wildcards.items()]
    choices += [InitChoice("unary_free", (i,), pred=pred)
                for pred, ability in FREE_UNARY_ABILITY.items()
                for i in range(n_shown) if abilities[ability][i] and (pred, i) not in fixed_unary]
    choices += [InitChoice("category", (i,), detail=cats[i], options=_options(cat_opts[i], instantiated.get(i)))
                for i in range(n_task) if len(cat_opts[i]) > 1]
    choices += [InitChoice("distractor", (n_task + k,), rooms=distractor_rooms(cat, r, rooms), detail=cats[n_task + k])
                for k, (cat, _, r) in enumerate(distractors)]
    choices += [InitChoice("structure", (n_extra + k,), rooms=(r,), detail=cat) for k, (cat, _, r) in enumerate(structure)]
    choices += [InitChoice("hidden", (n_shown + k,), detail=h) for k, h in enumerate(hidden)]

    reasons += goal_reasons
    reasons = list(dict.fromkeys(reasons))
    blocking = [r for r in reasons if not r.startswith("distractors:")]
    return TaskSpec(
        activity=activity, problem=problem, n_distractors=n_distractors, n_wildcard=n_wildcard,
        object_names=names_p, synsets=syns_p, categories=cats, category_options=cat_opts,
        generic_names=generic, capacity=capacity, n_objects=n_objects,
        is_agent=np.array([s == AGENT_SYNSET for s in syns_p], bool), is_fixed=is_fixed,
        is_substance=np.array([bool(s) and knowledge.is_substance(s) for s in syns_p], bool),
        is_distractor=is_distractor, optional=optional_a, default_present=default_present,
        abilities=abilities, rooms=tuple(rooms), init=tuple(init), init_choices=tuple(choices),
        goal=goal, goal_conjuncts=conjuncts, goal_raw=freeze(conds.parsed_goal_conditions),
        goal_terms=terms, wildcards=wildcards,
        aliases=aliases(names_p[:n_objects], cats[:n_objects], generic[:n_objects]), instantiated=instantiated,
        supported=not blocking, unsupported_reasons=tuple(reasons),
    )
