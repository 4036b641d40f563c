"""Fig. 4: kappa |deps^P| against the stress direction alpha for in-plane probes, with the fit
A_k max(0, cos(alpha - alpha_NYC)) at every amplitude and alpha_LD, alpha_NYC, alpha_PFD
marked; one panel per investigation point."""
import math

import common


def draw(data, out, pdf, curve):
    import matplotlib.pyplot as plt
    pts = common.points(data)
    rec = common.read_table(data, "records.csv")
    amp = common.read_table(data, "amplitudes.csv")
    if not pts:
        return None
    nr, nc = common.grid(len(pts))
    fig, axes = plt.subplots(nr, nc, figsize=(5.5 * nc, 4.2 * nr), squeeze=False)
    for ax, p in zip(axes.flat, pts):
        kap = p["kappa"]
        rows = [r for r in common.of(rec, p) if r["set"] == "inplane"]
        amps = common.of(amp, p)
        cmap = plt.get_cmap("viridis")
        for i, a in enumerate(amps):
            c = cmap(i / max(1, len(amps) - 1))
            sel = [r for r in rows if r["k"] == a["k"]]
            ax.plot([r["alpha"] for r in sel], [kap * r["deps_p_norm"] for r in sel], "o", ms=3, color=c)
            xs = [x * 0.5 for x in range(721)]
            ax.plot(xs, [kap * a["deps_max_overall_fit"] * max(0.0, math.cos(math.radians(x - p["alpha_NYC"])))
                         for x in xs], "-", lw=0.7, color=c)
        for name, style in (("alpha_LD", "k:"), ("alpha_NYC", "r--"), ("alpha_PFD", "b-.")):
            ax.axvline(p[name] % 360, color=style[0], ls=style[1:], lw=1,
                       label=r"$\alpha_{%s}$ = %.1f°" % (name.split("_")[1], p[name] % 360))
        ax.set_xlim(0, 360)
        ax.set_xlabel(r"$\alpha$ (degrees)")
        ax.set_ylabel(r"$\kappa\,|\delta\vec\varepsilon^P|$")
        ax.set_title(p["state"] + ", " + common.label(p, common.solvers(pts)))
        ax.legend(fontsize=7)
    for ax in list(axes.flat)[len(pts):]:
        ax.axis("off")
    fig.tight_layout()
    return common.save(fig, out, "fig4_plastic_vs_alpha", pdf)


if __name__ == "__main__":
    common.standalone(draw)
