#!/bin/bash
# A new robot from its file (my-robot.json: 0.3 m disc, 0.8 m/s, a 270 degree scanner with 1 cm noise),
# tuned as the README's recipe says: the gradient tuner on zeroth-order estimates, 900 s of wall time,
# on generated worlds drawn for its size (scale=1.2: 0.3 m / 0.25 m); then the untuned default and the
# tuned gains on 64 unseen worlds of the same kinds.
cd "$(dirname "$0")"  # run in a scratch copy of this folder (it writes runs/, *.log and test_*.csv)
S=",scale=1.2,robot_radius=0.3"
TRAIN="random:64:seed=11$S utrap:16:seed=12$S gaps:16:seed=13$S paperlike:16:seed=14$S"
VAL="random:8:seed=21$S utrap:4:seed=22$S gaps:4:seed=23$S paperlike:4:seed=24$S"
TEST="random:32:seed=31$S utrap:8:seed=32$S gaps:8:seed=33$S paperlike:16:seed=34$S"
( time turnpoint tune --robot my-robot.json --train $TRAIN --val $VAL --max-time 40 \
    --method grad --estimator zeroth --time-budget ${BUDGET:-900} --out runs --no-progress --force ) > tune.log 2>&1
for g in default runs/grad/gains.json; do
  echo "== $g" >> test.log
  ( time turnpoint eval $TEST --robot my-robot.json --gains $g --max-time 40 --no-progress --csv test_$(echo $g | tr '/' '_').csv --force ) 2>&1 | tail -12 >> test.log
done
echo done > DONE
