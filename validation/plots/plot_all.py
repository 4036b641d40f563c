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
    import matplotlib.pyplot  # noqa: F401  (imported once, before the workers fork)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    curve = os.path.abspath(a.curve) if a.curve else ""
    import common
    for name in ("records.csv", "amplitudes.csv", "points.csv", "superposition.csv", "fabric.csv"):
        common.read_table(a.data, name)  # parsed once, shared by the workers (fork)
    jobs = [(name, a.data, a.out, a.pdf, curve) for name in FIGURES]
    # Two worker processes (the figures are independent; each writes its own files).
    import multiprocessing
    try:
        ctx = multiprocessing.get_context("fork")
        with ctx.Pool(2) as pool:
            results = pool.map(draw_one, jobs)
    except (OSError, ValueError):
        results = [draw_one(j) for j in jobs]
    failed = False
    for name, files, error in results:
        if error:
            print("%s: %s" % (name, error))
            failed = True
        else:
            print("%s: %s" % (name, ", ".join(files) if files else "skipped (no data)"))
    return 1 if failed else 0


def draw_one(job):
    name, data, out, pdf, curve = job
    try:
        return name, importlib.import_module(name).draw(data, out, pdf, curve), None
    except Exception as e:  # one line for the caller
        return name, None, "%s: %s" % (type(e).__name__, e)


if __name__ == "__main__":
    sys.exit(main())
