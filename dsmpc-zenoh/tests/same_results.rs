//! Agents in separate processes over Zenoh on loopback write the records of
//! the in-process run: `trajectory.csv` byte for byte, `metrics.json` but
//! for the wall times.

use std::path::{Path, PathBuf};
use std::process::Command;

fn scratch(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("zenoh-{name}"));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Runs `scenario` in-process and over `processes` agent processes (with
/// `options`); asserts the same records.
fn assert_same(name: &str, scenario: &Path, processes: usize, options: &[&str]) {
    let out = scratch(name);
    let (alone, apart) = (out.join("in-process"), out.join("processes"));
    let settings_args: Vec<String> = options.iter().map(|s| s.to_string()).collect();
    let launch = Command::new(env!("CARGO_BIN_EXE_dsmpc-agent"))
        .arg("launch")
        .arg(scenario)
        .args(&settings_args)
        .args(["--processes", &processes.to_string(), "--timeout-s", "300"])
        .arg("--out")
        .arg(&apart)
        .output()
        .unwrap();
    assert!(launch.status.success(), "{}", String::from_utf8_lossy(&launch.stderr));
    // The same run in one process, through the library.
    let problem = dsmpc::load_scenario(scenario, &dsmpc::Catalog::built_in()).unwrap();
    let mut settings = dsmpc::RunSettings::default();
    if options.contains(&"--fast") {
        settings.iteration = dsmpc::IterationSettings::fast();
    }
    if options.contains(&"--rti") {
        settings.iteration.real_time = true;
    }
    dsmpc::run_and_write(&problem, dsmpc::Method::Dsmpc, &settings, &alone).unwrap();
    let read = |dir: &Path, file: &str| std::fs::read_to_string(dir.join(file)).unwrap();
    assert!(
        read(&apart, "trajectory.csv") == read(&alone, "trajectory.csv"),
        "{name}: trajectories differ"
    );
    let without_times = |text: String| -> String { text.lines().filter(|l| !l.contains("act_")).collect() };
    assert_eq!(
        without_times(read(&apart, "metrics.json")),
        without_times(read(&alone, "metrics.json"))
    );
    let log = read(&apart, "exchange.log");
    assert!(log.is_empty(), "{name}: the exchange logged\n{log}");
}

fn scenario(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../scenarios")
        .join(name)
}

#[test]
fn paper_3v_over_three_processes() {
    assert_same("paper-3v", &scenario("paper-3v.toml"), 3, &[]);
}

#[test]
fn paper_3v_b_over_two_processes() {
    assert_same("paper-3v-b", &scenario("paper-3v-b.toml"), 2, &[]);
}

#[test]
fn a_swarm_of_100_over_four_processes() {
    let spec = dsmpc::generate::SwarmSpec {
        agents: 100,
        obstacles: 10,
        seed: 1,
        tp: 5,
        steps: 30,
        formation: dsmpc::generate::Formation::Grid,
    };
    let file = scratch("swarm-file").with_extension("toml");
    std::fs::write(&file, dsmpc::generate::swarm(&spec).to_toml()).unwrap();
    assert_same("swarm-100", &file, 4, &["--rti", "--fast"]);
}
