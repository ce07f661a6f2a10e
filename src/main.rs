//! The `dsmpc` command-line tool.

use clap::{Parser, Subcommand, ValueEnum};
use dsmpc::cli::{controller, overridden, InfeasiblePolicy, RunOptions, SolverArgs};
use dsmpc::generate::RandomOptions;
use dsmpc::{load_scenario, Problem, RunSettings};
use std::path::{Path, PathBuf};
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
    /// Runs one controller on a scenario and writes metrics.json, trajectory.csv, run.svg and replay.html.
    Run(RunArgs),
    /// Runs the grid of the paper's Table 1 and writes table.json and figures.
    Table(TableArgs),
    /// Validates a scenario file and prints what it describes.
    Check {
        /// Scenario file (TOML).
        scenario: PathBuf,
    },
    /// Lists the built-in models with their barriers and relative degrees.
    Models,
    /// Writes a generated scenario.
    Gen {
        #[command(subcommand)]
        kind: GenKind,
    },
    /// Measures a DSMPC run: step, solve and round times, memory.
    Bench(BenchArgs),
    /// Runs some agents of a scenario as one process of a run over Zenoh
    /// (the `dsmpc-agent` program: `dsmpc agent --help` lists its options).
    #[command(disable_help_flag = true)]
    Agent {
        /// The options of `dsmpc-agent agent`.
        #[arg(trailing_var_arg = true, allow_hyphen_values = true)]
        args: Vec<String>,
    },
    /// Runs DSMPC on every scenario of a directory (the zoo) and writes one table.
    Zoo {
        /// The directory of scenario files.
        #[arg(default_value = "scenarios/zoo")]
        dir: PathBuf,
        /// Output directory: zoo.json, zoo.md, index.html and each run's records.
        #[arg(long)]
        out: PathBuf,
        /// What to do when a subproblem fails.
        #[arg(long, value_enum, default_value = "fallback")]
        on_infeasible: InfeasiblePolicy,
        #[command(flatten)]
        solver: SolverArgs,
    },
}

#[derive(Subcommand)]
enum GenKind {
    /// A grid, ring or line formation following a leader through an obstacle field.
    Swarm {
        #[arg(long, default_value_t = 100)]
        agents: usize,
        #[arg(long, value_enum, default_value = "grid")]
        formation: Formation,
        #[arg(long, default_value_t = 10)]
        obstacles: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long, default_value_t = 5)]
        tp: usize,
        #[arg(long, default_value_t = 300)]
        steps: usize,
        /// Output scenario file.
        #[arg(long)]
        out: PathBuf,
    },
    /// The zoo: every built-in model in a formation and a detour scenario.
    Zoo {
        /// Output directory (one file per scenario).
        #[arg(long)]
        out: PathBuf,
    },
    /// A formation task, the same for every model (3-8 robots in columns,
    /// 10-12 m to their places, 1-5 disks, starts up to 0.6 m/s, Tp 6-10):
    /// the arrival benchmark's.
    Task {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The model of every robot (any built-in model).
        #[arg(long)]
        model: String,
        /// Prediction horizon (default: drawn from the seed, 6-10).
        #[arg(long)]
        tp: Option<usize>,
        /// Output scenario file.
        #[arg(long)]
        out: PathBuf,
    },
    /// A random but valid scenario (2-20 agents, random graph, formation, obstacles, phi, Tp, gamma).
    Random {
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// The model of every agent (paper_vehicle, double_integrator,
        /// unicycle, bicycle, single_integrator); default: drawn from the seed among
        /// the battery's three.
        #[arg(long)]
        model: Option<String>,
        /// Agents start moving (speeds up to 2 towards their targets).
        #[arg(long)]
        moving: bool,
        /// The avoidance margin: plans keep this much more than the distance (m).
        #[arg(long, default_value_t = 0.0)]
        margin: f64,
        /// Encounter slots per agent (0: formation neighbours only keep
        /// their distance); default: `ENCOUNTER_SLOTS`.
        #[arg(long)]
        encounters: Option<usize>,
        /// Output scenario file.
        #[arg(long)]
        out: PathBuf,
    },
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Scenario to measure; without it, a generated swarm of `--agents` agents.
    scenario: Option<PathBuf>,
    #[arg(long, default_value_t = 100)]
    agents: usize,
    /// Obstacles of the generated swarm (default: one per ten agents).
    #[arg(long)]
    obstacles: Option<usize>,
    /// Steps to run (default: the scenario's; 50 for a generated swarm).
    #[arg(long)]
    steps: Option<usize>,
    /// Prediction horizon (default: the scenario's; 5 for a generated swarm).
    #[arg(long)]
    tp: Option<usize>,
    #[command(flatten)]
    solver: SolverArgs,
    /// Also write the figures as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// The shapes of `dsmpc gen swarm`.
#[derive(Clone, Copy, ValueEnum)]
enum Formation {
    /// Rows of sqrt(N) agents along the way.
    Grid,
    /// A circle around the leader.
    Ring,
    /// A single file behind the leader.
    Line,
}

impl Formation {
    fn runtime(self) -> dsmpc::generate::Formation {
        match self {
            Formation::Grid => dsmpc::generate::Formation::Grid,
            Formation::Ring => dsmpc::generate::Formation::Ring,
            Formation::Line => dsmpc::generate::Formation::Line,
        }
    }
}

#[derive(clap::Args)]
struct RunArgs {
    #[command(flatten)]
    run: RunOptions,
    /// dsmpc, mpc-dc, nc-dhcbf, clf-cbf, clf-cbf-relaxed or centralized.
    #[arg(long, value_parser = controller, default_value = "dsmpc")]
    controller: dsmpc::Controller,
    /// Run DSMPC's agents in N processes that exchange over Zenoh on
    /// loopback (the `dsmpc-agent` program, `cargo build --release -p
    /// dsmpc-zenoh`); the records are those of the in-process run.
    #[arg(long)]
    processes: Option<usize>,
    /// With --processes: authenticate every link (one random password per
    /// process in OUT/credentials.txt).
    #[arg(long, requires = "processes", conflicts_with = "tls")]
    authenticate: bool,
    /// With --processes: mutual TLS on every link (one certificate per
    /// process from a CA made for the run, in OUT/tls/).
    #[arg(long, requires = "processes")]
    tls: bool,
    /// With --processes: rounds in real time, one per sampling period, as
    /// on robots.
    #[arg(long, requires = "processes")]
    pace: bool,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

#[derive(clap::Args)]
struct TableArgs {
    /// Scenario file (TOML).
    scenario: PathBuf,
    /// Output directory.
    #[arg(long)]
    out: PathBuf,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Ctrl-C stops a run within a step; what it computed is written.
    dsmpc::interrupt::flag();
    let result = match cli.command {
        Command::Run(args) => run(args),
        Command::Table(args) => table(args),
        Command::Check { scenario } => check(&scenario),
        Command::Models => {
            print!("{}", dsmpc::Catalog::built_in().describe());
            Ok(())
        }
        Command::Gen {
            kind:
                GenKind::Swarm {
                    agents,
                    formation,
                    obstacles,
                    seed,
                    tp,
                    steps,
                    out,
                },
        } => {
            let spec = dsmpc::generate::SwarmSpec {
                agents,
                obstacles,
                seed,
                tp,
                steps,
                formation: formation.runtime(),
            };
            let header =
                format!("# Generated by `dsmpc gen swarm --agents {agents} --obstacles {obstacles} --seed {seed}`.\n");
            let text = header + &dsmpc::generate::swarm(&spec).to_toml();
            std::fs::write(&out, text).map_err(|e| format!("{}: {e}", out.display()))
        }
        Command::Gen {
            kind:
                GenKind::Random {
                    seed,
                    model,
                    moving,
                    margin,
                    encounters,
                    out,
                },
        } => {
            let options = RandomOptions {
                model,
                moving,
                margin,
                encounters,
            };
            gen_random(seed, options, &out)
        }
        Command::Gen {
            kind: GenKind::Task { seed, model, tp, out },
        } => gen_task(seed, &model, tp, &out),
        Command::Gen {
            kind: GenKind::Zoo { out },
        } => gen_zoo(&out),
        Command::Bench(args) => bench(args),
        Command::Zoo {
            dir,
            out,
            on_infeasible,
            solver,
        } => zoo(&dir, &out, on_infeasible, &solver),
        Command::Agent { args } => agent_program(&["agent".to_string()], &args),
    };
    match result {
        Ok(()) if dsmpc::interrupt::interrupted() => {
            eprintln!("interrupted: the records above end at the last finished step");
            ExitCode::from(dsmpc::interrupt::EXIT_INTERRUPTED)
        }
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            match dsmpc::interrupt::interrupted() {
                true => ExitCode::from(dsmpc::interrupt::EXIT_INTERRUPTED),
                false => ExitCode::FAILURE,
            }
        }
    }
}

fn load(path: &Path) -> Result<Problem, String> {
    load_scenario(path, &dsmpc::Catalog::built_in()).map_err(|e| e.to_string())
}

fn gen_task(seed: u64, model: &str, tp: Option<usize>, out: &Path) -> Result<(), String> {
    if tp == Some(0) {
        return Err("--tp: must be at least 1".into());
    }
    let scenario = dsmpc::tasks::formation_task(seed, model, tp).map_err(|e| format!("--model: {e}"))?;
    let tp_option = tp.map_or(String::new(), |t| format!(" --tp {t}"));
    let header = format!("# Generated by `dsmpc gen task --seed {seed} --model {model}{tp_option}`.\n");
    std::fs::write(out, header + &scenario.to_toml()).map_err(|e| format!("{}: {e}", out.display()))
}

fn gen_zoo(out: &Path) -> Result<(), String> {
    output_dir(out)?;
    for (file, scenario) in dsmpc::zoo::zoo_scenarios() {
        let path = out.join(file);
        let text = "# Generated by `dsmpc gen zoo`.\n".to_string() + &scenario.to_toml();
        std::fs::write(&path, text).map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}

fn zoo(dir: &Path, out: &Path, on_infeasible: InfeasiblePolicy, solver: &SolverArgs) -> Result<(), String> {
    let mut settings = RunSettings {
        on_infeasible: on_infeasible.runtime(),
        cancel: dsmpc::interrupt::flag(),
        ..RunSettings::default()
    };
    solver.apply(&mut settings)?;
    output_dir(out)?;
    let rows = dsmpc::zoo::run_zoo(dir, out, &dsmpc::Catalog::built_in(), &settings).map_err(|e| e.to_string())?;
    print!("{}", dsmpc::zoo::markdown(&rows));
    Ok(())
}

fn gen_random(seed: u64, options: RandomOptions, out: &Path) -> Result<(), String> {
    use dsmpc::generate::{random_with, PLANAR_MODELS};
    if let Some(m) = options.model.as_deref().filter(|m| !PLANAR_MODELS.contains(m)) {
        return Err(format!(
            "--model: `{m}` is not a planar model ({})",
            PLANAR_MODELS.join(", ")
        ));
    }
    if !(options.margin.is_finite() && options.margin >= 0.0) {
        return Err(format!("--margin: must be finite and >= 0, found {}", options.margin));
    }
    let mut command = format!("dsmpc gen random --seed {seed}");
    if let Some(m) = &options.model {
        command += &format!(" --model {m}");
    }
    if options.moving {
        command += " --moving";
    }
    if options.margin > 0.0 {
        command += &format!(" --margin {}", options.margin);
    }
    if let Some(n) = options.encounters {
        command += &format!(" --encounters {n}");
    }
    let text = format!("# Generated by `{command}`.\n") + &random_with(seed, &options).to_toml();
    std::fs::write(out, text).map_err(|e| format!("{}: {e}", out.display()))
}

fn output_dir(out: &Path) -> Result<(), String> {
    std::fs::create_dir_all(out).map_err(|e| format!("{}: {e}", out.display()))
}

fn run(args: RunArgs) -> Result<(), String> {
    if args.processes.is_some() {
        if args.controller != dsmpc::Controller::Dsmpc {
            return Err("--processes: only DSMPC runs in separate processes".into());
        }
        // `dsmpc-agent launch` takes run's options, but the controller.
        let mut forwarded = Vec::new();
        let mut raw = std::env::args().skip(2);
        while let Some(arg) = raw.next() {
            match arg.as_str() {
                "--controller" => {
                    raw.next();
                }
                a if a.starts_with("--controller=") => {}
                _ => forwarded.push(arg),
            }
        }
        return agent_program(&["launch".to_string()], &forwarded);
    }
    let (problem, mut settings) = args.run.load()?;
    settings.cancel = dsmpc::interrupt::flag();
    for warning in dsmpc::cli::run_warnings(&problem, &settings) {
        eprintln!("warning: {warning}");
    }
    let (_, metrics) =
        dsmpc::run_and_write(&problem, args.controller, &settings, &args.out).map_err(|e| e.to_string())?;
    println!("{}", metrics.summary());
    if let Some(cause) = &metrics.infeasible_cause {
        println!("  cause: {cause}");
    }
    Ok(())
}

/// Runs the `dsmpc-agent` program (beside this one, else on PATH) with
/// `command` and `args`; its output is this program's.
fn agent_program(command: &[String], args: &[String]) -> Result<(), String> {
    let beside = std::env::current_exe().ok().map(|e| e.with_file_name("dsmpc-agent"));
    let program = beside
        .filter(|p| p.exists())
        .unwrap_or_else(|| PathBuf::from("dsmpc-agent"));
    let mut child = std::process::Command::new(&program)
        .args(command)
        .args(args)
        .spawn()
        .map_err(|e| {
            format!(
                "{}: {e} (agents in separate processes need the dsmpc-agent program: cargo build --release -p dsmpc-zenoh)",
                program.display()
            )
        })?;
    let mut forwarded = false;
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| format!("dsmpc-agent: {e}"))? {
            break status;
        }
        if dsmpc::interrupt::interrupted() && !forwarded {
            dsmpc::interrupt::forward(&mut child);
            forwarded = true;
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let interrupted = status.code() == Some(dsmpc::interrupt::EXIT_INTERRUPTED.into());
    match status.success() || (interrupted && dsmpc::interrupt::interrupted()) {
        true => Ok(()),
        false => Err(format!("dsmpc-agent {}: {status}", command.join(" "))),
    }
}

fn table(args: TableArgs) -> Result<(), String> {
    let problem = load(&args.scenario)?;
    output_dir(&args.out)?;
    let table = dsmpc::table::run_grid(&problem, &args.out, &dsmpc::interrupt::flag())
        .map_err(|e| format!("{}: {e}", args.out.display()))?;
    print!("{}", table);
    Ok(())
}

fn check(path: &Path) -> Result<(), String> {
    let problem = load(path)?;
    print!("{}", dsmpc::describe_problem(&problem));
    Ok(())
}

fn bench(args: BenchArgs) -> Result<(), String> {
    let problem = match &args.scenario {
        Some(path) => load(path)?,
        None => {
            let obstacles = args.obstacles.unwrap_or(args.agents / 10);
            let spec = dsmpc::generate::SwarmSpec {
                agents: args.agents,
                obstacles,
                seed: 1,
                tp: args.tp.unwrap_or(5),
                steps: args.steps.unwrap_or(50),
                formation: dsmpc::generate::Formation::Grid,
            };
            dsmpc::build_scenario(
                dsmpc::generate::swarm(&spec),
                "generated swarm",
                &dsmpc::Catalog::built_in(),
            )
            .map_err(|e| e.to_string())?
        }
    };
    let problem = overridden(problem, args.tp, None, args.steps)?;
    let mut settings = RunSettings {
        cancel: dsmpc::interrupt::flag(),
        ..RunSettings::default()
    };
    args.solver.apply(&mut settings)?;
    let report = dsmpc::bench::bench(&problem, &settings);
    print!("{report}");
    if let Some(path) = &args.json {
        let json = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
        std::fs::write(path, json + "\n").map_err(|e| format!("{}: {e}", path.display()))?;
    }
    Ok(())
}
