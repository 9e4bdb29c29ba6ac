"""Compile an expanded ``ast.Node`` tree into a ``TickProgram``: fixed-shape int32 arrays in pre-order.

Pre-order makes every subtree the contiguous index range ``[n, subtree_end[n])`` and puts the root at
index 0. Arrays are padded to a size bucket so that one jitted interpreter runs every program of that
bucket; ``stack`` adds a leading batch axis (padding all programs to the largest bucket among them).
Human-readable metadata (IDs, names) lives outside the pytree in a ``ProgramInfo``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from bt_compile import ast, nodes
from bt_compile.machine import wake as wake_mod
from bt_compile.nodes import Kind
from bt_compile.pytree import pytree_dataclass

BUCKETS = (16, 32, 64, 128, 256)
#: Number of argument slots per leaf.
A = 2
#: ``args`` value of an absent argument slot.
ARG_ABSENT = -1

#: ``param_error`` codes: BT.CPP throws "Missing parameter [...]" at the first tick of such a node.
PARAM_OK = 0
PARAM_MISSING = 1

LEAF_KINDS = (Kind.ACTION, Kind.CONDITION, Kind.STATEFUL_ACTION)
DECORATOR_KINDS = (Kind.INVERTER, Kind.FORCE_SUCCESS, Kind.FORCE_FAILURE, Kind.RETRY, Kind.REPEAT,
                   Kind.KEEP_RUNNING_UNTIL_FAILURE, Kind.RUN_ONCE, Kind.TIMEOUT, Kind.DELAY)


class CompileError(ValueError):
    """The tree cannot become a TickProgram (BT.CPP would reject it at build time, or it is too large).

    ``code`` is a stable failure class string (``unsupported_node``, ``bad_parameters``, ``too_large``).
    """

    def __init__(self, code: str, message: str, line: int = 0):
        super().__init__(message)
        self.code = code
        self.line = line


@pytree_dataclass
class TickProgram:
    """One behavior tree as padded arrays (N = bucket size; a leading batch axis when stacked).

    Index 0 is the root; padding slots have ``kind == 0`` and ``parent == -1``.
    """

    kind: jax.Array  # int32[N]   nodes.Kind of each node, 0 = padding
    parent: jax.Array  # int32[N]   parent index, -1 for the root and padding
    position: jax.Array  # int32[N]   index of the node among its parent's children
    n_children: jax.Array  # int32[N]
    subtree_end: jax.Array  # int32[N]   one past the last node of the subtree rooted here
    depth: jax.Array  # int32[N]   root = 0
    param: jax.Array  # int32[N, 2] per kind: Retry num_attempts | Repeat num_cycles |
    #                   Parallel (success_count, failure_count) | ParallelAll max_failures |
    #                   RunOnce then_skip | Timeout/Delay/Sleep msec
    param_error: jax.Array  # int32[N]   PARAM_MISSING: the node raises ERROR when ticked
    leaf_id: jax.Array  # int32[N]   primitive / condition / scripted symbol id from resolve_leaf, -1 else
    args: jax.Array  # int32[N, A] resolved argument ids, ARG_ABSENT = -1
    n_nodes: jax.Array  # int32[]    number of real nodes
    wake_bound: jax.Array  # int32[]    wake-ups one tick may need (machine/wake.py, -1: unbounded), from the host

    @property
    def size(self) -> int:
        """The bucket N (static)."""
        return self.kind.shape[-1]


@dataclass(frozen=True)
class ProgramInfo:
    """Per-node metadata in pre-order, kept outside the pytree (for traces and diagnostics)."""

    ids: tuple[str, ...]  # registered node ID (``GRASP``, ``Sequence``...)
    names: tuple[str, ...]  # instance name (``name`` attribute, else the ID)
    kinds: tuple[int, ...]
    lines: tuple[int, ...]
    bucket: int

    @property
    def leaves(self) -> tuple[int, ...]:
        """Indices of user leaves (the nodes that call the leaf function)."""
        return tuple(i for i, k in enumerate(self.kinds) if k in LEAF_KINDS)


def bucket_for(n_nodes: int) -> int:
    """The smallest bucket that holds ``n_nodes`` nodes (CompileError ``too_large`` if none)."""
    for b in BUCKETS:
        if n_nodes <= b:
            return b
    raise CompileError("too_large", f"tree has {n_nodes} nodes; the largest bucket is {BUCKETS[-1]}")


def _parse_int(node: ast.Node, port: str, value: str, *, unsigned: bool = False) -> int:
    v = value.strip()
    if v.startswith("{") and v.endswith("}"):
        raise CompileError("unsupported_node", f"{node.id}: blackboard port {port}={value!r} is not supported",
                           node.line)
    try:
        out = int(v)
    except ValueError:
        try:  # BT.CPP accepts e.g. delay_msec="1.5" (lenient conversion): truncate
            out = int(float(v))
        except ValueError:
            raise CompileError("bad_parameters", f"{node.id}: {port}={value!r} is not an integer", node.line)
    if unsigned and out < 0:
        raise CompileError("bad_parameters", f"{node.id}: {port}={value!r} must be unsigned", node.line)
    return out


def _parse_bool(node: ast.Node, port: str, value: str) -> int:
    v = value.strip().lower()
    if v in ("true", "1"):
        return 1
    if v in ("false", "0"):
        return 0
    raise CompileError("bad_parameters", f"{node.id}: {port}={value!r} is not a bool", node.line)


def _builtin_params(node: ast.Node, kind: Kind) -> tuple[tuple[int, int], int]:
    """(param pair, param_error) of a builtin node from its attributes (defaults per nodes.BUILTINS)."""
    missing = PARAM_OK

    def get_int(port, default=None, unsigned=False):
        nonlocal missing
        raw = node.attr(port, default)
        if raw is None:
            missing = PARAM_MISSING
            return 0
        return _parse_int(node, port, raw, unsigned=unsigned)

    if kind == Kind.RETRY:
        p = (get_int("num_attempts"), 0)
    elif kind == Kind.REPEAT:
        p = (get_int("num_cycles"), 0)
    elif kind == Kind.PARALLEL:
        p = (get_int("success_count", "-1"), get_int("failure_count", "1"))
    elif kind == Kind.PARALLEL_ALL:
        p = (get_int("max_failures", "1"), 0)
    elif kind == Kind.RUN_ONCE:
        p = (_parse_bool(node, "then_skip", node.attr("then_skip", "true")), 0)
    elif kind in (Kind.TIMEOUT, Kind.SLEEP):
        p = (get_int("msec", unsigned=True), 0)
    elif kind == Kind.DELAY:
        p = (get_int("delay_msec", unsigned=True), 0)
    else:
        p = (0, 0)
    return p, missing


def _flatten(root: ast.Node) -> list[tuple[ast.Node, int, int, int]]:
    """Pre-order list of (node, parent index, child position, depth)."""
    out: list[tuple[ast.Node, int, int, int]] = []

    def visit(n: ast.Node, parent: int, pos: int, depth: int):
        me = len(out)
        out.append((n, parent, pos, depth))
        for i, c in enumerate(n.children):
            visit(c, me, i, depth + 1)

    # iterative guard against Python recursion limits on absurdly deep trees
    if sum(1 for _ in root.walk()) > BUCKETS[-1]:
        raise CompileError("too_large", f"tree has more than {BUCKETS[-1]} nodes")
    visit(root, -1, 0, 0)
    return out


def _leaf_args(node: ast.Node, resolve_arg: Callable[[str, str], int]) -> list[int]:
    args = [ARG_ABSENT] * A
    ports = [(k, v) for k, v in node.attrs if k != "name" and k != "ID" and not k.startswith("_")]
    for i, (k, v) in enumerate(ports[:A]):
        args[i] = int(resolve_arg(k, v))
    return args


def compile_tree(root: ast.Node, *, resolve_leaf: Callable[[ast.Node], tuple[int, int]],
                 resolve_arg: Callable[[str, str], int] = lambda k, v: ARG_ABSENT,
                 bucket: int | None = None) -> TickProgram:
    """Compile an expanded tree (no SubTrees) into a ``TickProgram``.

    Builtin node types map through ``nodes.BUILTINS``; every other node is a user leaf and
    ``resolve_leaf(node) -> (Kind, leaf_id)`` names its leaf kind (ACTION / CONDITION /
    STATEFUL_ACTION) and id. ``resolve_arg(attr_name, value) -> int`` turns each port attribute of a user
    leaf (document order, at most ``A``) into an argument id. Raises ``CompileError``.
    """
    return _compile(root, resolve_leaf, resolve_arg, bucket)[0]


def compile_with_info(root: ast.Node, *, resolve_leaf, resolve_arg=lambda k, v: ARG_ABSENT,
                      bucket: int | None = None, host: bool = False) -> tuple[TickProgram, ProgramInfo]:
    """``compile_tree`` plus the ``ProgramInfo`` (IDs, names) of the same pre-order layout.

    ``host=True`` leaves the arrays as numpy (no device transfer): batch builders that ``stack``
    thousands of programs use it, since one transfer per stacked field is far cheaper than one per
    program and field.
    """
    return _compile(root, resolve_leaf, resolve_arg, bucket, host=host)


def _compile(root, resolve_leaf, resolve_arg, bucket, host=False):
    flat = _flatten(root)
    n = len(flat)
    size = bucket_for(n) if bucket is None else int(bucket)
    if n > size:
        raise CompileError("too_large", f"tree has {n} nodes; bucket {size} is too small")
    kind = np.zeros(size, np.int32)
    parent = np.full(size, -1, np.int32)
    position = np.zeros(size, np.int32)
    n_children = np.zeros(size, np.int32)
    subtree_end = np.zeros(size, np.int32)
    depth = np.zeros(size, np.int32)
    param = np.zeros((size, 2), np.int32)
    param_error = np.zeros(size, np.int32)
    leaf_id = np.full(size, -1, np.int32)
    args = np.full((size, A), ARG_ABSENT, np.int32)
    ids, names, kinds, lines = [], [], [], []
    for i, (node, par, pos, dep) in enumerate(flat):
        builtin = nodes.BUILTINS.get(node.id)
        if node.tag == "SubTree" or node.id == "SubTree":
            raise CompileError("unsupported_node", "SubTree must be expanded before compilation", node.line)
        if builtin is not None:
            if builtin.kind is None:
                raise CompileError("unsupported_node", f"{node.id} needs the blackboard model", node.line)
            k = Kind(builtin.kind)
            if builtin.category == nodes.DECORATOR and len(node.children) != 1:
                raise CompileError("unsupported_node", f"decorator {node.id} must have exactly 1 child", node.line)
            if builtin.category == nodes.CONTROL and len(node.children) < 1:
                raise CompileError("unsupported_node", f"control {node.id} must have at least 1 child", node.line)
            (param[i, 0], param[i, 1]), param_error[i] = _builtin_params(node, k)
        else:
            k, lid = resolve_leaf(node)
            k = Kind(int(k))
            if k not in LEAF_KINDS:
                raise CompileError("unsupported_node", f"resolve_leaf gave non-leaf kind {k!r} for {node.id}",
                                   node.line)
            leaf_id[i] = int(lid)
            args[i] = _leaf_args(node, resolve_arg)
        if (builtin is None or builtin.category == nodes.LEAF) and node.children:
            raise CompileError("unsupported_node", f"leaf {node.id} must not have children", node.line)
        kind[i], parent[i], position[i], depth[i] = int(k), par, pos, dep
        n_children[i] = len(node.children)
        ids.append(node.id)
        names.append(node.name)
        kinds.append(int(k))
        lines.append(node.line)
    # subtree_end: pre-order => end of i is the first j > i with depth[j] <= depth[i]
    for i in range(n):
        j = i + 1
        while j < n and depth[j] > depth[i]:
            j += 1
        subtree_end[i] = j
    prog = TickProgram(kind=kind, parent=parent, position=position, n_children=n_children,
                       subtree_end=subtree_end, depth=depth, param=param, param_error=param_error,
                       leaf_id=leaf_id, args=args, n_nodes=np.asarray(n, np.int32),
                       wake_bound=np.asarray(wake_mod.wake_bound(kind, parent, param, n_children, n), np.int32))
    if not host:
        prog = jax.tree_util.tree_map(jnp.asarray, prog)
    info = ProgramInfo(tuple(ids), tuple(names), tuple(kinds), tuple(lines), size)
    return prog, info


def pad(program: TickProgram, size: int) -> TickProgram:
    """Re-pad an unbatched program to a larger bucket ``size``."""
    n = program.size
    if size == n:
        return program
    if size < n:
        raise ValueError(f"cannot shrink a program of bucket {n} to {size}")
    extra = size - n

    def grow(x, fill):
        widths = [(0, extra)] + [(0, 0)] * (x.ndim - 1)
        return (np.pad if isinstance(x, np.ndarray) else jnp.pad)(x, widths, constant_values=fill)

    return program.replace(kind=grow(program.kind, 0), parent=grow(program.parent, -1),
                           position=grow(program.position, 0), n_children=grow(program.n_children, 0),
                           subtree_end=grow(program.subtree_end, 0), depth=grow(program.depth, 0),
                           param=grow(program.param, 0), param_error=grow(program.param_error, 0),
                           leaf_id=grow(program.leaf_id, -1), args=grow(program.args, ARG_ABSENT))


def stack(programs: Sequence[TickProgram]) -> TickProgram:
    """Stack unbatched programs along a new leading axis, padding all to the largest bucket among them."""
    if not programs:
        raise ValueError("stack() needs at least one program")
    size = max(p.size for p in programs)
    padded = [pad(p, size) for p in programs]
    # host (numpy) programs stack on the host and transfer once per field
    return jax.tree_util.tree_map(lambda *xs: jnp.asarray(np.stack(xs)) if all(isinstance(x, np.ndarray) for x in xs)
                                  else jnp.stack(xs), *padded)


def ticks_for_msec(msec, tick_ms: int):
    """Deterministic timer model (btcpp-semantics.md §6): K(m) = ceil(m / tick_ms) ticks (integer maths)."""
    tick_ms = int(tick_ms)
    if tick_ms <= 0:
        raise ValueError("tick_ms must be a positive integer")
    if isinstance(msec, (int, np.integer)):
        return -(-int(msec) // tick_ms)
    msec = jnp.asarray(msec, jnp.int32)
    return (msec + (tick_ms - 1)) // tick_ms
