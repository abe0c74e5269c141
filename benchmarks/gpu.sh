#!/usr/bin/env bash
# The GPU figures in one run (docs/performance.md, "On a GPU"): `turnpoint bench` at 4096, 16384 and
# 65536 worlds (the step, the gradient; at 4096 also the early exit and the evaluation pipeline), and
# `turnpoint eval` of 4096 generated worlds with their shortest paths. Every report and its printed
# table go to RESULTS_DIR.
#
#   bash benchmarks/gpu.sh RESULTS_DIR
#
# It installs nothing: jax with a GPU backend, optax, numpy and matplotlib must be there already (a
# machine without network access can run it as it is; the project itself is read from this checkout).
# It stops at once when JAX sees no GPU. For a dry run on a CPU, with smaller sizes:
#
#   REQUIRE_GPU=0 SIZES="64 128" EVAL_WORLDS=16 bash benchmarks/gpu.sh /tmp/gpu-dry-run
set -euo pipefail
out=${1:?usage: bash benchmarks/gpu.sh RESULTS_DIR}
sizes=${SIZES:-4096 16384 65536}
eval_worlds=${EVAL_WORLDS:-4096}
cd "$(dirname "$0")/.."
mkdir -p "$out"
export PYTHONPATH="$PWD${PYTHONPATH:+:$PYTHONPATH}" PYTHONUNBUFFERED=1

python3 - "${REQUIRE_GPU:-1}" <<'EOF' | tee "$out/devices.txt"
import sys

import jax

devices = jax.devices()
print(f"jax {jax.__version__}: {len(devices)} x {devices[0].platform} ({devices[0].device_kind})")
if sys.argv[1] != "0" and devices[0].platform != "gpu":
    sys.exit("benchmarks/gpu.sh: JAX sees no GPU (REQUIRE_GPU=0 runs it anyway)")
EOF

first=${sizes%% *}
for n in $sizes; do
  # The numpy reference and the baseline planners are CPU figures; the early exit and the pipeline are
  # measured at the first size only.
  skip=(numpy planners)
  [ "$n" = "$first" ] || skip+=(early-exit pipeline)
  python3 -m turnpoint_jax.cli bench --worlds "$n" --steps 200 --skip "${skip[@]}" \
    --json "$out/bench_$n.json" --force | tee "$out/bench_$n.txt"
done
python3 -m turnpoint_jax.cli eval "random:$eval_worlds:seed=0" --no-progress \
  --json "$out/eval_$eval_worlds.json" --force | tee "$out/eval_$eval_worlds.txt"
echo "wrote the reports in $out"
