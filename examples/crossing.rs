//! A mixed team that really crosses: twenty agents of three models (double
//! integrators, single integrators and paper vehicles) swap sides across a
//! circle past three rocks, each on its own way to its own goal, with no
//! formation edge between any two. They keep their distance as they meet
//! (docs/method.md#encounters).
//!
//! Run: `cargo run --example crossing [OUT_DIR]`; it prints the run's
//! summary and writes `metrics.json`, `trajectory.csv`, `run.svg` and `replay.html`.

use dsmpc::Problem;
use std::error::Error;

mod common;

/// `scenarios/crossing-20.toml`, with the built-in models.
fn problem() -> Result<Problem, Box<dyn Error>> {
    let text = include_str!("../scenarios/crossing-20.toml");
    Ok(dsmpc::parse_scenario(
        text,
        "scenarios/crossing-20.toml",
        &dsmpc::Catalog::built_in(),
    )?)
}

fn main() -> Result<(), Box<dyn Error>> {
    common::main("crossing", problem())
}

#[cfg(test)]
mod tests {
    #[test]
    fn twenty_agents_of_three_models_cross_and_arrive_without_touching() {
        let p = super::problem().unwrap();
        let models: std::collections::BTreeSet<&str> = p.agents().iter().map(|a| a.model.name()).collect();
        assert_eq!(models.len(), 3);
        assert!(p
            .agents()
            .iter()
            .all(|a| a.barriers.iter().all(|b| b.neighbour.is_none())));
        super::common::assert_arrives("crossing", Ok(p));
    }
}
