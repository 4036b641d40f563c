#!/bin/sh
# The measured run of docs/analysis.md: assemble N disks (κ = 10⁴), biaxial test with the four
# investigation points, the four probe sets at every point (quasistatic, amplitudes 1–12,
# inputs polished to 10⁻⁹), then `granprobe analyze` with all figures.
#   validation/analysis_run.sh path/to/granprobe WORKDIR [N]
# Resumable: a step whose output exists is skipped.
set -eu
G=$1
W=$2
N=${3:-1400}
mkdir -p "$W"
cd "$W"
[ -f iso.h5 ] || "$G" assemble --n "$N" -o iso.h5 --quiet
[ -f states/q1.80.h5 ] || "$G" biaxial iso.h5 -o states --quiet
for q in 1.20 1.40 1.60 1.80; do
  for set in inplane outofplane shear neutral; do
    out=probes/q$q.$set.csv
    mkdir -p probes
    [ -f "$out" ] || "$G" probe states/q$q.h5 --set $set --polish --quiet -o "$out" 2> "probes/q$q.$set.log" \
      || echo "probe q$q $set: exit $? (see probes/q$q.$set.log)"
  done
done
/usr/bin/time -f "analyze: %e s wall, %U s user" "$G" analyze $(ls probes/*.csv | grep -v sliding) \
  --state states/q1.20.h5 states/q1.40.h5 states/q1.60.h5 states/q1.80.h5 \
  --curve states/curve.csv -o analysis
