//! How many heap allocations one DSMPC round makes after warm-up: a report
//! for the performance notes (the hot loop is not allocation-free yet; see
//! BENCHMARKS.md for what remains).
//! `cargo test --release -p dsmpc-tests --test step_allocations -- --ignored --nocapture`

mod common;

use dsmpc::{Distributed, RunSettings, SafetyForm};
mod counting;

use counting::ALLOCATIONS;
use std::sync::atomic::Ordering;

#[test]
#[ignore = "a report, not a check"]
fn allocations_per_round() {
    let p = common::scenario("paper-3v.toml");
    for (label, rti) in [("converged", false), ("real-time iteration", true)] {
        let mut settings = RunSettings::default();
        settings.scp.real_time = rti;
        let mut d = Distributed::new(&p, SafetyForm::Dhcbf, &settings);
        for _ in 0..5 {
            d.step();
        }
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let rounds = 20;
        for _ in 0..rounds {
            d.step();
        }
        let per_round = (ALLOCATIONS.load(Ordering::Relaxed) - before) as f64 / rounds as f64;
        println!(
            "{label}: {per_round:.0} allocations per round of 3 agents ({:.0} per agent step)",
            per_round / 3.0
        );
    }
}
