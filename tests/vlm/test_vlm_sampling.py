"""vlm.sample, vlm.bench_sampling and the bench.sources live-model source on tiny random-weight models (CPU)."""
import json

import pytest

from tests.conftest import VLM_FAMILIES as FAMS, noise_image, require_vlm

torch = require_vlm()

from vlm import prompts as P  # noqa: E402
from vlm.load import load_model  # noqa: E402

TASKS = ("00_turning_on_radio", "13_loading_the_car")


@pytest.fixture(scope="session")
def loaded(tiny_dirs):
    return {f: load_model(f, tiny_dirs[f], quant="fp32", device="cpu") for f in FAMS}


_image = noise_image


def _image_dir(path, tasks=TASKS):
    from PIL import Image

    path.mkdir(exist_ok=True)
    for i, t in enumerate(tasks):
        Image.fromarray(_image(i)).save(path / f"{t}.png")
    return path


# ---------------------------------------------------------------------------------------------------- sample


@pytest.mark.parametrize("fam", FAMS)
def test_batched_sampling_k_per_task(loaded, fam, tmp_path):
    from vlm.sample import SampleCache, SampleRequest, sample

    reqs = [SampleRequest(t, P.build_prompt(t, "zero-shot").model_text, _image(i)) for i, t in
            enumerate(["00_turning_on_radio", "13_loading_the_car"])]
    got = list(sample(loaded[fam], reqs, k=2, batch_size=3, max_new_tokens=6, seed=3, temperature=1.0))
    assert sorted((s.task, s.index) for s in got) == [(t, i) for t in ("00_turning_on_radio", "13_loading_the_car")
                                                      for i in range(2)]
    assert [s.batch_size for s in got] == [3, 3, 3, 1]
    for s in got:
        assert s.inference_s > 0 and 1 <= s.completion_tokens <= 6 and isinstance(s.text, str)
        assert s.prompt_tokens > 100
        assert s.xml is not None  # the thesis extraction hands on the text even without a <root> block
    # the longer prompt has more tokens; both rows of a task see the same prompt
    by = {(s.task, s.index): s for s in got}
    assert by[("13_loading_the_car", 0)].prompt_tokens > by[("00_turning_on_radio", 0)].prompt_tokens
    assert by[("00_turning_on_radio", 0)].prompt_tokens == by[("00_turning_on_radio", 1)].prompt_tokens
    if fam == "qwen":  # resume: what is on disk is skipped; the same seed reproduces the same batch
        cache = SampleCache(tmp_path / "samples.jsonl")
        for s in got[:3]:
            cache.append(s)
        again = SampleCache(tmp_path / "samples.jsonl")
        assert again.done() == {(s.task, s.index) for s in got[:3]}
        rest = list(sample(loaded[fam], reqs, k=2, batch_size=3, max_new_tokens=6, seed=3, temperature=1.0,
                           skip=again.done()))
        assert [(s.task, s.index) for s in rest] == [("13_loading_the_car", 1)]
        rerun = list(sample(loaded[fam], reqs, k=2, batch_size=3, max_new_tokens=6, seed=3, temperature=1.0))
        assert [s.text for s in rerun] == [s.text for s in got]


def test_greedy_batched_equals_single(loaded):
    """Left padding: a prompt decodes the same alone and in a batch with a longer one."""
    from vlm.sample import SampleRequest, sample

    lm = loaded["smolvlm"]
    short = SampleRequest("a", "Turn on the radio.", _image(1))
    long = SampleRequest("b", P.build_prompt("00_turning_on_radio", "cot").model_text, _image(2))
    alone = list(sample(lm, [short], k=1, temperature=0, max_new_tokens=8))[0]
    both = list(sample(lm, [long, short], k=1, temperature=0, max_new_tokens=8, batch_size=2))
    assert both[1].task == "a" and both[1].text == alone.text


def test_sampler_requires_an_image_source(loaded, tmp_path):
    from vlm.sample import ImageRequired, Sampler, sample

    s = Sampler(loaded=loaded["qwen"], image_dir=str(tmp_path), max_new_tokens=4)
    with pytest.raises(ImageRequired, match="--image-dir"):
        s.request("00_turning_on_radio")
    from PIL import Image

    Image.fromarray(_image()).save(tmp_path / "00_turning_on_radio.png")
    out = list(sample(s, task="00_turning_on_radio", activity="turning_on_radio", condition="cot", n=2, seed=0))
    assert [o.index for o in out] == [0, 1] and all(o.tokens >= 1 for o in out)
    assert out[0].meta["prompt_source"] == "thesis"




def test_outputs_are_parsed_with_bt_compile_extraction():
    """A recorded thesis output gives its scene_analysis and XML; a sample's fields are extract()'s."""
    from bt_compile.extract import extract
    from tests.conftest import EPISODES
    from vlm.sample import parse_output

    path = EPISODES / "outputs.jsonl"
    if not path.exists():
        pytest.skip("../shared is not beside the repository")
    rows = [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()[:40] if line.strip()]
    texts = [r.get("output") or r.get("raw_output") or r.get("text") for r in rows]
    texts = [t for t in texts if t and "<root" in t and "scene_analysis" in t]
    assert texts, "no recorded output with a tree"
    for text in texts[:10]:
        xml, analysis = parse_output(text)
        ex = extract(text, mode="thesis")
        assert xml == ex.xml and analysis == ex.scene_analysis
        assert xml.lstrip().startswith("<root") and xml.rstrip().endswith("</root>")
    assert any(parse_output(t)[1] for t in texts)


def test_generation_limit_comes_from_the_checkpoint(tiny_dirs, tmp_path):
    import shutil

    from vlm.sample import DEFAULT_MAX_NEW_TOKENS, Sampler

    d = tmp_path / "q"
    shutil.copytree(tiny_dirs["qwen"], d)
    lm = load_model("qwen", d, quant="fp32", device="cpu")
    assert Sampler(loaded=lm).new_token_limit() == DEFAULT_MAX_NEW_TOKENS
    assert Sampler(loaded=lm, max_new_tokens=3).new_token_limit() == 3
    lm.model.generation_config.max_new_tokens = 5
    assert Sampler(loaded=lm).new_token_limit() == 5


def test_sample_cli_writes_and_resumes(tiny_dirs, tmp_path, capsys):
    from vlm.sample import main

    images = _image_dir(tmp_path / "img")
    argv = ["--model", "gemma", "--weights", str(tiny_dirs["gemma"]), "--quant", "fp32", "--device", "cpu",
            "--tasks", ",".join(TASKS), "--k", "2", "--max-new-tokens", "4", "--batch-size", "4",
            "--image-dir", str(images), "--out", str(tmp_path / "out"), "--prompt", "zero-shot"]
    assert main(argv) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["new_samples"] == 4
    rows = [json.loads(line) for line in (tmp_path / "out" / "samples.jsonl").read_text().splitlines()]
    assert sorted((r["task"], r["index"]) for r in rows) == [(t, i) for t in TASKS for i in range(2)]
    for r in rows:
        assert r["model"] == "gemma" and r["condition"] == "zero-shot" and r["batch_size"] == 4
        assert r["inference_s"] > 0 and 1 <= r["completion_tokens"] <= 4 and r["prompt_tokens"] > 100
        assert r["meta"]["prompt_source"] == "thesis"
    assert main(argv) == 0  # everything on disk: nothing sampled again
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["new_samples"] == 0
    assert main([a if a != "2" else "3" for a in argv]) == 0  # k = 3: only index 2 of each task is new
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["new_samples"] == 2 and out["total"] == 6


def test_bench_sampling_runs_on_cpu(tiny_dirs, capsys):
    from vlm.bench_sampling import main

    assert main(["--family", "smolvlm", "--weights", str(tiny_dirs["smolvlm"]), "--quant", "fp32",
                 "--device", "cpu", "--k", "2", "--max-new-tokens", "3", "--prompt", "zero-shot"]) == 0
    rep = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert rep["samples"] == 4 and rep["batches"] == 1 and rep["batch_size"] == 4
    assert rep["completion_tokens"] == 4 * 3  # --ignore-eos: exactly max_new_tokens each
    assert rep["samples_per_s"] == pytest.approx(4 / rep["wall_s"])
    assert rep["tokens_per_s"] == pytest.approx(12 / rep["wall_s"])
    assert rep["device"].startswith("cpu") and rep["quant"] == "fp32" and rep["params"] < 2_000_000


def test_bench_sources_live_model(tiny_dirs, tmp_path, monkeypatch):
    """The interface bench.sweep's `--model qwen --weights DIR` source uses: k samples per task, resumable."""
    import shutil

    from bench.sources import TaskRef, make_source, sample_key

    d = tmp_path / "qwen"
    shutil.copytree(tiny_dirs["qwen"], d)
    gen = json.loads((d / "generation_config.json").read_text())
    (d / "generation_config.json").write_text(json.dumps({**gen, "max_new_tokens": 5}))
    monkeypatch.setenv("BTBATCH_IMAGE_DIR", str(_image_dir(tmp_path / "img")))
    src = make_source("qwen", weights=str(d), quant="none")
    task = TaskRef("00_turning_on_radio", "turning_on_radio")
    got = list(src.samples(task, "cot", 2, set()))
    assert [s.index for s in got] == [1, 2]
    for s in got:
        assert s.source == "vlm:qwen" and s.model == "qwen" and isinstance(s.text, str)
        assert s.inference_s > 0 and 1 <= s.meta["tokens"] <= 5  # the checkpoint's limit applies
    rest = list(src.samples(task, "cot", 3, {sample_key(task.task, "cot", "qwen", i) for i in (1, 2)}))
    assert [s.index for s in rest] == [3]


def test_constrained_both_preprocesses_each_task_once(tiny_dirs, tmp_path, monkeypatch):
    """--constrained both: the plain and grammar labels share each task's request and processor row (one
    processor call per task and condition, not two), and the kept inputs are released afterwards."""
    import shutil

    from bench.sources import TaskRef, make_source
    from vlm import sample as S

    d = tmp_path / "qwen"
    shutil.copytree(tiny_dirs["qwen"], d)
    gen = json.loads((d / "generation_config.json").read_text())
    (d / "generation_config.json").write_text(json.dumps({**gen, "max_new_tokens": 300}))  # a tree fits
    monkeypatch.setenv("BTBATCH_IMAGE_DIR", str(_image_dir(tmp_path / "img")))
    calls = []
    real = S.prepare_inputs_cpu
    monkeypatch.setattr(S, "prepare_inputs_cpu", lambda lm, prompts, images: calls.append(len(prompts)) or real(
        lm, prompts, images))
    src = make_source("qwen", weights=str(d), quant="none", constrained="both")
    jobs = [(TaskRef(t, t.split("_", 1)[1]), c) for t in TASKS for c in ("cot", "zero-shot")]
    got = list(src.samples_many(jobs, 1, set()))
    assert sorted({s.model for s in got}) == ["qwen", "qwen+grammar"] and len(got) == 2 * 2 * 2
    assert calls == [1] * 4  # 2 tasks x 2 conditions, shared by both labels
    assert not src.plain._inputs["requests"] and not src.plain._inputs["rows"]
    assert src.plain._inputs is src.constrained._inputs


# ------------------------------------------------------------------------------------------ torch.compile


def _compile_unavailable() -> str | None:
    """Why torch.compile (inductor) cannot run on this machine, or None when it can."""
    try:
        f = torch.compile(lambda x: x * 2 + 1, backend="inductor", dynamic=False)
        assert torch.equal(f(torch.ones(3)), torch.full((3,), 3.0))
    except Exception as exc:  # e.g. no C++ compiler for inductor's CPU kernels
        return f"torch.compile cannot run on this CPU: {type(exc).__name__}: {str(exc)[:200]}"
    return None


def test_compiled_decoding_equals_eager_greedy(loaded):
    """cache="compile" (static cache, the decoding step through torch.compile) gives the eager tokens."""
    from vlm.sample import SampleRequest, compile_config, sample_requests

    why = _compile_unavailable()
    if why:
        pytest.skip(why)
    assert compile_config("cpu").mode == "default" and compile_config("cuda:0").mode == "reduce-overhead"
    lm = loaded["qwen"]
    reqs = [SampleRequest(t, P.build_prompt(t, "cot").model_text, _image(i)) for i, t in enumerate(TASKS)]
    kw = dict(k=2, batch_size=4, max_new_tokens=6, min_new_tokens=6, temperature=0, parse=False)
    eager = [s.text for s in sample_requests(lm, reqs, **kw)]
    compiled = list(sample_requests(lm, reqs, cache="compile", **kw))
    assert all(s.meta.get("compiled") for s in compiled)  # it really went through torch.compile
    assert [s.text for s in compiled] == eager
    assert all(s.completion_tokens == 6 for s in compiled)


def test_largest_batch_that_fits_halves_on_out_of_memory(loaded, monkeypatch):
    """batch_size="max": one batch of every job, halved and retried on out-of-memory until it fits."""
    from vlm import sample as S

    real, sizes = S._generate, []

    def tight(loaded, jobs, **kw):  # a device that fits 3 rows
        sizes.append(len(jobs))
        if len(jobs) > 3:
            raise torch.OutOfMemoryError("CUDA out of memory (simulated)")
        return real(loaded, jobs, **kw)

    monkeypatch.setattr(S, "_generate", tight)
    reqs = [S.SampleRequest(t, P.build_prompt(t, "cot").model_text, _image(i)) for i, t in enumerate(TASKS)]
    got = list(S.sample_requests(loaded["qwen"], reqs, k=4, batch_size="max", max_new_tokens=2, parse=False))
    assert sizes[:3] == [8, 4, 2] and all(n <= 2 for n in sizes[2:])
    assert sorted((s.task, s.index) for s in got) == [(t, i) for t in TASKS for i in range(4)]
    with pytest.raises(torch.OutOfMemoryError):
        list(S.sample_requests(loaded["qwen"], reqs, k=4, batch_size=8, max_new_tokens=2, parse=False))


def test_fast_path_preprocesses_each_task_once(loaded, monkeypatch):
    """The processor (image included) runs once per task, not once per sample or batch; legacy: per batch."""
    from vlm import sample as S

    calls = []
    real = S.prepare_inputs_cpu
    monkeypatch.setattr(S, "prepare_inputs_cpu", lambda lm, prompts, images: calls.append(len(prompts)) or real(
        lm, prompts, images))
    reqs = [S.SampleRequest(t, P.build_prompt(t, "cot").model_text, _image(i)) for i, t in enumerate(TASKS)]
    got = list(S.sample_requests(loaded["qwen"], reqs, k=3, batch_size=2, max_new_tokens=2, parse=False))
    assert len(got) == 6 and calls == [1, 1]  # two tasks: two processor calls for three batches
    calls.clear()
    list(S.sample_requests(loaded["qwen"], reqs, k=3, batch_size=2, max_new_tokens=2, parse=False, fast=False))
    assert calls == [2, 2, 2]
