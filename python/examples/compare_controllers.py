"""Two controllers on one formation, side by side.

Builds a four-robot formation from Python values (double integrators behind
a goal, past two rocks), runs DSMPC and the paper's MPC-DC baseline on it,
prints their metrics and plots their paths and formation errors with
matplotlib:

    python python/examples/compare_controllers.py compare.png
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import dsmpc


def robot(name: str, x: float, y: float) -> dict[str, object]:
    return {"name": name, "x0": [x, y, 0.0, 0.0], "phi": 0.4}


def edge(source: str, target: str, dx: float, dy: float) -> dict[str, object]:
    return {"from": source, "to": target, "offset": [dx, dy, 0.0, 0.0]}


SCENARIO = {
    "name": "diamond",
    "delta": 0.1,
    "steps": 250,
    "controller": {"tp": 8, "gamma": 0.3, "lambda": 0.9},
    "defaults": {
        "model": "double_integrator",
        "state_min": [-8.0, -8.0, -1.0, -1.0],
        "state_max": [8.0, 8.0, 1.0, 1.0],
        "input_min": [-0.5, -0.5],
        "input_max": [0.5, 0.5],
        "q": [2.0, 2.0, 0.5, 0.5],
        "k": [[1.0, 0.0, 1.5, 0.0], [0.0, 1.0, 0.0, 1.5]],
    },
    "agents": [robot("front", -4.0, 0.6), robot("left", -4.6, 1.4), robot("right", -4.6, -0.6), robot("back", -5.4, 0.4)],
    "leaders": [{"name": "goal", "state": [4.0, 0.0, 0.0, 0.0]}],
    "edges": [
        edge("goal", "front", 0.0, 0.0),
        edge("front", "left", -0.8, 0.8),
        edge("front", "right", -0.8, -0.8),
        edge("left", "back", -0.8, -0.8),
        edge("right", "back", -0.8, 0.8),
    ],
    "obstacles": [
        {"name": "rock", "barrier": "circle", "params": {"cx": 0.0, "cy": 0.9, "r": 0.5}},
        {"name": "stone", "barrier": "circle", "params": {"cx": 1.6, "cy": -0.9, "r": 0.4}},
    ],
    "avoidance": {"distance": 0.3, "phi": 0.4},
}


def formation_error(run: dsmpc.Run) -> np.ndarray:
    """The largest distance of a robot from where its edges put it, per step."""
    states = run.states
    errors = []
    for e in SCENARIO["edges"]:
        source, target, offset = e["from"], e["to"], np.array(e["offset"][:2])
        there = np.array(SCENARIO["leaders"][0]["state"][:2]) if source == "goal" else states[source][:, :2]
        errors.append(np.linalg.norm(states[target][:, :2] - there - offset, axis=1))
    return np.max(errors, axis=0)


def main(figure: str) -> None:
    problem = dsmpc.build(SCENARIO, name="diamond")
    runs = [dsmpc.run(problem, c) for c in ("dsmpc", "mpc-dc")]
    for run in runs:
        m = run.metrics
        print(f"{run.controller:7} {m['status']:10} min d {m['min_d']:.3f}  cost {m['cost']:.1f}  converged {m['converged_step']}")

    fig, (paths, errors) = plt.subplots(1, 2, figsize=(11, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for run, style in zip(runs, ("-", "--")):
        for k, (agent, x) in enumerate(run.states.items()):
            label = run.controller if k == 0 else None
            paths.plot(x[:, 0], x[:, 1], style, color=colours[k], label=label)
        errors.semilogy(run.time, formation_error(run), style, label=run.controller)
    for o in SCENARIO["obstacles"]:
        p = o["params"]
        paths.add_patch(plt.Circle((p["cx"], p["cy"]), p["r"], color="grey", alpha=0.5))
    paths.set_aspect("equal")
    paths.set_title("paths")
    paths.legend()
    errors.set_xlabel("t (s)")
    errors.set_title("largest formation error (m)")
    errors.legend()
    fig.tight_layout()
    fig.savefig(figure, dpi=120)


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "compare.png")
