"""The GPU-only paths on tiny models: 4-bit NF4 loading and sampling, QLoRA training (skipped without CUDA).

CI has no GPU, so these skip there; run them on a CUDA machine with bitsandbytes installed.
"""
import json

import numpy as np
import pytest

from tests.conftest import VLM_FAMILIES as FAMS, require_vlm

torch = require_vlm()
if not torch.cuda.is_available():
    pytest.skip("needs a CUDA GPU", allow_module_level=True)
pytest.importorskip("bitsandbytes")

from vlm import prompts as P  # noqa: E402
from vlm.load import load_model  # noqa: E402



@pytest.mark.parametrize("fam", FAMS)
def test_4bit_nf4_loads_and_samples(tiny_dirs, fam):
    import bitsandbytes as bnb

    from vlm.sample import SampleRequest, sample

    lm = load_model(fam, tiny_dirs[fam], quant="4bit", device="cuda")
    q = [m for m in lm.model.modules() if isinstance(m, bnb.nn.Linear4bit)]
    assert q and all(m.weight.quant_type == "nf4" for m in q)
    assert all(m.compute_dtype == torch.bfloat16 for m in q)
    img = (np.random.RandomState(0).rand(70, 90, 3) * 255).astype("uint8")
    reqs = [SampleRequest(t, P.build_prompt(t, "cot").model_text, img) for t in ("00_turning_on_radio",
                                                                                 "13_loading_the_car")]
    got = list(sample(lm, reqs, k=2, batch_size=4, max_new_tokens=8, temperature=0.7, seed=0))
    assert len(got) == 4 and all(1 <= s.completion_tokens <= 8 for s in got)


def test_qlora_steps_and_adapter_on_4bit_base(tiny_dirs, tmp_path):
    from PIL import Image

    from vlm.finetune import FinetuneConfig, finetune

    path = tmp_path / "train.jsonl"
    answer = P.assistant_text({"target": "radio_receiver"}, '<root main_tree_to_execute="MainTree"><BehaviorTree '
                              'ID="MainTree"><Action ID="TOGGLE_ON" obj="radio_receiver"/></BehaviorTree></root>')
    with open(path, "w") as fh:
        for i in range(4):
            Image.fromarray((np.random.RandomState(i).rand(40, 40, 3) * 255).astype("uint8")).save(tmp_path / f"{i}.png")
            fh.write(json.dumps({"id": f"ex{i}", "image": f"{i}.png",
                                 "messages": P.chat_messages(f"turn on radio {i}", answer)}) + "\n")
    cfg = FinetuneConfig(learning_rate=5e-3, max_steps=6, per_device_batch=2, effective_batch=2, optim="adamw_8bit")
    log = finetune("qwen", str(tiny_dirs["qwen"]), path, tmp_path / "adapter", cfg=cfg, device="cuda")
    assert log["quant"] == "4bit" and log["config"]["optim"] == "adamw_8bit"
    assert log["losses"][-1] < log["losses"][0], log["losses"]
    lm = load_model("qwen", tiny_dirs["qwen"], adapter=tmp_path / "adapter", merge_adapter=True, quant="4bit",
                    device="cuda")
    assert lm.adapter and not lm.merged  # a LoRA stays separate on a 4-bit base
