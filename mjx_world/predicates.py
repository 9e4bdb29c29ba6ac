"""The BDDL predicates the symbolic world stores, with their array slots.

Binary predicates live in ``WorldState.binary[slot, a, b]`` ("a <pred> b"), unary ones in
``WorldState.unary[slot, a]``. ``inroom`` is stored as ``WorldState.room[a]`` (a room index).
"""

BINARY = (
    "inside", "ontop", "nextto", "under", "touching", "overlaid", "attached", "draped",
    "covered", "filled", "saturated", "contains", "insource",
)
UNARY = (
    "open", "toggled_on", "cooked", "frozen", "hot", "sliced", "diced", "folded", "unfolded",
    "broken", "on_fire", "real", "future", "empty", "closed", "assembled",
)
BINARY_SLOT = {p: i for i, p in enumerate(BINARY)}
UNARY_SLOT = {p: i for i, p in enumerate(UNARY)}
