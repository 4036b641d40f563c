"""Fig. 5: kappa |deps^P| against [dsig_hat]_+ = [N_C . dsig]_+ for the in-plane probes of every
investigation point, with the fitted lines of slope 1/C_P (C_P in K_N)."""
import common


def draw(data, out, pdf, curve):
    import matplotlib.pyplot as plt
    pts = common.points(data)
    rec = common.read_table(data, "records.csv")
    if not pts:
        return None
    fig, ax = plt.subplots(figsize=(6, 4.6))
    for i, p in enumerate(pts):
        kap = p["kappa"]
        rows = [r for r in common.of(rec, p) if r["set"] == "inplane"]
        x = [max(r["dsig_hat"], 0.0) for r in rows]
        c = "C%d" % i
        ax.plot(x, [kap * r["deps_p_norm"] for r in rows], "o", ms=2.5, color=c,
                label=common.label(p, common.solvers(pts)) + r": $C_P$ = %.3g $K_N$" % p["C_P"])
        if common.finite(p["C_P"]) and p["C_P"] > 0:
            xm = max(x)
            ax.plot([0, xm], [0, xm / p["C_P"]], "-", color=c, lw=0.8)
    ax.set_xlabel(r"$[\delta\hat\sigma]_+ / P$")
    ax.set_ylabel(r"$\kappa\,|\delta\vec\varepsilon^P|$")
    ax.legend(fontsize=7)
    ax.set_title("plastic modulus")
    fig.tight_layout()
    return common.save(fig, out, "fig5_plastic_modulus", pdf)


if __name__ == "__main__":
    common.standalone(draw)
