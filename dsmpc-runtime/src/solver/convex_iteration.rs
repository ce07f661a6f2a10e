//! Solving a nonlinear MPC program as a sequence of convex programs
//! (`program/`) linearised at the current iterate, safeguarded by a trust
//! region on the inputs and a merit function evaluated on the true rollout.
//!
//! Every iterate is the rollout of its inputs through the true model, so the
//! constraints are checked on states the vehicles would really reach.

use crate::declarations::Structure;
use crate::moving_chain::Buffers;
use crate::solver::diagnosis::{blocked_by_dhcbf, classify, diagnose};
use crate::solver::evaluation::{evaluate, Evaluation};
use crate::solver::program::continuation::{BLOCKS, LOOKAHEAD_WEIGHT};
use crate::solver::program::terminal;
use crate::solver::program::{Block, Program, ProgramSpec, SafetyForm, StepInput};
use crate::solver::settings::{IterationSettings, DECAY_RELAXATIONS};
use crate::solver::solution::Solution;
use crate::solver::status::{ConicStatus, Failure, SolveStatus};
use std::time::Instant;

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
        let width = |b: &Block| {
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
                settings.backup_steps,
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

    /// Evaluates trajectories (u, x) of every block into `out`, the backup
    /// rows from each plan's end included.
    fn evaluate(
        &mut self,
        work: &mut Buffers,
        u: &[Vec<f64>],
        x: &[Vec<f64>],
        input: &StepInput,
        out: &mut Evaluation,
    ) {
        evaluate(&self.program.spec, work, u, x, input, out);
        let tp = self.program.spec.tp;
        let backup = (0..x.len())
            .map(|b| {
                let nx = self.program.spec.blocks[b].agent.nx();
                self.program
                    .backup_violation(b, &x[b][tp * nx..], &input.blocks[b].commitments)
            })
            .fold(0.0, f64::max);
        out.set_backup(backup);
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
        self.solve_by(input, None)
    }

    /// [`ConvexIteration::solve`], starting no convex solve after `due`.
    pub fn solve_by(&mut self, input: &StepInput, due: Option<Instant>) -> Solution {
        let mut out = Solution::default();
        self.solve_within(input, due, &mut out);
        out
    }

    /// Solves the program for one step into `out`, reusing its vectors and
    /// the iteration's own: after the first step nothing here allocates but
    /// Clarabel, once per conic solve (`tests/tests/step_allocations.rs`).
    pub fn solve_into(&mut self, input: &StepInput, out: &mut Solution) {
        self.solve_within(input, None, out)
    }

    /// [`ConvexIteration::solve_into`], starting no convex solve after
    /// `due`: the last iterate's status stands (usable where it keeps every
    /// hard row on the rollout), and with no solve finished the status is
    /// [`Failure::Deadline`].
    pub fn solve_within(&mut self, input: &StepInput, due: Option<Instant>, out: &mut Solution) {
        let finite = |v: &[f64]| v.iter().all(|x| x.is_finite());
        let given = (input.blocks.iter()).all(|b| finite(&b.x0) && finite(&b.estimate) && finite(&b.u_guess));
        if !(given && input.targets.iter().all(|t| finite(t))) {
            *out = self.failure(input, SolveStatus::Failed(Failure::NonFiniteData));
            return;
        }
        out.solve_seconds.clear();
        out.ipm_iterations = 0;
        out.decay_relaxation = 0.0;
        let setups = self.program.setups();
        self.iterate_into(input, due, out);
        self.relax_into(input, due, out);
        out.setups = self.program.setups() - setups;
    }

    /// With decay relaxation on, the step again with faster top decays
    /// when the DHCBF blocked it.
    fn relax_into(&mut self, input: &StepInput, due: Option<Instant>, out: &mut Solution) {
        if !(self.settings.decay_relaxation && blocked_by_dhcbf(&out.status)) {
            return;
        }
        // The same step with faster top decays; its costs add to the first attempt's.
        let (solves, solver, assembly) = (out.solves, out.solver_seconds, out.assembly_seconds);
        for relax in DECAY_RELAXATIONS {
            self.program.relax_decay(relax);
            self.iterate_into(input, due, out);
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
    fn iterate_into(&mut self, input: &StepInput, due: Option<Instant>, out: &mut Solution) {
        let mut it = std::mem::take(&mut self.iterates);
        let mut work = std::mem::take(&mut self.work);
        self.start(input, &mut it, &mut work);
        let mut progress = Progress::default();
        let mut failure = None;
        while progress.solves < self.settings.max_iterations {
            if due.is_some_and(|due| Instant::now() >= due) {
                failure = (progress.solves == 0).then_some(SolveStatus::Failed(Failure::Deadline));
                break;
            }
            match self.conic_step(&mut it, input, &mut progress, out) {
                ConicStatus::Solved => {}
                ConicStatus::Infeasible if progress.scale < 1.0 => {
                    progress.scale = 1.0;
                    continue;
                }
                // Hard avoidance rows first; soft ones if that fails (`program/`).
                ConicStatus::Infeasible | ConicStatus::Failed(_) if self.program.soften_avoidance(true) => continue,
                ConicStatus::Infeasible => {
                    failure = Some(diagnose(
                        &mut self.program,
                        (&it.ubar, &it.xbar, &it.wbar),
                        input,
                        &self.full,
                    ));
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
        out.status =
            failure.unwrap_or_else(|| classify(&self.settings, &it.current, p.converged, p.last_step, p.solves));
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
            self.clamp_into(b, &input.blocks[b].u_guess, &mut it.ubar[b]);
            // The previous step's look-ahead inputs (zero at first) start
            // this one's, and its first phase the guess's last stage: a
            // shifted plan whose look-ahead held meets the rows with it.
            it.wbar[b].resize(self.program.lookahead_columns(b).len(), 0.0);
            let nu = it.wbar[b].len() / BLOCKS;
            if nu > 0 {
                let last = it.ubar[b].len() - nu;
                it.ubar[b][last..].copy_from_slice(&it.wbar[b][..nu]);
            }
            self.rollout_into(b, &input.blocks[b].x0, &it.ubar[b], &mut it.xbar[b]);
        }
        self.program.soften_avoidance(false);
        let mut current = std::mem::take(&mut it.current);
        self.evaluate(work, &it.ubar, &it.xbar, input, &mut current);
        it.current = current;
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
            self.rollout_into(b, &input.blocks[b].x0, &it.u_new[b], &mut it.x_new[b]);
            self.clamp_into(b, &it.z[self.program.lookahead_columns(b)], &mut it.w_new[b]);
        }
        let mut candidate = std::mem::take(&mut it.candidate);
        self.evaluate(work, &it.u_new, &it.x_new, input, &mut candidate);
        it.candidate = candidate;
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
            u: input.blocks.iter().map(|b| b.u_guess.clone()).collect(),
            x: (0..nb)
                .map(|b| self.rollout(b, &input.blocks[b].x0, &input.blocks[b].u_guess))
                .collect(),
            terminal: vec![f64::NAN; self.program.spec.terminal.len()],
            status,
            safety_margin: vec![f64::NAN; nb],
            compat_margin: vec![f64::NAN; nb],
            ..Solution::default()
        }
    }
}
