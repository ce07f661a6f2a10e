//! `dsmpc bench`: where the time of a DSMPC run goes, and how it scales.

use dsmpc_runtime::Problem;
use dsmpc_runtime::RunSettings;
use dsmpc_runtime::{run_controller, Method};
use serde::Serialize;
use std::time::Instant;

/// The figures `dsmpc bench` prints and writes as JSON.
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    pub agents: usize,
    pub tp: usize,
    pub steps: usize,
    /// One agent's step (its whole subproblem, convex iterations included).
    pub step_median_us: f64,
    pub step_p99_us: f64,
    /// One conic (Clarabel) solve, measured in the same run.
    pub solve_median_us: f64,
    /// Convex (conic) solves per agent and step.
    pub solves_per_step: f64,
    /// Their median: what one agent step needs most of the time.
    pub solves_median: f64,
    /// Clarabel's interior-point iterations per conic solve.
    pub ipm_iterations_mean: f64,
    /// One synchronous round of all agents (parallel solves, estimates).
    pub round_median_ms: f64,
    /// delta / round time: above 1 is faster than real time.
    pub realtime_factor: f64,
    pub peak_rss_mb: Option<f64>,
    /// Pairs of agents not joined by an edge that met in an encounter slot,
    /// and agent steps with more near than slots (`docs/method.md#encounters`).
    pub encounter_pairs: usize,
    pub crowded_steps: usize,
    /// Shares of the agents' step time spent in the conic solver and in assembling its data.
    pub solver_share: f64,
    pub assembly_share: f64,
    /// Whole run, wall time (s).
    pub wall_s: f64,
    pub status: String,
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn sorted(mut v: Vec<f64>) -> Vec<f64> {
    v.sort_by(|a, b| a.total_cmp(b));
    v
}

/// Peak resident memory of this process (Linux `VmHWM`), in MB.
pub fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

/// Runs DSMPC on `problem` and reports its timing.
pub fn bench(problem: &Problem, settings: &RunSettings) -> BenchReport {
    let start = Instant::now();
    let run = run_controller(problem, Method::Dsmpc, settings);
    let wall_s = start.elapsed().as_secs_f64();
    let steps = sorted(run.solve_times.iter().flatten().copied().collect());
    let solves = sorted(
        run.timings
            .iter()
            .flat_map(|t| t.conic_solves.iter().copied())
            .collect(),
    );
    let rounds = sorted(run.timings.iter().map(|t| t.round).collect());
    let total: f64 = steps.iter().sum();
    let solver: f64 = run.timings.iter().map(|t| t.solver).sum();
    let assembly: f64 = run.timings.iter().map(|t| t.assembly).sum();
    let count = run.solves.iter().flatten().count().max(1);
    let round_median = percentile(&rounds, 0.5);
    BenchReport {
        agents: problem.agents().len(),
        tp: problem.tuning().tp,
        steps: run.steps(),
        step_median_us: percentile(&steps, 0.5) * 1e6,
        step_p99_us: percentile(&steps, 0.99) * 1e6,
        solve_median_us: percentile(&solves, 0.5) * 1e6,
        solves_per_step: run.solves.iter().flatten().sum::<usize>() as f64 / count as f64,
        solves_median: percentile(&sorted(run.solves.iter().flatten().map(|&n| n as f64).collect()), 0.5),
        ipm_iterations_mean: run.ipm_iterations.iter().flatten().sum::<usize>() as f64
            / run.solves.iter().flatten().sum::<usize>().max(1) as f64,
        round_median_ms: round_median * 1e3,
        realtime_factor: problem.delta() / round_median,
        peak_rss_mb: peak_rss_mb(),
        encounter_pairs: run.encounter_pairs(),
        crowded_steps: run.crowded.len(),
        solver_share: solver / total,
        assembly_share: assembly / total,
        wall_s,
        status: match &run.outcome {
            dsmpc_runtime::Outcome::Completed => "solved".into(),
            dsmpc_runtime::Outcome::Infeasible { step, agent, cause } => {
                format!("infeasible at step {step} (agent {agent}): {cause}")
            }
            dsmpc_runtime::Outcome::Interrupted { step } => format!("interrupted before step {step}"),
            dsmpc_runtime::Outcome::Refused { reason } => format!("refused: {reason}"),
        },
    }
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        writeln!(
            f,
            "agents {}, Tp {}, steps {} ({}), wall {:.2} s",
            self.agents, self.tp, self.steps, self.status, self.wall_s
        )?;
        writeln!(
            f,
            "agent step: median {:.1} us, p99 {:.1} us; one conic solve: median {:.1} us; {:.2} solves per step (median {}), {:.1} interior-point iterations per solve",
            self.step_median_us, self.step_p99_us, self.solve_median_us, self.solves_per_step, self.solves_median, self.ipm_iterations_mean
        )?;
        writeln!(
            f,
            "round: median {:.3} ms, real-time factor {:.1}; {} pairs met without an edge, {} crowded agent steps",
            self.round_median_ms, self.realtime_factor, self.encounter_pairs, self.crowded_steps
        )?;
        writeln!(
            f,
            "time in the solver {:.0} %, assembly {:.0} %, other {:.0} %; peak RSS {}",
            100.0 * self.solver_share,
            100.0 * self.assembly_share,
            100.0 * (1.0 - self.solver_share - self.assembly_share),
            self.peak_rss_mb.map_or("-".into(), |m| format!("{m:.1} MB"))
        )
    }
}
