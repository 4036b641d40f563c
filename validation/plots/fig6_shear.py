"""Fig. 6: shear probes: kappa deps3 (total and plastic) against dsig3, with the fitted plastic
moduli of each sign, and the in-plane plastic strains they produce."""
import common


def draw(data, out, pdf, curve):
    import matplotlib.pyplot as plt
    pts = common.points(data)
    rec = [r for r in common.read_table(data, "records.csv") if r["set"] == "shear"]
    if not rec:
        return None
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.4))
    for i, p in enumerate(pts):
        rows = sorted(common.of(rec, p), key=lambda r: r["dsig3"])
        if not rows:
            continue
        kap = p["kappa"]
        c = "C%d" % i
        lab = common.label(p, common.solvers(pts))
        a.plot([r["dsig3"] for r in rows], [kap * r["deps3"] for r in rows], "o-", ms=3, lw=0.6, color=c,
               label=lab + " total")
        a.plot([r["dsig3"] for r in rows], [kap * r["deps_p3"] for r in rows], "s--", ms=3, lw=0.6, color=c,
               label=r"plastic ($C_+$ = %.3g, $C_-$ = %.3g $K_N$)" % (p["shear_positive"], p["shear_negative"]))
        b.plot([r["dsig3"] for r in rows], [kap * r["deps_p1"] for r in rows], "^-", ms=3, lw=0.6, color=c,
               label=lab + r" $\delta\varepsilon_1^P$")
        b.plot([r["dsig3"] for r in rows], [kap * r["deps_p2"] for r in rows], "v--", ms=3, lw=0.6, color=c,
               label=r"$\delta\varepsilon_2^P$")
    a.set_xlabel(r"$\delta\sigma_3/P$")
    a.set_ylabel(r"$\kappa\,\delta\varepsilon_3$")
    b.set_xlabel(r"$\delta\sigma_3/P$")
    b.set_ylabel(r"$\kappa\,\delta\varepsilon^P_{1,2}$ (in-plane)")
    a.legend(fontsize=6)
    b.legend(fontsize=6)
    fig.tight_layout()
    return common.save(fig, out, "fig6_shear", pdf)


if __name__ == "__main__":
    common.standalone(draw)
