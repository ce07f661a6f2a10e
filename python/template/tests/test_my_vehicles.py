"""The template's module runs its own vehicle."""

import my_vehicles


def hovercraft(name: str, x0: list[float]) -> dict[str, object]:
    return {"name": name, "model": "hovercraft", "x0": x0, "phi": 0.5}


SCENARIO = {
    "name": "two hovercraft",
    "delta": 0.1,
    "steps": 150,
    "controller": {"tp": 6, "gamma": 0.5, "lambda": 0.9},
    "defaults": {
        "params": {"drag": 0.2},
        "state_min": [-10.0, -10.0, -1.0, -1.0],
        "state_max": [10.0, 10.0, 1.0, 1.0],
        "input_min": [-0.5, -0.5],
        "input_max": [0.5, 0.5],
        "k": [[1.0, 0.0, 1.5, 0.0], [0.0, 1.0, 0.0, 1.5]],
    },
    "agents": [hovercraft("a", [-3.0, 0.4, 0.0, 0.0]), hovercraft("b", [-3.0, -0.6, 0.0, 0.0])],
    "leaders": [{"name": "goal", "state": [3.0, 0.5, 0.0, 0.0]}],
    "edges": [
        {"from": "goal", "to": "a", "offset": [0.0, 0.0, 0.0, 0.0]},
        {"from": "a", "to": "b", "offset": [0.0, -1.0, 0.0, 0.0]},
    ],
    "obstacles": [{"name": "rock", "barrier": "disk", "params": {"cx": 0.0, "cy": -1.2, "r": 0.4}}],
}


def test_the_hovercraft_is_in_the_catalogue() -> None:
    assert "hovercraft" in my_vehicles.describe_models()
    assert "paper_vehicle" in my_vehicles.describe_models()


def test_two_hovercraft_pass_the_rock_into_formation() -> None:
    problem = my_vehicles.build(SCENARIO)
    assert problem.models == [("a", "hovercraft"), ("b", "hovercraft")]
    run = my_vehicles.run(problem)
    metrics = run.metrics
    assert metrics["status"] == "solved" and metrics["fallbacks"] == 0
    assert metrics["min_d"] >= 0.0
    assert metrics["converged_step"] is not None
    assert run.state_names["a"] == ["px", "py", "vx", "vy"]
    assert abs(run.states["b"][-1, 1] - (-0.5)) < 0.05
