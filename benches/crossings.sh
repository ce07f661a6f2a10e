#!/bin/bash
# Crossings (docs/reliability.md#crossings): `dsmpc gen crossing` for each
# team, N agents, layout, symmetric and perturbed, seeds 1-S, run with the
# default settings for 80 s. Prints one line per run, then per team, N and
# layout: runs that arrived, the median time to arrive against the
# straight-line bound (the longest way over the 1.5 m/s limit; a run that
# does not arrive counts as never), the closest approach of two agents,
# fallbacks, deadlocks, collisions (closer than the 0.3 m asked, less 1e-6)
# and runs not completed. `cargo build --release` first, then
# `benches/crossings.sh [S] > out.txt` from the repository; TEAMS (default
# "double_integrator unicycle bicycle unicycle+bicycle+double_integrator"),
# SIZES (default "4 8 12 16") and LAYOUTS ("circle groups") choose the runs,
# OPTS adds options to each run.
D=${DSMPC:-$PWD/target/release/dsmpc}
S=${1:-5}
TEAMS=${TEAMS:-double_integrator unicycle bicycle unicycle+bicycle+double_integrator}
SIZES=${SIZES:-4 8 12 16}
LAYOUTS=${LAYOUTS:-circle groups}
W=$(mktemp -d)
one() { # team n layout kind seed
  local dir="$W/$1-$2-$3-$4-$5" models=() perturbed=()
  for m in ${1//+/ }; do models+=(--model "$m"); done
  [ "$4" = perturbed ] && perturbed=(--perturbed)
  mkdir -p "$dir"
  "$D" gen crossing --agents "$2" "${models[@]}" --layout "$3" "${perturbed[@]}" --seed "$5" --out "$dir/c.toml" >/dev/null
  "$D" run "$dir/c.toml" $OPTS --out "$dir/r" >/dev/null 2>&1
  python3 - "$dir/c.toml" "$dir/r/metrics.json" "$1" "$2" "$3" "$4" "$5" <<'PY'
import json, math, sys, tomllib
scenario, metrics = tomllib.load(open(sys.argv[1], 'rb')), json.load(open(sys.argv[2]))
goals = {l['name']: l['state'] for l in scenario['leaders']}
ways = [math.dist(a['x0'][:2], goals['g' + a['name'][1:]][:2]) for a in scenario['agents']]
bound = max(ways) / 1.5
arrived = metrics['converged_step']
ratio = '-' if arrived is None else f"{arrived * scenario['delta'] / bound:.2f}"
print('\t'.join(map(str, sys.argv[3:] + [metrics['status'], ratio, f"{metrics['closest_agents']:.3f}",
      metrics['min_agent_d'], metrics['fallbacks'], len(metrics['deadlocks'])])))
PY
  rm -rf "$dir"
}
export -f one
export D W OPTS
for t in $TEAMS; do for n in $SIZES; do for l in $LAYOUTS; do for k in symmetric perturbed; do
  for s in $(seq 1 "$S"); do echo "$t $n $l $k $s"; done
done; done; done; done | xargs -P 2 -n 5 bash -c 'one "$@"' _ | sort -k1,1 -k2,2n -k3,3 -k4,4 -k5,5n | tee "$W/runs.tsv"
python3 - "$W/runs.tsv" <<'PY'
import sys, statistics, collections
runs = collections.defaultdict(list)
for line in open(sys.argv[1]):
    team, n, layout, kind, seed, status, ratio, closest, gap, fallbacks, deadlocks = line.rstrip('\n').split('\t')
    runs[(team, int(n), layout)].append((status, None if ratio == '-' else float(ratio), float(closest),
                                         None if gap == 'None' else float(gap), int(fallbacks), int(deadlocks)))
print('team\tN\tlayout\tarrived\tmedian time / bound\tclosest (m)\tfallbacks\tdeadlocks\tcollisions\tnot completed')
for (team, n, layout), rs in sorted(runs.items()):
    ratios = sorted(r if r is not None else float('inf') for _, r, *_ in rs)
    arrived = sum(r is not None for _, r, *_ in rs)
    hits = sum(r[3] is not None and r[3] < -1e-6 for r in rs)
    stops = sum(st not in ('solved', 'unsafe') for st, *_ in rs)
    print(f"{team}\t{n}\t{layout}\t{arrived}/{len(rs)}\t{statistics.median(ratios):.2f}\t{min(r[2] for r in rs):.3f}\t"
          f"{sum(r[4] for r in rs)}\t{sum(r[5] > 0 for r in rs)}\t{hits}\t{stops}")
PY
rm -rf "$W"
