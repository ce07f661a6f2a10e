//! The controller you step ([`dsmpc::Controller`]): stepped with the states
//! of a plant of one's own it gives the records of `run_controller` when
//! that plant is the model, for every method; it says what is wrong with a
//! bad state and loses nothing; a plant that is not the model is recorded
//! as it went.

mod common;

use common::*;
use dsmpc::{nominal_next, Controller, Failure, Method, Outcome, Run, RunSettings, SolveStatus, StepError};
use std::time::Duration;

/// Everything two runs record but their wall times, equal to the bit.
fn assert_same_records(a: &Run, b: &Run, what: &str) {
    assert_eq!(a.states, b.states, "{what}: states");
    assert_eq!(a.inputs, b.inputs, "{what}: inputs");
    assert_eq!(a.barrier_values, b.barrier_values, "{what}: psi");
    assert_eq!(a.statuses, b.statuses, "{what}: statuses");
    assert_eq!(a.predictions, b.predictions, "{what}: predictions");
    assert_eq!(a.etas, b.etas, "{what}: etas");
    assert_eq!(a.fallbacks, b.fallbacks, "{what}: fallbacks");
    assert_eq!(a.deferrals, b.deferrals, "{what}: deferrals");
    assert_eq!(a.outcome, b.outcome, "{what}: outcome");
}

/// `method` stepped for `steps` steps with states from `plant`, then once
/// more so that the last step's next states are recorded.
fn stepped_with(
    p: &dsmpc::Problem,
    method: Method,
    settings: &RunSettings,
    steps: usize,
    plant: impl Fn(&[Vec<f64>], &[Vec<f64>]) -> Vec<Vec<f64>>,
) -> Run {
    let mut c = Controller::new(p, method, settings);
    let mut x: Vec<Vec<f64>> = p.agents().iter().map(|a| a.x0.clone()).collect();
    for _ in 0..steps {
        let Ok(u) = c.step(&x) else { break };
        x = plant(&x, u);
    }
    let _ = c.step(&x);
    c.close().0
}

#[test]
fn every_method_stepped_with_the_nominal_plant_gives_the_runs_records() {
    let p = scenario("paper-3v-b.toml");
    let settings = RunSettings::default();
    for method in Method::ALL {
        let short = p.clone().with_steps(25);
        let run = dsmpc::run_controller(&short, method, &settings);
        let stepped = stepped_with(&p, method, &settings, run.steps(), |x, u| nominal_next(&p, x, u));
        assert_same_records(&stepped, &run, method.name());
    }
}

#[test]
fn a_bad_state_is_an_error_naming_the_agent_and_nothing_is_lost() {
    let p = scenario("paper-3v.toml");
    let mut c = Controller::new(&p, Method::Dsmpc, &RunSettings::default());
    let x0: Vec<Vec<f64>> = p.agents().iter().map(|a| a.x0.clone()).collect();
    let first = c.step(&x0).expect("a good start").to_vec();
    let mut next = nominal_next(&p, &x0, &first);
    let expected = next.clone();
    next[1][2] = f64::NAN;
    let error = c.step(&next).unwrap_err();
    assert_eq!(error.to_string(), "agent `2`: state `vx` is NaN");
    assert_eq!(
        c.step(&next[..2]).unwrap_err(),
        StepError::Count { expected: 3, given: 2 }
    );
    next[1] = vec![0.0; 3];
    let error = c.step(&next).unwrap_err();
    assert_eq!(error.to_string(), "agent `2`: a state of 3 values, its model has 4");
    assert_eq!(
        (c.steps(), c.run().steps()),
        (1, 0),
        "the step decided waits for good states"
    );
    c.step(&expected).expect("good states");
    assert_eq!(c.run().states[1], expected);
    assert_eq!(c.run().inputs[0], first);
}

#[test]
fn a_plant_that_is_not_the_model_is_recorded_as_it_went() {
    let p = scenario("paper-3v-b.toml");
    // Drag 10 % off and input gains 0.9 and 1.1: the states measured are not
    // the ones predicted, and the record holds the measured ones.
    let world = |x: &[Vec<f64>], u: &[Vec<f64>]| -> Vec<Vec<f64>> {
        (x.iter().zip(u))
            .map(|(x, u)| {
                let (delta, a) = (0.1, -3.3);
                let gains = [0.9, 1.1];
                vec![
                    x[0] + delta * x[2],
                    x[1] + delta * x[3],
                    x[2] + delta * (a * x[2].powi(3) + gains[0] * u[0]),
                    x[3] + delta * (a * x[3].powi(3) + gains[1] * u[1]),
                ]
            })
            .collect()
    };
    let run = stepped_with(&p, Method::Dsmpc, &RunSettings::default(), 100, world);
    assert_eq!((run.steps(), &run.outcome), (100, &Outcome::Completed));
    for t in 0..run.steps() {
        assert_eq!(run.states[t + 1], world(&run.states[t], &run.inputs[t]), "step {t}");
    }
    let predicted_next = nominal_next(&p, &run.states[10], &run.inputs[10]);
    assert_ne!(run.states[11], predicted_next, "the plant is not the model");
}

#[test]
fn a_part_of_the_agents_runs_only_a_distributed_method() {
    let p = scenario("paper-3v.toml");
    let settings = RunSettings::default();
    for method in [Method::NcDhcbf, Method::ClfCbf, Method::Centralized] {
        let refused = Controller::of_agents(&p, method, &settings, vec![0], Box::new(dsmpc::AllLocal));
        let message = refused.err().expect("refused");
        assert!(
            message.contains("only dsmpc and mpc-dc run on a part of them"),
            "{message}"
        );
    }
    let out_of_range = Controller::of_agents(&p, Method::Dsmpc, &settings, vec![3], Box::new(dsmpc::AllLocal));
    assert_eq!(
        out_of_range.err().as_deref(),
        Some("agent index 3: the problem has 3 agents")
    );
}

#[test]
fn a_refused_run_refuses_its_first_step() {
    let p = scenario("mixed-team.toml");
    let mut settings = RunSettings::default();
    settings.iteration.backup_steps = 0;
    let mut c = Controller::new(&p, Method::Dsmpc, &settings);
    let x0: Vec<Vec<f64>> = p.agents().iter().map(|a| a.x0.clone()).collect();
    let error = c.step(&x0).unwrap_err();
    assert!(matches!(error, StepError::Stopped(Outcome::Refused { .. })), "{error}");
    assert!(error.to_string().starts_with("refused: "), "{error}");
}

#[test]
fn past_the_deadline_an_agent_applies_its_plan_of_record_and_the_run_goes_on() {
    let p = scenario("paper-3v-b.toml").with_steps(40);
    let none = dsmpc::run_controller(&p, Method::Dsmpc, &RunSettings::default());
    let generous = RunSettings {
        compute_deadline: Some(Duration::from_secs(60)),
        ..RunSettings::default()
    };
    assert_same_records(
        &dsmpc::run_controller(&p, Method::Dsmpc, &generous),
        &none,
        "a deadline never met",
    );
    let passed = RunSettings {
        compute_deadline: Some(Duration::ZERO),
        ..RunSettings::default()
    };
    let mut c = Controller::new(&p, Method::Dsmpc, &passed);
    while c.run().steps() < p.steps() && c.advance() {}
    assert_eq!(c.fell_back(), vec![true; 3], "no solve finished before the deadline");
    let (run, _) = c.close();
    assert_eq!((run.steps(), &run.outcome), (40, &Outcome::Completed));
    assert_eq!(run.fallbacks.len(), 40 * 3);
    let deadline = SolveStatus::Failed(Failure::Deadline);
    assert!(
        run.fallbacks.iter().all(|f| f.cause == deadline),
        "{:?}",
        run.fallbacks[0]
    );
    assert!(min_invariant_psi(&run) >= 0.0, "the plans of record keep the barriers");
}
