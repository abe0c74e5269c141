#!/bin/bash
# The MP-500 (section 6's setting, run.sh): CMA-ES beside the zeroth-order gradient tuner with Rprop
# (--optimizer rprop --lr 0.2, as on the fast robot, section 5), BUDGET seconds each (600), side by side.
# Run in a scratch copy of this folder (it writes runs/, runs_rprop/ and the logs).
cd "$(dirname "$0")"
S=",scale=2.4,robot_radius=0.605"
TRAIN="random:64:seed=11$S utrap:16:seed=12$S gaps:16:seed=13$S paperlike:16:seed=14$S"
VAL="random:8:seed=21$S utrap:4:seed=22$S gaps:4:seed=23$S paperlike:4:seed=24$S"
COMMON="--robot mp-500 --gains start.json --tune-rd --train $TRAIN --val $VAL --max-time 40 --no-progress --force"
B=${BUDGET:-600}
export TURNPOINT_CACHE_DIR=off
ZR="--method grad --estimator zeroth --batch 16 --optimizer rprop --lr 0.2"
( time turnpoint tune $COMMON --method cmaes --time-budget $B --batch 8 --out runs ) > cmaes.log 2>&1 &
( time turnpoint tune $COMMON $ZR --time-budget $B --out runs_rprop ) > rprop.log 2>&1 &
wait
