//! What the examples share: a DSMPC run whose records are written, a
//! summary printed, and the checks their tests make.

use dsmpc::{Method, Metrics, Problem, RunSettings};
use std::error::Error;
use std::path::{Path, PathBuf};

/// What a run left: its metrics and the largest formation error at the end.
pub struct Finish {
    pub metrics: Metrics,
    pub final_error: f64,
}

/// Runs `problem` with DSMPC and writes `metrics.json`, `trajectory.csv`,
/// `run.svg` and `replay.html` into `out`.
pub fn run_dsmpc(problem: &Problem, out: &Path) -> Result<Finish, Box<dyn Error>> {
    let (run, metrics) = dsmpc::run_and_write(problem, Method::Dsmpc, &RunSettings::default(), out)?;
    let final_error = dsmpc::formation_error(problem, &run, run.states.len() - 1);
    Ok(Finish { metrics, final_error })
}

/// The example's `main`: output directory from the first argument (default
/// `target/examples/NAME`), the run, its summary.
pub fn main(name: &str, problem: Result<Problem, Box<dyn Error>>) -> Result<(), Box<dyn Error>> {
    let out = std::env::args_os()
        .nth(1)
        .map_or_else(|| PathBuf::from("target/examples").join(name), PathBuf::from);
    let finish = run_dsmpc(&problem?, &out)?;
    println!("{}", finish.metrics.summary());
    println!(
        "final formation error {:.3}; records in {}",
        finish.final_error,
        out.display()
    );
    Ok(())
}

/// The examples' test: `problem` solved without a collision, every agent
/// within 0.1 of its place in the formation at the end.
#[cfg(test)]
pub fn assert_arrives(name: &str, problem: Result<Problem, Box<dyn Error>>) {
    let out = std::env::temp_dir().join("dsmpc-examples").join(name);
    let Finish {
        metrics: m,
        final_error,
    } = run_dsmpc(&problem.unwrap(), &out).unwrap();
    assert_eq!(m.status, dsmpc::RunStatus::Solved, "{}", m.summary());
    assert!(m.min_d.unwrap() >= 0.0, "{}", m.summary());
    assert!(m.min_agent_d.is_none_or(|d| d >= 0.0), "{}", m.summary());
    assert!(final_error < 0.1, "final formation error {final_error}");
    for file in ["run.svg", "trajectory.csv", "replay.html"] {
        assert!(out.join(file).exists(), "{name} wrote no {file}");
    }
}
