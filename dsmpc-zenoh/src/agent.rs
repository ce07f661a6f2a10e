//! One agent process: runs the named agents of a scenario, exchanging with
//! the other processes over Zenoh, and writes its part of the record
//! (`part.bin`) for the launcher (or `dsmpc-agent merge`) to put together.

use crate::records::Part;
use crate::transport::{credentials, tls_credentials, Endpoints, Link, ZenohExchange};
use dsmpc::{Controller, Method, Problem, RunSettings};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// What one agent process of a run does: which of the scenario's agents
/// it runs, how it reaches the other processes, and where it writes.
#[derive(Clone, Debug)]
pub struct AgentProcess {
    /// The agents this process runs, by name.
    pub agents: Vec<String>,
    /// Zenoh endpoints to listen on, e.g. tcp/0.0.0.0:7447.
    pub listen: Vec<String>,
    /// Endpoints of other processes of the run, e.g. tcp/10.0.0.2:7447.
    pub connect: Vec<String>,
    /// Key prefix of the run; every process of a run uses the same one.
    pub prefix: String,
    /// How long a round waits for the reports it needs.
    pub deadline: Duration,
    /// How long the start waits for every agent of the scenario.
    pub start_timeout: Duration,
    /// How long a silent peer is taken to be alive (Zenoh's lease): after
    /// it, its agents are lost until their tokens come again.
    pub lease: Duration,
    /// Rounds in real time, one per sampling period, as on a robot.
    pub pace: bool,
    /// Authenticate as this user (feature `auth`).
    pub authentication: Option<Authentication>,
    /// Output directory: part.bin.
    pub out: PathBuf,
}

/// Who an agent process is, and who the run's users are.
#[derive(Clone, Debug)]
pub struct Authentication {
    /// The user this process authenticates as (under TLS its certificate's
    /// common name); it must own the process's agents.
    pub user: String,
    /// How it proves it.
    pub proof: ProofFiles,
    /// Which agents each user speaks for (TOML, `user = ["agent", ...]`).
    pub owners: PathBuf,
}

/// Where a process's proof of who it is lies.
#[derive(Clone, Debug)]
pub enum ProofFiles {
    /// File of the run's users, `user:password` per line: links are
    /// accepted only from them (feature `auth`; every host holds every
    /// password: for a lab).
    Passwords(PathBuf),
    /// A host's directory of `dsmpc-agent certs`: mutual TLS (feature `tls`).
    Certificates(PathBuf),
}

/// Runs the agent process to its end; returns its summary line.
pub fn run_agent(problem: &Problem, settings: &RunSettings, args: &AgentProcess) -> Result<String, String> {
    if let Some(a) = problem.agents().iter().find(|a| a.plant.is_some()) {
        return Err(format!(
            "agent `{}` has a plant that is not its model: plants are simulated in one process \
             (`dsmpc run` without --processes); an agent process steps the model",
            a.name
        ));
    }
    let mut local = Vec::new();
    for name in &args.agents {
        let i = (problem.agents().iter().position(|a| &a.name == name))
            .ok_or_else(|| format!("--agents: no agent `{name}` in scenario `{}`", problem.name()))?;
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
            credentials: match &args.authentication {
                Some(a) => Some(match &a.proof {
                    ProofFiles::Passwords(file) => credentials(file, &a.user, &a.owners, problem, &local)?,
                    ProofFiles::Certificates(dir) => tls_credentials(dir, &a.user, &a.owners, problem, &local)?,
                }),
                None => None,
            },
        },
        prefix: args.prefix.clone(),
        deadline: args.deadline,
        start_timeout: args.start_timeout,
        lease: args.lease,
        // The plan's Tp + 1 states and the backup tail's, and x(t+1) before them.
        commitment_stages: problem.tuning().tp + settings.iteration.backup_steps + 2,
    };
    let exchange = ZenohExchange::join(problem, local.clone(), link).map_err(|e| e.to_string())?;
    let mut controller = Controller::of_agents(problem, Method::Dsmpc, settings, local.clone(), Box::new(exchange))?;
    // Paced, round k starts k sampling periods after the start barrier; a
    // process that fell behind (stalled, or lost and back) runs its rounds
    // without waiting until it is on time again.
    let (start, period) = (Instant::now(), Duration::from_secs_f64(problem.delta()));
    for k in 0..problem.steps() {
        if args.pace {
            let due = start + period.mul_f64(k as f64);
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
        }
        if !controller.advance() {
            break;
        }
    }
    let (run, log) = controller.close();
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
