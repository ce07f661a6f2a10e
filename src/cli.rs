//! Command-line options shared by the `dsmpc` tool and the agent processes
//! of `dsmpc-zenoh` (feature `cli`): how programs are solved, what a failing
//! one does, and the scenario's overrides.

use crate::{InitialEstimate, IterationSettings, OnInfeasible, Problem, RunSettings, TerminalCost};
use clap::ValueEnum;
use std::path::{Path, PathBuf};

/// What a failing subproblem does.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum InfeasiblePolicy {
    /// Stop the run at the failing step (as Table 1 reports it).
    Stop,
    /// Go on: the failing agent applies its plan of record (its last plan
    /// with the backup's brake), or its shifted previous plan.
    Fallback,
}

impl InfeasiblePolicy {
    /// The runtime's policy.
    pub fn runtime(self) -> OnInfeasible {
        match self {
            InfeasiblePolicy::Stop => OnInfeasible::Stop,
            InfeasiblePolicy::Fallback => OnInfeasible::Fallback,
        }
    }
}

/// How the programs are solved.
#[derive(Clone, Debug, clap::Args)]
pub struct SolverArgs {
    /// Real-time iteration: one convex solve per program and step (more only
    /// while the rollout violates a constraint).
    #[arg(long)]
    pub rti: bool,
    /// The fast solver settings (Clarabel's tolerances 1e-4, no
    /// iterative refinement; the KKT stop at 1e-4).
    #[arg(long)]
    pub fast: bool,
    /// Clarabel's gap and feasibility tolerances (default 1e-8).
    #[arg(long)]
    pub tolerance: Option<f64>,
    /// The compute time a step may take (ms); past it an agent applies its
    /// last checked iterate or its plan of record (default: none).
    #[arg(long, value_name = "MS")]
    pub compute_deadline_ms: Option<f64>,
    /// Stop the convex iteration once an accepted iterate meets the KKT
    /// conditions to this (relative) tolerance; 0: only on a vanishing step.
    #[arg(long)]
    pub kkt_tolerance: Option<f64>,
    /// Turn Clarabel's iterative refinement off.
    #[arg(long)]
    pub no_refinement: bool,
    /// Leave the dynamics' curvature out of the conic program's Hessian
    /// (a Gauss-Newton iteration: more solves on nonlinear models).
    #[arg(long)]
    pub no_curvature: bool,
    /// Turn Clarabel's equilibration off (faster on swarms; a failing solve
    /// is retried equilibrated; `docs/results.md#settings-effect` has its
    /// closed-loop effect).
    #[arg(long)]
    pub no_equilibration: bool,
    /// Keep every row in the conic solves (by default rows that cannot bind
    /// within the input box are left out; the optimum is the same).
    #[arg(long)]
    pub no_screening: bool,
    /// Decay-rate relaxation of the DHCBF: where no plan meets the obstacle
    /// barriers, their top psi level may decay faster (h >= 0 still holds).
    #[arg(long)]
    pub relax_decay: bool,
    /// Look this many steps beyond the horizon (0: not; else at least 6):
    /// soft rows prefer plans from whose end the obstacles can still be
    /// avoided under the input bounds (hard rows unchanged).
    #[arg(long, default_value_t = 0)]
    pub lookahead: usize,
    /// The longest backup rollout a plan ends with, in steps (0: none, the
    /// paper's method): every plan of a model that declares a backup brake
    /// must end where that brake comes to rest keeping the barriers and
    /// bounds (`docs/method.md#backup`).
    #[arg(long, default_value_t = IterationSettings::default().backup_steps)]
    pub backup_steps: usize,
    /// The weight of the formation errors at the end of each plan: the
    /// LQR's cost-to-go at the agent's place (default), or Q as at every
    /// stage (the paper's).
    #[arg(long, value_enum, default_value_t = TerminalCostArg::Lqr)]
    pub terminal_cost: TerminalCostArg,
    /// No deadlock resolution (by default a DSMPC agent that stalls away
    /// from its place, formation followers included, takes a temporary
    /// detour of its references).
    #[arg(long)]
    pub no_deadlock_resolution: bool,
    /// Avoidance between formation neighbours only: the agents keep no
    /// encounter slots, as `[avoidance] encounters = 0` (what the paper's
    /// method keeps; docs/method.md#refusals).
    #[arg(long)]
    pub neighbours_only: bool,
    /// The estimates before the first step: the input-free rollout from x(0)
    /// (default) or x(0) held at every stage (the paper's literal choice).
    #[arg(long, value_enum, default_value_t = InitialEstimateArg::Rollout)]
    pub initial_estimate: InitialEstimateArg,
}

/// The weight of the formation errors at the end of each plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TerminalCostArg {
    /// The cost-to-go of the LQR at the agent's place.
    Lqr,
    /// Q, as at every stage (the paper's).
    Formation,
}

/// The estimates before the first step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum InitialEstimateArg {
    /// The input-free rollout from x(0).
    Rollout,
    /// x(0) at every stage.
    Hold,
}

impl SolverArgs {
    /// The problem as these options run it (`--neighbours-only`).
    pub fn scenario(&self, problem: Problem) -> Problem {
        match self.neighbours_only {
            true => problem.neighbours_only(),
            false => problem,
        }
    }

    /// Puts the options into `settings`, checked.
    pub fn apply(&self, settings: &mut RunSettings) -> Result<(), String> {
        settings.iteration.real_time = self.rti;
        settings.iteration.decay_relaxation = self.relax_decay;
        settings.iteration.lookahead = self.lookahead;
        settings.iteration.backup_steps = self.backup_steps;
        settings.iteration.curvature = !self.no_curvature;
        settings.deadlock_resolution = !self.no_deadlock_resolution;
        if self.fast {
            let fast = IterationSettings::fast();
            settings.iteration.conic = fast.conic;
            settings.iteration.kkt_tolerance = fast.kkt_tolerance;
        }
        if let Some(tol) = self.tolerance {
            let conic = &mut settings.iteration.conic;
            (conic.tol_gap_abs, conic.tol_gap_rel, conic.tol_feas) = (tol, tol, tol);
        }
        if let Some(tol) = self.kkt_tolerance {
            settings.iteration.kkt_tolerance = tol;
        }
        if let Some(ms) = self.compute_deadline_ms {
            let deadline = (ms.is_finite() && ms >= 0.0).then(|| std::time::Duration::from_secs_f64(ms / 1e3));
            settings.compute_deadline =
                Some(deadline.ok_or(format!("--compute-deadline-ms: {ms}: must be a time in ms, 0 or more"))?);
        }
        if self.no_refinement {
            settings.iteration.conic.iterative_refinement = false;
        }
        if self.no_equilibration {
            settings.iteration.conic.equilibrate = false;
        }
        if self.no_screening {
            settings.iteration.conic.screening = false;
        }
        settings.iteration.terminal_cost = match self.terminal_cost {
            TerminalCostArg::Lqr => TerminalCost::Lqr,
            TerminalCostArg::Formation => TerminalCost::Formation,
        };
        settings.initial_estimate = match self.initial_estimate {
            InitialEstimateArg::Rollout => InitialEstimate::Rollout,
            InitialEstimateArg::Hold => InitialEstimate::Hold,
        };
        settings.validate().map_err(|e| format!("solver settings: {e}"))
    }
}

/// The problem with the command line's `--tp`, `--gamma` and `--steps`,
/// checked as the problem builder checks them.
pub fn overridden(
    problem: Problem,
    tp: Option<usize>,
    gamma: Option<f64>,
    steps: Option<usize>,
) -> Result<Problem, String> {
    let mut tuning = problem.tuning().clone();
    tuning.tp = tp.unwrap_or(tuning.tp);
    tuning.gamma = gamma.unwrap_or(tuning.gamma);
    let problem = problem.with_tuning(tuning).map_err(|e| format!("--tp/--gamma: {e}"))?;
    Ok(match steps {
        Some(steps) => problem.with_steps(steps),
        None => problem,
    })
}

/// The scenario's values a run overrides (`None`: the scenario's).
#[derive(Clone, Copy, Debug, Default)]
pub struct Overrides {
    /// Prediction horizon.
    pub tp: Option<usize>,
    /// Compatibility gain.
    pub gamma: Option<f64>,
    /// Number of steps.
    pub steps: Option<usize>,
}

/// The problem with its overrides and the run settings, checked: what
/// `dsmpc run` (and the Python package's `run`) runs.
pub fn run_setup(
    problem: Problem,
    overrides: Overrides,
    on_infeasible: InfeasiblePolicy,
    solver: &SolverArgs,
) -> Result<(Problem, RunSettings), String> {
    let problem = solver.scenario(overridden(problem, overrides.tp, overrides.gamma, overrides.steps)?);
    let mut settings = RunSettings {
        on_infeasible: on_infeasible.runtime(),
        ..RunSettings::default()
    };
    solver.apply(&mut settings)?;
    Ok((problem, settings))
}

/// What `dsmpc run` warns of before it runs: unviable starts.
pub fn run_warnings(problem: &Problem, settings: &RunSettings) -> Vec<String> {
    let unviable = crate::unviable_starts(problem, settings.iteration.backup_steps);
    unviable.iter().map(|u| format!("unviable start: {u}")).collect()
}

/// A controller by its name (`Method::name`).
pub fn controller(name: &str) -> Result<crate::Method, String> {
    crate::Method::from_name(name).ok_or_else(|| {
        let names: Vec<_> = crate::Method::ALL.iter().map(|c| c.name()).collect();
        format!("unknown controller `{name}` (controllers: {})", names.join(", "))
    })
}

/// A run's scenario, its overrides and its solver settings.
#[derive(Clone, Debug, clap::Args)]
pub struct RunOptions {
    /// Scenario file (TOML).
    pub scenario: PathBuf,
    /// The overrides and settings.
    #[command(flatten)]
    pub settings: SettingsArgs,
}

/// A run's overrides of its scenario and its settings: what `dsmpc run`
/// takes beside the file, and the Python package's keywords.
#[derive(Clone, Debug, clap::Args)]
pub struct SettingsArgs {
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
    #[arg(long, value_enum, default_value = "fallback")]
    pub on_infeasible: InfeasiblePolicy,
    /// How the programs are solved.
    #[command(flatten)]
    pub solver: SolverArgs,
}

impl RunOptions {
    /// The problem and the run settings.
    pub fn load(&self) -> Result<(Problem, RunSettings), String> {
        let problem = crate::load_scenario(&self.scenario, &crate::Catalog::built_in()).map_err(|e| e.to_string())?;
        self.settings.setup(problem)
    }

    /// The same options as command-line arguments (for agent processes).
    pub fn to_args(&self) -> Vec<String> {
        let mut args = vec![path(&self.scenario)];
        args.extend(self.settings.to_args());
        args
    }
}

impl SettingsArgs {
    /// `problem` with the overrides, and the run settings.
    pub fn setup(&self, problem: Problem) -> Result<(Problem, RunSettings), String> {
        let overrides = Overrides {
            tp: self.tp,
            gamma: self.gamma,
            steps: self.steps,
        };
        run_setup(problem, overrides, self.on_infeasible, &self.solver)
    }

    /// The same options as command-line arguments.
    pub fn to_args(&self) -> Vec<String> {
        let mut args = Vec::new();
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
        value("--compute-deadline-ms", s.compute_deadline_ms.map(|v| v.to_string()));
        let policy = match self.on_infeasible {
            InfeasiblePolicy::Stop => "stop",
            InfeasiblePolicy::Fallback => "fallback",
        };
        let estimate = match s.initial_estimate {
            InitialEstimateArg::Rollout => "rollout",
            InitialEstimateArg::Hold => "hold",
        };
        let terminal = match s.terminal_cost {
            TerminalCostArg::Lqr => "lqr",
            TerminalCostArg::Formation => "formation",
        };
        args.extend(["--terminal-cost".into(), terminal.into()]);
        args.extend(["--lookahead".into(), s.lookahead.to_string()]);
        args.extend(["--backup-steps".into(), s.backup_steps.to_string()]);
        args.extend(["--on-infeasible".into(), policy.into()]);
        args.extend(["--initial-estimate".into(), estimate.into()]);
        let flags = [
            (s.rti, "--rti"),
            (s.fast, "--fast"),
            (s.no_refinement, "--no-refinement"),
            (s.no_curvature, "--no-curvature"),
            (s.no_equilibration, "--no-equilibration"),
            (s.no_screening, "--no-screening"),
            (s.relax_decay, "--relax-decay"),
            (s.no_deadlock_resolution, "--no-deadlock-resolution"),
            (s.neighbours_only, "--neighbours-only"),
        ];
        args.extend(flags.iter().filter(|(on, _)| *on).map(|(_, f)| f.to_string()));
        args
    }
}

fn path(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

#[cfg(test)]
mod tests {
    use super::RunOptions;
    use clap::Parser;

    #[derive(Parser)]
    struct Command {
        #[command(flatten)]
        run: RunOptions,
    }

    /// An agent process started with `to_args` runs with every option of its launcher.
    #[test]
    fn the_arguments_of_an_agent_process_carry_every_option() {
        let given = [
            "dsmpc",
            "s.toml",
            "--tp",
            "4",
            "--gamma",
            "0.2",
            "--steps",
            "9",
            "--on-infeasible",
            "fallback",
            "--rti",
            "--fast",
            "--tolerance",
            "1e-5",
            "--kkt-tolerance",
            "0.001",
            "--compute-deadline-ms",
            "80",
            "--no-refinement",
            "--no-curvature",
            "--no-equilibration",
            "--no-screening",
            "--relax-decay",
            "--lookahead",
            "20",
            "--backup-steps",
            "50",
            "--no-deadlock-resolution",
            "--neighbours-only",
            "--initial-estimate",
            "hold",
            "--terminal-cost",
            "formation",
        ];
        let launcher = Command::parse_from(given).run;
        let args = std::iter::once("dsmpc".to_string()).chain(launcher.to_args());
        let agent = Command::parse_from(args).run;
        assert_eq!(format!("{agent:?}"), format!("{launcher:?}"));
        assert_eq!(agent.settings.solver.lookahead, 20);
        assert!(agent.settings.solver.neighbours_only);
        assert_eq!(agent.settings.solver.backup_steps, 50);
        assert_eq!(agent.settings.solver.terminal_cost, super::TerminalCostArg::Formation);
    }
}
