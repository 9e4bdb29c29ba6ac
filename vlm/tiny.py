"""Tiny random-weight checkpoints of the three families, built locally (no hub).

`python -m vlm.tiny --family qwen|gemma|smolvlm --out DIR` writes a directory in the same layout as a
hub checkpoint (config.json, model.safetensors, tokenizer.json + tokenizer_config.json, chat template,
processor_config / preprocessor_config.json) so that `load_model(family, DIR)` reads it through the
family's real model and processor classes, exactly like real weights. Everything is seeded: the same
family and seed give byte-identical weights and tokenizer.

The tokenizer is a byte-level BPE trained on the thesis prompts (shipped in bench/thesis/data/), with each family's
special and chat tokens added, so any text encodes and the fine-tuning test sees realistic token streams.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from bench.thesis.tasks import PROMPTS_FILE as THESIS_PROMPTS
from vlm.families import get_family

# --- chat templates (Jinja), as the real checkpoints ship them -------------------------------------------

QWEN_CHAT_TEMPLATE = (
    "{% set image_count = namespace(value=0) %}{% set video_count = namespace(value=0) %}"
    "{% for message in messages %}{% if loop.first and message['role'] != 'system' %}"
    "<|im_start|>system\nYou are a helpful assistant.<|im_end|>\n{% endif %}"
    "<|im_start|>{{ message['role'] }}\n{% if message['content'] is string %}"
    "{{ message['content'] }}<|im_end|>\n{% else %}{% for content in message['content'] %}"
    "{% if content['type'] == 'image' or 'image' in content or 'image_url' in content %}"
    "{% set image_count.value = image_count.value + 1 %}{% if add_vision_id %}Picture {{ image_count.value }}: "
    "{% endif %}<|vision_start|><|image_pad|><|vision_end|>"
    "{% elif content['type'] == 'video' or 'video' in content %}{% set video_count.value = video_count.value + 1 %}"
    "{% if add_vision_id %}Video {{ video_count.value }}: {% endif %}<|vision_start|><|video_pad|><|vision_end|>"
    "{% elif 'text' in content %}{{ content['text'] }}{% endif %}{% endfor %}<|im_end|>\n{% endif %}{% endfor %}"
    "{% if add_generation_prompt %}<|im_start|>assistant\n{% endif %}"
)

GEMMA_CHAT_TEMPLATE = (
    "{{ bos_token }}\n"
    "{%- if messages[0]['role'] == 'system' -%}\n"
    "    {%- if messages[0]['content'] is string -%}\n"
    "        {%- set first_user_prefix = messages[0]['content'] + '\n\n' -%}\n"
    "    {%- else -%}\n"
    "        {%- set first_user_prefix = messages[0]['content'][0]['text'] + '\n\n' -%}\n"
    "    {%- endif -%}\n"
    "    {%- set loop_messages = messages[1:] -%}\n"
    "{%- else -%}\n"
    "    {%- set first_user_prefix = \"\" -%}\n"
    "    {%- set loop_messages = messages -%}\n"
    "{%- endif -%}\n"
    "{%- for message in loop_messages -%}\n"
    "    {%- if (message['role'] == 'user') != (loop.index0 % 2 == 0) -%}\n"
    "        {{ raise_exception(\"Conversation roles must alternate user/assistant/user/assistant/...\") }}\n"
    "    {%- endif -%}\n"
    "    {%- if (message['role'] == 'assistant') -%}\n"
    "        {%- set role = \"model\" -%}\n"
    "    {%- else -%}\n"
    "        {%- set role = message['role'] -%}\n"
    "    {%- endif -%}\n"
    "    {{ '<start_of_turn>' + role + '\n' + (first_user_prefix if loop.first else \"\") }}\n"
    "    {%- if message['content'] is string -%}\n"
    "        {{ message['content'] | trim }}\n"
    "    {%- elif message['content'] is iterable -%}\n"
    "        {%- for item in message['content'] -%}\n"
    "            {%- if item['type'] == 'image' -%}\n"
    "                {{ '<start_of_image>' }}\n"
    "            {%- elif item['type'] == 'text' -%}\n"
    "                {{ item['text'] | trim }}\n"
    "            {%- endif -%}\n"
    "        {%- endfor -%}\n"
    "    {%- else -%}\n"
    "        {{ raise_exception(\"Invalid content type\") }}\n"
    "    {%- endif -%}\n"
    "    {{ '<end_of_turn>\n' }}\n"
    "{%- endfor -%}\n"
    "{%- if add_generation_prompt -%}\n"
    "    {{'<start_of_turn>model\n'}}\n"
    "{%- endif -%}\n"
)

SMOLVLM_CHAT_TEMPLATE = (
    "<|im_start|>{% for message in messages %}{{message['role'] | capitalize}}"
    "{% if message['content'][0]['type'] == 'image' %}{{':'}}{% else %}{{': '}}{% endif %}"
    "{% for line in message['content'] %}{% if line['type'] == 'text' %}{{line['text']}}"
    "{% elif line['type'] == 'image' %}{{ '<image>' }}{% endif %}{% endfor %}<end_of_utterance>\n{% endfor %}"
    "{% if add_generation_prompt %}{{ 'Assistant:' }}{% endif %}"
)

# --- special tokens per family -----------------------------------------------------------------------------

QWEN_SPECIALS = [
    "<|endoftext|>", "<|im_start|>", "<|im_end|>", "<|object_ref_start|>", "<|object_ref_end|>",
    "<|box_start|>", "<|box_end|>", "<|quad_start|>", "<|quad_end|>", "<|vision_start|>", "<|vision_end|>",
    "<|vision_pad|>", "<|image_pad|>", "<|video_pad|>",
]
GEMMA_SPECIALS = [
    "<pad>", "<eos>", "<bos>", "<unk>", "<mask>", "<start_of_turn>", "<end_of_turn>",
    "<start_of_image>", "<end_of_image>", "<image_soft_token>",
]
SMOLVLM_SPECIALS = (
    ["<|endoftext|>", "<|im_start|>", "<|im_end|>", "<end_of_utterance>", "<fake_token_around_image>",
     "<image>", "<global-img>", "<video>"]
    + [f"<row_{r}_col_{c}>" for r in range(1, 7) for c in range(1, 7)]
)

TINY_VOCAB = 1024  # BPE merges on top of the 256 byte symbols and the special tokens
TINY_HIDDEN = 64


def _corpus() -> list[str]:
    """Training text for the tiny BPE: the thesis prompts plus a typical assistant answer."""
    texts = []
    with open(THESIS_PROMPTS, encoding="utf-8") as fh:
        for line in fh:
            row = json.loads(line)
            texts.append(row["prompt"])
    answer = (
        'scene_analysis:\n  target: "radio_receiver"\n  destination: ""\n'
        '  expanded_instruction: "Turn on the radio"\n  scene_context: "The radio is on the table."\n'
        '  expected_sequence: "Navigate to the radio, then toggle it on."\n'
        'Plan:\n<root main_tree_to_execute="MainTree">\n  <BehaviorTree ID="MainTree">\n    <Sequence>\n'
        '      <Action ID="NAVIGATE_TO" obj="radio_receiver"/>\n      <Action ID="TOGGLE_ON" obj="radio_receiver"/>\n'
        '    </Sequence>\n  </BehaviorTree>\n</root>\n'
        '<RetryUntilSuccessful num_attempts="3"> <Fallback> <Timeout msec="5000"> <Condition ID="IS_OPEN" obj="x"/>'
        ' <SubTree ID="Sub"/>\n'
    )
    return texts + [answer] * 20


def build_tokenizer(specials: list[str], *, vocab_size: int = TINY_VOCAB):
    """A deterministic byte-level BPE (`tokenizers.Tokenizer`) with `specials` at ids 0..len-1."""
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers

    tok = Tokenizer(models.BPE())
    tok.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    tok.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size,
        special_tokens=specials,
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tok.train_from_iterator(_corpus(), trainer=trainer)
    return tok


def _save_tokenizer(out: Path, tok, cfg: dict):
    from transformers import PreTrainedTokenizerFast

    fast = PreTrainedTokenizerFast(
        tokenizer_object=tok, model_max_length=4096, padding_side="left", clean_up_tokenization_spaces=False, **cfg
    )
    fast.save_pretrained(out)
    return fast


def _token_ids(tok, names):
    return {n: tok.token_to_id(n) for n in names}


def _padded_vocab(tok) -> int:
    return ((tok.get_vocab_size() + 63) // 64) * 64


# --- each family's tokenizer and special-token ids (shared by the tiny and the architecture builders) ---

def _qwen_tokenizer(out: Path):
    tok = build_tokenizer(QWEN_SPECIALS)
    ids = _token_ids(tok, QWEN_SPECIALS)
    _save_tokenizer(out, tok, dict(
        eos_token="<|im_end|>", pad_token="<|endoftext|>",
        extra_special_tokens={"image_token": "<|image_pad|>", "video_token": "<|video_pad|>",
                              "vision_start_token": "<|vision_start|>", "vision_end_token": "<|vision_end|>"},
    ))
    return tok, ids


def _gemma_tokenizer(out: Path):
    tok = build_tokenizer(GEMMA_SPECIALS)
    ids = _token_ids(tok, GEMMA_SPECIALS)
    _save_tokenizer(out, tok, dict(
        bos_token="<bos>", eos_token="<eos>", pad_token="<pad>", unk_token="<unk>",
        extra_special_tokens={"boi_token": "<start_of_image>", "eoi_token": "<end_of_image>",
                              "image_token": "<image_soft_token>"},
    ))
    return tok, ids


def _smolvlm_tokenizer(out: Path):
    tok = build_tokenizer(SMOLVLM_SPECIALS)
    ids = _token_ids(tok, SMOLVLM_SPECIALS)
    _save_tokenizer(out, tok, dict(
        bos_token="<|im_start|>", eos_token="<end_of_utterance>", pad_token="<|endoftext|>",
        unk_token="<|endoftext|>",
        extra_special_tokens={"fake_image_token": "<fake_token_around_image>", "image_token": "<image>",
                              "global_image_token": "<global-img>", "end_of_utterance_token": "<end_of_utterance>"},
    ))
    return tok, ids


# --- per-family builders: each returns (config, image_processor, processor_kwargs) ------------------------


def _qwen(out: Path):
    from transformers import Qwen2_5_VLConfig, Qwen2VLImageProcessorPil

    tok, ids = _qwen_tokenizer(out)
    hidden = TINY_HIDDEN
    config = Qwen2_5_VLConfig(
        text_config=dict(
            vocab_size=_padded_vocab(tok), hidden_size=hidden, intermediate_size=128, num_hidden_layers=2,
            num_attention_heads=4, num_key_value_heads=2, max_position_embeddings=4096,
            rope_parameters={"rope_type": "default", "rope_theta": 1_000_000.0,
                             "mrope_section": [2, 3, 3]},  # sums to head_dim/2 = 8
            bos_token_id=ids["<|endoftext|>"], eos_token_id=ids["<|im_end|>"], pad_token_id=ids["<|endoftext|>"],
            tie_word_embeddings=False,
        ),
        vision_config=dict(
            depth=2, hidden_size=32, intermediate_size=64, num_heads=2, patch_size=14, spatial_merge_size=2,
            temporal_patch_size=2, window_size=56, out_hidden_size=hidden, fullatt_block_indexes=[1],
        ),
        image_token_id=ids["<|image_pad|>"], video_token_id=ids["<|video_pad|>"],
        vision_start_token_id=ids["<|vision_start|>"], vision_end_token_id=ids["<|vision_end|>"],
        bos_token_id=ids["<|endoftext|>"], eos_token_id=ids["<|im_end|>"], pad_token_id=ids["<|endoftext|>"],
        tie_word_embeddings=False,
    )
    # Native resolution as the real processor does it (sides rounded to multiples of 28), capped small here.
    image_processor = Qwen2VLImageProcessorPil(
        min_pixels=56 * 56, max_pixels=112 * 112, patch_size=14, temporal_patch_size=2, merge_size=2,
    )
    return config, image_processor, {}


def _gemma(out: Path):
    from transformers import Gemma3Config, Gemma3ImageProcessorPil

    tok, ids = _gemma_tokenizer(out)
    image_size, patch, mm_tokens = 56, 14, 4  # 4x4 patches avg-pooled 2x2 -> 4 soft tokens per image
    config = Gemma3Config(
        text_config=dict(
            vocab_size=_padded_vocab(tok), hidden_size=TINY_HIDDEN, intermediate_size=128, num_hidden_layers=2,
            num_attention_heads=4, num_key_value_heads=2, head_dim=16, query_pre_attn_scalar=16,
            sliding_window=64, max_position_embeddings=4096, layer_types=["sliding_attention", "full_attention"],
            bos_token_id=ids["<bos>"], eos_token_id=[ids["<eos>"], ids["<end_of_turn>"]], pad_token_id=ids["<pad>"],
        ),
        vision_config=dict(
            hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2,
            image_size=image_size, patch_size=patch, vision_use_head=False,
        ),
        mm_tokens_per_image=mm_tokens,
        boi_token_index=ids["<start_of_image>"], eoi_token_index=ids["<end_of_image>"],
        image_token_index=ids["<image_soft_token>"],
        bos_token_id=ids["<bos>"], eos_token_id=[ids["<eos>"], ids["<end_of_turn>"]], pad_token_id=ids["<pad>"],
    )
    # Fixed square resize like the real 896x896 processor, at the tiny tower's image_size.
    image_processor = Gemma3ImageProcessorPil(
        size={"height": image_size, "width": image_size}, do_pan_and_scan=False,
        image_mean=[0.5, 0.5, 0.5], image_std=[0.5, 0.5, 0.5],
    )
    return config, image_processor, {"image_seq_length": mm_tokens}


def _smolvlm(out: Path):
    from transformers import SmolVLMConfig, SmolVLMImageProcessorPil

    tok, ids = _smolvlm_tokenizer(out)
    tile, patch, scale = 32, 8, 2  # (32/8)^2 = 16 patches, pixel-shuffled by 2 -> 4 tokens per tile
    config = SmolVLMConfig(
        text_config=dict(
            model_type="llama", vocab_size=_padded_vocab(tok), hidden_size=TINY_HIDDEN, intermediate_size=128,
            num_hidden_layers=2, num_attention_heads=4, num_key_value_heads=2, max_position_embeddings=4096,
            bos_token_id=ids["<|im_start|>"], eos_token_id=ids["<end_of_utterance>"],
            pad_token_id=ids["<|endoftext|>"], tie_word_embeddings=False,
        ),
        vision_config=dict(
            hidden_size=32, intermediate_size=64, num_hidden_layers=2, num_attention_heads=2,
            image_size=tile, patch_size=patch,
        ),
        scale_factor=scale, image_token_id=ids["<image>"], pad_token_id=ids["<|endoftext|>"],
        tie_word_embeddings=False,
    )
    # Tiles of max_image_size (512 px for the real model) plus a global view, like SmolVLM2.
    image_processor = SmolVLMImageProcessorPil(
        do_image_splitting=True, size={"longest_edge": 2 * tile}, max_image_size={"longest_edge": tile},
        image_mean=[0.5, 0.5, 0.5], image_std=[0.5, 0.5, 0.5],
    )
    return config, image_processor, {"image_seq_len": (tile // patch) ** 2 // scale**2}


# --- published architectures (--size full) and their scaled-down twins (--size reduced, for tests) -------
#
# Numbers from each checkpoint's published config.json / preprocessor_config.json on the hub
# (Qwen/Qwen2.5-VL-3B-Instruct, google/gemma-3-4b-it, HuggingFaceTB/SmolVLM2-500M-Video-Instruct; keys a hub
# config leaves out take transformers' config defaults). Sources per number: docs/vlm.md; the test
# tests/vlm/test_vlm_constrained.py::test_full_architectures_are_the_published_configs compares every
# built config and the parameter counts (3,754,622,976 / 4,300,079,472 / 507,482,304) with them.
# The tokenizer is still the local byte-level BPE (its few thousand entries sit at the low ids); the
# embedding and LM head have the published vocabulary size, so memory and bandwidth are the real model's.

FULL_ARCH: dict[str, dict] = {
    "qwen": dict(
        vocab=151_936, hidden=2048, intermediate=11_008, layers=36, heads=16, kv_heads=2, head_dim=128,
        mrope_section=[16, 24, 24], rope_theta=1_000_000.0, tie=True, max_positions=128_000,
        vision=dict(depth=32, hidden=1280, intermediate=3420, heads=16, patch=14, merge=2, window=112,
                    fullatt=[7, 15, 23, 31]),
        min_pixels=3136, max_pixels=12_845_056,
    ),
    "gemma": dict(
        vocab=262_208, hidden=2560, intermediate=10_240, layers=34, heads=8, kv_heads=4, head_dim=256,
        sliding_window=1024, sliding_pattern=6, rope_theta=1_000_000.0, rope_local_theta=10_000.0,
        rope_linear_factor=8.0, max_positions=131_072,
        vision=dict(layers=27, hidden=1152, intermediate=4304, heads=16, image_size=896, patch=14),
        mm_tokens=256,
    ),
    "smolvlm": dict(
        vocab=49_280, hidden=960, intermediate=2560, layers=32, heads=15, kv_heads=5, head_dim=64,
        rope_theta=100_000.0, tie=False, max_positions=8192,
        vision=dict(layers=12, hidden=768, intermediate=3072, heads=12, image_size=512, patch=16),
        scale_factor=4, longest_edge=2048,
    ),
}


def reduced_arch(family: str) -> dict:
    """The published architecture scaled down for CI: same structure (GQA ratio, head_dim/mrope split,
    sliding pattern, full-attention block pattern, pixel shuffle, tiling), few layers and small widths."""
    a = json.loads(json.dumps(FULL_ARCH[family]))
    if family == "qwen":
        a.update(vocab=4096, hidden=256, intermediate=512, layers=2, heads=8, kv_heads=1, head_dim=32,
                 mrope_section=[4, 6, 6])
        a["vision"].update(depth=4, hidden=64, intermediate=96, heads=2, fullatt=[1, 3])
        a.update(max_pixels=224 * 224)
    elif family == "gemma":
        a.update(vocab=4096, hidden=128, intermediate=256, layers=6, heads=4, kv_heads=2, head_dim=32,
                 sliding_window=64)
        a["vision"].update(layers=2, hidden=64, intermediate=96, heads=2, image_size=112, patch=14)
        a.update(mm_tokens=16)
    else:
        a.update(vocab=4096, hidden=120, intermediate=256, layers=2, heads=3, kv_heads=1, head_dim=40)
        a["vision"].update(layers=2, hidden=64, intermediate=96, heads=2, image_size=64, patch=16)
        a.update(longest_edge=128)
    return a


def _arch_vocab(tok, arch: dict) -> int:
    return max(arch["vocab"], _padded_vocab(tok))


def _qwen_arch(out: Path, arch: dict):
    from transformers import Qwen2_5_VLConfig, Qwen2VLImageProcessorPil

    tok, ids = _qwen_tokenizer(out)
    v = arch["vision"]
    special = dict(bos_token_id=ids["<|endoftext|>"], eos_token_id=ids["<|im_end|>"], pad_token_id=ids["<|endoftext|>"])
    config = Qwen2_5_VLConfig(
        text_config=dict(
            vocab_size=_arch_vocab(tok, arch), hidden_size=arch["hidden"], intermediate_size=arch["intermediate"],
            num_hidden_layers=arch["layers"], num_attention_heads=arch["heads"], num_key_value_heads=arch["kv_heads"],
            max_position_embeddings=arch["max_positions"], rms_norm_eps=1e-6,
            rope_parameters={"rope_type": "default", "rope_theta": arch["rope_theta"],
                             "mrope_section": arch["mrope_section"]},
            tie_word_embeddings=arch["tie"], **special,
        ),
        vision_config=dict(
            depth=v["depth"], hidden_size=v["hidden"], intermediate_size=v["intermediate"], num_heads=v["heads"],
            patch_size=v["patch"], spatial_merge_size=v["merge"], temporal_patch_size=2, window_size=v["window"],
            out_hidden_size=arch["hidden"], fullatt_block_indexes=v["fullatt"], tokens_per_second=2,
        ),
        image_token_id=ids["<|image_pad|>"], video_token_id=ids["<|video_pad|>"],
        vision_start_token_id=ids["<|vision_start|>"], vision_end_token_id=ids["<|vision_end|>"],
        tie_word_embeddings=arch["tie"], **special,
    )
    image_processor = Qwen2VLImageProcessorPil(
        min_pixels=arch["min_pixels"], max_pixels=arch["max_pixels"], patch_size=v["patch"], temporal_patch_size=2,
        merge_size=v["merge"],
    )
    return config, image_processor, {}


def _gemma_arch(out: Path, arch: dict):
    from transformers import Gemma3Config, Gemma3ImageProcessorPil

    tok, ids = _gemma_tokenizer(out)
    v = arch["vision"]
    n = arch["layers"]
    layer_types = ["full_attention" if (i + 1) % arch["sliding_pattern"] == 0 else "sliding_attention"
                   for i in range(n)]
    eos = [ids["<eos>"], ids["<end_of_turn>"]]
    config = Gemma3Config(
        text_config=dict(
            vocab_size=_arch_vocab(tok, arch), hidden_size=arch["hidden"], intermediate_size=arch["intermediate"],
            num_hidden_layers=n, num_attention_heads=arch["heads"], num_key_value_heads=arch["kv_heads"],
            head_dim=arch["head_dim"], query_pre_attn_scalar=arch["head_dim"], sliding_window=arch["sliding_window"],
            max_position_embeddings=arch["max_positions"], layer_types=layer_types,
            rope_parameters={"full_attention": {"rope_type": "linear", "rope_theta": arch["rope_theta"],
                                                "factor": arch["rope_linear_factor"]},
                             "sliding_attention": {"rope_type": "default", "rope_theta": arch["rope_local_theta"]}},
            bos_token_id=ids["<bos>"], eos_token_id=eos, pad_token_id=ids["<pad>"],
        ),
        vision_config=dict(
            hidden_size=v["hidden"], intermediate_size=v["intermediate"], num_hidden_layers=v["layers"],
            num_attention_heads=v["heads"], image_size=v["image_size"], patch_size=v["patch"], vision_use_head=False,
        ),
        mm_tokens_per_image=arch["mm_tokens"],
        boi_token_index=ids["<start_of_image>"], eoi_token_index=ids["<end_of_image>"],
        image_token_index=ids["<image_soft_token>"],
        bos_token_id=ids["<bos>"], eos_token_id=eos, pad_token_id=ids["<pad>"],
    )
    image_processor = Gemma3ImageProcessorPil(
        size={"height": v["image_size"], "width": v["image_size"]}, do_pan_and_scan=False,
        image_mean=[0.5, 0.5, 0.5], image_std=[0.5, 0.5, 0.5],
    )
    return config, image_processor, {"image_seq_length": arch["mm_tokens"]}


def _smolvlm_arch(out: Path, arch: dict):
    from transformers import SmolVLMConfig, SmolVLMImageProcessorPil

    tok, ids = _smolvlm_tokenizer(out)
    v = arch["vision"]
    tile, patch, scale = v["image_size"], v["patch"], arch["scale_factor"]
    config = SmolVLMConfig(
        text_config=dict(
            model_type="llama", vocab_size=_arch_vocab(tok, arch), hidden_size=arch["hidden"],
            intermediate_size=arch["intermediate"], num_hidden_layers=arch["layers"],
            num_attention_heads=arch["heads"], num_key_value_heads=arch["kv_heads"], head_dim=arch["head_dim"],
            max_position_embeddings=arch["max_positions"], rms_norm_eps=1e-5,
            rope_parameters={"rope_type": "default", "rope_theta": arch["rope_theta"]},
            bos_token_id=ids["<|im_start|>"], eos_token_id=ids["<end_of_utterance>"],
            pad_token_id=ids["<|endoftext|>"], tie_word_embeddings=arch["tie"],
        ),
        vision_config=dict(
            hidden_size=v["hidden"], intermediate_size=v["intermediate"], num_hidden_layers=v["layers"],
            num_attention_heads=v["heads"], image_size=tile, patch_size=patch,
        ),
        scale_factor=scale, image_token_id=ids["<image>"], pad_token_id=ids["<|endoftext|>"],
        tie_word_embeddings=arch["tie"],
    )
    image_processor = SmolVLMImageProcessorPil(
        do_image_splitting=True, size={"longest_edge": arch["longest_edge"]}, max_image_size={"longest_edge": tile},
        image_mean=[0.5, 0.5, 0.5], image_std=[0.5, 0.5, 0.5],
    )
    return config, image_processor, {"image_seq_len": (tile // patch) ** 2 // scale**2}


CHAT_TEMPLATES = {"qwen": QWEN_CHAT_TEMPLATE, "gemma": GEMMA_CHAT_TEMPLATE, "smolvlm": SMOLVLM_CHAT_TEMPLATE}


def _save_processor(out: Path, fam, image_processor, processor_kwargs: dict) -> None:
    """Write the processor files a hub checkpoint has: preprocessor_config.json, chat template, processor_config.

    Written by hand rather than with `Processor.save_pretrained`, which needs a video processor and therefore
    torchvision even for image-only use (not installable on a CPU-only torch here).
    """
    image_processor.save_pretrained(out)
    cfg_path = out / "preprocessor_config.json"
    cfg = json.loads(cfg_path.read_text(encoding="utf-8"))
    cfg["image_processor_type"] = cfg["image_processor_type"].removesuffix("Pil")  # hub name; backend picked at load
    cfg["processor_class"] = fam.processor_class_name
    cfg_path.write_text(json.dumps(cfg, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    (out / "chat_template.jinja").write_text(CHAT_TEMPLATES[fam.name], encoding="utf-8")
    proc = {"processor_class": fam.processor_class_name, **processor_kwargs}
    (out / "processor_config.json").write_text(json.dumps(proc, indent=2, sort_keys=True) + "\n", encoding="utf-8")


_BUILDERS = {"qwen": _qwen, "gemma": _gemma, "smolvlm": _smolvlm}
_ARCH_BUILDERS = {"qwen": _qwen_arch, "gemma": _gemma_arch, "smolvlm": _smolvlm_arch}
SIZES = ("tiny", "reduced", "full")
DTYPES = ("bf16", "fp32", "4bit")


def build_tiny(family: str, out: str | Path, *, seed: int = 0, size: str = "tiny", dtype: str = "fp32",
               device: str = "cpu") -> Path:
    """Write a random-weight checkpoint of `family` to `out` and return the path.

    `size`: "tiny" (the original 64-wide test models), "full" (the published architecture, FULL_ARCH) or
    "reduced" (FULL_ARCH scaled down by `reduced_arch`, same builder). `dtype`: the stored weights, "fp32",
    "bf16" or "4bit" (bitsandbytes NF4, double quantization, bf16 compute, saved pre-quantized: needs a CUDA
    GPU with bitsandbytes, like loading it; `load_model(..., quant="4bit")` of a bf16 directory is the same).
    A full model is initialized directly in the stored dtype (never in fp32), on `device` ("cuda" on a GPU
    host initializes a 4B model in seconds); the saved files do not depend on where it was built.
    """
    import torch

    if size not in SIZES or dtype not in DTYPES:
        raise ValueError(f"size must be one of {SIZES} and dtype one of {DTYPES}")
    fam = get_family(family)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if size == "tiny":
        config, image_processor, processor_kwargs = _BUILDERS[fam.name](out)
    else:
        arch = FULL_ARCH[fam.name] if size == "full" else reduced_arch(fam.name)
        config, image_processor, processor_kwargs = _ARCH_BUILDERS[fam.name](out, arch)
    torch.manual_seed(seed)
    store = torch.float32 if dtype == "fp32" else torch.bfloat16
    previous = torch.get_default_dtype()
    torch.set_default_dtype(store)  # build in the stored dtype: a full model never exists in fp32
    try:
        with torch.device(device):
            model = fam.model_class()(config)
    finally:
        torch.set_default_dtype(previous)
    model.eval()
    model.save_pretrained(out, safe_serialization=True, max_shard_size="4GB")
    _save_processor(out, fam, image_processor, processor_kwargs)
    n_params = sum(p.numel() for p in model.parameters())
    if dtype == "4bit":  # quantize the bf16 checkpoint with bitsandbytes NF4 and store it pre-quantized
        from vlm.load import load_model

        del model
        quantized = load_model(fam.name, out, quant="4bit", device=device if device != "cpu" else "cuda")
        for f in out.glob("model*.safetensors*"):
            f.unlink()
        quantized.model.save_pretrained(out, safe_serialization=True, max_shard_size="4GB")
    (out / "TINY.md").write_text(
        f"Random-weight {fam.name} checkpoint ({size}, {dtype}, seed {seed}, {n_params:,} parameters) built by "
        "`python -m vlm.tiny`; its outputs are noise (tests and speed benchmarks only).\n",
        encoding="utf-8",
    )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlm.tiny", description=__doc__.splitlines()[0])
    ap.add_argument("--family", required=True, choices=["qwen", "gemma", "smolvlm"])
    ap.add_argument("--out", required=True, help="directory to write (created)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--size", default="tiny", choices=SIZES,
                    help="tiny: 64-wide test model; full: the published architecture; reduced: it scaled down")
    ap.add_argument("--dtype", default=None, choices=DTYPES,
                    help="stored weights (default fp32 for tiny/reduced, bf16 for full)")
    ap.add_argument("--device", default="cpu", help="where the random weights are initialized (cuda: fast)")
    args = ap.parse_args(argv)
    dtype = args.dtype or ("bf16" if args.size == "full" else "fp32")
    path = build_tiny(args.family, args.out, seed=args.seed, size=args.size, dtype=dtype, device=args.device)
    print(json.dumps({"family": args.family, "size": args.size, "dtype": dtype, "out": str(path)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
