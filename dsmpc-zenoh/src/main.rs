//! `dsmpc-agent`: DSMPC agents in separate processes over Zenoh.
//!
//! `dsmpc-agent agent` runs some agents of a scenario; `dsmpc-agent launch`
//! starts N such processes on loopback and writes the run's records;
//! `dsmpc-agent merge` puts together the parts of processes that ran on
//! other hosts; `dsmpc-agent certs` makes a run's certificates for mutual TLS. `dsmpc agent ...` and `dsmpc run ... --processes N` call it.

use clap::{Parser, Subcommand};
use dsmpc::cli::RunOptions;
use dsmpc_zenoh::agent::{self, AgentProcess, Authentication, ProofFiles};
use dsmpc_zenoh::launch::{self, Launch};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "dsmpc-agent",
    version,
    about = "DSMPC agents in separate processes over Zenoh"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Runs the named agents of a scenario and writes this process's part.
    Agent(AgentArgs),
    /// Starts N agent processes on loopback and writes the run's records.
    Launch(LaunchArgs),
    /// Puts the parts of a run's processes together into its records.
    Merge {
        #[command(flatten)]
        run: RunOptions,
        /// The processes' part.bin files.
        #[arg(long = "part", required = true)]
        parts: Vec<PathBuf>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Makes a run's CA and one certificate per host for mutual TLS
    /// (`--tls`): OUT/ca.pem and OUT/ca-key.pem (keep the key off the
    /// hosts), and OUT/NAME/ (ca.pem, cert.pem, key.pem) to copy to each host.
    Certs {
        /// The hosts' names (their users in the owners file; comma-separated or repeated).
        #[arg(long, value_delimiter = ',', required = true)]
        names: Vec<String>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
}

/// `dsmpc-agent agent`: the options of one agent process.
#[derive(Clone, Debug, clap::Args)]
struct AgentArgs {
    #[command(flatten)]
    run: RunOptions,
    /// The agents this process runs, by name (comma-separated or repeated).
    #[arg(long, value_delimiter = ',', required = true)]
    agents: Vec<String>,
    /// Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long)]
    listen: Vec<String>,
    /// Endpoint of another process of the run, e.g. tcp/10.0.0.2:7447 (repeatable).
    #[arg(long)]
    connect: Vec<String>,
    /// Key prefix of the run; every process of a run uses the same one.
    #[arg(long, default_value = "dsmpc/run")]
    prefix: String,
    /// How long a round waits for the reports it needs (ms).
    #[arg(long, default_value_t = 10_000)]
    deadline_ms: u64,
    /// How long the start waits for every agent of the scenario (s).
    #[arg(long, default_value_t = 60)]
    start_timeout_s: u64,
    /// How long a silent peer is taken to be alive (ms, Zenoh's lease):
    /// after it, its agents are lost, and heard again when they come back.
    #[arg(long, default_value_t = 10_000)]
    lease_ms: u64,
    /// Rounds in real time: round k starts k sampling periods (the
    /// scenario's delta) after the start, as a controller on a robot does.
    #[arg(long)]
    pace: bool,
    /// Authenticate as this user, with its password from `--credentials`
    /// (feature `auth`) or its certificate from `--tls` (feature `tls`, the
    /// certificate's common name); it must own `--agents` in `--owners`.
    #[arg(long, requires = "owners")]
    user: Option<String>,
    /// File of the run's users, `user:password` per line: links are accepted
    /// only from them (every host holds every password: for a lab).
    #[arg(long, requires = "user", conflicts_with = "tls")]
    credentials: Option<PathBuf>,
    /// This host's directory of `dsmpc-agent certs` (ca.pem, cert.pem,
    /// key.pem): mutual TLS on every link, over QUIC endpoints only
    /// (`quic/HOST:PORT`).
    #[arg(long, requires = "user")]
    tls: Option<PathBuf>,
    /// Which agents each user of the run speaks for (TOML, `user = ["agent", ...]`):
    /// what arrives under another agent's key from a user is dropped.
    #[arg(long, requires = "user")]
    owners: Option<PathBuf>,
    /// Output directory: part.bin.
    #[arg(long)]
    out: PathBuf,
}

/// `dsmpc-agent launch` (and `dsmpc run --processes N`).
#[derive(Clone, Debug, clap::Args)]
struct LaunchArgs {
    #[command(flatten)]
    run: RunOptions,
    /// Agent processes to start.
    #[arg(long)]
    processes: usize,
    /// Output directory: metrics.json, trajectory.csv, run.svg, replay.html,
    /// and each process's part and log under processes/.
    #[arg(long)]
    out: PathBuf,
    /// The whole run's time bound (s): processes still running then are stopped.
    #[arg(long, default_value_t = 900)]
    timeout_s: u64,
    /// How long a round waits for the reports it needs (ms).
    #[arg(long, default_value_t = 10_000)]
    deadline_ms: u64,
    /// Authenticate every link (feature `auth`): one user per process with a
    /// random password, in DIR/credentials.txt, speaking only for its agents
    /// (DIR/owners.toml).
    #[arg(long, conflicts_with = "tls")]
    authenticate: bool,
    /// Mutual TLS on every link (feature `tls`): one certificate per process
    /// from a CA made for the run (DIR/tls/), speaking only for its agents
    /// (DIR/owners.toml).
    #[arg(long)]
    tls: bool,
    /// Rounds in real time, one per sampling period (each process's `--pace`).
    #[arg(long)]
    pace: bool,
}

fn run_agent(args: AgentArgs) -> Result<String, String> {
    let (problem, mut settings) = args.run.load()?;
    settings.cancel = dsmpc::interrupt::flag();
    let proof = match (args.credentials, args.tls) {
        (Some(file), _) => Some(ProofFiles::Passwords(file)),
        (None, Some(dir)) => Some(ProofFiles::Certificates(dir)),
        (None, None) => None,
    };
    let authentication = match (args.user, proof, args.owners) {
        (Some(user), Some(proof), Some(owners)) => Some(Authentication { user, proof, owners }),
        (Some(_), None, _) => return Err("--user: give --credentials FILE or --tls DIR".into()),
        _ => None,
    };
    let process = AgentProcess {
        agents: args.agents,
        listen: args.listen,
        connect: args.connect,
        prefix: args.prefix,
        deadline: Duration::from_millis(args.deadline_ms),
        start_timeout: Duration::from_secs(args.start_timeout_s),
        lease: Duration::from_millis(args.lease_ms),
        pace: args.pace,
        authentication,
        out: args.out,
    };
    agent::run_agent(&problem, &settings, &process)
}

fn run_launch(args: LaunchArgs) -> Result<String, String> {
    let (problem, _) = args.run.load()?;
    let run = Launch {
        run_args: args.run.to_args(),
        processes: args.processes,
        out: args.out,
        timeout: Duration::from_secs(args.timeout_s),
        deadline: Duration::from_millis(args.deadline_ms),
        authenticate: args.authenticate,
        tls: args.tls,
        pace: args.pace,
        cancel: dsmpc::interrupt::flag(),
    };
    launch::launch(&problem, &run)
}

#[cfg(feature = "tls")]
fn certs(names: &[String], out: &std::path::Path) -> Result<String, String> {
    dsmpc_zenoh::certs::write_certificates(out, names)?;
    Ok(format!(
        "wrote {} (the CA's key: keep it off the hosts) and one directory per host under {}",
        out.join("ca-key.pem").display(),
        out.display()
    ))
}

#[cfg(not(feature = "tls"))]
fn certs(_: &[String], _: &std::path::Path) -> Result<String, String> {
    Err("certificates need dsmpc-agent built with the `tls` feature".into())
}

fn main() -> ExitCode {
    // Zenoh's own log on standard error, as `RUST_LOG` asks (its access
    // control names every message it denies at `debug`).
    zenoh::try_init_log_from_env();
    let result = match Cli::parse().command {
        Command::Agent(args) => run_agent(args),
        Command::Launch(args) => run_launch(args),
        Command::Merge { run, parts, out } => run
            .load()
            .and_then(|(problem, _)| launch::merge_files(&problem, &parts, &out)),
        Command::Certs { names, out } => certs(&names, &out),
    };
    match result {
        Ok(summary) => {
            println!("{summary}");
            match dsmpc::interrupt::interrupted() {
                true => ExitCode::from(dsmpc::interrupt::EXIT_INTERRUPTED),
                false => ExitCode::SUCCESS,
            }
        }
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// Every option of every subcommand has a name of its own, the run's
    /// settings (`dsmpc::cli::RunOptions`) beside the process's options.
    #[test]
    fn the_command_line_is_well_formed() {
        super::Cli::command().debug_assert();
    }
}
