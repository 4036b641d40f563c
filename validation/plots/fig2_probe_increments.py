"""Fig. 2: the probe stress increments: (dsig1, dsig2) of every set and dsig3 against the
in-plane magnitude, at the largest amplitude of each direction."""
import math

import common


def draw(data, out, pdf, curve):
    import matplotlib.pyplot as plt
    rec = common.read_table(data, "records.csv")
    if not rec:
        return None
    state = rec[0]["state"]
    rows = [r for r in rec if r["state"] == state and r["solver"] == rec[0]["solver"]]
    last = {}
    for r in rows:
        key = (r["set"], r["direction"], r["label"])
        if key not in last or r["k"] > last[key]["k"]:
            last[key] = r
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 4.6))
    sets = sorted({k[0] for k in last})
    for i, s in enumerate(sets):
        sel = [r for k, r in last.items() if k[0] == s]
        c = "C%d" % i
        for r in sel:
            a.annotate("", xy=(r["dsig1"], r["dsig2"]), xytext=(0, 0),
                       arrowprops=dict(arrowstyle="->", color=c, lw=1))
            b.annotate("", xy=(math.copysign(math.hypot(r["dsig1"], r["dsig2"]), 1), r["dsig3"]), xytext=(0, 0),
                       arrowprops=dict(arrowstyle="->", color=c, lw=1))
        a.plot([r["dsig1"] for r in sel], [r["dsig2"] for r in sel], "o", color=c, ms=3, label=s)
        b.plot([math.hypot(r["dsig1"], r["dsig2"]) for r in sel], [r["dsig3"] for r in sel], "o", color=c, ms=3)
    for ax in (a, b):
        ax.axhline(0, color="0.7", lw=0.5)
        ax.axvline(0, color="0.7", lw=0.5)
        ax.set_aspect("equal", adjustable="datalim")
    a.set_xlabel(r"$\delta\sigma_1/P$")
    a.set_ylabel(r"$\delta\sigma_2/P$")
    b.set_xlabel(r"$|(\delta\sigma_1,\delta\sigma_2)|/P$")
    b.set_ylabel(r"$\delta\sigma_3/P = \sqrt{2}\,\delta\sigma_{12}/P$")
    a.legend(fontsize=8)
    fig.suptitle("probe increments at the largest amplitude (state %s)" % state)
    fig.tight_layout()
    return common.save(fig, out, "fig2_probe_increments", pdf)


if __name__ == "__main__":
    common.standalone(draw)
