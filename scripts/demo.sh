#!/bin/sh
# make demo: the reference study (Froiio & Roux) end to end with the quick preset — ≈1400 disks,
# κ = 10⁴, μ = 0.3, stops σ22/σ11 = 1.2, 1.4, 1.6, 1.8, every probe set at every point, a DEM
# cross-validation subset, the analysis and its report (docs/reproduction.md). A few minutes
# on 2 cores; a second run reuses every finished stage.
# Usage: sh scripts/demo.sh path/to/granprobe OUTDIR
set -eu
GP=$1
OUT=$2
"$GP" reproduce --preset quick -o "$OUT"
echo "== report: $OUT/index.html (self-contained) and $OUT/index.md"
