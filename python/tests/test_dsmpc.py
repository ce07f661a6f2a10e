"""The Python package against the command line: the same problems, the same
numbers, the same messages."""

import csv
import importlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import dsmpc

WALL_TIMES = {"act_mean_s", "act_std_s"}


def test_paper_3v_gives_the_command_lines_records(root: Path, dsmpc_bin: str, tmp_path: Path) -> None:
    scenario = root / "scenarios" / "paper-3v.toml"
    cli, py = tmp_path / "cli", tmp_path / "py"
    subprocess.run([dsmpc_bin, "run", str(scenario), "--out", str(cli)], check=True, capture_output=True)
    dsmpc.run(dsmpc.load(scenario)).write(py)

    assert (py / "trajectory.csv").read_bytes() == (cli / "trajectory.csv").read_bytes()
    ours, theirs = (json.loads((d / "metrics.json").read_text()) for d in (py, cli))
    assert ours.keys() == theirs.keys()
    assert {k: v for k, v in ours.items() if k not in WALL_TIMES} == {
        k: v for k, v in theirs.items() if k not in WALL_TIMES
    }
    assert all((py / f).stat().st_size > 0 for f in ("run.svg", "replay.html"))


def test_arrays_have_the_runs_shapes_names_and_values(root: Path) -> None:
    problem = dsmpc.load(root / "scenarios" / "paper-3v.toml")
    run = dsmpc.run(problem, steps=40)
    steps, tp = 40, problem.tp
    assert run.agents == ["1", "2", "3"] == problem.agents
    assert run.problem.steps == steps and problem.steps == 300
    assert run.time.shape == (steps + 1,) and run.time[1] == pytest.approx(problem.delta)
    for agent in run.agents:
        assert run.state_names[agent] == ["px", "py", "vx", "vy"]
        assert run.input_names[agent] == ["ux", "uy"]
        assert run.states[agent].shape == (steps + 1, 4)
        assert run.inputs[agent].shape == (steps, 2)
        assert run.predictions[agent].shape == (steps, tp + 1, 2)
        assert list(run.psi[agent]) == ["obstacle"]
        assert run.psi[agent]["obstacle"].shape[1] == 3  # psi_0..psi_2: relative degree 2
    # The first predicted position is where the agent is.
    np.testing.assert_array_equal(run.predictions["2"][:, 0, :], run.states["2"][:-1, :2])
    assert run.states["1"][0].tolist() == [-3.5, -2.0, 0.0, 0.0]
    metrics = run.metrics
    assert metrics["steps"] == steps and metrics["controller"] == "dsmpc" and metrics["status"] == "solved"
    assert run.summary.startswith("dsmpc tp=5")

    # The arrays are the values of trajectory.csv.
    written = Path(run.problem.name + "-trajectory.csv")
    try:
        run.write_trajectory(written)
        rows = [r for r in csv.DictReader(written.open()) if r["agent"] == "3"]
    finally:
        written.unlink(missing_ok=True)
    assert len(rows) == steps + 1
    assert [float(r["vx"]) for r in rows] == run.states["3"][:, 2].tolist()
    assert [float(r["uy"]) for r in rows[:-1]] == run.inputs["3"][:, 1].tolist()
    assert [float(r["obstacle_psi1"]) for r in rows[:-1]] == run.psi["3"]["obstacle"][:steps, 1].tolist()


def test_a_dict_of_the_files_shape_is_the_same_problem(root: Path) -> None:
    path = root / "scenarios" / "paper-3v.toml"
    with path.open("rb") as f:
        scenario = tomllib.load(f)
    scenario["agents"][0]["x0"] = np.array(scenario["agents"][0]["x0"])  # numpy arrays where lists go
    from_dict = dsmpc.run(dsmpc.build(scenario), steps=30)
    from_file = dsmpc.run(dsmpc.load(path), steps=30)
    for agent in from_file.agents:
        np.testing.assert_array_equal(from_dict.states[agent], from_file.states[agent])


def test_a_plant_in_the_dict_runs_in_a_world_measured_with_its_noise(root: Path) -> None:
    with (root / "scenarios" / "paper-3v-b.toml").open("rb") as f:
        scenario = tomllib.load(f)
    nominal = dsmpc.run(dsmpc.build(scenario), steps=40)
    scenario["defaults"]["plant"] = {"noise": [0.01, 0.01, 0.0, 0.0], "input_gain": [0.9, 1.1], "seed": 3}
    world = dsmpc.run(dsmpc.build(scenario), steps=40)
    for agent in world.agents:
        np.testing.assert_array_equal(nominal.measured[agent], nominal.states[agent])
        noise = world.measured[agent] - world.states[agent]
        assert 0 < np.abs(noise[:, :2]).max() <= 0.01
        assert not np.any(noise[:, 2:])
    assert world.metrics["max_prediction_error"] > 1e-3


def test_a_bad_scenario_raises_the_command_lines_message(root: Path, dsmpc_bin: str) -> None:
    bad = root / "tests" / "scenarios" / "bad" / "agent-inside-obstacle.toml"
    cli = subprocess.run([dsmpc_bin, "check", str(bad)], capture_output=True, text=True)
    assert cli.returncode != 0
    with pytest.raises(dsmpc.ScenarioError) as raised:
        dsmpc.load(bad)
    assert cli.stderr.strip() == f"error: {raised.value}"
    e = raised.value
    assert (e.file, e.line, e.field) == (str(bad), 43, "agent `3`, field `x0`")
    assert e.message.startswith("starts inside obstacle `obstacle`")
    assert isinstance(e, ValueError)


def test_a_bad_dict_names_the_agent_and_field(root: Path) -> None:
    with (root / "scenarios" / "paper-3v.toml").open("rb") as f:
        scenario = tomllib.load(f)
    scenario["agents"][1]["x0"] = [0.0, 1.0]
    with pytest.raises(dsmpc.ScenarioError) as raised:
        dsmpc.build(scenario, name="mine")
    assert raised.value.line == 0 and raised.value.field == "agent `2`, field `x0`"
    assert str(raised.value).startswith("mine: agent `2`, field `x0`: expected 4 values")
    scenario["agents"][1]["x0"] = [0.0, 1.0, object(), 0.0]
    with pytest.raises(TypeError, match=r"scenario\.agents\[1\]\.x0\[2\]"):
        dsmpc.build(scenario)


def test_bad_options_raise_with_what_is_wrong(root: Path) -> None:
    problem = dsmpc.load(root / "scenarios" / "paper-3v.toml")
    with pytest.raises(ValueError, match="unknown controller `mpc` \\(controllers: dsmpc, mpc-dc"):
        dsmpc.run(problem, "mpc")
    with pytest.raises(ValueError, match="--tp/--gamma"):
        dsmpc.run(problem, tp=0)
    with pytest.raises(ValueError, match="terminal_cost: unknown value `paper` \\(lqr, formation\\)"):
        dsmpc.run(problem, terminal_cost="paper")
    with pytest.raises(ValueError, match="steps: `-1`: invalid digit found in string"):
        dsmpc.run(problem, steps=-1)
    with pytest.raises(ValueError, match="unknown setting `tolerence`"):
        dsmpc.run(problem, tolerence=1e-6)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="unknown setting `help`"):
        dsmpc.run(problem, help=True)  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="setting `rti`: True or False, not 1"):
        dsmpc.run(problem, rti=1)  # type: ignore[arg-type]


def test_every_controller_runs(root: Path) -> None:
    problem = dsmpc.load(root / "scenarios" / "paper-3v.toml")
    for controller in dsmpc.controllers():
        run = dsmpc.run(problem, controller, steps=5, on_infeasible="stop")
        steps = run.metrics["steps"]  # CLF-CBF stops at once on paper-3v, as in Table 1
        assert run.controller == controller and steps <= 5
        assert run.states["1"].shape == (steps + 1, 4) and run.inputs["1"].shape == (steps, 2)


def test_the_gil_is_released_while_a_run_runs(root: Path) -> None:
    problem = dsmpc.load(root / "scenarios" / "paper-3v.toml")
    started = time.perf_counter()
    worker = threading.Thread(target=dsmpc.run, args=(problem,), kwargs={"steps": 150})
    worker.start()
    ticks = 0
    while worker.is_alive():
        ticks += 1
        time.sleep(0.001)
    elapsed = time.perf_counter() - started
    # Holding the GIL, the run would have let this loop tick at most a few times.
    assert elapsed > 0.05 and ticks > 20


def test_ctrl_c_stops_a_run_within_a_step_and_keeps_its_steps(root: Path) -> None:
    problem = dsmpc.load(root / "scenarios" / "paper-3v-b.toml")
    sent: list[float] = []

    def interrupt() -> None:
        time.sleep(1.0)
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    threading.Thread(target=interrupt).start()
    with pytest.raises(KeyboardInterrupt) as caught:
        dsmpc.run(problem, steps=10**6)
    # Within one step or 1 s, whichever is later.
    assert time.perf_counter() - sent[0] < 1.0
    run: dsmpc.Run = getattr(caught.value, "run")
    steps = run.metrics["steps"]
    assert run.metrics["status"] == "interrupted" and 0 < steps < 10**6
    assert run.states["1"].shape == (steps + 1, 4)
    assert "interrupted before step" in run.summary


NOTEBOOK = Path("python") / "examples" / "tour.ipynb"


def test_the_notebook_runs(root: Path) -> None:
    nbformat = importlib.import_module("nbformat")
    nbclient = importlib.import_module("nbclient")
    notebook = nbformat.read(root / NOTEBOOK, as_version=4)
    os.environ["DSMPC_ROOT"] = str(root)
    nbclient.NotebookClient(notebook, timeout=300, kernel_name="python3", resources={"metadata": {"path": str(root)}}).execute()
    outputs = [o for c in notebook.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert any(o.output_type == "display_data" and "image/png" in o.data for o in outputs), "no figure drawn"


def test_the_notebook_is_kept_without_outputs(root: Path) -> None:
    notebook = json.loads((root / NOTEBOOK).read_text())
    cells = [c for c in notebook["cells"] if c["cell_type"] == "code"]
    assert cells and all(c["outputs"] == [] and c["execution_count"] is None for c in cells), (
        f"{NOTEBOOK}: strip its outputs before committing (jupyter nbconvert --clear-output --inplace)"
    )


def test_figures_and_replay_are_written(root: Path, tmp_path: Path) -> None:
    run = dsmpc.run(dsmpc.load(root / "scenarios" / "crossing.toml"), steps=20)
    run.write_figure(tmp_path / "f.svg", title="crossing")
    run.write_replay(tmp_path / "r.html")
    run.write_metrics(tmp_path / "m.json")
    assert (tmp_path / "f.svg").read_text().startswith("<svg")
    assert "crossing" in (tmp_path / "r.html").read_text()
    assert json.loads((tmp_path / "m.json").read_text()) == run.metrics
    with pytest.raises(OSError, match="no-such-dir"):
        run.write_metrics(tmp_path / "no-such-dir" / "m.json")
    # Agents of two models: each its own state names.
    assert run.state_names["north"] == ["px", "py"] and run.state_names["east"] == ["px", "py", "vx", "vy"]


def test_models_are_listed_as_the_command_line_lists_them(dsmpc_bin: str) -> None:
    cli = subprocess.run([dsmpc_bin, "models"], capture_output=True, text=True, check=True)
    assert dsmpc.describe_models() == cli.stdout


def test_the_readmes_python_block_runs_as_it_stands(root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    readme = (root / "README.md").read_text()
    block = readme.split("```python\n", 1)[1].split("```", 1)[0]
    (tmp_path / "scenarios").symlink_to(root / "scenarios")
    monkeypatch.chdir(tmp_path)
    exec(compile(block, "README.md", "exec"), {})
    assert (tmp_path / "paper-3v-py" / "trajectory.csv").is_file()


def cli_states(dsmpc_bin: str, scenario: Path, out: Path) -> dict[str, list[list[float]]]:
    """Each agent's states x(0..=steps) from `dsmpc run`'s trajectory.csv."""
    subprocess.run([dsmpc_bin, "run", str(scenario), "--out", str(out)], check=True, capture_output=True)
    lines = (out / "trajectory.csv").read_text().splitlines()
    columns = lines[0].split(",")
    states: dict[str, list[list[float]]] = {}
    for line in lines[1:]:
        cells = line.split(",")
        states.setdefault(cells[1], []).append([float(c) for c in cells[2:6]])
    assert columns[2:6] == ["px", "py", "vx", "vy"]
    return states


def test_a_numpy_plant_in_the_loop_gives_the_command_lines_trajectory(
    root: Path, dsmpc_bin: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.syspath_prepend(str(root / "python" / "examples"))
    numpy_plant = importlib.import_module("numpy_plant")

    scenario = root / "scenarios" / "paper-3v-b.toml"
    looped = numpy_plant.close_loop(dsmpc.load(scenario))
    cli = cli_states(dsmpc_bin, scenario, tmp_path / "cli")
    assert looped.metrics["steps"] == 300
    for name, x in looped.states.items():
        assert x.shape == (301, 4)
        assert np.abs(x - np.array(cli[name])).max() < 1e-9, name
    # A plant that is not the model: the loop goes on, every agent clear of the obstacle.
    world = numpy_plant.close_loop(dsmpc.load(scenario), world=True)
    assert world.metrics["steps"] == 300 and world.metrics["min_d"] >= -0.01


def test_a_stepped_controller_says_what_is_wrong_with_a_state(root: Path) -> None:
    problem = dsmpc.load(root / "scenarios" / "paper-3v.toml")
    controller = dsmpc.Controller(problem, rti=True)
    good = {name: x.tolist() for name, x in problem.initial_states.items()}
    with pytest.raises(ValueError, match="agent `3`: no state given"):
        controller.step({"1": good["1"], "2": good["2"]})
    with pytest.raises(ValueError, match="no agent `4` in the problem"):
        controller.step({**good, "4": [0.0] * 4})
    with pytest.raises(ValueError, match="agent `2`: a state of 3 values, its model has 4"):
        controller.step({**good, "2": [0.0, 0.0, 0.0]})
    with pytest.raises(ValueError, match="agent `1`: state `vx` is NaN"):
        controller.step({**good, "1": [-3.5, -2.0, float("nan"), 0.0]})
    assert controller.steps == 0 and controller.status == {"1": None, "2": None, "3": None}
    inputs = controller.step(good)
    assert set(inputs) == {"1", "2", "3"} and inputs["1"].shape == (2,)
    assert controller.plans["1"].shape == (problem.tp + 1, 4) and controller.status["1"] == "solved"
    assert controller.fell_back == {"1": False, "2": False, "3": False}
    with pytest.raises(ValueError, match="agent `3`: state `px` is inf"):
        controller.step({**good, "3": [float("inf"), 0.0, 0.0, 0.0]})
    assert controller.steps == 1 and controller.run.metrics["steps"] == 0  # nothing lost, nothing half-recorded
    controller.step(good)
    assert controller.steps == 2 and controller.run.metrics["steps"] == 1
    controller.reset()
    assert controller.steps == 0


def test_past_the_deadline_every_agent_falls_back_and_goes_on(root: Path) -> None:
    problem = dsmpc.load(root / "scenarios" / "paper-3v-b.toml")
    controller = dsmpc.Controller(problem, compute_deadline_ms=0)
    inputs = controller.step(problem.initial_states)
    assert controller.fell_back == {"1": True, "2": True, "3": True}
    assert controller.status["1"] == "solver failure: the step's compute deadline passed before a convex solve finished"
    assert all(np.isfinite(u).all() for u in inputs.values())
    with pytest.raises(ValueError, match="--compute-deadline-ms: -1: must be a time in ms, 0 or more"):
        dsmpc.Controller(problem, compute_deadline_ms=-1)


def test_the_comparison_example_runs(root: Path, tmp_path: Path) -> None:
    example = root / "python" / "examples" / "compare_controllers.py"
    done = subprocess.run([sys.executable, str(example), str(tmp_path / "c.png")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert [line.split()[:2] for line in done.stdout.splitlines()] == [["dsmpc", "solved"], ["mpc-dc", "solved"]]
    assert (tmp_path / "c.png").stat().st_size > 10_000
