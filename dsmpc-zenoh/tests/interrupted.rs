//! SIGINT to the launcher of a run over agent processes: it passes the
//! interrupt to every agent process, each writes its part up to its last
//! round, and the merged records end there, marked interrupted (exit 130).

use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn an_interrupted_launch_merges_the_parts_written_and_exits_130() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("zenoh-interrupted");
    let _ = std::fs::remove_dir_all(&out);
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-3v-b.toml");
    let mut launcher = Command::new(env!("CARGO_BIN_EXE_dsmpc-agent"))
        .arg("launch")
        .arg(&scenario)
        .args(["--steps", "1000000", "--processes", "2", "--timeout-s", "120", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The processes' start barrier, then some rounds.
    std::thread::sleep(Duration::from_secs(5));
    let sent = Command::new("kill")
        .args(["-INT", &launcher.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let start = Instant::now();
    while launcher.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(60) {
            let _ = launcher.kill();
            panic!("the launcher did not stop within a minute of SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let output = launcher.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr),
    );
    assert_eq!(output.status.code(), Some(130), "{stdout}\n{stderr}");
    assert!(stdout.contains("interrupted before step"), "{stdout}\n{stderr}");
    let metrics: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["status"], "interrupted");
    let steps = metrics["steps"].as_u64().unwrap() as usize;
    assert!(steps > 0 && steps < 1_000_000, "{steps} steps");
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + (steps + 1) * 3);
}
