#!/bin/bash
# The Neobotix MP-500 (turnpoint_jax/robots/mp-500.json: 1.5 m/s, a 0.605 m disc, its front 180 degrees
# read) in generated worlds drawn for its size: every length of each world times 2.4 (scale=2.4; the
# feasibility check for its own disc, robot_radius=0.605). CMA-ES and the zeroth-order gradient tuner
# from start.json (the default gains with R_D 0.96 m, since the default's 0.4 m lies inside this disc),
# R_D tuned too, BUDGET seconds of wall time each, side by side (so both run under the same load); then
# the paper's decimetre reading, the untuned default, the start and both tuned gains on 64 unseen worlds.
cd "$(dirname "$0")"  # run in a scratch copy of this folder (it writes runs*/, *.log and test_*.csv)
S=",scale=2.4,robot_radius=0.605"
TRAIN="random:64:seed=11$S utrap:16:seed=12$S gaps:16:seed=13$S paperlike:16:seed=14$S"
VAL="random:8:seed=21$S utrap:4:seed=22$S gaps:4:seed=23$S paperlike:4:seed=24$S"
TEST="random:32:seed=31$S utrap:8:seed=32$S gaps:8:seed=33$S paperlike:16:seed=34$S"
COMMON="--robot mp-500 --gains start.json --tune-rd --train $TRAIN --val $VAL --max-time 40 --no-progress --force"
B=${BUDGET:-600}
export TURNPOINT_CACHE_DIR=off  # each tuner compiles its own programs (no head start from the other's)
( time turnpoint tune $COMMON --method cmaes --time-budget $B --batch 8 --out runs ) > cmaes.log 2>&1 &
( time turnpoint tune $COMMON --method grad --estimator zeroth --time-budget $B --batch 16 --out runs_zeroth ) > zeroth.log 2>&1 &
wait
for g in paper-dm default start.json runs/cmaes/gains.json runs_zeroth/grad/gains.json; do
  echo "== $g" >> test.log
  ( time turnpoint eval $TEST --robot mp-500 --gains $g --max-time 40 --no-progress --csv test_$(echo $g | tr '/' '_').csv --force ) 2>&1 | tail -12 >> test.log
done
echo done > DONE
