"""Helpers shared by the figure scripts of `granprobe analyze` (docs/analysis.md).

Every script reads the CSV tables an analysis folder holds (records.csv, amplitudes.csv,
points.csv, superposition.csv, fabric.csv) and writes one figure, PNG (and PDF with --pdf).
Strains are plotted as kappa*deps, stresses in units of P, moduli in K_N, angles in degrees.
"""
import argparse
import csv
import math
import os


_TABLES = {}


def read_table(data_dir, name):
    """Rows of a CSV table as dicts; numeric fields converted to float (empty or nan -> nan).
    Read once per process (the figures share the tables)."""
    path = os.path.join(data_dir, name)
    if path not in _TABLES:
        _TABLES[path] = _read(path)
    return _TABLES[path]


def _read(path):
    if not os.path.exists(path):
        return []
    rows = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            out = {}
            for k, v in row.items():
                try:
                    out[k] = float(v)
                except (TypeError, ValueError):
                    out[k] = v
            rows.append(out)
    return rows


def points(data_dir):
    """points.csv rows sorted by stress ratio, keyed lookups by state."""
    return sorted(read_table(data_dir, "points.csv"), key=lambda p: (p["stress_ratio"], p["state"]))


def by_state(rows, state):
    return [r for r in rows if r["state"] == state]


def of(rows, point):
    """The rows of one investigation point (a state and a solver)."""
    return [r for r in rows if r["state"] == point["state"] and r.get("solver") == point.get("solver")]


def label(point, solvers):
    """Legend text of a point: its stress ratio, and its solver when several are shown."""
    text = r"$\sigma_2/\sigma_1$ = %.2f" % point["stress_ratio"]
    return text + (" (%s)" % point["solver"] if len(solvers) > 1 else "")


def solvers(points_rows):
    return sorted({p.get("solver") for p in points_rows})


def save(fig, out_dir, name, pdf):
    """Writes name.png (and name.pdf); returns the file names. No time stamps: deterministic."""
    files = []
    path = os.path.join(out_dir, name + ".png")
    fig.savefig(path, dpi=120, metadata={"Software": None})
    files.append(name + ".png")
    if pdf:
        fig.savefig(os.path.join(out_dir, name + ".pdf"), metadata={"CreationDate": None, "Creator": None,
                                                                     "Producer": None})
        files.append(name + ".pdf")
    import matplotlib.pyplot as plt
    plt.close(fig)
    return files


def grid(n):
    """Rows, columns of a panel grid for n investigation points."""
    cols = min(n, 2)
    return (n + cols - 1) // cols, cols


def finite(x):
    return isinstance(x, float) and math.isfinite(x)


def standalone(draw):
    """Command line of a single figure script: --data DIR --out DIR [--pdf] [--curve FILE]."""
    p = argparse.ArgumentParser()
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--pdf", action="store_true")
    p.add_argument("--curve", default="")
    a = p.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    print(draw(a.data, a.out, a.pdf, a.curve))
