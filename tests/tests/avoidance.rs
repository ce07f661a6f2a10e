//! Inter-agent avoidance: the psi chain along both agents' predictions
//! (`moving_chain.rs`) and the guard (`guard.rs`) that makes avoidance from
//! estimates a guarantee on the true trajectories.

mod common;

use approx::assert_relative_eq;
use dsmpc::{
    moving_chain, reach, run_dsmpc, BarrierUse, Fault, FaultKind, Metrics, OnInfeasible, Outcome, RunSettings,
};

fn random(seed: u64) -> dsmpc::Problem {
    dsmpc::build_scenario(dsmpc::generate::random(seed), "random", &dsmpc::Catalog::built_in()).unwrap()
}

#[test]
fn chain_coefficients_unroll_eq_psi() {
    // (z - 0.5)^2 and (z - 0.8)(z - 0.3)(z - 0.1).
    assert_eq!(moving_chain::coefficients(&[0.5, 0.5]), vec![0.25, -1.0, 1.0]);
    let c = moving_chain::coefficients(&[0.2, 0.7, 0.9]);
    for (got, want) in c.iter().zip([-0.024, 0.35, -1.2, 1.0]) {
        assert_relative_eq!(*got, want, epsilon = 1e-12);
    }
}

/// For fixed parameters the chain along a rollout is the generated psi_m.
#[test]
fn chain_along_a_rollout_is_the_generated_psi_for_a_still_obstacle() {
    let p = common::scenario("paper-3v.toml");
    let a = &p.agents()[0];
    let b: &BarrierUse = &a.barriers[0];
    let (nx, nu, m) = (a.nx(), a.nu(), b.barrier.relative_degree());
    let mut x = a.x0.clone();
    x[2] = 0.7;
    x[3] = 0.4;
    let u = [0.3, -0.2];
    let mut traj = x.clone();
    for k in 0..m {
        let mut next = vec![0.0; nx];
        a.model.step(&traj[k * nx..], &u, &a.params, &mut next);
        traj.extend(next);
    }
    let mut psi = vec![0.0; m + 1];
    b.barrier.psi(&x, &u[..nu], &a.params, &b.params, &b.phi, &mut psi);
    let chain = moving_chain::value(
        b,
        a.position_indices(),
        &traj,
        &traj,
        0,
        nx,
        &mut Default::default(),
        |_, _, _| {},
    );
    assert_relative_eq!(chain, psi[m], epsilon = 1e-10, max_relative = 1e-10);
}

/// Double integrator (forward Euler): p(2) = p + 2 delta v + delta^2 a, so
/// the reach at stage 2 is centred at the input box's midpoint with radius
/// delta^2 times the box's half-diagonal.
#[test]
fn reach_of_a_double_integrator_is_exact() {
    let p = (1..200u64)
        .map(random)
        .find(|p| p.agents()[0].model.name() == "double_integrator")
        .expect("a double-integrator scenario");
    let a = &p.agents()[0];
    let mut moved = vec![0.0; 4];
    a.model.step(&[0.0, 0.0, 1.0, 0.0], &[0.0, 0.0], &a.params, &mut moved);
    let delta = moved[0];
    let start = [0.1, -0.2, 0.3, 0.05];
    let r = reach::ball(a, &start, 2, 1);
    let mid: Vec<f64> = (0..2).map(|i| 0.5 * (a.u_min[i] + a.u_max[i])).collect();
    let half: f64 = (0..2)
        .map(|i| (0.5 * (a.u_max[i] - a.u_min[i])).powi(2))
        .sum::<f64>()
        .sqrt();
    assert_relative_eq!(
        r.centre[0],
        0.1 + 2.0 * delta * 0.3 + delta * delta * mid[0],
        epsilon = 1e-12
    );
    assert_relative_eq!(
        r.centre[1],
        -0.2 + 2.0 * delta * 0.05 + delta * delta * mid[1],
        epsilon = 1e-12
    );
    assert_relative_eq!(r.radius, delta * delta * half, epsilon = 1e-12);
    // The second input cannot move p(2): freeing it changes nothing.
    assert_relative_eq!(reach::ball(a, &start, 2, 2).radius, r.radius, epsilon = 1e-12);
}

/// Seed 17 (double integrators at up to 2 m/s): avoidance from the estimates
/// alone lets two of its agents collide by 0.09; the guard keeps them apart.
#[test]
fn inter_agent_avoidance_holds_for_seed_17() {
    let p = random(17);
    let m = Metrics::of(&p, &run_dsmpc(&p, &RunSettings::default()), "dsmpc", None, None);
    assert!(m.min_agent_d.unwrap() >= -1e-6, "{:?}", m.min_agent_d);
}

/// A neighbour that keeps failing (and falls back) is covered by the guard of
/// the agent that solves: no collision in fallback mode either.
#[test]
fn a_failing_neighbour_is_covered_by_the_others_guard() {
    let p = random(17);
    let faults = (0..p.steps())
        .map(|step| Fault {
            step,
            agent: 0,
            kind: FaultKind::IterationLimit,
        })
        .collect();
    let settings = RunSettings {
        on_infeasible: OnInfeasible::Fallback,
        faults,
        ..RunSettings::default()
    };
    let run = run_dsmpc(&p, &settings);
    assert!(run.fallbacks.len() >= p.steps() / 2, "{}", run.fallbacks.len());
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    assert!(m.min_agent_d.unwrap() >= -1e-6, "{:?}", m.min_agent_d);
}

/// Estimates that arrive one or two rounds late: the guard's ball covers
/// the extra rounds, so no two agents come closer than their distance (with
/// `--nocapture` it prints what degrades against no delay).
#[test]
fn stale_estimates_are_covered_by_the_guard() {
    for delay in [0, 1, 2] {
        for seed in [3, 5, 17] {
            // Encounters need the last round's commitments: with a delay
            // only formation neighbours are kept apart, by their reach.
            let p = match delay {
                0 => random(seed),
                _ => common::random_neighbours_only(seed, 0.0),
            };
            let settings = RunSettings {
                estimate_delay: delay,
                ..RunSettings::default()
            };
            let run = run_dsmpc(&p, &settings);
            let m = Metrics::of(&p, &run, "dsmpc", None, None);
            println!(
                "delay {delay}, seed {seed}: {:?}, {} steps, min agent d {:?}",
                run.outcome, m.steps, m.min_agent_d
            );
            assert!(
                m.min_agent_d.unwrap() >= -1e-6,
                "delay {delay}, seed {seed}: {:?}",
                m.min_agent_d
            );
        }
    }
}

/// Without backups, plans that keep a margin leave the guard room: on
/// seed 19 the guard of plans that only keep the distance cannot be met at
/// step 15; with the distance (0.3 m) as margin the run completes, and no
/// two agents come closer than the distance. With the defaults (backups and
/// commitments) it completes without the margin.
#[test]
fn an_avoidance_margin_leaves_the_guard_room() {
    let mut without_backup = RunSettings {
        on_infeasible: dsmpc::OnInfeasible::Stop,
        ..RunSettings::default()
    };
    without_backup.iteration.backup_steps = 0;
    let p = common::random_with_margin(19, 0.0);
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    assert_eq!(run.outcome, Outcome::Completed);
    assert!(m.min_agent_d.unwrap() >= -1e-6, "{:?}", m.min_agent_d);
    let run_with = |margin: f64| {
        let p = common::random_neighbours_only(19, margin);
        let run = run_dsmpc(&p, &without_backup);
        let m = Metrics::of(&p, &run, "dsmpc", None, None);
        (run.outcome, m)
    };
    let (outcome, _) = run_with(0.0);
    assert!(
        matches!(&outcome, Outcome::Infeasible { step: 15, cause, .. } if cause.to_string().contains("inter-agent guard")),
        "{outcome:?}"
    );
    let (outcome, m) = run_with(0.3);
    assert!(!matches!(outcome, Outcome::Infeasible { .. }), "{outcome:?}");
    assert!(m.min_agent_d.unwrap() >= -1e-6, "{:?}", m.min_agent_d);
}

/// The margin moves the psi chains' distance, not the guards'.
#[test]
fn the_margin_is_in_the_planning_distance_only() {
    let p = common::random_with_margin(3, 0.2);
    let mut checked = 0;
    for b in p.agents().iter().flat_map(|a| &a.barriers) {
        if let (Some(n), dsmpc::BarrierRole::BetweenAgents { distance, .. }) = (b.neighbour, b.barrier.role()) {
            assert_relative_eq!(n.distance, 0.3);
            assert_relative_eq!(b.params[distance], 0.5, epsilon = 1e-12);
            checked += 1;
        }
    }
    assert!(checked > 0);
}
