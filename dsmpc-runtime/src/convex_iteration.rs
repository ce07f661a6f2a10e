//! Solving a nonlinear MPC program as a sequence of convex programs
//! (`program/`) linearised at the current iterate, safeguarded by a trust
//! region on the inputs and a merit function evaluated on the true rollout.
//!
//! Every iterate is the rollout of its inputs through the true model, so the
//! constraints are checked on states the vehicles would really reach.

use crate::declarations::Structure;
use crate::evaluation::{evaluate, Evaluation};
use crate::fallback::safest_input;
use crate::moving_chain::Buffers;
use crate::program::lookahead::{LOOKAHEAD_WEIGHT, SEGMENTS};
use crate::program::terminal;
use crate::program::{ConicSettings, Program, ProgramSpec, SafetyForm, StepInput};
use crate::status::{ConicStatus, Failure, Group, SolveStatus, StageZeroFinding};
use std::time::Instant;

/// Whether a solve ended without a plan because of the DHCBF rows.
fn blocked_by_dhcbf(status: &SolveStatus) -> bool {
    let dhcbf = Some(Group::Safety(SafetyForm::Dhcbf));
    match status {
        SolveStatus::Infeasible { group, .. } => *group == dhcbf,
        SolveStatus::Violated { group, .. } | SolveStatus::IterationLimit { group, .. } => Some(*group) == dhcbf,
        _ => false,
    }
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
    /// `feasibility_tolerance`), without a confirming solve (default 3e-5,
    /// measured: the largest at which Table 1's verdicts and shown costs
    /// hold to 0.01 %; 0: off, stop only on a step below `step_tolerance`).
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
    /// would take the previous step's multipliers, and measured on
    /// paper-3v-b (`--rti --fast`) that moves its closed-loop cost from
    /// 0.17 % to 0.47 % above the converged run's.
    pub curvature: bool,
    /// Steps of the look-ahead beyond the horizon (default 0: none, the
    /// paper's method; else at least [`SEGMENTS`]): soft rows that
    /// prefer plans from whose end the obstacles can still be avoided
    /// (`program/lookahead.rs`). They change which plan is chosen, never
    /// whether one exists, and leave every hard row as it is.
    pub lookahead: usize,
    /// The conic solver's settings.
    pub conic: ConicSettings,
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
            conic: ConicSettings::default(),
        }
    }
}

impl IterationSettings {
    /// The measured fast settings: Clarabel's ([`ConicSettings::fast`],
    /// tolerances 1e-4) and a KKT test no tighter than those solves can
    /// certify (1e-4: with the default 3e-5, paper-3v's converged `--fast`
    /// step needed 1.74 solves, median 2, for a closed-loop cost 3.4e-5
    /// lower; with 1e-4, 1.37, median 1; BENCHMARKS.md).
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
    /// Empty, before any solve: what [`ConvexIteration::solve_into`] fills.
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

/// The iterates of a solve and their evaluations, kept from one step to the
/// next so that a solve after the first allocates nothing of its own.
#[derive(Default)]
struct Iterates {
    ubar: Vec<Vec<f64>>,
    xbar: Vec<Vec<f64>>,
    u_new: Vec<Vec<f64>>,
    x_new: Vec<Vec<f64>>,
    /// The look-aheads' inputs (`program/lookahead.rs`), kept from step to step, and a candidate's.
    wbar: Vec<Vec<f64>>,
    w_new: Vec<Vec<f64>>,
    /// The look-aheads' largest violation at the current iterate and at the candidate.
    tail: f64,
    tail_new: f64,
    z: Vec<f64>,
    radius: Vec<f64>,
    /// Whether the program is assembled at the current iterate and radius
    /// already (by the KKT test), so the next solve need not assemble it.
    assembled: bool,
    current: Evaluation,
    candidate: Evaluation,
}

/// Where a solve stands: the trust region's scale, the solves so far and
/// where their time went, and whether (and with which last step) it converged.
struct Progress {
    scale: f64,
    solves: usize,
    converged: bool,
    last_step: f64,
    solver_seconds: f64,
    assembly_seconds: f64,
}

impl Default for Progress {
    fn default() -> Self {
        Progress {
            scale: 1.0,
            solves: 0,
            converged: false,
            last_step: f64::INFINITY,
            solver_seconds: 0.0,
            assembly_seconds: 0.0,
        }
    }
}

/// The convex iteration of one program, with its reusable conic solver.
pub struct ConvexIteration {
    /// Buffers the evaluation of a rollout reuses.
    work: Buffers,
    iterates: Iterates,
    /// Trust regions that contain each block's whole input box.
    full: Vec<f64>,
    program: Program,
    settings: IterationSettings,
    /// One linearisation is exact: affine dynamics and affine safety rows.
    exact: bool,
}

impl ConvexIteration {
    /// The convex iteration of the program `spec`.
    pub fn new(spec: ProgramSpec, settings: IterationSettings) -> Self {
        let exact = spec.blocks.iter().all(|b| {
            b.agent.model.structure() <= Structure::Affine
                && b.agent.barriers.iter().all(|u| match b.safety {
                    SafetyForm::Dhcbf => u.barrier.psi_structure() <= Structure::Affine,
                    SafetyForm::Distance => false,
                })
        });
        let width = |b: &crate::program::Block| {
            (b.agent.u_max.iter().zip(&b.agent.u_min))
                .map(|(h, l)| h - l)
                .fold(0.0, f64::max)
        };
        ConvexIteration {
            work: Buffers::default(),
            iterates: Iterates::default(),
            full: spec.blocks.iter().map(width).collect(),
            program: Program::new(
                spec,
                settings.conic.clone(),
                settings.curvature && !settings.real_time,
                settings.lookahead,
            ),
            settings,
            exact,
        }
    }

    /// The program's structure.
    pub fn spec(&self) -> &ProgramSpec {
        &self.program.spec
    }

    /// Number of variables and constraint rows of the conic program.
    pub fn size(&self) -> (usize, usize) {
        (self.program.n(), self.program.rows())
    }

    /// x(0..=Tp) of block b from x0 under u, through the true model.
    pub fn rollout(&self, b: usize, x0: &[f64], u: &[f64]) -> Vec<f64> {
        let mut x = Vec::new();
        self.rollout_into(b, x0, u, &mut x);
        x
    }

    fn rollout_into(&self, b: usize, x0: &[f64], u: &[f64], x: &mut Vec<f64>) {
        let a = &self.program.spec.blocks[b].agent;
        let (tp, nx, nu) = (self.program.spec.tp, a.nx(), a.nu());
        x.clear();
        x.resize((tp + 1) * nx, 0.0);
        x[..nx].copy_from_slice(x0);
        for k in 0..tp {
            let (done, next) = x.split_at_mut((k + 1) * nx);
            a.model
                .step(&done[k * nx..], &u[k * nu..(k + 1) * nu], &a.params, &mut next[..nx]);
        }
    }

    /// sum_e v(x_b(Tp) - x_e(Tp) - d_e) of terminal group g, for trajectories x of every block.
    pub fn terminal_value(&self, g: usize, x: &[Vec<f64>], input: &StepInput) -> f64 {
        let spec = &self.program.spec;
        terminal::value(spec, &spec.terminal[g], x, input)
    }

    /// Cost, the look-ahead's soft violation `tail` and the hard rows' violations.
    fn merit(&self, e: &Evaluation, tail: f64) -> f64 {
        e.cost + LOOKAHEAD_WEIGHT * tail + self.settings.merit_penalty * e.total_violation()
    }

    /// The look-aheads' largest violation for trajectories (x, w) of every block.
    fn tail(&mut self, x: &[Vec<f64>], w: &[Vec<f64>]) -> f64 {
        let tp = self.program.spec.tp;
        (0..x.len())
            .map(|b| {
                let nx = self.program.spec.blocks[b].agent.nx();
                self.program.lookahead_violation(b, &x[b][tp * nx..], &w[b])
            })
            .fold(0.0, f64::max)
    }

    /// u (or a look-ahead's w) clamped into block b's input box, written to `out`.
    fn clamp_into(&self, b: usize, u: &[f64], out: &mut Vec<f64>) {
        let a = &self.program.spec.blocks[b].agent;
        let nu = a.nu();
        out.clear();
        out.extend(
            u.iter()
                .enumerate()
                .map(|(i, v)| v.clamp(a.u_min[i % nu], a.u_max[i % nu])),
        );
    }

    /// Solves the program for one step.
    pub fn solve(&mut self, input: &StepInput) -> Solution {
        let mut out = Solution::default();
        self.solve_into(input, &mut out);
        out
    }

    /// Solves the program for one step into `out`, reusing its vectors and
    /// the iteration's own: after the first step nothing here allocates but
    /// Clarabel, once per conic solve (`tests/tests/step_allocations.rs`).
    pub fn solve_into(&mut self, input: &StepInput, out: &mut Solution) {
        let finite = |v: &Vec<Vec<f64>>| v.iter().flatten().all(|x| x.is_finite());
        if !(finite(&input.x0) && finite(&input.targets) && finite(&input.estimates) && finite(&input.u_guess)) {
            *out = self.failure(input, SolveStatus::Failed(Failure::NonFiniteData));
            return;
        }
        out.solve_seconds.clear();
        out.ipm_iterations = 0;
        out.decay_relaxation = 0.0;
        let setups = self.program.setups();
        self.iterate_into(input, out);
        self.relax_into(input, out);
        out.setups = self.program.setups() - setups;
    }

    /// With decay relaxation on, the step again with faster top decays
    /// when the DHCBF blocked it.
    fn relax_into(&mut self, input: &StepInput, out: &mut Solution) {
        if !(self.settings.decay_relaxation && blocked_by_dhcbf(&out.status)) {
            return;
        }
        // The same step with faster top decays; its costs add to the first attempt's.
        let (solves, solver, assembly) = (out.solves, out.solver_seconds, out.assembly_seconds);
        for relax in DECAY_RELAXATIONS {
            self.program.relax_decay(relax);
            self.iterate_into(input, out);
            (out.solves, out.solver_seconds, out.assembly_seconds) = (
                out.solves + solves,
                out.solver_seconds + solver,
                out.assembly_seconds + assembly,
            );
            if !blocked_by_dhcbf(&out.status) {
                out.decay_relaxation = relax;
                break;
            }
        }
        self.program.relax_decay(0.0);
    }

    /// The convex iteration from the input's guess, into `out`.
    fn iterate_into(&mut self, input: &StepInput, out: &mut Solution) {
        let mut it = std::mem::take(&mut self.iterates);
        let mut work = std::mem::take(&mut self.work);
        self.start(input, &mut it, &mut work);
        let mut progress = Progress::default();
        let mut failure = None;
        while progress.solves < self.settings.max_iterations {
            match self.conic_step(&mut it, input, &mut progress, out) {
                ConicStatus::Solved => {}
                ConicStatus::Infeasible if progress.scale < 1.0 => {
                    progress.scale = 1.0;
                    continue;
                }
                // Hard avoidance rows first; soft ones if that fails (`program/`).
                ConicStatus::Infeasible | ConicStatus::Failed(_) if self.program.soften_avoidance(true) => continue,
                ConicStatus::Infeasible => {
                    failure = Some(self.diagnose(&it, input));
                    break;
                }
                ConicStatus::IterationLimit => {
                    failure = Some(SolveStatus::Failed(Failure::ConicIterationLimit));
                    break;
                }
                ConicStatus::Failed(why) => {
                    failure = Some(SolveStatus::Failed(Failure::Conic(why)));
                    break;
                }
            }
            if self.line_search(&mut it, &mut work, input, &mut progress) {
                break;
            }
        }
        self.work = work;
        let p = &progress;
        out.status = failure.unwrap_or_else(|| self.classify(&it.current, p.converged, p.last_step, p.solves));
        out.u.clone_from(&it.ubar);
        out.x.clone_from(&it.xbar);
        out.terminal.clone_from(&it.current.terminal);
        out.solves = p.solves;
        out.solver_seconds = p.solver_seconds;
        out.assembly_seconds = p.assembly_seconds;
        out.safety_margin.clone_from(&it.current.safety_margin);
        out.compat_margin.clone_from(&it.current.compat_margin);
        self.iterates = it;
    }

    /// The first iterate: the guess clamped into the input box, its rollout
    /// and evaluation, with the avoidance rows hard (`program/`).
    fn start(&mut self, input: &StepInput, it: &mut Iterates, work: &mut Buffers) {
        let nb = self.program.spec.blocks.len();
        it.assembled = false;
        for v in [
            &mut it.ubar,
            &mut it.xbar,
            &mut it.u_new,
            &mut it.x_new,
            &mut it.wbar,
            &mut it.w_new,
        ] {
            v.resize_with(nb, Vec::new);
        }
        for b in 0..nb {
            self.clamp_into(b, &input.u_guess[b], &mut it.ubar[b]);
            // The previous step's look-ahead inputs (zero at first) start
            // this one's, and its first phase the guess's last stage: a
            // shifted plan whose look-ahead held meets the rows with it.
            it.wbar[b].resize(self.program.lookahead_columns(b).len(), 0.0);
            let nu = it.wbar[b].len() / crate::program::lookahead::BLOCKS;
            if nu > 0 {
                let last = it.ubar[b].len() - nu;
                it.ubar[b][last..].copy_from_slice(&it.wbar[b][..nu]);
            }
            self.rollout_into(b, &input.x0[b], &it.ubar[b], &mut it.xbar[b]);
        }
        self.program.soften_avoidance(false);
        evaluate(&self.program.spec, work, &it.ubar, &it.xbar, input, &mut it.current);
        it.tail = self.tail(&it.xbar, &it.wbar);
        it.z.resize(self.program.n(), 0.0);
    }

    /// One conic solve linearised at the current iterate, within the trust region.
    fn conic_step(
        &mut self,
        it: &mut Iterates,
        input: &StepInput,
        p: &mut Progress,
        out: &mut Solution,
    ) -> ConicStatus {
        if !std::mem::take(&mut it.assembled) {
            self.assemble(it, input, p);
        }
        let solving = Instant::now();
        let status = self.program.solve(&mut it.z);
        let elapsed = solving.elapsed().as_secs_f64();
        out.solve_seconds.push(elapsed);
        out.ipm_iterations += self.program.ipm_iterations() as usize;
        p.solver_seconds += elapsed;
        p.solves += 1;
        status
    }

    /// Assembles the program at the current iterate within the trust region.
    fn assemble(&mut self, it: &mut Iterates, input: &StepInput, p: &mut Progress) {
        it.radius.clear();
        it.radius.extend(self.full.iter().map(|r| r * p.scale));
        let assembly = Instant::now();
        self.program.assemble(&it.ubar, &it.xbar, &it.wbar, input, &it.radius);
        p.assembly_seconds += assembly.elapsed().as_secs_f64();
    }

    /// Whether the accepted iterate meets the KKT conditions of the
    /// nonlinear program (`IterationSettings::kkt_tolerance`): the program
    /// assembled there (kept for the next solve) with the last multipliers.
    fn kkt_holds(&mut self, it: &mut Iterates, input: &StepInput, p: &mut Progress) -> bool {
        let tol = self.settings.kkt_tolerance;
        if tol <= 0.0 || it.current.total_violation() > self.settings.feasibility_tolerance {
            return false;
        }
        self.assemble(it, input, p);
        it.assembled = true;
        (self.program.kkt(&it.z))
            .is_some_and(|(stationarity, complementarity)| stationarity <= tol && complementarity <= tol)
    }

    /// Rolls the conic solution's inputs out through the true model and
    /// accepts them if the merit does not grow (shrinking the trust region
    /// otherwise). Returns whether the iteration is done.
    fn line_search(&mut self, it: &mut Iterates, work: &mut Buffers, input: &StepInput, p: &mut Progress) -> bool {
        for b in 0..self.program.spec.blocks.len() {
            self.clamp_into(b, &it.z[self.program.input_columns(b)], &mut it.u_new[b]);
            self.rollout_into(b, &input.x0[b], &it.u_new[b], &mut it.x_new[b]);
            self.clamp_into(b, &it.z[self.program.lookahead_columns(b)], &mut it.w_new[b]);
        }
        evaluate(&self.program.spec, work, &it.u_new, &it.x_new, input, &mut it.candidate);
        it.tail_new = self.tail(&it.x_new, &it.w_new);
        let step = (it.u_new.iter().flatten().zip(it.ubar.iter().flatten()))
            .map(|(n, o)| (n - o).abs())
            .fold(0.0, f64::max);
        let decreases = |new: f64, old: f64| new <= old + 1e-9 * (1.0 + old.abs());
        let (m_new, m_old) = (self.merit(&it.candidate, it.tail_new), self.merit(&it.current, it.tail));
        // The hard rows come first: from a rollout that violates them, a
        // step that improves the merit without the look-ahead's soft term
        // is taken even where that term grows (its linearisation over the
        // continuation is the coarsest of the program's). Without a
        // look-ahead both terms are 0 and this is the merit test above.
        let restores = it.current.total_violation() > self.settings.feasibility_tolerance
            && decreases(self.merit(&it.candidate, 0.0), self.merit(&it.current, 0.0));
        // Real-time iteration: the first step is taken as it is; more
        // solves follow only while the rollout violates a constraint.
        let rti_step = self.settings.real_time && p.solves == 1;
        if decreases(m_new, m_old) || restores || rti_step {
            std::mem::swap(&mut it.ubar, &mut it.u_new);
            std::mem::swap(&mut it.xbar, &mut it.x_new);
            std::mem::swap(&mut it.current, &mut it.candidate);
            std::mem::swap(&mut it.wbar, &mut it.w_new);
            it.tail = it.tail_new;
            p.last_step = step;
            p.scale = (2.0 * p.scale).min(1.0);
            let rti_done =
                self.settings.real_time && it.current.total_violation() <= self.settings.feasibility_tolerance;
            p.converged = step < self.settings.step_tolerance || self.exact || rti_done;
            if !p.converged && !self.settings.real_time {
                p.converged = self.kkt_holds(it, input, p);
            }
            return p.converged;
        }
        let widest = self.full.iter().copied().fold(0.0, f64::max).max(f64::MIN_POSITIVE);
        p.scale = 0.25 * step / widest;
        // The linearisation cannot improve further at this resolution.
        if 0.25 * step < self.settings.step_tolerance {
            p.last_step = step;
            p.converged = true;
        }
        p.converged
    }

    /// A solution that applies nothing new: the guess, with a failure status.
    pub fn failure(&self, input: &StepInput, status: SolveStatus) -> Solution {
        let nb = self.program.spec.blocks.len();
        Solution {
            u: input.u_guess.clone(),
            x: (0..nb)
                .map(|b| self.rollout(b, &input.x0[b], &input.u_guess[b]))
                .collect(),
            terminal: vec![f64::NAN; self.program.spec.terminal.len()],
            status,
            solves: 0,
            solver_seconds: 0.0,
            assembly_seconds: 0.0,
            solve_seconds: Vec::new(),
            decay_relaxation: 0.0,
            ipm_iterations: 0,
            setups: 0,
            safety_margin: vec![f64::NAN; nb],
            compat_margin: vec![f64::NAN; nb],
        }
    }

    fn classify(&self, e: &Evaluation, converged: bool, step: f64, solves: usize) -> SolveStatus {
        let tol = self.settings.feasibility_tolerance;
        let (group, by) = match e.worst() {
            // The guard is what makes avoidance a guarantee: no tolerance.
            (_, by) if e.guard < 0.0 && by <= 100.0 * tol => (Group::Guard, -e.guard),
            worst => worst,
        };
        if by > 100.0 * tol || e.guard < 0.0 {
            return if converged || solves < self.settings.max_iterations {
                SolveStatus::Violated { group, by }
            } else {
                SolveStatus::IterationLimit { group, by }
            };
        }
        if by > tol {
            return SolveStatus::InexactlyFeasible { group, by };
        }
        if !converged {
            return SolveStatus::NotConverged { solves, step };
        }
        SolveStatus::Solved
    }

    /// The constraint group that makes the linearised program infeasible
    /// (the first whose relaxation restores feasibility), with what the
    /// stage-zero test finds for safety groups.
    fn diagnose(&mut self, it: &Iterates, input: &StepInput) -> SolveStatus {
        let safety = self.program.spec.blocks[0].safety;
        let mut z = vec![0.0; self.program.n()];
        for group in [
            Group::Compatibility,
            Group::Terminal,
            Group::Safety(safety),
            Group::Guard,
            Group::StateBounds,
        ] {
            self.program.assemble(&it.ubar, &it.xbar, &it.wbar, input, &self.full);
            let saved = self.program.relax(group);
            let status = self.program.solve(&mut z);
            self.program.restore(saved);
            if status == ConicStatus::Solved {
                let stage_zero = if matches!(group, Group::Guard | Group::Safety(SafetyForm::Dhcbf)) {
                    self.stage_zero(input, group)
                } else {
                    StageZeroFinding::NotTested
                };
                return SolveStatus::Infeasible {
                    group: Some(group),
                    stage_zero,
                };
            }
        }
        SolveStatus::Infeasible {
            group: None,
            stage_zero: StageZeroFinding::NotTested,
        }
    }

    /// Whether some admissible input meets psi_m(x(0), u) >= 0 for every
    /// barrier of every block: if not, no horizon helps (the paper's Assumption
    /// `asp1` fails at this state).
    fn stage_zero(&self, input: &StepInput, group: Group) -> StageZeroFinding {
        let tp = self.program.spec.tp;
        let worst = (0..self.program.spec.blocks.len())
            .map(|b| {
                let a = &self.program.spec.blocks[b].agent;
                safest_input(a, &input.x0[b], &input.targets, input.reaches(b), tp, None).1
            })
            .min_by(|a, b| a.margin().total_cmp(&b.margin()));
        match worst {
            Some(s) if !s.is_safe() => StageZeroFinding::NoSafeInput {
                psi: s.psi,
                hard: s.hard,
            },
            Some(_) if group == Group::Guard => StageZeroFinding::GuardsAloneFeasible,
            Some(s) => StageZeroFinding::LaterStages { psi: s.psi },
            None => StageZeroFinding::NotTested,
        }
    }
}
