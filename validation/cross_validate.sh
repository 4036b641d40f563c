#!/bin/sh
# Cross-validation run (docs/validation.md): a packing assembled and sheared by the DEM, then the
# same probes with the quasistatic solver and the explicit engine, compared record by record.
#
#   sh validation/cross_validate.sh BUILD_DIR OUT_DIR [N] [KAPPA] [STOP]
#
# Defaults: N = 300, KAPPA = 1e3, STOP = 1.4 (the test configuration of
# tests/cross_validation_test.cpp, about a minute); N = 5600 KAPPA = 1e4 is the paper's size:
# at STOP = 1.40 the probes take about an hour (docs/validation.md), at 1.80 the quasistatic
# solver needs hours. Each engine polishes its input itself (--polish), and both are asked for
# --tol 1e-9.
set -eu
BUILD=${1:?usage: cross_validate.sh BUILD_DIR OUT_DIR [N] [KAPPA] [STOP]}
OUT=${2:?usage: cross_validate.sh BUILD_DIR OUT_DIR [N] [KAPPA] [STOP]}
N=${3:-300}
KAPPA=${4:-1e3}
STOP=${5:-1.4}
G="$BUILD/granprobe"
PY=${PYTHON:-/usr/bin/python3}
HERE=$(dirname "$0")
mkdir -p "$OUT"
[ -f "$OUT/iso.h5" ] || "$G" assemble -o "$OUT/iso.h5" --n "$N" --kappa "$KAPPA" --seed 3 --quiet
INERTIA=1e-5
[ "$N" -le 1000 ] && INERTIA=1e-3
STATE=$(printf "%s/states/q%.2f.h5" "$OUT" "$STOP")
[ -f "$STATE" ] || "$G" biaxial "$OUT/iso.h5" -o "$OUT/states" --stops "$STOP" --inertia "$INERTIA" --tol 1e-6 --quiet
for SET in inplane outofplane shear neutral; do
  "$G" probe "$STATE" --set "$SET" --solver quasistatic --tol 1e-9 --polish --quiet -o "$OUT/$SET.qs.csv" || true
  "$G" probe "$STATE" --set "$SET" --solver dem --tol 1e-9 --polish --quiet -o "$OUT/$SET.dem.csv" || true
  echo "== $SET"
  "$PY" "$HERE/compare_probes.py" "$OUT/$SET.qs.csv" "$OUT/$SET.dem.csv" --kappa "$KAPPA" \
    --json "$OUT/$SET.compare.json" --plot "$OUT/$SET.png"
done
