//! The methods of the paper's comparison (Table 1), by name.

use crate::solver::program::SafetyForm;

/// A method of the comparison: DSMPC or one of the paper's baselines.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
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

impl Method {
    /// Every controller, in table order.
    pub const ALL: [Method; 6] = [
        Method::Dsmpc,
        Method::MpcDc,
        Method::NcDhcbf,
        Method::ClfCbf,
        Method::ClfCbfRelaxed,
        Method::Centralized,
    ];

    /// The name used on the command line and in metrics.
    pub fn name(self) -> &'static str {
        match self {
            Method::Dsmpc => "dsmpc",
            Method::MpcDc => "mpc-dc",
            Method::NcDhcbf => "nc-dhcbf",
            Method::ClfCbf => "clf-cbf",
            Method::ClfCbfRelaxed => "clf-cbf-relaxed",
            Method::Centralized => "centralized",
        }
    }

    /// The controller called `name`.
    pub fn from_name(name: &str) -> Option<Method> {
        Method::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Whether the controller predicts over a horizon Tp.
    pub fn has_horizon(self) -> bool {
        matches!(self, Method::Dsmpc | Method::MpcDc | Method::Centralized)
    }

    /// Whether gamma (compatibility) means anything to the controller.
    pub fn has_gamma(self) -> bool {
        self == Method::Dsmpc
    }

    /// The safety rows of a distributed method, which runs each agent on
    /// its own (`None`: a method over all agents at once).
    pub fn distributed_safety(self) -> Option<SafetyForm> {
        match self {
            Method::Dsmpc => Some(SafetyForm::Dhcbf),
            Method::MpcDc => Some(SafetyForm::Distance),
            _ => None,
        }
    }
}
