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
mod method;
mod nc_dhcbf;
mod policy;

use crate::metrics::Metrics;
use crate::problem::Problem;
use crate::simulation::Run;
use crate::solver::settings::RunSettings;
use controller::Controller;
pub use method::Method;

/// Runs `method` on `problem` for `problem.steps` steps with the nominal
/// plant.
pub fn run(problem: &Problem, method: Method, settings: &RunSettings) -> Run {
    let mut controller = Controller::new(problem, method, settings);
    while controller.run().steps() < problem.steps && controller.advance() {}
    controller.close().0
}

impl Metrics {
    /// Metrics of a run of `controller`, with tp and gamma where they apply.
    pub fn for_controller(problem: &Problem, run: &Run, controller: Method) -> Metrics {
        let tp = controller.has_horizon().then_some(problem.tuning.tp);
        let gamma = controller.has_gamma().then_some(problem.tuning.gamma);
        Metrics::of(problem, run, controller.name(), tp, gamma)
    }
}
