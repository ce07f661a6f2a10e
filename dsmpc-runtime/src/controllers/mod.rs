//! The controllers of the paper's comparison (Table 1), all on the same
//! machinery: generated models and derivatives, one conic program shape
//! (`program/`) and its convex iteration, solved with Clarabel.

mod centralized;
mod clf_cbf;
pub mod commitments;
pub mod detour;
pub mod distributed;
pub mod encounters;
pub mod exchange;
mod nc_dhcbf;

use crate::metrics::Metrics;
use crate::problem::Problem;
use crate::simulation::Run;
use crate::solver::settings::RunSettings;

/// A controller of the comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Controller {
    /// The paper's DSMPC: DHCBF safety, DCLF terminal cone, estimates, compatibility.
    Dsmpc,
    /// Distributed MPC with Euclidean distance constraints (Ravanshadi et al.).
    MpcDc,
    /// Nominal consensus input filtered by a one-step DHCBF program (Wang, Ames, Egerstedt).
    NcDhcbf,
    /// Centralised one-step CLF-CBF program with hard CLF constraints (Ames et al.).
    ClfCbf,
    /// CLF-CBF with a penalised slack on every CLF constraint.
    ClfCbfRelaxed,
    /// Centralised MPC (`docs/method.md#centralised-mpc`): the reference optimum.
    Centralized,
}

impl Controller {
    /// Every controller, in table order.
    pub const ALL: [Controller; 6] = [
        Controller::Dsmpc,
        Controller::MpcDc,
        Controller::NcDhcbf,
        Controller::ClfCbf,
        Controller::ClfCbfRelaxed,
        Controller::Centralized,
    ];

    /// The name used on the command line and in metrics.
    pub fn name(self) -> &'static str {
        match self {
            Controller::Dsmpc => "dsmpc",
            Controller::MpcDc => "mpc-dc",
            Controller::NcDhcbf => "nc-dhcbf",
            Controller::ClfCbf => "clf-cbf",
            Controller::ClfCbfRelaxed => "clf-cbf-relaxed",
            Controller::Centralized => "centralized",
        }
    }

    /// The controller called `name`.
    pub fn from_name(name: &str) -> Option<Controller> {
        Controller::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Whether the controller predicts over a horizon Tp.
    pub fn has_horizon(self) -> bool {
        matches!(self, Controller::Dsmpc | Controller::MpcDc | Controller::Centralized)
    }

    /// Whether gamma (compatibility) means anything to the controller.
    pub fn has_gamma(self) -> bool {
        self == Controller::Dsmpc
    }
}

/// Runs `controller` on `problem` for `problem.steps` steps.
pub fn run(problem: &Problem, controller: Controller, settings: &RunSettings) -> Run {
    match controller {
        Controller::Dsmpc => distributed::run(problem, crate::solver::program::SafetyForm::Dhcbf, settings),
        Controller::MpcDc => distributed::run(problem, crate::solver::program::SafetyForm::Distance, settings),
        Controller::NcDhcbf => nc_dhcbf::run(problem, settings),
        Controller::ClfCbf => clf_cbf::run(problem, None, settings),
        Controller::ClfCbfRelaxed => clf_cbf::run(problem, Some(clf_cbf::SLACK_WEIGHT), settings),
        Controller::Centralized => centralized::run(problem, settings),
    }
}

impl Metrics {
    /// Metrics of a run of `controller`, with tp and gamma where they apply.
    pub fn for_controller(problem: &Problem, run: &Run, controller: Controller) -> Metrics {
        let tp = controller.has_horizon().then_some(problem.tuning.tp);
        let gamma = controller.has_gamma().then_some(problem.tuning.gamma);
        Metrics::of(problem, run, controller.name(), tp, gamma)
    }
}
