//! Run outputs: `metrics.json` and `trajectory.csv`.

use crate::metrics::Metrics;
use crate::problem::Problem;
use crate::simulation::Run;
use std::fmt::Write as _;
use std::io;
use std::path::Path;

/// Writes the metrics as one pretty-printed JSON object.
pub fn write_metrics(path: &Path, metrics: &Metrics) -> io::Result<()> {
    let json = serde_json::to_string_pretty(metrics).map_err(io::Error::other)?;
    std::fs::write(path, json + "\n")
}

/// Writes one row per step and agent: state, applied input and every barrier's
/// psi_0..psi_m at that step. The final state (no input) is the last row of each agent.
pub fn write_trajectory(path: &Path, problem: &Problem, run: &Run) -> io::Result<()> {
    let mut out = String::from("step,agent");
    let first = &problem.agents[0];
    for s in first.model.state_names() {
        write!(out, ",{s}").ok();
    }
    for u in first.model.input_names() {
        write!(out, ",{u}").ok();
    }
    let widest = problem.agents.iter().max_by_key(|a| a.barriers.len()).unwrap_or(first);
    for b in &widest.barriers {
        for l in 0..=b.barrier.relative_degree() {
            write!(out, ",{}_psi{l}", b.label).ok();
        }
    }
    out.push('\n');
    for (t, states) in run.states.iter().enumerate() {
        for (i, a) in problem.agents.iter().enumerate() {
            write!(out, "{t},{}", a.name).ok();
            for v in &states[i] {
                write!(out, ",{v}").ok();
            }
            match run.inputs.get(t) {
                Some(inputs) => inputs[i].iter().for_each(|v| {
                    write!(out, ",{v}").ok();
                }),
                None => (0..a.nu()).for_each(|_| out.push(',')),
            }
            if let Some(values) = run.barrier_values.get(t) {
                for psi in &values[i] {
                    psi.iter().for_each(|v| {
                        write!(out, ",{v}").ok();
                    });
                }
            }
            out.push('\n');
        }
    }
    std::fs::write(path, out)
}
