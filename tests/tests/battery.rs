//! Randomised scenario battery (`dsmpc gen random`): on the true trajectories
//! of every run, no collision with obstacles or between agents that avoid
//! each other, bounds held, and every infeasibility or fallback recorded with
//! its cause. A fixed set of seeds runs in CI; `sweep_report` is the longer
//! sweep whose figures `docs/reliability.md#battery` reports:
//! `cargo test --release -p dsmpc-tests --test battery -- --ignored --nocapture`

mod common;

use common::bound_violation;
use dsmpc::generate::RandomOptions;
use dsmpc::{run_dsmpc, Metrics, OnInfeasible, Outcome, Problem, RunSettings};

/// `dsmpc gen random --seed S [--margin M]`, through its TOML text.
fn problem(seed: u64, margin: f64) -> Problem {
    let options = RandomOptions {
        margin,
        ..RandomOptions::default()
    };
    dsmpc::parse_scenario(
        &dsmpc::generate::random_with(seed, &options).to_toml(),
        &format!("random-{seed}"),
        &dsmpc::Catalog::built_in(),
    )
    .unwrap_or_else(|e| panic!("seed {seed}: generated an invalid scenario: {e}"))
}

/// What one run showed.
#[derive(Default, Debug)]
struct Tally {
    runs: usize,
    obstacle_collisions: usize,
    agent_collisions: usize,
    infeasible: usize,
    fallbacks: usize,
    deadlocks: usize,
    bound_violations: usize,
    /// Infeasible stops by the constraint group that could not be met.
    causes: std::collections::BTreeMap<String, usize>,
}

fn check(seed: u64, margin: f64, settings: &RunSettings, tally: &mut Tally) {
    let p = problem(seed, margin);
    let run = run_dsmpc(&p, settings);
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    tally.runs += 1;
    let obstacle = m.min_d.is_some_and(|d| d < -1e-6);
    let agents = m.min_agent_d.is_some_and(|d| d < -1e-6);
    tally.obstacle_collisions += usize::from(obstacle);
    tally.agent_collisions += usize::from(agents);
    tally.fallbacks += run.fallbacks.len();
    tally.deadlocks += m.deadlocks.len();
    if let Outcome::Infeasible { cause, agent, .. } = &run.outcome {
        tally.infeasible += 1;
        let text = cause.to_string();
        let group = text.split(" cannot").next().unwrap_or_default().to_string();
        *tally.causes.entry(group).or_default() += 1;
        assert!(
            !cause.to_string().is_empty() && !agent.is_empty(),
            "seed {seed}: an infeasible run must say why"
        );
    }
    assert!(
        run.fallbacks.iter().all(|f| !f.to_string().is_empty()),
        "seed {seed}: a fallback without a cause"
    );
    if settings.on_infeasible == OnInfeasible::Stop {
        assert!(
            !obstacle,
            "seed {seed}: collision with an obstacle (min d {:?})",
            m.min_d
        );
        assert!(
            !agents,
            "seed {seed}: collision between agents (min agent d {:?})",
            m.min_agent_d
        );
    }
    let out_of_bounds = bound_violation(&p, &run) > 1e-6;
    tally.bound_violations += usize::from(out_of_bounds);
    if settings.on_infeasible == OnInfeasible::Stop {
        assert!(
            !out_of_bounds,
            "seed {seed}: bounds violated by {}",
            bound_violation(&p, &run)
        );
    }
}

/// With the defaults; with decay relaxation and the distance as avoidance
/// margin; with that margin and 20 steps of look-ahead: safe on every
/// seed, or stopped with a cause.
#[test]
fn random_scenarios_are_safe_or_stop_with_a_cause() {
    for (margin, decay_relaxation, lookahead) in [(0.0, false, 0), (0.3, true, 0), (0.3, false, 20)] {
        let mut settings = RunSettings::default();
        settings.iteration.decay_relaxation = decay_relaxation;
        settings.iteration.lookahead = lookahead;
        let mut tally = Tally::default();
        for seed in 1..=12 {
            check(seed, margin, &settings, &mut tally);
        }
        assert_eq!(tally.obstacle_collisions, 0, "margin {margin}: {tally:?}");
        assert_eq!(tally.agent_collisions, 0, "margin {margin}: {tally:?}");
    }
}

#[test]
fn a_conic_solve_that_fails_without_the_rows_that_cannot_bind_is_retried_with_them() {
    // Seed 6 with margin 0.6: at step 124 agent a1's solve reaches
    // Clarabel's iteration limit with its screened rows left out.
    let p = problem(6, 0.6);
    let run = run_dsmpc(&p, &RunSettings::default());
    assert_eq!(run.outcome, Outcome::Completed, "{:?}", run.outcome);
    assert_eq!(run.steps(), p.steps());
}

#[test]
fn generated_random_scenarios_are_valid_and_reproducible() {
    for seed in 1..=200 {
        let p = problem(seed, 0.0);
        assert!((2..=20).contains(&p.agents().len()));
        assert!(p.obstacles().len() <= 8);
        assert!((2..=10).contains(&p.tuning().tp) && (0.0..1.0).contains(&p.tuning().gamma));
        assert_eq!(
            dsmpc::generate::random(seed).to_toml(),
            dsmpc::generate::random(seed).to_toml()
        );
    }
}

/// One configuration of a sweep.
struct Mode {
    name: &'static str,
    on_infeasible: OnInfeasible,
    decay_relaxation: bool,
    margin: f64,
    lookahead: usize,
}

impl Mode {
    const fn stop(name: &'static str, decay_relaxation: bool, margin: f64, lookahead: usize) -> Mode {
        Mode {
            name,
            on_infeasible: OnInfeasible::Stop,
            decay_relaxation,
            margin,
            lookahead,
        }
    }

    const fn fallback(name: &'static str, margin: f64, lookahead: usize) -> Mode {
        Mode {
            on_infeasible: OnInfeasible::Fallback,
            ..Mode::stop(name, false, margin, lookahead)
        }
    }
}

/// Seeds 1-100 in each mode; prints each mode's tally. Collisions and
/// bound violations are asserted to be 0 in stop mode; the rest is
/// counted. The avoidance margin of the generated scenarios: none, or the
/// distance (0.3 m) once or twice.
fn sweep(modes: &[Mode]) {
    for mode in modes {
        let mut settings = RunSettings {
            on_infeasible: mode.on_infeasible,
            ..RunSettings::default()
        };
        settings.iteration.decay_relaxation = mode.decay_relaxation;
        settings.iteration.lookahead = mode.lookahead;
        let mut tally = Tally::default();
        for seed in 1..=100 {
            check(seed, mode.margin, &settings, &mut tally);
        }
        println!("{}: {tally:?}", mode.name);
    }
}

#[test]
#[ignore = "a longer sweep: its figures are in docs/reliability.md"]
fn sweep_report() {
    sweep(&[
        Mode::stop("stop", false, 0.0, 0),
        Mode::stop("stop, decay relaxation", true, 0.0, 0),
        Mode::fallback("fallback", 0.0, 0),
        Mode::stop("stop, margin 0.3", false, 0.3, 0),
        Mode::stop("stop, margin 0.3, decay relaxation", true, 0.3, 0),
        Mode::stop("stop, margin 0.6", false, 0.6, 0),
        Mode::stop("stop, margin 0.6, decay relaxation", true, 0.6, 0),
        Mode::fallback("fallback, margin 0.3", 0.3, 0),
    ]);
}

#[test]
#[ignore = "a longer sweep: its figures are in docs/reliability.md"]
fn lookahead_sweep_report() {
    sweep(&[
        Mode::stop("stop, look-ahead 20", false, 0.0, 20),
        Mode::stop("stop, margin 0.3, look-ahead 20", false, 0.3, 20),
        Mode::stop("stop, margin 0.3, look-ahead 20, decay relaxation", true, 0.3, 20),
        Mode::stop("stop, margin 0.3, look-ahead 40", false, 0.3, 40),
        Mode::fallback("fallback, margin 0.3, look-ahead 20", 0.3, 20),
    ]);
}
