//! Every rejection of `ProblemBuilder::build`, with its exact message: a
//! valid problem (two paper vehicles behind a leader, one obstacle,
//! inter-agent avoidance) changed in one place at a time.

use dsmpc::models::{barriers, formation, paper_vehicle};
use dsmpc::nalgebra::DMatrix;
use dsmpc::{AgentBuilder, Phi, PlantBuilder, Problem, ProblemBuilder, Reference, Tuning, WeightInput};

/// A model without declared position states.
#[dsmpc::model]
pub mod blind {
    pub struct State {
        pub px: f64,
        pub py: f64,
    }
    pub struct Input {
        pub ux: f64,
        pub uy: f64,
    }
    pub fn step(x: &State, u: &Input) -> State {
        State {
            px: x.px + 0.1 * u.ux,
            py: x.py + 0.1 * u.uy,
        }
    }
}

/// An inter-agent barrier of the paper vehicle with a third, spare parameter.
#[dsmpc::barrier(model = dsmpc::models::paper_vehicle, between_agents(other = [qx, qy], distance = d))]
pub mod spare {
    use dsmpc::models::paper_vehicle::State;
    pub struct Params {
        pub qx: f64,
        pub qy: f64,
        pub d: f64,
        pub extra: f64,
    }
    pub fn h(x: &State, q: &Params) -> f64 {
        (x.px - q.qx).powi(2) + (x.py - q.qy).powi(2) - q.d * q.d + 0.0 * q.extra
    }
}

/// A paper-vehicle barrier with no role.
#[dsmpc::barrier(model = dsmpc::models::paper_vehicle)]
pub mod speed_limit {
    use dsmpc::models::paper_vehicle::State;
    pub fn h(x: &State) -> f64 {
        4.0 - x.vx * x.vx - x.vy * x.vy
    }
}

/// A double integrator that declares its velocity as its position.
#[dsmpc::model(position = [vx, vy])]
pub mod flipped {
    pub struct State {
        pub px: f64,
        pub py: f64,
        pub vx: f64,
        pub vy: f64,
    }
    pub struct Input {
        pub ax: f64,
        pub ay: f64,
    }
    pub fn step(x: &State, u: &Input) -> State {
        State {
            vx: x.vx + 0.1 * u.ax,
            vy: x.vy + 0.1 * u.ay,
            px: x.px + 0.1 * x.vx,
            py: x.py + 0.1 * x.vy,
        }
    }
}

#[dsmpc::barrier(model = flipped, between_agents(other = [qx, qy], distance = d))]
pub mod flipped_apart {
    use super::flipped::State;
    pub struct Params {
        pub qx: f64,
        pub qy: f64,
        pub d: f64,
    }
    pub fn h(x: &State, q: &Params) -> f64 {
        (x.vx - q.qx).powi(2) + (x.vy - q.qy).powi(2) - q.d * q.d
    }
}

#[dsmpc::lyapunov(model = flipped)]
pub mod flipped_formation {
    use super::flipped::State;
    pub fn v(y: &State) -> f64 {
        y.px * y.px + y.py * y.py + y.vx * y.vx + y.vy * y.vy
    }
}

/// Agent 2 as a `flipped` vehicle at the same place, avoiding no obstacle.
fn flipped_second(b: &mut ProblemBuilder) {
    b.agents[1] = AgentBuilder::new("2", &flipped::Model)
        .x0(&[-3.0, -3.5, 0.0, 0.0])
        .state_bounds(&[-5.0, -5.0, -2.0, -2.0], &[5.0, 5.0, 2.0, 2.0])
        .input_bounds(&[-0.5, -0.5], &[0.5, 0.5])
        .gain(DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 1.5, 0.0, 0.0, 1.0, 0.0, 1.5]))
        .lyapunov(&flipped_formation::Lyapunov, &[])
        .avoid(&[]);
    b.avoidance.as_mut().unwrap().barriers.push(&flipped_apart::Barrier);
}

fn vehicle(name: &str, x0: [f64; 4]) -> AgentBuilder {
    AgentBuilder::new(name, &paper_vehicle::Model)
        .params(&[("a", -3.0)])
        .x0(&x0)
        .state_bounds(&[-5.0, -5.0, -2.0, -2.0], &[5.0, 5.0, 2.0, 2.0])
        .input_bounds(&[-0.5, -0.5], &[0.5, 0.5])
        .gain(DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 1.5, 0.0, 0.0, 1.0, 0.0, 1.5]))
        .lyapunov(&formation::paper_vehicle::Lyapunov, &[])
        .phi(Phi::Same(0.5))
}

fn valid() -> ProblemBuilder {
    let tuning = Tuning {
        tp: 5,
        gamma: 0.1,
        lambda: 0.9,
    };
    Problem::builder("two", 0.1, 50, tuning)
        .agent(vehicle("1", [-3.5, -2.0, 0.0, 0.0]))
        .agent(vehicle("2", [-3.0, -3.5, 0.0, 0.0]))
        .leader("L", Reference::Constant(vec![0.0; 4]))
        .edge("L", "1", &[0.0; 4])
        .edge("1", "2", &[0.0, -0.5, 0.0, 0.0])
        .obstacle(
            "rock",
            &barriers::paper_vehicle::circle::Barrier,
            &[("cx", 0.0), ("cy", -0.4), ("r", 0.5)],
        )
        .avoidance(0.3, 0.5, &[&barriers::paper_vehicle::agent_distance::Barrier])
}

type Change = fn(&mut ProblemBuilder);

/// (change, exact message).
const CASES: &[(Change, &str)] = &[
    (|b| b.delta = 0.0, "delta: the sampling time must be positive, found 0"),
    (|b| b.delta = f64::NAN, "delta: the sampling time must be positive, found NaN"),
    (|b| b.steps = 0, "steps: must be at least 1, found 0"),
    (|b| b.tuning.tp = 0, "controller.tp: the horizon must be at least 1, found 0"),
    (|b| b.tuning.gamma = 1.0, "controller.gamma: must be in [0, 1), found 1"),
    (|b| b.tuning.lambda = 0.0, "controller.lambda: must be in (0, 1], found 0"),
    (
        |b| b.tuning.tp = 1,
        "avoidance: the inter-agent guard of model `paper_vehicle` constrains stage 2 of the horizon, but tp is 1: use tp >= 2",
    ),
    (|b| b.agents.clear(), "agents: a problem needs at least one agent"),
    (|b| b.agents[1].name = "1".into(), "agent `1`, field `name`: duplicate name `1`"),
    (
        |b| b.agents[0] = AgentBuilder::new("1", &blind::Model),
        "agent `1`, field `model`: model `blind` declares no position states, which obstacles, metrics and figures need: write `#[dsmpc::model(position = [..])]` with its 2 or 3 position states",
    ),
    (
        |b| b.agents[0].params.push(("b".into(), 1.0)),
        "agent `1`, field `params`: unknown parameter `b` of model `paper_vehicle` (parameters: delta, a)",
    ),
    (
        |b| b.agents[0].params.clear(),
        "agent `1`, field `params`: missing parameter `a` of model `paper_vehicle`",
    ),
    (
        |b| b.agents[0].params = vec![("a".into(), f64::INFINITY)],
        "agent `1`, field `params`: `a` must be finite, found inf",
    ),
    (
        |b| b.agents[0].params.push(("delta".into(), 0.2)),
        "agent `1`, field `params`: `delta = 0.2` differs from the scenario's sampling time 0.1",
    ),
    (|b| b.agents[0].x0 = None, "agent `1`, field `x0`: every agent needs its initial state `x0`"),
    (
        |b| b.agents[0].x0 = Some(vec![0.0; 3]),
        "agent `1`, field `x0`: expected 4 values (px, py, vx, vy), found 3",
    ),
    (
        |b| b.agents[0].x0 = Some(vec![-3.5, f64::INFINITY, 0.0, 0.0]),
        "agent `1`, field `x0`: value 2 (py) must be finite, found inf",
    ),
    (
        |b| b.agents[0].state_min = None,
        "agent `1`, field `state_min`: missing: every agent needs state and input bounds",
    ),
    (
        |b| b.agents[0].input_max = None,
        "agent `1`, field `input_max`: missing: every agent needs state and input bounds",
    ),
    (
        |b| b.agents[0].state_max = Some(vec![5.0, f64::NAN, 2.0, 2.0]),
        "agent `1`, field `state_max`: value 2 (py) must be a number (or inf: no bound), found NaN",
    ),
    (
        |b| b.agents[0].input_min = Some(vec![f64::NEG_INFINITY, -0.5]),
        "agent `1`, field `input_min`: value 1 (ux) must be finite, found -inf",
    ),
    (
        |b| b.agents[0].input_min = Some(vec![0.5, -0.5]),
        "agent `1`, field `input_min`: lower bound of `ux` (0.5) is not below its upper bound (0.5)",
    ),
    (
        |b| b.agents[0].state_min = Some(vec![-5.0, -5.0, 2.0, -2.0]),
        "agent `1`, field `state_min`: lower bound of `vx` (2) is not below its upper bound (2)",
    ),
    (
        |b| b.agents[0].x0 = Some(vec![-3.5, -2.0, 2.5, 0.0]),
        "agent `1`, field `x0`: starts outside the state bounds: vx = 2.5 not in [-2, 2]",
    ),
    (
        |b| b.agents[0].q = Some(WeightInput::Diagonal(vec![1.0, 1.0, 0.0, 1.0])),
        "agent `1`, field `q`: must be positive definite",
    ),
    (
        |b| b.agents[0].r = Some(WeightInput::Diagonal(vec![1.0])),
        "agent `1`, field `r`: expected 2 values (ux, uy), found 1",
    ),
    (
        |b| b.agents[0].r = Some(WeightInput::Full(DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.0, 1.0]))),
        "agent `1`, field `r`: must be symmetric",
    ),
    (
        |b| b.agents[0].q = Some(WeightInput::Full(DMatrix::identity(3, 3))),
        "agent `1`, field `q`: expected a 4 x 4 matrix, found 3 x 3",
    ),
    (|b| b.agents[0].k = None, "agent `1`, field `k`: missing consensus gain `k` (nu x nx)"),
    (
        |b| b.agents[0].k = Some(DMatrix::zeros(2, 3)),
        "agent `1`, field `k`: expected a 2 x 4 matrix, found 2 x 3",
    ),
    (
        |b| b.agents[0].k = Some(DMatrix::from_element(2, 4, f64::NAN)),
        "agent `1`, field `k`: every entry must be finite",
    ),
    (
        |b| b.agents[0].lyapunov = None,
        "agent `1`, field `lyapunov`: model `paper_vehicle` has no formation Lyapunov function",
    ),
    (
        |b| b.agents[0].lyapunov = Some((&formation::double_integrator::Lyapunov, Vec::new())),
        "agent `1`, field `lyapunov`: Lyapunov function `double_integrator` is declared for model `double_integrator`, not `paper_vehicle`",
    ),
    (
        |b| b.agents[0].lyapunov = Some((&formation::paper_vehicle::Lyapunov, vec![("w".into(), 1.0)])),
        "agent `1`, field `lyapunov`: unknown parameter `w` of Lyapunov function `paper_vehicle` (parameters: )",
    ),
    (
        |b| b.agents[0].avoid = Some(vec!["boulder".into()]),
        "agent `1`, field `avoid`: unknown obstacle `boulder`",
    ),
    (
        |b| b.obstacles[0].barriers[0].0 = &barriers::double_integrator::circle::Barrier,
        "agent `1`, field `avoid`: obstacle `rock` has no barrier for model `paper_vehicle`",
    ),
    (|b| b.agents[0].phi = None, "agent `1`, field `phi`: missing class-K gain `phi` of its obstacle barriers"),
    (
        |b| b.agents[0].phi = Some(Phi::PerLevel(vec![0.5])),
        "agent `1`, field `phi`: barrier `circle` has relative degree 2: give one phi or 2 values, found 1",
    ),
    (
        |b| b.agents[0].phi = Some(Phi::Same(1.5)),
        "agent `1`, field `phi`: every phi must be in (0, 1], found 1.5",
    ),
    (
        |b| b.agents[0].x0 = Some(vec![0.0, -0.4, 0.0, 0.0]),
        "agent `1`, field `x0`: starts inside obstacle `rock` (psi_0 = -0.2500)",
    ),
    (
        |b| b.agents[0].x0 = Some(vec![-0.6, -0.4, 2.0, 0.0]),
        "agent `1`, field `x0`: starts outside the safe set C^1 of obstacle `rock` (psi_1 = -0.1450)",
    ),
    (
        |b| b.leaders[0].reference = Reference::Constant(vec![0.0, f64::NAN, 0.0, 0.0]),
        "leader `L`, field `state`: must be finite, found NaN",
    ),
    (
        |b| b.leaders[0].reference = Reference::Waypoints(Vec::new()),
        "leader `L`, field `waypoints`: needs at least one waypoint",
    ),
    (
        |b| b.leaders[0].reference = Reference::Waypoints(vec![(0.0, vec![0.0; 4]), (1.0, vec![0.0; 3])]),
        "leader `L`, field `waypoints`: waypoint 2: time and state must be finite, with 4 values each",
    ),
    (
        |b| b.leaders[0].reference = Reference::Waypoints(vec![(1.0, vec![0.0; 4]), (1.0, vec![0.0; 4])]),
        "leader `L`, field `waypoints`: waypoint 2: times must increase",
    ),
    (|b| b.leaders[0].name = "2".into(), "leader `2`, field `name`: duplicate name `2`"),
    (|b| b.edges[0].from = "M".into(), "edge M -> 1, field `from`: unknown agent or leader `M`"),
    (
        |b| b.edges[0].to = "L".into(),
        "edge L -> L, field `to`: a leader follows its reference and receives nothing",
    ),
    (|b| b.edges[0].to = "3".into(), "edge L -> 3, field `to`: unknown agent `3`"),
    (|b| b.edges[1].from = "2".into(), "edge 2 -> 2, field `from`: an agent is not its own neighbour"),
    (|b| b.edges[1] = b.edges[0].clone(), "edge L -> 1, field `from`: duplicate edge"),
    (|b| b.edges[0].weight = -1.0, "edge L -> 1, field `weight`: must be positive, found -1"),
    (
        |b| b.edges[0].offset = vec![0.0; 2],
        "edge L -> 1, field `offset`: expected 4 values (px, py, vx, vy), found 2",
    ),
    (
        |b| b.leaders[0].reference = Reference::Constant(vec![0.0; 2]),
        "edge L -> 1, field `from`: leader `L` has 2 state values but agent `1` has 4 states",
    ),
    (|b| b.edges.truncate(1), "agent `2`: has no neighbour: add an edge into it (from an agent or a leader)"),
    (
        |b| {
            let again = b.obstacles[0].clone();
            b.obstacles.push(again)
        },
        "obstacle `rock`, field `name`: duplicate obstacle `rock`",
    ),
    (
        |b| {
            let twice = b.obstacles[0].barriers[0].clone();
            b.obstacles[0].barriers.push(twice)
        },
        "obstacle `rock`, field `barrier`: two barriers for model `paper_vehicle`",
    ),
    (
        |b| b.obstacles[0].barriers[0].0 = &barriers::paper_vehicle::agent_distance::Barrier,
        "obstacle `rock`, field `barrier`: barrier `agent_distance` of model `paper_vehicle` is an inter-agent barrier (declared `between_agents(..)`): use it for avoidance, not as an obstacle",
    ),
    (
        |b| b.obstacles[0].barriers[0].1[2].1 = 0.0,
        "obstacle `rock`, field `params`: the radius `r` must be positive, found 0",
    ),
    (
        |b| b.obstacles[0].barriers[0].1.truncate(2),
        "obstacle `rock`, field `params`: missing parameter `r` of barrier `circle` of model `paper_vehicle`",
    ),
    (
        |b| b.obstacles[0].barriers[0].1.push(("rr".into(), 1.0)),
        "obstacle `rock`, field `params`: unknown parameter `rr` of barrier `circle` of model `paper_vehicle` (parameters: cx, cy, r)",
    ),
    (
        |b| b.obstacles[0].barriers[0].1[0].1 = f64::NAN,
        "obstacle `rock`, field `params`: `cx` must be finite, found NaN",
    ),
    (
        |b| {
            b.obstacles[0].barriers[0] = (
                &barriers::paper_vehicle::wall::Barrier,
                vec![("nx".into(), 0.0), ("ny".into(), 0.0), ("offset".into(), 1.0)],
            )
        },
        "obstacle `rock`, field `params`: the wall normal must not be zero",
    ),
    (
        |b| b.avoidance.as_mut().unwrap().distance = 0.0,
        "avoidance.distance: must be positive, found 0",
    ),
    (|b| b.avoidance.as_mut().unwrap().phi = 2.0, "avoidance.phi: must be in (0, 1], found 2"),
    (
        |b| b.avoidance.as_mut().unwrap().barriers.clear(),
        "avoidance.barrier: no inter-agent barrier for model `paper_vehicle` (agent `1`)",
    ),
    (
        |b| b.avoidance.as_mut().unwrap().barriers = vec![&speed_limit::Barrier],
        "avoidance.barrier: barrier `speed_limit` of model `paper_vehicle` is not an inter-agent barrier: declare it with `between_agents(other = [..], distance = d)` after `model = ..`",
    ),
    (
        |b| b.avoidance.as_mut().unwrap().barriers = vec![&spare::Barrier],
        "avoidance.barrier: barrier `spare` of model `paper_vehicle` takes parameters (qx, qy, d, extra): expected the other agent's position, one per position state (px, py), and the distance; its `other` is (qx, qy)",
    ),
    (
        flipped_second,
        "avoidance.barrier: agents `1` and `2` avoid each other, but their models keep the position at different states ([0, 1] and [2, 3]); the guard reads both at the same ones",
    ),
    (
        |b| {
            b.agents[1] = AgentBuilder::new("2", &dsmpc::models::unicycle::Model)
                .x0(&[-3.0, -3.5, 0.0, 0.0])
                .state_bounds(&[-5.0, -5.0, -4.0, -1.0], &[5.0, 5.0, 4.0, 1.0])
                .input_bounds(&[-0.5, -0.5], &[0.5, 0.5])
                .gain(DMatrix::zeros(2, 4))
                .lyapunov(&formation::unicycle::Lyapunov, &[])
                .avoid(&[])
        },
        "edge 1 -> 2, field `from`: agents `1` (px, py, vx, vy) and `2` (px, py, theta, v) have different states; the formation error x_i - x_j - d compares them entry by entry",
    ),
    (
        |b| b.agents[0].plant = Some(PlantBuilder::default().input_gain(&[0.9, 0.0])),
        "agent `1`, field `plant.input_gain`: the gain of `uy` must be > 0, found 0",
    ),
    (
        |b| b.agents[0].plant = Some(PlantBuilder::default().input_gain(&[0.9])),
        "agent `1`, field `plant.input_gain`: expected 2 values (ux, uy), found 1",
    ),
    (
        |b| {
            let kind = dsmpc::DisturbanceKind::Bias;
            b.agents[1].plant = Some(PlantBuilder::default().disturbance(&[0.01, -0.01, 0.0, 0.0], kind))
        },
        "agent `2`, field `plant.disturbance`: the bound of `py` must be >= 0, found -0.01",
    ),
    (
        |b| b.agents[1].plant = Some(PlantBuilder::default().noise(&[0.01, f64::NAN, 0.0, 0.0])),
        "agent `2`, field `plant.noise`: value 2 (py) must be finite, found NaN",
    ),
    (
        |b| b.agents[0].plant = Some(PlantBuilder::default().params(&[("delta", 0.05)])),
        "agent `1`, field `plant.params`: a plant steps at the scenario's sampling time: `delta` cannot differ",
    ),
    (
        |b| b.agents[0].plant = Some(PlantBuilder::default().params(&[("drag", 0.05)])),
        "agent `1`, field `plant.params`: unknown parameter `drag` of model `paper_vehicle` (parameters: delta, a)",
    ),
    (
        |b| b.agents[0].plant = Some(PlantBuilder::default().lag(-0.1)),
        "agent `1`, field `plant.lag`: must be finite and >= 0 (s), found -0.1",
    ),
    (
        |b| b.agents[0].plant = Some(PlantBuilder::default().excess(f64::INFINITY)),
        "agent `1`, field `plant.excess`: must be finite and >= 0, found inf",
    ),
    (
        |b| b.agents[0].plant = Some(PlantBuilder::default().delay(1001)),
        "agent `1`, field `plant.delay`: at most 1000 steps, found 1001",
    ),
    (
        |b| b.agents[1].x0 = Some(vec![-3.5, -2.2, 0.0, 0.0]),
        "avoidance.distance: agents `1` and `2` start 0.200 apart, closer than 0.3",
    ),
    (
        |b| b.agents[1].x0 = Some(vec![-3.1, -2.0, -2.0, 0.0]),
        "avoidance.distance: agents `1` and `2` will be 0.200 apart at step 1 whatever their inputs, closer than 0.3",
    ),
];

#[test]
fn the_valid_problem_builds() {
    let p = valid().build().unwrap();
    assert_eq!(p.agents().len(), 2);
    // Each agent: the obstacle, then the other agent.
    assert_eq!(p.agents()[0].barriers.len(), 2);
}

#[test]
fn every_rejection_says_what_and_where() {
    let mut wrong = Vec::new();
    for (change, expected) in CASES {
        let mut b = valid();
        change(&mut b);
        match b.build() {
            Ok(_) => wrong.push(format!("accepted, expected: {expected}")),
            Err(e) if e.to_string() != *expected => wrong.push(format!("expected {expected}\n   found {e}")),
            Err(_) => {}
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn with_tuning_checks_as_the_builder_does() {
    let p = valid().build().unwrap();
    let short = Tuning {
        tp: 1,
        ..p.tuning().clone()
    };
    let e = p.clone().with_tuning(short).err().unwrap();
    assert!(e.to_string().starts_with("avoidance: the inter-agent guard"), "{e}");
    let wide = Tuning {
        gamma: -0.1,
        ..p.tuning().clone()
    };
    assert_eq!(
        p.with_tuning(wide).err().unwrap().to_string(),
        "controller.gamma: must be in [0, 1), found -0.1"
    );
}
