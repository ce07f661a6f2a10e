//! What the exchange over Zenoh adds to a round: the same DSMPC run in one
//! process and over N agent processes on loopback, back to back, with the
//! median and p99 of the round time (a process's round: solving its agents
//! and waiting for the reports it needs; a step's, the slowest process's).
//! Then paper-3v over 3 processes with open, user/password and mutual TLS
//! links, interleaved.
//!
//!   cargo bench -p dsmpc-zenoh --bench rounds

use dsmpc::{Controller, Method, Problem, RunSettings};
use dsmpc_zenoh::records::{merge, Part};
use std::path::{Path, PathBuf};
use std::process::Command;

fn quantiles(mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize] * 1e3;
    (at(0.5), at(0.99))
}

fn in_process(problem: &Problem, settings: &RunSettings) -> Vec<f64> {
    let mut c = Controller::new(problem, Method::Dsmpc, settings);
    for _ in 0..problem.steps() {
        c.advance();
    }
    c.run().timings.iter().map(|t| t.round).collect()
}

fn over_processes(problem: &Problem, scenario: &Path, processes: usize, flags: &[&str], out: &Path) -> Vec<f64> {
    let _ = std::fs::remove_dir_all(out);
    let status = Command::new(env!("CARGO_BIN_EXE_dsmpc-agent"))
        .arg("launch")
        .arg(scenario)
        .args(flags)
        .args(["--processes", &processes.to_string(), "--timeout-s", "900"])
        .arg("--out")
        .arg(out)
        .stdout(std::process::Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    let parts: Vec<Part> = (0..processes)
        .map(|p| {
            let file = out.join("processes").join(p.to_string()).join("part.bin");
            Part::decode(&std::fs::read(file).unwrap(), problem).unwrap()
        })
        .collect();
    merge(problem, &parts)
        .unwrap()
        .timings
        .iter()
        .map(|t| t.round)
        .collect()
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let out = root.join("target/bench-rounds");
    std::fs::create_dir_all(&out).unwrap();
    let swarm = out.join("swarm-1000.toml");
    let spec = dsmpc::generate::SwarmSpec {
        agents: 1000,
        obstacles: 100,
        seed: 1,
        tp: 5,
        steps: 20,
        formation: dsmpc::generate::Formation::Grid,
    };
    std::fs::write(&swarm, dsmpc::generate::swarm(&spec).to_toml()).unwrap();
    let paper = root.join("scenarios/paper-3v.toml");
    let cases: [(&str, &Path, usize, &[&str]); 3] = [
        ("paper-3v, 3 agents", &paper, 3, &[]),
        ("swarm, 1000 agents, --rti --fast", &swarm, 2, &["--rti", "--fast"]),
        ("swarm, 1000 agents, --rti --fast", &swarm, 4, &["--rti", "--fast"]),
    ];
    println!("| run | processes | steps | in one process: median / p99 (ms) | over Zenoh: median / p99 (ms) | added (median) |");
    println!("|---|---|---|---|---|---|");
    for (name, scenario, processes, flags) in cases {
        let problem = dsmpc::load_scenario(scenario, &dsmpc::Catalog::built_in()).unwrap();
        let mut settings = RunSettings::default();
        if flags.contains(&"--fast") {
            settings.iteration = dsmpc::IterationSettings::fast();
        }
        settings.iteration.real_time = flags.contains(&"--rti");
        let (one, one_p99) = quantiles(in_process(&problem, &settings));
        let (apart, apart_p99) = quantiles(over_processes(&problem, scenario, processes, flags, &out.join("run")));
        println!(
            "| {name} | {processes} | {} | {one:.2} / {one_p99:.2} | {apart:.2} / {apart_p99:.2} | {:+.2} ms |",
            problem.steps(),
            apart - one
        );
    }

    let problem = dsmpc::load_scenario(&paper, &dsmpc::Catalog::built_in()).unwrap();
    let links: [(&str, &[&str]); 3] = [
        ("open (TCP)", &[]),
        ("user/password (TCP)", &["--authenticate"]),
        ("mutual TLS (QUIC)", &["--tls"]),
    ];
    let mut rounds = vec![Vec::new(); links.len()];
    for _ in 0..3 {
        for (k, (_, flags)) in links.iter().enumerate() {
            rounds[k].extend(over_processes(&problem, &paper, 3, flags, &out.join("run")));
        }
    }
    println!();
    println!("| paper-3v, 3 processes, links (3 runs each, interleaved) | median / p99 round (ms) | median against user/password |");
    println!("|---|---|---|");
    let medians: Vec<(f64, f64)> = rounds.into_iter().map(quantiles).collect();
    for ((name, _), (median, p99)) in links.iter().zip(&medians) {
        println!("| {name} | {median:.2} / {p99:.2} | {:.2}x |", median / medians[1].0);
    }
}
