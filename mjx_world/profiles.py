"""The world's semantics profiles as ONE table: primitive x profile -> preconditions, effects.

Two profiles (docs/omnigibson-semantics.md):

* ``omnigibson`` reproduces the thesis' recorded pipeline (OmniGibson's symbolic primitives as patched by the
  thesis' bridge): NAVIGATE_TO always succeeds, GRASP auto-navigates and never checks containers, PLACE_*
  release first and PLACE_INSIDE/NEXT_TO succeed whenever something is held, OPEN/CLOSE/TOGGLE fail while
  holding, PLACE_UNDER is an unknown primitive, ghost primitives fail.
* ``strict`` enforces the physical preconditions the pipeline skipped: containers must be open to place in or
  grasp from, the agent must be near what it opens/toggles (GRASP and PLACE_* navigate by themselves, as
  upstream OmniGibson's do), contents move with their container, fixed objects cannot be grasped. It also
  implements the PAL v1 primitives the bridge left as ghosts: POUR, FOLD, UNFOLD, ATTACH, HANG, SCREW, PUSH,
  FLIP.

The table is data: both the JAX world (:mod:`mjx_world.primitives`) and the plain-Python reference world
(:mod:`mjx_world.reference`) are driven by it, and :func:`profile_table_markdown` renders it for docs/primitives.md.
There is no per-task entry anywhere.

A row is a :class:`Semantics`: ``checks`` are evaluated in order and the first failing one gives the failure
code (:data:`CHECKS`); its ``on_fail`` says whether the held object was already released when it failed
(OmniGibson's PLACE_* release before positioning). If every check passes, ``effect`` (:data:`EFFECTS`) is
applied, unless action noise fires, in which case ``on_noise`` is applied and the code is ``noise``.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Mapping

from mjx_world import failures as F

PROFILES = ("omnigibson", "strict")

#: check name -> (failure code when it does not hold, what it requires)
CHECKS: dict[str, tuple[int, str]] = {
    "known": (F.UNKNOWN_PRIMITIVE, "the ID is an executable primitive (never true for this row)"),
    "implemented": (F.NOT_IMPLEMENTED, "the executor implements the primitive (never true for this row)"),
    "has_argument": (F.MISSING_ARGUMENT, "an object argument (`obj`) was given"),
    "resolved": (F.OBJECT_UNKNOWN, "the argument names an object of this instance"),
    "holding": (F.HAND_EMPTY, "the hand holds an object"),
    "hand_free_or_same": (F.HAND_FULL, "the hand is empty or holds the target already"),
    "hand_free": (F.HOLDING_BLOCKS_ACTION, "the hand is empty"),
    "openable": (F.NOT_OPENABLE, "the target has an open state (bddl `openable`)"),
    "toggleable": (F.NOT_TOGGLEABLE, "the target has a toggled-on state (bddl `toggleable`)"),
    "graspable": (F.NOT_GRASPABLE, "the target is neither fixed (furniture, floor, room part) nor the agent"),
    "not_in_closed": (F.CONTAINER_CLOSED, "the target is not inside a closed container"),
    "target_open": (F.CONTAINER_CLOSED, "the target container is open (or has no open state)"),
    "near": (F.NOT_REACHABLE, "the agent is near the target (navigated to it)"),
    "target_not_held": (F.PLACEMENT_FAILED, "the (re-targeted) destination is not the held object"),
    "tool_not_target": (F.TARGET_IN_HAND, "the target is not the held tool itself"),
    "tool_slicer": (F.TOOL_REQUIRED, "the held object is a slicer"),
    "tool_remover": (F.TOOL_REQUIRED, "the held object is a particle remover"),
    "sliceable": (F.TARGET_LACKS_ABILITY, "the target is sliceable"),
    "particle_source": (F.TARGET_LACKS_ABILITY, "the target is a particle source"),
    "source_or_applier": (F.TARGET_LACKS_ABILITY, "the target is a particle source or applier (a sprayer the tool "
                                                  "is held in front of)"),
    "fillable": (F.TARGET_LACKS_ABILITY, "the target is fillable"),
    "receptacle": (F.TARGET_LACKS_ABILITY, "the target has an interior (bddl fillable, a container in bddl's "
                                           "taxonomy, or a heat source / sink bddl says acts on what is inside "
                                           "it)"),
    "heat_source": (F.TARGET_LACKS_ABILITY, "the target is a heat source or sink (bddl heatSource / coldSource)"),
    "heat_element": (F.TARGET_LACKS_ABILITY, "it has a heating element to place near (it does not heat only what "
                                             "is inside it, like an oven)"),
    "coverable": (F.TARGET_LACKS_ABILITY, "the target can be covered by particles (not a substance, not the agent)"),
    "has_particles": (F.NO_PARTICLES, "WIPE: some system covers the target; SOAK_UNDER: the source produces (the "
                                      "sprayer sprays) one now; SOAK_INSIDE: the container contains / is filled with one; POUR: the "
                                      "held object contains / is filled with one, or is a source or applier of one"),
    "tool_supports": (F.TOOL_CANNOT_REMOVE, "the held tool can remove one of those systems (bddl particleRemover)"),
    "pour_target": (F.TARGET_LACKS_ABILITY, "POUR: the target is fillable (it receives the systems) or can be "
                                            "covered (they cover it)"),
    "cloth": (F.TARGET_LACKS_ABILITY, "the target is cloth (bddl `cloth`: OmniGibson's Folded / Unfolded states)"),
    "attachable": (F.TARGET_LACKS_ABILITY, "the held object and the target are both bddl `attachable` (the two sides "
                                           "of OmniGibson's AttachedTo)"),
    "hang_support": (F.TARGET_LACKS_ABILITY, "the target is something to hang from: a fixture (bddl fixed: furniture, "
                                             "a wall nail, a wardrobe) or a hook, nail, rod, pole or rack "
                                             "(mjx_world.attach)"),
    "screwable": (F.TOOL_REQUIRED, "the held object is a part that screws on or in: a bulb, lid, cap, lens or "
                                   "screw (mjx_world.attach)"),
    "tool_ready": (F.TOOL_NOT_READY, "...in its current state: toggled on / saturated with a cleaner as bddl "
                                     "requires, and not saturated with that system already"),
}

#: effect name -> what it does to the state
EFFECTS: dict[str, str] = {
    "none": "nothing",
    "navigate": "agent moves next to the target; agent_near = target; the held object moves with the hand",
    "grasp": "auto-navigates (agent_pos only); target in hand; its support relations cleared; contents stay behind",
    "grasp_carry": "auto-navigates (agent_near = target); target in hand; support relations cleared; contents come "
                   "along (and leave the containers the target leaves)",
    "release": "hand empty; the object drops onto (and touches) the floor of the agent's room",
    "release_if_held": "RELEASE with an empty hand is a no-op success, else like release",
    "place_ontop": "release; ontop(held, target) and touching (both ways); cloth also overlaid, a drapeable also "
                   "draped, two attachables also attached; previous support and contact relations cleared",
    "place_ontop_nav": "navigate to target, then place_ontop, and inside what the target is inside (a book put on a "
                       "book in the bookcase is in the bookcase); contents come along",
    "place_inside": "release; inside(held, target); previous support relations cleared",
    "place_inside_nav": "navigate to target, then place_inside; contents come along",
    "place_nextto": "release; nextto(held, target) both ways; ontop (and touching) the floor of the target's room",
    "place_nextto_nav": "navigate to target, then place_nextto; contents come along",
    "place_beside_nav": "navigate to target; release; nextto(held, target) both ways, and where the target "
                        "stands: inside what it is inside, ontop (and touching) what it is on, or ontop (and "
                        "touching) the floor of its room when it stands on nothing; previous support relations "
                        "cleared; contents come along",
    "place_under_nav": "navigate; release; under(held, target); ontop(held, floor of the target's room)",
    "place_near_heat": "release; ontop(held, target) (at its heating element), with place_ontop's contacts",
    "open": "open(target) (no-op if already open)",
    "close": "not open(target) (no-op if already closed)",
    "toggle_on": "toggled_on(target) (no-op if already on)",
    "toggle_off": "not toggled_on(target) (no-op if already off)",
    "cut": "sliced(target); a cutting rule of the task then turns it into its halves / diced system "
           "(mjx_world.transitions)",
    "wipe": "covered(target, s) cleared for every system s the tool removes now",
    "soak_under": "saturated(held, s) for every system s the source produces (or the sprayer sprays) that the "
                  "tool takes up now",
    "soak_inside": "saturated(held, s) for every system s in the container that the tool takes up now",
    "pour": "every system s the held object holds or applies: into a fillable target contains(target, s), and "
            "filled(target, s) if the held object is filled with s or a source of it; and covered(target, s) "
            "(its surface is wet / coated, as OmniGibson's contact-based Covered says); a particle-remover "
            "target soaks up what it takes up now, saturated(target, s) (a watered pot plant: OmniGibson's "
            "ParticleRemover absorbs what touches it); the held object loses "
            "what it merely contains, and what it is filled with unless its bounding box is bigger than the "
            "target's (a full pot fills several jars); what it is a source / applier / insource of it keeps "
            "(mjx_world.quantity; FLIP dumps everything)",
    "fold": "folded(target), not unfolded(target)",
    "unfold": "unfolded(target), not folded(target)",
    "attach_nav": "navigate to target; release; attached(held, target) and touching (both ways), no other support "
                  "(it hangs, it is screwed in); previous support and contact relations cleared; contents come "
                  "along (mjx_world.attach)",
    "flip": "turns the target over: what lies on or in it falls where the target stands (takes over its support "
            "relations, as when a container is lifted out from under it), and the systems it contains / is "
            "filled with spill out (contains / filled cleared), and the physical non-liquid systems covering it "
            "fall off (covered cleared: mjx_world.particles.shedding)",
}


@dataclass(frozen=True)
class Semantics:
    """One cell of the table: how ``primitive`` behaves under ``profile``.

    ``checks``: ((check name, on_fail), ...) in evaluation order; ``on_fail`` is ``"none"`` (state unchanged)
    or ``"release"`` (the held object was already let go). ``retarget_held``: an argument that resolves to the
    held object is replaced by the last NAVIGATE_TO target first (the bridge's rewrite, §b step 4).
    ``on_noise``: effect applied when injected action noise makes the primitive fail.
    """

    checks: tuple[tuple[str, str], ...]
    effect: str
    retarget_held: bool = False
    on_noise: str = "none"
    note: str = ""


def _c(*names: str, release_after: str | None = None) -> tuple[tuple[str, str], ...]:
    """Checks in order; those after ``release_after`` (exclusive) fail with the object already released."""
    out, released = [], False
    for n in names:
        out.append((n, "release" if released else "none"))
        if n == release_after:
            released = True
    return tuple(out)


_OBJ = ("has_argument", "resolved")
# OmniGibson's _wipe / _soak_under / _soak_inside checks, in their order
_PARTICLE_TOOL = ("tool_remover", "tool_supports", "tool_ready")
_WIPE = ("holding", "coverable", "has_particles", *_PARTICLE_TOOL)
_SOAK_UNDER = ("holding", "particle_source", "has_particles", *_PARTICLE_TOOL)
_SOAK_UNDER_STRICT = ("holding", "source_or_applier", "has_particles", *_PARTICLE_TOOL)
_SOAK_INSIDE = ("holding", "fillable", "has_particles", *_PARTICLE_TOOL)


def _strict_tool(checks: tuple[str, ...]) -> tuple[str, ...]:
    """strict: after "holding", the target must not be the tool in hand (OmniGibson's _wipe / _soak_* do not
    check it: a rag could wipe itself)."""
    i = checks.index("holding") + 1
    return (*checks[:i], "tool_not_target", *checks[i:])


_UNKNOWN = Semantics(_c("known"), "none", note="fails when ticked (the thesis' executor parses it, the bridge raises)")
_GHOST = Semantics(_c("implemented"), "none", note="declared in PAL v1 but 'not yet implemented' / unknown to the bridge")

_OG = {
    "NAVIGATE_TO": Semantics(_c(*_OBJ), "navigate", note="the bridge's teleport, never fails when resolved"),
    "GRASP": Semantics(_c(*_OBJ, "hand_free_or_same"), "grasp",
                       note="no-op success on the held object; no container, distance or fixedness check"),
    "RELEASE": Semantics((), "release_if_held", note="never fails"),
    "PLACE_ON_TOP": Semantics(_c(*_OBJ, "holding", "target_not_held", release_after="holding"), "place_ontop",
                              retarget_held=True, on_noise="release", note="releases first; the teleport fallback always succeeds"),
    "PLACE_INSIDE": Semantics(_c(*_OBJ, "holding", "target_not_held", release_after="holding"), "place_inside",
                              retarget_held=True, on_noise="release", note="never checks open or distance"),
    "PLACE_NEXT_TO": Semantics(_c(*_OBJ, "holding", "target_not_held", release_after="holding"), "place_nextto",
                               retarget_held=True, on_noise="release", note="always success when holding"),
    "OPEN": Semantics(_c(*_OBJ, "hand_free", "openable"), "open", note="no navigation, no distance check"),
    "CLOSE": Semantics(_c(*_OBJ, "hand_free", "openable"), "close"),
    "TOGGLE_ON": Semantics(_c(*_OBJ, "hand_free", "toggleable"), "toggle_on"),
    "TOGGLE_OFF": Semantics(_c(*_OBJ, "hand_free", "toggleable"), "toggle_off"),
    "CUT": Semantics(_c(*_OBJ, "holding", "tool_slicer", "sliceable"), "cut"),
    "WIPE": Semantics(_c(*_OBJ, *_WIPE), "wipe", note="OG _wipe: no navigation, no distance check"),
    "SOAK_UNDER": Semantics(_c(*_OBJ, *_SOAK_UNDER), "soak_under"),
    "SOAK_INSIDE": Semantics(_c(*_OBJ, *_SOAK_INSIDE), "soak_inside"),
    "PLACE_NEAR_HEATING_ELEMENT": Semantics(_c(*_OBJ, "holding", "heat_source", "heat_element"), "place_near_heat",
                                            on_noise="release", note="OG: place-with-predicate OnTop near the element"),
    "PLACE_UNDER": _UNKNOWN,
}

_STRICT = {
    "NAVIGATE_TO": Semantics(_c(*_OBJ), "navigate"),
    "GRASP": Semantics(_c(*_OBJ, "hand_free_or_same", "graspable", "not_in_closed"), "grasp_carry",
                       note="navigates by itself; contents come along"),
    "RELEASE": Semantics(_c("holding"), "release", note="upstream OG: cannot release an empty hand"),
    "PLACE_ON_TOP": Semantics(_c(*_OBJ, "holding", "target_not_held"), "place_ontop_nav"),
    "PLACE_INSIDE": Semantics(_c(*_OBJ, "holding", "target_not_held", "receptacle", "target_open", "not_in_closed"),
                              "place_inside_nav", note="into a container, which must be open"),
    "PLACE_NEXT_TO": Semantics(_c(*_OBJ, "holding", "target_not_held", "not_in_closed"), "place_beside_nav",
                               note="beside the target, where it stands (in its container, on its support)"),
    "PLACE_UNDER": Semantics(_c(*_OBJ, "holding", "target_not_held"), "place_under_nav"),
    "OPEN": Semantics(_c(*_OBJ, "hand_free", "openable", "near"), "open", note="must be near"),
    "CLOSE": Semantics(_c(*_OBJ, "hand_free", "openable", "near"), "close", note="must be near"),
    "TOGGLE_ON": Semantics(_c(*_OBJ, "hand_free", "toggleable", "near"), "toggle_on", note="must be near"),
    "TOGGLE_OFF": Semantics(_c(*_OBJ, "hand_free", "toggleable", "near"), "toggle_off", note="must be near"),
    "CUT": Semantics(_c(*_OBJ, "holding", "tool_not_target", "tool_slicer", "sliceable", "near"), "cut"),
    "WIPE": Semantics(_c(*_OBJ, *_strict_tool(_WIPE), "near"), "wipe"),
    "SOAK_UNDER": Semantics(_c(*_OBJ, *_strict_tool(_SOAK_UNDER_STRICT), "near"), "soak_under",
                            note="a running sprayer (atomizer) soaks the tool too"),
    "SOAK_INSIDE": Semantics(_c(*_OBJ, *_strict_tool(_SOAK_INSIDE), "target_open", "near"), "soak_inside",
                             note="an openable container must be open"),
    "PLACE_NEAR_HEATING_ELEMENT": Semantics(_c(*_OBJ, "holding", "heat_source", "heat_element", "near"),
                                            "place_near_heat"),
}

# PAL v1 declares these; the thesis' bridge raises "not yet implemented" for them (docs §a), so the
# ``omnigibson`` profile fails them. ``strict`` evaluates plans as written against the physical model and
# implements those that BEHAVIOR-1K goals need (folded / unfolded, contains / filled / covered by pouring).
GHOST_PRIMITIVES = ("PUSH", "POUR", "FOLD", "UNFOLD", "SCREW", "HANG", "FLIP", "ATTACH")
for _g in GHOST_PRIMITIVES:
    _OG[_g] = _GHOST
    _STRICT[_g] = _GHOST
_STRICT["POUR"] = Semantics(_c(*_OBJ, "holding", "target_not_held", "has_particles", "pour_target", "target_open",
                               "near"), "pour",
                            note="pours / sprays what the held object holds; operating it (tilt, trigger) is part "
                                 "of the action; an openable target must be open")
_STRICT["FOLD"] = Semantics(_c(*_OBJ, "hand_free", "cloth", "near"), "fold", note="both hands, the cloth lies somewhere")
_STRICT["UNFOLD"] = Semantics(_c(*_OBJ, "hand_free", "cloth", "near"), "unfold")
_ATTACH = (*_OBJ, "holding", "target_not_held", "attachable")
_STRICT["ATTACH"] = Semantics(_c(*_ATTACH, "not_in_closed"), "attach_nav", note="joins two bddl attachables")
_STRICT["HANG"] = Semantics(_c(*_ATTACH, "hang_support", "not_in_closed"), "attach_nav",
                            note="onto a fixture, hook, nail, rod, pole or rack")
_STRICT["SCREW"] = Semantics(_c(*_ATTACH, "screwable", "not_in_closed"), "attach_nav",
                             note="a bulb, lid, cap, lens or screw into / onto the target")
_STRICT["PUSH"] = Semantics(_c(*_OBJ, "hand_free", "openable", "near"), "close",
                            note="pushes a door, drawer or lid shut (the only pushed state bddl has)")
_STRICT["FLIP"] = Semantics(_c(*_OBJ, "hand_free", "graspable", "not_in_closed", "near"), "flip",
                            note="turns a movable object over: it is emptied, what lay on it falls off")
#: primitives a profile implements (not a ghost, not unknown)
IMPLEMENTED: dict[str, frozenset[str]] = {}

#: TABLE[profile][primitive name] -> Semantics
TABLE: dict[str, dict[str, Semantics]] = {"omnigibson": _OG, "strict": _STRICT}
IMPLEMENTED.update({p: frozenset(n for n, s in t.items() if s not in (_GHOST, _UNKNOWN)) for p, t in TABLE.items()})
#: Semantics of a leaf id that is no primitive at all (``UNKNOWN_LEAF``), both profiles.
UNKNOWN = _UNKNOWN


@dataclass(frozen=True, eq=False)
class Profile:
    """Everything a semantics profile decides, as data: built once from its name (:meth:`from_name`) at the
    command line and passed on. A Profile equals and hashes as its name, so code and caches keyed on the
    name keep working; :func:`as_profile` accepts either at every public boundary."""

    name: str
    #: bt_compile front-end dialect: the thesis' executor's node set, or BehaviorTree.CPP's
    dialect: str
    #: how a model-written object name becomes a slot (``mjx_world.names``): the bridge's ``_get_object``
    #: order (``omnigibson``) or exact/unique matches only (``strict``)
    name_resolution: str
    #: planner: goal relation -> the placement primitive that establishes it
    place_for: Mapping[str, str]
    #: planner: PLACE_INSIDE needs an open container (the table's ``target_open`` check)
    places_inside_open_only: bool

    @classmethod
    def from_name(cls, name: str) -> "Profile":
        if name not in _BY_NAME:
            raise ValueError(f"unknown profile {name!r}; expected one of {PROFILES}")
        return _BY_NAME[name]

    @property
    def table(self) -> Mapping[str, Semantics]:
        return TABLE[self.name]

    @property
    def implemented(self) -> frozenset[str]:
        return IMPLEMENTED[self.name]

    def semantics(self, primitive: str) -> Semantics:
        """The row for ``primitive``; names outside the table behave as unknown primitives."""
        return self.table.get(primitive, UNKNOWN)

    def __eq__(self, other) -> bool:
        return self.name == (other.name if isinstance(other, Profile) else other)

    def __hash__(self) -> int:
        return hash(self.name)

    def __str__(self) -> str:
        return self.name


_PLACE = {"inside": "PLACE_INSIDE", "ontop": "PLACE_ON_TOP", "nextto": "PLACE_NEXT_TO", "touching": "PLACE_ON_TOP"}
_BY_NAME: dict[str, Profile] = {
    # the bridge has no PLACE_UNDER: "under" goals are reached by placing next to
    "omnigibson": Profile("omnigibson", dialect="thesis_executor", name_resolution="omnigibson",
                          place_for={**_PLACE, "under": "PLACE_NEXT_TO"}, places_inside_open_only=False),
    "strict": Profile("strict", dialect="btcpp", name_resolution="strict",
                      place_for={**_PLACE, "under": "PLACE_UNDER"}, places_inside_open_only=True),
}


def as_profile(profile: "str | Profile") -> Profile:
    """A Profile from a name or a Profile (ValueError for an unknown name)."""
    return profile if isinstance(profile, Profile) else Profile.from_name(profile)


def semantics(profile: "str | Profile", primitive: str) -> Semantics:
    """The row for ``primitive`` under ``profile``; names outside the table behave as unknown primitives."""
    return as_profile(profile).semantics(primitive)


def _fmt(s: Semantics) -> str:
    checks = ", ".join(f"{n}→{F.name(CHECKS[n][0])}" + (" (released)" if r == "release" else "") for n, r in s.checks)
    extra = " · arg=held → last NAVIGATE_TO target" if s.retarget_held else ""
    return f"**pre:** {checks or '—'}<br>**effect:** `{s.effect}`{extra}" + (f"<br>*{s.note}*" if s.note else "")


def profile_table_markdown() -> str:
    """The table as Markdown (one row per primitive, one column per profile) plus check/effect legends."""
    prims = list(dict.fromkeys(list(_OG) + list(_STRICT)))
    lines = ["| primitive | omnigibson | strict |", "|---|---|---|"]
    for p in prims:
        lines.append(f"| {p} | {_fmt(semantics('omnigibson', p))} | {_fmt(semantics('strict', p))} |")
    lines += ["", "| check | fails with | requires |", "|---|---|---|"]
    lines += [f"| {n} | {F.name(c)} | {d} |" for n, (c, d) in CHECKS.items()]
    lines += ["", "| effect | does |", "|---|---|"]
    lines += [f"| {n} | {d} |" for n, d in EFFECTS.items()]
    lines += ["", "| after every primitive (both profiles) | does |", "|---|---|"]
    lines += [f"| {n} | {d} |" for n, d in DYNAMICS.items()]
    return "\n".join(lines) + "\n"


#: What the world does by itself after every executed primitive, in both profiles (the JAX world's
#: ``primitives._after_step`` and the reference world's ``reference_dynamics.Dynamics``), in their order.
DYNAMICS: dict[str, str] = {
    "heat (mjx_world.thermal)": "an active heat source / sink gives what it acts on (in it, or on it / its element; "
                                "directly or through one holder) its temperature: hot, frozen, and cooked once "
                                "reached; away from every source, hot / frozen lapse at room temperature after "
                                "the primitives OmniGibson's 0.02/s decay to 23 °C takes (mjx_world.ambient)",
    "fire (mjx_world.fire)": "only where the goal names on_fire: a flammable object an active source hotter than its "
                             "ignition temperature acts on catches fire, and so does one in or on a burning object "
                             "burning hotter than that (chains of up to 8); never put out",
    "sources (mjx_world.particles)": "a running particle source fills (filled, contains) the fillable objects inside it",
    "washers and dryers (mjx_world.particles)": "a running washer removes the systems washer.json lists from what is "
                                                "in it (with a cleaner it needs) and wets it; a running dryer dries it",
    "recipes (mjx_world.transitions)": "the task's transition rules fire in order: cut objects become their pieces, "
                                       "inputs in a running machine / heated vessel / mixed vessel become outputs",
    "quantity (mjx_world.quantity)": "a container an object was cut in is filled with its diced system when the "
                                     "object's volume is at least 20 % of the container's (bddl's bounding boxes)",
}


DOC_HEADER = """# The primitive × profile table

`omnigibson` reproduces the recorded pipeline (the thesis' executor on OmniGibson's symbolic primitives);
`strict` enforces every physical precondition ([omnigibson-semantics.md](omnigibson-semantics.md) says why
each row is what it is). Generated from `mjx_world/profiles.py`, the single source of truth used by the JAX
world and the reference world: `python -m mjx_world.profiles --doc > docs/primitives.md`
(`tests/test_docs.py` fails when this file is stale). A row's checks run in order; the first that fails
gives the failure code.

"""


def primitives_doc() -> str:
    """docs/primitives.md: :data:`DOC_HEADER` and the table."""
    return DOC_HEADER + profile_table_markdown()


def main(argv: list[str] | None = None) -> None:
    """``python -m mjx_world.profiles [--doc]``: print the primitive x profile table as Markdown (``--doc``:
    the whole of docs/primitives.md)."""
    args = sys.argv[1:] if argv is None else argv
    print(primitives_doc() if "--doc" in args else profile_table_markdown(), end="")


if __name__ == "__main__":
    main()
