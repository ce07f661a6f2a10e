//! The controllers of the paper's comparison (Table 1), all on the same
//! machinery: generated models and derivatives, one conic program shape
//! (`program/`) and its convex iteration, solved with Clarabel.

mod centralized;
mod clf_cbf;
pub mod commitments;
pub mod controller;
pub mod detour;
pub mod distributed;
pub mod encounters;
pub mod exchange;
mod integral;
mod method;
mod nc_dhcbf;
mod policy;

use crate::metrics::Metrics;
use crate::problem::Problem;
use crate::simulation::Run;
use crate::solver::settings::RunSettings;
use crate::world::World;
use controller::Controller;
pub use method::Method;

/// Runs `method` on `problem` for `problem.steps` steps: in the agents'
/// plants where the problem declares any (`world.rs`; the run records what
/// happened, and what the controllers measured beside it), else with the
/// nominal plant.
pub fn run(problem: &Problem, method: Method, settings: &RunSettings) -> Run {
    let mut controller = Controller::new(problem, method, settings);
    if !problem.has_plants() {
        while controller.run().steps() < problem.steps && controller.advance() {}
        return controller.close().0;
    }
    let mut world = World::new(problem);
    let mut happened = vec![world.states().to_vec()];
    while controller.steps() < problem.steps {
        let Ok(inputs) = controller.step(&world.measure()) else {
            break;
        };
        world.apply(inputs);
        happened.push(world.states().to_vec());
    }
    // Every measurement has its agents' sizes and is finite unless the
    // plant diverged: then the records end at the last step recorded.
    let _ = controller.finish(&world.measure());
    let run = controller.close().0;
    happened.truncate(run.states.len());
    run.in_world(problem, happened)
}

impl Metrics {
    /// Metrics of a run of `controller`, with tp and gamma where they apply.
    pub fn for_controller(problem: &Problem, run: &Run, controller: Method) -> Metrics {
        let tp = controller.has_horizon().then_some(problem.tuning.tp);
        let gamma = controller.has_gamma().then_some(problem.tuning.gamma);
        Metrics::of(problem, run, controller.name(), tp, gamma)
    }
}
