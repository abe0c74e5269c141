#!/bin/bash
# The gradient tuner with a line search (--line-search 5) beside CMA-ES on the fast robot, BUDGET seconds
# of wall time each (the results, section 5: BUDGET=450), three runs side by side in each group so that
# the runs of a group share the machine alike. Run in a scratch copy of this folder (it writes ls*/).
cd "$(dirname "$0")"
TRAIN="random:64:seed=11 utrap:16:seed=12 gaps:16:seed=13 paperlike:16:seed=14"
VAL="random:8:seed=21 utrap:4:seed=22 gaps:4:seed=23 paperlike:4:seed=24"
TEST="random:32:seed=31 utrap:8:seed=32 gaps:8:seed=33 paperlike:16:seed=34"
COMMON="--gains start_gains.json --train $TRAIN --val $VAL --max-time 30 --no-progress --force"
B=${BUDGET:-450}
export TURNPOINT_CACHE_DIR=off  # each run compiles its own programs
ZLS="--method grad --estimator zeroth --zo-samples 2 --line-search 5 --batch 8"
CMA="--method cmaes --batch 8"
group() {  # group NAME "ARGS 1" "ARGS 2" "ARGS 3": three runs side by side, into lsNAME/run1..3
  local name=$1; shift; local i=0
  for args in "$@"; do
    i=$((i + 1))
    ( time turnpoint tune $COMMON $args --time-budget $B --out ls$name/run$i ) > ls$name-run$i.log 2>&1 &
  done
  wait
}
group 1 "$CMA --seed 0" "$ZLS --seed 0" "--method grad --line-search 5 --batch 8 --seed 0"
group 2 "$CMA --seed 1" "$ZLS --seed 1" "--method grad --estimator zeroth --zo-samples 1 --line-search 5 --batch 8 --seed 0"
group 3 "$CMA --seed 2" "$ZLS --ls-margin 1 --seed 1" "$ZLS --ls-margin 1 --seed 0"
group 4 "$ZLS --zo-sigma 0.3 --ls-margin 1 --seed 1" "$ZLS --zo-sigma 0.3 --ls-margin 1 --seed 2" "--method grad --line-search 5 --ls-margin 1 --batch 8 --seed 1"
Z16="--method grad --estimator zeroth --batch 16 --line-search 5"
group 5 "$Z16 --seed 0" "$Z16 --seed 1" "$Z16 --ls-margin 1 --seed 1"
Z="--method grad --estimator zeroth --batch 16"
group 6 "$CMA --seed 1" "$Z --seed 1" "$Z --seed 2"  # the results: with a test-suite run beside
ZS="$ZLS --ls-split --batch 16"
group 7 "$ZS --seed 0" "$ZS --seed 1" "$ZS --seed 2"  # the results: with a test-suite run beside
for g in ls1/run1/cmaes ls1/run2/grad ls1/run3/grad; do
  echo "== $g" >> test_line_search.log
  turnpoint eval $TEST --gains $g/gains.json --no-progress --csv test_$(echo $g | tr '/' '_').csv --force 2>&1 | tail -9 >> test_line_search.log
done
echo done > DONE
