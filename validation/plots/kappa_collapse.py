"""kappa-scaling (granprobe reproduce --kappa-scan, docs/reproduction.md): kappa*|deps_p| of the
in-plane probes against alpha at the largest amplitude, one panel per investigation point,
one curve per kappa; in regime I (strains proportional to 1/kappa) the curves collapse.

    kappa_collapse.py --studies studies.json --out FIGURE.png

studies.json: [{"kappa": K, "point": ID, "records": path of that study's records.csv}, ...].
Exit 3: no matplotlib.
"""
import argparse
import csv
import json
import math
import sys


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--studies", required=True)
    p.add_argument("--out", required=True)
    a = p.parse_args()
    try:
        import matplotlib
    except ImportError as e:
        print("matplotlib not importable: %s" % e)
        return 3
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    with open(a.studies) as f:
        studies = json.load(f)
    points = sorted({s["point"] for s in studies})
    kappas = sorted({s["kappa"] for s in studies})
    fig, axes = plt.subplots(1, len(points), figsize=(3.2 * len(points), 3.2), squeeze=False)
    cache = {}
    for s in studies:
        if s["records"] not in cache:
            with open(s["records"], newline="") as f:
                cache[s["records"]] = list(csv.DictReader(f))
        rows = [r for r in cache[s["records"]] if r["state"] == s["point"] and r["set"] == "inplane"
                and r["solver"] == "quasistatic"]
        if not rows:
            continue
        kmax = max(float(r["k"]) for r in rows)
        sel = sorted((float(r["alpha"]), float(r["deps_p_norm"])) for r in rows if float(r["k"]) == kmax)
        ax = axes[0][points.index(s["point"])]
        ax.plot([x for x, _ in sel], [s["kappa"] * y for _, y in sel], "o-", ms=3,
                color="C%d" % kappas.index(s["kappa"]), label="κ = %.0e (k = %g)" % (s["kappa"], kmax))
        ax.set_title(s["point"], fontsize=9)
    for ax in axes[0]:
        ax.set_xlabel("α (°)")
        ax.legend(fontsize=6)
    axes[0][0].set_ylabel("κ|δε⃗ᴾ|")
    fig.tight_layout()
    fig.savefig(a.out, dpi=100)
    return 0


if __name__ == "__main__":
    sys.exit(main())
