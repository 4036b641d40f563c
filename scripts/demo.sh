#!/bin/sh
# make demo: assemble ≈1400 disks (DEM, μ = 0, κ = 10⁴, P = 1), run the biaxial test to the
# four investigation points σ22/σ11 = 1.2, 1.4, 1.6, 1.8, and summarize each stop. A few minutes.
# Usage: sh scripts/demo.sh path/to/granprobe OUTDIR
set -eu
GP=$1
OUT=$2
mkdir -p "$OUT"
echo "== assemble 1400 disks -> $OUT/iso.h5"
"$GP" assemble -o "$OUT/iso.h5" --n 1400 --kappa 1e4 --seed 1
"$GP" info "$OUT/iso.h5"
echo "== biaxial test -> $OUT/states/"
"$GP" biaxial "$OUT/iso.h5" -o "$OUT/states" --mu 0.3 --stops 1.2,1.4,1.6,1.8 --inertia 1e-5
for q in 1.20 1.40 1.60 1.80; do
  echo "== stop sigma22/sigma11 = $q"
  "$GP" info "$OUT/states/q$q.h5"
done
echo "== curve: $OUT/states/curve.csv ($(($(wc -l < "$OUT/states/curve.csv") - 1)) rows)"
