//! Ctrl-C on the command line: `dsmpc run`, `table`, `zoo` and `bench`
//! stop within a step (or a row) on SIGINT, write what they have and exit
//! with status 130.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dsmpc-interrupt-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Runs `dsmpc ARGS`, sends it SIGINT after `after`, and waits for it (at
/// most a minute; then it is killed and the test fails). Returns its exit
/// status and standard output.
fn interrupted(args: &[&str], after: Duration) -> (ExitStatus, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_dsmpc"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(after);
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        if start.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            let _ = child.wait();
            panic!("dsmpc {} did not stop within a minute of SIGINT", args.join(" "));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut out = String::new();
    std::io::Read::read_to_string(&mut child.stdout.take().unwrap(), &mut out).unwrap();
    (status, out)
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn an_interrupted_run_writes_its_steps_and_exits_130() {
    let out = scratch("run");
    let args = [
        "run",
        "scenarios/paper-3v-b.toml",
        "--steps",
        "1000000",
        "--out",
        out.to_str().unwrap(),
    ];
    let (status, summary) = interrupted(&args, Duration::from_secs(2));
    assert_eq!(status.code(), Some(130), "{summary}");
    assert!(summary.contains("interrupted before step"), "{summary}");
    let metrics = json(&out.join("metrics.json"));
    assert_eq!(metrics["status"], "interrupted");
    let steps = metrics["steps"].as_u64().unwrap() as usize;
    assert!(steps > 0 && steps < 1_000_000, "{steps} steps");
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert_eq!(
        csv.lines().count(),
        1 + (steps + 1) * 3,
        "one row per agent and state recorded"
    );
    assert!(out.join("replay.html").exists());
}

#[test]
fn an_interrupted_table_keeps_its_finished_rows() {
    let out = scratch("table");
    let (status, text) = interrupted(
        &["table", "scenarios/paper-3v.toml", "--out", out.to_str().unwrap()],
        Duration::from_secs(3),
    );
    assert_eq!(status.code(), Some(130), "{text}");
    let rows = json(&out.join("table.json"));
    let rows = rows.as_array().unwrap();
    assert!(rows.len() < 12, "{} rows: the table was not interrupted", rows.len());
    assert!(rows.iter().all(|r| r["status"] != "interrupted"), "only finished rows");
    assert!(out.join("index.html").exists());
}

#[test]
fn an_interrupted_zoo_keeps_the_scenarios_run() {
    let out = scratch("zoo");
    let (status, text) = interrupted(
        &["zoo", "scenarios/zoo", "--out", out.to_str().unwrap()],
        Duration::from_secs(2),
    );
    assert_eq!(status.code(), Some(130), "{text}");
    let rows = json(&out.join("zoo.json"));
    let rows = rows.as_array().unwrap();
    let files = std::fs::read_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/zoo"))
        .unwrap()
        .count();
    assert!(
        rows.len() < files,
        "{} of {files} scenarios: not interrupted",
        rows.len()
    );
    let before_last = &rows[..rows.len().saturating_sub(1)];
    assert!(before_last.iter().all(|r| r["metrics"]["status"] != "interrupted"));
}

#[test]
fn an_interrupted_bench_reports_the_steps_taken() {
    let (status, report) = interrupted(
        &["bench", "--agents", "20", "--steps", "1000000"],
        Duration::from_secs(2),
    );
    assert_eq!(status.code(), Some(130), "{report}");
    assert!(report.contains("interrupted before step"), "{report}");
}
