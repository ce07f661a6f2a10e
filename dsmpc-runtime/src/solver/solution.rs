//! What one solve of a program gives: per block its plan and rollout, how
//! the solve ended, and where its effort went.

use crate::solver::status::{Failure, SolveStatus};

/// The result of one solve, per block.
#[derive(Clone, Debug)]
pub struct Solution {
    /// u(0..Tp-1), flattened.
    pub u: Vec<Vec<f64>>,
    /// x(0..=Tp) of the rollout through the true model, flattened.
    pub x: Vec<Vec<f64>>,
    /// Terminal value sum_e v(...) of each terminal group.
    pub terminal: Vec<f64>,
    /// How the solve ended.
    pub status: SolveStatus,
    /// Convex solves used.
    pub solves: usize,
    /// Wall time inside the conic solver (s).
    pub solver_seconds: f64,
    /// Wall time spent assembling the conic programs (s).
    pub assembly_seconds: f64,
    /// Wall time of each conic solve (s), for benchmarks.
    pub solve_seconds: Vec<f64>,
    /// The decay relaxation s the plan needed (0: none; `IterationSettings::decay_relaxation`).
    pub decay_relaxation: f64,
    /// Clarabel's interior-point iterations, summed over the conic solves.
    pub ipm_iterations: usize,
    /// Clarabel setups: when the rows left out of the solves change (the
    /// first step's, retries).
    pub setups: usize,
    /// Smallest safety value (psi_m or h) over the horizon, per block (infinite without barriers).
    pub safety_margin: Vec<f64>,
    /// Smallest eta - ||x(k) - x^a(k)||_Q, per block (infinite if inactive).
    pub compat_margin: Vec<f64>,
}

impl Default for Solution {
    /// Empty, before any solve: what
    /// [`ConvexIteration::solve_into`](crate::ConvexIteration::solve_into) fills.
    fn default() -> Self {
        Solution {
            u: Vec::new(),
            x: Vec::new(),
            terminal: Vec::new(),
            status: SolveStatus::Failed(Failure::NotSolved),
            solves: 0,
            solver_seconds: 0.0,
            assembly_seconds: 0.0,
            solve_seconds: Vec::new(),
            decay_relaxation: 0.0,
            ipm_iterations: 0,
            setups: 0,
            safety_margin: Vec::new(),
            compat_margin: Vec::new(),
        }
    }
}
