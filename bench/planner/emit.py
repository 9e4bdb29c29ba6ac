"""Plans as BehaviorTree.CPP v4 XML (Sequence, Fallback, RetryUntilSuccessful and Action only: the thesis
executor's set), naming objects the way the thesis' models did: BDDL generic names such as ``radio_receiver``
when the world's name resolution maps them back to the same object, else instance ids."""
from __future__ import annotations

import re
from xml.sax.saxutils import quoteattr

from mjx_world import names

VARIANTS = ("plain", "retry", "fallback")


# ------------------------------------------------------------------------------------------ XML
def _resolve(task, name: str, profile: str) -> int:
    """The slot the world's name resolution (:func:`mjx_world.names.resolve_name`) gives ``name``."""
    return int(names.resolve_name(task, name, profile=profile))


def object_name(task, slot: int, profile: str = "omnigibson") -> str:
    """How the plan names ``slot``, as the thesis' models did: the BDDL generic name (``radio_receiver``), or
    ``generic_<n>`` (``can_of_soda_2``) when the task has several of that kind, provided the world's name
    resolution maps it back to this slot under ``profile``; else the BDDL instance id (``cabinet.n.01_2``)."""
    inst = task.object_names[slot]
    generic = task.generic_names[slot]
    m = re.match(r"^.+_(\d+)$", inst)
    indexed = [f"{generic}_{m.group(1)}"] if m else []
    siblings = sum(1 for i, g in enumerate(task.generic_names) if g == generic and task.task_mask[i])
    cands = (indexed + [generic] if siblings > 1 else [generic] + indexed) + [inst]
    for c in cands:
        if c and _resolve(task, c, profile) == slot:
            return c
    return inst


def _action(prim: str, name: str | None, indent: str) -> str:
    obj = "" if name is None else f" obj={quoteattr(name)}"
    return f'{indent}<Action ID="{prim}"{obj}/>'


def _wrap(prim: str, name: str | None, held: str | None, variant: str, indent: str) -> list[str]:
    """One primitive as XML lines under ``variant``: plain, Retry around GRASP, or a Fallback recovery."""
    inner = indent + "  "
    if variant == "retry" and prim == "GRASP":
        return [f'{indent}<RetryUntilSuccessful num_attempts="3">', _action(prim, name, inner),
                f"{indent}</RetryUntilSuccessful>"]
    if variant == "fallback" and name is not None and prim != "NAVIGATE_TO":
        # alternative: navigate again and retry; a failed placement (object dropped) re-grasps it first
        alt = [_action("NAVIGATE_TO", name, inner + "  ")]
        if prim.startswith("PLACE_") and held is not None:
            alt = [_action("NAVIGATE_TO", held, inner + "  "), _action("GRASP", held, inner + "  ")] + alt
        return [f"{indent}<Fallback>", _action(prim, name, inner), f"{inner}<Sequence>", *alt,
                _action(prim, name, inner + "  "), f"{inner}</Sequence>", f"{indent}</Fallback>"]
    return [_action(prim, name, indent)]


def to_xml(named: list[tuple[str, str | None]], variant: str = "plain") -> str:
    """A BT.CPP v4 document: MainTree = Sequence of ``named`` actions, structured per ``variant``."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; expected one of {VARIANTS}")
    lines = ['<root BTCPP_format="4" main_tree_to_execute="MainTree">', '  <BehaviorTree ID="MainTree">',
             "    <Sequence>"]
    held: str | None = None  # what the plan holds when a placement runs (re-grasped by its Fallback)
    for prim, name in named:
        lines += _wrap(prim, name, held, variant, "      ")
        if prim == "GRASP":
            held = name
    lines += ["    </Sequence>", "  </BehaviorTree>", "</root>"]
    return "\n".join(lines) + "\n"


