"""mjx_world.state's bit rows: ``pack`` / ``unpack`` agree between NumPy and JAX, and JAX's pack is elementwise."""
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_world.state import bit, pack, unpack, words


@pytest.mark.parametrize("shape", [(1,), (5,), (32,), (33,), (3, 32), (2, 13, 40), (4, 70), (2, 3, 96)])
def test_pack_numpy_and_jax_agree_and_unpack_inverts(shape):
    rng = np.random.default_rng(sum(shape))
    for p in (0.0, 0.5, 1.0):
        m = rng.random(shape) < p
        want = pack(m)
        assert isinstance(want, np.ndarray) and want.dtype == np.uint32 and want.shape == shape[:-1] + (words(shape[-1]),)
        got = jax.jit(pack)(jnp.asarray(m))
        assert got.dtype == jnp.uint32
        np.testing.assert_array_equal(np.asarray(got), want)
        np.testing.assert_array_equal(np.asarray(unpack(got, shape[-1])), m)
        np.testing.assert_array_equal(unpack(want, shape[-1]), m)
    if shape[-1] <= 64:     # the top bit of a word (bit 31) is set where it should be
        i = shape[-1] - 1
        np.testing.assert_array_equal(np.asarray(bit(i, shape[-1])), pack(np.arange(shape[-1]) == i))


def test_jax_pack_is_elementwise():
    """Under ``vmap`` (the hot loop) a pack must not be a reduction: XLA's GPU emitted the step's packs, fused
    with the fields around them, as one slow row-reduction fusion (docs/measurements.md, 2026-12-24 night)."""
    hlo = jax.jit(jax.vmap(pack)).lower(jnp.zeros((8, 32), bool)).as_text()
    assert "stablehlo.or" in hlo and "reduce" not in hlo
