//! The launcher: splits a scenario's agents over N agent processes on
//! loopback, starts them (each listening on its own port and connected to
//! every earlier one), waits for them within a time bound, and puts their
//! parts together into the records an in-process run writes.

#[cfg(feature = "tls")]
use crate::certs::write_certificates;
use crate::owners::Owners;
use crate::records::{merge, notes, Part};
use dsmpc::{interrupt, Cancel, Method, Metrics, Problem, Run};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A run over agent processes on loopback (`dsmpc-agent launch`, `dsmpc
/// run --processes N`).
#[derive(Clone, Debug)]
pub struct Launch {
    /// The arguments every agent process is started with before its own:
    /// the scenario file and the run's options, as `dsmpc-agent agent`
    /// takes them (the processes load the same problem with the same settings).
    pub run_args: Vec<String>,
    /// Agent processes to start.
    pub processes: usize,
    /// Output directory: metrics.json, trajectory.csv, run.svg, replay.html,
    /// and each process's part and log under processes/.
    pub out: PathBuf,
    /// The whole run's time bound: processes still running then are stopped.
    pub timeout: Duration,
    /// How long a round waits for the reports it needs.
    pub deadline: Duration,
    /// Authenticate every link (feature `auth`): one user per process with a
    /// random password, in DIR/credentials.txt, speaking only for its agents
    /// (DIR/owners.toml).
    pub authenticate: bool,
    /// Mutual TLS on every link (feature `tls`): one certificate per process
    /// from a CA made for the run (DIR/tls/), the same owners.
    pub tls: bool,
    /// Rounds in real time, one per sampling period (each process's `--pace`).
    pub pace: bool,
    /// Once set, the processes are interrupted and their parts merged.
    pub cancel: Cancel,
}

/// A random password: 128 bits from the standard library's randomly keyed hasher.
fn password() -> String {
    use std::hash::{BuildHasher, Hasher};
    let half = || {
        let mut h = std::collections::hash_map::RandomState::new().build_hasher();
        h.write_u128(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos()),
        );
        h.finish()
    };
    format!("{:016x}{:016x}", half(), half())
}

#[cfg(not(feature = "tls"))]
fn write_certificates(_: &Path, _: &[String]) -> Result<(), String> {
    Err("--tls: mutual TLS needs dsmpc-agent built with the `tls` feature".into())
}

/// The user of process `p` of an authenticated launch.
fn user(p: usize) -> String {
    format!("process-{p}")
}

/// Writes one `process-<p>:<password>` line per process to `file` (readable by its owner only).
fn write_credentials(file: &Path, processes: usize) -> Result<(), String> {
    let text: String = (0..processes)
        .map(|p| format!("{}:{}\n", user(p), password()))
        .collect();
    std::fs::write(file, text).map_err(|e| format!("{}: {e}", file.display()))?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let owner_only = std::fs::Permissions::from_mode(0o600);
        std::fs::set_permissions(file, owner_only).map_err(|e| format!("{}: {e}", file.display()))?;
    }
    Ok(())
}

/// The agents of each of `processes` processes: contiguous blocks by index.
pub fn partition(agents: usize, processes: usize) -> Vec<Vec<usize>> {
    let size = agents.div_ceil(processes);
    (0..processes)
        .map(|p| (p * size..((p + 1) * size).min(agents)).collect())
        .filter(|v: &Vec<usize>| !v.is_empty())
        .collect()
}

/// Free loopback ports, one per process (released before the processes bind them).
fn free_ports(count: usize) -> std::io::Result<Vec<u16>> {
    let listeners = (0..count)
        .map(|_| std::net::TcpListener::bind("127.0.0.1:0"))
        .collect::<std::io::Result<Vec<_>>>()?;
    listeners.iter().map(|l| Ok(l.local_addr()?.port())).collect()
}

/// Runs the launcher; returns the run's summary line.
pub fn launch(problem: &Problem, args: &Launch) -> Result<String, String> {
    if args.processes == 0 {
        return Err("--processes: at least 1".into());
    }
    if let Some(a) = problem.agents().iter().find(|a| a.name.contains(',')) {
        return Err(format!(
            "agent `{}`: a name with a comma cannot be passed to an agent process",
            a.name
        ));
    }
    let parts = partition(problem.agents().len(), args.processes);
    let ports = free_ports(parts.len()).map_err(|e| format!("loopback ports: {e}"))?;
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    let prefix = format!("dsmpc/{}-{nanos}", std::process::id());
    let exe = std::env::current_exe().map_err(|e| format!("this program's path: {e}"))?;
    let dirs: Vec<PathBuf> = (0..parts.len())
        .map(|p| args.out.join("processes").join(p.to_string()))
        .collect();
    let (credentials, owners) = (args.out.join("credentials.txt"), args.out.join("owners.toml"));
    let tls = args.out.join("tls");
    if args.authenticate || args.tls {
        std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
        let by_user = (parts.iter().enumerate()).map(|(p, agents)| (user(p), agents.clone()));
        let text = Owners::new(by_user.collect()).to_toml(problem);
        std::fs::write(&owners, text).map_err(|e| format!("{}: {e}", owners.display()))?;
    }
    if args.authenticate {
        write_credentials(&credentials, parts.len())?;
    }
    if args.tls {
        write_certificates(&tls, &(0..parts.len()).map(user).collect::<Vec<_>>())?;
    }
    let scheme = if args.tls { "quic" } else { "tcp" };
    let mut children: Vec<Child> = Vec::new();
    for (p, agents) in parts.iter().enumerate() {
        std::fs::create_dir_all(&dirs[p]).map_err(|e| format!("{}: {e}", dirs[p].display()))?;
        let log = std::fs::File::create(dirs[p].join("log.txt")).map_err(|e| format!("{}: {e}", dirs[p].display()))?;
        let names: Vec<&str> = agents.iter().map(|&i| problem.agents()[i].name.as_str()).collect();
        let mut command = Command::new(&exe);
        command
            .arg("agent")
            .args(&args.run_args)
            .args(["--agents", &names.join(",")])
            .args(["--listen", &format!("{scheme}/127.0.0.1:{}", ports[p])])
            .args([
                "--prefix",
                &prefix,
                "--deadline-ms",
                &args.deadline.as_millis().to_string(),
            ])
            .arg("--out")
            .arg(&dirs[p]);
        for port in &ports[..p] {
            command.args(["--connect", &format!("{scheme}/127.0.0.1:{port}")]);
        }
        if args.authenticate {
            command.arg("--credentials").arg(&credentials);
        }
        if args.tls {
            command.arg("--tls").arg(tls.join(user(p)));
        }
        if args.pace {
            command.arg("--pace");
        }
        if args.authenticate || args.tls {
            command.args(["--user", &user(p)]).arg("--owners").arg(&owners);
        }
        let stderr = log.try_clone().map_err(|e| e.to_string())?;
        match command.stdout(log).stderr(stderr).stdin(Stdio::null()).spawn() {
            Ok(child) => children.push(child),
            Err(e) => {
                stop_all(&mut children);
                return Err(format!("starting agent process {p}: {e}"));
            }
        }
    }
    let failures = wait_all(&mut children, args.timeout, &args.cancel);
    if failures.is_empty() {
        let parts: Vec<Part> = (dirs.iter())
            .map(|d| read_part(&d.join("part.bin"), problem))
            .collect::<Result<_, _>>()?;
        return write_merged(problem, &parts, &args.out);
    }
    // The survivors' records are written all the same, the lost agents marked.
    let parts: Vec<Part> = (dirs.iter())
        .filter_map(|d| read_part(&d.join("part.bin"), problem).ok())
        .collect();
    let written = match parts.is_empty() {
        true => "no process wrote its part".to_string(),
        false => match write_merged(problem, &parts, &args.out) {
            Ok(summary) => format!("the others' records are in {}: {summary}", args.out.display()),
            Err(e) => e,
        },
    };
    Err(format!(
        "{} (logs under {}); {written}",
        failures.join("; "),
        args.out.join("processes").display()
    ))
}

fn read_part(file: &Path, problem: &Problem) -> Result<Part, String> {
    let bytes = std::fs::read(file).map_err(|e| format!("{}: {e}", file.display()))?;
    Part::decode(&bytes, problem).map_err(|e| format!("{}: {e}", file.display()))
}

/// Merges `parts` and writes the run's records into `out`; returns the
/// summary and what the records are not (`records::notes`).
pub fn write_merged(problem: &Problem, parts: &[Part], out: &Path) -> Result<String, String> {
    let run: Run = merge(problem, parts).map_err(|e| e.to_string())?;
    let metrics = Metrics::for_controller(problem, &run, Method::Dsmpc);
    dsmpc::write_run(problem, &run, &metrics, out).map_err(|e| e.to_string())?;
    let notes = notes(problem, parts);
    let log = parts.iter().flat_map(|p| &p.log).chain(&notes);
    let text: String = log.map(|l| format!("{l}\n")).collect();
    std::fs::write(out.join("exchange.log"), text).map_err(|e| format!("{}: {e}", out.display()))?;
    Ok(std::iter::once(metrics.summary())
        .chain(notes)
        .collect::<Vec<_>>()
        .join("\n"))
}

/// `dsmpc-agent merge`: the parts of a run whose processes ran elsewhere.
pub fn merge_files(problem: &Problem, files: &[PathBuf], out: &Path) -> Result<String, String> {
    let parts: Vec<Part> = (files.iter())
        .map(|f| read_part(f, problem))
        .collect::<Result<_, _>>()?;
    write_merged(problem, &parts, out)
}

/// Waits for every child until `timeout`; stops the rest then. Once
/// `cancel` is set, passes the interrupt to every child once: each writes
/// its part up to its last round and ends with the interrupted status,
/// which is not a failure. Returns what failed.
fn wait_all(children: &mut [Child], timeout: Duration, cancel: &Cancel) -> Vec<String> {
    let start = Instant::now();
    let mut failures = Vec::new();
    let mut done = vec![false; children.len()];
    let mut forwarded = false;
    while done.iter().any(|d| !d) {
        if cancel.is_cancelled() && !forwarded {
            (children.iter_mut().zip(&done))
                .filter(|(_, d)| !**d)
                .for_each(|(child, _)| interrupt::forward(child));
            forwarded = true;
        }
        for (p, child) in children.iter_mut().enumerate() {
            if done[p] {
                continue;
            }
            match child.try_wait() {
                Ok(Some(status)) => {
                    done[p] = true;
                    let interrupted = forwarded && status.code() == Some(interrupt::EXIT_INTERRUPTED.into());
                    if !status.success() && !interrupted {
                        failures.push(format!("agent process {p} ended with {status}"));
                    }
                }
                Ok(None) => {}
                Err(e) => {
                    done[p] = true;
                    failures.push(format!("agent process {p}: {e}"));
                }
            }
        }
        if start.elapsed() > timeout {
            stop_all(children);
            failures.push(format!("stopped the agent processes after {timeout:?}"));
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    failures
}

fn stop_all(children: &mut [Child]) {
    for child in children.iter_mut() {
        let _ = child.kill();
        let _ = child.wait();
    }
}
