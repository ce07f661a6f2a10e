//! A distributed loop split into partitions, one thread each, that hear one
//! another only through an [`Exchange`] (an in-memory board here; over
//! Zenoh between processes): every agent's trajectory is bit-identical to
//! the one loop that runs all agents, and a stop is decided alike.

mod common;

use dsmpc::generate::{swarm, SwarmSpec};
use dsmpc::{Controller, EstimateReport, Exchange, Method, OnInfeasible, PlanReport, Problem, Run, RunSettings};
use std::collections::BTreeMap;
use std::sync::{Arc, Barrier, Mutex};

/// Reports posted by every partition, by step; a barrier closes each exchange.
struct Board {
    plans: Mutex<BTreeMap<usize, Vec<PlanReport>>>,
    estimates: Mutex<BTreeMap<usize, Vec<EstimateReport>>>,
    barrier: Barrier,
}

/// One partition's view of the board; `lossy` loses some estimate reports.
struct Member(Arc<Board>, bool);

/// Posts `local` under `step`, waits for every partition, returns the others' reports.
fn swap<R: Clone>(
    board: &Board,
    reports: &Mutex<BTreeMap<usize, Vec<R>>>,
    step: usize,
    local: &[R],
    agent: impl Fn(&R) -> usize,
) -> Vec<R> {
    reports
        .lock()
        .unwrap()
        .entry(step)
        .or_default()
        .extend_from_slice(local);
    board.barrier.wait();
    let mine: Vec<usize> = local.iter().map(&agent).collect();
    let all = reports.lock().unwrap()[&step].clone();
    all.into_iter().filter(|r| !mine.contains(&agent(r))).collect()
}

impl Exchange for Member {
    fn plans(&mut self, step: usize, local: &[PlanReport]) -> Vec<PlanReport> {
        swap(&self.0, &self.0.plans, step, local, |r| r.agent)
    }

    fn estimates(&mut self, step: usize, local: &[EstimateReport]) -> Vec<EstimateReport> {
        let mut heard = swap(&self.0, &self.0.estimates, step, local, |r| r.agent);
        if self.1 {
            // A third of the others' reports never arrive.
            heard.retain(|r| !(step + r.agent).is_multiple_of(3));
        }
        heard
    }
}

/// Runs `problem` split into `parts`, one thread each (losing reports when
/// `lossy`); returns each part's agents and run.
fn partitioned(problem: &Problem, settings: &RunSettings, parts: &[Vec<usize>], lossy: bool) -> Vec<(Vec<usize>, Run)> {
    let board = Arc::new(Board {
        plans: Mutex::default(),
        estimates: Mutex::default(),
        barrier: Barrier::new(parts.len()),
    });
    std::thread::scope(|s| {
        let handles: Vec<_> = (parts.iter())
            .map(|local| {
                let member = Box::new(Member(board.clone(), lossy));
                s.spawn(move || {
                    let mut c = Controller::of_agents(problem, Method::Dsmpc, settings, local.clone(), member).unwrap();
                    for _ in 0..problem.steps() {
                        if !c.advance() {
                            break;
                        }
                    }
                    (local.clone(), c.close().0)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

/// Every agent's states and inputs equal to the bit, and the same outcome;
/// returns the run of the one loop.
fn assert_same(problem: &Problem, settings: &RunSettings, parts: &[Vec<usize>]) -> Run {
    let whole = dsmpc::run_controller(problem, dsmpc::Method::Dsmpc, settings);
    for (local, run) in partitioned(problem, settings, parts, false) {
        assert_eq!(run.outcome, whole.outcome, "partition {local:?}");
        assert_eq!(run.steps(), whole.steps(), "partition {local:?}");
        for &i in &local {
            for t in 0..=whole.steps() {
                let (a, b) = (&run.states[t][i], &whole.states[t][i]);
                assert!(
                    a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits()),
                    "agent {i}, step {t}: {a:?} != {b:?}"
                );
            }
            for t in 0..whole.steps() {
                assert_eq!(run.inputs[t][i], whole.inputs[t][i], "agent {i}, step {t}");
                assert_eq!(run.statuses[t][i], whole.statuses[t][i], "agent {i}, step {t}");
            }
        }
        let fallbacks = |r: &Run| -> Vec<(usize, String)> {
            (r.fallbacks.iter())
                .filter(|f| local.iter().any(|&i| problem.agents()[i].name == f.agent))
                .map(|f| (f.step, f.agent.clone()))
                .collect()
        };
        assert_eq!(fallbacks(&run), fallbacks(&whole), "partition {local:?}");
    }
    whole
}

#[test]
fn paper_3v_one_agent_per_partition_is_bit_identical() {
    let settings = RunSettings::default();
    assert_same(
        &common::scenario("paper-3v.toml"),
        &settings,
        &[vec![0], vec![1], vec![2]],
    );
    assert_same(&common::scenario("paper-3v-b.toml"), &settings, &[vec![0, 2], vec![1]]);
}

#[test]
fn a_stop_and_fallbacks_are_decided_alike() {
    let problem = common::with(common::scenario("paper-3v.toml"), 3, 0.1).with_steps(80);
    let stopped = assert_same(&problem, &RunSettings::paper(), &[vec![0], vec![1], vec![2]]);
    assert_eq!(stopped.steps(), 65);
    // Without backups the shifted plan falls back where the stop was.
    let mut fallback = RunSettings {
        on_infeasible: OnInfeasible::Fallback,
        ..RunSettings::default()
    };
    fallback.iteration.backup_steps = 0;
    let went_on = assert_same(&problem, &fallback, &[vec![0, 1], vec![2]]);
    assert!(went_on.steps() == 80 && !went_on.fallbacks.is_empty());
    // With them, plans of record and commitments cross the partition alike.
    let defaults = assert_same(&problem, &RunSettings::default(), &[vec![0], vec![1, 2]]);
    assert_eq!(defaults.steps(), 80);
}

fn swarm_of_16() -> Problem {
    let spec = SwarmSpec {
        agents: 16,
        obstacles: 3,
        seed: 2,
        tp: 5,
        steps: 40,
        formation: dsmpc::generate::Formation::Grid,
    };
    let problem = dsmpc::parse_scenario(&swarm(&spec).to_toml(), "swarm", &dsmpc::Catalog::built_in())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(problem
        .agents()
        .iter()
        .any(|a| a.barriers.iter().any(|b| b.neighbour.is_some())));
    problem
}

#[test]
fn a_swarm_with_avoidance_over_three_partitions_is_bit_identical() {
    let problem = swarm_of_16();
    let mut rti = RunSettings::default();
    rti.iteration.real_time = true;
    let parts: [Vec<usize>; 3] = [(0..5).collect(), (5..11).collect(), (11..16).collect()];
    // Partitions hear agents of the others.
    assert!(!dsmpc::heard_by(&problem, &parts[1]).is_empty());
    assert_same(&problem, &rti, &parts);
}

#[test]
fn agents_that_meet_across_partitions_hear_each_other_and_run_alike() {
    // No edge joins the agents of the two parts: their encounters need
    // every commitment, so each part hears every other agent.
    let problem = common::scenario("crossing.toml").with_steps(120);
    let parts = [vec![0, 2], vec![1, 3]];
    assert_eq!(dsmpc::heard_by(&problem, &parts[0]), vec![1, 3]);
    let run = assert_same(&problem, &RunSettings::default(), &parts);
    assert!(!run.encounters.is_empty());
}

#[test]
fn a_partition_hears_only_its_neighbours() {
    let problem = common::scenario("paper-3v.toml");
    // Agent 1 (index 0) receives from 2 and 3; they receive from the leader only.
    assert_eq!(dsmpc::heard_by(&problem, &[0]), vec![1, 2]);
    assert_eq!(dsmpc::heard_by(&problem, &[1]), Vec::<usize>::new());
    assert_eq!(dsmpc::heard_by(&problem, &[0, 1]), vec![2]);
}

#[test]
fn lost_estimate_reports_are_stale_estimates_and_the_guard_keeps_agents_apart() {
    let problem = swarm_of_16();
    let mut rti = RunSettings::default();
    rti.iteration.real_time = true;
    let parts: [Vec<usize>; 2] = [(0..8).collect(), (8..16).collect()];
    let runs = partitioned(&problem, &rti, &parts, true);
    let whole = dsmpc::run_controller(&problem, dsmpc::Method::Dsmpc, &rti);
    // Each agent's states from the partition that ran it.
    let steps = runs.iter().map(|(_, r)| r.steps()).min().unwrap();
    assert!(steps > 10, "stopped at step {steps}");
    let state = |t: usize, i: usize| -> &Vec<f64> {
        let (_, run) = runs.iter().find(|(local, _)| local.contains(&i)).unwrap();
        &run.states[t][i]
    };
    let mut differs = false;
    for t in 0..=steps {
        for (i, a) in problem.agents().iter().enumerate() {
            differs |= t < whole.states.len() && state(t, i) != &whole.states[t][i];
            for n in a.barriers.iter().filter_map(|b| b.neighbour) {
                let gap = (a.position_indices().iter())
                    .map(|&k| (state(t, i)[k] - state(t, n.agent)[k]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                assert!(
                    gap >= n.distance - 1e-9,
                    "step {t}: agents {i} and {} {gap} apart",
                    n.agent
                );
            }
        }
    }
    assert!(differs, "losing reports changed nothing");
}
