//! What the constraint families of a program share: the assembly's buffers
//! and the constants that switch rows off or price their slack.

/// Cost per unit of the largest violation of an avoidance barrier's safety
/// rows: high enough that agents do not close in until their guards fail,
/// linear (a quadratic cost is numerically harder for Clarabel) and one
/// slack per agent rather than per row (`docs/reliability.md#avoidance-slack`).
pub const AVOIDANCE_WEIGHT: f64 = 1e4;

/// Large enough to switch a row off without making the problem badly scaled.
pub const RELAXED: f64 = 1e4;

/// Buffers the assembly reuses, so that an iteration does not allocate.
#[derive(Default)]
pub struct Work {
    pub fx: Vec<f64>,
    pub am: Vec<f64>,
    pub bm: Vec<f64>,
    pub gx: Vec<f64>,
    pub gu: Vec<f64>,
    pub params: Vec<f64>,
    pub chain: crate::moving_chain::Buffers,
    /// A terminal group's columns at the linearisation point.
    pub wbar: Vec<f64>,
    /// The Lagrangian's gradient without the dynamics' terms (`Program::kkt`).
    pub gradient: Vec<f64>,
    pub lookahead: super::lookahead::Buffers,
    pub backup: super::backup::Buffers,
    pub robust: super::robust::Buffers,
    /// What each barrier's rows keep above zero (`robust.rs`).
    pub tightenings: Vec<f64>,
}
