//! The scenario zoo: its files are what `dsmpc gen zoo` writes, every one
//! loads, the decay relaxation turns a DHCBF stop into a safe run, and the
//! dynamics' curvature speeds up a nonlinear model's convex iteration.

mod common;

use common::scenario;
use dsmpc::{run_dsmpc, Metrics, RunSettings, RunStatus};

#[test]
fn the_zoo_files_are_the_generated_ones_and_load() {
    let scenarios = dsmpc::zoo::zoo_scenarios();
    assert_eq!(scenarios.len(), 2 * dsmpc::zoo::ZOO_MODELS.len());
    for (file, generated) in scenarios {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../scenarios/zoo")
            .join(&file);
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{file}: {e} (run `dsmpc gen zoo --out scenarios/zoo`)"));
        let body = text.lines().skip(1).collect::<Vec<_>>().join("\n") + "\n";
        assert_eq!(body, generated.to_toml(), "{file} differs from `dsmpc gen zoo`");
        scenario(&format!("zoo/{file}"));
    }
}

#[test]
fn decay_relaxation_keeps_going_where_the_dhcbf_stops() {
    // The paper's method (no backup, a failing program stops the run),
    // which keeps formation neighbours apart only.
    let p = scenario("zoo/double_integrator-formation.toml")
        .with_steps(60)
        .neighbours_only();
    let strict = run_dsmpc(&p, &RunSettings::paper());
    let m = Metrics::of(&p, &strict, "dsmpc", None, None);
    assert_eq!(m.status, RunStatus::Infeasible, "{}", m.summary());
    assert!(m.infeasible_cause.unwrap().to_string().contains("DHCBF"));

    let mut settings = RunSettings::paper();
    settings.iteration.decay_relaxation = true;
    let relaxed = run_dsmpc(&p, &settings);
    let m = Metrics::of(&p, &relaxed, "dsmpc", None, None);
    assert_eq!(m.status, RunStatus::Solved, "{}", m.summary());
    assert!(m.relaxed_solves > 0);
    assert!(
        m.min_d.unwrap() >= 0.0 && m.min_agent_d.unwrap() >= 0.0,
        "{}",
        m.summary()
    );
    // h >= 0 at every applied state, for every barrier (psi_0 of each).
    let smallest_h = (relaxed.barrier_values.iter().flatten().flatten())
        .map(|psi| psi[0])
        .fold(f64::INFINITY, f64::min);
    assert!(smallest_h >= 0.0, "h = {smallest_h}");

    // The defaults' backups go on without the relaxation, and safely.
    let m = Metrics::of(&p, &run_dsmpc(&p, &RunSettings::default()), "dsmpc", None, None);
    assert_eq!(m.status, RunStatus::Solved, "{}", m.summary());
    assert!(
        m.min_d.unwrap() >= 0.0 && m.min_agent_d.unwrap() >= 0.0,
        "{}",
        m.summary()
    );
}

#[test]
fn the_dynamics_curvature_cuts_the_solves_on_a_nonlinear_model_and_not_the_result() {
    // The unicycle's heading makes its dynamics nonlinear: without their
    // curvature the convex iteration is Gauss-Newton and converges slowly.
    let p = scenario("zoo/unicycle-detour.toml").with_steps(60);
    let with = Metrics::of(&p, &run_dsmpc(&p, &RunSettings::default()), "dsmpc", None, None);
    let mut settings = RunSettings::default();
    settings.iteration.curvature = false;
    let without = Metrics::of(&p, &run_dsmpc(&p, &settings), "dsmpc", None, None);
    assert_eq!((with.status, without.status), (RunStatus::Solved, RunStatus::Solved));
    let (fewer, more) = (with.solves_mean.unwrap(), without.solves_mean.unwrap());
    assert!(fewer < 0.5 * more, "{fewer} vs {more} solves per step");
    let (a, b) = (with.cost.unwrap(), without.cost.unwrap());
    assert!((a / b - 1.0).abs() < 1e-5, "cost {a} vs {b}");
}
