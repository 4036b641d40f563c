#!/bin/sh
# Statistics of the two assembly methods (issue 4): solid fraction and backbone coordination of
# `assemble --method dem` (tol 1e-4) and `--method minimize` (tol 1e-9) over several seeds.
#   sh validation/minimize_vs_dem.sh BUILD_DIR [N] [KAPPA] [SEEDS...]
# Prints one line per run and the mean ± standard deviation per method (docs/minimize.md).
set -e
build=${1:?usage: minimize_vs_dem.sh BUILD_DIR [N] [KAPPA] [SEEDS...]}
n=${2:-1400}
kappa=${3:-1e4}
shift 3 2>/dev/null || shift $#
seeds=${*:-1 2 3 4}
out=$(mktemp -d)
for seed in $seeds; do
  "$build/granprobe" assemble --n "$n" --kappa "$kappa" --seed "$seed" --method dem --json --quiet \
    -o "$out/dem_$seed.h5" > "$out/dem_$seed.json"
  "$build/granprobe" assemble --n "$n" --kappa "$kappa" --seed "$seed" --method minimize --tol 1e-9 \
    --json --quiet -o "$out/min_$seed.h5" > "$out/min_$seed.json"
done
/usr/bin/python3 - "$out" <<'PY'
import json, glob, statistics as st, sys
d = sys.argv[1]
for method in ("dem", "min"):
    runs = [json.load(open(f)) for f in sorted(glob.glob(f"{d}/{method}_*.json"))]
    for r in runs:
        print(f"{method:4s} phi {r['solid_fraction']:.5f} z_backbone {r['z_backbone']:.4f} "
              f"rattlers {r['n_rattlers']} max|F| {r['max_force_residual']:.2e} {r['seconds']:.1f} s")
    phi = [r["solid_fraction"] for r in runs]
    z = [r["z_backbone"] for r in runs]
    sd = (lambda x: st.stdev(x) if len(x) > 1 else 0.0)
    print(f"{method:4s} mean phi {st.mean(phi):.4f} ± {sd(phi):.4f}, z_backbone {st.mean(z):.3f} ± {sd(z):.3f}")
PY
rm -rf "$out"
