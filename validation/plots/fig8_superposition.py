"""Fig. 8: superposition: kappa deps2 predicted (elastic + in-plane response to dsig_hat + shear
response to |dsig3|) against the measured kappa deps2 of the out-of-plane probes."""
import common


def draw(data, out, pdf, curve):
    import matplotlib.pyplot as plt
    pts = common.points(data)
    sup = common.read_table(data, "superposition.csv")
    if not sup:
        return None
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.6))
    lo, hi = 0.0, 0.0
    for i, p in enumerate(pts):
        rows = common.of(sup, p)
        if not rows:
            continue
        kap = p["kappa"]
        c = "C%d" % i
        m = [kap * r["deps2"] for r in rows]
        pr = [kap * r["deps2_predicted"] for r in rows]
        a.plot(m, pr, "o", ms=2.5, color=c, label=common.label(p, common.solvers(pts)))
        b.plot([kap * r["deps_p2"] for r in rows], [kap * (r["deps2_inplane"] + r["deps2_shear"]) for r in rows], "o",
               ms=2.5, color=c)
        lo, hi = min([lo] + m + pr), max([hi] + m + pr)
    a.plot([lo, hi], [lo, hi], "k-", lw=0.6)
    a.set_xlabel(r"measured $\kappa\,\delta\varepsilon_2$")
    a.set_ylabel(r"predicted $\kappa\,\delta\varepsilon_2$")
    a.legend(fontsize=7)
    l2, h2 = b.get_xlim()
    b.plot([l2, h2], [l2, h2], "k-", lw=0.6)
    b.set_xlabel(r"measured $\kappa\,\delta\varepsilon^P_2$")
    b.set_ylabel(r"predicted $\kappa\,\delta\varepsilon^P_2$")
    fig.suptitle("superposition of in-plane and shear responses (out-of-plane probes)")
    fig.tight_layout()
    return common.save(fig, out, "fig8_superposition", pdf)


if __name__ == "__main__":
    common.standalone(draw)
