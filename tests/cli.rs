//! The `dsmpc` command line, run as a user runs it.

use std::path::PathBuf;
use std::process::Command;

fn dsmpc(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_dsmpc"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap()
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dsmpc-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn run_writes_metrics_and_trajectory() {
    let out = scratch("run");
    let o = dsmpc(&[
        "run",
        "scenarios/paper-3v-b.toml",
        "--steps",
        "30",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(summary.starts_with("dsmpc tp=5 gamma=0.1 solved"), "{summary}");
    let metrics: serde_json::Value = serde_json::from_slice(&std::fs::read(out.join("metrics.json")).unwrap()).unwrap();
    for key in [
        "controller",
        "tp",
        "gamma",
        "status",
        "infeasible_step",
        "act_mean_s",
        "act_std_s",
        "min_d",
        "max_r",
        "cost",
        "converged_step",
        "steps",
        "fallbacks",
    ] {
        assert!(metrics.get(key).is_some(), "metrics.json lacks {key}");
    }
    assert_eq!(metrics["steps"], 30);
    let csv = std::fs::read_to_string(out.join("trajectory.csv")).unwrap();
    assert!(csv.starts_with("step,agent,px,py,vx,vy,ux,uy,obstacle_psi0,obstacle_psi1,obstacle_psi2\n"));
    assert_eq!(csv.lines().count(), 1 + 31 * 3);
}

#[test]
fn an_infeasible_run_says_where_and_why() {
    let out = scratch("infeasible");
    let o = dsmpc(&[
        "run",
        "scenarios/paper-3v.toml",
        "--tp",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("infeasible at step 65 (agent 2)") && text.contains("DHCBF"),
        "{text}"
    );
}

#[test]
fn bad_scenario_is_a_clear_error() {
    let o = dsmpc(&["check", "tests/scenarios/bad/wrong-vector-length.toml"]);
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("wrong-vector-length.toml:33: agent `1`, field `x0`: expected 4 values"),
        "{err}"
    );
}

#[test]
fn check_and_models_describe() {
    let o = dsmpc(&["check", "scenarios/paper-3v.toml"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("agent 2: model paper_vehicle") && text.contains("relative degree 2"),
        "{text}"
    );
    let o = dsmpc(&["models"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("point_mass_3d") && text.contains("barrier circle(cx, cy, cz, r): relative degree 3"),
        "{text}"
    );
}
