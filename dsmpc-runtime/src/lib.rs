#![warn(missing_docs)]
//! Runtime core of dsmpc: the traits that generated code implements and, on
//! top of them, the distributed safety-critical MPC machinery: one conic
//! program shape solved with Clarabel by a convex iteration, estimates, the
//! distributed receding horizon, the paper's baselines and the metrics of a
//! run. Files, plots and terminals are the application layer's (`dsmpc-app`).

// The macros name the runtime `::dsmpc`; so do its own unit tests.
#[cfg(test)]
extern crate self as dsmpc;

mod backup;
mod builder;
mod cancel;
mod controllers;
mod declarations;
pub mod derived_backup;
mod estimate;
mod metrics;
pub mod moving_chain;
mod plant;
mod problem;
mod proximity;
mod rng;
mod simulation;
mod solver;
mod sparse;
mod world;

/// Where another agent can be: the reach balls of the inter-agent guards.
pub use solver::reach;

pub use backup::{unviable_starts, UnviableStart};
pub use builder::{
    AgentBuilder, AvoidanceBuilder, EdgeBuilder, Named, ObstacleBuilder, Parameters, Phi, Place, PlantBuilder,
    ProblemBuilder, ProblemError, WeightInput, ENCOUNTER_SLOTS, MAX_ENCOUNTER_SLOTS, MAX_INPUT_DELAY,
};
pub use cancel::Cancel;
pub use controllers::controller::{Controller, StepError};
pub use controllers::distributed::{agent_program, isolated_input};
pub use controllers::encounters::refusal as encounters_refusal;
pub use controllers::exchange::{heard_by, AllLocal, EstimateReport, Exchange, PlanReport};
pub use controllers::{run as run_controller, Method};
pub use declarations::{BarrierRole, LyapunovFunction, SafetyBarrier, Structure, VehicleModel};
pub use dsmpc_macros::{barrier, lyapunov, model};
pub use estimate::Estimates;
pub use metrics::{
    deadlocks, edge_errors, formation_error, place_error, Deadlock, Metrics, NearestBarrier, RunStatus,
    ARRIVAL_TOLERANCE, ARRIVAL_WINDOW, CONVERGENCE_TOLERANCE, DEADLOCK_STEPS, REST_DISTANCE, VIOLATION,
};
pub use plant::{DisturbanceKind, Plant};
pub use problem::{
    q_norm, Agent, BarrierUse, Edge, Encounters, Leader, Neighbour, Node, NotPositiveDefinite, Obstacle, Problem,
    Reference, Shape, Tuning, Weight,
};
pub use rng::Rng;
pub use simulation::{node_state, nominal_next, Fallback, Outcome, Run, Timing};
pub use solver::convex_iteration::ConvexIteration;
pub use solver::program::{Block, BlockInput, CostEdge, Other, ProgramSpec, SafetyForm, StepInput, TerminalGroup};
pub use solver::settings::{
    ConicSettings, InitialEstimate, IterationSettings, OnInfeasible, RunSettings, SettingsError, TerminalCost,
};
#[cfg(feature = "fault-injection")]
pub use solver::settings::{Fault, FaultKind};
pub use solver::solution::Solution;
pub use solver::status::{ConicFailure, ConicStatus, Failure, Group, SolveStatus, StageZeroFinding};
pub use world::World;

/// Runs DSMPC (the paper's method) on `problem`.
pub fn run_dsmpc(problem: &Problem, settings: &RunSettings) -> Run {
    run_controller(problem, Method::Dsmpc, settings)
}

#[doc(hidden)]
pub mod __private {
    pub use dsmpc_macros::expand_with_model;
    pub use nalgebra;
}
