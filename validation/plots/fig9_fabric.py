"""Fig. 9: polar plots of the contact fabric z(theta) of each investigation point and of the
sliding-contact fabric of the in-plane probe closest to alpha_NYC (largest amplitude), both
normalized so that their angular average is a coordination number."""
import math

import common


def rose(ax, rows, **style):
    th = [math.radians(r["theta"]) for r in rows]
    v = [r["value"] for r in rows]
    th = th + [t + math.pi for t in th]
    v = v + v
    ax.plot(th + th[:1], v + v[:1], **style)


def draw(data, out, pdf, curve):
    import matplotlib.pyplot as plt
    pts = common.points(data)
    fab = common.read_table(data, "fabric.csv")
    if not fab:
        return None
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 6), subplot_kw={"projection": "polar"})
    for i, p in enumerate(pts):
        rows = common.of(fab, p)
        c = "C%d" % i
        lab = common.label(p, common.solvers(pts))
        rose(a, [r for r in rows if r["kind"] == "contact"], color=c, lw=1, label=lab)
        sl = [r for r in rows if r["kind"] == "sliding" and r["set"] == "inplane"]
        if not sl:
            continue
        best = min({r["alpha"] for r in sl}, key=lambda x: abs((x - p["alpha_NYC"] + 180) % 360 - 180))
        sel = [r for r in sl if r["alpha"] == best]
        rose(b, sel, color=c, lw=1, label=lab + r", $\alpha$ = %.0f°, k = %g" % (best, sel[0]["k"]))
    a.set_title("contact fabric z(θ)", pad=18)
    b.set_title("sliding contacts z_s(θ)", pad=18)
    for ax in (a, b):
        ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.06))
    fig.subplots_adjust(left=0.05, right=0.95, top=0.86, bottom=0.22, wspace=0.3)
    return common.save(fig, out, "fig9_fabric", pdf)


if __name__ == "__main__":
    common.standalone(draw)
