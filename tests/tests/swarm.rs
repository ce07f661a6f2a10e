//! Generated swarms: valid scenarios, and DSMPC keeps agents apart and off
//! the obstacles using only its neighbours' estimates.

mod common;

use dsmpc::generate::{swarm, Formation, SwarmSpec};
use dsmpc::{run_dsmpc, Metrics, Outcome, RunSettings};

fn shaped(formation: Formation, agents: usize, obstacles: usize, seed: u64, steps: usize) -> SwarmSpec {
    SwarmSpec {
        agents,
        obstacles,
        seed,
        tp: 5,
        steps,
        formation,
    }
}

#[test]
fn generated_swarms_are_valid_scenarios() {
    for formation in [Formation::Grid, Formation::Ring, Formation::Line] {
        for (n, m, seed) in [(1, 0, 1), (2, 1, 2), (7, 3, 3), (30, 5, 4), (100, 10, 5)] {
            let text = swarm(&shaped(formation, n, m, seed, 50)).to_toml();
            let p = dsmpc::parse_scenario(&text, "swarm", &dsmpc::Catalog::built_in())
                .unwrap_or_else(|e| panic!("{e}\n{text}"));
            let label = format!("{formation:?} n = {n}");
            assert_eq!(p.agents().len(), n, "{label}");
            assert_eq!(p.obstacles().len(), m, "{label}");
            for i in 0..n {
                let incoming = p.in_edges(i).count();
                assert!(
                    (1..=3).contains(&incoming),
                    "{label}: agent {i} has {incoming} neighbours"
                );
            }
            assert_eq!(
                text,
                swarm(&shaped(formation, n, m, seed, 50)).to_toml(),
                "the same seed gives the same file"
            );
        }
    }
}

#[test]
fn a_swarm_stays_apart_and_off_the_obstacles() {
    for (formation, n) in [(Formation::Grid, 9), (Formation::Ring, 12), (Formation::Line, 8)] {
        let p = dsmpc::parse_scenario(
            &swarm(&shaped(formation, n, 4, 7, 150)).to_toml(),
            "swarm",
            &dsmpc::Catalog::built_in(),
        )
        .unwrap();
        assert!(p
            .agents()
            .iter()
            .any(|a| a.barriers.iter().any(|b| b.neighbour.is_some())));
        let run = run_dsmpc(&p, &RunSettings::default());
        let m = Metrics::of(&p, &run, "dsmpc", Some(5), Some(0.1));
        assert_eq!(run.outcome, Outcome::Completed, "{formation:?}: {:?}", run.outcome);
        assert!(
            m.min_d.unwrap() >= -1e-6,
            "{formation:?}: obstacle collision: {:?}",
            m.min_d
        );
        assert!(
            m.min_agent_d.unwrap() >= -1e-6,
            "{formation:?}: agents collided: {:?}",
            m.min_agent_d
        );
        assert!(common::min_invariant_psi(&run) >= -1e-6, "{formation:?}");
    }
}
