"""Draws every figure of an analysis folder (called by `granprobe analyze`; docs/analysis.md).

    plot_all.py --data ANALYSIS_DIR --out FIGURE_DIR [--pdf] [--curve curve.csv]

Exit 0: done (a figure whose data are absent is skipped and listed); 3: no matplotlib;
1: a script failed (its error on the last line).
"""
import argparse
import importlib
import os
import sys

FIGURES = ["fig1_stress_strain", "fig2_probe_increments", "fig3_increments_plane", "fig4_plastic_vs_alpha",
           "fig5_plastic_modulus", "fig6_shear", "fig7_coupling", "fig8_superposition", "fig9_fabric"]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--pdf", action="store_true")
    p.add_argument("--curve", default="")
    a = p.parse_args()
    try:
        import matplotlib
    except ImportError as e:
        print("matplotlib not importable: %s" % e)
        return 3
    matplotlib.use("Agg")
    matplotlib.rcParams["svg.hashsalt"] = "granprobe"
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    curve = os.path.abspath(a.curve) if a.curve else ""
    for name in FIGURES:
        try:
            files = importlib.import_module(name).draw(a.data, a.out, a.pdf, curve)
        except Exception as e:  # one line for the caller
            print("%s: %s: %s" % (name, type(e).__name__, e))
            return 1
        print("%s: %s" % (name, ", ".join(files) if files else "skipped (no data)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
