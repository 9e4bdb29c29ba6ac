"""Load a family's model + processor from a weights directory or hub id, optionally with a LoRA adapter.

`load_model("qwen", "/path/to/weights")` is the same code for a tiny random checkpoint (vlm.tiny) and
for the real Qwen2.5-VL-3B: only the directory differs. `trust_remote_code` is always False: every class
comes from transformers itself. Quantization (`--quant`): "bf16" / "fp32" load the weights in that dtype;
"4bit" is bitsandbytes NF4 with bf16 compute and double quantization (QLoRA) and "8bit" bitsandbytes
LLM.int8, both GPU only; "none" (bench.sweep's spelling) is no quantization: bf16 on a GPU, fp32 on CPU.
`default_quant(device)` is what a command uses when no --quant is given.
"""

from __future__ import annotations

import json
import os
import re
import importlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from vlm.families import Family, get_family

QUANTS = ("bf16", "fp32", "4bit", "8bit", "none")


class WeightsNotFound(RuntimeError):
    """The weights are neither a local directory nor reachable on the hub. str() is one line."""


class QuantizationUnavailable(RuntimeError):
    """4-bit was asked for where bitsandbytes/CUDA is not available. str() is one line."""


@dataclass
class LoadedModel:
    model: Any  # transformers PreTrainedModel (or peft PeftModel when an unmerged adapter is attached)
    processor: Any  # the family's processor (tokenizer + image processor + chat template)
    family: Family
    weights: str
    adapter: str | None
    merged: bool
    quant: str
    device: str
    dtype: Any

    @property
    def tokenizer(self):
        return self.processor.tokenizer


def _offline() -> bool:
    return os.environ.get("HF_HUB_OFFLINE", "0").lower() in ("1", "true", "yes") or os.environ.get(
        "TRANSFORMERS_OFFLINE", "0"
    ).lower() in ("1", "true", "yes")


def resolve_weights(family: Family, weights: str | os.PathLike | None) -> str:
    """A local directory, or a hub id that is in the local cache (offline) / reachable (online).

    Raises WeightsNotFound with a one-line message naming `--weights DIR` otherwise.
    """
    ref = str(weights) if weights else family.default_id
    path = Path(ref).expanduser()
    if path.is_dir():
        if not (path / "config.json").is_file():
            raise WeightsNotFound(f"{path} has no config.json: not a {family.name} weights directory (pass --weights DIR)")
        return str(path)
    if not re.fullmatch(r"[A-Za-z0-9][\w.-]*/[\w.-]+", ref) or path.exists():
        raise WeightsNotFound(f"weights directory {ref} does not exist (pass --weights DIR with a {family.name} checkpoint)")
    try:
        from huggingface_hub import snapshot_download

        snapshot_download(ref, local_files_only=_offline(), allow_patterns=["config.json"])
    except Exception as exc:  # offline without a cached copy, no network, unknown repo, ...
        why = "offline and not in the local cache" if _offline() else f"hub unreachable: {type(exc).__name__}"
        raise WeightsNotFound(
            f"cannot load {family.name} weights {ref!r} ({why}); pass --weights DIR with a local checkpoint"
        ) from None
    return ref


def _torchvision_available() -> bool:
    from transformers.utils import is_torchvision_available

    return is_torchvision_available()


def load_processor(family: Family | str, weights: str):
    """The family's processor for `weights`.

    With torchvision installed this is `AutoProcessor.from_pretrained`. Without it (or when that fails for
    want of a video processor config), transformers cannot build the video processor that Qwen2.5-VL's and
    SmolVLM's processors insist on, even for images; then the same processor class is built from its saved parts (tokenizer, image processor, chat template, processor
    kwargs) with the video processor left out. Image-only use is identical.
    """
    from transformers import AutoImageProcessor, AutoProcessor, AutoTokenizer

    fam = get_family(family) if isinstance(family, str) else family
    cls = fam.processor_class()
    _allow_smolvlm_without_num2words(cls)
    if _torchvision_available() or "video_processor" not in cls.get_attributes():
        try:
            return AutoProcessor.from_pretrained(weights, trust_remote_code=False)
        except Exception:  # e.g. a checkpoint without video_preprocessor_config.json: build from the parts
            if "video_processor" not in cls.get_attributes():
                raise
    tokenizer = AutoTokenizer.from_pretrained(weights, trust_remote_code=False)
    image_processor = AutoImageProcessor.from_pretrained(weights, trust_remote_code=False)
    kwargs = _processor_kwargs(weights)
    chat_template = _chat_template(weights)
    return _without_video(cls)(
        image_processor=image_processor, tokenizer=tokenizer, video_processor=None, chat_template=chat_template,
        **kwargs,
    )


def _video_intro_needs_num2words(*_args, **_kwargs):
    raise ImportError("SmolVLM video prompts need num2words (pip install num2words); images do not")


def _allow_smolvlm_without_num2words(cls: type) -> None:
    """Let SmolVLM's processor be built without the `num2words` package.

    transformers' SmolVLMProcessor refuses to construct when num2words is missing, although it only uses
    it to spell out frame counts in video prompts. btbatch sends images only, so the missing function is
    replaced by one that raises if a video prompt ever asks for it; images are processed identically.
    """

    module = importlib.import_module(cls.__module__)
    if hasattr(module, "num2words") and not module.num2words:
        module.num2words = _video_intro_needs_num2words


def _processor_kwargs(weights: str) -> dict:
    from huggingface_hub import hf_hub_download

    try:
        path = Path(weights) / "processor_config.json"
        if not path.is_file():
            path = Path(hf_hub_download(weights, "processor_config.json"))
        raw = json.loads(path.read_text(encoding="utf-8"))
    except Exception:
        return {}
    return {k: v for k, v in raw.items() if k not in ("processor_class", "image_processor", "video_processor",
                                                      "chat_template", "auto_map") and not isinstance(v, dict)}


def _chat_template(weights: str) -> str | None:
    from huggingface_hub import hf_hub_download

    for name in ("chat_template.jinja", "chat_template.json"):
        try:
            path = Path(weights) / name
            if not path.is_file():
                path = Path(hf_hub_download(weights, name))
            text = path.read_text(encoding="utf-8")
            return json.loads(text)["chat_template"] if name.endswith(".json") else text
        except Exception:
            continue
    return None


_NO_VIDEO_CACHE: dict[type, type] = {}


def _without_video(cls: type) -> type:
    if cls not in _NO_VIDEO_CACHE:

        def check_argument_for_proper_class(self, argument_name, argument):
            if argument_name == "video_processor" and argument is None:
                return None
            return cls.check_argument_for_proper_class(self, argument_name, argument)

        sub = type(cls.__name__, (cls,), {"check_argument_for_proper_class": check_argument_for_proper_class,
                                           "__module__": cls.__module__, "__doc__": cls.__doc__})
        _NO_VIDEO_CACHE[cls] = sub
    return _NO_VIDEO_CACHE[cls]


def _pick_device(device: str) -> str:
    import torch

    if device == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return device


def _cuda_requested(device: str) -> bool:
    import torch

    return torch.cuda.is_available() and (device in ("auto", "cuda") or device.startswith("cuda"))


def default_quant(device: str = "auto") -> str:
    """4bit on a GPU with bitsandbytes, bf16 on a GPU without it, fp32 on CPU."""
    if not _cuda_requested(device):
        return "fp32"
    try:
        import bitsandbytes  # noqa: F401

        return "4bit"
    except ImportError:
        return "bf16"


def _quant_kwargs(quant: str, device: str) -> tuple[dict, Any]:
    """from_pretrained kwargs and the compute dtype for a --quant value on `device` (already resolved)."""
    import torch

    if quant not in QUANTS:
        raise ValueError(f"unknown --quant {quant!r}; choose one of {QUANTS}")
    if quant == "none":
        quant = "bf16" if device.startswith("cuda") else "fp32"
    if quant == "fp32":
        return {"dtype": torch.float32}, torch.float32
    if quant == "bf16":
        return {"dtype": torch.bfloat16}, torch.bfloat16
    if not device.startswith("cuda") or not torch.cuda.is_available():
        raise QuantizationUnavailable(
            f"--quant {quant} (bitsandbytes) needs a CUDA GPU; on CPU use --quant bf16 or --quant fp32"
        )
    try:
        import bitsandbytes  # noqa: F401
    except ImportError:
        raise QuantizationUnavailable(f"--quant {quant} needs bitsandbytes (pip install 'btbatch[gpu]')") from None
    from transformers import BitsAndBytesConfig

    if quant == "8bit":
        return {"quantization_config": BitsAndBytesConfig(load_in_8bit=True), "dtype": torch.bfloat16}, torch.bfloat16
    bnb = BitsAndBytesConfig(
        load_in_4bit=True,
        bnb_4bit_quant_type="nf4",
        bnb_4bit_compute_dtype=torch.bfloat16,
        bnb_4bit_use_double_quant=True,
    )
    return {"quantization_config": bnb, "dtype": torch.bfloat16}, torch.bfloat16


def load_model(
    family: str,
    weights: str | os.PathLike | None = None,
    *,
    adapter: str | os.PathLike | None = None,
    merge_adapter: bool = False,
    quant: str = "bf16",
    device: str = "auto",
) -> LoadedModel:
    """Load model + processor of `family` from `weights` (dir or hub id; None = the family's default id)."""
    fam = get_family(family)
    ref = resolve_weights(fam, weights)
    if adapter is not None:
        _check_adapter(adapter)  # before the (possibly long) base load
    dev = _pick_device(device)
    kwargs, dtype = _quant_kwargs(quant, dev)
    config_type = _config_model_type(ref)
    from transformers import AutoModelForImageTextToText

    cls = fam.model_class() if config_type in (None, fam.model_type) else AutoModelForImageTextToText
    quantized = "quantization_config" in kwargs
    if quantized:
        kwargs["device_map"] = {"": dev}
    model = cls.from_pretrained(ref, trust_remote_code=False, **kwargs)
    if not quantized:
        model.to(dev)
    processor = load_processor(fam, ref)
    merged = False
    if adapter is not None:  # a LoRA cannot be merged into bitsandbytes weights: it stays separate there
        merged = merge_adapter and not quantized
        model = attach_adapter(model, adapter, merge=merged)
    model.eval()
    return LoadedModel(model=model, processor=processor, family=fam, weights=ref,
                       adapter=str(adapter) if adapter else None, merged=merged, quant=quant, device=dev,
                       dtype=dtype)


def attach_adapter(model, adapter: str | os.PathLike, *, merge: bool = False):
    """Attach a saved PEFT LoRA adapter; merge it into the base weights when `merge` (not for 4-bit bases)."""
    from peft import PeftModel

    path = _check_adapter(adapter)
    peft_model = PeftModel.from_pretrained(model, str(path), is_trainable=False)
    if merge:
        return peft_model.merge_and_unload()
    return peft_model


def _check_adapter(adapter: str | os.PathLike) -> Path:
    path = Path(adapter)
    if not (path / "adapter_config.json").is_file():
        raise WeightsNotFound(f"adapter directory {adapter} has no adapter_config.json (pass --adapter DIR)")
    return path


def _config_model_type(ref: str) -> str | None:
    path = Path(ref) / "config.json"
    if path.is_file():
        return json.loads(path.read_text(encoding="utf-8")).get("model_type")
    return None
