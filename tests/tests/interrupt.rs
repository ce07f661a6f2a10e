//! Runs stop on request ([`dsmpc::Cancel`]) before their next step, for
//! every controller, and keep every step taken: the records end at the last
//! finished step and the metrics say `interrupted`.

mod common;

use common::*;
use dsmpc::{Cancel, Method, Metrics, Outcome, RunSettings, RunStatus};
use std::time::Duration;

fn cancelled() -> RunSettings {
    let settings = RunSettings::default();
    settings.cancel.cancel();
    settings
}

#[test]
fn every_controller_asked_to_stop_before_it_starts_takes_no_step() {
    let p = scenario("paper-3v-b.toml");
    for controller in Method::ALL {
        let run = dsmpc::run_controller(&p, controller, &cancelled());
        assert_eq!(run.outcome, Outcome::Interrupted { step: 0 }, "{}", controller.name());
        assert_eq!((run.steps(), run.states.len()), (0, 1), "{}", controller.name());
        let m = Metrics::for_controller(&p, &run, controller);
        assert_eq!(m.status, RunStatus::Interrupted);
        assert!(m.summary().contains("interrupted before step 0"), "{}", m.summary());
    }
}

#[test]
fn a_run_stopped_from_another_thread_keeps_the_steps_it_took() {
    // Long enough that only the request ends it within the test's time.
    let p = scenario("paper-3v-b.toml").with_steps(200_000);
    let cancel = Cancel::new();
    let settings = RunSettings {
        cancel: cancel.clone(),
        ..RunSettings::default()
    };
    let stopper = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(500));
        cancel.cancel();
    });
    let run = dsmpc::run_dsmpc(&p, &settings);
    stopper.join().unwrap();
    let Outcome::Interrupted { step } = run.outcome else {
        panic!("not interrupted: {:?}", run.outcome);
    };
    assert!(step > 0 && step < 200_000, "stopped before step {step}");
    assert_eq!(run.steps(), step);
    assert_eq!(run.states.len(), step + 1);
    assert_eq!(run.predictions.len(), step);
    // The steps taken are the uninterrupted run's.
    let whole = dsmpc::run_dsmpc(&p.clone().with_steps(step), &RunSettings::default());
    assert_eq!(whole.states, run.states);
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    assert_eq!(
        (m.status, m.steps, m.converged_step),
        (RunStatus::Interrupted, step, None)
    );
}
