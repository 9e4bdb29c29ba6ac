#!/usr/bin/env bash
# Real-size VLM sampling figures (issue 14) on one CUDA GPU: full-architecture random-weight checkpoints
# (python -m vlm.tiny --size full) timed by python -m vlm.bench_sampling, 1,024 forced new tokens.
# Usage: bench/gpu/vlm_real.sh PART  with PART one of smoke | qwen | rest | all (see below); called by
# bench/gpu/figures.sh vlm-real. Each step has its own time limit and writes $OUT/NAME.out (JSON lines), so
# whatever finished comes back from a device call that runs out of time. Wheels (bitsandbytes, llguidance)
# are installed from .wheels-gpu/ or .whl/ when present.
set -u
OUT=${OUT:-out/gpu}; mkdir -p "$OUT"
for d in .wheels-gpu .whl; do
  ls $d/*.whl >/dev/null 2>&1 && python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir \
    --upgrade --target /tmp/site $d/*.whl >>"$OUT/pip.log" 2>&1
done
export PYTHONPATH=$PWD:/tmp/site HF_HUB_OFFLINE=1 PYTHONUNBUFFERED=1 TOKENIZERS_PARALLELISM=false
step() { local name=$1 lim=$2; shift 2; echo "== $name"; local t0=$(date +%s)
  timeout "$lim" "$@" >"$OUT/$name.out" 2>"$OUT/$name.err"; local rc=$?
  echo "   rc=$rc $(( $(date +%s) - t0 ))s"; grep '^{' "$OUT/$name.out" | python3 -c '
import sys, json
for l in sys.stdin:
    d = json.loads(l)
    if "error" in d: print("  ", d.get("batch_size"), d["error"][:120]); continue
    print("   %s %s b=%s %s/%s: %.2f samples/s %.0f tok/s step %.1f ms bound %.2f ms frac %.3f mem %.1f GiB" % (
        d["family"], d["quant"], d["batch_size"], d["path"], d["cache"], d["samples_per_s"], d["tokens_per_s"],
        d["step_ms"], d["bound_step_ms"], d["bound_fraction"], d.get("peak_memory_gib", 0)))' 2>/dev/null
  [ $rc -ne 0 ] && tail -c 1200 "$OUT/$name.err"; return 0; }
case "$(nvidia-smi --query-gpu=name --format=csv,noheader | head -1)" in
  *H200*) HBM=4.8;;   # H200 HBM3e
  *) HBM=3.35;;       # H100 SXM HBM3
esac
B="python3 -m vlm.bench_sampling --device cuda --max-new-tokens 1024 --image-size 320x240 --hbm-tb-s $HBM"
build() { step build_$1 70 python3 -m vlm.tiny --family $1 --size full --dtype bf16 --device cuda --out /tmp/full_$1; }
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
python3 -c "import torch, transformers; print('torch', torch.__version__, 'transformers', transformers.__version__)"
part=${1:-all}
if [ "$part" = smoke ] || [ "$part" = all ]; then  # the CPU-tested paths on the GPU, reduced models (fast)
  for f in qwen gemma smolvlm; do
    step red_$f 60 python3 -m vlm.tiny --family $f --size reduced --out /tmp/red_$f
    step redbench_$f 60 python3 -m vlm.bench_sampling --device cuda --family $f --weights /tmp/red_$f --quant 4bit \
      --batch-sizes 8 --max-new-tokens 400 --constrained --no-ignore-eos
  done
fi
if [ "$part" = qwen ] || [ "$part" = all ]; then  # the target: Qwen2.5-VL-3B bf16 at batch 64, before/after
  build qwen
  step qwen_bf16_b64_legacy 100 $B --family qwen --weights /tmp/full_qwen --quant bf16 --batch-sizes 64 --legacy
  step qwen_bf16_fast 200 $B --family qwen --weights /tmp/full_qwen --quant bf16 --batch-sizes 64,8,32,128
  step qwen_bf16_b64_static 100 $B --family qwen --weights /tmp/full_qwen --quant bf16 --batch-sizes 64 --cache static
  step qwen_nf4_fast 200 $B --family qwen --weights /tmp/full_qwen --quant 4bit --batch-sizes 8,32,128
fi
if [ "$part" = one-call ]; then  # what fits one short device command, by priority; the parts above split it all
  step red_qwen 40 python3 -m vlm.tiny --family qwen --size reduced --out /tmp/red_qwen
  step redbench_qwen_bf16 40 python3 -m vlm.bench_sampling --device cuda --family qwen --weights /tmp/red_qwen \
    --quant bf16 --batch-sizes 8 --max-new-tokens 400 --constrained --no-ignore-eos
  grep -q '^{"family"' "$OUT/redbench_qwen_bf16.out" || { echo "smoke failed: stopping"; exit 1; }
  build qwen
  step qwen_bf16_b64_legacy 55 $B --family qwen --weights /tmp/full_qwen --quant bf16 --batch-sizes 64 --legacy
  step qwen_bf16_fast 100 $B --family qwen --weights /tmp/full_qwen --quant bf16 --batch-sizes 64,8,128
  step qwen_nf4_b32 50 $B --family qwen --weights /tmp/full_qwen --quant 4bit --batch-sizes 32
  rm -rf /tmp/full_qwen
  build smolvlm
  step smolvlm_bf16_fast 60 $B --family smolvlm --weights /tmp/full_smolvlm --quant bf16 --batch-sizes 8,128
  step smolvlm_nf4_b32 40 $B --family smolvlm --weights /tmp/full_smolvlm --quant 4bit --batch-sizes 32
  build gemma
  step gemma_bf16_b32 60 $B --family gemma --weights /tmp/full_gemma --quant bf16 --batch-sizes 32
fi
if [ "$part" = rest ] || [ "$part" = all ]; then
  for f in smolvlm gemma; do
    build $f
    step ${f}_bf16_fast 150 $B --family $f --weights /tmp/full_$f --quant bf16 --batch-sizes 8,32,128
    step ${f}_nf4_fast 150 $B --family $f --weights /tmp/full_$f --quant 4bit --batch-sizes 8,32,128
  done
fi
