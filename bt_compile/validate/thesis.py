"""The thesis executor's factory (``thesis_executor`` dialect): the tags it builds, the parameters it converts,
and the BT.CPP node(s) that behave like each of its nodes when every action completes synchronously."""
from __future__ import annotations

from .. import ast
from .context import Ctx
from .literals import py_float, py_int


#: Tag -> behaviour of the thesis executor's factory.
THESIS_CONTROL = ("Sequence", "Fallback", "Parallel")

THESIS_DECORATOR = ("RetryUntilSuccessful", "Timeout")

THESIS_RAISING = ("ForceSuccess", "ForceFailure", "Inverter")

#: Parameters the thesis executor converts when it builds the node: tag -> (attribute, Python conversion).
THESIS_PARAM = {"RetryUntilSuccessful": ("num_attempts", py_int), "Timeout": ("timeout_sec", py_float),
                "Parallel": ("success_threshold", py_int)}


def thesis_param(n: ast.Node, key: str, conv, ctx: Ctx):
    """The executor's ``int(params.get(key, default))`` / ``float(...)`` on the RAW attribute."""
    raw = n.attr(key)
    if raw is None:
        return None, True
    val = conv(raw)
    if val is None:
        fn = "int" if conv is py_int else "float"
        ctx.err("bad_parameter_value", f"{n.tag} {key}={raw!r}: {fn}() raises, so the executor's parse fails",
                n.line, blocking=True)
        return None, False
    return val, True


def thesis_equivalent(tag, value, kids, keep, line, ctx) -> ast.Node:
    """The BT.CPP node(s) behaving like the thesis executor's ``tag`` when every action completes
    synchronously (its actions block the simulator), with ``value`` its converted parameter."""
    if tag in ("Sequence", "Fallback"):
        if not kids:
            ctx.warn("child_count", f"<{tag}> without children: the executor returns "
                     f"{'SUCCESS' if tag == 'Sequence' else 'FAILURE'}", line)
            return always(tag == "Sequence", line)
        return ast.Node(tag=tag, id=tag, attrs=keep, children=kids, line=line)
    if tag in THESIS_DECORATOR:
        if not kids:
            ctx.warn("child_count", f"<{tag}> without a child: the executor returns FAILURE", line)
            return always(False, line)
        if len(kids) > 1:
            ctx.warn("ignored_children", f"<{tag}>: only the first child is ticked", line)
        if tag == "Timeout":
            if value is not None and not (value > 0 or value != value):
                ctx.warn("bad_parameter_value", f"Timeout timeout_sec={value}: fires before the child is ticked",
                         line)
                return always(False, line)
            return kids[0]  # actions block, so the wall-clock check never fires: transparent
        n_att = value if value is not None and value > 0 else -1
        return ast.Node(tag=tag, id=tag, attrs=keep + (("num_attempts", str(n_att)),), children=kids[:1], line=line)
    # Parallel: ticks every child (actions block), then compares successes with the threshold
    forced = tuple(ast.Node(tag="ForceSuccess", id="ForceSuccess", children=(k,), line=k.line) for k in kids)
    if value is None or value <= 0:
        ctx.warn("thesis_parallel_threshold", "Parallel without success_threshold: the executor counts children "
                 "before they exist, so it always succeeds", line)
        return ast.Node(tag="Sequence", id="Sequence", attrs=keep, children=forced or (always(True, line),),
                        line=line)
    if value > len(kids):
        return ast.Node(tag="Sequence", id="Sequence", attrs=keep, children=forced + (always(False, line),),
                        line=line)
    return ast.Node(tag="ParallelAll", id="ParallelAll",
                    attrs=keep + (("max_failures", str(len(kids) - value + 1)),), children=kids, line=line)


def always(success: bool, line: int) -> ast.Node:
    name = "AlwaysSuccess" if success else "AlwaysFailure"
    return ast.Node(tag=name, id=name, line=line)
