//! The `dsmpc` command-line tool.

use clap::{Parser, Subcommand, ValueEnum};
use dsmpc::{load_scenario, run_dsmpc, write_metrics, write_trajectory, Metrics, OnInfeasible, RunSettings};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "dsmpc",
    version,
    about = "Distributed safety-critical MPC for multi-agent formation control"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs one controller on a scenario and writes metrics.json and trajectory.csv.
    Run(RunArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum Controller {
    /// Distributed safety-critical MPC (the paper's method).
    Dsmpc,
}

#[derive(Clone, Copy, ValueEnum)]
enum InfeasiblePolicy {
    /// Stop the run at the failing step (as Table 1 reports it).
    Stop,
    /// Apply the failing agent's shifted previous plan and go on.
    Fallback,
}

#[derive(clap::Args)]
struct RunArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    #[arg(long, value_enum, default_value = "dsmpc")]
    controller: Controller,
    /// Prediction horizon (overrides the scenario).
    #[arg(long)]
    tp: Option<usize>,
    /// Compatibility gain gamma in [0, 1) (overrides the scenario).
    #[arg(long)]
    gamma: Option<f64>,
    /// Number of steps (overrides the scenario).
    #[arg(long)]
    steps: Option<usize>,
    /// What to do when an agent's subproblem fails.
    #[arg(long, value_enum, default_value = "stop")]
    on_infeasible: InfeasiblePolicy,
    /// Real-time iteration: one convex solve per agent and step.
    #[arg(long)]
    rti: bool,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: RunArgs) -> Result<(), String> {
    let mut problem = load_scenario(&args.scenario, &dsmpc::catalog()).map_err(|e| e.to_string())?;
    if let Some(tp) = args.tp {
        if tp < 1 {
            return Err("--tp: the horizon must be at least 1".into());
        }
        problem.tuning.tp = tp;
    }
    if let Some(gamma) = args.gamma {
        if !(0.0..1.0).contains(&gamma) {
            return Err(format!("--gamma: must be in [0, 1), found {gamma}"));
        }
        problem.tuning.gamma = gamma;
    }
    if let Some(steps) = args.steps {
        problem.steps = steps;
    }
    let mut settings = RunSettings::default();
    settings.on_infeasible = match args.on_infeasible {
        InfeasiblePolicy::Stop => OnInfeasible::Stop,
        InfeasiblePolicy::Fallback => OnInfeasible::Fallback,
    };
    settings.scp.real_time = args.rti;
    let name = match args.controller {
        Controller::Dsmpc => "dsmpc",
    };
    let run = run_dsmpc(&problem, &settings);
    let metrics = Metrics::of(
        &problem,
        &run,
        name,
        Some(problem.tuning.tp),
        Some(problem.tuning.gamma),
    );
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let io = |e: std::io::Error| format!("{}: {e}", args.out.display());
    write_metrics(&args.out.join("metrics.json"), &metrics).map_err(io)?;
    write_trajectory(&args.out.join("trajectory.csv"), &problem, &run).map_err(io)?;
    println!("{}", metrics.summary());
    if let Some(cause) = &metrics.infeasible_cause {
        println!("  cause: {cause}");
    }
    Ok(())
}
