#!/usr/bin/env bash
# The compile time (and throughput) of another tree against this one on the GPU, alternating in one call:
# `bash bench/gpu/ab_compile.sh DIR` (DIR: e.g. an older commit's `git archive`), after figures.sh has installed
# the wheels (/tmp/site). Prints one line per run: tree, command, compile_s, episodes/s, verdict digest.
set -u
other=$(cd "${1:?ab_compile.sh DIR}" && pwd); here=$PWD
export BTBATCH_JAX_CACHE=off PYTHONUNBUFFERED=1
line() { python3 -c "import json,sys; d=json.loads(sys.stdin.read().strip().splitlines()[-1]); print(round(d['compile_s'],2), round(d['episodes_per_s']), d.get('verdict_sha256','-')[:8])"; }
for i in 1 2; do for t in other here; do d=$other; [ $t = here ] && d=$here
  r=$(cd "$d" && PYTHONPATH=$d:/tmp/site timeout 100 python3 -m bench.throughput --json --instances 65536 --samples 8 --no-baselines --repeats 3 2>/dev/null | line)
  echo "$i $t eval65kx8 $r"
  r=$(cd "$d" && PYTHONPATH=$d:/tmp/site timeout 100 python3 -m bench.profile --json --instances 65536 --repeats 3 2>/dev/null | line)
  echo "$i $t runner65k $r"
done; done
