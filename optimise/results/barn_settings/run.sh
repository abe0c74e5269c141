#!/bin/bash
# BARN's Jackal under today's planner defaults: CMA-ES and the zeroth-order gradient tuner (Rprop), BUDGET
# seconds of wall time each, side by side, from the barn preset of 2026-12-12 (stage 1); the planner
# settings chosen on the validation worlds with stage 1's CMA-ES gains (sweep); both tuners again under
# the chosen settings from stage 1's CMA-ES gains (stage 2); then barn:test, never used before, for each.
# Run from the repository root with DATA set to the benchmark data folder; it writes under $OUT.
set -e
OUT=${OUT:-runs/barn_settings}
B=${BUDGET:-900}
VAL=optimise/results/barn_val
export TURNPOINT_CACHE_DIR=off  # each tuner compiles its own programs (no head start from the other's)
common() {
  echo --tune-rd --train barn:train --val $VAL --data "$DATA" --time-budget $B --max-time 30 --seed 0 \
    --val-every 2 --no-progress --force
}
tuners() {  # START SETTINGS FOLDER
  turnpoint tune --method cmaes --batch 8 --population 8 $(common) --gains "$1" --settings "$2" --out "$3" \
    > "$3.cmaes.log" 2>&1 &
  turnpoint tune --method grad --estimator zeroth --batch 16 --optimizer rprop --lr 0.2 $(common) \
    --gains "$1" --settings "$2" --out "$3" > "$3.grad.log" 2>&1
  wait
}
mkdir -p "$OUT"
tuners optimise/results/barn_settings/stage1/start.json default "$OUT/stage1"  # the barn preset of 2026-12-12
for s in default default,clearance_brake=0.03 default,clearance_brake=0.1 default,clearance_brake=0.15 \
    default,body_clearance=off default,body_clearance=0.1 default,passage_margin=off \
    default,passage_margin=0.02 default,passage_margin=0.03 default,passage_margin=0.05 \
    default,passage_margin=0.07 default,passage_margin=0.15 default,side_guard=off \
    default,minimum_patience=5 default,turn_hold=off default,passage_margin=0.05,clearance_brake=0.03 \
    default,passage_margin=0.05,body_clearance=off; do
  echo "== $s" >> "$OUT/sweep.log"
  turnpoint eval $VAL --gains "$OUT/stage1/cmaes/gains.json" --settings "$s" --no-shortest --no-progress \
    | grep -E "^barn_val|^optimise" >> "$OUT/sweep.log"
done
tuners "$OUT/stage1/cmaes/gains.json" default,passage_margin=0.05 "$OUT/stage2"
for g in paper default optimise/results/barn_settings/stage1/start.json barn "$OUT/stage1/cmaes/gains.json" "$OUT/stage1/grad/gains.json" \
    "$OUT/stage2/cmaes/gains.json" "$OUT/stage2/grad/gains.json"; do
  for s in default default,passage_margin=0.05; do
    echo "== $g, settings $s" >> "$OUT/test_eval.log"
    turnpoint eval barn:test --data "$DATA" --gains "$g" --settings "$s" --no-progress >> "$OUT/test_eval.log"
  done
done
