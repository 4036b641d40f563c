#!/bin/sh
# Campaign speed-up and memory (issue 13; docs/performance.md "Campaigns"): one investigation
# point (a state at a biaxial stop, one probe set or all of them) with 1 and 2 worker
# processes and, when granprobe was built with MPI, 1 and 2 MPI ranks. For each run: wall time
# CPU time, the share of the CPUs the job got and peak RSS (/usr/bin/time -v), the per-worker peak RSS the campaign measures itself, the
# load average before and after (the machine may be shared: say so with the figures), and a
# check that every run wrote the same tables (probes.csv without its `seconds` column).
#
#   sh bench/campaign_bench.sh GRANPROBE STATE.h5 OUTDIR [SETS] [EXTRA OPTIONS…]
#   e.g. sh bench/campaign_bench.sh build/granprobe states/q1.20.h5 bench-out inplane --tol 1e-8
set -eu
gp=$1; state=$2; out=$3; sets=${4:-inplane}
shift 3; [ $# -gt 0 ] && shift
extra="$*"
mkdir -p "$out"
report="$out/report.md"
: > "$report"
say() { echo "$*" | tee -a "$report"; }

run() {  # name, command…
  name=$1; shift
  rm -rf "$out/$name"
  load0=$(cut -d' ' -f1-3 /proc/loadavg)
  /usr/bin/time -v "$@" -o "$out/$name" --quiet > "$out/$name.log" 2> "$out/$name.time" || {
    echo "campaign_bench: $name failed:"; cat "$out/$name.log" "$out/$name.time"; exit 1; }
  load1=$(cut -d' ' -f1-3 /proc/loadavg)
  wall=$(sed -n 's/.*Elapsed (wall clock) time (h:mm:ss or m:ss): //p' "$out/$name.time")
  rss=$(sed -n 's/.*Maximum resident set size (kbytes): //p' "$out/$name.time")
  cpu=$(sed -n 's/.*Percent of CPU this job got: //p' "$out/$name.time")
  user=$(sed -n 's/.*User time (seconds): //p' "$out/$name.time")
  sys=$(sed -n 's/.*System time (seconds): //p' "$out/$name.time")
  workers=$(python3 -c "import json,sys; r=json.load(open(sys.argv[1]))['run']; print(r.get('worker_peak_rss_kb','-'))" "$out/$name/campaign.json")
  tasks=$(python3 -c "import json,sys; j=json.load(open(sys.argv[1])); s=j['states'][0]; print(s['n_tasks'], round(sum(s['seconds'].values()),2))" "$out/$name/campaign.json")
  say "| $name | $wall | $user + $sys | $cpu | $rss | $workers | $tasks | $load0 | $load1 |"
  cut -d, -f1-25 "$out/$name/probes.csv" > "$out/$name.probes.noseconds"
}

say "campaign_bench: $(basename "$state"), sets $sets, options: ${extra:-none}; $(nproc) cores; $(date -u +%Y-%m-%dT%H:%MZ)"
say ""
say "| run | wall (m:ss) | CPU user + sys (s) | CPU share the job got | peak RSS of the command (kB) | peak RSS per worker (kB) | tasks, sum of task wall seconds | load before | load after |"
say "|---|---|---|---|---|---|---|---|---|"
run workers1 "$gp" campaign "$state" --sets "$sets" --threads 1 $extra
run workers2 "$gp" campaign "$state" --sets "$sets" --threads 2 $extra
if command -v mpirun > /dev/null 2>&1 && "$gp" campaign --help | grep -q "MPI when started by mpirun"; then
  run mpi1 mpirun --allow-run-as-root --oversubscribe -np 1 "$gp" campaign "$state" --sets "$sets" $extra
  run mpi2 mpirun --allow-run-as-root --oversubscribe -np 2 "$gp" campaign "$state" --sets "$sets" $extra
else
  say "(granprobe built without MPI, or no mpirun: MPI runs skipped)"
fi
for f in "$out"/*.probes.noseconds; do
  cmp -s "$f" "$out/workers1.probes.noseconds" || { say "TABLES DIFFER: $f"; exit 1; }
  cmp -s "$(dirname "$f")/$(basename "$f" .probes.noseconds)/sliding.csv" "$out/workers1/sliding.csv" ||
    { say "SLIDING TABLES DIFFER: $f"; exit 1; }
done
say ""
say "every run wrote the same probes.csv (without seconds) and sliding.csv"
