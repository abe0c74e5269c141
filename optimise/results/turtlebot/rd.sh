#!/bin/bash
# Stage 2 on the TurtleBot3 Burger: R_D tuned too (--tune-rd), from the turtlebot3-burger preset.
# On the gap walls its paths were 1.4-1.7 x the shortest whatever the scanner's range (8 m instead of
# 3.5 m: no better), because R_D 0.4 m (the velocity field's distance, and with it the narrowest passage
# the search accepts, R_D + radius + 0.1) is sized for a 0.25 m disc and refuses the gaps a 0.15 m disc
# fits through. CMA-ES and the zeroth-order gradient tuner with Rprop, BUDGET seconds of wall time each,
# side by side; then each tuned set on the 64 test worlds. Run in a scratch copy of this folder (it
# writes rd/, rd-*.log and test_rd_*).
cd "$(dirname "$0")"
TRAIN="random:64:seed=11 utrap:16:seed=12 gaps:16:seed=13 paperlike:16:seed=14"
VAL="random:8:seed=21 utrap:4:seed=22 gaps:4:seed=23 paperlike:4:seed=24"
TEST="random:32:seed=31 utrap:8:seed=32 gaps:8:seed=33 paperlike:16:seed=34"
COMMON="--robot turtlebot3-burger --gains turtlebot3-burger --tune-rd --train $TRAIN --val $VAL --max-time 60"
COMMON="$COMMON --no-progress --force"
B=${BUDGET:-600}
export TURNPOINT_CACHE_DIR=off  # each run compiles its own programs
run() {  # run NAME ARGS...
  local name=$1; shift
  ( time turnpoint tune $COMMON "$@" --time-budget $B --out rd/$name ) > rd-$name.log 2>&1
}
run cmaes --method cmaes --batch 8 &
run rprop --method grad --estimator zeroth --batch 16 --optimizer rprop --lr 0.2 &
wait
ev() {  # ev LABEL GAINS: the 64 test worlds, 90 s horizon
  turnpoint eval $TEST --robot turtlebot3-burger --gains $2 --no-progress --csv test_rd_$1.csv --force 2>&1 \
    | tail -12 > test_rd_$1.log
}
ev cmaes rd/cmaes/cmaes/gains.json & ev rprop rd/rprop/grad/gains.json & wait
echo done > DONE
