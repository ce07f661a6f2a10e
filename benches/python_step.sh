#!/bin/bash
# A step from Python against the same step in Rust (docs/performance.md#python):
# paper-3v-b, DSMPC with `--rti --fast`, `dsmpc.Controller` stepped for 300
# steps with the nominal plant in numpy, R times (default 5). Each step's
# wall time is measured around `controller.step` in Python and inside it in
# Rust (`Controller.step_seconds`), in the same call; prints the median of
# each and their ratio. Builds the release wheel (into
# target/python-bench-venv) first: `benches/python_step.sh [R]` from the
# repository.
set -euo pipefail
R=${1:-5}
venv=target/python-bench-venv
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
"$venv/bin/pip" install -q --force-reinstall --no-deps ./python
"$venv/bin/pip" install -q numpy
"$venv/bin/python" - "$R" <<'PY'
import statistics, sys, time
sys.path.insert(0, "python/examples")
import dsmpc, numpy_plant
rounds = int(sys.argv[1])
problem = dsmpc.load("scenarios/paper-3v-b.toml")
python, rust = [], []
for _ in range(rounds):
    controller = dsmpc.Controller(problem, rti=True, fast=True)
    plants = numpy_plant.plants(problem, world=False)
    states = problem.initial_states
    for t in range(problem.steps):
        started = time.perf_counter()
        inputs = controller.step(states)
        python.append(time.perf_counter() - started)
        rust.append(controller.step_seconds)
        states = {name: plants[name].step(x, inputs[name]) for name, x in states.items()}
median = lambda v: statistics.median(v) * 1e6
print(f"python step median {median(python):7.1f} us, rust step median {median(rust):7.1f} us, "
      f"ratio of medians {statistics.median(python) / statistics.median(rust):.3f} "
      f"({len(python)} steps, {rounds} runs of {problem.steps})")
PY
