"""Fig. 7: in-plane plastic strains (kappa deps1^P, kappa deps2^P) of the out-of-plane and shear
probes against the in-plane flow rule (the alpha_PFD axis and the in-plane probes' own)."""
import math

import common


def draw(data, out, pdf, curve):
    import matplotlib.pyplot as plt
    pts = common.points(data)
    rec = common.read_table(data, "records.csv")
    if not pts or not any(r["set"] in ("outofplane", "shear") for r in rec):
        return None
    nr, nc = common.grid(len(pts))
    fig, axes = plt.subplots(nr, nc, figsize=(5 * nc, 4.6 * nr), squeeze=False)
    styles = {"inplane": ("o", "0.6"), "outofplane": ("s", "C1"), "shear": ("^", "C2")}
    for ax, p in zip(axes.flat, pts):
        kap = p["kappa"]
        rows = common.of(rec, p)
        ext = 1e-12
        for s, (m, c) in styles.items():
            sel = [r for r in rows if r["set"] == s]
            ax.plot([kap * r["deps_p1"] for r in sel], [kap * r["deps_p2"] for r in sel], m, ms=2.5, color=c, label=s)
            ext = max([ext] + [kap * math.hypot(r["deps_p1"], r["deps_p2"]) for r in sel])
        a = math.radians(p["alpha_PFD"])
        ax.plot([-0.3 * ext * math.cos(a), 1.1 * ext * math.cos(a)], [-0.3 * ext * math.sin(a), 1.1 * ext * math.sin(a)],
                "k--", lw=0.8, label=r"$\alpha_{PFD}$")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel(r"$\kappa\,\delta\varepsilon^P_1$")
        ax.set_ylabel(r"$\kappa\,\delta\varepsilon^P_2$")
        ax.set_title(p["state"] + ", " + common.label(p, common.solvers(pts)))
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(pts):]:
        ax.axis("off")
    fig.tight_layout()
    return common.save(fig, out, "fig7_coupling", pdf)


if __name__ == "__main__":
    common.standalone(draw)
