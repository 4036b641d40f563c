"""Fig. 3: elastic and plastic strain increments of the in-plane probes in the
(kappa deps1, kappa deps2) plane, every amplitude, one panel per investigation point; the flow
direction alpha_PFD drawn as a line."""
import math

import common


def draw(data, out, pdf, curve):
    import matplotlib.pyplot as plt
    pts = common.points(data)
    rec = common.read_table(data, "records.csv")
    if not pts:
        return None
    nr, nc = common.grid(len(pts))
    fig, axes = plt.subplots(nr, nc, figsize=(5 * nc, 4.6 * nr), squeeze=False)
    for ax, p in zip(axes.flat, pts):
        kap = p["kappa"]
        rows = [r for r in common.of(rec, p) if r["set"] == "inplane"]
        ax.plot([kap * r["deps_e1"] for r in rows], [kap * r["deps_e2"] for r in rows], "o", ms=2.5, color="C0",
                label="elastic")
        ax.plot([kap * r["deps_p1"] for r in rows], [kap * r["deps_p2"] for r in rows], "s", ms=2.5, color="C3",
                label="plastic")
        ext = max([abs(kap * r["deps_p1"]) for r in rows] + [abs(kap * r["deps_p2"]) for r in rows] + [1e-12])
        a = math.radians(p["alpha_PFD"])
        ax.plot([0, 1.1 * ext * math.cos(a)], [0, 1.1 * ext * math.sin(a)], "k--", lw=0.8,
                label=r"$\alpha_{PFD}$ = %.1f°" % p["alpha_PFD"])
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(r"$\kappa\,\delta\varepsilon_1$")
        ax.set_ylabel(r"$\kappa\,\delta\varepsilon_2$")
        ax.set_title(p["state"] + ", " + common.label(p, common.solvers(pts)))
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(pts):]:
        ax.axis("off")
    fig.tight_layout()
    return common.save(fig, out, "fig3_increments_plane", pdf)


if __name__ == "__main__":
    common.standalone(draw)
