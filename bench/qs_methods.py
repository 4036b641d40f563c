#!/usr/bin/env python3
"""Side by side: granprobe builds (or sub-step methods) on the same probes.

    bench/qs_methods.py RUN[,RUN] STATE.h5 [--set inplane | --alpha 90,120] [--amplitudes 1:12]
                        [--timeout 1800] [-o OUTDIR]

RUN is a granprobe executable, optionally NAME=EXECUTABLE or NAME=EXECUTABLE:QS_METHOD. The
semismooth sub-step was compared with the variational one by this script while both existed
(docs/performance.md); it has been removed, and a build from before its removal runs it with
old=OLD_GRANPROBE:semismooth. For each run, one `granprobe probe --polish [--qs-method M]`
per state (one direction per run with --alpha, so a slow direction cannot hide the others),
timed by the kernel (user + system CPU of the child, and wall). Prints a Markdown table per
state: statuses, Newton iterations, the sum of the rows' seconds, CPU and wall seconds, and
the largest relative difference of δε⃗ and δε⃗ᴾ between the two runs over the records both
converged.
The polish of the input (DEM to 10⁻⁸, then Newton) is part of each run's CPU time; the
rows' seconds exclude it.
"""
import argparse
import csv
import math
import os
import resource
import subprocess
import sys
import time


def run(cmd, timeout):
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=timeout)
        code, err = p.returncode, p.stderr
    except subprocess.TimeoutExpired:
        code, err = "timeout", ""
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return code, err, cpu, wall


def norm(v):
    return math.sqrt(sum(x * x for x in v))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", help="EXECUTABLE or NAME=EXECUTABLE[:QS_METHOD], comma separated")
    ap.add_argument("states", nargs="+")
    ap.add_argument("--set", default=None)
    ap.add_argument("--alpha", default=None, help="in-plane directions, degrees, comma separated")
    ap.add_argument("--amplitudes", default="1:12")
    ap.add_argument("--timeout", type=float, default=1800)
    ap.add_argument("-o", "--outdir", default="qs-methods-out")
    a = ap.parse_args()
    os.makedirs(a.outdir, exist_ok=True)
    runs = {}  # name -> (executable, qs method or None)
    for k, spec in enumerate(a.runs.split(",")):  # (an executable's path may not hold ':' or ',')
        name, _, rest = spec.rpartition("=") if "=" in spec else ("run%d" % (k + 1), "", spec)
        exe, _, method = rest.partition(":")
        if name in runs:
            sys.exit("qs_methods.py: run name %s given twice" % name)
        runs[name] = (exe, method or None)
    methods = list(runs)
    jobs = []  # (label, probe arguments)
    if a.alpha:
        for al in a.alpha.split(","):
            path = os.path.join(a.outdir, "alpha%s.csv" % al)
            r = math.radians(float(al))
            with open(path, "w") as f:
                f.write("dsig1,dsig2,dsig3,label\n%.17g,%.17g,0,a%s\n" % (math.cos(r), math.sin(r), al))
            jobs.append(("a" + al, ["--set", "custom", "--directions", path]))
    else:
        jobs.append((a.set or "inplane", ["--set", a.set or "inplane"]))
    for state in a.states:
        # The whole path in the output names: stops of different samples share file stems.
        stem = os.path.splitext(state)[0].strip("./").replace("/", "_")
        print("\n### %s (amplitudes %s)\n" % (state, a.amplitudes))
        print("| probes | run | converged | failed | iterations | row s | CPU s | wall s | max rel. diff δε⃗ | δε⃗ᴾ |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for label, args in jobs:
            tables = {}
            lines = []
            for m in methods:
                out = os.path.join(a.outdir, "%s_%s_%s.csv" % (stem, label, m))
                exe, method = runs[m]
                if os.path.exists(out):
                    os.remove(out)  # a run that writes nothing must not show an older table
                cmd = [exe, "probe", state, "--polish", "--quiet", "--amplitudes", a.amplitudes, "-o", out] + args
                if method:
                    cmd += ["--qs-method", method]
                code, err, cpu, wall = run(cmd, a.timeout)
                rows = list(csv.DictReader(open(out))) if os.path.exists(out) and code != "timeout" else []
                tables[m] = rows
                conv = sum(r["status"] == "converged" for r in rows)
                its = sum(int(r["iterations"]) for r in rows if r["iterations"])
                secs = sum(float(r["seconds"]) for r in rows if r["seconds"] not in ("", "nan"))
                failed = "timeout" if code == "timeout" else str(len(rows) - conv)
                lines.append([label, m, conv, failed, its, "%.2f" % secs, "%.2f" % cpu, "%.2f" % wall])
                if code not in (0, 1, "timeout"):
                    sys.stderr.write("%s: exit %s: %s\n" % (" ".join(cmd), code, err.strip()[-300:]))
            d = dp = float("nan")
            if len(methods) == 2 and tables[methods[0]] and tables[methods[1]]:
                d = dp = 0.0
                for r0, r1 in zip(tables[methods[0]], tables[methods[1]]):
                    if r0["status"] != "converged" or r1["status"] != "converged":
                        continue
                    e0 = [float(r0["deps%d" % i]) for i in (1, 2, 3)]
                    e1 = [float(r1["deps%d" % i]) for i in (1, 2, 3)]
                    p0 = [float(r0["deps_p%d" % i]) for i in (1, 2, 3)]
                    p1 = [float(r1["deps_p%d" % i]) for i in (1, 2, 3)]
                    d = max(d, norm([x - y for x, y in zip(e0, e1)]) / norm(e1))
                    dp = max(dp, norm([x - y for x, y in zip(p0, p1)]) / max(norm(p1), 1e-300))
            for k, l in enumerate(lines):
                extra = ["%.1e" % d, "%.1e" % dp] if k == 0 else ["", ""]
                print("| " + " | ".join(str(x) for x in l + extra) + " |")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
