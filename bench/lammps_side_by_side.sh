#!/bin/sh
# DEM step cost, granprobe vs LAMMPS, side by side on the same machine (docs/performance.md).
# Usage: sh bench/lammps_side_by_side.sh BUILD_DIR LAMMPS_ANCHOR_DIR [OUTDIR]
#   BUILD_DIR           granprobe build directory (the dem_step_bench target is built there)
#   LAMMPS_ANCHOR_DIR   the LAMMPS anchor scripts (in.prep, in.nve, in.deform, run_anchor.sh)
# Needs LAMMPS (Debian: apt-get install -y lammps; optional, not part of scripts/setup-deps.sh).
# Env: REPS (3), NSTEPS (20000), GRANPROBE_BENCH_STATE (a 5600-disk packing; else assembled once).
set -eu
BUILD=$1
ANCHOR=$2
OUT=${3:-lammps-side-by-side}
REPS=${REPS:-3}
mkdir -p "$OUT"
OUT=$(cd "$OUT" && pwd)
export OMP_NUM_THREADS=1
cmake --build "$BUILD" --target dem_step_bench >/dev/null
BENCH=$(cd "$BUILD" && pwd)/bench/dem_step_bench

echo "== LAMMPS (pair gran/hooke/history, 5600 disks, dense packing)"
OUTDIR="$OUT/lammps" PREPS=dense REPS=$REPS NSTEPS=${NSTEPS:-20000} sh "$ANCHOR/run_anchor.sh" | grep -E "^==|us/particle-step|us/contact-step|PREP_RESULT"

echo "== granprobe dem_step_bench (same machine, right after)"
cd "$OUT"
"$BENCH" --benchmark_repetitions="$REPS" --benchmark_min_time=5 --benchmark_report_aggregates_only=true 2>&1 |
  grep -E "median|^BM_|Run on|CPU"
