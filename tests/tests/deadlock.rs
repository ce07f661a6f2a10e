//! Deadlocks are reported (an agent at rest away from its place in the
//! formation, in the metrics and the one-line summary) and, in DSMPC,
//! resolved by a detour of the reference that keeps every safety row.

mod common;

use common::*;
use dsmpc::{run_dsmpc, Metrics, RunSettings, TerminalCost, DEADLOCK_STEPS};

/// With the paper's terminal cost the vehicle rests on the disk's boundary
/// (with the LQR's it slides round the disk on its own and converges).
#[test]
fn a_vehicle_braked_to_rest_on_the_obstacle_is_a_deadlock() {
    let (run, m) = without_resolution(&head_on(), TerminalCost::Formation);
    assert_eq!(m.deadlocks.len(), 1, "{:?}", m.deadlocks);
    let d = &m.deadlocks[0];
    assert_eq!(d.agent, "1");
    // At rest on the boundary, far from the target 3 m behind the disk.
    let x = &run.states[d.step + DEADLOCK_STEPS][0];
    assert!(x[0] < -0.4 && x[0] > -0.6, "stalled at px = {}", x[0]);
    // The disk's barrier holds it: its DHCBF row binds.
    let nearest = d.nearest_barrier.as_ref().expect("a barrier");
    assert_eq!(nearest.label, "disk");
    assert!(nearest.psi_m.abs() < 1e-3, "psi_m = {}", nearest.psi_m);
    assert!(
        m.summary().contains(&format!("deadlock: agent 1 from step {}", d.step)),
        "{}",
        m.summary()
    );
}

/// A DSMPC run of `p` with deadlock resolution off, and its metrics.
fn without_resolution(p: &dsmpc::Problem, terminal_cost: TerminalCost) -> (dsmpc::Run, Metrics) {
    let mut settings = RunSettings {
        deadlock_resolution: false,
        ..RunSettings::default()
    };
    settings.iteration.terminal_cost = terminal_cost;
    let run = run_dsmpc(p, &settings);
    let m = Metrics::of(p, &run, "dsmpc", Some(p.tuning().tp), Some(p.tuning().gamma));
    (run, m)
}

fn head_on() -> dsmpc::Problem {
    scenario("../tests/scenarios/head-on-deadlock.toml")
}

#[test]
fn a_detour_takes_the_vehicle_round_the_obstacle_safely() {
    let p = head_on().with_steps(300);
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", Some(5), Some(0.1));
    assert!(m.deadlocks.is_empty(), "{:?}", m.deadlocks);
    assert_eq!(m.detours, 1, "{}", m.summary());
    let (step, agent) = run.detours[0];
    assert_eq!(agent, 0);
    // It began after the vehicle had stood still for STALL_STEPS at the disk.
    assert!(step > 60 && step < 80, "detour at step {step}");
    assert!(m.min_d.unwrap() >= 0.0, "{}", m.summary());
    assert!(min_invariant_psi(&run) >= 0.0);
    // Past the disk and at its target at the end.
    assert!(m.converged_step.is_some(), "{}", m.summary());
}

#[test]
fn a_formation_that_converges_has_no_deadlock() {
    let p = scenario("paper-3v-b.toml");
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", Some(5), Some(0.1));
    assert!(m.converged_step.is_some());
    assert!(m.deadlocks.is_empty(), "{:?}", m.deadlocks);
}

fn beside_target() -> dsmpc::Problem {
    scenario("../tests/scenarios/unicycle-beside-target.toml")
}

#[test]
fn a_unicycle_at_rest_beside_its_target_stalls_with_no_barrier_holding_it() {
    let (run, m) = without_resolution(&beside_target(), TerminalCost::default());
    assert_eq!(m.deadlocks.len(), 1, "{}", m.summary());
    assert_eq!(m.deadlocks[0].step, 0);
    // It never moves: staying is its program's optimum.
    let (first, last) = (&run.states[0][0], run.states.last().unwrap().first().unwrap());
    assert!((last[1] - first[1]).abs() < 1e-6, "py {} -> {}", first[1], last[1]);
    // The disk is far from binding: the summary tells this stall apart.
    let nearest = m.deadlocks[0].nearest_barrier.as_ref().expect("a barrier");
    assert!(nearest.psi_m > 0.1, "{nearest:?}");
    assert!(m.summary().contains("(nearest barrier disk, psi_m "), "{}", m.summary());
}

#[test]
fn a_detour_along_the_way_it_can_move_brings_the_unicycle_to_its_place() {
    let p = beside_target();
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    assert!(m.deadlocks.is_empty(), "{}", m.summary());
    assert!(m.detours >= 1, "{}", m.summary());
    assert!(m.converged_step.is_some(), "{}", m.summary());
    assert!(m.min_d.unwrap() >= 0.0, "{}", m.summary());
}

/// A leader's follower in place, and a follower of it (no leader edge)
/// whose straight way to its place, 4 m behind, runs through a rock's
/// centre: single integrators, Tp 6.
fn follower_behind_a_rock() -> dsmpc::Problem {
    let text = r#"
name = "follower-behind-a-rock"
delta = 0.1
steps = 300

[controller]
tp = 6
gamma = 0.5
lambda = 0.9

[defaults]
model = "single_integrator"
state_min = [-inf, -inf]
state_max = [inf, inf]
input_min = [-0.5, -0.5]
input_max = [0.5, 0.5]
k = [[1.0, 0.0], [0.0, 1.0]]
phi = 0.4

[[agents]]
name = "head"
x0 = [2.0, 0.0]

[[agents]]
name = "tail"
x0 = [-6.0, 0.0]

[[leaders]]
name = "L"
state = [2.0, 0.0]

[[edges]]
from = "L"
to = "head"
offset = [0.0, 0.0]

[[edges]]
from = "head"
to = "tail"
offset = [-4.0, 0.0]

[[obstacles]]
name = "rock"
barrier = "circle"
params = { cx = -4.0, cy = 0.0, r = 0.5 }
"#;
    dsmpc::parse_scenario(text, "follower-behind-a-rock", &dsmpc::Catalog::built_in()).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_formation_follower_stalled_at_a_rock_takes_a_detour_too() {
    let p = follower_behind_a_rock();
    let (_, m) = without_resolution(&p, TerminalCost::default());
    assert!(m.deadlocks.iter().any(|d| d.agent == "tail"), "{:?}", m.deadlocks);
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    assert!(run.detours.iter().any(|&(_, i)| i == 1), "{:?}", run.detours);
    assert!(m.min_d.unwrap() >= 0.0);
    let tail = &run.states[run.steps()][1];
    let error = ((tail[0] + 2.0).powi(2) + tail[1].powi(2)).sqrt();
    assert!(error < 0.05, "the tail ends {error:.3} from its place: {}", m.summary());
}
