"""Distributed safety-critical MPC (DHCBF + DCLF) for multi-agent formation
control: dsmpc's Rust API from Python (docs/guide/python.md)."""

import os
from collections.abc import Mapping, Sequence
from typing import Any, Optional, TypedDict, Union, Unpack, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "ScenarioError",
    "Problem",
    "Run",
    "Controller",
    "load",
    "parse",
    "build",
    "run",
    "controllers",
    "describe_models",
]

__version__: str

_Path = Union[str, os.PathLike[str]]
_Array = npt.NDArray[np.float64]

class ScenarioError(ValueError):
    """A rejected scenario, with the command line's message; its attributes
    `file`, `line` (0: none), `field` and `message` say where and what."""

    file: str
    line: int
    field: str
    message: str

@final
class Problem:
    """A validated multi-agent problem: agents, leaders, edges, obstacles and
    tuning, as a scenario file describes it."""

    @property
    def name(self) -> str:
        """The scenario's name."""
    @property
    def delta(self) -> float:
        """The sampling time delta (s)."""
    @property
    def steps(self) -> int:
        """The number of steps a run takes."""
    @property
    def tp(self) -> int:
        """The prediction horizon Tp."""
    @property
    def gamma(self) -> float:
        """The compatibility gain gamma."""
    @property
    def agents(self) -> list[str]:
        """The agents' names, in the problem's order."""
    @property
    def models(self) -> list[tuple[str, str]]:
        """Each agent's model, by name."""
    @property
    def initial_states(self) -> dict[str, _Array]:
        """Each agent's initial state x(0), by name."""
    @property
    def params(self) -> dict[str, dict[str, float]]:
        """Each agent's model parameters, by agent and parameter name."""
    def describe(self) -> str:
        """What the problem describes (`dsmpc check`)."""
    def unviable_starts(self, backup_steps: int = ...) -> list[str]:
        """What a start already breaks under the backup brake (empty: every
        start is viable)."""

@final
class Run:
    """A finished run: the records of every step, the metrics and the
    command line's files. Each array property builds new arrays on access."""

    @property
    def controller(self) -> str:
        """The controller's name."""
    @property
    def problem(self) -> Problem:
        """The problem as run (with `tp`, `gamma` and `steps` overridden)."""
    @property
    def agents(self) -> list[str]:
        """The agents' names, in the problem's order."""
    @property
    def time(self) -> _Array:
        """t * delta for every state recorded, shape (steps + 1,)."""
    @property
    def states(self) -> dict[str, _Array]:
        """Each agent's states x(t), t = 0..=steps: shape (steps + 1, nx):
        what happened, in a plant that is not the model too."""
    @property
    def measured(self) -> dict[str, _Array]:
        """Each agent's states as its controller measured them, t =
        0..=steps: shape (steps + 1, nx); `states` where the plant is the
        model."""
    @property
    def inputs(self) -> dict[str, _Array]:
        """Each agent's applied inputs u(t), t = 0..steps: shape (steps, nu)."""
    @property
    def state_names(self) -> dict[str, list[str]]:
        """Each agent's state names, the columns of `states`."""
    @property
    def input_names(self) -> dict[str, list[str]]:
        """Each agent's input names, the columns of `inputs`."""
    @property
    def psi(self) -> dict[str, dict[str, _Array]]:
        """psi_0..psi_m of each agent's barriers: per agent a dict from the
        obstacle's name (`agent <name>` for a neighbour's avoidance barrier)
        to shape (steps, m + 1)."""
    @property
    def predictions(self) -> dict[str, _Array]:
        """Each agent's predicted positions p(k|t), k = 0..=tp, at every step:
        shape (steps, tp + 1, position dimension)."""
    @property
    def metrics(self) -> dict[str, Any]:
        """The metrics, as `metrics.json` holds them."""
    @property
    def summary(self) -> str:
        """The one-line summary `dsmpc run` prints."""
    def write(self, out: _Path) -> None:
        """Writes metrics.json, trajectory.csv, run.svg and replay.html into
        the directory `out`, as `dsmpc run --out` does."""
    def write_metrics(self, path: _Path) -> None:
        """Writes metrics.json."""
    def write_trajectory(self, path: _Path) -> None:
        """Writes trajectory.csv."""
    def write_figure(self, path: _Path, title: Optional[str] = None) -> None:
        """Writes the run's figure (SVG)."""
    def write_replay(self, path: _Path) -> None:
        """Writes the replay page (one self-contained HTML file)."""

def load(path: _Path) -> Problem:
    """Reads and validates a scenario file (TOML), as `dsmpc run` does."""

def parse(text: str, file: str = "<string>") -> Problem:
    """Parses and validates scenario text; `file` names it in errors."""

def build(scenario: dict[str, Any], name: str = "<dict>") -> Problem:
    """Validates a scenario given as a dict of a scenario file's shape."""

class _Settings(TypedDict, total=False):
    """The keywords of `run` and `Controller`: `dsmpc run`'s options, `-`
    spelled `_` (docs/reference/commands.md). A flag is True or False;
    None leaves an option at its default."""

    tp: Optional[int]
    gamma: Optional[float]
    steps: Optional[int]
    on_infeasible: str
    rti: bool
    fast: bool
    tolerance: Optional[float]
    kkt_tolerance: Optional[float]
    compute_deadline_ms: Optional[float]
    no_refinement: bool
    no_curvature: bool
    no_equilibration: bool
    no_screening: bool
    relax_decay: bool
    lookahead: int
    backup_steps: int
    terminal_cost: str
    no_deadlock_resolution: bool
    initial_estimate: str
    neighbours_only: bool

def run(problem: Problem, controller: str = "dsmpc", **settings: Unpack[_Settings]) -> Run:
    """Runs `controller` on `problem` with the options of `dsmpc run`.

    Ctrl-C stops the run within a step and raises `KeyboardInterrupt`, whose
    `run` attribute holds the steps taken (its status `interrupted`)."""

@final
class Controller:
    """A method (DSMPC or a baseline) stepped with the agents' states as
    measured: `step` takes x(t) of every agent and gives u(t)."""

    def __new__(cls, problem: Problem, controller: str = "dsmpc", **settings: Unpack[_Settings]) -> Controller: ...
    @property
    def controller(self) -> str: ...
    @property
    def agents(self) -> list[str]: ...
    @property
    def steps(self) -> int:
        """The steps taken so far."""
    def step(self, states: Mapping[str, Union[Sequence[float], _Array]]) -> dict[str, _Array]:
        """Every agent's input u(t) from its state x(t) as measured (agent
        name to state); `ValueError` naming the agent for a bad state."""
    @property
    def step_seconds(self) -> float:
        """The wall time of the last step in Rust (s), without Python's part."""
    @property
    def plans(self) -> dict[str, _Array]:
        """Each agent's predicted states at the last step, (tp + 1, nx)."""
    @property
    def status(self) -> dict[str, Optional[str]]:
        """How each agent's program ended at the last step."""
    @property
    def fell_back(self) -> dict[str, bool]:
        """Whether each agent fell back at the last step."""
    @property
    def run(self) -> Run:
        """The records of every step whose next states were given."""
    def reset(self) -> None:
        """Starts again from the problem's initial states."""

def controllers() -> list[str]:
    """The controllers `run` takes, by name."""

def describe_models() -> str:
    """Every model scenarios can name, with its barriers and formation
    Lyapunov function (`dsmpc models`)."""
