"""Fig. 1: the biaxial stress-strain curve (sigma2/sigma1 and volumetric strain against eps22)
with the investigation points marked. Needs the biaxial curve.csv (--curve)."""
import common


def draw(data, out, pdf, curve):
    if not curve:
        return None  # no curve given: nothing to draw
    import matplotlib.pyplot as plt
    rows = common.read_table("", curve) if curve.startswith("/") else common.read_table(".", curve)
    load = [r for r in rows if r["phase"] == 0]
    stops = [r for r in rows if r["phase"] == 1]
    fig, (a, b) = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    a.plot([100 * r["eps22"] for r in load], [r["stress_ratio"] for r in load], "k-", lw=1)
    b.plot([100 * r["eps22"] for r in load], [100 * r["epsv"] for r in load], "k-", lw=1)
    pts = common.points(data)
    for r in stops:
        analysed = any(abs(p["stress_ratio"] - r["stress_ratio"]) < 5e-3 for p in pts)
        style = dict(marker="o", color="C3" if analysed else "C0", ms=6)
        a.plot(100 * r["eps22"], r["stress_ratio"], **style)
        b.plot(100 * r["eps22"], 100 * r["epsv"], **style)
    a.set_ylabel(r"$\sigma_2/\sigma_1$")
    b.set_ylabel(r"$\varepsilon_v$ (%)")
    b.set_xlabel(r"$\varepsilon_2$ (%)")
    a.set_title("biaxial test; investigation points (red: analysed)")
    fig.tight_layout()
    return common.save(fig, out, "fig1_stress_strain", pdf)


if __name__ == "__main__":
    common.standalone(draw)
