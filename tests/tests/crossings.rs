//! `dsmpc gen crossing`: every layout of every planar model and a mixed
//! team loads, joins no two agents by an edge, sends each agent across, and
//! is the same for the same seed; a few crossings run with the defaults keep
//! every distance and arrive (the sweep is `benches/crossings.sh`).

use dsmpc::crossing::{crossing, CrossingSpec, Layout};
use dsmpc::{Method, Metrics, Node, Problem, RunSettings, RunStatus};

fn spec(agents: usize, models: &[&str], layout: Layout, perturbed: bool) -> CrossingSpec {
    CrossingSpec {
        agents,
        models: models.iter().map(|m| m.to_string()).collect(),
        layout,
        perturbed,
        seed: 3,
        tp: 8,
        steps: 800,
    }
}

fn problem(s: &CrossingSpec) -> Problem {
    dsmpc::build_scenario(crossing(s).unwrap(), "crossing", &dsmpc::Catalog::built_in()).unwrap()
}

#[test]
fn every_crossing_loads_joins_no_two_agents_and_sends_each_across() {
    let teams: [&[&str]; 6] = [
        &["double_integrator"],
        &["paper_vehicle"],
        &["unicycle"],
        &["bicycle"],
        &["single_integrator"],
        &["unicycle", "bicycle", "double_integrator"],
    ];
    for team in teams {
        for layout in [Layout::Circle, Layout::Groups] {
            for perturbed in [false, true] {
                let s = spec(7, team, layout, perturbed);
                let p = problem(&s);
                let label = format!("{team:?} {layout:?} perturbed={perturbed}");
                assert_eq!(p.agents().len(), 7, "{label}");
                assert_eq!(p.edges().len(), 7, "{label}: one edge per agent, from its own place");
                for (i, e) in p.edges().iter().enumerate() {
                    assert!(matches!(e.from, Node::Leader(_)), "{label}: an edge between agents");
                    let a = &p.agents()[e.to];
                    assert_eq!(a.model.name(), team[i % team.len()], "{label}: the models in turn");
                    let Node::Leader(l) = e.from else { unreachable!() };
                    let place = p.leaders()[l].reference.at(0.0);
                    let way = ((place[0] - a.x0[0]).powi(2) + (place[1] - a.x0[1]).powi(2)).sqrt();
                    assert!(way >= 5.9, "{label}: agent {} goes only {way} m", a.name);
                    if layout == Layout::Circle && !perturbed {
                        assert!(
                            (place[0] + a.x0[0]).abs() + (place[1] + a.x0[1]).abs() < 1e-3,
                            "{label}: not opposite"
                        );
                    }
                }
                assert!(
                    p.agents().iter().all(|a| a.encounters.is_some()),
                    "{label}: encounters kept"
                );
                assert_eq!(
                    crossing(&s).unwrap().to_toml(),
                    crossing(&s).unwrap().to_toml(),
                    "{label}: reproducible"
                );
            }
        }
    }
    assert!(crossing(&spec(1, &["unicycle"], Layout::Circle, false)).is_err());
    let error = crossing(&spec(4, &["point_mass_3d"], Layout::Circle, false))
        .err()
        .unwrap();
    assert!(error.contains("planar"), "{error}");
}

#[test]
fn small_crossings_keep_every_distance_and_arrive() {
    for s in [
        spec(4, &["unicycle", "bicycle", "double_integrator"], Layout::Circle, true),
        spec(6, &["unicycle"], Layout::Groups, false),
    ] {
        let p = problem(&s);
        let run = dsmpc::run_controller(&p, Method::Dsmpc, &RunSettings::default());
        let m = Metrics::for_controller(&p, &run, Method::Dsmpc);
        assert_eq!(m.status, RunStatus::Solved, "{}", m.summary());
        assert!(m.min_agent_d.unwrap() >= -1e-6, "{}", m.summary());
        assert!(m.closest_agents.unwrap() >= 0.3 - 1e-6, "{}", m.summary());
        assert!(m.converged_step.is_some(), "{}", m.summary());
    }
}
