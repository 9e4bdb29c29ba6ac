"""The symbolic facts the planner reads: a state's :class:`StateView` (numpy arrays in ``WorldState`` layout),
its identity for deduplication, and the goal predicates' groups."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from mjx_world import predicates
from mjx_world.bddl_io import Atom, Const
from mjx_world.profiles import semantics

from . import tables

#: goal predicate -> further primitives that can change it (target = the atom's object)
STATE_PRIMS = {"open": ("OPEN", "CLOSE"), "closed": ("OPEN", "CLOSE"), "toggled_on": ("TOGGLE_ON", "TOGGLE_OFF"),
               "sliced": ("CUT",), "diced": ("CUT",), "covered": ("WIPE", "POUR"),
               "saturated": ("SOAK_UNDER", "SOAK_INSIDE"), "filled": ("POUR", "FLIP"), "contains": ("POUR", "FLIP"),
               "hot": ("PLACE_NEAR_HEATING_ELEMENT",), "cooked": ("PLACE_NEAR_HEATING_ELEMENT",),
               "frozen": (), "folded": ("FOLD", "UNFOLD"), "unfolded": ("FOLD", "UNFOLD")}
NEEDS_HAND_TOOL = frozenset({"CUT", "WIPE", "SOAK_UNDER", "SOAK_INSIDE"})
PARTICLE_PREDS = frozenset({"covered", "saturated", "filled", "contains"})
#: what WIPE / SOAK_UNDER / SOAK_INSIDE change (mjx_world.coverage.PRIMITIVE_EFFECTS)
SURFACE_PREDS = frozenset({"covered", "saturated"})
THERMAL_PREDS = frozenset({"hot", "cooked", "frozen"})
#: binary relations a placement primitive can establish (heuristic cost: grasp + place)
PLACEMENT = frozenset({"inside", "ontop", "nextto", "under", "touching", "overlaid", "draped", "attached"})


@dataclass(frozen=True)
class StateView:
    """The symbolic facts the heuristic reads (numpy arrays in ``WorldState`` layout)."""

    binary: np.ndarray   # bool[NB, O, O]
    unary: np.ndarray    # bool[NU, O]
    present: np.ndarray  # bool[O]
    held: int            # slot in hand, -1 if empty
    closed: np.ndarray | None = None  # bool[O] closed openables, where placing inside needs them open (strict)
    carry: bool = True   # a grasped container takes its contents along (the profile's GRASP effect)
    pending: frozenset[int] | None = None  # objects that still have to move (:func:`pending`); None: not yet known
    movers: frozenset[int] | None = None   # objects a positive placement goal still moves (heuristic.movers)
    refined: bool = True  # particle atoms cost their tool / holder detours (else one action each)
    flip: bool = False    # FLIP sheds physical non-liquid systems (the profile implements it: ``strict``)
    wipes_self: bool = True  # a held tool may WIPE itself (omnigibson's _wipe does not check; strict fails it)
    # the heuristic's per-view cache (a rule's cost, shared by its outputs); never part of the facts
    memo: dict = field(default_factory=dict, compare=False, hash=False, repr=False)


def slot_of(term, env: dict) -> int:
    return term.slot if isinstance(term, Const) else env[term.name]


def atom_holds(atom: Atom, env: dict, view: StateView) -> bool:
    slots = [slot_of(a, env) for a in atom.args]
    if atom.pred in predicates.BINARY_SLOT and len(slots) == 2:
        return bool(view.binary[predicates.BINARY_SLOT[atom.pred], slots[0], slots[1]])
    if atom.pred in predicates.UNARY_SLOT and len(slots) == 1:
        return bool(view.unary[predicates.UNARY_SLOT[atom.pred], slots[0]])
    return False


def domain(task, synset: str, view: StateView) -> list[int]:
    """The present slots a quantifier over ``synset`` ranges over in ``view``."""
    return np.flatnonzero(tables.domain_mask(task, synset) & view.present).tolist()


def as_view(state, openable: np.ndarray | None = None, carry: bool = True, refined: bool = True,
            flip: bool = False, wipes_self: bool = True) -> StateView:
    """The heuristic's view of ``state``; ``openable`` (bool[O], given where placing inside needs an open
    container) makes a closed destination cost one OPEN more, so the search opens before it fills; ``carry``:
    whether a grasp takes the contents along (else filling a container that must still move is wasted)."""
    unary = np.asarray(state.unary, bool)
    closed = None if openable is None else openable & ~unary[predicates.UNARY_SLOT["open"]]
    return StateView(binary=np.asarray(state.binary, bool), unary=unary,
                     present=np.asarray(state.present, bool), held=int(state.held), closed=closed, carry=carry,
                     refined=refined, flip=flip, wipes_self=wipes_self)


def flip_sheds(profile: str) -> bool:
    """Under ``profile``, FLIP is implemented (it empties its target and sheds what lies on it)."""
    return semantics(profile, "FLIP").effect == "flip"


def tool_wipes_itself(profile: str) -> bool:
    """Under ``profile``, WIPE with the held tool aimed at that tool itself passes (no ``tool_not_target``)."""
    return not any(c == "tool_not_target" for c, _f in semantics(profile, "WIPE").checks)


def grasp_carries(profile: str) -> bool:
    """Under ``profile``, GRASP takes a container's contents along (``mjx_world.profiles``: ``grasp_carry``)."""
    return semantics(profile, "GRASP").effect == "grasp_carry"


def state_key(state, clock: bool = True) -> bytes:
    """Symbolic identity of a state: relations, presence, the ambient clock (how long a hot / frozen state
    lasts, :mod:`mjx_world.ambient`: waiting for a cake to cool is progress; left out with ``clock`` False,
    where nothing the goal or a rule reads depends on it: :func:`bench.planner.tables.clock_matters`), hand
    and last navigation target (poses ignored)."""
    parts = [np.packbits(np.asarray(state.binary, bool)).tobytes(),
             np.packbits(np.asarray(state.unary, bool)).tobytes(),
             np.packbits(np.asarray(state.present, bool)).tobytes()]
    if clock:
        parts.append(np.asarray(state.clock, np.uint8).tobytes())
    parts.append(np.asarray([int(state.held), int(state.agent_near)], np.int32).tobytes())
    return b"".join(parts)


_HOLD_SLOTS = [predicates.BINARY_SLOT[p] for p in ("contains", "filled", "insource")]


def holdings_of(view: StateView) -> np.ndarray:
    """:func:`holdings` of a view."""
    return view.binary[_HOLD_SLOTS].any(axis=0)


def holdings(state) -> np.ndarray:
    """bool[holder, system]: what each object contains, is filled with or is a source of in ``state``."""
    return np.asarray(state.binary, bool)[_HOLD_SLOTS].any(axis=0)

