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


@pytest.mark.parametrize("o", [5, 32, 40])
def test_flag_and_set_flag_agree_with_the_unpacked_unary_view(o):
    """``flag`` reads one bit of the unary bit rows with array indexing's rules (negative counts from the end,
    out of range is clamped), as ``state.unary[slot, a]`` does; ``set_flag`` writes one bit where ``on`` and
    nothing for a slot out of range, as ``.at[slot, a].set`` with ``mode="drop"`` would; both under jit."""
    from mjx_world.state import empty_state, flag, set_flag
    rng = np.random.default_rng(o)
    nu = empty_state(o).flags.shape[0]
    u = rng.random((nu, o)) < 0.5
    s = empty_state(o).replace(unary=jnp.asarray(u))
    assert s.flags.shape == (nu, words(o)) and s.flags.dtype == jnp.uint32
    np.testing.assert_array_equal(np.asarray(s.unary), u)
    read = jax.jit(flag)
    for slot in (0, 3, nu - 1, -1, nu + 2):
        for a in (0, 1, o - 1, -1, -o, o + 7):
            want = u[np.clip(slot if slot >= 0 else slot + nu, 0, nu - 1), np.clip(a if a >= 0 else a + o, 0, o - 1)]
            assert bool(read(s, jnp.int32(slot), jnp.int32(a))) == want, (slot, a)
    slots, cols = jnp.arange(nu)[:, None], jnp.arange(o)[None, :]
    np.testing.assert_array_equal(np.asarray(flag(s, slots, cols)), u)          # broadcasts
    write = jax.jit(set_flag)
    for slot, a, value, on in [(2, 0, True, True), (2, o - 1, False, True), (0, 3 % o, True, False),
                               (nu, 1, True, True), (-1, 1, True, True)]:
        f = write(s.flags, jnp.int32(slot), jnp.int32(a), jnp.asarray(value), jnp.asarray(on))
        want = u.copy()
        if on and 0 <= slot < nu:
            want[slot, a] = value
        np.testing.assert_array_equal(np.asarray(unpack(f, o)), want, err_msg=str((slot, a, value, on)))
