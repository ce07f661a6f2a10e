//! Deadlocks are reported: an agent at rest away from its place in the
//! formation, in the metrics and the one-line summary.

mod common;

use common::*;
use dsmpc::{run_dsmpc, Metrics, RunSettings, DEADLOCK_STEPS};
use std::path::PathBuf;

#[test]
fn a_vehicle_braked_to_rest_on_the_obstacle_is_a_deadlock() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("scenarios/head-on-deadlock.toml");
    let p = dsmpc::load_scenario(&path, &dsmpc::Catalog::built_in()).unwrap();
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", Some(5), Some(0.1));
    assert_eq!(m.deadlocks.len(), 1, "{:?}", m.deadlocks);
    let d = &m.deadlocks[0];
    assert_eq!(d.agent, "1");
    // At rest on the boundary, far from the target 3 m behind the disk.
    let x = &run.states[d.step + DEADLOCK_STEPS][0];
    assert!(x[0] < -0.4 && x[0] > -0.6, "stalled at px = {}", x[0]);
    assert!(
        m.summary().contains(&format!("deadlock: agent 1 from step {}", d.step)),
        "{}",
        m.summary()
    );
}

#[test]
fn a_formation_that_converges_has_no_deadlock() {
    let p = scenario("paper-3v-b.toml");
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", Some(5), Some(0.1));
    assert!(m.converged_step.is_some());
    assert!(m.deadlocks.is_empty(), "{:?}", m.deadlocks);
}
