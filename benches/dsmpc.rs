//! criterion benchmarks: generated functions, one agent step (with
//! real-time iteration: one convex solve), one round of paper-3v and of
//! N = 3, 100 and 1000 swarm agents.
//!
//! `cargo bench --bench dsmpc`; `dsmpc bench` prints the end-to-end figures.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use dsmpc::models::barriers::paper_vehicle::circle;
use dsmpc::models::paper_vehicle;
use dsmpc::{agent_program, Controller, ConvexIteration, Method, Problem, RunSettings, SafetyForm, Solution};
use std::hint::black_box;
use std::path::Path;

fn paper_3v() -> Problem {
    dsmpc::load_scenario(
        Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/paper-3v.toml")),
        &dsmpc::Catalog::built_in(),
    )
    .expect("paper-3v loads")
}

fn swarm(agents: usize) -> Problem {
    let spec = dsmpc::generate::SwarmSpec {
        agents,
        obstacles: agents / 10,
        seed: 1,
        tp: 5,
        steps: 10,
        formation: dsmpc::generate::Formation::Grid,
    };
    dsmpc::build_scenario(dsmpc::generate::swarm(&spec), "swarm", &dsmpc::Catalog::built_in()).expect("swarm loads")
}

fn generated(c: &mut Criterion) {
    let (x, u, p) = ([-1.0, -0.5, 0.6, 0.2], [0.3, -0.1], [0.1, -3.0]);
    let (mut fx, mut a, mut b) = ([0.0; 4], [0.0; 16], [0.0; 8]);
    c.bench_function("paper_vehicle f + Jacobians", |bench| {
        bench.iter(|| paper_vehicle::Model::linearize_into(black_box(&x), black_box(&u), &p, &mut fx, &mut a, &mut b))
    });
    let (o, phi) = ([0.0, -0.4, 0.5], [0.9, 0.9]);
    let (mut gx, mut gu) = ([0.0; 4], [0.0; 2]);
    c.bench_function("circle psi_m + gradient", |bench| {
        bench
            .iter(|| circle::Barrier::psi_m_gradient_into(black_box(&x), black_box(&u), &p, &o, &phi, &mut gx, &mut gu))
    });
}

/// A loop that has run a few rounds, so solvers exist and estimates are warm.
fn warmed<'p>(problem: &'p Problem, settings: &RunSettings) -> Controller<'p> {
    let mut c = Controller::new(problem, Method::Dsmpc, settings);
    for _ in 0..3 {
        assert!(c.advance(), "the run stopped while warming up: {:?}", c.run().outcome);
    }
    c
}

/// Real-time iteration with the measured fast solver settings.
fn fast_rti() -> RunSettings {
    RunSettings {
        iteration: dsmpc::IterationSettings {
            real_time: true,
            ..dsmpc::IterationSettings::fast()
        },
        ..RunSettings::default()
    }
}

/// One agent's step on its own (`dsmpc::isolated_input`): with
/// real-time iteration it is one conic solve plus its assembly and rollouts.
fn agent_steps(c: &mut Criterion) {
    let problem = paper_3v();
    let input = dsmpc::isolated_input(&problem, 0);
    for (label, settings) in [
        ("real-time iteration, fast settings", fast_rti()),
        ("converged, tight settings", RunSettings::default()),
    ] {
        let mut solver = ConvexIteration::new(
            agent_program(&problem, 0, SafetyForm::Dhcbf, settings.iteration.terminal_cost),
            settings.iteration,
        );
        let mut out = Solution::default();
        solver.solve_into(&input, &mut out);
        assert!(out.status.is_usable(), "{}", out.status);
        c.bench_function(&format!("paper-3v agent step, {label}"), |bench| {
            bench.iter(|| solver.solve_into(black_box(&input), &mut out))
        });
    }
}

fn solves(c: &mut Criterion) {
    let problem = paper_3v();
    let rti = fast_rti();
    c.bench_function("paper-3v round, real-time iteration, fast settings", |bench| {
        bench.iter_batched(|| warmed(&problem, &rti), |mut c| c.advance(), BatchSize::LargeInput)
    });
    c.bench_function("paper-3v round, converged, tight settings", |bench| {
        bench.iter_batched(
            || warmed(&problem, &RunSettings::default()),
            |mut c| c.advance(),
            BatchSize::LargeInput,
        )
    });
}

fn rounds(c: &mut Criterion) {
    let mut group = c.benchmark_group("round, real-time iteration, fast settings");
    group.sample_size(10);
    let rti = fast_rti();
    for n in [3, 100, 1000] {
        let problem = swarm(n);
        group.bench_function(format!("{n} agents"), |bench| {
            bench.iter_batched(|| warmed(&problem, &rti), |mut c| c.advance(), BatchSize::LargeInput)
        });
    }
    group.finish();
}

criterion_group!(benches, generated, agent_steps, solves, rounds);
criterion_main!(benches);
