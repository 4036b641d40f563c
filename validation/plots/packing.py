"""The packing at each investigation point (granprobe reproduce, docs/reproduction.md): disks,
the force network (line width proportional to F_N) and, in red, the contacts that slide under
the loading probe (the in-plane probe closest to alpha_NYC at its largest converged amplitude).

    packing.py --data DIR --out DIR [--dpi 110] [--only ID]

Reads DIR/ID.disks.csv (x,y,r,rattler), ID.contacts.csv (x1,y1,x2,y2,fn,slides) and
ID.cell.csv (h11,h12,h21,h22) for every ID and writes ID.png. Exit 3: no matplotlib.
"""
import argparse
import csv
import glob
import os
import sys


def read(path):
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def draw(data, out, ident, dpi):
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection, PatchCollection
    from matplotlib.patches import Circle, Polygon
    disks = read(os.path.join(data, ident + ".disks.csv"))
    contacts = read(os.path.join(data, ident + ".contacts.csv"))
    h = read(os.path.join(data, ident + ".cell.csv"))[0]
    fig, ax = plt.subplots(figsize=(7, 7 * max(0.3, h["h22"] / h["h11"])))
    circles = [Circle((d["x"], d["y"]), d["r"]) for d in disks]
    face = ["#dddddd" if d["rattler"] else "#f4f1e8" for d in disks]
    ax.add_collection(PatchCollection(circles, facecolor=face, edgecolor="#bbbbbb", linewidths=0.2))
    fmean = sum(c["fn"] for c in contacts) / max(1, len(contacts))
    normal = [c for c in contacts if not c["slides"]]
    slides = [c for c in contacts if c["slides"]]
    for group, color, z in ((normal, "#333333", 2), (slides, "#d01010", 3)):
        if not group:
            continue
        segs = [((c["x1"], c["y1"]), (c["x2"], c["y2"])) for c in group]
        widths = [0.15 + 1.2 * c["fn"] / fmean for c in group]
        ax.add_collection(LineCollection(segs, colors=color, linewidths=widths, zorder=z))
    corners = [(0, 0), (h["h11"], h["h21"]), (h["h11"] + h["h12"], h["h21"] + h["h22"]), (h["h12"], h["h22"])]
    ax.add_patch(Polygon(corners, closed=True, fill=False, edgecolor="#3060c0", lw=0.8, zorder=4))
    xs = [c[0] for c in corners]
    ys = [c[1] for c in corners]
    pad = 1.5
    ax.set_xlim(min(xs) - pad, max(xs) + pad)
    ax.set_ylim(min(ys) - pad, max(ys) + pad)
    ax.set_aspect("equal")
    ax.set_axis_off()
    ax.set_title("%s: %d disks, %d force-carrying contacts, %d sliding under the loading probe (red)"
                 % (ident, len(disks), len(contacts), len(slides)), fontsize=9)
    fig.tight_layout()
    fig.savefig(os.path.join(out, ident + ".png"), dpi=dpi)
    plt.close(fig)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--dpi", type=int, default=110)
    p.add_argument("--only", default="")
    a = p.parse_args()
    try:
        import matplotlib
    except ImportError as e:
        print("matplotlib not importable: %s" % e)
        return 3
    matplotlib.use("Agg")
    for path in sorted(glob.glob(os.path.join(a.data, "*.disks.csv"))):
        ident = os.path.basename(path)[: -len(".disks.csv")]
        if a.only and ident != a.only:
            continue
        draw(a.data, a.out, ident, a.dpi)
        print("%s.png" % ident)
    return 0


if __name__ == "__main__":
    sys.exit(main())
