#!/bin/sh
# Times `granprobe analyze` (all tables and figures) on the probes of the measured run of
# docs/analysis.md (validation/analysis_run.sh WORKDIR: four points × four sets, 1 536
# records). Three runs; prints each wall time and the median.
#   bench/analyze_bench.sh path/to/granprobe WORKDIR
set -eu
G=$1
W=$2
cd "$W"
tables=$(ls probes/*.csv | grep -v sliding)
times=""
for i in 1 2 3; do
  rm -rf bench-analysis
  t0=$(date +%s.%N)
  "$G" analyze $tables --state states/q1.20.h5 states/q1.40.h5 states/q1.60.h5 states/q1.80.h5 \
    --curve states/curve.csv -o bench-analysis > /dev/null 2>&1
  t1=$(date +%s.%N)
  t=$(echo "$t1 - $t0" | bc)
  echo "run $i: $t s"
  times="$times $t"
done
echo "records: $(($(wc -l < bench-analysis/records.csv) - 1)), figures: $(ls bench-analysis/*.png | wc -l)"
echo "median: $(echo $times | tr ' ' '\n' | sort -n | sed -n 2p) s"
