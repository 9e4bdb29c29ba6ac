"""Per-task static data of the world step: the objects' bddl abilities and roles (:class:`WorldStatics`), built from
a ``mjx_world.task.TaskSpec`` (:func:`statics_from_task`) or by hand (:func:`make_statics`).

A pytree of NumPy arrays (bool[O] masks plus the particle, thermal and transition tables), so a compiled episode
runner takes it as an argument and serves every task of the same capacity.
"""
from __future__ import annotations

import jax
import numpy as np

from bt_compile.pytree import pytree_dataclass, static_field
from mjx_world import attach as AT
from mjx_world import fire as FI   # hook (cover): on_fire, mjx_world/fire.py
from mjx_world import knowledge
from mjx_world import particles as P
from mjx_world import quantity as QU   # hook (cover): a diced object fills its vessel
from mjx_world import thermal as TH
from mjx_world import transitions as TR


#: Synset heads of walkable ground: what a released or floor-placed object lands on. Outdoor rooms (garden,
#: yard) have a lawn or driveway instead of a floor (e.g. hiding_Easter_eggs: ``ontop ?egg ?lawn``).
GROUND_CATEGORIES = ("floor", "lawn", "driveway")
#: bddl's taxonomy root of containers: with ``fillable``, what has an interior. Every ``inside`` target of
#: bddl 3.6's init and goal literals (2,672) is one or the other (box.n.01 and container.n.01 themselves, as
#: loading_the_car uses them, are not fillable); ``openable`` is not enough (doors, laptops)
CONTAINER_SYNSET = "container.n.01"


@pytree_dataclass
class WorldStatics:
    """Per-task object data (bool[O] each): bddl abilities and object roles. Built as numpy arrays; a pytree,
    so a compiled episode runner takes it as an argument and serves every task of the same capacity."""

    openable: np.ndarray
    toggleable: np.ndarray
    fixed: np.ndarray
    agent: np.ndarray
    floor: np.ndarray
    slicer: np.ndarray
    sliceable: np.ndarray
    particle_remover: np.ndarray
    particle_source: np.ndarray
    fillable: np.ndarray
    cloth: np.ndarray              # bddl ``cloth``: has Folded / Unfolded states; overlays what it is put on
    drapeable: np.ndarray          # bddl ``drapeable``: drapes over what it is put on
    attachable: np.ndarray         # bddl ``attachable``: attaches to an attachable it is put on
    hook: np.ndarray               # something to hang from by bddl's taxonomy (a hook, rod, rack; mjx_world.attach)
    screwable: np.ndarray          # a part that screws on or in (a bulb, lid, lens; mjx_world.attach)
    receptacle: np.ndarray         # has an interior: bddl ``fillable``, a container in bddl's taxonomy (a
                                   # box, a bag), or a heat source / sink that acts on what is inside it
                                   # (bddl ``requires_inside``: a deep freeze, a toaster); strict places
                                   # inside these only
    particles: P.ParticleStatics   # what tools can do with particle systems (WIPE, SOAK_*)
    thermal: TH.ThermalStatics     # heat sources / sinks and what they heat, cook or freeze
    transitions: TR.TransitionStatics  # the task's recipes (slicing, cooking, blending, ...)
    fire: FI.FireStatics           # hook (cover): what burns and at what temperature (mjx_world.fire)
    quantity: QU.QuantityStatics   # hook (cover): what a cut object fills (mjx_world.quantity)
    #: static: the task has something that acts after every primitive (a heat source, a particle source, a
    #: washer or dryer, a transition rule). Part of the treedef, so a runner for tasks without any is compiled
    #: without those passes (a skipped ``lax.cond`` inside the interpreter loop still cost ~30 %).
    dynamic: bool = static_field(default=True)

    @property
    def capacity(self) -> int:
        return int(self.openable.shape[-1])

    def padded(self, capacity: int) -> "WorldStatics":
        """The same statics with False padding slots up to ``capacity`` (every object axis)."""
        extra = capacity - self.capacity
        rest = jax.tree_util.tree_map(lambda a: np.pad(np.asarray(a), [(0, extra)] * np.ndim(a)),
                                      self.replace(transitions=None))
        return rest.replace(transitions=TR.padded(self.transitions, capacity))   # only its object axes


def make_statics(capacity: int, particles: P.ParticleStatics | None = None,
                 thermal: TH.ThermalStatics | None = None, transitions: TR.TransitionStatics | None = None,
                 **masks) -> WorldStatics:
    """Statics with every mask False except those given (index lists or bool arrays); for hand-built worlds.
    ``particles`` / ``thermal`` / ``transitions``: the particle, thermal and rule tables (default: none)."""
    def arr(v):
        a = np.zeros(capacity, bool)
        if v is not None:
            v = np.asarray(v)
            if v.dtype == bool:
                a[: v.shape[0]] = v
            else:
                a[v.astype(int)] = True
        return a
    names = [f for f in WorldStatics.__dataclass_fields__ if f not in ("particles", "thermal", "transitions", "fire", "quantity", "dynamic")]
    unknown = set(masks) - set(names)
    if unknown:
        raise TypeError(f"unknown statics {sorted(unknown)}")
    if "receptacle" not in masks:      # hand-built worlds: what can be filled or opened has an interior
        masks = {**masks, "receptacle": arr(masks.get("fillable")) | arr(masks.get("openable"))}
    st = WorldStatics(**{n: arr(masks.get(n)) for n in names},
                      particles=P.empty_tables(capacity) if particles is None else particles,
                      thermal=TH.empty_thermal(capacity) if thermal is None else thermal,
                      transitions=TR.empty_transitions(capacity) if transitions is None else transitions,
                      fire=FI.empty_fire(capacity), quantity=QU.empty_quantity(capacity))
    return st.replace(dynamic=has_dynamics(st))


def has_dynamics(st: WorldStatics) -> bool:
    """Does anything act after a primitive in this task (see ``WorldStatics.dynamic``)? Concrete tables only."""
    pt = st.particles
    return bool(np.any(st.thermal.source) or st.thermal.ambient or np.any(pt.makes) or np.any(pt.washer) or np.any(pt.dryer)
                or st.transitions.active or st.fire.active)


def statics_from_task(task) -> WorldStatics:
    """Statics of a ``mjx_world.task.TaskSpec``: abilities from bddl (``task.abilities``), never a hand table."""
    o = int(task.capacity)
    ab = getattr(task, "abilities", {}) or {}

    def ability(*names):
        out = np.zeros(o, bool)
        for n in names:
            if n in ab:
                v = np.asarray(ab[n], bool)
                out[: v.shape[0]] |= v
        return out

    synsets = list(getattr(task, "synsets", ()))
    floor, container = np.zeros(o, bool), np.zeros(o, bool)
    hook, screwable = AT.masks(synsets, o)
    for i, s in enumerate(synsets[:o]):
        floor[i] = bool(s) and s.split(".")[0] in GROUND_CATEGORIES
        container[i] = bool(s) and knowledge.is_a(s, CONTAINER_SYNSET)
    ts = TR.tables_from_task(task)
    th = TH.tables_from_task(task)
    # a source bddl says heats / cools what is *inside* it has an interior, whatever its other abilities (bddl
    # gives deep-freeze.n.02 and toaster.n.02 no fillable; OmniGibson's Inside is geometric, its HeatSourceOrSink
    # with requires_inside acts on what that Inside holds)
    heats_inside = np.asarray(th.source, bool) & np.asarray(th.needs_inside, bool)
    st = WorldStatics(
        openable=ability("openable"), toggleable=ability("toggleable"),
        fixed=np.asarray(task.is_fixed, bool)[:o] | floor, agent=np.asarray(task.is_agent, bool)[:o],
        floor=floor, slicer=ability("slicer"), sliceable=ability("sliceable", "diceable"),
        particle_remover=ability("particleRemover"), particle_source=ability("particleSource"),
        fillable=ability("fillable"), cloth=ability("cloth"), drapeable=ability("drapeable"),
        attachable=ability("attachable"), hook=hook, screwable=screwable, receptacle=ability("fillable") | container | heats_inside,
        particles=P.tables_from_task(task), thermal=th,
        transitions=ts, fire=FI.tables_from_task(task), quantity=QU.tables_from_task(task, ts),
    )
    return st.replace(dynamic=has_dynamics(st))
