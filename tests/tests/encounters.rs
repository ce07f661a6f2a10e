//! Encounters (`docs/method.md#encounters`): agents that no edge joins keep
//! their distance as they meet, whatever their models, through the
//! commitments of the agents nearest to them.

mod common;

use dsmpc::{run_dsmpc, Metrics, Problem, Run, RunSettings, RunStatus};

/// The smallest distance between any two agents over the run, less 0.3.
fn closest_pair(p: &Problem, run: &Run) -> f64 {
    let position =
        |x: &[f64], i: usize| -> Vec<f64> { p.agents()[i].position_indices().iter().map(|&k| x[k]).collect() };
    let mut smallest = f64::INFINITY;
    for states in &run.states {
        for i in 0..states.len() {
            for j in i + 1..states.len() {
                let (a, b) = (position(&states[i], i), position(&states[j], j));
                let gap = a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
                smallest = smallest.min(gap - 0.3);
            }
        }
    }
    smallest
}

#[test]
fn agents_of_two_models_without_an_edge_keep_their_distance_as_they_cross() {
    let p = common::scenario("crossing.toml");
    assert!(p.agents().iter().all(|a| a.encounters.is_some()));
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    assert_eq!(m.status, RunStatus::Solved, "{}", m.summary());
    assert!(m.min_agent_d.unwrap() >= 0.0, "{:?}", m.min_agent_d);
    assert!(closest_pair(&p, &run) >= 0.0);
    assert!(m.min_d.unwrap() >= 0.0);
    // Each agent meets the three others; every pair is counted once.
    assert!(m.encounter_pairs >= 4, "{} pairs met", m.encounter_pairs);
    assert!(m.converged_step.is_some(), "{}", m.summary());

    // Without encounter slots nothing keeps them apart: they collide.
    let builder = common::scenario_builder("crossing.toml");
    let mut avoidance = builder.avoidance.clone().unwrap();
    avoidance.encounter_slots = 0;
    let off = dsmpc::ProblemBuilder {
        avoidance: Some(avoidance),
        ..builder
    }
    .build()
    .unwrap();
    assert!(off.agents().iter().all(|a| a.encounters.is_none()));
    let run = run_dsmpc(&off, &RunSettings::default());
    assert!(closest_pair(&off, &run) < 0.0);
}

#[test]
fn agents_with_more_agents_near_than_slots_are_named_and_still_kept_apart() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/crossing.toml")).unwrap();
    let one_slot = format!("{text}encounters = 1\n");
    let p = dsmpc::parse_scenario(&one_slot, "one slot", &dsmpc::Catalog::built_in()).unwrap();
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    assert!(m.crowded_steps > 0, "{}", m.summary());
    let names: Vec<&str> = p.agents().iter().map(|a| a.name.as_str()).collect();
    assert!(!m.crowded_agents.is_empty() && m.crowded_agents.iter().all(|a| names.contains(&a.as_str())));
    let first = &m.crowded_agents[0];
    assert!(
        m.summary()
            .contains(&format!("crowded: {} agent steps of agents `{first}`", m.crowded_steps)),
        "{}",
        m.summary()
    );
    // Beyond the cap the commitments still keep them apart.
    assert!(m.min_agent_d.unwrap() >= 0.0, "{}", m.summary());
}

#[test]
fn agents_that_start_too_close_or_too_many_slots_are_errors() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/crossing.toml")).unwrap();
    let catalog = dsmpc::Catalog::built_in();
    let close = text.replace("x0 = [0.1, -3.0]", "x0 = [-2.9, 0.2]");
    let e = dsmpc::parse_scenario(&close, "close", &catalog)
        .err()
        .expect("an error")
        .to_string();
    assert!(
        e.contains("agents `east` and `north` start 0.141 apart, closer than 0.3"),
        "{e}"
    );
    let many = format!("{text}encounters = 40\n");
    let e = dsmpc::parse_scenario(&many, "many", &catalog)
        .err()
        .expect("an error")
        .to_string();
    assert!(e.contains("avoidance.encounters") && e.contains("at most 32"), "{e}");
}

#[test]
fn two_agents_at_full_speed_straight_at_each_other_never_come_closer_than_the_distance() {
    // The two double integrators of the crossing start 6 m apart on one
    // line at their speed bound (1 m/s) toward each other, with |u| <= 0.5:
    // 2 m of braking between them, and no edge joining them.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/crossing.toml")).unwrap();
    let head_on = text
        .replace("x0 = [-3.0, 0.1, 0.0, 0.0]", "x0 = [-3.0, 0.0, 1.0, 0.0]")
        .replace("x0 = [3.0, -0.1, 0.0, 0.0]", "x0 = [3.0, 0.0, -1.0, 0.0]")
        .replace("state = [3.0, 0.1, 0.0, 0.0]", "state = [3.0, 0.0, 0.0, 0.0]")
        .replace("state = [-3.0, -0.1, 0.0, 0.0]", "state = [-3.0, 0.0, 0.0, 0.0]");
    let p = dsmpc::parse_scenario(&head_on, "head-on", &dsmpc::Catalog::built_in()).unwrap_or_else(|e| panic!("{e}"));
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    assert_eq!(m.status, RunStatus::Solved, "{}", m.summary());
    assert!(closest_pair(&p, &run) >= 0.0, "{}", closest_pair(&p, &run));
    assert!(m.min_d.unwrap() >= 0.0);
}

#[test]
fn two_agents_at_rest_within_the_backoff_of_each_other_plan_and_go() {
    // 0.0005 m beyond their distance, at rest: x(1) of a double integrator
    // is x(0) whatever the input, so a row asking the backoff (1e-3 m)
    // there could never be met, and both would stay on their records.
    let text = r#"
name = "touching"
delta = 0.1
steps = 150
[controller]
tp = 6
gamma = 0.5
lambda = 0.9
[defaults]
input_min = [-0.5, -0.5]
input_max = [0.5, 0.5]
phi = 0.4
[[agents]]
name = "east"
model = "double_integrator"
x0 = [-0.15025, 0.0, 0.0, 0.0]
state_min = [-inf, -inf, -1.0, -1.0]
state_max = [inf, inf, 1.0, 1.0]
q = [2.0, 2.0, 0.5, 0.5]
k = [[1.0, 0.0, 1.5, 0.0], [0.0, 1.0, 0.0, 1.5]]
[[agents]]
name = "west"
model = "double_integrator"
x0 = [0.15025, 0.0, 0.0, 0.0]
state_min = [-inf, -inf, -1.0, -1.0]
state_max = [inf, inf, 1.0, 1.0]
q = [2.0, 2.0, 0.5, 0.5]
k = [[1.0, 0.0, 1.5, 0.0], [0.0, 1.0, 0.0, 1.5]]
[[leaders]]
name = "east-goal"
state = [-2.0, 0.0, 0.0, 0.0]
[[leaders]]
name = "west-goal"
state = [2.0, 0.0, 0.0, 0.0]
[[edges]]
from = "east-goal"
to = "east"
offset = [0.0, 0.0, 0.0, 0.0]
[[edges]]
from = "west-goal"
to = "west"
offset = [0.0, 0.0, 0.0, 0.0]
[avoidance]
distance = 0.3
phi = 0.4
"#;
    let p = dsmpc::parse_scenario(text, "touching", &dsmpc::Catalog::built_in()).unwrap_or_else(|e| panic!("{e}"));
    let run = run_dsmpc(&p, &RunSettings::default());
    let m = Metrics::of(&p, &run, "dsmpc", None, None);
    assert_eq!(m.fallbacks, 0, "{}", m.summary());
    assert!(m.converged_step.is_some(), "{}", m.summary());
    assert!(closest_pair(&p, &run) >= 0.0, "{}", closest_pair(&p, &run));
}

#[test]
fn a_lookout_without_bound_looks_at_everyone_instead_of_every_cell() {
    // Input bounds of 1e308 make an agent's lookout (its reach) astronomic:
    // its encounter search compares it with every agent, and the run goes on.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/crossing.toml")).unwrap();
    let huge = text.replacen("input_max = [0.5, 0.5]", "input_max = [1e308, 0.5]", 1);
    let p = dsmpc::parse_scenario(&huge, "huge", &dsmpc::Catalog::built_in()).unwrap_or_else(|e| panic!("{e}"));
    let run = run_dsmpc(&p.with_steps(2), &RunSettings::default());
    assert_eq!(run.steps(), 2);
}

/// Two agents that no edge joins, one 1 m behind the other and much
/// faster: braking, the one behind runs into the one ahead, and the start
/// is reported unviable (with encounter slots; without them nothing keeps
/// the two apart, and nothing is promised).
#[test]
fn a_start_from_which_two_strangers_brake_into_each_other_is_unviable() {
    let text = |encounters: usize| {
        format!(
            r#"
delta = 0.1
steps = 10

[controller]
tp = 5
gamma = 0.5
lambda = 0.9

[defaults]
model = "double_integrator"
state_min = [-inf, -inf, -2.0, -2.0]
state_max = [inf, inf, 2.0, 2.0]
input_min = [-0.5, -0.5]
input_max = [0.5, 0.5]
k = [[1.0, 0.0, 1.5, 0.0], [0.0, 1.0, 0.0, 1.5]]

[[agents]]
name = "back"
x0 = [0.0, 0.0, 1.5, 0.0]

[[agents]]
name = "front"
x0 = [1.0, 0.0, 0.2, 0.0]

[[leaders]]
name = "L"
state = [10.0, 0.0, 0.0, 0.0]

[[edges]]
from = "L"
to = "back"
offset = [-1.0, 0.0, 0.0, 0.0]

[[edges]]
from = "L"
to = "front"
offset = [0.0, 0.0, 0.0, 0.0]

[avoidance]
distance = 0.3
phi = 0.5
encounters = {encounters}
"#
        )
    };
    let parse = |n: usize| dsmpc::parse_scenario(&text(n), "strangers", &dsmpc::Catalog::built_in()).unwrap();
    let unviable = dsmpc::unviable_starts(&parse(4), 200);
    let names: Vec<_> = unviable.iter().map(|u| (u.agent.as_str(), u.what.as_str())).collect();
    // (Each agent's brake is checked over its own steps: the front one is
    // at rest before the back one reaches it.)
    assert_eq!(names, [("back", "agent `front`")], "{unviable:?}");
    assert!(dsmpc::unviable_starts(&parse(0), 200).is_empty());
}
