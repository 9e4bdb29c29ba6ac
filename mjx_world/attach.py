"""Attachment: what ATTACH, HANG and SCREW (``strict``) may join, from bddl's abilities and taxonomy.

bddl has one predicate for all three, ``attached`` (OmniGibson's AttachedTo state), and one ability,
``attachable``, which bddl gives to both sides of every ``attached`` literal of its activities (a hanger and a
wardrobe, a bulb and a lamp, a wreath and a wall nail). The three primitives differ in what a roboticist
needs for them, which bddl's taxonomy says:

* ATTACH: the held object and the target are both ``attachable`` (a webcam on a monitor, a label on a plate).
* HANG: as ATTACH, and the target is something to hang from: a fixture (furniture, a wall nail, a wardrobe's
  rail: bddl fixed objects) or a hook, nail, rod, pole or rack (:data:`HOOK_SYNSETS`).
* SCREW: as ATTACH, and the held object is a part that screws on or in: a bulb, a lid or cap, a lens, a screw
  (:data:`SCREW_SYNSETS`).

The effect is the same for all three (``profiles.EFFECTS["attach_nav"]``): the agent goes to the target, the
held object is released attached to it, touching it, with no other support (it hangs, it is screwed in), its
contents with it. GRASP detaches it again (``attached`` is a support relation). The masks are static per-task
data (``primitives.WorldStatics.hook`` / ``screwable``).
"""
from __future__ import annotations

import numpy as np

from mjx_world import knowledge

#: Taxonomy roots of what one hangs things from (besides fixtures): bddl 3.6 synsets.
HOOK_SYNSETS = ("hook.n.05", "nail.n.02", "rod.n.01", "pole.n.01", "rack.n.01", "rack.n.05")
#: Taxonomy roots of parts that are screwed on or in.
SCREW_SYNSETS = ("bulb.n.01", "light_bulb.n.01", "lid.n.02", "top.n.09", "cap.n.01", "cap.n.02", "lens.n.01",
                 "screw.n.04")


def _base(synset: str) -> str:
    """The object synset without bddl's state prefixes (``broken__light_bulb.n.01`` -> ``light_bulb.n.01``)."""
    return synset.split("__")[-1]


def _is_any(synset: str, roots: tuple[str, ...]) -> bool:
    for s in dict.fromkeys((synset, _base(synset))):
        if s and knowledge.is_valid_synset(s) and any(knowledge.is_a(s, r) for r in roots):
            return True
    return False


def masks(synsets, capacity: int) -> tuple[np.ndarray, np.ndarray]:
    """(hook, screwable) bool[capacity]: which slots are hooks / rods / racks to hang from (taxonomy only; the
    HANG check adds fixtures) and which are parts that screw on."""
    hook, screw = np.zeros(capacity, bool), np.zeros(capacity, bool)
    for i, s in enumerate(list(synsets)[:capacity]):
        if s:
            hook[i] = _is_any(s, HOOK_SYNSETS)
            screw[i] = _is_any(s, SCREW_SYNSETS)
    return hook, screw
