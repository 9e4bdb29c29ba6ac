"""The (model, prompt) groups a report shows, in the corpus' model order, and their labels."""
from __future__ import annotations

from ..thesis.corpus import _model_order, display_name


def group_label(model: str, cond: str) -> str:
    return f"{display_name(model)} / {cond}"


def model_groups(df) -> list[tuple[str, str]]:
    pairs = {(m, c) for m, c in zip(df["model"], df["condition"])}
    return sorted(pairs, key=lambda p: (_model_order(p[0]), p[1]))
