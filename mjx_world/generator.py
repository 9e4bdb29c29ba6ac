"""World instances of a task: the canonical BDDL init and randomized instances consistent with it.

``canonical_state(task)`` is the ``:init`` as OmniGibson would sample it, deterministically: every literal
holds, what the init leaves open takes OmniGibson's load defaults (closed, off), the first instance of a
wildcard is present, distractors stand on the floor of their room, the agent stands on its floor.

``make_generator(task)`` returns ``generator(key) -> WorldState``, a pure JAX function that randomizes only what
the init leaves open: extra wildcard instances, unspecified open/toggled states, distractor presence and
support (floor or a piece of furniture of their room), the agent's start position within its room and the
furniture layout. Every init literal holds in every instance (tested). ``sample_instances`` stacks M instances
with instance 0 the canonical one.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from mjx_world.predicates import BINARY, BINARY_SLOT, UNARY, UNARY_SLOT
from mjx_world.primitives import NEXTTO_DX, ONTOP_DZ, statics_from_task
from mjx_world.state import NO_OBJECT, WorldState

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


def _canonical_numpy(task):
    """Numpy arrays of the canonical state (see module docstring)."""
    o = task.capacity
    st = statics_from_task(task)
    present = np.asarray(task.default_present, bool) | np.asarray(task.is_distractor, bool)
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
    # distractors: on the floor of their room
    floors = np.flatnonzero(st.floor & present)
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


def canonical_state(task) -> WorldState:
    """The BDDL init of ``task`` as one deterministic :class:`WorldState` (module docstring)."""
    st, present, binary, unary, room, pose = _canonical_numpy(task)
    agents = np.flatnonzero(np.asarray(task.is_agent, bool) & present)
    a = int(agents[0]) if agents.size else -1
    agent_room = int(room[a]) if a >= 0 else -1
    if a >= 0 and agent_room < 0:  # the agent stands on a floor: its room
        floors = np.flatnonzero(binary[BINARY_SLOT["ontop"], a] & st.floor)
        agent_room = int(room[floors[0]]) if floors.size else 0
        room[a] = agent_room
    agent_pos = pose[a] if a >= 0 else np.zeros(3, np.float32)
    return WorldState(
        present=jnp.asarray(present), binary=jnp.asarray(binary), unary=jnp.asarray(unary),
        room=jnp.asarray(room), pose=jnp.asarray(pose), held=jnp.asarray(NO_OBJECT, jnp.int32),
        agent_near=jnp.asarray(NO_OBJECT, jnp.int32), agent_pos=jnp.asarray(agent_pos, jnp.float32),
        agent_room=jnp.asarray(agent_room, jnp.int32))


def make_generator(task, *, randomize: bool = True, noise: float = 0.0):
    """``generator(key) -> WorldState`` for ``task``; ``randomize=False`` always gives the canonical state.

    ``noise``: standard deviation (m) of a Gaussian jitter added to every movable object's position (visual
    variety only; relations are unaffected).
    """
    canon = canonical_state(task)
    if not randomize:
        return lambda key: canon
    st = statics_from_task(task)
    o = task.capacity
    optional = np.asarray(task.optional, bool)
    free = [(UNARY_SLOT[c.pred], c.slots[0]) for c in task.init_choices if c.kind == "unary_free"]
    free_slot = np.array([p for p, _ in free], np.int32)
    free_obj = np.array([s for _, s in free], np.int32)
    dis = [c for c in task.init_choices if c.kind == "distractor"]
    dis_slots = np.array([c.slots[0] for c in dis], np.int32)
    room_np = np.asarray(canon.room)
    present_np = np.asarray(canon.present)
    # candidate supports of each distractor: its room's floor + furniture of its room (bool[D, O])
    cand = np.zeros((len(dis), o), bool)
    for k, c in enumerate(dis):
        r = c.rooms[0] if c.rooms else -1
        cand[k] = (st.fixed | st.floor) & present_np & (room_np == r) & ~np.asarray(task.is_agent, bool)
        if not cand[k].any():
            cand[k] = np.asarray(canon.binary[BINARY_SLOT["ontop"], c.slots[0]])
    agent = int(np.flatnonzero(np.asarray(task.is_agent, bool))[0]) if np.any(task.is_agent) else -1
    fixed_free = st.fixed & ~st.floor & present_np
    movable = present_np & ~st.fixed & ~st.floor
    ontop, open_slot, closed_slot = BINARY_SLOT["ontop"], UNARY_SLOT["open"], UNARY_SLOT["closed"]
    openable = jnp.asarray(st.openable)
    contained = np.any(np.asarray(canon.binary)[[BINARY_SLOT[p] for p in ("ontop", "inside", "under", "nextto")]], axis=(0, 2))

    def generator(key) -> WorldState:
        k_wild, k_free, k_dp, k_ds, k_agent, k_layout, k_jit = jax.random.split(key, 7)
        present = canon.present | (jnp.asarray(optional) & jax.random.bernoulli(k_wild, P_WILDCARD_EXTRA, (o,)))
        unary = canon.unary
        if free:
            vals = jax.random.bernoulli(k_free, 0.5, (len(free),))
            unary = unary.at[free_slot, free_obj].set(vals)
        unary = unary.at[closed_slot].set(openable & ~unary[open_slot])
        binary, pose = canon.binary, canon.pose
        # furniture layout: shift each piece of furniture (and what stands on it) along its room's wall
        shift = jax.random.uniform(k_layout, (o,), minval=-0.8, maxval=0.8) * jnp.asarray(fixed_free)
        pose = pose + jnp.stack([shift, jnp.zeros(o), jnp.zeros(o)], -1)
        if dis:
            keep = jax.random.bernoulli(k_dp, P_DISTRACTOR, (len(dis),))
            present = present.at[dis_slots].set(keep)
            logits = jnp.where(jnp.asarray(cand), 0.0, -jnp.inf)
            choice = jax.random.categorical(k_ds, logits, axis=-1)                         # int32[D]
            rows = jax.nn.one_hot(choice, o, dtype=bool) & jnp.asarray(cand)               # bool[D, O]
            binary = binary.at[ontop, dis_slots].set(rows)
            dz = jnp.where(jnp.asarray(st.floor)[choice], 0.0, ONTOP_DZ)
            pose = pose.at[dis_slots].set(pose[choice] + jnp.stack([jnp.zeros(len(dis)), jnp.zeros(len(dis)), dz], -1))
        # objects resting on shifted furniture move with it (one level)
        sup_shift = jnp.einsum("po,o->p", canon.binary[ontop].astype(jnp.float32) +
                               canon.binary[BINARY_SLOT["inside"]].astype(jnp.float32), shift)
        pose = pose.at[:, 0].add(jnp.where(jnp.asarray(contained & movable), sup_shift, 0.0))
        if noise > 0:
            pose = pose + noise * jax.random.normal(k_jit, pose.shape) * jnp.asarray(movable)[:, None]
        agent_pos = canon.agent_pos + jnp.concatenate(
            [jax.random.uniform(k_agent, (2,), minval=-AGENT_JITTER_M, maxval=AGENT_JITTER_M), jnp.zeros(1)])
        if agent >= 0:
            pose = pose.at[agent].set(agent_pos)
        return canon.replace(present=present, unary=unary, binary=binary, pose=pose.astype(jnp.float32),
                             agent_pos=agent_pos.astype(jnp.float32))

    return generator


def sample_instances(task, key, m: int, *, randomize: bool = True, noise: float = 0.0) -> WorldState:
    """M instances stacked on a leading axis; instance 0 is the canonical state, 1..M-1 from the generator."""
    canon = canonical_state(task)
    if m == 1 or not randomize:
        return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (m,) + x.shape), canon)
    gen = jax.jit(make_generator(task, randomize=True, noise=noise))
    rest = jax.vmap(gen)(jax.random.split(key, m - 1))
    return jax.tree_util.tree_map(lambda c, r: jnp.concatenate([c[None], r]), canon, rest)
