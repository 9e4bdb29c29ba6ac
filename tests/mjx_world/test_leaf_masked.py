"""The world leaf's ``masked`` protocol (bt_compile.flow calls it on every lane): a skipped call leaves the leaf
state exactly as it was, an unskipped one is the plain call; the outcome model's view (what the step hands
its noise ``lax.cond``) holds the columns, flag and slots of the state it stands for; and the evaluator's
CPU and GPU variants of its code (``bt_compile.platform.by_platform``) give the same verdicts and worlds."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from bt_compile import platform
from bt_compile.library import CONDITION_BASE, CONDITIONS, PRIMITIVES
from mjx_world import evaluate as V
from mjx_world.generator import sample_instances
from mjx_world.leaf import init_leaf_state, make_world_leaf, world_leaf
from mjx_world.outcomes import _INSIDE_SLOT, _ONTOP_SLOT, _OPEN_SLOT, OutcomeTable
from mjx_world.primitives import NoiseConfig
from mjx_world.task import load_task
from tests.conftest import GROCERIES_PLAN

LANES, CALLS = 16, 12


def _calls(task, seed):
    rng = np.random.default_rng(seed)
    shape = (CALLS, LANES)
    prims = rng.integers(0, len(PRIMITIVES), shape).astype(np.int32)
    conds = rng.integers(CONDITION_BASE, CONDITION_BASE + len(CONDITIONS), shape).astype(np.int32)
    prims = np.where(rng.random(shape) < 0.25, conds, prims)
    args = rng.integers(-1, int(task.capacity), shape + (2,)).astype(np.int32)
    skip = rng.random(shape) < 0.5
    return prims, args, skip


@pytest.mark.parametrize("activity,profile", [("putting_away_Halloween_decorations", "omnigibson"),
                                              ("clean_sheets", "strict")])
def test_masked_call_is_the_call_or_nothing(activity, profile):
    task = load_task(activity)
    cap = V.capacity_bucket(task.capacity)
    worlds = V.pad_state(sample_instances(task, jax.random.PRNGKey(0), LANES), cap)
    ctx = V.make_context(task, profile, NoiseConfig(prob=0.3), cap)
    leaf = make_world_leaf(ctx)
    prims, args, skip = _calls(task, 1)
    keys = jax.random.split(jax.random.PRNGKey(2), CALLS * LANES).reshape(CALLS, LANES, -1)

    @jax.jit
    def run(worlds):
        def body(ls, x):
            p, a, s, k = x
            plain, st = jax.vmap(lambda l, p, a, k: world_leaf(ctx, l, jnp.int32(3), p, a, k))(ls, p, a, k)
            kept, _ = jax.vmap(lambda l, p, a, k: leaf.masked(l, jnp.int32(3), p, a, k, jnp.ones((), bool)))(ls, p, a, k)
            called, st2 = jax.vmap(lambda l, p, a, k: leaf.masked(l, jnp.int32(3), p, a, k, jnp.zeros((), bool)))(
                ls, p, a, k)
            mixed, _ = jax.vmap(lambda l, p, a, k, s: leaf.masked(l, jnp.int32(3), p, a, k, s))(ls, p, a, k, s)
            same = lambda x, y: jax.tree_util.tree_reduce(jnp.logical_and, jax.tree_util.tree_map(
                lambda u, v: jnp.all(u == v), x, y))
            ok = same(kept, ls) & same(called, plain) & jnp.all(st == st2)
            # lanes that skip keep their state; the others go on with the plain call's
            nxt = jax.tree_util.tree_map(lambda u, v: jnp.where(s.reshape(s.shape + (1,) * (u.ndim - 1)), u, v), ls, plain)
            return nxt, (ok, same(mixed, nxt))
        return jax.lax.scan(body, jax.vmap(init_leaf_state)(worlds), (prims, args, skip, keys))[1]

    ok, mixed_ok = run(worlds)
    assert bool(np.all(ok)) and bool(np.all(mixed_ok))


def test_outcome_view_is_what_prob_reads():
    task = load_task("putting_away_Halloween_decorations")
    cap = V.capacity_bucket(task.capacity)
    worlds = V.pad_state(sample_instances(task, jax.random.PRNGKey(0), 4), cap)
    ctx = V.make_context(task, "omnigibson", NoiseConfig(prob=0.1), cap)
    tab = ctx.noise
    assert isinstance(tab, OutcomeTable)
    w = jax.tree_util.tree_map(lambda x: x[1], worlds)
    for t in range(-1, int(task.capacity)):
        inside, ontop, is_open, held, present = OutcomeTable.view(w, jnp.int32(t))
        tc = int(np.clip(t, 0, cap - 1))
        binary = np.asarray(w.binary)
        assert np.array_equal(np.asarray(inside), binary[_INSIDE_SLOT, :, tc])
        assert np.array_equal(np.asarray(ontop), binary[_ONTOP_SLOT, :, tc])
        assert bool(is_open) == bool(np.asarray(w.unary)[_OPEN_SLOT, tc])
        assert int(held) == int(w.held) and np.array_equal(np.asarray(present), np.asarray(w.present))


def test_platform_variants_same_verdicts():
    """``evaluate`` with the code a GPU lowers (straight-line key derivation, no one-iteration loop around the
    world effect) == with the CPU's, on this CPU: every verdict field and the final worlds, with noise (keyed draws,
    failures, retries) on planner trees of three variants."""
    from bench.planner import VARIANTS, to_xml
    from bt_compile.program import stack
    from mjx_world import episodes as E

    task = load_task("carrying_in_groceries")
    progs = stack([E.compile_sample(to_xml(list(GROCERIES_PLAN), v), task, is_xml=True).compiled.program
                   for v in VARIANTS])
    inst = sample_instances(task, jax.random.PRNGKey(0), 8)

    def run(variant):
        V._runner.cache_clear()            # a fresh trace under the forced variant
        try:
            with platform.forced(variant):
                return V.evaluate(progs, task, inst, jax.random.PRNGKey(4), noise=NoiseConfig(prob=0.3), chunk=16,
                                  final=True)
        finally:
            V._runner.cache_clear()

    want, got = run("cpu"), run("default")
    for x, y in zip(jax.tree_util.tree_leaves(want), jax.tree_util.tree_leaves(got)):
        assert np.array_equal(np.asarray(x), np.asarray(y))
    assert len(set(np.asarray(want[0].n_actions).ravel().tolist())) > 3   # the noise draws made episodes differ


@pytest.mark.parametrize("noise", [NoiseConfig(prob=0.0), NoiseConfig(prob=0.3)])
def test_declared_key_use_is_the_traced_one(noise):
    """``reads_key`` (bt_compile.flow's optional leaf protocol, which spares the interpreter a trace of the whole
    step) says what the step's jaxpr says: it refers to its key, with or without noise."""
    from bt_compile import flow

    task = load_task("putting_away_Halloween_decorations")
    cap = V.capacity_bucket(task.capacity)
    world = jax.tree_util.tree_map(lambda x: x[0], V.pad_state(sample_instances(task, jax.random.PRNGKey(0), 1), cap))
    leaf = make_world_leaf(V.make_context(task, "omnigibson", noise, cap))
    args = (init_leaf_state(world), jnp.int32(3), jnp.int32(0), jnp.zeros(2, jnp.int32), jax.random.PRNGKey(1))
    assert flow._uses_key(lambda *a: leaf(*a), *args) is leaf.reads_key is True
