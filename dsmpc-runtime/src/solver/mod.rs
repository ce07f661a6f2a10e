//! The solver layer: one conic program shape for every controller
//! (`program/`), the convex iteration that solves a nonlinear MPC program
//! as a sequence of them, its evaluation on the true rollout, the statuses
//! and diagnosis of a solve, the reach of other agents, the safest input at
//! a state, and every setting of a run. It uses only the problem and the
//! declarations below it: controllers, estimates, the simulation and the
//! metrics build on it (`tests/layers.rs` checks that nothing here reaches
//! up).

pub mod convex_iteration;
pub mod diagnosis;
pub mod evaluation;
pub mod fallback;
pub mod lqr;
pub mod program;
pub mod reach;
pub mod settings;
pub mod solution;
pub mod status;
