//! A formation built entirely in Rust, no scenario file: four built-in
//! double integrators keep a square around a leader that moves along
//! waypoints through a gap between two disks, above a wall, the four keeping
//! 0.3 apart from each other.
//!
//! Run: `cargo run --example formation_in_rust [OUT_DIR]`; it prints the
//! run's summary and writes `metrics.json`, `trajectory.csv`, `run.svg` and `replay.html`.

use dsmpc::models::{barriers, double_integrator, formation};
use dsmpc::nalgebra::DMatrix;
use dsmpc::{AgentBuilder, Phi, Problem, Reference, Tuning};
use std::error::Error;

mod common;

/// Corners of the square, relative to the leader: (x, y) offsets.
const CORNERS: [(&str, f64, f64); 4] = [
    ("ne", 0.4, 0.4),
    ("nw", -0.4, 0.4),
    ("sw", -0.4, -0.4),
    ("se", 0.4, -0.4),
];

fn problem() -> Result<Problem, Box<dyn Error>> {
    let tuning = Tuning {
        tp: 6,
        gamma: 0.5,
        lambda: 0.9,
    };
    let k = DMatrix::from_row_slice(2, 4, &[1.0, 0.0, 1.5, 0.0, 0.0, 1.0, 0.0, 1.5]);
    let mut builder = Problem::builder("formation-in-rust", 0.1, 300, tuning).leader(
        "leader",
        Reference::Waypoints(vec![(0.0, vec![-4.0, 0.0, 0.0, 0.0]), (20.0, vec![4.0, 0.0, 0.0, 0.0])]),
    );
    for (name, dx, dy) in CORNERS {
        let agent = AgentBuilder::new(name, &double_integrator::Model)
            .x0(&[-4.0 + dx, dy, 0.0, 0.0])
            .state_bounds(&[-6.0, -2.0, -1.0, -1.0], &[6.0, 2.0, 1.0, 1.0])
            .input_bounds(&[-1.0, -1.0], &[1.0, 1.0])
            .gain(k.clone())
            .lyapunov(&formation::double_integrator::Lyapunov, &[])
            .phi(Phi::Same(0.5));
        builder = builder.agent(agent).edge("leader", name, &[dx, dy, 0.0, 0.0]);
    }
    // Each corner also follows the next one round the square.
    for (i, (name, dx, dy)) in CORNERS.iter().enumerate() {
        let (next, nx, ny) = CORNERS[(i + 1) % CORNERS.len()];
        builder = builder.edge(next, name, &[dx - nx, dy - ny, 0.0, 0.0]);
    }
    let circle = &barriers::double_integrator::circle::Barrier;
    let wall = &barriers::double_integrator::wall::Barrier;
    Ok(builder
        .obstacle("upper", circle, &[("cx", 0.0), ("cy", 0.85), ("r", 0.5)])
        .obstacle("lower", circle, &[("cx", 1.5), ("cy", -0.9), ("r", 0.5)])
        .obstacle("floor", wall, &[("nx", 0.0), ("ny", 1.0), ("offset", -0.8)])
        .avoidance(0.3, 0.5, &[&barriers::double_integrator::agent_distance::Barrier])
        .build()?)
}

fn main() -> Result<(), Box<dyn Error>> {
    common::main("formation_in_rust", problem())
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_square_passes_the_gap_and_arrives() {
        super::common::assert_arrives("formation_in_rust", super::problem());
    }
}
