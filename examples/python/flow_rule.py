"""Load a state, compute its elastic moduli, run the in-plane probe set and plot the flow rule:
the plastic strain increments (deps_p1, deps_p2) of every direction and amplitude, with the
flow-rule direction alpha_PFD and the yield-criterion normal alpha_NYC (docs/api.md).

    PYTHONPATH=<prefix>/lib/python3/dist-packages python3 flow_rule.py STATE.h5 OUT_DIR
Writes OUT_DIR/probes.csv-like table probes.npy and the figure flow_rule.png."""
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import granprobe as gp  # noqa: E402

state_path, out = sys.argv[1], sys.argv[2]
os.makedirs(out, exist_ok=True)

state = gp.State.load(state_path)
info = state.info()
print(f"granprobe {gp.__version__}: {state}, sigma22/sigma11 = {info['stress_ratio']:.3f}")

c = gp.moduli(state)
print(f"moduli ({c['status']}): C11 {c['C11']:.4g}  C12 {c['C12']:.4g}  C22 {c['C22']:.4g}  C33 {c['C33']:.4g} (K_N)")

t = gp.probe(state, set="inplane", amplitudes=[2, 4, 6],
             progress=lambda p: print(f"  direction {p['direction'] + 1}/{p['n_directions']} ({p['label']}): "
                                      f"{p['converged']}/{p['amplitudes']} converged"))
records = t["records"]
ok = np.asarray(records["status"]) == "converged"
r = {k: np.asarray(records[k])[ok] for k in ("alpha", "k", "deps_p1", "deps_p2")}
np.save(os.path.join(out, "probes.npy"), np.asarray(records.to_records(index=False) if hasattr(records, "to_records")
                                                    else records))
flow = gp.flow_rule(records)
normal = gp.yield_normal(records)
print(f"flow rule: alpha_PFD = {flow['alpha_pfd']:.1f} deg (spread {flow['spread']:.1f} deg, "
      f"{flow['n_records']} increments); yield normal alpha_NYC = {normal['alpha_nyc']:.1f} deg")

fig, ax = plt.subplots(figsize=(5, 5))
scale = 1.0 / max(np.hypot(r["deps_p1"], r["deps_p2"]).max(), 1e-300)
for k in np.unique(r["k"]):
    m = r["k"] == k
    ax.quiver(np.cos(np.radians(r["alpha"][m])), np.sin(np.radians(r["alpha"][m])), r["deps_p1"][m] * scale,
              r["deps_p2"][m] * scale, angles="xy", scale_units="xy", scale=2.0, color=plt.cm.viridis(k / 6),
              label=f"k = {k:g}")
for angle, style, name in ((flow["alpha_pfd"], "-", "alpha_PFD"), (normal["alpha_nyc"], "--", "alpha_NYC")):
    a = np.radians(angle)
    ax.plot([0, 1.4 * np.cos(a)], [0, 1.4 * np.sin(a)], "k" + style, label=f"{name} = {angle:.1f}")
ax.set_aspect("equal")
ax.set_xlim(-1.6, 1.6)
ax.set_ylim(-1.6, 1.6)
ax.set_xlabel("dsig1 direction / deps_p1")
ax.set_ylabel("dsig2 direction / deps_p2")
ax.set_title("plastic strain increments at the probe directions")
ax.legend(loc="lower left", fontsize="small")
fig.tight_layout()
figure = os.path.join(out, "flow_rule.png")
fig.savefig(figure, dpi=100)
print("figure:", figure)
assert c["status"] == "ok" and flow["n_records"] >= 2 and os.path.getsize(figure) > 0
