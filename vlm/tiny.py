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


# --- per-family builders: each returns (config, image_processor, processor_kwargs) ------------------------


def _qwen(out: Path):
    from transformers import Qwen2_5_VLConfig, Qwen2VLImageProcessorPil

    tok = build_tokenizer(QWEN_SPECIALS)
    ids = _token_ids(tok, QWEN_SPECIALS)
    _save_tokenizer(out, tok, dict(
        eos_token="<|im_end|>", pad_token="<|endoftext|>",
        extra_special_tokens={"image_token": "<|image_pad|>", "video_token": "<|video_pad|>",
                              "vision_start_token": "<|vision_start|>", "vision_end_token": "<|vision_end|>"},
    ))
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

    tok = build_tokenizer(GEMMA_SPECIALS)
    ids = _token_ids(tok, GEMMA_SPECIALS)
    _save_tokenizer(out, tok, dict(
        bos_token="<bos>", eos_token="<eos>", pad_token="<pad>", unk_token="<unk>",
        extra_special_tokens={"boi_token": "<start_of_image>", "eoi_token": "<end_of_image>",
                              "image_token": "<image_soft_token>"},
    ))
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

    tok = build_tokenizer(SMOLVLM_SPECIALS)
    ids = _token_ids(tok, SMOLVLM_SPECIALS)
    _save_tokenizer(out, tok, dict(
        bos_token="<|im_start|>", eos_token="<end_of_utterance>", pad_token="<|endoftext|>",
        unk_token="<|endoftext|>",
        extra_special_tokens={"fake_image_token": "<fake_token_around_image>", "image_token": "<image>",
                              "global_image_token": "<global-img>", "end_of_utterance_token": "<end_of_utterance>"},
    ))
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


def build_tiny(family: str, out: str | Path, *, seed: int = 0) -> Path:
    """Write a tiny random-weight checkpoint of `family` to `out` and return the path."""
    import torch

    fam = get_family(family)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    config, image_processor, processor_kwargs = _BUILDERS[fam.name](out)
    torch.manual_seed(seed)
    model = fam.model_class()(config)
    model.eval()
    model.save_pretrained(out, safe_serialization=True)
    _save_processor(out, fam, image_processor, processor_kwargs)
    (out / "TINY.md").write_text(
        f"Tiny random-weight {fam.name} checkpoint (seed {seed}) built by `python -m vlm.tiny`; "
        "for tests only, its outputs are noise.\n",
        encoding="utf-8",
    )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m vlm.tiny", description=__doc__.splitlines()[0])
    ap.add_argument("--family", required=True, choices=["qwen", "gemma", "smolvlm"])
    ap.add_argument("--out", required=True, help="directory to write (created)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    path = build_tiny(args.family, args.out, seed=args.seed)
    print(json.dumps({"family": args.family, "out": str(path)}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
