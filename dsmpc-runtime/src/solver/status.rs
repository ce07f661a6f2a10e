//! How a program's solve ends, typed: which constraint group could not be
//! met, what the stage-zero test found, why a solver failed. Every outcome
//! prints as one line (its `Display`), the text `metrics.json` carries.

use crate::solver::program::spec::SafetyForm;
use std::fmt;

/// The constraint groups of a program, for saying which one cannot be met.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// ||x(k) - x^a(k)||_Q <= eta (`docs/method.md#compatibility`).
    Compatibility,
    /// The safety rows: DHCBF or distance constraints.
    Safety(SafetyForm),
    /// The inter-agent rule: the distance from the others' commitments
    /// (`program/commitment.rs`) and, where none is heard, the guards
    /// against their reach (`program/guard.rs`).
    Guard,
    /// State bounds (`docs/method.md#bounds`).
    StateBounds,
    /// The terminal CLF decrease (`docs/method.md#terminal-dclf`).
    Terminal,
    /// The backup from the plan's end (`docs/method.md#backup`).
    Backup,
}

impl fmt::Display for Group {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(match self {
            Group::Compatibility => "compatibility",
            Group::Safety(SafetyForm::Dhcbf) => "DHCBF",
            Group::Safety(SafetyForm::Distance) => "distance constraints h(x) >= 0",
            Group::Guard => "inter-agent guard (the others' commitments, or their reach where none is heard)",
            Group::StateBounds => "state bounds",
            Group::Terminal => "terminal CLF decrease",
            Group::Backup => "backup (the brake from the plan's end keeps the barriers and bounds)",
        })
    }
}

/// Why the conic solver gave no usable solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConicFailure {
    /// Clarabel refused the new values of a set-up solver.
    UpdateRejected,
    /// Clarabel refused the data at setup.
    SetupRejected,
    /// Clarabel reported a numerical error.
    NumericalError,
    /// Clarabel stalled with a non-finite iterate.
    InsufficientProgress,
    /// A status Clarabel documents but we do not expect.
    Unexpected,
}

impl fmt::Display for ConicFailure {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(match self {
            ConicFailure::UpdateRejected => "data update rejected",
            ConicFailure::SetupRejected => "setup rejected the data",
            ConicFailure::NumericalError => "numerical error",
            ConicFailure::InsufficientProgress => "insufficient progress",
            ConicFailure::Unexpected => "unexpected status",
        })
    }
}

/// Outcome of one conic solve.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConicStatus {
    /// Solved (or stalled at a finite iterate, which the rollout then judges).
    Solved,
    /// Primal infeasible: no point meets the linearised constraints.
    Infeasible,
    /// Clarabel reached its iteration or time limit.
    IterationLimit,
    /// No usable solution.
    Failed(ConicFailure),
}

/// What the stage-zero test of an infeasible program found: whether some
/// admissible first input is safe at the current state
/// (`docs/method.md#feasibility-assumption`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StageZeroFinding {
    /// Not tested (the group is not a safety group).
    NotTested,
    /// No admissible input gives psi_m >= 0 and h >= 0 with the next state
    /// in bounds: no horizon helps, the feasibility assumption
    /// (`docs/method.md#feasibility-assumption`) fails here.
    NoSafeInput {
        /// The best psi_m margin on the input grid.
        psi: f64,
        /// The best margin of h and the bounds.
        hard: f64,
    },
    /// Some admissible input meets the guards alone; with the others they fail.
    GuardsAloneFeasible,
    /// Stage 0 alone is feasible; later stages are not.
    LaterStages {
        /// The best psi_m margin at stage 0.
        psi: f64,
    },
}

impl fmt::Display for StageZeroFinding {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            StageZeroFinding::NotTested => Ok(()),
            StageZeroFinding::NoSafeInput { psi, hard } => write!(
                f,
                " at stage 0: no admissible input gives psi_m >= 0 and h >= 0 at the stage it decides with the next state in bounds (best: psi_m {psi:.3e}, h and bounds {hard:.3e}; the feasibility assumption fails here)"
            ),
            StageZeroFinding::GuardsAloneFeasible => {
                f.write_str(" with the other constraints: some admissible input meets the guards alone")
            }
            StageZeroFinding::LaterStages { psi } => write!(
                f,
                " over the horizon: stage 0 alone is feasible (best psi_m {psi:.3e}), later stages are not"
            ),
        }
    }
}

/// Why a program produced no plan at all.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Failure {
    /// The conic solver failed.
    Conic(ConicFailure),
    /// The conic solver reached its iteration limit.
    ConicIterationLimit,
    /// A state or a received estimate is NaN or infinite.
    NonFiniteData,
    /// Nothing was received from the neighbours this round.
    NoEstimate,
    /// No solve has run yet.
    NotSolved,
    /// The step's compute deadline passed before a convex solve finished
    /// (`RunSettings::compute_deadline`).
    Deadline,
}

impl fmt::Display for Failure {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            Failure::ConicIterationLimit => f.write_str("conic solver iteration limit"),
            Failure::Conic(why) => write!(f, "conic solver: {why}"),
            Failure::NonFiniteData => {
                f.write_str("non-finite data received (a state or a neighbour's estimate is NaN or infinite)")
            }
            Failure::NoEstimate => f.write_str("no estimate received from the neighbours this round"),
            Failure::NotSolved => f.write_str("not solved yet"),
            Failure::Deadline => f.write_str("the step's compute deadline passed before a convex solve finished"),
        }
    }
}

/// How a program ended.
#[derive(Clone, Debug, PartialEq)]
pub enum SolveStatus {
    /// Converged; every constraint holds on the rollout.
    Solved,
    /// A usable plan that violates `group` on the rollout by `by`, at most
    /// 100 times the feasibility tolerance.
    InexactlyFeasible {
        /// The group violated most.
        group: Group,
        /// By how much.
        by: f64,
    },
    /// A feasible plan, but the iteration stopped before its step fell below
    /// the tolerance.
    NotConverged {
        /// Convex solves used.
        solves: usize,
        /// The last accepted input step (infinity norm).
        step: f64,
    },
    /// No input sequence meets the linearised constraints: `group` is the
    /// first whose relaxation restores feasibility (`None`: only several
    /// together), `stage_zero` what the test at the current state found.
    Infeasible {
        /// The group that cannot be met.
        group: Option<Group>,
        /// The stage-zero test, for safety groups.
        stage_zero: StageZeroFinding,
    },
    /// The convex iteration used all its solves and the plan still violates
    /// `group` by `by` (NaN: not measured).
    IterationLimit {
        /// The group violated most.
        group: Group,
        /// By how much.
        by: f64,
    },
    /// The convex iteration stopped at a plan that violates `group` on the
    /// rollout by `by` (more than 100 times the tolerance, or a guard at all).
    Violated {
        /// The group violated most.
        group: Group,
        /// By how much.
        by: f64,
    },
    /// No plan: the solver failed or the data were unusable.
    Failed(Failure),
}

impl SolveStatus {
    /// Whether the plan may be applied.
    pub fn is_usable(&self) -> bool {
        matches!(
            self,
            SolveStatus::Solved | SolveStatus::InexactlyFeasible { .. } | SolveStatus::NotConverged { .. }
        )
    }

    /// Whether the plan was solved only inexactly.
    pub fn is_inexact(&self) -> bool {
        matches!(
            self,
            SolveStatus::InexactlyFeasible { .. } | SolveStatus::NotConverged { .. }
        )
    }
}

impl fmt::Display for SolveStatus {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            SolveStatus::Solved => f.write_str("solved"),
            SolveStatus::InexactlyFeasible { group, by } => {
                write!(f, "solved inexactly: {group} violated on the rollout by {by:.3e}")
            }
            SolveStatus::NotConverged { solves, step } => write!(
                f,
                "solved inexactly: not converged after {solves} convex solves; last step by {step:.3e}"
            ),
            SolveStatus::Infeasible {
                group: Some(g),
                stage_zero,
            } => {
                write!(f, "infeasible: {g} cannot be met{stage_zero}")
            }
            SolveStatus::Infeasible {
                group: None,
                stage_zero,
            } => {
                write!(
                    f,
                    "infeasible: several constraint groups together cannot be met{stage_zero}"
                )
            }
            SolveStatus::IterationLimit { group, by } => {
                write!(f, "iteration limit: {group} still violated by {by:.3e}")
            }
            SolveStatus::Violated { group, by } => {
                write!(f, "stopped at a plan that violates {group} on the rollout by {by:.3e}")
            }
            SolveStatus::Failed(why) => write!(f, "solver failure: {why}"),
        }
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for SolveStatus {
    /// As its one-line description.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}
