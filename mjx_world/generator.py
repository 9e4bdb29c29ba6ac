"""World instances of a task: the canonical BDDL init and randomized instances consistent with it.

``canonical_state(task)`` is the ``:init`` as OmniGibson would sample it, deterministically: every literal
holds, what the init leaves open takes OmniGibson's load defaults (closed, off), the first instance of a
wildcard is present, distractors stand on the floor of their room, the agent stands on its floor, and fixed
furniture bound to a room by ``inroom`` stands on that room's ground (:func:`_ground_pairs`).

``make_generator(task)`` returns ``generator(key) -> WorldState``, a pure JAX function that randomizes only what
the init leaves open: extra wildcard instances, unspecified open/toggled states, distractor presence and
room (among those whose bddl inventory lists the category) and support (its floor or a piece of furniture;
inside it when the furniture has an interior, e.g. a cabinet or fridge, which may start closed),
the agent's start position within its room and the furniture layout. Every init literal holds in every
instance (tests/mjx_world/test_generator.py checks it with bddl's own evaluation). ``sample_instances`` stacks M
instances with instance 0 the canonical one. Action-failure noise belongs to the dynamics
(``primitives.NoiseConfig``), not to the instance.
"""
from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from mjx_world import ambient as AM   # hook (cover): the init's hot / frozen counts
from mjx_world import knowledge
from mjx_world.predicates import BINARY, BINARY_SLOT, UNARY, UNARY_SLOT
from mjx_world.primitives import NEXTTO_DX, ONTOP_DZ, statics_from_task
from mjx_world.state import NO_OBJECT, WorldState, make_state

ROOM_SPACING_M = 10.0   # room r is centred at (r * ROOM_SPACING_M, 0, 0)
FURNITURE_SPACING_M = 2.0
P_DISTRACTOR = 0.75     # a distractor is present in a randomized instance with this probability
P_WILDCARD_EXTRA = 0.5  # each optional wildcard instance is present with this probability
AGENT_JITTER_M = 1.5


def _support_of(task, init_pos) -> dict[int, tuple[str, int]]:
    """object slot -> (relation, support slot) from the positive init literals (ontop/inside/under/nextto)."""
    sup = {}
    for pred in ("ontop", "inside", "under", "nextto"):
        for lit in init_pos:
            if lit.pred == pred and len(lit.args) == 2 and lit.args[0] not in sup:
                sup[lit.args[0]] = (pred, lit.args[1])
    return sup


def _ground_pairs(task, st, init_lits) -> list[tuple[int, int]]:
    """(object, ground) pairs: fixed furniture ``ontop`` the ground of the room it is ``inroom``.

    In OmniGibson every scene object stands in its room, on its floor, so bddl's ``ontop ?x ?floor`` holds for
    it (``(ontop ?car ?floor)`` in vacuuming_vehicles' goal, ``(ontop ?car ?driveway)`` in
    packing_cleaning_suppies_into_car's); the BDDL init only says ``inroom``. An object qualifies when an
    ``inroom`` literal binds it, it is fixed, it is not ground itself nor part of the room's shell (walls,
    doors, windows: :func:`mjx_world.knowledge.is_room_shell`), and the init gives it no support of its own (a
    positive ``ontop`` / ``inside``: a microwave on a countertop). It stands on every default-present ground
    object (``WorldStatics.floor``) of its room, e.g. a garden's floor and driveway (the world does not say
    where in a room a piece stands), except one a negative init literal says it is not on; a room without a
    ground object in the task gives none (a floor of another room is not under it).
    """
    rooms_of: dict[int, set[int]] = {}
    supported: set[int] = set()
    not_on: set[tuple[int, int]] = set()
    for lit in init_lits:
        if lit.pred == "inroom" and lit.positive:
            rooms_of.setdefault(lit.args[0], set()).add(lit.args[1])
        elif lit.pred in ("ontop", "inside") and lit.positive:
            supported.add(lit.args[0])
        elif lit.pred == "ontop" and not lit.positive:
            not_on.add(tuple(lit.args))
    grounds = [g for g in range(task.capacity) if st.floor[g] and task.default_present[g]]
    ground_rooms = {g: rooms_of.get(g, set()) for g in grounds}
    pairs = []
    for i, rooms in sorted(rooms_of.items()):
        if (st.floor[i] or not st.fixed[i] or i in supported or task.is_agent[i]
                or knowledge.is_room_shell(task.synsets[i])):
            continue
        pairs += [(i, g) for g in grounds if g != i and ground_rooms[g] & rooms and (i, g) not in not_on]
    return pairs


def _canonical_numpy(task):
    """Numpy arrays of the canonical state (see module docstring)."""
    o = task.capacity
    st = statics_from_task(task)
    present = np.asarray(task.default_present, bool) | np.asarray(task.is_distractor, bool) | task.is_hidden
    binary = np.zeros((len(BINARY), o, o), bool)
    unary = np.zeros((len(UNARY), o), bool)
    room = np.full(o, -1, np.int32)
    pos_lits = [l for l in task.init if l.positive]
    for lit in pos_lits:
        if lit.pred == "inroom":
            room[lit.args[0]] = lit.args[1]
        elif lit.pred in BINARY_SLOT and len(lit.args) == 2:
            binary[BINARY_SLOT[lit.pred], lit.args[0], lit.args[1]] = True
        elif lit.pred in UNARY_SLOT and len(lit.args) == 1:
            unary[UNARY_SLOT[lit.pred], lit.args[0]] = True
    unary[UNARY_SLOT["closed"]] = st.openable & ~unary[UNARY_SLOT["open"]]
    # every object in the scene is bddl-``real``; ``future`` ones appear when a transition rule makes them
    unary[UNARY_SLOT["real"]] = present & ~unary[UNARY_SLOT["future"]]
    for obj, ground in _ground_pairs(task, st, task.init):
        binary[BINARY_SLOT["ontop"], obj, ground] = True
    # distractors: on the floor of their room
    floors = np.flatnonzero(st.floor & present)
    for ch in task.init_choices:   # structure (doors): fixed in their room, placed with the furniture below
        if ch.kind == "structure":
            room[ch.slots[0]] = ch.rooms[0]
    for ch in task.init_choices:
        if ch.kind == "distractor":
            d = ch.slots[0]
            room[d] = ch.rooms[0] if ch.rooms else -1
            f = [x for x in floors if room[x] == room[d]] or list(floors)
            if f:
                binary[BINARY_SLOT["ontop"], d, f[0]] = True
    # rooms of movable objects: follow their support chain
    sup = _support_of(task, pos_lits)
    for _ in range(4):
        for a, (_, b) in sup.items():
            if room[a] < 0 and room[b] >= 0:
                room[a] = room[b]
    # poses: furniture on a line per room, movable objects relative to their support
    pose = np.zeros((o, 3), np.float32)
    counters: dict[int, int] = {}
    for i in range(o):
        if task.object_names[i] and (st.fixed[i] or st.floor[i]) and i not in sup:
            r = max(int(room[i]), 0)
            x0 = r * ROOM_SPACING_M
            if st.floor[i]:
                pose[i] = (x0, 0.0, 0.0)
            else:
                k = counters.get(r, 0)
                counters[r] = k + 1
                pose[i] = (x0 - 3.0 + FURNITURE_SPACING_M * k, 3.0, 0.0)
    for _ in range(4):
        for a, (rel, b) in sup.items():
            pose[a] = _relative_pose(pose[b], rel)
    return st, present, binary, unary, room, pose


def _relative_pose(support, rel: str):
    support = np.asarray(support, np.float32)
    if rel == "ontop":
        return support + np.array([0, 0, ONTOP_DZ], np.float32)
    if rel == "nextto":
        return support * np.array([1, 1, 0], np.float32) + np.array([NEXTTO_DX, 0, 0], np.float32)
    if rel == "under":
        return support * np.array([1, 1, 0], np.float32)
    return support


@functools.lru_cache(maxsize=256)
def canonical_state(task) -> WorldState:
    """The BDDL init of ``task`` as one deterministic :class:`WorldState` (module docstring; cached per task,
    the state is immutable)."""
    st, present, binary, unary, room, pose = _canonical_numpy(task)
    agents = np.flatnonzero(np.asarray(task.is_agent, bool) & present)
    a = int(agents[0]) if agents.size else -1
    agent_room = int(room[a]) if a >= 0 else -1
    if a >= 0 and agent_room < 0:  # the agent stands on a floor: its room
        floors = np.flatnonzero(binary[BINARY_SLOT["ontop"], a] & st.floor)
        agent_room = int(room[floors[0]]) if floors.size else 0
        room[a] = agent_room
    agent_pos = pose[a] if a >= 0 else np.zeros(3, np.float32)
    return make_state(
        present=jnp.asarray(present), binary=jnp.asarray(binary), unary=jnp.asarray(unary),
        room=jnp.asarray(room), pose=jnp.asarray(pose), held=jnp.asarray(NO_OBJECT, jnp.int32),
        agent_near=jnp.asarray(NO_OBJECT, jnp.int32), agent_pos=jnp.asarray(agent_pos, jnp.float32),
        agent_room=jnp.asarray(agent_room, jnp.int32),
        clock=AM.initial_clock(st.thermal, jnp.asarray(unary)))   # hook (cover): ambient cooling


def _distractor_tables(task, st, canon):
    """Static tables for the distractors: slots int32[D], allowed rooms bool[D, R], the rooms' supports
    (floor or furniture of the room, default-present) bool[R, O], and each distractor's canonical ontop row."""
    dis = [c for c in task.init_choices if c.kind == "distractor"]
    n_rooms = max(len(task.rooms), 1)
    o = task.capacity
    room_np, present_np = np.asarray(canon.room), np.asarray(canon.present)
    supports = np.stack([(st.fixed | st.floor) & present_np & (room_np == r) & ~np.asarray(task.is_agent, bool)
                         for r in range(n_rooms)])                                   # bool[R, O]
    allowed = np.zeros((len(dis), n_rooms), bool)
    for k, c in enumerate(dis):
        for r in c.rooms:
            allowed[k, r] = supports[r].any() or r == c.rooms[0]
    slots = np.array([c.slots[0] for c in dis], np.int32)
    canon_rows = np.asarray(canon.binary[BINARY_SLOT["ontop"]])[slots] if dis else np.zeros((0, o), bool)
    return slots, allowed, supports, canon_rows


def make_generator(task, *, randomize: bool = True, pose_jitter: float = 0.0):
    """``generator(key) -> WorldState`` for ``task``; ``randomize=False`` always gives the canonical state.

    What is sampled (everything else is the canonical state's): each optional wildcard instance is present
    with probability :data:`P_WILDCARD_EXTRA`; every open/toggled_on state the init leaves free is a fair
    coin; each distractor is present with probability :data:`P_DISTRACTOR`, in a room drawn uniformly among
    the rooms its category may be in (``InitChoice.rooms``), ontop the floor or a piece of furniture of that
    room (inside it when the furniture is a receptacle, so it may start in a closed container); furniture
    slides along its wall (carrying what rests on it); the agent starts anywhere within
    :data:`AGENT_JITTER_M` of its canonical spot. ``pose_jitter`` (m, std. dev.) adds Gaussian noise to movable
    objects' positions (visual variety only; relations are unaffected).

    Action-failure noise is a property of the dynamics, not of the instance: pass a
    ``mjx_world.primitives.NoiseConfig`` (a failure probability per primitive) to ``evaluate.evaluate`` or
    ``BehaviorEnv``; both draw it from the per-step key.
    """
    canon = canonical_state(task)
    if not randomize:
        return lambda key: canon
    st = statics_from_task(task)
    o = task.capacity
    optional = jnp.asarray(task.optional, bool)
    free = [(UNARY_SLOT[c.pred], c.slots[0]) for c in task.init_choices if c.kind == "unary_free"]
    free_slot = np.array([p for p, _ in free], np.int32)
    free_obj = np.array([s for _, s in free], np.int32)
    dis_slots, allowed, supports, canon_rows = _distractor_tables(task, st, canon)
    n_dis = len(dis_slots)
    agent = int(np.flatnonzero(np.asarray(task.is_agent, bool))[0]) if np.any(task.is_agent) else -1
    present_np = np.asarray(canon.present)
    fixed_free = jnp.asarray(st.fixed & ~st.floor & present_np)
    movable = present_np & ~st.fixed & ~st.floor
    ontop, inside = BINARY_SLOT["ontop"], BINARY_SLOT["inside"]
    open_slot, closed_slot = UNARY_SLOT["open"], UNARY_SLOT["closed"]
    openable, floor = jnp.asarray(st.openable), jnp.asarray(st.floor)
    receptacle = jnp.asarray(st.receptacle & st.fixed & ~st.floor)
    rel_slots = [BINARY_SLOT[p] for p in ("ontop", "inside", "under", "nextto")]
    supported = jnp.asarray(np.any(np.asarray(canon.binary)[rel_slots], axis=(0, 2)) & movable)
    carried = (canon.binary[ontop] | canon.binary[inside]).astype(jnp.float32)        # float32[O, O]

    # every draw is a slice of one uniform vector: a single threefry call keeps compile time small on CPU
    n_free = len(free)
    cuts = np.cumsum([0, o, n_free, n_dis, n_dis * allowed.shape[1], n_dis * o, o, 2])
    n_uniform = int(cuts[-1])

    def pick(u, mask):
        """A uniformly random True entry of each row of ``mask`` (argmax of masked uniforms)."""
        return jnp.argmax(jnp.where(mask, u + 1.0, 0.0), axis=-1)

    def place_distractors(u_keep, u_room, u_support, present, binary, room, pose):
        keep = u_keep < P_DISTRACTOR
        r = pick(u_room.reshape(allowed.shape), jnp.asarray(allowed))                               # int32[D]
        cand = jnp.asarray(supports)[r] & present                                                   # bool[D, O]
        has = jnp.any(cand, axis=-1)
        choice = pick(u_support.reshape(n_dis, o), cand)
        rows = jnp.where(has[:, None], jax.nn.one_hot(choice, o, dtype=bool), jnp.asarray(canon_rows))
        support = jnp.argmax(rows, axis=-1)
        # a piece of furniture with an interior (a cabinet, a fridge) holds the distractor inside, closed or
        # not as the container was drawn: OmniGibson's scenes keep such objects in their containers
        into = receptacle[support] & has
        dz = jnp.where(floor[support] | into, 0.0, ONTOP_DZ)
        new_pose = pose[support] + jnp.stack([jnp.zeros(n_dis), jnp.zeros(n_dis), dz], -1)
        binary = binary.at[ontop, dis_slots].set(rows & ~into[:, None])
        binary = binary.at[inside, dis_slots].set(rows & into[:, None])
        return (present.at[dis_slots].set(keep), binary,
                room.at[dis_slots].set(r.astype(jnp.int32)), pose.at[dis_slots].set(new_pose))

    def generator(key) -> WorldState:
        k_uniform, k_jit = jax.random.split(key)
        u = jax.random.uniform(k_uniform, (n_uniform,))
        u_wild, u_free, u_keep, u_room, u_support, u_layout, u_agent = (
            u[a:b] for a, b in zip(cuts[:-1], cuts[1:]))
        present = canon.present | (optional & (u_wild < P_WILDCARD_EXTRA))
        unary = canon.unary
        if free:
            unary = unary.at[free_slot, free_obj].set(u_free < 0.5)
        unary = unary.at[closed_slot].set(openable & ~unary[open_slot])
        # furniture layout: each piece slides along its room's wall, with what rests on/in it (one level)
        shift = (u_layout * 1.6 - 0.8) * fixed_free
        shift = shift + jnp.where(supported, carried @ shift, 0.0)
        pose = canon.pose.at[:, 0].add(shift)
        binary, room = canon.binary, canon.room
        if n_dis:
            present, binary, room, pose = place_distractors(u_keep, u_room, u_support, present, binary, room, pose)
        if pose_jitter > 0:
            pose = pose + pose_jitter * jax.random.normal(k_jit, pose.shape) * jnp.asarray(movable)[:, None]
        agent_pos = canon.agent_pos + jnp.concatenate([(u_agent * 2 - 1) * AGENT_JITTER_M, jnp.zeros(1)])
        if agent >= 0:
            pose = pose.at[agent].set(agent_pos)
        unary = unary.at[UNARY_SLOT["real"]].set(present & ~unary[UNARY_SLOT["future"]])
        return canon.replace(present=present, unary=unary, binary=binary, room=room,
                             pose=pose.astype(jnp.float32), agent_pos=agent_pos.astype(jnp.float32))

    return generator


# XLA options that cut the generator's compile time on CPU; it runs once per batch of instances.
FAST_COMPILE = {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}


@functools.lru_cache(maxsize=64)
def _batched_generator(task, m: int, pose_jitter: float):
    gen = make_generator(task, randomize=True, pose_jitter=pose_jitter)
    keys = jax.ShapeDtypeStruct((m, 2), jnp.uint32)
    return jax.jit(jax.vmap(gen)).lower(keys).compile(compiler_options=FAST_COMPILE)


def sample_instances(task, key, m: int, *, randomize: bool = True, pose_jitter: float = 0.0) -> WorldState:
    """M instances stacked on a leading axis; instance 0 is the canonical state, 1..M-1 from the generator
    (compiled once per (task, M); ``key``: a raw ``jax.random.PRNGKey``)."""
    canon = canonical_state(task)
    if m == 1 or not randomize:
        return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (m,) + x.shape), canon)
    keys = jax.random.split(key, m - 1)
    if jnp.issubdtype(keys.dtype, jax.dtypes.prng_key):
        keys = jax.random.key_data(keys)
    rest = _batched_generator(task, m - 1, float(pose_jitter))(keys)
    return jax.tree_util.tree_map(lambda c, r: jnp.concatenate([c[None], r]), canon, rest)
