//! Declarations are matched by identity, not by name: two models of one
//! module name (`fleet_a::vehicle`, 2 states, and `fleet_b::vehicle`, 4
//! states) in one crate. A barrier or Lyapunov function of one never fits
//! an agent of the other (a clear error from `build`, not a panic in the
//! run), a team of both with one obstacle builds, and a catalogue that
//! holds both names both.

use dsmpc::{Catalog, ProblemBuilder, VehicleModel};
use dsmpc_tests::fleets::{agent_b, fleet_a, fleet_b, team};

fn message(b: &ProblemBuilder) -> String {
    match b.build() {
        Ok(_) => panic!("built"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn same_named_models_are_different_declarations() {
    assert_eq!(fleet_a::vehicle::Model::NAME, fleet_b::vehicle::Model::NAME);
    assert_ne!(fleet_a::vehicle::Model::ID, fleet_b::vehicle::Model::ID);
    assert_eq!(fleet_a::rock::Barrier::MODEL_ID, fleet_a::vehicle::Model::ID);
    assert_eq!(fleet_b::formation::Lyapunov::MODEL_ID, fleet_b::vehicle::Model::ID);
    assert!(fleet_a::vehicle::Model.module_path().ends_with("fleet_a::vehicle"));
}

#[test]
fn a_team_of_both_with_one_obstacle_builds_and_runs() {
    let p = team().build().expect("a valid team");
    let run = dsmpc::run_dsmpc(&p, &dsmpc::RunSettings::default());
    assert_eq!(run.outcome, dsmpc::Outcome::Completed);
    // Each agent avoids the rock through its own model's barrier.
    for (i, a) in p.agents().iter().enumerate() {
        assert_eq!(a.barriers.len(), 1, "agent {i}");
        assert_eq!(a.barriers[0].barrier.model_id(), a.model.id(), "agent {i}");
    }
}

#[test]
fn the_other_fleets_lyapunov_function_is_rejected() {
    let mut b = team();
    b.agents[1] = agent_b("b", -0.5).lyapunov(&fleet_a::formation::Lyapunov, &[]);
    assert_eq!(
        message(&b),
        "agent `b`, field `lyapunov`: Lyapunov function `formation` is declared for another model called \
         `vehicle` (a different declaration of the same name), not this agent's"
    );
}

#[test]
fn the_other_fleets_barrier_is_no_obstacle_for_it() {
    let mut b = team();
    b.obstacles[0]
        .barriers
        .retain(|(barrier, _)| barrier.model_id() == fleet_a::vehicle::Model::ID);
    assert_eq!(
        message(&b),
        "agent `b`, field `avoid`: obstacle `rock` has no barrier for model `vehicle` (its barrier `rock` of \
         model `vehicle` is declared for another model of that name)"
    );
}

#[test]
fn a_catalogue_with_both_names_both() {
    let catalog = Catalog::built_in()
        .with_model(&fleet_a::vehicle::Model)
        .with_model(&fleet_b::vehicle::Model);
    assert_eq!(catalog.models().iter().filter(|m| m.name() == "vehicle").count(), 2);
    assert!(catalog.model("vehicle").is_none());
    let error = catalog.ambiguity("vehicle").unwrap();
    assert!(
        error.starts_with("2 models called `vehicle` in the catalogue"),
        "{error}"
    );
    assert!(
        error.contains("fleet_a::vehicle`") && error.contains("fleet_b::vehicle`"),
        "{error}"
    );
    assert_eq!(catalog.ambiguity("paper_vehicle"), None);
    // The same declaration registered twice is one.
    let once = Catalog::default()
        .with_model(&fleet_a::vehicle::Model)
        .with_model(&fleet_a::vehicle::Model);
    assert_eq!(once.models().len(), 1);
    assert!(once.model("vehicle").is_some());
}

/// A scenario that names the ambiguous model is rejected at its line, naming
/// both; one that does not name it loads.
#[test]
fn a_scenario_cannot_name_an_ambiguous_model() {
    let catalog = Catalog::built_in()
        .with_model(&fleet_a::vehicle::Model)
        .with_model(&fleet_b::vehicle::Model);
    let file = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper-3v.toml");
    assert!(dsmpc::load_scenario(&file, &catalog).is_ok());
    let text = std::fs::read_to_string(&file).unwrap();
    let renamed = text.replacen("model = \"paper_vehicle\"", "model = \"vehicle\"", 1);
    let line = renamed.lines().position(|l| l.contains("model = \"vehicle\"")).unwrap() + 1;
    let Err(e) = dsmpc::parse_scenario(&renamed, "renamed.toml", &catalog) else {
        panic!("loaded");
    };
    assert_eq!(e.line, line, "{e}");
    assert!(e.field.ends_with("field `model`"), "{e}");
    assert!(e.message.starts_with("2 models called `vehicle`"), "{e}");
}
