"""The evaluator's host side: which rows run on which path, and the host arrays a chunk's verdict lands in."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_world import evaluate as V


@pytest.mark.parametrize("seed", range(6))
def test_path_rows_are_the_rows_of_the_programs_on_that_path(seed):
    """``_path_rows`` (blocks of ``m`` rows per program) == the per-row selection it replaced, in order."""
    rng = np.random.default_rng(seed)
    s, m = int(rng.integers(1, 9)), int(rng.integers(1, 40))
    on_flow = rng.random(s) < [0.0, 1.0, 0.5, 0.5, 0.2, 0.8][seed]
    rows = np.arange(s * m, dtype=np.int32)
    for use_flow in (False, True):
        got = V._path_rows(on_flow, m, use_flow)
        want = rows[on_flow[rows // m] == use_flow]
        assert got.dtype == np.int32 and np.array_equal(got, want)


@pytest.mark.parametrize("reserve", [False, True])
def test_host_rows_widen_exactly_with_or_without_reserved_arrays(reserve):
    """Chunks of narrowed fields land widened to int32 (values exact, writable), the last chunk's padding rows
    dropped, whether the arrays were reserved (pages touched while the device runs) or made by the first take."""
    rng = np.random.default_rng(0)
    k, step = 21, 8
    full = {"status": rng.integers(-128, 128, k).astype(np.int8), "node": rng.integers(-2 ** 15, 2 ** 15, k).astype(np.int16),
            "ticks": rng.integers(0, 2 ** 31 - 1, k).astype(np.int32), "terms": rng.random((k, 3)) < 0.5}
    pad = lambda x: np.concatenate([x, np.repeat(x[-1:], -(-k // step) * step - k, 0)])
    chunks = [{n: jnp.asarray(pad(x)[lo:lo + step]) for n, x in full.items()} for lo in range(0, k + step - 1, step)]
    host = V._HostRows(k)
    if reserve:
        host.reserve(chunks[0])
        assert all(np.all(a == 0) for a in jax.tree_util.tree_leaves(host.out))
    for c, tree in enumerate(chunks):
        host.take(c * step, tree)
    for n, x in full.items():
        got = host.out[n]
        assert got.dtype == (np.int32 if x.dtype in (np.int8, np.int16) else x.dtype) and got.flags.writeable
        assert got.shape == x.shape and np.array_equal(got, x)


def test_pack_tree_round_trips_programs_and_flow_tables():
    """pack_tree: one buffer per dtype; unpack_tree gives every leaf back (dtype, shape, values), on the host and
    inside jit (the runner unpacks its argument there)."""
    tree = {"a": np.arange(12, dtype=np.int32).reshape(3, 4), "b": np.array([True, False, True]),
            "c": (np.int8(-3) * np.ones((2, 2, 2), np.int8), np.zeros((0, 5), np.int32)), "d": np.float32(1.5)}
    packed = V.pack_tree(tree)
    assert len(packed.buffers) == 4 and len(jax.tree_util.tree_leaves(packed)) == 4
    for got in (V.unpack_tree(packed), jax.jit(V.unpack_tree)(jax.device_put(packed))):
        for x, y in zip(jax.tree_util.tree_leaves(tree), jax.tree_util.tree_leaves(got)):
            assert np.asarray(y).dtype == np.asarray(x).dtype and np.asarray(y).shape == np.shape(x)
            assert np.array_equal(np.asarray(y), x)
        assert jax.tree_util.tree_structure(got) == jax.tree_util.tree_structure(tree)
