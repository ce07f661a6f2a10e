#!/bin/bash
# The formation tasks in a world that is not the model
# (docs/reliability.md#in-a-world): every model on the tasks of seeds 1-N
# (`dsmpc gen task`), nominal, and with `--world uniform`, `--world bias`
# (gains and parameters 10 % off, 5 mm and 2 cm/s of disturbance per step,
# 1 cm of position noise, all declared) and `--world uniform --excess 2`
# (twice the disturbance declared), with the default settings. Prints one
# line per run, then per model and world: tasks arrived (every agent within
# 0.1 m of its place over the last 2 s), the smallest clearance in what
# happened (obstacles and agents, m; the target allows -0.01, the noise
# bound), fallbacks per agent step, the longest stretch on a plan of
# record, runs that left a safe set, episodes not recovered, the worst
# depth and the longest time outside. `cargo build --release` first, then
# `benches/world_tasks.sh [N] [MODELS...] > out.txt` from the repository.
D=${DSMPC:-$PWD/target/release/dsmpc}
N=${1:-40}
shift
MODELS=${*:-double_integrator paper_vehicle unicycle bicycle}
W=$(mktemp -d)
one() { # model world seed
  local dir="$W/$1-$2-$3" world=()
  case "$2" in
    nominal) ;;
    uniform | bias) world=(--world "$2") ;;
    uniform2) world=(--world uniform --excess 2) ;;
  esac
  mkdir -p "$dir"
  "$D" gen task --seed "$3" --model "$1" "${world[@]}" --out "$dir/t.toml" >/dev/null
  "$D" run "$dir/t.toml" --out "$dir/r" >/dev/null 2>&1
  local agents
  agents=$(grep -c '^\[\[agents\]\]' "$dir/t.toml")
  jq -r --arg m "$1" --arg w "$2" --arg s "$3" --argjson n "$agents" \
    '[$m, $w, $s, .status, (.arrived // false), .min_d, (.min_agent_d // 1e9), (.fallbacks / (.steps * $n)),
      .longest_on_record_s, .violations, (.violations - .violations_recovered), (.worst_violation // 0),
      .longest_violation_s] | @tsv' "$dir/r/metrics.json"
  rm -rf "$dir"
}
export -f one
export D W
for m in $MODELS; do for w in nominal uniform bias uniform2; do for s in $(seq 1 "$N"); do echo "$m $w $s"; done; done; done |
  xargs -P 2 -n 3 bash -c 'one "$@"' _ | sort -k1,1 -k2,2 -k3,3n | tee "$W/runs.tsv"
python3 - "$W/runs.tsv" <<'PY'
import sys, collections
runs = collections.defaultdict(list)
for line in open(sys.argv[1]):
    f = line.rstrip('\n').split('\t')
    runs[(f[0], f[1])].append(f[3:])
print('model\tworld\tarrived\tclearance\tfallback share\tlongest on record (s)\truns outside\tnot recovered\tworst depth\tlongest outside (s)\tstops')
for (m, w), rs in sorted(runs.items()):
    arrived = sum(r[1] == 'true' for r in rs)
    clearance = min(min(float(r[2]), float(r[3])) for r in rs)
    share = sum(float(r[4]) for r in rs) / len(rs)
    record = max(float(r[5]) for r in rs)
    outside = sum(int(r[6]) > 0 for r in rs)
    open_ = sum(int(r[7]) for r in rs)
    depth = min(float(r[8]) for r in rs)
    longest = max(float(r[9]) for r in rs)
    stops = sum(r[0] not in ('solved', 'unsafe') for r in rs)
    print(f'{m}\t{w}\t{arrived}/{len(rs)}\t{clearance:.4f}\t{share:.4%}\t{record:.1f}\t{outside}\t{open_}\t{depth:.4f}\t{longest:.1f}\t{stops}')
PY
rm -rf "$W"
