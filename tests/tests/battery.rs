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

/// `dsmpc gen random --seed S [--margin M]`, through its TOML text; for a
/// run without backups, with formation neighbours only keeping their
/// distance, all the paper's method promises (`docs/method.md#encounters`).
fn problem(seed: u64, margin: f64, backups: usize) -> Problem {
    let options = RandomOptions {
        margin,
        encounters: (backups == 0).then_some(0),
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
    /// Runs from a start whose brake already breaks a barrier
    /// (`dsmpc::unviable_starts`, with backups on), reported apart.
    unviable: usize,
    obstacle_collisions: usize,
    agent_collisions: usize,
    bound_violations: usize,
    /// The same three on the unviable starts.
    unviable_collisions: usize,
    unviable_bound_violations: usize,
    infeasible: usize,
    /// Runs whose formation converged (`converged_step`) within the steps.
    arrived: usize,
    fallbacks: usize,
    deferred_plans: usize,
    deadlocks: usize,
    /// Infeasible stops by the constraint group that could not be met.
    causes: std::collections::BTreeMap<String, usize>,
}

/// Runs one seed and counts what it showed; asserts every promise the
/// settings make: with backups from a viable start, or in stop mode, no
/// collision and no bound violation; with backups and fallback, no stop.
fn check(seed: u64, margin: f64, settings: &RunSettings, tally: &mut Tally) {
    let backups = settings.iteration.backup_steps;
    let p = problem(seed, margin, backups);
    let viable = backups == 0 || dsmpc::unviable_starts(&p, backups).is_empty();
    let run = run_dsmpc(&p, settings);
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    tally.runs += 1;
    tally.unviable += usize::from(!viable);
    let obstacle = m.min_d.is_some_and(|d| d < -1e-6);
    let agents = m.min_agent_d.is_some_and(|d| d < -1e-6);
    let out_of_bounds = bound_violation(&p, &run) > 1e-6;
    if viable {
        tally.obstacle_collisions += usize::from(obstacle);
        tally.agent_collisions += usize::from(agents);
        tally.bound_violations += usize::from(out_of_bounds);
    } else {
        tally.unviable_collisions += usize::from(obstacle || agents);
        tally.unviable_bound_violations += usize::from(out_of_bounds);
    }
    tally.arrived += usize::from(m.converged_step.is_some());
    tally.fallbacks += run.fallbacks.len();
    tally.deferred_plans += m.deferred_plans;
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
    let stop = settings.on_infeasible == OnInfeasible::Stop;
    if stop || (backups > 0 && viable) {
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
        assert!(
            !out_of_bounds,
            "seed {seed}: bounds violated by {}",
            bound_violation(&p, &run)
        );
    }
    if !stop && backups > 0 {
        assert_eq!(
            run.outcome,
            Outcome::Completed,
            "seed {seed}: a run with backups stopped"
        );
    }
}

/// With the defaults (backups, plans of record, commitments), with the
/// distance as avoidance margin, and the paper's method (no backup, a
/// failing program stops the run): every promise held on every seed.
#[test]
fn random_scenarios_are_safe_and_go_on() {
    let paper = RunSettings::paper();
    for (margin, settings) in [
        (0.0, RunSettings::default()),
        (0.3, RunSettings::default()),
        (0.0, paper),
    ] {
        let mut tally = Tally::default();
        for seed in 1..=12 {
            check(seed, margin, &settings, &mut tally);
        }
        assert_eq!(
            tally.obstacle_collisions + tally.agent_collisions,
            0,
            "margin {margin}: {tally:?}"
        );
    }
}

#[test]
fn a_conic_solve_that_fails_without_the_rows_that_cannot_bind_is_retried_with_them() {
    // Seed 6 with margin 0.6: at step 124 agent a1's solve reaches
    // Clarabel's iteration limit with its screened rows left out.
    let p = problem(6, 0.6, RunSettings::default().iteration.backup_steps);
    let run = run_dsmpc(&p, &RunSettings::default());
    assert_eq!(run.outcome, Outcome::Completed, "{:?}", run.outcome);
    assert_eq!(run.steps(), p.steps());
}

#[test]
fn generated_random_scenarios_are_valid_and_reproducible() {
    for seed in 1..=200 {
        let p = problem(seed, 0.0, RunSettings::default().iteration.backup_steps);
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
    settings: RunSettings,
    margin: f64,
}

impl Mode {
    /// The defaults with avoidance margin `margin`.
    fn defaults(name: &'static str, margin: f64) -> Mode {
        Mode {
            name,
            settings: RunSettings::default(),
            margin,
        }
    }

    /// Without backups (the paper's rows; plans and guards as before
    /// them): a failing program stops the run, or (`fallback`) the shifted
    /// plan goes on; with decay relaxation and a look-ahead of `lookahead`.
    fn without_backup(
        name: &'static str,
        fallback: bool,
        decay_relaxation: bool,
        margin: f64,
        lookahead: usize,
    ) -> Mode {
        let mut settings = RunSettings::default();
        settings.on_infeasible = if fallback {
            OnInfeasible::Fallback
        } else {
            OnInfeasible::Stop
        };
        settings.iteration.backup_steps = 0;
        settings.iteration.decay_relaxation = decay_relaxation;
        settings.iteration.lookahead = lookahead;
        Mode { name, settings, margin }
    }
}

/// Seeds 1-100 in each mode; prints each mode's tally (the promises of
/// each mode asserted, the rest counted). The avoidance margin of the
/// generated scenarios: none, or the distance (0.3 m) once or twice.
fn sweep(modes: &[Mode]) {
    for mode in modes {
        let mut tally = Tally::default();
        for seed in 1..=100 {
            check(seed, mode.margin, &mode.settings, &mut tally);
        }
        println!("{}: {tally:?}", mode.name);
    }
}

#[test]
#[ignore = "a longer sweep: its figures are in docs/reliability.md"]
fn sweep_report() {
    sweep(&[
        Mode::defaults("defaults", 0.0),
        Mode::defaults("defaults, margin 0.3", 0.3),
        Mode::without_backup("no backup, stop", false, false, 0.0, 0),
        Mode::without_backup("no backup, stop, decay relaxation", false, true, 0.0, 0),
        Mode::without_backup("no backup, fallback", true, false, 0.0, 0),
        Mode::without_backup("no backup, stop, margin 0.3", false, false, 0.3, 0),
        Mode::without_backup("no backup, stop, margin 0.3, decay relaxation", false, true, 0.3, 0),
        Mode::without_backup("no backup, stop, margin 0.6", false, false, 0.6, 0),
        Mode::without_backup("no backup, fallback, margin 0.3", true, false, 0.3, 0),
    ]);
}

#[test]
#[ignore = "a longer sweep: its figures are in docs/reliability.md"]
fn lookahead_sweep_report() {
    sweep(&[
        Mode::without_backup("no backup, stop, look-ahead 20", false, false, 0.0, 20),
        Mode::without_backup("no backup, stop, margin 0.3, look-ahead 20", false, false, 0.3, 20),
        Mode::without_backup("no backup, stop, margin 0.3, look-ahead 40", false, false, 0.3, 40),
        Mode::without_backup("no backup, fallback, margin 0.3, look-ahead 20", true, false, 0.3, 20),
    ]);
}
