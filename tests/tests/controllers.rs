//! Every controller of the comparison on paper-3v: it runs, its metrics come
//! from the true trajectories, and the rows the paper reports as infeasible
//! are infeasible for a stated reason.

mod common;

use common::*;
use dsmpc::{run_controller, Method, Metrics, Outcome, Problem, Run, RunSettings, RunStatus};

/// A row of Table 1: the paper's method, as `dsmpc table` runs it.
fn run(p: &Problem, c: Method) -> (Run, Metrics) {
    let run = run_controller(p, c, &RunSettings::paper());
    let m = Metrics::for_controller(p, &run, c);
    (run, m)
}

/// min d straight from the recorded states.
fn min_distance(p: &Problem, run: &Run) -> f64 {
    let mut d = f64::INFINITY;
    for states in &run.states {
        for (i, a) in p.agents().iter().enumerate() {
            let pos: Vec<f64> = a.position_indices().iter().map(|&k| states[i][k]).collect();
            for shape in p.obstacles().iter().filter_map(|o| o.shape.as_ref()) {
                d = d.min(shape.distance(&pos));
            }
        }
    }
    d
}

/// paper-3v over `steps` steps with its obstacle moved by `dx` along x.
fn moved(dx: f64, steps: usize) -> Problem {
    let mut b = scenario_builder("paper-3v.toml");
    for (_, params) in b.obstacles.iter_mut().flat_map(|o| o.barriers.iter_mut()) {
        params.iter_mut().filter(|(k, _)| k == "cx").for_each(|(_, v)| *v += dx);
    }
    b.steps = steps;
    b.build().unwrap()
}

#[test]
fn every_controller_runs_and_its_metrics_match_its_trajectory() {
    let p = scenario("paper-3v.toml").with_steps(120);
    for c in Method::ALL {
        let q = match c {
            Method::MpcDc => with(p.clone(), 15, p.tuning().gamma),
            _ => p.clone(),
        };
        let (run, m) = run(&q, c);
        assert_eq!(m.controller, c.name());
        assert_eq!(m.steps, run.steps());
        if run.steps() > 0 {
            assert!(
                (m.min_d.unwrap() - min_distance(&q, &run)).abs() < 1e-12,
                "{}",
                c.name()
            );
            assert!(m.min_d.unwrap() >= -1e-6, "{} collides: {:?}", c.name(), m.min_d);
            assert!(bound_violation(&q, &run) <= 1e-6, "{}", c.name());
            assert!(m.act_mean_s.unwrap() > 0.0);
        }
        assert_eq!(
            m.status == RunStatus::Solved,
            run.outcome == Outcome::Completed,
            "{}",
            c.name()
        );
    }
}

#[test]
fn moving_the_obstacle_changes_min_d_for_every_controller_that_moves() {
    for c in [Method::Dsmpc, Method::NcDhcbf, Method::Centralized] {
        let (_, a) = run(&moved(0.0, 60), c);
        let (_, b) = run(&moved(0.7, 60), c);
        assert!(
            (a.min_d.unwrap() - b.min_d.unwrap()).abs() > 1e-3,
            "{}: {:?} vs {:?}",
            c.name(),
            a.min_d,
            b.min_d
        );
    }
}

#[test]
fn a_collision_is_reported_as_negative_min_d() {
    // The obstacle stays in the problem (and in min d); no agent avoids it.
    let mut b = scenario_builder("paper-3v.toml");
    for a in &mut b.agents {
        a.avoid = Some(Vec::new());
    }
    let p = b.build().unwrap();
    for c in [Method::NcDhcbf, Method::Centralized] {
        let (_, m) = run(&p, c);
        assert!(
            m.min_d.unwrap() < -0.05,
            "{}: {:?} {:?} {}",
            c.name(),
            m.min_d,
            m.status,
            m.infeasible_cause.as_ref().map(|c| c.to_string()).unwrap_or_default()
        );
    }
}

#[test]
fn hard_clf_cbf_is_infeasible_at_the_start_and_says_why() {
    let (run, m) = run(&scenario("paper-3v.toml"), Method::ClfCbf);
    assert_eq!(m.status, RunStatus::Infeasible);
    assert_eq!(m.infeasible_step, Some(0));
    let Outcome::Infeasible { cause, .. } = run.outcome else {
        unreachable!()
    };
    assert!(cause.to_string().contains("CLF"), "{cause}");
}

#[test]
fn mpc_dc_needs_a_long_horizon() {
    // Distance constraints see the obstacle only Tp steps ahead, too late to
    // brake with |u| <= 0.5 at Tp = 5 (relative degree 2).
    let p = scenario("paper-3v-b.toml");
    let p = with(p.clone(), 5, p.tuning().gamma);
    let (_, m) = run(&p, Method::MpcDc);
    assert_eq!(m.status, RunStatus::Infeasible);
    assert!(m.infeasible_cause.unwrap().to_string().contains("distance"));
}

#[test]
fn the_grid_has_every_row_of_table_1() {
    let rows = dsmpc::table::grid();
    let count = |c: Method| rows.iter().filter(|r| r.controller == c).count();
    assert_eq!(count(Method::Dsmpc), 5);
    assert_eq!(count(Method::MpcDc), 3);
    assert_eq!(rows.len(), 12);
    assert!(rows
        .iter()
        .any(|r| r.controller == Method::Centralized && r.tp == Some(5)));
}
