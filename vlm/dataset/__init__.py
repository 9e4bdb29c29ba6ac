"""A simulator-verified training set in the thesis' two-turn format (§4.1): ``python -m vlm.dataset``.

    python -m vlm.dataset --tasks carrying_in_groceries,picking_up_trash,... --instances N --out DIR
        [--no-images] [--profile omnigibson|strict] [--prompt cot|zero-shot] [--seed S]

Where the thesis asked GPT-5-mini for linear trees and accepted them on a schema check, here every label is
*executed*: for each activity and each of N instances (instance 0 = the canonical one, the others drawn by
``mjx_world.generator.sample_instances``) the symbolic planner (``bench.planner``) plans from that instance,
and the base tree plus its augmentations are compiled with bt_compile (BT.CPP v4 dialect, lenient lexicon)
and run by ``mjx_world.evaluate.evaluate`` on that very instance; a record is written only if the tree
returns SUCCESS and the BDDL goal holds.

Records (one JSON line each, ``train.jsonl`` / ``val.jsonl`` / ``test.jsonl``, split *by activity* so no
activity of val/test is seen in training) are what ``vlm.finetune.read_dataset`` reads::

    {"id", "image": "images/<id>.png" | null, "messages": [
        {"role": "user", "content": [{"type": "image"}, {"type": "text", "text": PROMPT}]},
        {"role": "assistant", "content": [{"type": "text", "text": SCENE_ANALYSIS_YAML + "Plan:\\n" + XML}]}],
     "activity", "instance", "split", "structure": [...], "lexical": [...], "bt_xml", "canonical_actions",
     "verified": true}

With ``--no-images`` records carry ``"image": null``: fine for text-only checks and vlm.evaluate, but
vlm.finetune's Collator opens every record's image, so train on a dataset built with images.

Augmentation is the thesis' (§4.1.4-4.1.5), done by rules instead of an LLM:

* structural (dual: tree *and* prompt change together): Retry (RetryUntilSuccessful around GRASP),
  Fallback (a placement or state change with a re-grasp / re-approach Plan B), Timeout (the plan under a
  Timeout), Condition (a ``Condition`` check before acting, with an ``Allowed Conditions`` list) and SubTree
  (each pick-and-place as its own BehaviorTree), singly or two combined; each adds its instruction phrase
  and its CONSTRAINT line;
* lexical (in place, on about half the episodes): synonyms, solitary variants (5 %) and two-parameter
  placement forms (the held object from the latest GRASP), from ``bt_compile/data`` (the thesis' library),
  with the XML comments and the Allowed Actions list rewritten to match.

Modules: :mod:`~vlm.dataset.tree` (the label trees and their XML), :mod:`~vlm.dataset.structure` (structural
augmentation), :mod:`~vlm.dataset.lexicon` (lexical augmentation), :mod:`~vlm.dataset.episode` (one planned
instance -> candidate records), :mod:`~vlm.dataset.verification` (labels compiled and run on their instance),
:mod:`~vlm.dataset.builder` (splits, records, the dataset and its command line).
"""
from __future__ import annotations

from .builder import SPLITS, build, main, record, split_activities
from .episode import Candidate, episodes_for, object_names_for_prompt, scene_analysis, workflow
from .lexicon import allowed_action_list, lexical_augment
from .structure import (MIXED, STRUCTURES, Augmented, _ORDER, add_condition, add_fallback, add_retry,
                        add_subtree, add_timeout, applicable, augment, choose_structure)
from .tree import Node, Tree, action, comment_for, leaves, linear_tree, to_xml
from .verification import compile_label, instances_for, verify
from .vocabulary import PLACEMENTS
