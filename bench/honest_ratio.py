#!/usr/bin/env python3
"""The honest ratio (issue 12): each engine's fastest run to δε⃗ᴾ within an accuracy of the
converged quasistatic answer, side by side in one run.

    bench/honest_ratio.py GRANPROBE STATE.h5 [--alpha 90] [--amplitudes 1:12]
                          [--qs-tols 1e-3,1e-4,1e-6] [--dem 0:1e-4,10500:1e-5,10500:1e-6]
                          [--accuracy 0.005] [--core N] [--polish] [--timeout 3600] [-o OUTDIR]

STATE should be in equilibrium to 1e-9 (`granprobe equilibrate --engine quasistatic --tol 1e-10`):
every run starts from it as it is. With --polish every run gets `probe --polish`, which
polishes (and times) the input only in the runs whose tolerance it does not meet. One in-plane direction α (degrees):
`granprobe probe --set custom` with the direction (cos α, sin α, 0) and the amplitudes.

- The reference is the quasistatic run to 10⁻⁹.
- The quasistatic engine then runs at each tolerance of --qs-tols, and the explicit one at each
  RAMP:TOL of --dem (`--solver dem --ramp-steps RAMP --tol TOL`; ramp 0 is the target jump).
- For each run: the statuses, the largest |δε⃗ᴾ − δε⃗ᴾ_ref| / |δε⃗ᴾ_ref| over the amplitudes
  (and where), and the user CPU seconds of the command (kernel-measured, the state's reading
  included), with --core N pinning every run to one core.
- Then each engine's fastest run with every amplitude converged and within --accuracy (0.5 %)
  of the reference, their ratio, and the quasistatic reference and 10⁻⁴ runs against the
  explicit engine's fastest 10⁻⁴ run (its fastest run at tolerance 10⁻⁴, whatever its error).

Exit code 2 for bad arguments or an unreadable state, 1 if the reference does not converge.
"""
import argparse
import collections
import csv
import math
import os
import resource
import subprocess
import sys


# One run: its engine and setting, its largest δε⃗ᴾ error (inf: an amplitude not converged) and
# where (None: the reference), its user CPU, tolerance and ramp (None for the quasistatic engine).
Run = collections.namedtuple("Run", "engine setting error where cpu tol ramp")


def fail(message, code=2):
    print("honest_ratio.py: error: " + message, file=sys.stderr)
    sys.exit(code)


def run(cmd, timeout):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    try:
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=timeout)
        code, err = p.returncode, p.stderr
    except subprocess.TimeoutExpired:
        code, err = "timeout", ""
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return code, err, after.ru_utime - before.ru_utime


def load(path):
    with open(path, newline="") as f:
        return {r["k"]: r for r in csv.DictReader(f)}


def plastic(row):
    return [float(row["deps_p%d" % i]) for i in (1, 2, 3)]


def error(ref, rows):
    """Largest relative δε⃗ᴾ error over the reference's amplitudes, and its amplitude."""
    worst, where = 0.0, next(iter(ref))
    for k, r in ref.items():
        if k not in rows or rows[k]["status"] != "converged":
            return math.inf, k
        p, q = plastic(r), plastic(rows[k])
        e = math.sqrt(sum((a - b) ** 2 for a, b in zip(p, q))) / max(math.sqrt(sum(a * a for a in p)), 1e-300)
        if e > worst:
            worst, where = e, k
    return worst, where


def floats(text, what):
    try:
        values = [float(v) for v in text.split(",") if v]
    except ValueError:
        fail("%s: not a comma-separated list of numbers: %r" % (what, text))
    if not values or any(not (v > 0) for v in values):
        fail("%s: the values must be positive: %r" % (what, text))
    return values


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("granprobe")
    ap.add_argument("state")
    ap.add_argument("--alpha", type=float, default=90.0)
    ap.add_argument("--amplitudes", default="1:12")
    ap.add_argument("--qs-tols", default="1e-3,1e-4,1e-6")
    ap.add_argument("--dem", default="0:1e-4,10500:1e-5,10500:1e-6", help="RAMP:TOL, comma separated")
    ap.add_argument("--accuracy", type=float, default=0.005)
    ap.add_argument("--core", type=int, default=None)
    ap.add_argument("--polish", action="store_true")
    ap.add_argument("--timeout", type=float, default=3600)
    ap.add_argument("-o", "--outdir", default="honest-ratio-out")
    a = ap.parse_args()
    if not os.access(a.granprobe, os.X_OK):
        fail("granprobe: not an executable: " + a.granprobe)
    if not os.path.isfile(a.state):
        fail("state: no such file: " + a.state)
    if not (0 < a.accuracy < 1):
        fail("--accuracy must be in (0, 1)")
    qs_tols = floats(a.qs_tols, "--qs-tols")
    dem = []
    for spec in a.dem.split(","):
        ramp, sep, tol = spec.partition(":")
        if not sep or not ramp.isdigit():
            fail("--dem: expected RAMP:TOL, got %r" % spec)
        dem.append((int(ramp), floats(tol, "--dem tolerance")[0]))
    if a.core is not None:
        try:
            os.sched_setaffinity(0, {a.core})
        except (OSError, ValueError) as e:
            fail("--core %d: %s" % (a.core, e))
    os.makedirs(a.outdir, exist_ok=True)
    directions = os.path.join(a.outdir, "direction.csv")
    c, s = math.cos(math.radians(a.alpha)), math.sin(math.radians(a.alpha))
    with open(directions + ".tmp", "w") as f:
        f.write("dsig1,dsig2,dsig3,label\n%.17g,%.17g,0,a%g\n" % (c, s, a.alpha))
    os.replace(directions + ".tmp", directions)

    def probe(name, extra):
        out = os.path.join(a.outdir, name + ".csv")
        cmd = [a.granprobe, "probe", a.state, "--set", "custom", "--directions", directions, "--amplitudes",
               a.amplitudes, "--quiet", "-o", out] + (["--polish"] if a.polish else []) + extra
        code, err, cpu = run(cmd, a.timeout)
        rows = load(out) if code in (0, 1) and os.path.isfile(out) else {}
        return code, err, cpu, rows

    code, err, ref_cpu, ref = probe("qs_1e-9", ["--tol", "1e-9"])
    if code == 2:
        fail("the reference run refused its input: " + err.strip())
    if code != 0 or not ref or any(r["status"] != "converged" for r in ref.values()):
        fail("the quasistatic reference (10⁻⁹) did not converge on every amplitude: " + err.strip(), 1)
    results = [Run("quasistatic", "tol 1e-09", 0.0, None, ref_cpu, 1e-9, None)]
    for tol in qs_tols:
        code, err, cpu, rows = probe("qs_%g" % tol, ["--tol", "%g" % tol])
        e, k = error(ref, rows)
        results.append(Run("quasistatic", "tol %g" % tol, e, k, cpu, tol, None))
    for ramp, tol in dem:
        code, err, cpu, rows = probe("dem_%d_%g" % (ramp, tol),
                                     ["--solver", "dem", "--ramp-steps", str(ramp), "--tol", "%g" % tol])
        e, k = error(ref, rows)
        results.append(Run("dem", ("jump" if ramp == 0 else "ramp %d" % ramp) + ", tol %g" % tol, e, k, cpu, tol, ramp))

    print("# %s, alpha = %g, amplitudes %s%s" % (os.path.basename(a.state), a.alpha, a.amplitudes,
                                                 "" if a.core is None else ", core %d" % a.core))
    print()
    print("| engine | setting | max δε⃗ᴾ error (amplitude) | CPU user s |")
    print("|---|---|---|---|")
    for r in results:
        err_text = "reference" if r.where is None else ("not converged (k = %s)" % r.where if math.isinf(r.error)
                                                        else "%.3f %% (k = %s)" % (100 * r.error, r.where))
        print("| %s | %s | %s | %.2f |" % (r.engine, r.setting, err_text, r.cpu))
    print()

    def fastest(engine, pred):
        rows = [r for r in results if r.engine == engine and pred(r)]
        return min(rows, key=lambda r: r.cpu) if rows else None

    within = lambda r: r.error <= a.accuracy
    q = fastest("quasistatic", within)
    d = fastest("dem", within)
    pct = "%g %%" % (100 * a.accuracy)
    if q and d:
        print("equal accuracy (%s): quasistatic %s %.2f s, dem %s %.2f s: ratio %.1f" %
              (pct, q.setting, q.cpu, d.setting, d.cpu, d.cpu / q.cpu))
    else:
        print("equal accuracy (%s): %s" % (pct, "no dem run within it" if q else "no quasistatic run within it"))
    at_1e4 = lambda r: r.tol == 1e-4 and not math.isinf(r.error)
    d4 = fastest("dem", at_1e4)
    if d4:
        q4 = fastest("quasistatic", at_1e4)
        line = "fastest dem 1e-4 run (%s, %.3f %% off): %.2f s; quasistatic 1e-9 %.2f s: ratio %.2f" % (
            d4.setting, 100 * d4.error, d4.cpu, ref_cpu, d4.cpu / ref_cpu)
        if q4:
            line += "; quasistatic 1e-4 %.2f s (%.3f %% off): ratio %.2f" % (q4.cpu, 100 * q4.error, d4.cpu / q4.cpu)
        print(line)
    return 0


if __name__ == "__main__":
    sys.exit(main())
