//! Heap allocations of the hot loop, counted with a counting allocator:
//! one agent's step (convex iterations: assembly, conic solves, rollouts,
//! evaluations) after warm-up allocates only what Clarabel allocates, once
//! per conic solve; and a report of a whole DSMPC round (which also builds
//! the step inputs, exchanges estimates and records the run).
//! `cargo test --release -p dsmpc-tests --test step_allocations -- --include-ignored --nocapture`

mod common;

use dsmpc::generate::{swarm, SwarmSpec};
use dsmpc::{agent_program, Controller, ConvexIteration, IterationSettings, Method, RunSettings, SafetyForm, Solution};
mod counting;

use counting::{in_this_thread, ALLOCATIONS};
use std::sync::atomic::Ordering;
use std::sync::Mutex;

/// The tests of this file count one global allocator: one at a time.
static SERIAL: Mutex<()> = Mutex::new(());

/// Agent i in closed loop on its own, the agents it hears from or avoids
/// held at their initial states, through `solve_into`: allocations and conic
/// solves over 20 steps after five warm-up steps.
fn allocations_per_conic_solve(p: &dsmpc::Problem, i: usize, settings: IterationSettings) -> (usize, usize) {
    let (nx, nu) = (p.agents()[i].nx(), p.agents()[i].nu());
    let mut input = dsmpc::isolated_input(p, i);
    let mut solver = ConvexIteration::new(agent_program(p, i, SafetyForm::Dhcbf, settings.terminal_cost), settings);
    let mut out = Solution::default();
    let (mut allocations, mut solves) = (0, 0);
    let mut setups = 0;
    for step in 0..25 {
        let before = in_this_thread();
        solver.solve_into(&input, &mut out);
        // A change of the rows left out sets Clarabel up afresh, which
        // allocates inside Clarabel: such a step is not counted (a plan's
        // brake that comes within reach of an obstacle brings its backup
        // rows back, twice in these closed loops at most).
        if step >= 5 && out.setups == 0 {
            allocations += in_this_thread() - before;
            solves += out.solves;
        }
        setups += usize::from(step >= 5 && out.setups > 0);
        assert!(setups <= 2, "step {step}: Clarabel set up afresh {setups} times");
        assert!(out.status.is_usable(), "step {step}: {}", out.status);
        // Receding horizon: apply u(0), start from the shifted plan.
        input.blocks[0].x0.copy_from_slice(&out.x[0][nx..2 * nx]);
        let u = &mut input.blocks[0].u_guess;
        u.copy_from_slice(&out.u[0]);
        u.rotate_left(nu);
    }
    (allocations, solves)
}

#[test]
fn an_agent_step_allocates_only_inside_clarabel() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let rti = IterationSettings {
        real_time: true,
        ..IterationSettings::fast()
    };
    // paper-3v's first agent (an obstacle), and the middle agent of a
    // generated swarm (obstacles, inter-agent avoidance with guard rows).
    let paper = common::scenario("paper-3v.toml");
    let spec = SwarmSpec {
        agents: 9,
        obstacles: 3,
        seed: 1,
        tp: 5,
        steps: 30,
        formation: dsmpc::generate::Formation::Grid,
    };
    let swarm = dsmpc::parse_scenario(&swarm(&spec).to_toml(), "swarm", &dsmpc::Catalog::built_in())
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(swarm.agents()[4].barriers.iter().any(|b| b.neighbour.is_some()));
    for (problem, i) in [(&paper, 0), (&swarm, 4)] {
        // The look-ahead is for models without a backup (docs/method.md#lookahead).
        let lookahead = IterationSettings {
            lookahead: 20,
            backup_steps: 0,
            ..IterationSettings::default()
        };
        for (label, settings) in [
            ("converged", IterationSettings::default()),
            ("real-time iteration", rti.clone()),
            ("converged, 20 steps of look-ahead", lookahead),
        ] {
            let (allocations, solves) = allocations_per_conic_solve(problem, i, settings);
            println!(
                "{}, {label}: {allocations} allocations in {solves} conic solves",
                problem.name()
            );
            // Clarabel 0.11 allocates once per solve() (it refills the map of
            // its iteration sub-timers); everything of ours reuses its buffers.
            assert_eq!(
                allocations, solves,
                "{label}: allocations beyond Clarabel's one per solve"
            );
        }
    }
}

#[test]
#[ignore = "a report, not a check"]
fn allocations_per_round() {
    let _serial = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let p = common::scenario("paper-3v.toml");
    for (label, rti) in [("converged", false), ("real-time iteration", true)] {
        let mut settings = RunSettings::default();
        settings.iteration.real_time = rti;
        let mut c = Controller::new(&p, Method::Dsmpc, &settings);
        for _ in 0..5 {
            c.advance();
        }
        let before = ALLOCATIONS.load(Ordering::SeqCst);
        let rounds = 20;
        for _ in 0..rounds {
            c.advance();
        }
        let per_round = (ALLOCATIONS.load(Ordering::SeqCst) - before) as f64 / rounds as f64;
        println!(
            "{label}: {per_round:.0} allocations per round of 3 agents ({:.0} per agent step)",
            per_round / 3.0
        );
    }
}
