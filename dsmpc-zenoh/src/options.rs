//! The options every agent process of a run must share (the launcher passes
//! them on), and the problem and settings they give.

use dsmpc::cli::{overridden, InfeasiblePolicy, SolverArgs};
use dsmpc::{Catalog, Problem, RunSettings};
use std::path::{Path, PathBuf};

/// A run's scenario, its overrides and its solver settings.
#[derive(Clone, Debug, clap::Args)]
pub struct RunOptions {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// Prediction horizon (overrides the scenario).
    #[arg(long)]
    pub tp: Option<usize>,
    /// Compatibility gain gamma in [0, 1) (overrides the scenario).
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Number of steps (overrides the scenario).
    #[arg(long)]
    pub steps: Option<usize>,
    /// What to do when a subproblem fails.
    #[arg(long, value_enum, default_value = "stop")]
    pub on_infeasible: InfeasiblePolicy,
    #[command(flatten)]
    pub solver: SolverArgs,
}

impl RunOptions {
    /// The problem and the run settings.
    pub fn load(&self) -> Result<(Problem, RunSettings), String> {
        let problem = dsmpc::load_scenario(&self.scenario, &Catalog::built_in()).map_err(|e| e.to_string())?;
        let problem = overridden(problem, self.tp, self.gamma, self.steps)?;
        let mut settings = RunSettings {
            on_infeasible: self.on_infeasible.runtime(),
            ..RunSettings::default()
        };
        self.solver.apply(&mut settings)?;
        Ok((problem, settings))
    }

    /// The same options as command-line arguments (for the agent processes).
    pub fn to_args(&self) -> Vec<String> {
        let mut args = vec![path(&self.scenario)];
        let mut value = |flag: &str, v: Option<String>| {
            if let Some(v) = v {
                args.extend([flag.to_string(), v]);
            }
        };
        value("--tp", self.tp.map(|v| v.to_string()));
        value("--gamma", self.gamma.map(|v| v.to_string()));
        value("--steps", self.steps.map(|v| v.to_string()));
        let s = &self.solver;
        value("--tolerance", s.tolerance.map(|v| v.to_string()));
        value("--kkt-tolerance", s.kkt_tolerance.map(|v| v.to_string()));
        let policy = match self.on_infeasible {
            InfeasiblePolicy::Stop => "stop",
            InfeasiblePolicy::Fallback => "fallback",
        };
        let estimate = match s.initial_estimate {
            dsmpc::cli::InitialEstimateArg::Rollout => "rollout",
            dsmpc::cli::InitialEstimateArg::Hold => "hold",
        };
        args.extend(["--on-infeasible".into(), policy.into()]);
        args.extend(["--initial-estimate".into(), estimate.into()]);
        let flags = [
            (s.rti, "--rti"),
            (s.fast, "--fast"),
            (s.no_refinement, "--no-refinement"),
            (s.no_equilibration, "--no-equilibration"),
            (s.relax_decay, "--relax-decay"),
            (s.no_deadlock_resolution, "--no-deadlock-resolution"),
        ];
        args.extend(flags.iter().filter(|(on, _)| *on).map(|(_, f)| f.to_string()));
        args
    }
}

fn path(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}
