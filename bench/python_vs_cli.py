"""One probe path through the Python module against the same path through the CLI (issue 16;
docs/performance.md "Python module"): the same state, direction and amplitudes, each run in its
own process, alternating, `repeats` times. Measures the CPU time (user + sys) of the whole
process (getrusage of the children: start-up, reading the state and writing included) and the
time of the probe driver itself (RunProbes' own wall clock: `seconds` of `probe --json` and of
granprobe.probe's result), and checks that both give the same table.

    PYTHONPATH=build/python /usr/bin/python3 bench/python_vs_cli.py build/granprobe OUT_DIR [N] [REPEATS]

The state (N disks, default 1000, kappa = 1e3, biaxial stop sigma22/sigma11 = 1.2, polished by
the quasistatic engine to 1e-10) is made with the CLI in OUT_DIR unless it is there already."""
import json
import math
import os
import resource
import statistics
import subprocess
import sys

cli, out = sys.argv[1], sys.argv[2]
n = int(sys.argv[3]) if len(sys.argv) > 3 else 1000
repeats = int(sys.argv[4]) if len(sys.argv) > 4 else 5
os.makedirs(out, exist_ok=True)
state = os.path.join(out, f"q1.20_n{n}.h5")
alpha = 60.0  # the in-plane direction (degrees) and the amplitudes of the path
amplitudes = list(range(1, 13))


def run(cmd):
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        sys.exit(f"python_vs_cli: {' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}")
    return r.stdout


if not os.path.exists(state):
    iso, stops = os.path.join(out, f"iso_n{n}.h5"), os.path.join(out, f"biaxial_n{n}")
    run([cli, "assemble", "-o", iso, "--n", str(n), "--kappa", "1e3", "--seed", "3", "--quiet"])
    run([cli, "biaxial", iso, "-o", stops, "--stops", "1.2", "--inertia", "1e-3", "--tol", "1e-6", "--quiet"])
    run([cli, "equilibrate", os.path.join(stops, "q1.20.h5"), "-o", state, "--engine", "quasistatic",
         "--tol", "1e-10", "--quiet"])

directions = os.path.join(out, "direction.csv")
with open(directions, "w") as f:
    f.write(f"dsig1,dsig2,dsig3,label\n{math.cos(math.radians(alpha))!r},{math.sin(math.radians(alpha))!r},0,"
            f"a{alpha:03.0f}\n")
cli_table = os.path.join(out, "cli.csv")
py_table = os.path.join(out, "python.npy")
py_code = f"""
import json, math, sys, numpy as np, granprobe as gp
s = gp.State.load({state!r})
a = math.radians({alpha!r})
t = gp.probe(s, directions=[[math.cos(a), math.sin(a), 0.0]], labels=["a{alpha:03.0f}"], amplitudes={amplitudes!r},
             as_dataframe=False)
np.save({py_table!r}, t["records"])
print(json.dumps({{"seconds": t["seconds"], "n_failed": t["n_failed"]}}))
"""


def timed(cmd):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    stdout = run(cmd)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, json.loads(stdout[stdout.index("{"):])["seconds"]


# The fixed start-up cost of each process (interpreter, imports, reading the state): the same
# process without the probe.
cli_startup = [cli, "info", state, "--json"]
py_startup = [sys.executable, "-c", f"import granprobe as gp; s = gp.State.load({state!r}); print({{'seconds': 0}})"]
cli_cmd = [cli, "probe", state, "--set", "custom", "--directions", directions, "--amplitudes", "1:12", "-o",
           cli_table, "--quiet", "--json"]
py_cmd = [sys.executable, "-c", py_code]
rows = {"cli": [], "python": [], "cli start-up": [], "python start-up": []}
print(f"state {state}: one path alpha = {alpha} deg, amplitudes 1..12, {repeats} repeats (alternating)")
print(f"load average before: {open('/proc/loadavg').read().split()[:3]}")
for rep in range(repeats):
    for name, cmd in (("cli", cli_cmd), ("python", py_cmd)) if rep % 2 == 0 else (("python", py_cmd), ("cli", cli_cmd)):
        rows[name].append(timed(cmd))
        print(f"  {rep + 1} {name:6s} process CPU {rows[name][-1][0]:.3f} s, probe driver {rows[name][-1][1]:.3f} s")
for rep in range(repeats):
    for name, cmd in (("cli start-up", cli_startup), ("python start-up", py_startup)):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        run(cmd)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        rows[name].append(((after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), 0))
print(f"load average after: {open('/proc/loadavg').read().split()[:3]}")

import numpy as np  # noqa: E402  (only now: the timings above do not include it)
import granprobe as gp  # noqa: E402
ref = gp.read_probe_table(cli_table, as_dataframe=False)
mine = np.load(py_table)
same = all(np.array_equal(ref[c], mine[c], equal_nan=True)
           for c in ("k", "dsig1", "dsig2", "dsig3", "deps1", "deps2", "deps3", "deps_p1", "deps_p2", "residual"))
print(f"tables identical (every strain column, bit for bit): {same}")
for i, what in ((0, "process CPU (user+sys)"), (1, "probe driver (wall)")):
    c = [r[i] for r in rows["cli"]]
    p = [r[i] for r in rows["python"]]
    print(f"{what}: CLI median {statistics.median(c):.3f} s (min {min(c):.3f}), Python median "
          f"{statistics.median(p):.3f} s (min {min(p):.3f}); Python/CLI = {statistics.median(p) / statistics.median(c):.3f}"
          f" (medians), {min(p) / min(c):.3f} (minima)")
c0 = statistics.median(r[0] for r in rows["cli start-up"])
p0 = statistics.median(r[0] for r in rows["python start-up"])
c = statistics.median(r[0] for r in rows["cli"]) - c0
p = statistics.median(r[0] for r in rows["python"]) - p0
print(f"start-up (process without the probe, CPU): CLI {c0:.3f} s, Python {p0:.3f} s; process CPU minus start-up: "
      f"CLI {c:.3f} s, Python {p:.3f} s; Python/CLI = {p / c:.3f}")
sys.exit(0 if same else 1)
