"""The relation slots the primitives use and the edit of the relations one step makes.

The relations are bit rows (``WorldState.rel``: uint32[NB, O, W], :mod:`mjx_world.state`). An effect changes
them only in a few rows and columns, so it is described by a small :class:`_Edit` (bit rows uint32[NB, W]);
a step selects among the edits of its possible outcomes (effect / release on failure / nothing) and applies the
chosen one in a single elementwise pass over the bit rows (:func:`_apply_edit`). Also the small helpers every effect and check uses (one-hot slots, masked gathers,
selects of the small state fields).
"""
from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile.platform import by_platform
from bt_compile.pytree import pytree_dataclass
from mjx_world.predicates import BINARY_SLOT, UNARY_SLOT
from mjx_world.state import WorldState, bit, col, in_scene, pack, unpack, words

#: Support and contact relations of an object (cleared when it is grasped or placed elsewhere).
SUPPORT = ("inside", "ontop", "nextto", "under", "touching", "overlaid", "attached", "draped")
_SUPPORT_SLOTS = np.array([BINARY_SLOT[p] for p in SUPPORT])
_CONTAIN_SLOTS = np.array([BINARY_SLOT["inside"], BINARY_SLOT["ontop"]])
_INSIDE, _ONTOP, _NEXTTO, _UNDER = (BINARY_SLOT[p] for p in ("inside", "ontop", "nextto", "under"))
_TOUCHING, _OVERLAID, _ATTACHED, _DRAPED = (BINARY_SLOT[p] for p in ("touching", "overlaid", "attached", "draped"))
_COVERED, _SATURATED = BINARY_SLOT["covered"], BINARY_SLOT["saturated"]
_CONTAINS, _FILLED, _INSOURCE = BINARY_SLOT["contains"], BINARY_SLOT["filled"], BINARY_SLOT["insource"]
_OPEN, _CLOSED, _TOGGLED, _SLICED = (UNARY_SLOT[p] for p in ("open", "closed", "toggled_on", "sliced"))
_FOLDED, _UNFOLDED, _FUTURE = UNARY_SLOT["folded"], UNARY_SLOT["unfolded"], UNARY_SLOT["future"]
#: unary slot -> the slot a unary effect sets to the opposite value (open/closed, folded/unfolded), -1: none
_MIRROR = np.full(len(UNARY_SLOT), -1, np.int32)
_MIRROR[[_OPEN, _FOLDED, _UNFOLDED]] = [_CLOSED, _UNFOLDED, _FOLDED]


def _onehot(i, o):
    """bool[O]: slot ``i`` (no slot when ``i`` is out of range)."""
    return jnp.arange(o) == i


def _take(mask: np.ndarray, i):
    """``mask[i]`` for a traced ``i``; False when out of range."""
    m = jnp.asarray(mask)
    return jnp.where((i >= 0) & (i < m.shape[0]), m[jnp.clip(i, 0, m.shape[0] - 1)], False)


_valid = in_scene


def _contents(state: WorldState, a):
    """bool[O]: objects directly inside / on top of ``a``."""
    return (col(state, _INSIDE, a) | col(state, _ONTOP, a)) & _valid(state, a)


def _at_index(i, o):
    """The slot a ``.at[i]`` scatter writes for a traced ``i`` (negative indices wrap once; a result outside
    [0, O) writes nothing, i.e. matches no :func:`_onehot` slot)."""
    return jnp.where(i < 0, i + o, i)


_NB = len(BINARY_SLOT)
_SUP = np.zeros(_NB, bool)
_SUP[_SUPPORT_SLOTS] = True
_NSUP = len(SUPPORT)
assert list(_SUPPORT_SLOTS) == list(range(_NSUP))   # the support slots lead the binary axis
_SYM = np.zeros(_NB, bool)
_SYM[[BINARY_SLOT["nextto"], BINARY_SLOT["touching"]]] = True


@pytree_dataclass
class _Edit:
    """``binary'[s, x, y]``: ((sup[s] & copy_rows[x]) ? template[s, y] : binary[s, x, y]) with
    ``clear_rows[s, x]`` / ``clear_cols[s, y]`` cleared, then ``set_row[s, y]`` set in row ``set_x`` and
    ``set_col[s, x]`` set in column ``set_y`` (``sup`` = the support slots :data:`SUPPORT`). Every mask is a
    bit row over objects (:func:`mjx_world.state.pack`; uint32[NB, W], ``copy_rows`` uint32[W]): the edits of a
    step's outcomes are selected at that size."""

    copy_rows: jax.Array   # uint32[W]      rows x that take the template
    template: jax.Array    # uint32[NB, W]  over y
    clear_rows: jax.Array  # uint32[NB, W]  over x
    clear_cols: jax.Array  # uint32[NB, W]  over y
    set_x: jax.Array       # int32[]  (no slot when outside [0, O))
    set_row: jax.Array     # uint32[NB, W]  over y
    set_y: jax.Array       # int32[]
    set_col: jax.Array     # uint32[NB, W]  over x
    unset_x: jax.Array     # int32[]  row whose entries ``unset_row[s, y]`` are cleared
    unset_row: jax.Array   # uint32[NB, W]  over y
    unset_rows: jax.Array  # uint32[W]      more rows (over x) whose entries ``unset_row[s, y]`` are cleared


def _if(c, bits):
    """``bits`` where ``c`` (bool[], traced) holds, else no bits."""
    return jnp.where(c, bits, jnp.uint32(0))


def _edit(o, *, copy_rows=None, template=None, clear_rows=None, clear_cols=None, set_x=-1, set_row=None,
          set_y=-1, set_col=None, unset_x=-1, unset_row=None, unset_rows=None) -> _Edit:
    z = jnp.zeros((_NB, words(o)), jnp.uint32)
    pick = lambda v: z if v is None else jnp.broadcast_to(jnp.asarray(v, jnp.uint32), z.shape)
    return _Edit(jnp.zeros(words(o), jnp.uint32) if copy_rows is None else copy_rows, pick(template),
                 pick(clear_rows), pick(clear_cols), jnp.asarray(set_x, jnp.int32), pick(set_row),
                 jnp.asarray(set_y, jnp.int32), pick(set_col), jnp.asarray(unset_x, jnp.int32), pick(unset_row),
                 jnp.zeros(words(o), jnp.uint32) if unset_rows is None else unset_rows)


def _apply_edit(rel, e: _Edit):
    """The edited bit rows uint32[NB, O, W]: one elementwise pass (the masks over x unpacked first)."""
    o = rel.shape[-2]
    zero = jnp.uint32(0)
    copy = jnp.asarray(_SUP)[:, None, None] & unpack(e.copy_rows, o)[None, :, None]
    r = jnp.where(copy, e.template[:, None, :], rel)
    r = jnp.where(unpack(e.clear_rows, o)[:, :, None], zero, r) & ~e.clear_cols[:, None, :]
    unset = _onehot(e.unset_x, o) | unpack(e.unset_rows, o)
    r = r & ~jnp.where(unset[None, :, None], e.unset_row[:, None, :], zero)
    return (r | jnp.where(_onehot(e.set_x, o)[None, :, None], e.set_row[:, None, :], zero)
            | jnp.where(unpack(e.set_col, o)[:, :, None], bit(e.set_y, o)[None, None, :], zero))


def _support_clear(a, o):
    """(clear_rows, clear_cols) removing ``a``'s support relations: a inside/ontop/nextto/under/touching *, and
    * nextto/touching a."""
    row = bit(a, o)[None, :]
    return _if(jnp.asarray(_SUP)[:, None], row), _if(jnp.asarray(_SYM)[:, None], row)


def _slot_mask(slot, mask):
    """uint32[NB, W]: the objects ``mask`` (bool[O]) in row ``slot``, nothing elsewhere."""
    return _if((jnp.arange(_NB) == slot)[:, None], pack(mask)[None, :])


def _slot_row(slot, i, o):
    """uint32[NB, W]: only (slot, i) (nothing when ``i`` is outside [0, O))."""
    return _if((jnp.arange(_NB) == slot)[:, None], bit(i, o)[None, :])


def _select(c, a, b):
    return jax.tree_util.tree_map(lambda x, y: jnp.where(c, x, y), a, b)


def _select_small(c, a: WorldState, b: WorldState) -> WorldState:
    """``_select`` of every field but ``rel``, which must be the same array in ``a`` and ``b`` (the
    relations are edited separately, see :class:`_Edit`); the result keeps ``a.rel``."""
    assert a.rel is b.rel
    return _select(c, a.replace(rel=None), b.replace(rel=None)).replace(rel=a.rel)


def _materialize(fn):
    """``fn()`` computed as the body of a one-iteration while loop: a fusion boundary. Under ``vmap`` XLA's CPU
    loop fusion evaluates a per-lane chain (scalars, the :class:`_Edit` rows) again for every element of each
    wide array it feeds (the bit rows, pose, unary), which cost ~100x the pass itself; outputs of this loop are
    buffers that the wide passes read. Keep what leaves it small: it is zero-initialised and copied out.
    ``lax.optimization_barrier`` does not do this on CPU (XLA's CPU pipeline drops it).

    On other platforms ``fn()`` is computed in place (:func:`bt_compile.platform.by_platform`, resolved when the
    runner is lowered): a GPU runs each while loop's iterations from the host, one device-to-host copy of its
    predicate each, which a loop inside the interpreter's loop pays on every event.

    ``fn`` is traced once (its jaxpr, whose constants are what it closes over) and that jaxpr is evaluated in
    both variants: tracing the effect code is most of the runner's trace time, and ``platform_dependent``
    traces both branches."""
    closed, shape = jax.make_jaxpr(fn, return_shape=True)()
    tree = jax.tree_util.tree_structure(shape)
    again = lambda: jax.tree_util.tree_unflatten(tree, jax.core.eval_jaxpr(closed.jaxpr, closed.consts))

    def on_cpu():
        init = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), shape)
        return jax.lax.while_loop(lambda c: c[1], lambda c: (again(), jnp.zeros((), bool)),
                                  (init, jnp.ones((), bool)))[0]
    return by_platform(cpu=on_cpu, default=again)
