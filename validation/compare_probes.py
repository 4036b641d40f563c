#!/usr/bin/env python3
"""Compare two probe tables (granprobe probe -o ...) record by record, e.g. quasistatic vs dem.

    compare_probes.py QS.csv DEM.csv [--plot FIG.png] [--json OUT.json]

Prints, per direction label, the worst |deps_b - deps_a| / |deps_a| over the amplitudes, and the
overall max / median; with --plot, draws the in-plane strain response (kappa*deps1, kappa*deps2)
at each amplitude for both tables (the response envelopes of docs/validation.md).
Uses only the standard library, numpy and matplotlib (Debian's python3).
"""
import argparse
import csv
import json
import math
import os
import sys


def read(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"{path}: empty probe table")
    return rows


def vec(r, name):
    return [float(r[f"{name}{a}"]) for a in (1, 2, 3)]


def norm(v):
    return math.sqrt(sum(x * x for x in v))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--plot")
    ap.add_argument("--json")
    ap.add_argument("--kappa", type=float, default=None, help="scale strains by kappa in the plot")
    args = ap.parse_args()
    a, b = read(args.a), read(args.b)
    key = lambda r: (r["direction"], r["k"])
    bmap = {key(r): r for r in b}
    per_label, rel = {}, []
    failed = 0
    for r in a:
        s = bmap.get(key(r))
        if s is None or r["status"] != "converged" or s["status"] != "converged":
            failed += 1
            continue
        ea, eb = vec(r, "deps"), vec(s, "deps")
        e = norm([x - y for x, y in zip(eb, ea)]) / norm(ea)
        rel.append(e)
        per_label[r["label"]] = max(per_label.get(r["label"], 0.0), e)
    if not rel:
        sys.exit("no record converged in both tables")
    rel_sorted = sorted(rel)
    summary = {
        "records_compared": len(rel),
        "records_not_compared": failed,
        "max_rel": rel_sorted[-1],
        "median_rel": rel_sorted[len(rel) // 2],
        "per_direction_max_rel": per_label,
    }
    for label, e in per_label.items():
        print(f"{label:>10s}  max |d deps|/|deps| = {e:.3e}")
    print(f"{len(rel)} records compared ({failed} not): max {summary['max_rel']:.3e}, "
          f"median {summary['median_rel']:.3e}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=1)
    if args.plot:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        kappa = args.kappa or 1.0
        fig, ax = plt.subplots(figsize=(5.5, 5))
        for rows, style, name in ((a, "o", args.a), (b, "+", args.b)):
            xs = [kappa * float(r["deps1"]) for r in rows if r["status"] == "converged"]
            ys = [kappa * float(r["deps2"]) for r in rows if r["status"] == "converged"]
            ax.plot(xs, ys, style, ms=4, mfc="none", label=f"{os.path.basename(name)} ({rows[0]['solver']})")
        ax.set_xlabel(r"$\kappa\,\delta\varepsilon_1$" if args.kappa else r"$\delta\varepsilon_1$")
        ax.set_ylabel(r"$\kappa\,\delta\varepsilon_2$" if args.kappa else r"$\delta\varepsilon_2$")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        ax.set_title(f"strain response, max rel. difference {summary['max_rel']:.1e}")
        fig.tight_layout()
        fig.savefig(args.plot, dpi=130)
        print(f"figure: {args.plot}")


if __name__ == "__main__":
    main()
