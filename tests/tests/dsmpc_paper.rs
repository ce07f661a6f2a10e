//! DSMPC on the paper's problems (`scenarios/paper-3v*.toml`), checked on the
//! true simulated trajectories: safety, bounds, forward invariance,
//! feasibility, convergence, and the effect of each constraint.

mod common;

use common::*;
use dsmpc::{run_dsmpc, Metrics, OnInfeasible, Outcome, RunSettings, RunStatus};

const TABLE_1: [(usize, f64); 5] = [(2, 0.1), (3, 0.1), (5, 0.1), (5, 0.4), (5, 0.8)];

fn assert_safe_and_solved(name: &str, tp: usize, gamma: f64) -> (dsmpc::Problem, dsmpc::Run) {
    let p = with(scenario(name), tp, gamma);
    let run = run_dsmpc(&p, &RunSettings::paper());
    let m = Metrics::of(&p, &run, "dsmpc", Some(tp), Some(gamma));
    let label = format!("{name} tp={tp} gamma={gamma}");
    assert_eq!(run.outcome, Outcome::Completed, "{label}");
    assert_eq!(run.steps(), 300, "{label}");
    assert!(
        run.statuses.iter().flatten().all(|s| s.is_usable()),
        "{label}: a subproblem was not solved"
    );
    assert!(m.min_d.unwrap() >= -1e-6, "{label}: collision, min d = {:?}", m.min_d);
    assert!(
        bound_violation(&p, &run) <= 1e-6,
        "{label}: bounds violated by {}",
        bound_violation(&p, &run)
    );
    assert!(
        min_invariant_psi(&run) >= -1e-6,
        "{label}: psi_l < 0: {}",
        min_invariant_psi(&run)
    );
    (p, run)
}

#[test]
fn paper_3v_b_every_table_1_row_is_safe_and_feasible() {
    for (tp, gamma) in TABLE_1 {
        let (p, run) = assert_safe_and_solved("paper-3v-b.toml", tp, gamma);
        if tp == 5 {
            let e = final_formation_error(&p, &run);
            assert!(e < 0.05, "tp={tp} gamma={gamma}: formation error {e} after 300 steps");
        }
    }
}

#[test]
fn paper_3v_tp5_is_safe_feasible_and_converges() {
    let (p, run) = assert_safe_and_solved("paper-3v.toml", 5, 0.1);
    assert!(final_formation_error(&p, &run) < 0.05);
}

/// With Tp = 2 and 3, an input changes a position only O(delta^2) within the
/// horizon while it costs ||u||_R^2 in full, so the optimal inputs are small
/// and the formation still moves at step 300 (largest errors 0.85 at Tp = 2,
/// 0.19 at Tp = 3; docs/results.md#where-the-rows-differ-from-the-papers-and-why).
/// Kept visible: it fails.
#[test]
#[ignore = "short horizons do not reach the formation within 300 steps (slow, not unsafe)"]
fn paper_3v_b_short_horizons_converge_within_300_steps() {
    for tp in [2, 3] {
        let (p, run) = assert_safe_and_solved("paper-3v-b.toml", tp, 0.1);
        assert!(
            final_formation_error(&p, &run) < 0.05,
            "tp={tp}: {}",
            final_formation_error(&p, &run)
        );
    }
}

#[test]
fn paper_3v_short_horizons_report_infeasibility_with_agent_step_and_group() {
    for tp in [2, 3] {
        let p = with(scenario("paper-3v.toml"), tp, 0.1);
        let run = run_dsmpc(&p, &RunSettings::paper());
        let Outcome::Infeasible { step, agent, cause } = &run.outcome else {
            panic!("tp={tp}: expected an infeasible run, got {:?}", run.outcome);
        };
        assert_eq!(agent, "2", "tp={tp}: the most permissive vehicle (phi = 0.9) fails");
        assert!(*step > 0 && *step < 300);
        assert!(cause.to_string().contains("DHCBF"), "tp={tp}: {cause}");
        let m = Metrics::of(&p, &run, "dsmpc", Some(tp), Some(0.1));
        assert_eq!(m.status, RunStatus::Infeasible);
        assert_eq!(m.infeasible_step, Some(*step));
        assert_eq!(m.steps, *step, "metrics cover the steps before the failure");
        assert!(m.min_d.unwrap() >= -1e-6, "no collision before the failure either");
    }
}

/// The infeasibility at Tp = 2 is genuine: no input sequence on a grid of the
/// input box (vertices included) meets psi_m >= 0 at both stages.
#[test]
fn paper_3v_tp2_infeasibility_is_genuine() {
    let p = with(scenario("paper-3v.toml"), 2, 0.1);
    let run = run_dsmpc(&p, &RunSettings::paper());
    let a = &p.agents()[1];
    let b = &a.barriers[0];
    let x0 = run.states.last().unwrap()[1].clone();
    let grid: Vec<f64> = (0..11).map(|i| -0.5 + 0.1 * i as f64).collect();
    let mut best = f64::NEG_INFINITY;
    for &u0x in &grid {
        for &u0y in &grid {
            let (mut x1, mut psi) = (vec![0.0; 4], [0.0; 3]);
            b.barrier.psi(&x0, &[u0x, u0y], &a.params, &b.params, &b.phi, &mut psi);
            let first = psi[2];
            a.model.step(&x0, &[u0x, u0y], &a.params, &mut x1);
            for &u1x in &grid {
                for &u1y in &grid {
                    b.barrier.psi(&x1, &[u1x, u1y], &a.params, &b.params, &b.phi, &mut psi);
                    best = best.max(first.min(psi[2]));
                }
            }
        }
    }
    assert!(best < 0.0, "a feasible input sequence exists: {best}");
}

#[test]
fn the_barrier_constraint_is_active_at_some_steps() {
    let p = scenario("paper-3v-b.toml");
    let run = run_dsmpc(&p, &RunSettings::default());
    let active = run.safety_margins.iter().flatten().filter(|m| m.abs() < 1e-6).count();
    assert!(active > 0, "psi_m >= 0 never binds");
}

#[test]
fn small_gamma_makes_compatibility_bind_and_changes_the_trajectory() {
    let base = run_dsmpc(&scenario("paper-3v-b.toml"), &RunSettings::default());
    let small = run_dsmpc(&with(scenario("paper-3v-b.toml"), 5, 0.01), &RunSettings::default());
    assert_eq!(small.outcome, Outcome::Completed);
    let binding = |run: &dsmpc::Run| run.compat_margins.iter().flatten().filter(|m| m.abs() < 1e-6).count();
    assert!(
        binding(&small) > binding(&base),
        "{} vs {}",
        binding(&small),
        binding(&base)
    );
    assert!(binding(&small) >= 10, "binds at only {} agent-steps", binding(&small));
    let diff = base
        .states
        .iter()
        .flatten()
        .flatten()
        .zip(small.states.iter().flatten().flatten())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(diff > 1e-3, "trajectories differ by only {diff}");
}

#[test]
fn without_the_barrier_an_agent_passes_through_the_obstacle() {
    let mut b = scenario_builder("paper-3v.toml");
    b.agents.iter_mut().for_each(|a| a.avoid = Some(Vec::new()));
    let p = b.build().unwrap();
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", Some(5), Some(0.1));
    assert!(m.min_d.unwrap() < -0.1, "min d = {:?}", m.min_d);
}

#[test]
fn moving_the_obstacle_changes_min_d() {
    let a = Metrics::of(
        &scenario("paper-3v.toml"),
        &run_dsmpc(&scenario("paper-3v.toml"), &RunSettings::default()),
        "dsmpc",
        None,
        None,
    );
    let b = Metrics::of(
        &scenario("paper-3v-b.toml"),
        &run_dsmpc(&scenario("paper-3v-b.toml"), &RunSettings::default()),
        "dsmpc",
        None,
        None,
    );
    assert!((a.min_d.unwrap() - b.min_d.unwrap()).abs() > 1e-3);
}

/// Without a backup, the fallback of the shifted plan.
#[test]
fn fallback_mode_goes_on_and_records_every_fallback() {
    let p = with(scenario("paper-3v.toml"), 3, 0.1);
    let mut settings = RunSettings {
        on_infeasible: OnInfeasible::Fallback,
        ..RunSettings::default()
    };
    settings.iteration.backup_steps = 0;
    let run = run_dsmpc(&p, &settings);
    assert_eq!(run.outcome, Outcome::Completed);
    assert_eq!(run.steps(), 300);
    assert!(!run.fallbacks.is_empty());
    assert!(run
        .fallbacks
        .iter()
        .all(|f| f.agent == "2" && f.cause.to_string().contains("infeasible")));
    let m = Metrics::of(&p, &run, "dsmpc", Some(3), Some(0.1));
    assert_eq!(m.fallbacks, run.fallbacks.len());
    assert_eq!(m.fallback_steps.len(), run.fallbacks.len());
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let p = scenario("paper-3v-b.toml");
    let run_with = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| run_dsmpc(&p, &RunSettings::default()))
    };
    let (one, two) = (run_with(1), run_with(2));
    assert_eq!(one.states, two.states);
    assert_eq!(one.inputs, two.inputs);
}

/// The fast solver settings (tolerances 1e-4, no iterative refinement) and
/// real-time iteration, also without equilibration (the swarm benchmark's
/// fastest choice), keep the closed loop near the tight converged run, for
/// the paper's method and for the defaults, on both paper scenarios. Each
/// case's bounds on the relative cost difference and the absolute min d and
/// max r differences are about 4x what it measures (never more than 5x;
/// `docs/results.md#settings-effect`): the runs are deterministic, and a
/// bound much wider would not see a change in how the fast settings solve.
#[test]
fn fast_settings_and_real_time_iteration_stay_close_to_the_tight_run() {
    // (paper's method, scenario, rti, equilibrate, [cost, min d, max r])
    const CASES: [(bool, &str, bool, bool, [f64; 3]); 12] = [
        (true, "paper-3v.toml", false, true, [6.6e-4, 1.8e-7, 2.2e-4]),
        (true, "paper-3v.toml", true, true, [1.7e-3, 4.1e-6, 3.4e-3]),
        (true, "paper-3v.toml", true, false, [1.8e-3, 2.7e-6, 3.0e-3]),
        (true, "paper-3v-b.toml", false, true, [8.6e-4, 4.6e-4, 4.8e-3]),
        (true, "paper-3v-b.toml", true, true, [5e-3, 2e-3, 2e-2]),
        (true, "paper-3v-b.toml", true, false, [5e-3, 2e-3, 2e-2]),
        (false, "paper-3v.toml", false, true, [5.5e-5, 3.7e-5, 7.3e-4]),
        (false, "paper-3v.toml", true, true, [6.2e-4, 8.0e-5, 1.2e-2]),
        (false, "paper-3v.toml", true, false, [6.1e-4, 7.8e-5, 1.2e-2]),
        (false, "paper-3v-b.toml", false, true, [8.9e-5, 2.2e-7, 2.0e-3]),
        (false, "paper-3v-b.toml", true, true, [2.4e-4, 2.1e-6, 4.4e-3]),
        (false, "paper-3v-b.toml", true, false, [2.0e-4, 7.5e-7, 3.8e-3]),
    ];
    for (paper, name, rti, equilibrate, [cost, min_d, max_r]) in CASES {
        let base = if paper {
            RunSettings::paper()
        } else {
            RunSettings::default()
        };
        let p = scenario(name);
        let tight = Metrics::of(&p, &run_dsmpc(&p, &base), "dsmpc", None, None);
        let mut settings = RunSettings {
            iteration: dsmpc::IterationSettings {
                backup_steps: base.iteration.backup_steps,
                terminal_cost: base.iteration.terminal_cost,
                ..dsmpc::IterationSettings::fast()
            },
            ..base.clone()
        };
        settings.iteration.conic.equilibrate = equilibrate;
        settings.iteration.real_time = rti;
        let run = run_dsmpc(&p, &settings);
        let label = format!("{name} rti={rti} equilibrate={equilibrate} paper={paper}");
        assert_eq!(run.outcome, Outcome::Completed, "{label}");
        assert!(min_invariant_psi(&run) >= -1e-6, "{label}: {}", min_invariant_psi(&run));
        let m = Metrics::of(&p, &run, "dsmpc", None, None);
        let (c, t) = (m.cost.unwrap(), tight.cost.unwrap());
        assert!((c / t - 1.0).abs() < cost, "{label}: cost {c} vs {t}");
        let (d, t) = (m.min_d.unwrap(), tight.min_d.unwrap());
        assert!((d - t).abs() < min_d, "{label}: min d {d} vs {t}");
        let (r, t) = (m.max_r.unwrap(), tight.max_r.unwrap());
        assert!((r - t).abs() < max_r, "{label}: max r {r} vs {t}");
    }
}

/// paper-3v moved by `shift` in the plane: agents, bounds, obstacle, leader.
fn translated(shift: [f64; 2]) -> dsmpc::Problem {
    let mut b = scenario_builder("paper-3v.toml");
    for a in &mut b.agents {
        let position = a.model.position();
        for v in [&mut a.x0, &mut a.state_min, &mut a.state_max].into_iter().flatten() {
            for (axis, &k) in position.iter().enumerate() {
                v[k] += shift[axis];
            }
        }
    }
    for (_, params) in b.obstacles.iter_mut().flat_map(|o| o.barriers.iter_mut()) {
        for (k, v) in params.iter_mut() {
            match k.as_str() {
                "cx" => *v += shift[0],
                "cy" => *v += shift[1],
                _ => {}
            }
        }
    }
    for l in &mut b.leaders {
        let states = match &mut l.reference {
            dsmpc::Reference::Constant(x) => vec![x],
            dsmpc::Reference::Waypoints(w) => w.iter_mut().map(|(_, x)| x).collect(),
        };
        for x in states {
            x[0] += shift[0];
            x[1] += shift[1];
        }
    }
    b.build().unwrap()
}

#[test]
fn moving_the_whole_scene_far_from_the_origin_changes_nothing() {
    // The programs' data, and so Clarabel's stopping tests, must not depend
    // on where the origin is: the same problem 1 km away gives the same run.
    let p = scenario("paper-3v.toml");
    for fast in [false, true] {
        let mut settings = RunSettings::default();
        if fast {
            settings.iteration = dsmpc::IterationSettings::fast();
            settings.iteration.real_time = true;
        }
        let here = run_dsmpc(&p, &settings);
        let shift = [1000.0, -700.0];
        let far = run_dsmpc(&translated(shift), &settings);
        assert_eq!(far.outcome, here.outcome, "fast={fast}");
        let mut worst: f64 = 0.0;
        for (a, b) in here.states.iter().zip(&far.states) {
            for (x, y) in a.iter().zip(b) {
                worst = worst
                    .max((x[0] + shift[0] - y[0]).abs())
                    .max((x[1] + shift[1] - y[1]).abs());
            }
        }
        eprintln!("fast={fast}: largest position difference {worst:.2e}");
        assert!(worst < 1e-3, "fast={fast}: trajectories differ by {worst}");
    }
}
