//! Every setting of a run in one place, with its default, its range
//! (`validate`) and the presets: how a failing program is handled, the
//! estimates, the convex iteration and its conic solver. The command line,
//! the agent processes and the paper's table all map onto these.

use crate::cancel::Cancel;
use crate::solver::program::continuation::SEGMENTS;
use std::time::Duration;

/// What to do when a subproblem fails.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum OnInfeasible {
    /// Stop the run at that step with status infeasible (as Table 1 does).
    Stop,
    /// Go on (the default): an agent with a plan of record (its model
    /// declares a backup, `controllers/commitments.rs`) applies it, which
    /// keeps every hard row by construction; one without applies its own
    /// shifted plan (the candidate of the paper's feasibility proof) with
    /// the stage-zero filter; controllers without a plan apply their
    /// fallback input.
    #[default]
    Fallback,
}

/// Settings of a closed-loop run.
#[derive(Clone, Debug)]
pub struct RunSettings {
    /// What to do when a program fails (default: go on with the plan of record).
    pub on_infeasible: OnInfeasible,
    /// The convex iteration and its conic solver.
    pub iteration: IterationSettings,
    /// Faults injected into DSMPC and MPC-DC runs (robustness tests).
    #[cfg(feature = "fault-injection")]
    pub faults: Vec<Fault>,
    /// Rounds by which every shared estimate arrives late (default 0: on time).
    pub estimate_delay: usize,
    /// The estimates before the first step (default: the input-free rollout).
    pub initial_estimate: InitialEstimate,
    /// DSMPC resolves deadlocks by a temporary detour of a stalled agent's
    /// references (`controllers/detour.rs`; default on: it changes nothing
    /// in a run without a stall), for every agent, formation followers
    /// included.
    pub deadlock_resolution: bool,
    /// Stops the run before its next step once set (default: never set).
    pub cancel: Cancel,
    /// The compute time a step may take from its start (default none, and
    /// then a run is deterministic). Once it has passed no convex solve
    /// starts: an agent applies its last iterate if it keeps every hard row
    /// on the rollout, else (no solve finished, or the iterate fails) its
    /// plan of record or fallback, as a failing program does.
    pub compute_deadline: Option<Duration>,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            on_infeasible: OnInfeasible::default(),
            iteration: IterationSettings::default(),
            #[cfg(feature = "fault-injection")]
            faults: Vec::new(),
            estimate_delay: 0,
            initial_estimate: InitialEstimate::default(),
            deadlock_resolution: true,
            cancel: Cancel::default(),
            compute_deadline: None,
        }
    }
}

impl RunSettings {
    /// The paper's method, as its Table 1 runs it: every choice that
    /// changes what is solved pinned to the paper's (a failing program stops
    /// the run, x(0) held as the first estimates, no deadlock detours, no
    /// decay relaxation, no look-ahead, no backup, Q as terminal weight); how precisely it is solved left to
    /// the defaults. `dsmpc table` runs this, so the defaults of `dsmpc run`
    /// may go beyond the paper while the table keeps reproducing it.
    pub fn paper() -> Self {
        RunSettings {
            on_infeasible: OnInfeasible::Stop,
            iteration: IterationSettings {
                decay_relaxation: false,
                lookahead: 0,
                backup_steps: 0,
                terminal_cost: TerminalCost::Formation,
                ..IterationSettings::default()
            },
            #[cfg(feature = "fault-injection")]
            faults: Vec::new(),
            estimate_delay: 0,
            initial_estimate: InitialEstimate::Hold,
            deadlock_resolution: false,
            cancel: Cancel::default(),
            compute_deadline: None,
        }
    }

    /// Checks every setting's range ([`IterationSettings::validate`]).
    pub fn validate(&self) -> Result<(), SettingsError> {
        self.iteration.validate()
    }
}

/// A fault injected at one step for one agent (feature `fault-injection`,
/// for robustness tests).
#[cfg(feature = "fault-injection")]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Fault {
    /// The step at which it happens.
    pub step: usize,
    /// The agent it happens to.
    pub agent: usize,
    /// What happens.
    pub kind: FaultKind,
}

/// What goes wrong.
#[cfg(feature = "fault-injection")]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultKind {
    /// The agent's convex iteration hits its limit.
    IterationLimit,
    /// The first neighbour estimate the agent receives is NaN.
    NanEstimate,
    /// The agent receives no neighbour estimate this round.
    MissingEstimate,
}

/// The estimates x^a(k|0) the agents start from (before anyone has planned).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum InitialEstimate {
    /// The input-free rollout x^a(k+1|0) = f(x^a(k|0), 0) from x(0), u^a = 0:
    /// where a moving vehicle goes if nobody acts. For a vehicle at rest
    /// whose model keeps it there (every built-in one) it is x(0) at every
    /// stage, the paper's choice; from a moving start the compatibility
    /// constraint then asks the first plan to stay near a path the vehicle
    /// can follow, not near a point it has already left.
    #[default]
    Rollout,
    /// x^a(k|0) = x(0) at every stage, u^a = 0: the paper's initialisation
    /// taken literally.
    Hold,
}

/// Settings of the convex iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct IterationSettings {
    /// Maximum number of convex solves per program and step (default 30).
    pub max_iterations: usize,
    /// Converged when the accepted input step is below this, infinity norm (default 1e-6).
    pub step_tolerance: f64,
    /// A constraint violated by at most this on the rollout counts as met (default 1e-6).
    pub feasibility_tolerance: f64,
    /// Penalty weight of constraint violations in the merit function (default 1e5).
    pub merit_penalty: f64,
    /// Real-time iteration: one convex solve per step, as acados' RTI (default off).
    pub real_time: bool,
    /// Stop when an accepted iterate meets the KKT conditions of the
    /// nonlinear program to this tolerance (stationarity and
    /// complementarity with the last solve's inequality multipliers and the
    /// dynamics' adjoints at the iterate, relative; the rollout feasible to
    /// `feasibility_tolerance`), without a confirming solve (default 3e-5:
    /// the largest at which Table 1's verdicts and costs stay those of the
    /// fully converged run, `docs/performance.md#the-kkt-stop`; 0: off, stop
    /// only on a step below `step_tolerance`).
    pub kkt_tolerance: f64,
    /// Decay-rate relaxation of the DHCBF (default off: the paper's method).
    /// When no plan meets the obstacle barriers' rows, the top level of
    /// their psi chains decays faster, phi_m -> phi_m + (1 - phi_m) s for s
    /// in [`DECAY_RELAXATIONS`], the first that gives a plan is kept: h >= 0
    /// still holds along the plan (`Program::relax_decay`), the decay rate
    /// the paper's DHCBF promises does not.
    pub decay_relaxation: bool,
    /// The dynamics' curvature in the conic program's Hessian (default on;
    /// off: the cost's Hessian alone, a Gauss-Newton iteration; see
    /// `program/curvature.rs`). Not with real-time iteration: its one solve
    /// would take the previous step's multipliers, which are stale enough
    /// to move the closed loop away from the converged run
    /// (`docs/performance.md#curvature`).
    pub curvature: bool,
    /// Steps of the look-ahead beyond the horizon (default 0: none, the
    /// paper's method; else at least [`SEGMENTS`]): soft rows that
    /// prefer plans from whose end the obstacles can still be avoided
    /// (`program/lookahead.rs`). They change which plan is chosen, never
    /// whether one exists, and leave every hard row as it is.
    pub lookahead: usize,
    /// The longest backup rollout a plan ends with (default 200 steps; 0:
    /// none, the paper's method). Every plan of an agent whose model
    /// declares a backup policy must end where that brake, rolled out until
    /// the vehicle is at rest, keeps the barriers' rows and the state bounds
    /// (`program/backup.rs`, `docs/method.md#backup`); a brake that needs
    /// more steps to come to rest counts as violated.
    pub backup_steps: usize,
    /// The weight of the formation errors at the end of the horizon
    /// (default [`TerminalCost::Lqr`]; the paper's: [`TerminalCost::Formation`]).
    pub terminal_cost: TerminalCost,
    /// The conic solver's settings.
    pub conic: ConicSettings,
}

/// The weight of an agent's formation errors at the last stage of its plan.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum TerminalCost {
    /// Q, as at every other stage (the paper's).
    Formation,
    /// The cost-to-go of the LQR of the formation error linearised at rest
    /// at the agent's place (`solver/lqr.rs`, `docs/method.md#lqr-terminal-cost`):
    /// the cost beyond the horizon, so that a short horizon brakes in time
    /// and does not creep.
    #[default]
    Lqr,
}

impl Default for IterationSettings {
    fn default() -> Self {
        IterationSettings {
            max_iterations: 30,
            step_tolerance: 1e-6,
            feasibility_tolerance: 1e-6,
            merit_penalty: 1e5,
            real_time: false,
            kkt_tolerance: 3e-5,
            decay_relaxation: false,
            curvature: true,
            lookahead: 0,
            backup_steps: 200,
            terminal_cost: TerminalCost::Lqr,
            conic: ConicSettings::default(),
        }
    }
}

impl IterationSettings {
    /// The fast settings: Clarabel's ([`ConicSettings::fast`], tolerances
    /// 1e-4) and a KKT test no tighter than those solves can certify (1e-4;
    /// a tighter test only buys extra solves, `docs/performance.md#the-kkt-stop`).
    pub fn fast() -> Self {
        IterationSettings {
            kkt_tolerance: 1e-4,
            conic: ConicSettings::fast(),
            ..IterationSettings::default()
        }
    }
}

/// The relaxations s of the top decay tried in turn (`IterationSettings::decay_relaxation`).
pub const DECAY_RELAXATIONS: [f64; 3] = [0.25, 0.5, 1.0];

/// A setting out of its range: which, and what it must be.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{setting}: must be {must}, found {found}")]
pub struct SettingsError {
    /// The setting's name.
    pub setting: &'static str,
    /// Its range.
    pub must: &'static str,
    /// The value given.
    pub found: f64,
}

/// `Err` naming `setting` unless `ok`.
pub(crate) fn check(ok: bool, setting: &'static str, must: &'static str, found: f64) -> Result<(), SettingsError> {
    match ok {
        true => Ok(()),
        false => Err(SettingsError { setting, must, found }),
    }
}

impl IterationSettings {
    /// Checks every setting's range, the conic solver's included.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let positive = |v: f64| v.is_finite() && v > 0.0;
        check(
            self.max_iterations >= 1,
            "max_iterations",
            "at least 1",
            self.max_iterations as f64,
        )?;
        check(
            positive(self.step_tolerance),
            "step_tolerance",
            "positive",
            self.step_tolerance,
        )?;
        let tol = self.feasibility_tolerance;
        check(positive(tol), "feasibility_tolerance", "positive", tol)?;
        check(
            positive(self.merit_penalty),
            "merit_penalty",
            "positive",
            self.merit_penalty,
        )?;
        check(
            self.lookahead == 0 || self.lookahead >= SEGMENTS,
            "lookahead",
            "0 or at least 6 steps",
            self.lookahead as f64,
        )?;
        self.conic.validate()
    }
}

/// The Clarabel settings we choose; the rest are Clarabel's defaults,
/// with presolve off (the pattern must stay fixed).
#[derive(Clone, Debug, PartialEq)]
pub struct ConicSettings {
    /// Clarabel's interior-point iteration limit (default 100).
    pub max_iter: u32,
    /// Absolute duality gap tolerance (default 1e-8).
    pub tol_gap_abs: f64,
    /// Relative duality gap tolerance (default 1e-8).
    pub tol_gap_rel: f64,
    /// Feasibility tolerance (default 1e-8).
    pub tol_feas: f64,
    /// Iterative refinement of the KKT solves (default on; off at 1e-8 it stalls).
    pub iterative_refinement: bool,
    /// Clarabel's Ruiz equilibration of the data at setup (the other choice
    /// is tried when a solve fails).
    pub equilibrate: bool,
    /// Leave the rows that cannot bind within the input box out of the
    /// solve (`screen.rs`; exact: the optimum does not change).
    pub screening: bool,
}

impl Default for ConicSettings {
    /// Tight: Clarabel's default tolerances (1e-8) with iterative refinement.
    fn default() -> Self {
        ConicSettings {
            max_iter: 100,
            tol_gap_abs: 1e-8,
            tol_gap_rel: 1e-8,
            tol_feas: 1e-8,
            iterative_refinement: true,
            equilibrate: true,
            screening: true,
        }
    }
}

impl ConicSettings {
    /// Fast: tolerances 1e-4 without iterative refinement, the loosest that
    /// keep the closed loop close to the tight run (tested in
    /// `tests/tests/dsmpc_paper.rs`; figures in
    /// `docs/results.md#settings-effect`). Refinement is off only at loose
    /// tolerances: at 1e-8 it stalls without. Equilibration stays on: off is
    /// faster on swarms but moves converged runs further.
    pub fn fast() -> Self {
        ConicSettings {
            max_iter: 100,
            tol_gap_abs: 1e-4,
            tol_gap_rel: 1e-4,
            tol_feas: 1e-4,
            iterative_refinement: false,
            equilibrate: true,
            screening: true,
        }
    }
}

impl ConicSettings {
    /// Checks every setting's range: tolerances in (0, 1), at least one iteration.
    pub fn validate(&self) -> Result<(), SettingsError> {
        let tolerance = |v: f64| v > 0.0 && v < 1.0;
        check(
            tolerance(self.tol_gap_abs),
            "tol_gap_abs",
            "in (0, 1)",
            self.tol_gap_abs,
        )?;
        check(
            tolerance(self.tol_gap_rel),
            "tol_gap_rel",
            "in (0, 1)",
            self.tol_gap_rel,
        )?;
        check(tolerance(self.tol_feas), "tol_feas", "in (0, 1)", self.tol_feas)?;
        check(self.max_iter >= 1, "max_iter", "at least 1", f64::from(self.max_iter))
    }
}
