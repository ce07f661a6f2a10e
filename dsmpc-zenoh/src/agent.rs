//! One agent process: runs the named agents of a scenario, exchanging with
//! the other processes over Zenoh, and writes its part of the record
//! (`part.bin`) for the launcher (or `dsmpc-agent merge`) to put together.

use crate::records::Part;
use crate::transport::{credentials, Endpoints, Link, ZenohExchange};
use dsmpc::cli::RunOptions;
use dsmpc::{Distributed, SafetyForm};
use std::path::PathBuf;
use std::time::Duration;

/// `dsmpc-agent agent`: the options of one agent process.
#[derive(Clone, Debug, clap::Args)]
pub struct AgentArgs {
    #[command(flatten)]
    pub run: RunOptions,
    /// The agents this process runs, by name (comma-separated or repeated).
    #[arg(long, value_delimiter = ',', required = true)]
    pub agents: Vec<String>,
    /// Zenoh endpoint to listen on, e.g. tcp/0.0.0.0:7447 (repeatable).
    #[arg(long)]
    pub listen: Vec<String>,
    /// Endpoint of another process of the run, e.g. tcp/10.0.0.2:7447 (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// Key prefix of the run; every process of a run uses the same one.
    #[arg(long, default_value = "dsmpc/run")]
    pub prefix: String,
    /// How long a round waits for the reports it needs (ms).
    #[arg(long, default_value_t = 10_000)]
    pub deadline_ms: u64,
    /// How long the start waits for every agent of the scenario (s).
    #[arg(long, default_value_t = 60)]
    pub start_timeout_s: u64,
    /// Authenticate as this user (feature `auth`), with its password from
    /// `--credentials`; it must own `--agents` in `--owners`.
    #[arg(long, requires_all = ["credentials", "owners"])]
    pub user: Option<String>,
    /// File of the run's users, `user:password` per line: links are accepted
    /// only from them.
    #[arg(long, requires = "user")]
    pub credentials: Option<PathBuf>,
    /// Which agents each user of the run speaks for (TOML, `user = ["agent", ...]`):
    /// what arrives under another agent's key from a user is dropped.
    #[arg(long, requires = "user")]
    pub owners: Option<PathBuf>,
    /// Output directory: part.bin.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs the agent process to its end; returns its summary line.
pub fn run_agent(args: &AgentArgs) -> Result<String, String> {
    let (problem, settings) = args.run.load()?;
    let mut local = Vec::new();
    for name in &args.agents {
        let i = (problem.agents().iter().position(|a| &a.name == name))
            .ok_or_else(|| format!("--agents: no agent `{name}` in {}", args.run.scenario.display()))?;
        if local.contains(&i) {
            return Err(format!("--agents: `{name}` named twice"));
        }
        local.push(i);
    }
    local.sort_unstable();
    let link = Link {
        endpoints: Endpoints {
            listen: args.listen.clone(),
            connect: args.connect.clone(),
            credentials: match (&args.user, &args.credentials, &args.owners) {
                (Some(user), Some(file), Some(owners)) => Some(credentials(file, user, owners, &problem, &local)?),
                _ => None,
            },
        },
        prefix: args.prefix.clone(),
        deadline: Duration::from_millis(args.deadline_ms),
        start_timeout: Duration::from_secs(args.start_timeout_s),
    };
    let exchange = ZenohExchange::join(&problem, local.clone(), link).map_err(|e| e.to_string())?;
    let mut d = Distributed::partition(
        &problem,
        SafetyForm::Dhcbf,
        &settings,
        local.clone(),
        Box::new(exchange),
    );
    for _ in 0..problem.steps() {
        if !d.step() {
            break;
        }
    }
    let (run, log) = d.close();
    for line in &log {
        eprintln!("{line}");
    }
    let steps = run.steps();
    let part = Part { local, run, log };
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let file = args.out.join("part.bin");
    std::fs::write(&file, part.encode()).map_err(|e| format!("{}: {e}", file.display()))?;
    Ok(format!(
        "agents {} ran {steps} steps; {} log lines; wrote {}",
        args.agents.join(","),
        part.log.len(),
        file.display()
    ))
}
