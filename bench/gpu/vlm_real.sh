#!/usr/bin/env bash
# Real-size VLM sampling figures (issue 14): full-architecture random-weight checkpoints (python -m vlm.tiny
# --size full) timed by python -m vlm.bench_sampling, 1,024 forced new tokens, batch 8 / 32 / 128, the
# original sampling path ("before", --legacy) and the fast one ("after"), with the bandwidth bound's fraction.
#
# Usage: bench/gpu/vlm_real.sh PART, PART one of
#   smoke                      reduced models of the three families through the paths the parts use (fast,
#                              legacy, NF4, constrained vs free at 400 tokens: the grammar's cost), few tokens
#   smoke-cache                reduced qwen with static cache, torch.compile and --batch-size max
#   F-Q, F in qwen gemma smolvlm, Q in bf16 nf4 (e.g. gemma-nf4)
#                              "after": build, the fast path at 8,32,128
#   F-Q-legacy                 "before": the original path (--legacy) at 8,32,128 (builds unless kept)
#   F-compile                  the fast path with static cache + torch.compile (reduce-overhead: CUDA graphs)
#                              at 8,32,128, bf16 (one compile per batch size, untimed warm-up)
#   qwen-target                Qwen2.5-VL-3B bf16 at batch 64 (the issue's >= 50% target): legacy, fast,
#                              static cache, torch.compile
#   all                        every part above in order (a host without a per-command limit)
# Each part is meant for one 10-minute device command: every step has its own time limit (a cap: a full
# part's build + bench caps add up to 550 s) and writes $OUT/NAME.out (one JSON line per batch size, as
# it finishes), so what finished comes back even when a step runs out of time. A part builds its checkpoint in /tmp unless a warm machine kept it.
# VLM_REAL_DEVICE=cpu runs the smoke parts on a CPU host (fp32 instead of bf16/NF4, fewer tokens): the
# same commands and flags, what CI-sized machines can check. Wheels (bitsandbytes, llguidance) are
# installed from .wheels-gpu/ or .whl/ when present.
set -u
OUT=${OUT:-out/gpu}; mkdir -p "$OUT"
DEV=${VLM_REAL_DEVICE:-cuda}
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
    if "samples_per_s" not in d: print("  ", l.strip()[:160]); continue
    print("   %s %s b=%s %s/%s%s: %.2f samples/s %.0f tok/s step %.1f ms bound %.2f ms frac %.3f mem %.1f GiB%s" % (
        d["family"], d["quant"], d["batch_size_used"], d["path"], d["cache"], "+grammar" if d["constrained"] else "",
        d["samples_per_s"], d["tokens_per_s"], d["step_ms"], d["bound_step_ms"], d["bound_fraction"],
        d.get("peak_memory_gib", 0), " mask %.2f ms/token" % d["mask_ms_per_token"] if "mask_ms_per_token" in d
        else ""))' 2>/dev/null
  [ $rc -ne 0 ] && tail -c 1200 "$OUT/$name.err"; return 0; }
if [ "$DEV" = cuda ]; then
  case "$(nvidia-smi --query-gpu=name --format=csv,noheader | head -1)" in
    *H200*) HBM=4.8;;   # H200 HBM3e
    *) HBM=3.35;;       # H100 SXM HBM3
  esac
  nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader
  BF=bf16; NF=4bit; TOK=1024; SMOKE_TOK=400
else
  HBM=0.05; BF=fp32; NF=fp32; TOK=16; SMOKE_TOK=400  # a CPU has no HBM: the bound is only computed
  export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
fi
python3 -c "import torch, transformers; print('torch', torch.__version__, 'transformers', transformers.__version__)"
B="python3 -m vlm.bench_sampling --device $DEV --max-new-tokens $TOK --image-size 320x240 --hbm-tb-s $HBM"
build() {  # build FAMILY SIZE: the checkpoint in /tmp/SIZE_FAMILY unless a warm machine kept it
  [ -f /tmp/$2_$1/TINY.md ] && { echo "== build_$2_$1 (kept)"; return 0; }
  local dt=bf16; [ "$DEV" = cpu ] || [ "$2" = reduced ] && dt=fp32
  step build_$2_$1 100 python3 -m vlm.tiny --family $1 --size $2 --dtype $dt --device $DEV --out /tmp/$2_$1; }
family_part() {  # family_part FAMILY QUANT NAME [bench flags]: 8,32,128 at 1,024 forced tokens
  local f=$1 q=$2 name=$3; shift 3; build $f full
  step ${f}_${name} 450 $B --family $f --weights /tmp/full_$f --quant $q --batch-sizes 8,32,128 "$@"; }
part=${1:-all}
run_part() {
  case "$1" in
  smoke)  # every path of the parts on reduced models (and the grammar's cost per token), a few tokens
    for f in qwen gemma smolvlm; do
      build $f reduced
      R="python3 -m vlm.bench_sampling --device $DEV --family $f --weights /tmp/reduced_$f --image-size 320x240 --hbm-tb-s $HBM"
      step smoke_${f}_paths 150 $R --quant $BF --batch-sizes 2,4 --max-new-tokens 16
      step smoke_${f}_legacy 60 $R --quant $BF --batch-sizes 4 --max-new-tokens 16 --legacy
      step smoke_${f}_nf4 60 $R --quant $NF --batch-sizes 4 --max-new-tokens 16
      step smoke_${f}_grammar 120 $R --quant $BF --batch-sizes 4 --max-new-tokens $SMOKE_TOK --constrained --no-ignore-eos
      step smoke_${f}_free 120 $R --quant $BF --batch-sizes 4 --max-new-tokens $SMOKE_TOK --no-ignore-eos
    done;;
  smoke-cache)  # the preallocated and the compiled KV cache, and the largest batch that fits
    build qwen reduced
    R="python3 -m vlm.bench_sampling --device $DEV --family qwen --weights /tmp/reduced_qwen --image-size 320x240 --hbm-tb-s $HBM"
    step smoke_qwen_static 60 $R --quant $BF --batch-sizes 4 --max-new-tokens 16 --cache static
    step smoke_qwen_compile 240 $R --quant $BF --batch-sizes 4 --max-new-tokens 16 --cache compile
    step smoke_qwen_max 60 $R --quant $BF --k 4 --batch-size max --max-new-tokens 16;;
  qwen-bf16|gemma-bf16|smolvlm-bf16) family_part ${1%%-*} $BF bf16_fast;;
  qwen-nf4|gemma-nf4|smolvlm-nf4) family_part ${1%%-*} $NF nf4_fast;;
  qwen-bf16-legacy|gemma-bf16-legacy|smolvlm-bf16-legacy) family_part ${1%%-*} $BF bf16_legacy --legacy;;
  qwen-nf4-legacy|gemma-nf4-legacy|smolvlm-nf4-legacy) family_part ${1%%-*} $NF nf4_legacy --legacy;;
  qwen-compile|gemma-compile|smolvlm-compile) family_part ${1%%-*} $BF bf16_compile --cache compile;;
  qwen-target)  # Qwen2.5-VL-3B bf16 at batch 64: the target (>= 50% of the bound)
    build qwen full
    step qwen_target_legacy 90 $B --family qwen --weights /tmp/full_qwen --quant $BF --batch-sizes 64 --legacy
    step qwen_target_fast 90 $B --family qwen --weights /tmp/full_qwen --quant $BF --batch-sizes 64
    step qwen_target_static 90 $B --family qwen --weights /tmp/full_qwen --quant $BF --batch-sizes 64 --cache static
    step qwen_target_compile 180 $B --family qwen --weights /tmp/full_qwen --quant $BF --batch-sizes 64 --cache compile;;
  *) echo "unknown part $1 (smoke, smoke-cache, F-bf16, F-nf4, F-bf16-legacy, F-nf4-legacy, F-compile for F in qwen gemma smolvlm, qwen-target, all)"
     exit 2;;
  esac
}
if [ "$part" = all ]; then
  for p in smoke smoke-cache qwen-target; do run_part $p; done
  for f in qwen gemma smolvlm; do
    for p in bf16 nf4 bf16-legacy nf4-legacy compile; do run_part $f-$p; done
    rm -rf /tmp/full_$f
  done
else
  run_part "$part"
fi
