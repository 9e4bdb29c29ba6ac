"""The two-turn conversation: the assistant's scene_analysis YAML and plan, chat messages, chat templates."""
from __future__ import annotations

import json
from typing import Any, Mapping

from vlm.families import get_family


SCENE_KEYS = ("target", "destination", "expanded_instruction", "scene_context", "expected_sequence")


def scene_analysis_yaml(analysis: Mapping[str, Any]) -> str:
    """The assistant's `scene_analysis:` block, keys in the prompt's order, values double-quoted."""
    lines = ["scene_analysis:"]
    for k in SCENE_KEYS:
        v = str(analysis.get(k, "") or "")
        lines.append(f"  {k}: {json.dumps(v, ensure_ascii=False)}")
    return "\n".join(lines) + "\n"


def assistant_text(analysis: Mapping[str, Any], xml: str) -> str:
    """The assistant turn: scene_analysis YAML, `Plan:`, the BT XML (the prompt's OUTPUT FORMAT)."""
    return scene_analysis_yaml(analysis) + "Plan:\n" + xml.strip() + "\n"


def chat_messages(prompt_text: str, answer: str | None = None, *, family: str | None = None,
                  system: str | None = None, image: bool = True) -> list[dict]:
    """The conversation as chat messages: user = [image, prompt text], then (training) assistant = answer.

    One structure for all three families; their chat templates apply the quirks (Qwen's default system
    turn, Gemma's 'model' role, trimming and system-into-first-user merge, SmolVLM's 'User:'/'Assistant:').
    The image part comes first, as the thesis' user turn (and SmolVLM's template expects it there);
    `image=False` leaves it out (a text-only conversation, for records without an image).
    """
    if family is not None:

        get_family(family)
    msgs: list[dict] = []
    if system:
        msgs.append({"role": "system", "content": [{"type": "text", "text": system}]})
    parts = [{"type": "image"}] if image else []
    msgs.append({"role": "user", "content": parts + [{"type": "text", "text": prompt_text}]})
    if answer is not None:
        msgs.append({"role": "assistant", "content": [{"type": "text", "text": answer}]})
    return msgs


def without_images(messages: list[dict]) -> list[dict]:
    """The messages with every image part removed (a record whose image is null is text-only)."""
    out = []
    for m in messages:
        content = m["content"]
        if not isinstance(content, str):
            content = [c for c in content if c.get("type") != "image"]
        out.append({**m, "content": content})
    return out


def render_chat(processor, messages: list[dict], *, add_generation_prompt: bool) -> str:
    """Apply the processor's chat template (through its tokenizer, which needs no video processor)."""
    template = getattr(processor, "chat_template", None)
    tok = getattr(processor, "tokenizer", processor)
    return tok.apply_chat_template(messages, chat_template=template, tokenize=False,
                                   add_generation_prompt=add_generation_prompt)
