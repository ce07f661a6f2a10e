//! The estimates before the first step: the input-free rollout from x(0)
//! (default) equals the paper's x(0) at every stage for vehicles at rest,
//! and follows a moving vehicle; moving random starts are valid for every
//! planar model.

mod common;

use common::scenario;
use dsmpc::generate::{random_with, RandomOptions, PLANAR_MODELS};
use dsmpc::{Estimates, InitialEstimate};

#[test]
fn at_rest_the_rollout_is_the_papers_hold() {
    for name in ["paper-3v.toml", "paper-3v-b.toml"] {
        let p = scenario(name);
        let rollout = Estimates::initial(&p, InitialEstimate::Rollout);
        let hold = Estimates::initial(&p, InitialEstimate::Hold);
        assert_eq!(rollout.states, hold.states, "{name}");
        assert_eq!(rollout.inputs, hold.inputs, "{name}");
    }
}

#[test]
fn a_moving_start_is_rolled_out_without_input() {
    let options = RandomOptions {
        model: Some("double_integrator".into()),
        moving: true,
        ..RandomOptions::default()
    };
    let p = dsmpc::build_scenario(random_with(3, &options), "moving", &dsmpc::Catalog::built_in()).unwrap();
    let e = Estimates::initial(&p, InitialEstimate::Rollout);
    let (a, states) = (&p.agents()[0], &e.states[0]);
    assert!(a.x0[2] != 0.0 || a.x0[3] != 0.0, "agent 0 starts at rest: {:?}", a.x0);
    for k in 0..p.tuning().tp {
        let (x, next) = (&states[4 * k..4 * k + 4], &states[4 * k + 4..4 * k + 8]);
        // p+ = p + delta v, v+ = v (no input).
        assert!(
            (next[0] - x[0] - 0.1 * x[2]).abs() < 1e-12 && next[2] == x[2],
            "stage {k}"
        );
    }
}

#[test]
fn moving_random_starts_are_valid_for_every_planar_model() {
    for model in PLANAR_MODELS {
        let mut moving = 0;
        for seed in 1..=30 {
            let options = RandomOptions {
                model: Some(model.into()),
                moving: true,
                ..RandomOptions::default()
            };
            let scenario = random_with(seed, &options);
            let text = scenario.to_toml();
            let p = dsmpc::parse_scenario(&text, "moving", &dsmpc::Catalog::built_in())
                .unwrap_or_else(|e| panic!("{model} seed {seed}: {e}"));
            assert!(p.agents().iter().all(|a| a.model.name() == model));
            assert_eq!(
                text,
                random_with(seed, &options).to_toml(),
                "{model} seed {seed}: not reproducible"
            );
            moving += p
                .agents()
                .iter()
                .filter(|a| a.x0[2..].iter().any(|v| *v != 0.0))
                .count()
                .min(1);
        }
        // Every model with a velocity or heading state starts moving in most seeds.
        if model != "single_integrator" {
            assert!(moving >= 25, "{model}: only {moving} of 30 seeds start moving");
        }
    }
}
