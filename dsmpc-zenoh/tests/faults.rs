//! Faults between agent processes on loopback, each bounded in time and
//! stopping every process it starts: messages that are malformed, forged
//! under another agent's key, duplicated or late are rejected with a
//! logged reason and change nothing; a killed process is reported lost by
//! the others, which finish the run. (A second copy that arrives while its
//! round still waits is dropped as such; one that arrives later, as late.)

use dsmpc::{EstimateReport, PlanReport};
use dsmpc_zenoh::records::Part;
use dsmpc_zenoh::wire::{encode, Message};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::channel;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// Every test's bound.
const BOUND: Duration = Duration::from_secs(120);

fn scenario() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-3v.toml")
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Processes of one run, stopped when dropped.
struct Run {
    children: Vec<Child>,
    dirs: Vec<PathBuf>,
    ports: Vec<u16>,
    prefix: String,
    /// `tcp`, or `quic` for a run over mutual TLS.
    scheme: &'static str,
}

impl Drop for Run {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Starts one agent process per group of agent names.
fn start(name: &str, groups: &[&str], deadline_ms: u64) -> Run {
    start_with(name, &scenario(), groups, deadline_ms, &vec![None; groups.len()], &[])
}

/// A process's user, how it proves it (`--credentials FILE` or `--tls
/// DIR`, with its path) and the run's owners file.
type Login<'a> = (&'a str, (&'a str, &'a Path), &'a Path);

/// [`start`] on `scenario`, each process with its login, if any, and the
/// further agent `options`: process p's `options[p]`, or the first for all
/// when there are fewer.
fn start_with(
    name: &str,
    scenario: &Path,
    groups: &[&str],
    deadline_ms: u64,
    logins: &[Option<Login>],
    options: &[&[&str]],
) -> Run {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("zenoh-faults-{name}"));
    let _ = std::fs::remove_dir_all(&out);
    let ports: Vec<u16> = groups.iter().map(|_| free_port()).collect();
    let prefix = format!("dsmpc-test/{name}-{}", std::process::id());
    let tls = logins.iter().flatten().any(|(_, (flag, _), _)| *flag == "--tls");
    let scheme = if tls { "quic" } else { "tcp" };
    let mut run = Run {
        children: Vec::new(),
        dirs: Vec::new(),
        ports: ports.clone(),
        prefix: prefix.clone(),
        scheme,
    };
    for (p, agents) in groups.iter().enumerate() {
        let dir = out.join(p.to_string());
        std::fs::create_dir_all(&dir).unwrap();
        let log = std::fs::File::create(dir.join("log.txt")).unwrap();
        let mut command = Command::new(env!("CARGO_BIN_EXE_dsmpc-agent"));
        command
            .arg("agent")
            .arg(scenario)
            .args(["--agents", agents, "--prefix", &prefix])
            .args(["--listen", &format!("{scheme}/127.0.0.1:{}", ports[p])])
            .args(["--deadline-ms", &deadline_ms.to_string(), "--start-timeout-s", "30"])
            .args(options.get(p).or(options.first()).copied().unwrap_or_default())
            .arg("--out")
            .arg(&dir);
        for port in &ports[..p] {
            command.args(["--connect", &format!("{scheme}/127.0.0.1:{port}")]);
        }
        if let Some((user, (flag, proof), owners)) = logins[p] {
            command.args(["--user", user]).arg(flag).arg(proof);
            command.arg("--owners").arg(owners);
        }
        let err = log.try_clone().unwrap();
        run.children
            .push(command.stdout(log).stderr(err).stdin(Stdio::null()).spawn().unwrap());
        run.dirs.push(dir);
    }
    run
}

/// How the test's own session proves who it is.
#[derive(Clone, Copy)]
enum Access<'a> {
    /// A user and the file of its password.
    Password(&'a str, &'a Path),
    /// A directory of `dsmpc-agent certs` (ca.pem, cert.pem, key.pem).
    Certificate(&'a Path),
}

/// A Zenoh session of the test itself, connected to every process of
/// `run`, authenticated as `access` says, if given.
fn session_with(run: &Run, access: Option<Access>) -> zenoh::Session {
    // Linked at once, not after a connection retry's back-off: wait until
    // every process listens (on TCP; a QUIC link is retried until it opens).
    for port in run.ports.iter().filter(|_| run.scheme == "tcp") {
        let until = Instant::now() + Duration::from_secs(30);
        while std::net::TcpStream::connect(("127.0.0.1", *port)).is_err() {
            assert!(Instant::now() < until, "port {port} never listened");
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let mut c = zenoh::Config::default();
    let endpoints: Vec<String> = (run.ports.iter())
        .map(|p| format!("{}/127.0.0.1:{p}", run.scheme))
        .collect();
    c.insert_json5("mode", "\"peer\"").unwrap();
    c.insert_json5("connect/endpoints", &serde_json::to_string(&endpoints).unwrap())
        .unwrap();
    c.insert_json5("listen/endpoints", "[]").unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("scouting/delay", "0").unwrap();
    match access {
        Some(Access::Password(user, password)) => {
            c.insert_json5("transport/auth/usrpwd/user", &format!("{user:?}"))
                .unwrap();
            let password = std::fs::read_to_string(password).unwrap();
            c.insert_json5("transport/auth/usrpwd/password", &format!("{:?}", password.trim()))
                .unwrap();
        }
        Some(Access::Certificate(dir)) => {
            let file = |f: &str| format!("{:?}", dir.join(f).to_string_lossy());
            let tls = "transport/link/tls";
            c.insert_json5(&format!("{tls}/root_ca_certificate"), &file(dsmpc_zenoh::CA))
                .unwrap();
            c.insert_json5(&format!("{tls}/connect_private_key"), &file(dsmpc_zenoh::KEY))
                .unwrap();
            c.insert_json5(&format!("{tls}/connect_certificate"), &file(dsmpc_zenoh::CERTIFICATE))
                .unwrap();
            c.insert_json5(&format!("{tls}/verify_name_on_connect"), "false")
                .unwrap();
            // Without it Zenoh presents no client certificate.
            c.insert_json5(&format!("{tls}/enable_mtls"), "true").unwrap();
        }
        None => {}
    }
    let session = zenoh::open(c).wait().unwrap();
    // A QUIC link is not waited for above: wait (a while) until the
    // processes are peers (a session they refuse never links).
    let until = Instant::now() + Duration::from_secs(5);
    while run.scheme == "quic" && Instant::now() < until && session.info().peers_zid().wait().count() < run.ports.len()
    {
        std::thread::sleep(Duration::from_millis(10));
    }
    session
}

fn observer(run: &Run) -> zenoh::Session {
    session_with(run, None)
}

/// Waits, within [`BOUND`] of `started`, until agent index `agent`'s plan
/// for step `step` or a later one is heard; returns its step.
fn plan_heard(run: &Run, agent: usize, step: usize, started: Instant) -> usize {
    let session = observer(run);
    let (tx, seen) = channel::<Vec<u8>>();
    let _sub = session
        .declare_subscriber(format!("{}/plan/{agent}", run.prefix))
        .callback(move |s| {
            let _ = tx.send(s.payload().to_bytes().into_owned());
        })
        .wait()
        .unwrap();
    loop {
        assert!(
            started.elapsed() < BOUND,
            "agent index {agent} never reached step {step}"
        );
        let bytes = seen.recv_timeout(BOUND).unwrap();
        match dsmpc_zenoh::wire::decode(&bytes) {
            Ok(m) if m.step() >= step => return m.step(),
            _ => {}
        }
    }
}

/// Whether every process has ended, by the bound.
fn ended(run: &mut Run, start: Instant) -> bool {
    assert!(start.elapsed() < BOUND, "the run took more than {BOUND:?}");
    run.children.iter_mut().all(|c| c.try_wait().unwrap().is_some())
}

/// The parts of `run` (on paper-3v), merged, are the in-process run's.
fn assert_records_are_the_in_process_runs(run: &Run) {
    let problem = dsmpc::load_scenario(&scenario(), &dsmpc::Catalog::built_in()).unwrap();
    let parts = parts_of(&run.dirs, &problem);
    let apart = dsmpc_zenoh::records::merge(&problem, &parts).unwrap();
    let alone = dsmpc::run_controller(&problem, dsmpc::Method::Dsmpc, &Default::default());
    assert_eq!(apart.states, alone.states);
}

/// The parts the processes of `dirs` wrote.
fn parts_of(dirs: &[PathBuf], problem: &dsmpc::Problem) -> Vec<Part> {
    (dirs.iter())
        .map(|d| Part::decode(&std::fs::read(d.join("part.bin")).unwrap(), problem).unwrap())
        .collect()
}

fn log_of(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("log.txt")).unwrap_or_default()
}

#[test]
fn bad_messages_are_rejected_with_a_reason_and_change_nothing() {
    let started = Instant::now();
    let mut run = start("bad", &["1", "2,3"], 10_000);
    let session = observer(&run);
    let (tx, seen) = channel::<(String, Vec<u8>)>();
    let _sub = session
        .declare_subscriber(format!("{}/**", run.prefix))
        .callback(move |s| {
            let _ = tx.send((s.key_expr().as_str().to_string(), s.payload().to_bytes().into_owned()));
        })
        .wait()
        .unwrap();
    let plan_of_0 = format!("{}/plan/0", run.prefix);
    // Agent 2 (index 1) is heard by agent 1's process.
    let estimate_of_1 = format!("{}/estimate/1", run.prefix);
    let put = |key: &str, bytes: Vec<u8>| session.put(key, bytes).wait().unwrap();
    let far = 1_000_000;
    let estimate = |states: Vec<f64>| Message::Estimate {
        step: far,
        report: EstimateReport {
            agent: 1,
            states,
            inputs: vec![0.0; 10],
            applied: vec![0.0; 2],
            commitment: Vec::new(),
        },
    };
    let mut kept: Vec<(String, Vec<u8>)> = Vec::new();
    // What this session has put comes back to it: each message is copied once.
    let mut copied = std::collections::HashSet::new();
    while !ended(&mut run, started) {
        // Every real message twice, and an old one again (late).
        while let Ok((key, bytes)) = seen.try_recv() {
            let agents_message = key.contains("/plan/") || key.contains("/estimate/");
            if agents_message && copied.insert(bytes.clone()) {
                put(&key, bytes.clone());
                kept.push((key, bytes));
            }
        }
        if kept.len() > 6 {
            let (key, bytes) = kept.remove(0);
            put(&key, bytes);
        }
        put(&plan_of_0, b"garbage".to_vec());
        let mut version = encode(&estimate(vec![0.0; 24]));
        version[4] = 9;
        put(&estimate_of_1, version);
        put(&estimate_of_1, encode(&estimate(vec![f64::NAN; 24])));
        put(&estimate_of_1, encode(&estimate(vec![0.0; 5])));
        // Well-formed, but for a round far ahead.
        put(&estimate_of_1, encode(&estimate(vec![0.0; 24])));
        let forged = Message::Plan {
            step: far,
            report: PlanReport {
                agent: 1,
                terminal: vec![0.0; 4],
                stop: None,
                candidate: Vec::new(),
            },
        };
        put(&plan_of_0, encode(&forged));
        std::thread::sleep(Duration::from_millis(2));
    }
    for (p, c) in run.children.iter_mut().enumerate() {
        assert!(c.wait().unwrap().success(), "process {p}:\n{}", log_of(&run.dirs[p]));
    }
    // The records are those of the run without the noise.
    assert_records_are_the_in_process_runs(&run);
    let logs: String = run.dirs.iter().map(|d| log_of(d)).collect();
    for reason in [
        "bad magic",
        "encoding version 9",
        "non-finite values",
        "where 24 belong",
        "names agent 1 but was published under agent 0's key",
        "too far ahead",
        "late message",
    ] {
        assert!(
            logs.contains(reason),
            "no `{reason}` in the logs:\n{}",
            &logs[..logs.len().min(3000)]
        );
    }
}

#[test]
fn a_killed_process_is_reported_and_the_others_finish() {
    let started = Instant::now();
    let mut run = start("killed", &["1", "2", "3"], 2_000);
    // Kill agent 3's process (index 2) once it has reported step 20.
    plan_heard(&run, 2, 20, started);
    run.children[2].kill().unwrap();
    run.children[2].wait().unwrap();
    while !ended(&mut run, started) {
        std::thread::sleep(Duration::from_millis(20));
    }
    for p in 0..2 {
        let status = run.children[p].wait().unwrap();
        let log = log_of(&run.dirs[p]);
        assert!(status.success(), "process {p}:\n{log}");
        assert!(
            log.contains("agent `3` lost"),
            "process {p} did not report agent 3:\n{log}"
        );
        assert!(run.dirs[p].join("part.bin").exists());
    }
    // The survivors' records, written with what they heard of agent 3.
    let problem = dsmpc::load_scenario(&scenario(), &dsmpc::Catalog::built_in()).unwrap();
    let parts = parts_of(&run.dirs[..2], &problem);
    let out = run.dirs[0].join("merged");
    let summary = dsmpc_zenoh::launch::write_merged(&problem, &parts, &out).unwrap();
    let note = "agent `3`: its process left no record; its states are what the others heard of it, to step ";
    let last: usize = (summary.lines())
        .find_map(|l| l.strip_prefix(note)?.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("{summary}"));
    assert!(last >= 20, "{summary}");
    let merged = dsmpc_zenoh::records::merge(&problem, &parts).unwrap();
    assert_eq!(merged.steps(), problem.steps(), "the survivors stopped");
    assert!(merged.states[last][2].iter().all(|v| v.is_finite()));
    assert!(merged.states[last + 1][2].iter().all(|v| v.is_nan()));
    for file in [
        "metrics.json",
        "trajectory.csv",
        "run.svg",
        "replay.html",
        "exchange.log",
    ] {
        assert!(out.join(file).exists(), "no {file}");
    }
    let metrics: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    assert!(metrics["min_d"].as_f64().is_some_and(|d| d >= -1e-9), "{metrics}");
    assert!(metrics["act_mean_s"].as_f64().is_some(), "{metrics}");
}

/// Publishes, until `run` ends, estimates of agent `2` (index 1) for the
/// next two rounds of the run (followed from its plan reports) from a
/// session with the given user and password file (if any): well-formed and
/// finite, so a run that took one in would change. Under `keys`: its
/// canonical key and any other spellings of it, each also deleted; with
/// liveliness tokens of agents `2` and `3` declared under `tokens`.
fn forge_estimates(run: &mut Run, started: Instant, access: Option<Access>, keys: &[&str], tokens: &[&str]) {
    let session = session_with(run, access);
    let _tokens: Vec<_> = (tokens.iter())
        .map(|t| {
            session
                .liveliness()
                .declare_token(format!("{}/{t}", run.prefix))
                .wait()
                .unwrap()
        })
        .collect();
    let now = std::sync::Arc::new(std::sync::atomic::AtomicUsize::new(0));
    let seen = now.clone();
    let _plans = session
        .declare_subscriber(format!("{}/plan/*", run.prefix))
        .callback(move |s| {
            if let Ok(m) = dsmpc_zenoh::wire::decode(&s.payload().to_bytes()) {
                seen.fetch_max(m.step(), std::sync::atomic::Ordering::Relaxed);
            }
        })
        .wait()
        .unwrap();
    let keys: Vec<String> = keys.iter().map(|k| format!("{}/{k}", run.prefix)).collect();
    while !ended(run, started) {
        let step = now.load(std::sync::atomic::Ordering::Relaxed);
        for step in [step + 1, step + 2] {
            let forged = Message::Estimate {
                step,
                report: EstimateReport {
                    agent: 1,
                    states: vec![0.5; 24],
                    inputs: vec![0.0; 10],
                    applied: vec![0.0; 2],
                    commitment: Vec::new(),
                },
            };
            for key in &keys {
                session.put(key, encode(&forged)).wait().unwrap();
                session.delete(key).wait().unwrap();
            }
        }
        std::thread::sleep(Duration::from_micros(200));
    }
}

/// Steps of the runs with a forger: long enough for it to be heard.
const FORGED_STEPS: usize = 1500;

/// Who forges agent `2`'s estimates.
#[derive(Clone, Copy, PartialEq)]
enum Forger {
    /// A session of a run without authentication.
    Open,
    /// A session with a wrong password for a user of an authenticated run.
    WrongPassword,
    /// The user of the process that runs agent `1`, with its password.
    Impostor,
    /// Under mutual TLS: a certificate of another CA, with the common name
    /// of the process that runs agent `1`.
    Stranger,
    /// Under mutual TLS: the certificate of the process that runs agent `1`.
    TlsImpostor,
}

/// Starts paper-3v over two processes (agent `1`; agents `2`, `3`), with
/// `--authenticate`-style credentials and owners unless the forger is
/// `Open`, forges estimates, and returns whether the run's states are those
/// of the run without the forger.
fn run_with_forger(name: &str, forger: Forger) -> bool {
    let started = Instant::now();
    let file = |what: &str, text: &str| {
        let path = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("zenoh-faults-{name}-{what}"));
        std::fs::write(&path, text).unwrap();
        path
    };
    let credentials = file("credentials.txt", "process-0:secret-zero\nprocess-1:secret-one\n");
    let owners = file("owners.toml", "process-0 = [\"1\"]\nprocess-1 = [\"2\", \"3\"]\n");
    let users = ["process-0", "process-1"];
    let tls = matches!(forger, Forger::Stranger | Forger::TlsImpostor);
    let certificates = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("zenoh-faults-{name}-tls"));
    let strangers = certificates.join("elsewhere");
    if tls {
        dsmpc_zenoh::certs::write_certificates(&certificates, &users.map(String::from)).unwrap();
        dsmpc_zenoh::certs::write_certificates(&strangers, &["process-0".to_string()]).unwrap();
    }
    let proofs: Vec<PathBuf> = (0..2).map(|p| certificates.join(users[p])).collect();
    let logins: Vec<Option<Login>> = (0..2)
        .map(|p| match tls {
            true => Some((users[p], ("--tls", proofs[p].as_path()), owners.as_path())),
            false => (forger != Forger::Open).then_some((
                users[p],
                ("--credentials", credentials.as_path()),
                owners.as_path(),
            )),
        })
        .collect();
    let steps = FORGED_STEPS.to_string();
    let mut run = start_with(
        name,
        &scenario(),
        &["1", "2,3"],
        10_000,
        &logins,
        &[&["--steps", &steps]],
    );
    let password = match forger {
        Forger::WrongPassword => Some(file("password", "guess")),
        Forger::Impostor => Some(file("password", "secret-zero")),
        _ => None,
    };
    let stranger = strangers.join("process-0");
    let access = match forger {
        Forger::Open => None,
        Forger::WrongPassword | Forger::Impostor => password.as_deref().map(|p| Access::Password("process-0", p)),
        Forger::Stranger => Some(Access::Certificate(&stranger)),
        Forger::TlsImpostor => Some(Access::Certificate(&proofs[0])),
    };
    // The owner of agent `1` also tries every other spelling of agent `2`'s
    // key (`parse::<usize>` would read `01` and `+1` as 1) and fakes the
    // tokens of agents `2` and `3` (a false start or a false loss).
    let (keys, tokens): (&[&str], &[&str]) = match forger {
        Forger::Impostor | Forger::TlsImpostor => (
            &["estimate/1", "estimate/01", "estimate/+1", "plan/01", "ready/01"],
            &["alive/1", "alive/01", "alive/+2", "done/1", "done/02"],
        ),
        _ => (&["estimate/1"], &[]),
    };
    forge_estimates(&mut run, started, access, keys, tokens);
    for (p, c) in run.children.iter_mut().enumerate() {
        assert!(c.wait().unwrap().success(), "process {p}:\n{}", log_of(&run.dirs[p]));
    }
    let problem = dsmpc::load_scenario(&scenario(), &dsmpc::Catalog::built_in()).unwrap();
    let problem = problem.with_steps(FORGED_STEPS);
    let parts = parts_of(&run.dirs, &problem);
    let apart = dsmpc_zenoh::records::merge(&problem, &parts).unwrap();
    let alone = dsmpc::run_controller(&problem, dsmpc::Method::Dsmpc, &Default::default());
    let log = log_of(&run.dirs[0]) + &log_of(&run.dirs[1]);
    if matches!(forger, Forger::Impostor | Forger::TlsImpostor) {
        assert!(
            log.contains("not a key of this run"),
            "the other spellings were not rejected:\n{log}"
        );
    }
    if forger == Forger::Open {
        // The forged estimates and agent `2`'s own for one round differ:
        // whichever came second is a security event, not a harmless copy.
        assert!(log.contains("conflicting copies"), "no conflicting copy logged:\n{log}");
    }
    apart.states == alone.states
}

#[test]
fn without_credentials_no_forged_estimate_is_used() {
    // Without authentication the forger's estimates change the run ...
    assert!(
        !run_with_forger("open", Forger::Open),
        "the forged estimates changed nothing: the test cannot fail"
    );
    // ... with it (and a wrong password) not one gets in.
    assert!(
        run_with_forger("closed", Forger::WrongPassword),
        "a forged estimate was used"
    );
}

#[test]
fn a_user_of_the_run_cannot_speak_for_another_users_agent() {
    // Linked with valid credentials, but agent `2` belongs to the other user.
    assert!(
        run_with_forger("impostor", Forger::Impostor),
        "an estimate published by the owner of another agent was used"
    );
}

#[test]
fn under_mutual_tls_no_host_speaks_for_another_hosts_agent() {
    // A certificate of another CA cannot link ...
    assert!(
        run_with_forger("stranger", Forger::Stranger),
        "a forged estimate from a certificate of another CA was used"
    );
    // ... and the host that runs agent `1`, linked with its own
    // certificate, cannot speak for agent `2` (access rules by common name).
    assert!(
        run_with_forger("tls-impostor", Forger::TlsImpostor),
        "an estimate published by another host's certificate was used"
    );
}

/// Steps of the stalled run: long enough for the test's session to join
/// before the run is past the step it waits for.
const STALLED_STEPS: usize = 150;

/// A 16-agent swarm with inter-agent avoidance (`tests/tests/partition.rs`
/// loses reports in it), written for the agent processes.
fn swarm_of_16(name: &str) -> (PathBuf, dsmpc::Problem) {
    let spec = dsmpc::generate::SwarmSpec {
        agents: 16,
        obstacles: 3,
        seed: 2,
        tp: 5,
        steps: STALLED_STEPS,
        formation: dsmpc::generate::Formation::Grid,
    };
    let file = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("zenoh-faults-{name}.toml"));
    std::fs::write(&file, dsmpc::generate::swarm(&spec).to_toml()).unwrap();
    let problem = dsmpc::load_scenario(&file, &dsmpc::Catalog::built_in()).unwrap();
    (file, problem)
}

/// The agents of [`swarm_of_16`] of its two processes: a8..a15, then a0..a7.
fn swarm_halves() -> [String; 2] {
    let names = |r: std::ops::Range<usize>| r.map(|i| format!("a{i}")).collect::<Vec<_>>().join(",");
    [names(8..16), names(0..8)]
}

/// Stops process `p` of `run` for `pause`, lets it go on, and waits for
/// every process to end well.
#[cfg(unix)]
fn stall_and_finish(run: &mut Run, p: usize, pause: Duration, started: Instant) {
    let pid = run.children[p].id().to_string();
    let signal = |name: &str| assert!(Command::new("kill").args([name, &pid]).status().unwrap().success());
    signal("-STOP");
    std::thread::sleep(pause);
    signal("-CONT");
    while !ended(run, started) {
        std::thread::sleep(Duration::from_millis(20));
    }
    for (p, c) in run.children.iter_mut().enumerate() {
        assert!(c.wait().unwrap().success(), "process {p}:\n{}", log_of(&run.dirs[p]));
    }
}

/// The steps of `log`'s lines that contain `what`.
fn steps_of(log: &str, what: &str) -> Vec<usize> {
    (log.lines())
        .filter(|l| l.contains(what))
        .filter_map(|l| l.strip_prefix("step ")?.split(':').next()?.parse().ok())
        .collect()
}

#[cfg(unix)]
#[test]
fn a_stalled_process_is_heard_as_stale_estimates_agents_stay_apart_and_it_catches_up() {
    let started = Instant::now();
    let (file, problem) = swarm_of_16("stalled");
    // The second process runs a0..a7, whose estimates the first's agents
    // follow (edges run from lower to higher indices): stale ones move
    // their formation targets, not only rows that cannot bind.
    let halves = swarm_halves();
    let groups = [halves[0].as_str(), halves[1].as_str()];
    let mut run = start_with("stalled", &file, &groups, 250, &[None, None], &[&["--rti"]]);
    // Stop the second process for 2.5 s (10 deadlines) once it has reported step 10 (or later).
    let stalled_at = plan_heard(&run, 0, 10, started);
    assert!(stalled_at + 40 < STALLED_STEPS, "joined too late, at step {stalled_at}");
    stall_and_finish(&mut run, 1, Duration::from_millis(2500), started);
    // The first process went on without the second's estimates ...
    let log = log_of(&run.dirs[0]);
    let missing = steps_of(&log, ": no estimate report");
    assert!(missing.len() >= 3, "few stale rounds:\n{log}");
    // ... until the second caught up: the rounds after are heard in time.
    let caught_up = stalled_at + 20;
    assert!(
        missing.iter().all(|&t| t < caught_up),
        "not caught up by step {caught_up}:\n{log}"
    );
    let parts = parts_of(&run.dirs, &problem);
    let apart = dsmpc_zenoh::records::merge(&problem, &parts).unwrap();
    assert_eq!(apart.steps(), STALLED_STEPS, "the run stopped");
    let mut rti = dsmpc::RunSettings::default();
    rti.iteration.real_time = true;
    let alone = dsmpc::run_controller(&problem, dsmpc::Method::Dsmpc, &rti);
    assert_ne!(apart.states, alone.states, "the stale estimates changed nothing");
    // Every avoiding pair at least its distance apart at every step.
    let m = dsmpc::Metrics::of(&problem, &apart, "dsmpc", None, None);
    assert!(m.min_agent_d.unwrap() >= -1e-9, "min agent d {:?}", m.min_agent_d);
}

#[cfg(unix)]
#[test]
fn a_process_lost_and_back_is_heard_again_and_catches_up() {
    // Paced rounds (0.1 s) with a lease of 1 s: the process of a0..a7 of a
    // swarm with avoidance, stopped for 2 s (twice the lease), is lost to the other; when it
    // goes on, the other hears its tokens again, and it finds the other gone
    // on, runs its rounds without waiting until it is on time, and is
    // heard in time again. Every avoiding pair stays apart throughout.
    let started = Instant::now();
    let (file, problem) = swarm_of_16("back");
    let options: &[&str] = &["--pace", "--lease-ms", "1000", "--steps", "100", "--rti"];
    let halves = swarm_halves();
    let groups = [halves[0].as_str(), halves[1].as_str()];
    let mut run = start_with("back", &file, &groups, 250, &[None, None], &[options]);
    plan_heard(&run, 0, 15, started);
    stall_and_finish(&mut run, 1, Duration::from_millis(2000), started);
    let log = log_of(&run.dirs[0]);
    let lost = steps_of(&log, "agent `a0` lost");
    let back = steps_of(&log, "agent `a0` back");
    assert!(lost.len() == 1 && back.len() == 1 && lost[0] < back[0], "{log}");
    // Heard in time again within two rounds of its return.
    let missing = steps_of(&log, "report of agent `a0` within");
    assert!(missing.iter().all(|&t| t <= back[0] + 2), "{log}");
    let log = log_of(&run.dirs[1]);
    assert!(log.contains("caught up with agent `a8`"), "{log}");
    let apart = dsmpc_zenoh::records::merge(&problem, &parts_of(&run.dirs, &problem)).unwrap();
    assert_eq!(apart.steps(), 100, "the run stopped");
    let m = dsmpc::Metrics::of(&problem, &apart, "dsmpc", None, None);
    assert!(m.min_agent_d.unwrap() >= -1e-9, "min agent d {:?}", m.min_agent_d);
    assert!(m.min_d.unwrap() >= -1e-9, "min d {:?}", m.min_d);
}

#[test]
fn a_process_that_has_finished_is_not_awaited() {
    // Agent `1`'s process runs 30 steps, the other 60: from step 30 on it
    // hears nothing from agent `1`, whose `done` token says why. It waits
    // out the deadline (5 s) of the round in which the token comes (the
    // last reports sent before it may still be on their way), then goes on
    // at once instead of waiting out every later round's.
    let started = Instant::now();
    let options: [&[&str]; 2] = [&["--steps", "30"], &["--steps", "60"]];
    let mut run = start_with("finished", &scenario(), &["1", "2,3"], 5_000, &[None, None], &options);
    while !ended(&mut run, started) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let log = log_of(&run.dirs[1]);
    assert!(log.contains("agent `1` has finished; not awaited any more"), "{log}");
    assert!(log.matches("no plan report").count() <= 1, "{log}");
    // Parts of 30 and 60 steps: the records end with the shorter, and say why.
    let problem = dsmpc::load_scenario(&scenario(), &dsmpc::Catalog::built_in()).unwrap();
    let parts = parts_of(&run.dirs, &problem);
    assert_eq!(dsmpc_zenoh::records::merge(&problem, &parts).unwrap().steps(), 30);
    let notes = dsmpc_zenoh::records::notes(&problem, &parts);
    assert!(
        notes.iter().any(|n| n.contains("disagree on how the run ended")),
        "{notes:?}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "took {:?}",
        started.elapsed()
    );
}

/// Runs `run` to its end, reading each process's peak resident memory
/// (VmHWM, kB) while it lives.
fn peak_memory_to_the_end(run: &mut Run, started: Instant) -> Vec<u64> {
    let mut peak = vec![0; run.children.len()];
    while !ended(run, started) {
        for (p, c) in run.children.iter().enumerate() {
            let status = std::fs::read_to_string(format!("/proc/{}/status", c.id())).unwrap_or_default();
            let kb = (status.lines().find_map(|l| l.strip_prefix("VmHWM:")))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok());
            peak[p] = peak[p].max(kb.unwrap_or(0));
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    peak
}

#[test]
fn a_flood_of_large_payloads_from_the_start_changes_nothing_and_memory_stays_bounded() {
    let started = Instant::now();
    let mut quiet = start("flood-quiet", &["1", "2,3"], 10_000);
    let undisturbed = peak_memory_to_the_end(&mut quiet, started);

    let mut run = start("flood", &["1", "2,3"], 10_000);
    let session = observer(&run);
    let (plan_of_1, estimate_of_1) = (format!("{}/plan/1", run.prefix), format!("{}/estimate/1", run.prefix));
    // From the start barrier on: 300 payloads of 1 MB under agent 2's keys,
    // garbage and well-formed reports whose commitment is far too long
    // (dropped by Zenoh as they are reassembled), and 100 of 20 kB (longer
    // than any report of the run: dropped and logged by the transport).
    let flood = std::thread::spawn(move || {
        let huge = vec![0.5; 131_072];
        for k in 0..400usize {
            let step = k % 10;
            let (key, bytes) = match k % 4 {
                3 => (&plan_of_1, vec![7u8; 20_000]),
                0 => (&plan_of_1, vec![7u8; 1 << 20]),
                1 => {
                    let report = PlanReport {
                        agent: 1,
                        terminal: vec![0.0; 4],
                        stop: None,
                        candidate: huge.clone(),
                    };
                    (&plan_of_1, encode(&Message::Plan { step, report }))
                }
                _ => {
                    let report = EstimateReport {
                        agent: 1,
                        states: vec![0.0; 24],
                        inputs: vec![0.0; 10],
                        applied: vec![0.0; 2],
                        commitment: huge.clone(),
                    };
                    (&estimate_of_1, encode(&Message::Estimate { step, report }))
                }
            };
            session.put(key, bytes).wait().unwrap();
        }
    });
    let flooded = peak_memory_to_the_end(&mut run, started);
    flood.join().unwrap();
    for (p, c) in run.children.iter_mut().enumerate() {
        assert!(c.wait().unwrap().success(), "process {p}:\n{}", log_of(&run.dirs[p]));
    }
    for p in 0..2 {
        assert!(
            flooded[p] as f64 <= 1.2 * undisturbed[p] as f64,
            "process {p}: peak {} kB flooded, {} kB undisturbed",
            flooded[p],
            undisturbed[p]
        );
    }
    assert_records_are_the_in_process_runs(&run);
    let log = log_of(&run.dirs[0]);
    assert!(log.contains("longer than any report of this run"), "{log}");
    eprintln!("peak kB undisturbed {undisturbed:?}, flooded {flooded:?}");
}
