#!/bin/bash
# The formation tasks (docs/reliability.md#formation-tasks): every model on
# the tasks of seeds 1-N (`dsmpc gen task`), at the task's horizon and at
# Tp 4 and 8, with the default settings. Prints one line per run (model,
# horizon, seed, status, converged step, min d, min agent d), then per model
# and horizon the share that converged and the median converged step (a run
# that does not converge counts as never). `cargo build --release` first,
# then `benches/formation_tasks.sh [N] [MODELS...] > out.txt` from the
# repository; OPTS="--terminal-cost formation" (say) adds options to each run.
D=${DSMPC:-$PWD/target/release/dsmpc}
N=${1:-40}
shift
MODELS=${*:-double_integrator paper_vehicle unicycle bicycle point_mass_3d single_integrator}
W=$(mktemp -d)
one() { # model tp seed
  local dir="$W/$1-$2-$3" tp=()
  [ "$2" != task ] && tp=(--tp "$2")
  mkdir -p "$dir"
  "$D" gen task --seed "$3" --model "$1" "${tp[@]}" --out "$dir/t.toml" >/dev/null
  "$D" run "$dir/t.toml" $OPTS --out "$dir/r" >/dev/null 2>&1
  jq -r --arg m "$1" --arg t "$2" --arg s "$3" \
    '[$m, $t, $s, .status, (.converged_step // "-"), .min_d, (.min_agent_d // "-")] | @tsv' "$dir/r/metrics.json"
  rm -rf "$dir"
}
export -f one
export D W OPTS
for m in $MODELS; do for t in task 4 8; do for s in $(seq 1 "$N"); do echo "$m $t $s"; done; done; done |
  xargs -P 2 -n 3 bash -c 'one "$@"' _ | sort -k1,1 -k2,2 -k3,3n | tee "$W/runs.tsv"
python3 - "$W/runs.tsv" <<'PY'
import sys, statistics, collections
runs = collections.defaultdict(list)
for line in open(sys.argv[1]):
    m, t, s, status, conv, min_d, min_a = line.split('\t')
    runs[(m, t)].append((status, None if conv == '-' else int(conv), float(min_d), None if min_a.strip() == '-' else float(min_a)))
print('model\ttp\tconverged\tmedian step\tcollisions\tstops')
for (m, t), rs in sorted(runs.items()):
    steps = sorted(c if c is not None else float('inf') for _, c, _, _ in rs)
    conv = sum(c is not None for _, c, _, _ in rs)
    hits = sum(d < 0 or (a is not None and a < 0) for _, _, d, a in rs)
    stops = sum(st != 'solved' for st, _, _, _ in rs)
    print(f'{m}\t{t}\t{conv}/{len(rs)}\t{statistics.median(steps)}\t{hits}\t{stops}')
PY
rm -rf "$W"
