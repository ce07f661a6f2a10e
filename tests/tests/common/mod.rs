//! Shared helpers of the integration tests: scenario loading and checks on
//! the true simulated trajectories.
#![allow(dead_code)]

use dsmpc::{Problem, Run};
use std::path::PathBuf;

/// A scenario shipped in `scenarios/`.
pub fn scenario(name: &str) -> Problem {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    dsmpc::load_scenario(&path, &dsmpc::Catalog::built_in()).unwrap_or_else(|e| panic!("{e}"))
}

/// Problem with another horizon and gamma.
pub fn with(p: Problem, tp: usize, gamma: f64) -> Problem {
    let tuning = dsmpc::Tuning {
        tp,
        gamma,
        ..p.tuning().clone()
    };
    p.with_tuning(tuning).unwrap_or_else(|e| panic!("{e}"))
}

/// The problem builder of a scenario shipped in `scenarios/`.
pub fn scenario_builder(name: &str) -> dsmpc::ProblemBuilder {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name);
    let text = std::fs::read_to_string(&path).unwrap();
    dsmpc::scenario_builder(&text, name, &dsmpc::Catalog::built_in()).unwrap_or_else(|e| panic!("{e}"))
}

/// Largest violation of the state and input bounds along the run.
pub fn bound_violation(p: &Problem, run: &Run) -> f64 {
    let mut worst: f64 = 0.0;
    for (t, states) in run.states.iter().enumerate() {
        for (i, a) in p.agents().iter().enumerate() {
            for (k, x) in states[i].iter().enumerate() {
                worst = worst.max(x - a.x_max[k]).max(a.x_min[k] - x);
            }
            if let Some(u) = run.inputs.get(t) {
                for (k, v) in u[i].iter().enumerate() {
                    worst = worst.max(v - a.u_max[k]).max(a.u_min[k] - v);
                }
            }
        }
    }
    worst
}

/// Smallest psi_l, l < m, over agents, barriers and steps (forward invariance).
pub fn min_invariant_psi(run: &Run) -> f64 {
    run.barrier_values
        .iter()
        .flatten()
        .flatten()
        .map(|psi| psi[..psi.len() - 1].iter().copied().fold(f64::INFINITY, f64::min))
        .fold(f64::INFINITY, f64::min)
}

/// Largest ||y_ij|| over all edges at the last state.
pub fn final_formation_error(p: &Problem, run: &Run) -> f64 {
    dsmpc::formation_error(p, run, run.states.len() - 1)
}

/// `dsmpc gen random --seed S --margin M`, built in memory.
pub fn random_with_margin(seed: u64, margin: f64) -> Problem {
    random_with(seed, margin, None)
}

/// [`random_with_margin`] where agents keep their distance from their
/// formation neighbours only (no encounter slots): the paper's method,
/// without backups or with delayed estimates, promises no more
/// (`docs/method.md#encounters`).
pub fn random_neighbours_only(seed: u64, margin: f64) -> Problem {
    random_with(seed, margin, Some(0))
}

fn random_with(seed: u64, margin: f64, encounters: Option<usize>) -> Problem {
    let options = dsmpc::generate::RandomOptions {
        margin,
        encounters,
        ..dsmpc::generate::RandomOptions::default()
    };
    dsmpc::build_scenario(
        dsmpc::generate::random_with(seed, &options),
        "random",
        &dsmpc::Catalog::built_in(),
    )
    .unwrap()
}
