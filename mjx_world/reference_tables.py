"""The reference world's tables: predicate slots, and what each effect of the primitive x profile table does
(:data:`EFFECTS`: its own reading of ``mjx_world.profiles.EFFECTS``). Internal to :mod:`mjx_world.reference`."""
from __future__ import annotations

from mjx_world import profiles
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.primitives import NEXTTO_DX, ONTOP_DZ

_INSIDE, _ONTOP, _NEXTTO, _UNDER, _TOUCHING = (BINARY_SLOT[p] for p in ("inside", "ontop", "nextto", "under",
                                                                        "touching"))
_COVERED, _SATURATED = BINARY_SLOT["covered"], BINARY_SLOT["saturated"]
_CONTAINS, _FILLED, _INSOURCE = BINARY_SLOT["contains"], BINARY_SLOT["filled"], BINARY_SLOT["insource"]
_OPEN, _CLOSED, _TOGGLED, _SLICED = (UNARY_SLOT[p] for p in ("open", "closed", "toggled_on", "sliced"))
_HOT, _COOKED, _FROZEN = (UNARY_SLOT[p] for p in ("hot", "cooked", "frozen"))
_FOLDED, _UNFOLDED = UNARY_SLOT["folded"], UNARY_SLOT["unfolded"]
_FUTURE, _REAL = UNARY_SLOT["future"], UNARY_SLOT["real"]
_ON_FIRE = UNARY_SLOT["on_fire"]
#: an object's support relations (cleared when it is picked up or placed elsewhere); nextto/touching are
#: symmetric, so they are also cleared where the object is the second argument
_OVERLAID, _ATTACHED, _DRAPED = (BINARY_SLOT[p] for p in ("overlaid", "attached", "draped"))
_SUPPORT = (_INSIDE, _ONTOP, _NEXTTO, _UNDER, _TOUCHING, _OVERLAID, _ATTACHED, _DRAPED)
_SYMMETRIC = (_NEXTTO, _TOUCHING)

#: placement effect -> (relation slot, position offset from the support, flat: at floor level and also ontop
#: the floor of the support's room)
_PLACEMENT = {
    "ontop": (_ONTOP, (0.0, 0.0, ONTOP_DZ), False),
    "ontop_in": (_ONTOP, (0.0, 0.0, ONTOP_DZ), False),     # ontop, and inside what the target is inside
    "inside": (_INSIDE, (0.0, 0.0, 0.0), False),
    "nextto": (_NEXTTO, (NEXTTO_DX, 0.0, 0.0), True),
    "under": (_UNDER, (0.0, 0.0, 0.0), True),
    "attached": (_ATTACHED, (0.0, 0.0, 0.0), False),
    "beside": (_NEXTTO, (NEXTTO_DX, 0.0, 0.0), False),    # flat only where the target stands on nothing
}
#: effect name (profiles.EFFECTS) -> (navigate first, navigation records agent_near, operation, operand)
_EFFECTS: dict[str, tuple[bool, bool, str, object]] = {
    "none": (False, False, "none", None),
    "navigate": (True, True, "none", None),
    "grasp": (True, False, "grasp", False),              # operand: contents come along
    "grasp_carry": (True, True, "grasp", True),
    "release": (False, False, "release", None),
    "release_if_held": (False, False, "release", None),
    "place_ontop": (False, False, "place", ("ontop", False)),   # operand: (relation, contents come along)
    "place_ontop_nav": (True, True, "place", ("ontop_in", True)),
    "place_inside": (False, False, "place", ("inside", False)),
    "place_inside_nav": (True, True, "place", ("inside", True)),
    "place_nextto": (False, False, "place", ("nextto", False)),
    "place_nextto_nav": (True, True, "place", ("nextto", True)),
    "place_beside_nav": (True, True, "place", ("beside", True)),
    "place_under_nav": (True, True, "place", ("under", True)),
    "place_near_heat": (False, False, "place", ("ontop", False)),
    "open": (False, False, "unary", (_OPEN, True)),
    "close": (False, False, "unary", (_OPEN, False)),
    "toggle_on": (False, False, "unary", (_TOGGLED, True)),
    "toggle_off": (False, False, "unary", (_TOGGLED, False)),
    "cut": (False, False, "unary", (_SLICED, True)),
    "wipe": (False, False, "wipe", None),
    "soak_under": (False, False, "soak", None),
    "soak_inside": (False, False, "soak", None),
    "pour": (False, False, "pour", None),
    "fold": (False, False, "unary", (_FOLDED, True)),
    "unfold": (False, False, "unary", (_UNFOLDED, True)),
    "attach_nav": (True, True, "place", ("attached", True)),
    "flip": (False, False, "flip", None),
}
#: a unary effect on one of these slots sets the other to the opposite value
_OPPOSITE = {_OPEN: _CLOSED, _FOLDED: _UNFOLDED, _UNFOLDED: _FOLDED}
assert set(_EFFECTS) == set(profiles.EFFECTS), "reference world: an effect of profiles.EFFECTS is not implemented"
