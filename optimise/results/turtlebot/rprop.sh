#!/bin/bash
# The zeroth-order gradient tuner with Rprop (--optimizer rprop --lr 0.2) beside CMA-ES on the TurtleBot3
# Burger, BUDGET seconds of wall time each (the results, section 7: BUDGET=600), tuner seeds 0 and 1,
# the four runs side by side so that they share the machine alike; then each tuned set on the 64 test
# worlds. Run in a scratch copy of this folder (it writes rp/, rp-*.log and test_rp_*).
cd "$(dirname "$0")"
TRAIN="random:64:seed=11 utrap:16:seed=12 gaps:16:seed=13 paperlike:16:seed=14"
VAL="random:8:seed=21 utrap:4:seed=22 gaps:4:seed=23 paperlike:4:seed=24"
TEST="random:32:seed=31 utrap:8:seed=32 gaps:8:seed=33 paperlike:16:seed=34"
COMMON="--robot turtlebot3-burger --gains default --train $TRAIN --val $VAL --max-time 60 --no-progress --force"
B=${BUDGET:-600}
export TURNPOINT_CACHE_DIR=off  # each run compiles its own programs
CMA="--method cmaes --batch 8"
ZR="--method grad --estimator zeroth --batch 16 --optimizer rprop --lr 0.2"
run() {  # run NAME ARGS...
  local name=$1; shift
  ( time turnpoint tune $COMMON "$@" --time-budget $B --out rp/$name ) > rp-$name.log 2>&1
}
run cmaes_s0 $CMA --seed 0 & run rprop_s0 $ZR --seed 0 & run cmaes_s1 $CMA --seed 1 & run rprop_s1 $ZR --seed 1 &
wait
ev() {  # ev LABEL GAINS: the 64 test worlds, 90 s horizon
  turnpoint eval $TEST --robot turtlebot3-burger --gains $2 --no-progress --csv test_rp_$1.csv --force 2>&1 \
    | tail -12 > test_rp_$1.log
}
ev cmaes_s0 rp/cmaes_s0/cmaes/gains.json & ev rprop_s0 rp/rprop_s0/grad/gains.json & wait
ev cmaes_s1 rp/cmaes_s1/cmaes/gains.json & ev rprop_s1 rp/rprop_s1/grad/gains.json & wait
echo done > DONE
