"""The thesis' Primitive Action Library data the labels are written with (``bt_compile/data``: XML comment
templates, synonyms, solitary variants, two-parameter placement forms), and the placement primitives."""
from __future__ import annotations

import json
from importlib import resources


PLACEMENTS = frozenset({"PLACE_INSIDE", "PLACE_ON_TOP", "PLACE_NEXT_TO", "PLACE_UNDER"})


def library_data(name: str) -> dict:
    return json.loads(resources.files("bt_compile").joinpath("data", name).read_text(encoding="utf-8"))


COMMENTS = library_data("comment_templates.json")["templates"]

SYNONYMS = {k: tuple(v["synonyms"]) for k, v in library_data("synonyms.json")["primitives"].items()}

SOLITARY = {k: tuple(v) for k, v in library_data("solitary.json")["primitives"].items()}

TWO_PARAMS = library_data("two_params.json")["primitives"]
