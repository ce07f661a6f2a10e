//! Faults: a failing subproblem (injected iteration limit, NaN or missing
//! neighbour estimate) falls back, is reported and corrupts no other agent;
//! delayed estimates keep the run safe.

mod common;

use common::*;
use dsmpc::{run_dsmpc, Fault, FaultKind, Metrics, OnInfeasible, Outcome, RunSettings};

fn with_fault(kind: FaultKind) -> RunSettings {
    RunSettings {
        on_infeasible: OnInfeasible::Fallback,
        faults: vec![Fault {
            step: 40,
            agent: 1,
            kind,
        }],
        ..RunSettings::default()
    }
}

#[test]
fn an_injected_failure_falls_back_is_reported_and_corrupts_no_one_else() {
    let p = scenario("paper-3v-b.toml");
    let clean = run_dsmpc(&p, &RunSettings::default());
    for (kind, says) in [
        (FaultKind::IterationLimit, "iteration limit"),
        (FaultKind::NanEstimate, "non-finite"),
        (FaultKind::MissingEstimate, "no estimate received"),
    ] {
        let run = run_dsmpc(&p, &with_fault(kind));
        assert_eq!(run.outcome, Outcome::Completed, "{kind:?}");
        assert_eq!(run.fallbacks.len(), 1, "{kind:?}: {:?}", run.fallbacks);
        let f = &run.fallbacks[0];
        assert!(
            f.step == 40 && f.agent == "2" && f.cause.to_string().contains(says),
            "{kind:?}: {f:?}"
        );
        // The other agents' decisions at the fault step are exactly those of the clean run.
        for i in [0, 2] {
            assert_eq!(
                run.inputs[40][i], clean.inputs[40][i],
                "{kind:?}: agent {i} was affected"
            );
        }
        assert!(
            run.states.iter().flatten().flatten().all(|v| v.is_finite()),
            "{kind:?}: NaN spread"
        );
        let m = Metrics::of(&p, &run, "dsmpc", None, None);
        assert!(m.min_d.unwrap() >= -1e-6, "{kind:?}");
        assert!(bound_violation(&p, &run) <= 1e-6, "{kind:?}");
    }
}

/// An injected failure: by default the agent applies its plan of record and
/// the run goes on, the failure recorded; in stop mode the run stops there.
#[test]
fn an_injected_failure_goes_on_by_default_and_stops_in_stop_mode() {
    let p = scenario("paper-3v-b.toml");
    let settings = RunSettings {
        faults: vec![Fault {
            step: 40,
            agent: 1,
            kind: FaultKind::NanEstimate,
        }],
        ..RunSettings::default()
    };
    let run = run_dsmpc(&p, &settings);
    assert_eq!(run.outcome, Outcome::Completed);
    let f = &run.fallbacks[0];
    assert_eq!((f.step, f.agent.as_str()), (40, "2"));
    assert!(f.cause.to_string().contains("non-finite"), "{}", f.cause);
    let stop = RunSettings {
        on_infeasible: OnInfeasible::Stop,
        ..settings
    };
    let Outcome::Infeasible { step, agent, cause } = run_dsmpc(&p, &stop).outcome else {
        panic!("the run went on")
    };
    assert_eq!((step, agent.as_str()), (40, "2"));
    assert!(cause.to_string().contains("non-finite"), "{cause}");
}

/// Delayed estimates: safe and feasible for 1 and 2 rounds of delay; what
/// degrades is printed (`cargo test -p dsmpc-tests --test faults -- --nocapture`).
#[test]
fn delayed_estimates_keep_the_run_safe() {
    let p = scenario("paper-3v-b.toml");
    for delay in [0, 1, 2] {
        let run = run_dsmpc(
            &p,
            &RunSettings {
                estimate_delay: delay,
                ..RunSettings::default()
            },
        );
        let m = Metrics::of(&p, &run, "dsmpc", Some(5), Some(0.1));
        println!(
            "delay {delay}: {} , min d {:.4}, max r {:.3}, cost {:.1}, converged at {:?}",
            m.status,
            m.min_d.unwrap(),
            m.max_r.unwrap(),
            m.cost.unwrap(),
            m.converged_step
        );
        assert_eq!(run.outcome, Outcome::Completed, "delay {delay}");
        assert!(m.min_d.unwrap() >= -1e-6, "delay {delay}");
        assert!(min_invariant_psi(&run) >= -1e-6, "delay {delay}");
        assert!(bound_violation(&p, &run) <= 1e-6, "delay {delay}");
    }
}
