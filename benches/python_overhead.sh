#!/bin/bash
# The Python package's overhead (docs/performance.md#python): paper-3v with
# DSMPC's defaults, loaded, run and written by the command line (`dsmpc run
# ... --out`, a process), by Python in the interpreter that measures
# (`dsmpc.run(dsmpc.load(...)).write(...)`, as in a notebook) and by Python
# as a process of its own (its interpreter's start and import included),
# alternately back to back, R times (default 10). Prints the median wall
# time of each and their ratios to the command line's. Builds the release command line
# and the release wheel (into target/python-bench-venv) first:
# `benches/python_overhead.sh [R]` from the repository.
set -euo pipefail
R=${1:-10}
cargo build --release -q
venv=target/python-bench-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install -q --force-reinstall --no-deps ./python
"$venv/bin/pip" install -q numpy
"$venv/bin/python" - "$R" "$PWD/target/release/dsmpc" <<'PY'
import statistics, subprocess, sys, tempfile, time
import dsmpc
rounds, cli = int(sys.argv[1]), sys.argv[2]
scenario = "scenarios/paper-3v.toml"
script = "import dsmpc, sys; dsmpc.run(dsmpc.load(sys.argv[1])).write(sys.argv[2])"
process = lambda command: lambda out: subprocess.run(command(out), check=True, capture_output=True)
ways = {
    "command line": process(lambda out: [cli, "run", scenario, "--out", out]),
    "python": lambda out: dsmpc.run(dsmpc.load(scenario)).write(out),
    "python process": process(lambda out: [sys.executable, "-c", script, scenario, out]),
}
times = {k: [] for k in ways}
with tempfile.TemporaryDirectory() as w:
    for r in range(rounds + 1):
        for name, way in ways.items():
            started = time.perf_counter()
            way(f"{w}/{name}-{r}")
            if r > 0:  # the first round warms the caches
                times[name].append(time.perf_counter() - started)
    csv = lambda name: open(f"{w}/{name}-1/trajectory.csv", "rb").read()
    same = csv("python") == csv("command line") == csv("python process")
median = {k: statistics.median(v) for k, v in times.items()}
for k, v in times.items():
    ratio = median[k] / median["command line"]
    print(f"{k:14} median {median[k] * 1000:7.1f} ms  {ratio:.3f}x  (min {min(v) * 1000:.1f}, max {max(v) * 1000:.1f}, {len(v)} runs)")
print(f"trajectory.csv identical: {same}")
PY
