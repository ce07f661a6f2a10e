"""A plant of one's own in the loop: DSMPC stepped with states from numpy.

The paper's vehicles (position p, velocity v, acceleration command u:
p+ = p + delta v, v+ = v + delta (a v^3 + u)) written in numpy, and
`dsmpc.Controller` stepped with their states. With the model's own
parameters (`nominal`) the loop gives the trajectory of `dsmpc run`. With
`--world` the plant is not the model: its drag is 10 % off, its input gains
are 0.9 and 1.1, and each acceleration reaches the wheels through a
first-order lag of 0.1 s.

    python python/examples/numpy_plant.py scenarios/paper-3v-b.toml [--world]

Prints the closest approach to the obstacle and the formation's last
positions.
"""

import argparse
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

import dsmpc

Array = npt.NDArray[np.float64]


@dataclass
class PaperVehicle:
    """One vehicle of the paper: drag `a`, sampling time `delta`; `gains`
    scale the inputs it receives and `lag` (s) delays them first-order."""

    a: float
    delta: float
    gains: Array = field(default_factory=lambda: np.ones(2))
    lag: float = 0.0
    applied: Array = field(default_factory=lambda: np.zeros(2))

    def step(self, x: Array, u: Array) -> Array:
        commanded = self.gains * u
        if self.lag > 0.0:
            self.applied = self.applied + self.delta / (self.lag + self.delta) * (commanded - self.applied)
        else:
            self.applied = commanded
        p, v = x[:2], x[2:]
        return np.concatenate([p + self.delta * v, v + self.delta * (self.a * v**3 + self.applied)])


def plants(problem: dsmpc.Problem, world: bool) -> dict[str, PaperVehicle]:
    """Every agent's plant: its model's own parameters, or (`world`) the
    drag 10 % off, input gains 0.9 and 1.1 and a lag of 0.1 s."""
    made = {}
    for name, params in problem.params.items():
        if world:
            made[name] = PaperVehicle(1.1 * params["a"], params["delta"], np.array([0.9, 1.1]), 0.1)
        else:
            made[name] = PaperVehicle(params["a"], params["delta"])
    return made


def close_loop(problem: dsmpc.Problem, world: bool = False, steps: int | None = None) -> dsmpc.Run:
    """The controller stepped with the plants' states for the problem's
    steps; the record of the run."""
    controller = dsmpc.Controller(problem)
    vehicles = plants(problem, world)
    states = problem.initial_states
    for _ in range(problem.steps if steps is None else steps):
        inputs = controller.step(states)
        states = {name: vehicles[name].step(x, inputs[name]) for name, x in states.items()}
    controller.step(states)  # records where the last step led
    return controller.run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--world", action="store_true", help="a plant that is not the model")
    args = parser.parse_args()
    run = close_loop(dsmpc.load(args.scenario), args.world)
    print(run.summary)
    for name, x in run.states.items():
        print(f"{name}: ends at ({x[-1, 0]:.3f}, {x[-1, 1]:.3f})")


if __name__ == "__main__":
    main()
