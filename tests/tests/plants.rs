//! Plants that are not the model (`PlantBuilder`, `[agents.plant]`): a plant
//! declared as its model gives the nominal run to the bit; gains, delays,
//! lags, disturbances and noise act as declared and repeat with their
//! seed; a declared disturbance is kept out of the barriers by the robust
//! rows, and an undeclared excess is recorded as violations recovered from.

mod common;

use approx::assert_relative_eq;
use common::*;
use dsmpc::{nominal_next, DisturbanceKind, Method, Metrics, PlantBuilder, Problem, RunSettings, World};

/// Scenario `name` for `steps` steps, every agent in `plant`.
fn in_plants(name: &str, steps: usize, plant: PlantBuilder) -> Problem {
    let mut b = scenario_builder(name);
    b.steps = steps;
    for a in &mut b.agents {
        a.plant = Some(plant.clone());
    }
    b.build().unwrap_or_else(|e| panic!("{e}"))
}

/// paper-3v-b's vehicles pushed every step by `bound` (px, py, vx, vy).
fn pushed(bound: [f64; 4], kind: DisturbanceKind, excess: f64) -> Problem {
    in_plants(
        "paper-3v-b.toml",
        300,
        PlantBuilder::default().disturbance(&bound, kind).excess(excess).seed(7),
    )
}

fn inputs(p: &Problem, u: [f64; 2]) -> Vec<Vec<f64>> {
    p.agents().iter().map(|_| u.to_vec()).collect()
}

#[test]
fn a_plant_declared_as_its_model_gives_the_nominal_run() {
    let settings = RunSettings::default();
    for method in [Method::Dsmpc, Method::NcDhcbf] {
        let nominal = dsmpc::run_controller(&scenario("paper-3v-b.toml").with_steps(80), method, &settings);
        let declared = dsmpc::run_controller(
            &in_plants("paper-3v-b.toml", 80, PlantBuilder::default()),
            method,
            &settings,
        );
        assert!(nominal.measured.is_empty());
        assert_eq!(
            declared.measured,
            declared.states,
            "{}: noise-free measurements",
            method.name()
        );
        assert_eq!(declared.states, nominal.states, "{}", method.name());
        assert_eq!(declared.inputs, nominal.inputs, "{}", method.name());
        assert_eq!(declared.barrier_values, nominal.barrier_values, "{}", method.name());
        assert_eq!(declared.fallbacks, nominal.fallbacks, "{}", method.name());
    }
}

#[test]
fn gains_and_delays_act_as_declared() {
    let p = in_plants(
        "paper-3v-b.toml",
        10,
        PlantBuilder::default().input_gain(&[0.5, 2.0]).delay(2),
    );
    let mut world = World::new(&p);
    let (u, rest) = (inputs(&p, [0.3, -0.2]), inputs(&p, [0.0, 0.0]));
    let x0 = world.states().to_vec();
    world.apply(&u);
    world.apply(&u);
    // Two steps of delay: the actuators held their rest input.
    assert_eq!(world.states(), nominal_next(&p, &nominal_next(&p, &x0, &rest), &rest));
    let before = world.states().to_vec();
    world.apply(&u);
    assert_eq!(world.states(), nominal_next(&p, &before, &inputs(&p, [0.15, -0.4])));
}

#[test]
fn a_lag_follows_the_command_with_its_time_constant() {
    let p = in_plants("paper-3v-b.toml", 10, PlantBuilder::default().lag(0.2));
    let mut world = World::new(&p);
    let u = inputs(&p, [0.4, -0.4]);
    let mut x = world.states().to_vec();
    let mut applied = 0.0;
    for _ in 0..5 {
        world.apply(&u);
        // The first-order lag held over delta = 0.1 s.
        applied += (1.0 - (-0.1f64 / 0.2).exp()) * (0.4 - applied);
        x = nominal_next(&p, &x, &inputs(&p, [applied, -applied]));
        for (a, b) in world.states().iter().flatten().zip(x.iter().flatten()) {
            assert_relative_eq!(*a, *b, max_relative = 1e-12);
        }
    }
}

#[test]
fn disturbance_and_noise_stay_in_their_bounds_and_repeat_with_their_seed() {
    let bound = [0.01, 0.005, 0.02, 0.0];
    let plant = |seed| {
        PlantBuilder::default()
            .disturbance(&bound, DisturbanceKind::Uniform)
            .noise(&[0.01, 0.01, 0.0, 0.0])
            .seed(seed)
    };
    let trace = |seed| {
        let p = in_plants("paper-3v-b.toml", 10, plant(seed));
        let mut world = World::new(&p);
        let u = inputs(&p, [0.2, 0.1]);
        let mut seen = Vec::new();
        for _ in 0..20 {
            let before = world.states().to_vec();
            world.apply(&u);
            let expected = nominal_next(&p, &before, &u);
            for (x, e) in world.states().iter().zip(&expected) {
                for k in 0..4 {
                    assert!((x[k] - e[k]).abs() <= bound[k], "w_{k} = {}", x[k] - e[k]);
                }
            }
            let measured = world.measure();
            for (y, x) in measured.iter().zip(world.states()) {
                assert!((y[0] - x[0]).abs() <= 0.01 && (y[1] - x[1]).abs() <= 0.01);
                assert_eq!(y[2..], x[2..], "no noise declared on the velocities");
            }
            seen.push(measured);
        }
        seen
    };
    assert_eq!(trace(3), trace(3));
    assert_ne!(trace(3), trace(4));
    // A bias is the bound itself at every step.
    let p = pushed([0.005, 0.005, 0.02, 0.02], DisturbanceKind::Bias, 1.0);
    let mut world = World::new(&p);
    let u = inputs(&p, [0.0, 0.0]);
    let before = world.states().to_vec();
    world.apply(&u);
    let pushed_by: Vec<f64> = (world.states()[0].iter().zip(&nominal_next(&p, &before, &u)[0]))
        .map(|(x, e)| x - e)
        .collect();
    for (w, b) in pushed_by.iter().zip([0.005, 0.005, 0.02, 0.02]) {
        assert_relative_eq!(*w, b, max_relative = 1e-9);
    }
}

#[test]
fn a_declared_disturbance_is_kept_out_of_the_barriers_and_an_excess_is_recovered_from() {
    let settings = RunSettings::default();
    // Toward the obstacle's side of the vehicles' way, at the bound.
    let bound = [0.004, 0.004, 0.01, 0.01];
    let declared = pushed(bound, DisturbanceKind::Bias, 1.0);
    let run = dsmpc::run_controller(&declared, Method::Dsmpc, &settings);
    let m = Metrics::for_controller(&declared, &run, Method::Dsmpc);
    assert_eq!(run.steps(), 300);
    assert_eq!(m.violations, 0, "{}", m.summary());
    assert!(m.min_barrier.unwrap() >= 0.0, "{}", m.summary());
    assert!(m.max_prediction_error.unwrap() > 0.005, "{}", m.summary());
    // Four times the bias it was declared for: outside, and back.
    let excess = pushed(bound, DisturbanceKind::Bias, 4.0);
    let run = dsmpc::run_controller(&excess, Method::Dsmpc, &settings);
    let m = Metrics::for_controller(&excess, &run, Method::Dsmpc);
    assert_eq!(run.steps(), 300, "no stop: {}", m.summary());
    assert!(m.violations > 0, "{}", m.summary());
    assert_eq!(m.violations_recovered, m.violations, "{}", m.summary());
    assert!(m.worst_violation.unwrap() < 0.0 && m.longest_violation_s > 0.0);
}
