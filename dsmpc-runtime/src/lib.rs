//! Runtime of dsmpc: the traits that generated code implements and, on top of
//! them, the distributed safety-critical MPC machinery: per-agent conic
//! subproblems solved with Clarabel, estimates, the distributed receding
//! horizon, metrics and scenario files.

mod agent_solver;
mod estimate;
mod generated;
mod metrics;
mod problem;
mod report;
mod scenario;
mod simulation;
mod sparse;
mod subproblem;

pub use agent_solver::{AgentSolver, Plan, ScpSettings, SolveStatus, StepData};
pub use dsmpc_macros::{barrier, lyapunov, model};
pub use estimate::{q_norm, Estimates};
pub use generated::{LyapunovFunction, SafetyBarrier, Structure, VehicleModel};
pub use metrics::Metrics;
pub use problem::{Agent, BarrierUse, Edge, Leader, Node, Obstacle, Problem, Reference, Shape, Tuning};
pub use report::{write_metrics, write_trajectory};
pub use scenario::{load as load_scenario, parse as parse_scenario, Catalog, ScenarioError};
pub use simulation::{node_state, run_dsmpc, Fallback, OnInfeasible, Outcome, Run, RunSettings};
pub use subproblem::{ConicSettings, Layout};

#[doc(hidden)]
pub mod __private {
    pub use dsmpc_macros::expand_with_model;
    pub use nalgebra;
}
