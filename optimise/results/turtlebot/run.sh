#!/bin/bash
# The TurtleBot3 Burger (turnpoint_jax/robots/turtlebot3-burger.json, its front 180 degrees read):
# CMA-ES and the zeroth-order gradient tuner, BUDGET seconds of wall time each, from the default gains;
# then the paper's decimetre reading, the untuned default and both tuned gains on 64 unseen worlds.
cd "$(dirname "$0")"  # run in a scratch copy of this folder (it writes runs*/, *.log and test_*.csv)
TRAIN="random:64:seed=11 utrap:16:seed=12 gaps:16:seed=13 paperlike:16:seed=14"
VAL="random:8:seed=21 utrap:4:seed=22 gaps:4:seed=23 paperlike:4:seed=24"
TEST="random:32:seed=31 utrap:8:seed=32 gaps:8:seed=33 paperlike:16:seed=34"
COMMON="--robot turtlebot3-burger --gains default --train $TRAIN --val $VAL --max-time 60 --no-progress --force"
B=${BUDGET:-600}
export TURNPOINT_CACHE_DIR=off  # each tuner compiles its own programs (no head start from the other's)
( time turnpoint tune $COMMON --method cmaes --time-budget $B --batch 8 --out runs ) > cmaes.log 2>&1
( time turnpoint tune $COMMON --method grad --estimator zeroth --time-budget $B --batch 16 --out runs_zeroth ) > zeroth.log 2>&1
for g in paper-dm default runs/cmaes/gains.json runs_zeroth/grad/gains.json; do
  echo "== $g" >> test.log
  ( time turnpoint eval $TEST --robot turtlebot3-burger --gains $g --no-progress --csv test_$(echo $g | tr '/' '_').csv --force ) 2>&1 | tail -12 >> test.log
done
echo done > DONE
