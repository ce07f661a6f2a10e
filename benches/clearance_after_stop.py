#!/usr/bin/env python3
"""Can a double integrator that stopped on the DHCBF still avoid the obstacles?

From the agent's state at the stop (a run's trajectory.csv), tries every
input sequence of two constant phases (11 x 11 first inputs over the input
box, 3 x 3 second inputs, switch after 3, 6, 10, 20 or 40 steps; velocities
clipped to the state bounds) for 8 s and prints the best clearance to the
scenario's circular obstacles over all of them. Negative: none of these
sequences avoids a collision (evidence, not a proof, that no input can).

    dsmpc gen random --seed 77 --margin 0.3 --out s.toml
    dsmpc run s.toml --out out        # infeasible at step 33 (agent a0)
    python3 benches/clearance_after_stop.py s.toml out/trajectory.csv 33 a0

Standard library only; for scenarios of `double_integrator` agents with one
input box and one state box in `[defaults]`, as `dsmpc gen random` writes them.
"""

import csv
import itertools
import math
import sys
import tomllib


def main(scenario_path, trajectory_path, step, agent):
    with open(scenario_path, "rb") as f:
        scenario = tomllib.load(f)
    defaults = scenario["defaults"]
    if defaults.get("model") != "double_integrator":
        sys.exit("only double_integrator scenarios are supported")
    dt = scenario["delta"]
    (u_lo, _), (u_hi, _) = defaults["input_min"], defaults["input_max"]
    v_lo, v_hi = defaults["state_min"][2], defaults["state_max"][2]
    obstacles = [
        (o["params"]["cx"], o["params"]["cy"], o["params"]["r"])
        for o in scenario.get("obstacles", [])
        if o["barrier"] == "circle"
    ]
    with open(trajectory_path) as f:
        row = next(r for r in csv.DictReader(f) if r["agent"] == agent and int(r["step"]) == step)
    start = [float(row[k]) for k in ("px", "py", "vx", "vy")]

    first = [u_lo + (u_hi - u_lo) * i / 10 for i in range(11)]
    second = [u_lo, 0.5 * (u_lo + u_hi), u_hi]
    clip = lambda v: max(v_lo, min(v_hi, v))
    best = -math.inf
    for ux1, uy1, ux2, uy2 in itertools.product(first, first, second, second):
        for switch in (3, 6, 10, 20, 40):
            px, py, vx, vy = start
            clearance = math.inf
            for k in range(80):
                ux, uy = (ux1, uy1) if k < switch else (ux2, uy2)
                px, py, vx, vy = px + dt * vx, py + dt * vy, clip(vx + dt * ux), clip(vy + dt * uy)
                for cx, cy, r in obstacles:
                    clearance = min(clearance, math.hypot(px - cx, py - cy) - r)
            best = max(best, clearance)
    print(f"{agent} at step {step}: state {start}, best clearance over 8 s {best:.3f} m")


if __name__ == "__main__":
    if len(sys.argv) != 5:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]), sys.argv[4])
