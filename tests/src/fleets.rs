//! Two models of one module name (`fleet_a::vehicle`, 2 states, and
//! `fleet_b::vehicle`, 4 states), each with an obstacle barrier, a barrier
//! between agents and a formation function of the same names: declarations matched by identity, not by
//! name (`tests/declarations_identity.rs`, `tests/scenario_fuzz.rs`).

use dsmpc::nalgebra::DMatrix;
use dsmpc::{AgentBuilder, Phi, Problem, ProblemBuilder, Reference, Tuning};

pub mod fleet_a {
    /// A single integrator in the plane.
    #[dsmpc::model(position = [px, py])]
    pub mod vehicle {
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

    #[dsmpc::barrier(model = vehicle, circle(center = [cx, cy], radius = r))]
    pub mod rock {
        use super::vehicle::State;
        pub struct Params {
            pub cx: f64,
            pub cy: f64,
            pub r: f64,
        }
        pub fn h(x: &State, o: &Params) -> f64 {
            (x.px - o.cx).powi(2) + (x.py - o.cy).powi(2) - o.r * o.r
        }
    }

    #[dsmpc::barrier(model = vehicle, between_agents(other = [qx, qy], distance = dmin))]
    pub mod apart {
        use super::vehicle::State;
        pub struct Params {
            pub qx: f64,
            pub qy: f64,
            pub dmin: f64,
        }
        pub fn h(x: &State, o: &Params) -> f64 {
            (x.px - o.qx).powi(2) + (x.py - o.qy).powi(2) - o.dmin * o.dmin
        }
    }

    #[dsmpc::lyapunov(model = vehicle)]
    pub mod formation {
        use super::vehicle::State;
        pub fn v(y: &State) -> f64 {
            y.px * y.px + y.py * y.py
        }
    }
}

pub mod fleet_b {
    /// A double integrator in the plane.
    #[dsmpc::model(position = [px, py])]
    pub mod vehicle {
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
                px: x.px + 0.1 * x.vx,
                py: x.py + 0.1 * x.vy,
                vx: x.vx + 0.1 * u.ax,
                vy: x.vy + 0.1 * u.ay,
            }
        }
    }

    #[dsmpc::barrier(model = vehicle, circle(center = [cx, cy], radius = r))]
    pub mod rock {
        use super::vehicle::State;
        pub struct Params {
            pub cx: f64,
            pub cy: f64,
            pub r: f64,
        }
        pub fn h(x: &State, o: &Params) -> f64 {
            (x.px - o.cx).powi(2) + (x.py - o.cy).powi(2) - o.r * o.r
        }
    }

    #[dsmpc::barrier(model = vehicle, between_agents(other = [qx, qy], distance = dmin))]
    pub mod apart {
        use super::vehicle::State;
        pub struct Params {
            pub qx: f64,
            pub qy: f64,
            pub dmin: f64,
        }
        pub fn h(x: &State, o: &Params) -> f64 {
            (x.px - o.qx).powi(2) + (x.py - o.qy).powi(2) - o.dmin * o.dmin
        }
    }

    #[dsmpc::lyapunov(model = vehicle)]
    pub mod formation {
        use super::vehicle::State;
        pub fn v(y: &State) -> f64 {
            y.px * y.px + y.py * y.py + y.vx * y.vx + y.vy * y.vy
        }
    }
}

/// An agent of fleet a at (-3, y).
pub fn agent_a(name: &str, y: f64) -> AgentBuilder {
    AgentBuilder::new(name, &fleet_a::vehicle::Model)
        .x0(&[-3.0, y])
        .state_bounds(&[-5.0, -5.0], &[5.0, 5.0])
        .input_bounds(&[-1.0, -1.0], &[1.0, 1.0])
        .gain(DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 1.0]))
        .lyapunov(&fleet_a::formation::Lyapunov, &[])
        .phi(Phi::Same(0.5))
}

/// An agent of fleet b at (-3, y), at rest.
pub fn agent_b(name: &str, y: f64) -> AgentBuilder {
    AgentBuilder::new(name, &fleet_b::vehicle::Model)
        .x0(&[-3.0, y, 0.0, 0.0])
        .state_bounds(&[-5.0, -5.0, -2.0, -2.0], &[5.0, 5.0, 2.0, 2.0])
        .input_bounds(&[-1.0, -1.0], &[1.0, 1.0])
        .gain(DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 1.5, 0.0, 0.0, 1.0, 0.0, 1.5]))
        .lyapunov(&fleet_b::formation::Lyapunov, &[])
        .phi(Phi::Same(0.5))
}

/// One agent of each fleet behind its own leader, and one rock that each
/// fleet's barrier encodes.
pub fn team() -> ProblemBuilder {
    let tuning = Tuning {
        tp: 5,
        gamma: 0.1,
        lambda: 0.9,
    };
    let rock = [("cx", 0.0), ("cy", 0.0), ("r", 0.3)];
    Problem::builder("fleets", 0.1, 60, tuning)
        .agent(agent_a("a", 0.5))
        .agent(agent_b("b", -0.5))
        .leader("La", Reference::Constant(vec![3.0, 0.5]))
        .leader("Lb", Reference::Constant(vec![3.0, -0.5, 0.0, 0.0]))
        .edge("La", "a", &[0.0; 2])
        .edge("Lb", "b", &[0.0; 4])
        .obstacle("rock", &fleet_a::rock::Barrier, &rock)
        .obstacle("rock", &fleet_b::rock::Barrier, &rock)
}
