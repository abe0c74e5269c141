#!/bin/bash
# The zeroth-order gradient tuner with Rprop (--optimizer rprop) beside CMA-ES on the fast robot, BUDGET
# seconds of wall time each (the results, section 5: BUDGET=450), three runs side by side in each group
# so that the runs of a group share the machine alike; then every tuned set on the 64 test worlds. Run
# in a scratch copy of this folder (it writes rp*/, *.log and test_rp_*).
cd "$(dirname "$0")"
TRAIN="random:64:seed=11 utrap:16:seed=12 gaps:16:seed=13 paperlike:16:seed=14"
VAL="random:8:seed=21 utrap:4:seed=22 gaps:4:seed=23 paperlike:4:seed=24"
TEST="random:32:seed=31 utrap:8:seed=32 gaps:8:seed=33 paperlike:16:seed=34"
COMMON="--gains start_gains.json --train $TRAIN --val $VAL --max-time 30 --no-progress --force"
B=${BUDGET:-450}
export TURNPOINT_CACHE_DIR=off  # each run compiles its own programs
CMA="--method cmaes --batch 8"
ZR="--method grad --estimator zeroth --batch 16 --optimizer rprop"
group() {  # group NAME "ARGS 1" "ARGS 2" "ARGS 3": three runs side by side, into rpNAME/run1..3
  local name=$1; shift; local i=0
  for args in "$@"; do
    i=$((i + 1))
    ( time turnpoint tune $COMMON $args --time-budget $B --out rp$name/run$i ) > rp$name-run$i.log 2>&1 &
  done
  wait
}
group 1 "$CMA --seed 1" "$ZR --seed 1" "$ZR --seed 2"  # rprop's first step 0.05 (the default --lr)
group 2 "$CMA --seed 2" "$ZR --lr 0.2 --seed 1" "$ZR --lr 0.2 --seed 2"
group 3 "$CMA --seed 0" "$ZR --lr 0.2 --seed 0" "$ZR --lr 0.2 --zo-samples 2 --seed 1"
group 4 "$CMA --seed 1" "$ZR --lr 0.2 --seed 1" "$ZR --lr 0.2 --seed 3"
ev() {  # ev LABEL GAINS: the 64 test worlds, 90 s horizon
  turnpoint eval $TEST --gains $2 --no-progress --csv test_rp_$1.csv --force 2>&1 | tail -9 > test_rp_$1.log
}
ev cmaes_s0 rp3/run1/cmaes/gains.json & ev rprop_s0 rp3/run2/grad/gains.json & ev cmaes_s1 rp4/run1/cmaes/gains.json & wait
ev rprop_s1 rp4/run2/grad/gains.json & ev cmaes_s2 rp2/run1/cmaes/gains.json & ev rprop_s2 rp2/run3/grad/gains.json & wait
ev rprop_s3 rp4/run3/grad/gains.json & wait
echo done > DONE
