"""The Python tests' packing (ctest fixture python_state): 200 disks at kappa = 1e3 assembled,
loaded biaxially with friction to sigma22/sigma11 = 1.2, the stop polished by the quasistatic
engine so that probes start from equilibrium to 1e-9. Through the Python module itself.
    make_state.py OUT.h5"""
import sys

import granprobe as gp

state, summary = gp.assemble(n=200, kappa=1e3, seed=3)
assert summary["status"] == "converged", summary
b = gp.biaxial(state, stops=[1.2], inertia=1e-3, tol=1e-6)
assert b["status"] == "converged", b["message"]
stop, polish = gp.equilibrate(b["states"][0], stress=b["states"][0].stress, tol=1e-10, engine="quasistatic")
assert polish["status"] == "converged", polish
stop.save(sys.argv[1])
print("python_state:", sys.argv[1], stop, stop.info()["stress_ratio"], polish["report"])
