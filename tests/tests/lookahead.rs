//! The look-ahead beyond the horizon (`--lookahead`): where a short horizon
//! runs a vehicle into states past the DHCBF's reach, the look-ahead keeps
//! it out of them, and the run stays safe.

mod common;

use dsmpc::{run_dsmpc, Metrics, Outcome, RunSettings};

/// Battery seed 77 with the avoidance margin 0.3 (`dsmpc gen random --seed
/// 77 --margin 0.3`), without backups and with the paper's terminal cost:
/// agent a0 closes on an obstacle at up to 1.7 m/s with |u| <= 0.5 and Tp =
/// 6, and the DHCBF stops it at step 33; 20 steps of look-ahead see it
/// coming and the run completes. (The LQR terminal cost alone also carries
/// this run past its stop: it brakes in time.)
#[test]
fn the_lookahead_carries_a_run_past_its_dhcbf_stop() {
    // Without backups only formation neighbours keep their distance.
    let p = common::random_neighbours_only(77, 0.3);
    let run_with = |lookahead: usize| {
        let mut settings = RunSettings {
            on_infeasible: dsmpc::OnInfeasible::Stop,
            ..RunSettings::default()
        };
        settings.iteration.backup_steps = 0;
        settings.iteration.terminal_cost = dsmpc::TerminalCost::Formation;
        settings.iteration.lookahead = lookahead;
        let run = run_dsmpc(&p, &settings);
        let m = Metrics::of(&p, &run, "dsmpc", None, None);
        (run.outcome, m)
    };
    let (outcome, _) = run_with(0);
    assert!(
        matches!(&outcome, Outcome::Infeasible { step: 33, cause, .. } if cause.to_string().contains("DHCBF")),
        "{outcome:?}"
    );
    let (outcome, m) = run_with(20);
    assert!(!matches!(outcome, Outcome::Infeasible { .. }), "{outcome:?}");
    assert!(m.min_d.unwrap() >= -1e-6, "{:?}", m.min_d);
    assert!(m.min_agent_d.unwrap() >= -1e-6, "{:?}", m.min_agent_d);
}

/// A look-ahead shorter than its six segments is refused with its name.
#[test]
fn a_lookahead_shorter_than_its_segments_is_refused() {
    let mut settings = RunSettings::default();
    settings.iteration.lookahead = 5;
    let e = settings.iteration.validate().unwrap_err();
    assert_eq!(e.to_string(), "lookahead: must be 0 or at least 6 steps, found 5");
}
