//! A vehicle driven by jerk (relative degree 3 for its position) with a
//! barrier that is not a polynomial (the Euclidean distance to a disk, a
//! square root), put together with the problem builder. The macros derive
//! the relative degree and the psi chain psi_0..psi_3 at compile time; two
//! vehicles follow a goal past the disk.
//!
//! Run: `cargo run --example jerk_vehicle [OUT_DIR]`; it prints the run's
//! summary and writes `metrics.json`, `trajectory.csv`, `run.svg` and `replay.html`.

use dsmpc::nalgebra::DMatrix;
use dsmpc::{AgentBuilder, Phi, Problem, Reference, Tuning};
use std::error::Error;

mod common;

/// Planar position, velocity and acceleration; the input is the jerk.
#[dsmpc::model(position = [x, y])]
pub mod jerk {
    pub struct State {
        pub x: f64,
        pub y: f64,
        pub vx: f64,
        pub vy: f64,
        pub ax: f64,
        pub ay: f64,
    }
    pub struct Input {
        pub jx: f64,
        pub jy: f64,
    }
    pub struct Params {
        pub delta: f64,
    }
    pub fn step(s: &State, u: &Input, p: &Params) -> State {
        State {
            x: s.x + p.delta * s.vx,
            y: s.y + p.delta * s.vy,
            vx: s.vx + p.delta * s.ax,
            vy: s.vy + p.delta * s.ay,
            ax: s.ax + p.delta * u.jx,
            ay: s.ay + p.delta * u.jy,
        }
    }
}

/// The distance to a disk's edge: sqrt((x - cx)^2 + (y - cy)^2) - r >= 0.
#[dsmpc::barrier(model = jerk, circle(center = [cx, cy], radius = r))]
pub mod clearance {
    use super::jerk::State;
    pub struct Params {
        pub cx: f64,
        pub cy: f64,
        pub r: f64,
    }
    pub fn h(s: &State, d: &Params) -> f64 {
        ((s.x - d.cx).powi(2) + (s.y - d.cy).powi(2)).sqrt() - d.r
    }
}

#[dsmpc::lyapunov(model = jerk)]
pub mod formation {
    use super::jerk::State;
    pub fn v(e: &State) -> f64 {
        e.x * e.x + e.y * e.y + e.vx * e.vx + e.vy * e.vy + e.ax * e.ax + e.ay * e.ay
    }
}

// Derived at compile time: this line stops the build if it changes.
const _: () = assert!(clearance::Barrier::RELATIVE_DEGREE == 3);

/// A jerk vehicle at rest at (x, y) with this example's bounds and gains.
fn vehicle(name: &str, x: f64, y: f64) -> AgentBuilder {
    let inf = f64::INFINITY;
    // Jerk -(p + 3 v + 3 a): the triple pole of (s + 1)^3.
    let k = DMatrix::from_row_slice(2, 6, &[1.0, 0.0, 3.0, 0.0, 3.0, 0.0, 0.0, 1.0, 0.0, 3.0, 0.0, 3.0]);
    AgentBuilder::new(name, &jerk::Model)
        .x0(&[x, y, 0.0, 0.0, 0.0, 0.0])
        .state_bounds(&[-inf, -inf, -1.5, -1.5, -1.0, -1.0], &[inf, inf, 1.5, 1.5, 1.0, 1.0])
        .input_bounds(&[-2.0, -2.0], &[2.0, 2.0])
        .q_diagonal(&[1.0, 1.0, 2.0, 2.0, 1.0, 1.0])
        .gain(k)
        .lyapunov(&formation::Lyapunov, &[])
        .phi(Phi::PerLevel(vec![0.4, 0.4, 0.4]))
}

/// Two jerk vehicles follow a goal past a disk, one behind the other.
fn problem() -> Result<Problem, Box<dyn Error>> {
    let tuning = Tuning {
        tp: 15,
        gamma: 0.5,
        lambda: 0.9,
    };
    let disk = clearance::Params {
        cx: 0.0,
        cy: 0.0,
        r: 0.5,
    };
    Ok(Problem::builder("jerk-vehicle", 0.1, 250, tuning)
        .agent(vehicle("lead", -3.0, 0.2))
        .agent(vehicle("wing", -3.5, -0.6))
        .leader("goal", Reference::Constant(vec![3.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
        .edge("goal", "lead", &[0.0; 6])
        .edge("lead", "wing", &[-0.6, -0.4, 0.0, 0.0, 0.0, 0.0])
        .obstacle("disk", &clearance::Barrier, &disk.named())
        .build()?)
}

fn main() -> Result<(), Box<dyn Error>> {
    common::main("jerk_vehicle", problem())
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_jerk_vehicles_pass_the_disk_and_arrive() {
        super::common::assert_arrives("jerk_vehicle", super::problem());
    }
}
