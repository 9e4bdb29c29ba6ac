"""The three VLM families of the thesis (SmolVLM2-500M, Qwen2.5-VL-3B, Gemma-3-4B) as data.

A `Family` names the default hub id, the transformers model and processor classes, the quirks of its
chat template, and which linear layers LoRA adapts (thesis Table 5: every linear layer of the language
backbone, the vision encoder and the projector). Nothing here imports torch: classes are named by
string and resolved lazily with `model_class()` / `processor_class()`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Family:
    name: str
    default_id: str
    model_class_name: str
    processor_class_name: str
    model_type: str
    # Chat-template quirks (documented; the template itself ships with the processor).
    assistant_role: str  # role name the template writes for the assistant turn
    system_merged_into_user: bool  # Gemma 3 has no system turn: it prefixes the first user turn
    assistant_prefix: str  # text the generation prompt ends with (the model continues from here)
    image_resolution: str  # how the processor sizes images
    # LoRA targets, as regexes over module names (peft's `target_modules` as a str is a full-match regex).
    language_modules: tuple[str, ...]
    vision_modules: tuple[str, ...]
    projector_modules: tuple[str, ...]
    # Components addressed by name prefix, used to split the module tree for reporting and tests.
    language_prefix: str
    vision_prefix: str
    projector_prefix: str
    # Projector weights that are bare nn.Parameters rather than nn.Linear (Gemma 3): LoRA via target_parameters.
    projector_parameters: tuple[str, ...] = ()
    notes: tuple[str, ...] = field(default_factory=tuple)

    def model_class(self):
        import transformers

        return getattr(transformers, self.model_class_name)

    def processor_class(self):
        import transformers

        return getattr(transformers, self.processor_class_name)

    def lora_target_regex(self) -> str:
        """One regex (peft full-match semantics) selecting every adapted linear layer of this family."""
        parts = []
        for prefix, names in (
            (self.language_prefix, self.language_modules),
            (self.vision_prefix, self.vision_modules),
            (self.projector_prefix, self.projector_modules),
        ):
            if names:
                parts.append(rf"(.*{re.escape(prefix)}.*\.({'|'.join(names)}))")
        return "|".join(parts)

    def component_of(self, module_name: str) -> str | None:
        """'language' / 'vision' / 'projector' for a module path, None for anything else (lm_head)."""
        for comp, prefix in (
            ("vision", self.vision_prefix),
            ("projector", self.projector_prefix),
            ("language", self.language_prefix),
        ):
            if prefix in module_name:
                return comp
        return None


_LM = ("q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj")

QWEN = Family(
    name="qwen",
    default_id="Qwen/Qwen2.5-VL-3B-Instruct",
    model_class_name="Qwen2_5_VLForConditionalGeneration",
    processor_class_name="Qwen2_5_VLProcessor",
    model_type="qwen2_5_vl",
    assistant_role="assistant",
    system_merged_into_user=False,
    assistant_prefix="<|im_start|>assistant\n",
    image_resolution="native resolution, both sides rounded to multiples of 28 (patch 14 x merge 2)",
    language_modules=_LM,
    # The Qwen2.5-VL vision blocks use a fused qkv + proj attention and a gated MLP (Table 5 footnote).
    vision_modules=("qkv", "proj", "gate_proj", "up_proj", "down_proj"),
    projector_modules=(r"mlp\.0", r"mlp\.2"),
    language_prefix="language_model",
    vision_prefix="visual.blocks",
    projector_prefix="visual.merger",
    notes=("the template injects a default system turn 'You are a helpful assistant.'",),
)

GEMMA = Family(
    name="gemma",
    default_id="google/gemma-3-4b-it",
    model_class_name="Gemma3ForConditionalGeneration",
    processor_class_name="Gemma3Processor",
    model_type="gemma3",
    assistant_role="model",
    system_merged_into_user=True,
    assistant_prefix="<start_of_turn>model\n",
    image_resolution="fixed square resize (896x896 for the real model; SigLIP image_size)",
    language_modules=_LM,
    vision_modules=("q_proj", "k_proj", "v_proj", "out_proj", "fc1", "fc2"),
    projector_modules=(),
    language_prefix="language_model",
    vision_prefix="vision_tower",
    projector_prefix="multi_modal_projector",
    projector_parameters=("multi_modal_projector.mm_input_projection_weight",),
    notes=(
        "the template trims every text part and renames the assistant role to 'model'",
        "the projector is a bare nn.Parameter (mm_input_projection_weight): adapted via peft target_parameters",
    ),
)

SMOLVLM = Family(
    name="smolvlm",
    default_id="HuggingFaceTB/SmolVLM2-500M-Video-Instruct",
    model_class_name="SmolVLMForConditionalGeneration",
    processor_class_name="SmolVLMProcessor",
    model_type="smolvlm",
    assistant_role="Assistant",
    system_merged_into_user=False,
    assistant_prefix="Assistant:",
    image_resolution="512 px tiles (longest edge split into max_image_size tiles) + one global image",
    language_modules=_LM,
    vision_modules=("q_proj", "k_proj", "v_proj", "out_proj", "fc1", "fc2"),
    projector_modules=(r"modality_projection\.proj",),
    language_prefix="text_model",
    vision_prefix="vision_model",
    projector_prefix="connector",
    notes=(
        "roles are capitalized ('User:', 'Assistant:'); the generation prompt is 'Assistant:' without a space",
        "turns end with <end_of_utterance>",
    ),
)

FAMILIES: dict[str, Family] = {f.name: f for f in (QWEN, GEMMA, SMOLVLM)}


def get_family(name: str) -> Family:
    try:
        return FAMILIES[name]
    except KeyError:
        raise ValueError(f"unknown model family {name!r}; choose one of {sorted(FAMILIES)} (--model)") from None


def family_of_config(model_type: str) -> Family:
    """The family of a checkpoint from its config.json `model_type` (idefics3 counts as smolvlm)."""
    for fam in FAMILIES.values():
        if fam.model_type == model_type:
            return fam
    if model_type == "idefics3":
        return SMOLVLM
    raise ValueError(f"no family for model_type {model_type!r}")
