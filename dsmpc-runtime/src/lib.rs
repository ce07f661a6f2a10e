//! Runtime of dsmpc: the traits that generated code implements and, on top of
//! them, the distributed safety-critical MPC machinery: one conic program
//! shape solved with Clarabel by a convex iteration, estimates, the
//! distributed receding horizon and the paper's baselines, metrics, scenario
//! files, generated scenarios, tables, figures and benchmarks.

pub mod bench;
mod controllers;
mod convex_iteration;
mod describe;
mod estimate;
mod fallback;
pub mod generate;
mod generated;
pub mod guard;
mod metrics;
pub mod moving_chain;
mod plot;
mod problem;
mod program;
mod report;
mod scenario;
mod simulation;
mod sparse;
pub mod table;

pub use controllers::distributed::{agent_program, Distributed};
pub use controllers::{run as run_controller, Controller};
pub use convex_iteration::{ConvexIteration, ScpSettings, Solution, SolveStatus};
pub use describe::{describe_model, describe_problem};
pub use dsmpc_macros::{barrier, lyapunov, model};
pub use estimate::{q_norm, Estimates};
pub use generated::{LyapunovFunction, SafetyBarrier, Structure, VehicleModel};
pub use metrics::Metrics;
pub use plot::{overview_figure, run_figure};
pub use problem::{Agent, BarrierUse, Edge, Leader, Neighbour, Node, Obstacle, Problem, Reference, Shape, Tuning};
pub use program::{Block, ConicSettings, CostEdge, Other, ProgramSpec, SafetyForm, StepInput, TerminalGroup};
pub use report::{write_metrics, write_trajectory};
pub use scenario::{load as load_scenario, parse as parse_scenario, Catalog, ScenarioError};
pub use simulation::{node_state, Fallback, Fault, FaultKind, OnInfeasible, Outcome, Run, RunSettings};

/// Runs DSMPC (the paper's method) on `problem`.
pub fn run_dsmpc(problem: &Problem, settings: &RunSettings) -> Run {
    run_controller(problem, Controller::Dsmpc, settings)
}

#[doc(hidden)]
pub mod __private {
    pub use dsmpc_macros::expand_with_model;
    pub use nalgebra;
}
