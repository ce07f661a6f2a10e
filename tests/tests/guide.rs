//! The scenarios the guide in docs/ runs, run as it says.

mod common;

use dsmpc::{Method, Metrics, RunSettings, RunStatus};

/// docs/guide/mixed-teams.md: a paper vehicle and a double integrator in one
/// formation, a single integrator on its own, one rock.
#[test]
fn the_mixed_team_of_the_guide_reaches_its_formation_clear_of_everything() {
    let problem = common::scenario("mixed-team.toml");
    let run = dsmpc::run_controller(&problem, Method::Dsmpc, &RunSettings::default());
    let m = Metrics::for_controller(&problem, &run, Method::Dsmpc);
    assert_eq!(m.status, RunStatus::Solved, "{}", m.summary());
    assert!(m.min_d.unwrap() >= 0.0, "{}", m.summary());
    assert!(m.min_agent_d.unwrap() >= 0.0, "{}", m.summary());
    assert!(m.converged_step.is_some(), "{}", m.summary());
}
