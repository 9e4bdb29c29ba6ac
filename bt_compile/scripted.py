"""Scripted leaves for tests and the trace CLI.

A script maps a leaf ID (or instance name) to a list of statuses. Each time a leaf *instance* calls the
leaf function (sync tick, ``onStart`` or ``onRunning``) it returns the next status of its list; the last
one repeats. Cursors are per node index, so two instances of one ID advance independently. The stored
S/F rule of stateful actions (btcpp-semantics.md §1.3) is the interpreter's job: it does not call the
leaf then, so nothing is consumed.
"""
from __future__ import annotations

from typing import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile import status as st
from bt_compile.program import ProgramInfo
from bt_compile.pytree import pytree_dataclass

#: Statuses accepted in scripts: full names or BT.CPP trace letters.
_LETTERS = {"R": st.RUNNING, "S": st.SUCCESS, "F": st.FAILURE, "K": st.SKIPPED, "I": st.IDLE}


@pytree_dataclass
class ScriptState:
    """Leaf state of scripted leaves (N = program bucket, L = longest script)."""

    script: jax.Array  # int32[N, L] statuses of each leaf instance's script, padded with the last one
    length: jax.Array  # int32[N]    script length (0: not a scripted leaf)
    cursor: jax.Array  # int32[N]    calls made so far by each instance


def parse_status(value) -> int:
    """``"RUNNING"`` / ``"R"`` / ``1`` -> int status."""
    if isinstance(value, (int, np.integer)):
        return int(value)
    v = str(value).strip().upper()
    if v in _LETTERS:
        return _LETTERS[v]
    if v in st.BY_NAME:
        return st.BY_NAME[v]
    raise ValueError(f"unknown status {value!r}")


def parse_script(value) -> list[int]:
    """A list of statuses, or a string of letters like ``"RRS"``."""
    if isinstance(value, str) and all(ch in _LETTERS for ch in value.strip().upper()) and value.strip():
        return [_LETTERS[ch] for ch in value.strip().upper()]
    if isinstance(value, str):
        return [parse_status(value)]
    out = [parse_status(v) for v in value]
    if not out:
        raise ValueError("empty script")
    return out


def make_state(info: ProgramInfo, script: Mapping[str, Sequence | str], *, by: str = "id",
               missing: Sequence[int] = (st.SUCCESS,), width: int | None = None, host: bool = False) -> ScriptState:
    """Scripted leaf state for a compiled program.

    ``by="id"`` keys the script by registered leaf ID, ``by="name"`` by instance name; leaves absent
    from the script use ``missing`` (default: always SUCCESS). ``width`` pads scripts to a common L.
    ``host=True`` keeps numpy arrays (for ``stack``ing many states with one device transfer).
    """
    if by not in ("id", "name"):
        raise ValueError("by must be 'id' or 'name'")
    keys = info.ids if by == "id" else info.names
    rows: dict[int, list[int]] = {}
    for i in info.leaves:
        raw = script.get(keys[i])
        rows[i] = parse_script(raw) if raw is not None else [int(s) for s in missing]
    L = max([len(r) for r in rows.values()] + [1])
    L = max(L, width or 0)
    arr = np.full((info.bucket, L), st.SUCCESS, np.int32)
    length = np.zeros(info.bucket, np.int32)
    for i, r in rows.items():
        arr[i, :len(r)] = r
        arr[i, len(r):] = r[-1]
        length[i] = len(r)
    out = ScriptState(script=arr, length=length, cursor=np.zeros(info.bucket, np.int32))
    return out if host else jax.tree_util.tree_map(jnp.asarray, out)


def widen(state: ScriptState, width: int, bucket: int | None = None) -> ScriptState:
    """Pad a state's scripts to ``width`` columns (repeating each last status) and nodes to ``bucket``
    (numpy arrays: a host-side step of ``stack``)."""
    arr = np.asarray(state.script)
    n, L = arr.shape
    bucket = n if bucket is None else bucket
    if width < L or bucket < n:
        raise ValueError("widen cannot shrink")
    out = np.full((bucket, width), st.SUCCESS, np.int32)
    out[:n, :L] = arr
    out[:n, L:] = arr[:, -1:]
    length = np.zeros(bucket, np.int32)
    length[:n] = np.asarray(state.length)
    return ScriptState(script=out, length=length, cursor=np.zeros(bucket, np.int32))


#: ``stack`` pads script widths to a power of two of at least this, so batches of short scripts share
#: one shape (one compilation of a jitted runner).
MIN_WIDTH = 8


def stack(states: Sequence[ScriptState], bucket: int | None = None) -> ScriptState:
    """Stack states along a new leading axis (common bucket and script width, a power of two >= MIN_WIDTH)."""
    width = MIN_WIDTH
    while width < max(s.script.shape[1] for s in states):
        width *= 2
    bucket = max([s.script.shape[0] for s in states] + [bucket or 0])
    wide = [widen(s, width, bucket) for s in states]
    return jax.tree_util.tree_map(lambda *xs: jnp.asarray(np.stack(xs)), *wide)


def leaf_fn(state: ScriptState, node, primitive, args, key):
    """The scripted leaf function (interpreter protocol): next status of this instance's script."""
    del primitive, args, key
    n_nodes, n_cols = state.script.shape
    mine = jnp.arange(n_nodes) == node
    row = jnp.sum(jnp.where(mine[:, None], state.script, 0), axis=0)  # int32[L]
    i = jnp.clip(jnp.minimum(state.cursor[node], state.length[node] - 1), 0, n_cols - 1)
    status = jnp.where(state.length[node] > 0, jnp.sum(jnp.where(jnp.arange(n_cols) == i, row, 0)), st.SUCCESS)
    return state.replace(cursor=state.cursor + mine.astype(jnp.int32)), status.astype(jnp.int32)
