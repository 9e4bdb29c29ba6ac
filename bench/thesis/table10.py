"""Table 10 of the thesis: what it reported per model and prompt condition, to print beside ours."""
from __future__ import annotations

from typing import Mapping

#: (thesis model key, condition) -> (BT valid, SR, PASS@3) over the 15 tasks of Table 9
THESIS_TABLE10: Mapping[tuple[str, str], tuple[int, int, int]] = {
    ("gpt5", "cot"): (15, 15, 15), ("gpt5", "zero-shot"): (15, 15, 15),
    ("adapter", "cot"): (15, 13, 14), ("adapter", "zero-shot"): (15, 11, 12),
    ("qwen25", "cot"): (15, 10, 13), ("qwen25", "zero-shot"): (15, 7, 10),
    ("smolvlm2", "cot"): (1, 0, 0), ("smolvlm2", "zero-shot"): (4, 0, 1),
}
