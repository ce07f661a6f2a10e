//! The per-agent DSMPC solve: a sequence of convex programs (`subproblem.rs`)
//! linearised at the current iterate, safeguarded by a trust region on the
//! inputs and a merit function evaluated on the true nonlinear rollout.
//!
//! Every iterate is the rollout of its inputs through the true model, so the
//! constraints are checked on states the vehicle would really reach.

use crate::generated::Structure;
use crate::problem::{Agent, Tuning};
use crate::subproblem::{ConicSettings, ConicStatus, Group, Layout, Subproblem};
use nalgebra::{DMatrix, DVector};

/// Settings of the convex iteration.
#[derive(Clone, Debug, PartialEq)]
pub struct ScpSettings {
    /// Maximum number of convex solves per agent and step.
    pub max_iterations: usize,
    /// Converged when the accepted input step is below this (infinity norm).
    pub step_tolerance: f64,
    /// A constraint violated by at most this on the rollout counts as met.
    pub feasibility_tolerance: f64,
    /// Penalty weight of constraint violations in the merit function.
    pub merit_penalty: f64,
    /// Real-time iteration: one convex solve per step (as acados' RTI).
    pub real_time: bool,
    pub conic: ConicSettings,
}

impl Default for ScpSettings {
    fn default() -> Self {
        ScpSettings {
            max_iterations: 30,
            step_tolerance: 1e-6,
            feasibility_tolerance: 1e-6,
            merit_penalty: 1e3,
            real_time: false,
            conic: ConicSettings::default(),
        }
    }
}

/// How a subproblem ended.
#[derive(Clone, Debug, PartialEq)]
pub enum SolveStatus {
    /// Converged; every constraint holds on the rollout.
    Solved,
    /// Usable, but not exactly: `what` says which condition and `by` how much.
    Inexact { what: String, by: f64 },
    /// No input sequence meets the constraints of the linearised program;
    /// `group` is the constraint group whose relaxation restores feasibility.
    Infeasible { group: String, detail: String },
    /// The convex iteration did not converge to a feasible point.
    IterationLimit { violation: f64 },
    /// The conic solver failed (numerical trouble, bad data).
    SolverFailure(String),
}

impl SolveStatus {
    /// Whether the plan may be applied.
    pub fn is_usable(&self) -> bool {
        matches!(self, SolveStatus::Solved | SolveStatus::Inexact { .. })
    }

    /// One-line description.
    pub fn describe(&self) -> String {
        match self {
            SolveStatus::Solved => "solved".into(),
            SolveStatus::Inexact { what, by } => format!("solved inexactly: {what} by {by:.3e}"),
            SolveStatus::Infeasible { group, detail } => format!("infeasible: {group} cannot be met{detail}"),
            SolveStatus::IterationLimit { violation } => {
                format!("iteration limit: constraints still violated by {violation:.3e}")
            }
            SolveStatus::SolverFailure(m) => format!("solver failure: {m}"),
        }
    }
}

/// What one agent needs from the others at one step.
pub struct StepData<'a> {
    /// Measured state x_i(t).
    pub x0: &'a [f64],
    /// Initial guess u(0..Tp-1): the agent's shifted previous plan.
    pub u_guess: &'a [f64],
    /// Own estimate x_i^a(k|t), k = 0..=Tp.
    pub own_estimate: &'a [f64],
    /// Per neighbour j: a_j(k) = x_j^a(k|t) + d_ij, k = 0..=Tp.
    pub targets: &'a [Vec<f64>],
    /// Compatibility bound eta_i(t) (infinite: inactive).
    pub eta: f64,
    /// Terminal bound: lambda^Tp v0 at t = 0, lambda v_prev after.
    pub beta: f64,
}

/// The result of one agent's solve.
#[derive(Clone, Debug)]
pub struct Plan {
    /// u(0..Tp-1), flattened.
    pub u: Vec<f64>,
    /// x(0..=Tp) of the rollout through the true model, flattened.
    pub x: Vec<f64>,
    pub rho: f64,
    /// sum_j v(x(Tp) - a_j(Tp)).
    pub terminal: f64,
    pub status: SolveStatus,
    /// Convex solves used.
    pub solves: usize,
    /// Smallest psi_m over the horizon and the barriers (infinite without barriers).
    pub dhcbf_margin: f64,
    /// Smallest eta - ||x(k) - x^a(k)||_Q over the horizon (infinite if inactive).
    pub compat_margin: f64,
}

/// The convex iteration of one agent, with its reusable conic program.
pub struct AgentSolver {
    agent: Agent,
    layout: Layout,
    settings: ScpSettings,
    subproblem: Subproblem,
    chol_q: DMatrix<f64>,
    /// v(y) = c + g'y + 1/2 y'Hy (exact: v is a convex quadratic).
    lyap: (f64, DVector<f64>, DMatrix<f64>),
    neighbours: usize,
    /// Largest meaningful eta: the weighted diameter of the state box.
    eta_cap: f64,
    exact: bool,
}

impl AgentSolver {
    pub fn new(agent: &Agent, tuning: &Tuning, neighbours: usize, settings: ScpSettings) -> Self {
        let (nx, nu) = (agent.nx(), agent.nu());
        let layout = Layout {
            tp: tuning.tp,
            nx,
            nu,
            nb: agent.barriers.len(),
        };
        let chol_q = agent
            .q
            .clone()
            .cholesky()
            .map(|c| c.l().transpose())
            .unwrap_or_else(|| DMatrix::identity(nx, nx));
        let (mut g, mut h) = (vec![0.0; nx], vec![0.0; nx * nx]);
        let c = agent
            .lyapunov
            .derivatives(&vec![0.0; nx], &agent.lyapunov_params, &mut g, &mut h);
        let h = DMatrix::from_column_slice(nx, nx, &h);
        let factor = psd_factor(&(h.clone() * (0.5 * neighbours as f64)));
        let subproblem = Subproblem::new(
            layout,
            &agent.q,
            &agent.r,
            neighbours,
            (&agent.x_min, &agent.x_max, &agent.u_min, &agent.u_max),
            &chol_q,
            &factor,
            settings.conic.clone(),
        );
        let diameter = DVector::from_iterator(nx, agent.x_max.iter().zip(&agent.x_min).map(|(a, b)| a - b));
        let eta_cap = (&chol_q * diameter).norm() + 1.0;
        let exact = agent.model.structure() <= Structure::Affine
            && agent
                .barriers
                .iter()
                .all(|b| b.barrier.psi_structure() <= Structure::Affine);
        AgentSolver {
            agent: agent.clone(),
            layout,
            settings,
            subproblem,
            chol_q,
            lyap: (c, DVector::from_vec(g), h),
            neighbours,
            eta_cap,
            exact,
        }
    }

    pub fn layout(&self) -> Layout {
        self.layout
    }

    /// Number of constraint rows of the conic program.
    pub fn rows(&self) -> usize {
        self.subproblem.rows()
    }

    /// x(0..=Tp) from x0 under the inputs u, through the true model.
    pub fn rollout(&self, x0: &[f64], u: &[f64]) -> Vec<f64> {
        let Layout { tp, nx, nu, .. } = self.layout;
        let mut x = vec![0.0; (tp + 1) * nx];
        x[..nx].copy_from_slice(x0);
        for k in 0..tp {
            let (done, next) = x.split_at_mut((k + 1) * nx);
            self.agent.model.step(
                &done[k * nx..],
                &u[k * nu..(k + 1) * nu],
                &self.agent.params,
                &mut next[..nx],
            );
        }
        x
    }

    /// sum_j v(x(Tp) - a_j(Tp)) of a trajectory x(0..=Tp), e.g. the estimate at t = 0.
    pub fn terminal_of(&self, x: &[f64], targets: &[Vec<f64>]) -> f64 {
        let Layout { tp, nx, .. } = self.layout;
        self.terminal_value(&x[tp * nx..(tp + 1) * nx], targets)
    }

    /// sum_j v(x - a_j(Tp)).
    fn terminal_value(&self, x_tp: &[f64], targets: &[Vec<f64>]) -> f64 {
        let Layout { tp, nx, .. } = self.layout;
        let l = self.agent.lyapunov;
        targets
            .iter()
            .map(|a| {
                let y: Vec<f64> = x_tp.iter().zip(&a[tp * nx..]).map(|(x, a)| x - a).collect();
                l.value(&y, &self.agent.lyapunov_params)
            })
            .sum()
    }

    fn q_norm(&self, v: &[f64]) -> f64 {
        (&self.chol_q * DVector::from_column_slice(v)).norm()
    }

    /// Cost and constraint violations of a rollout: (cost with rho, violation per group, rho).
    fn evaluate(&self, u: &[f64], x: &[f64], data: &StepData) -> Evaluation {
        let Layout { tp, nx, nu, .. } = self.layout;
        let a = &self.agent;
        let mut cost = 0.0;
        for k in 1..=tp {
            let xk = &x[k * nx..(k + 1) * nx];
            for t in data.targets {
                let e: Vec<f64> = xk.iter().zip(&t[k * nx..(k + 1) * nx]).map(|(x, a)| x - a).collect();
                cost += self.q_norm(&e).powi(2);
            }
        }
        for k in 0..tp {
            let uk = DVector::from_column_slice(&u[k * nu..(k + 1) * nu]);
            cost += (uk.transpose() * &a.r * &uk)[(0, 0)];
        }
        let terminal = self.terminal_value(&x[tp * nx..], data.targets);
        let rho = (terminal - data.beta).max(0.0);
        cost += rho * rho;

        let mut dhcbf = f64::NEG_INFINITY;
        for k in 0..tp {
            for b in &a.barriers {
                let m = b.barrier.relative_degree();
                let mut psi = vec![0.0; m + 1];
                let (xk, uk) = (&x[k * nx..(k + 1) * nx], &u[k * nu..(k + 1) * nu]);
                b.barrier.psi(xk, uk, &a.params, &b.params, &b.phi, &mut psi);
                dhcbf = dhcbf.max(-psi[m]);
            }
        }
        let mut bounds = 0.0_f64;
        for k in 1..=tp {
            for i in 0..nx {
                let v = x[k * nx + i];
                bounds = bounds.max(v - a.x_max[i]).max(a.x_min[i] - v);
            }
        }
        let mut compat = f64::NEG_INFINITY;
        if data.eta.is_finite() {
            for k in 1..tp {
                let e: Vec<f64> = x[k * nx..(k + 1) * nx]
                    .iter()
                    .zip(&data.own_estimate[k * nx..(k + 1) * nx])
                    .map(|(x, a)| x - a)
                    .collect();
                compat = compat.max(self.q_norm(&e) - data.eta);
            }
        }
        Evaluation {
            cost,
            dhcbf,
            bounds: bounds.max(0.0),
            compat,
            rho,
            terminal,
        }
    }

    fn merit(&self, e: &Evaluation) -> f64 {
        e.cost + self.settings.merit_penalty * (e.dhcbf.max(0.0) + e.bounds + e.compat.max(0.0))
    }

    /// Writes the program linearised at (ubar, xbar).
    fn assemble(&mut self, ubar: &[f64], xbar: &[f64], data: &StepData, radius: f64) {
        let Layout { tp, nx, nu, .. } = self.layout;
        let (mut fx, mut am, mut bm) = (vec![0.0; nx], vec![0.0; nx * nx], vec![0.0; nx * nu]);
        let (mut gx, mut gu) = (vec![0.0; nx], vec![0.0; nu]);
        for k in 0..tp {
            let (xk, uk) = (&xbar[k * nx..(k + 1) * nx], &ubar[k * nu..(k + 1) * nu]);
            self.agent
                .model
                .linearize(xk, uk, &self.agent.params, &mut fx, &mut am, &mut bm);
            self.subproblem.set_dynamics(k, &fx, &am, &bm, xk, uk);
            for (j, b) in self.agent.barriers.iter().enumerate() {
                let psi = b
                    .barrier
                    .psi_m_gradient(xk, uk, &self.agent.params, &b.params, &b.phi, &mut gx, &mut gu);
                self.subproblem.set_barrier(k, j, psi, &gx, &gu, xk, uk);
            }
        }
        self.subproblem.set_trust_region(ubar, radius);
        let mut sum = vec![0.0; nx];
        for k in 1..=tp {
            sum.iter_mut().for_each(|s| *s = 0.0);
            for t in data.targets {
                sum.iter_mut().zip(&t[k * nx..(k + 1) * nx]).for_each(|(s, a)| *s += a);
            }
            self.subproblem.set_cost_targets(k, &self.agent.q, &sum);
        }
        let eta = if data.eta.is_finite() { data.eta } else { self.eta_cap };
        for k in 1..tp {
            self.subproblem
                .set_compatibility(k, &self.chol_q, &data.own_estimate[k * nx..(k + 1) * nx], eta);
        }
        // Terminal: sum_j v(x - a_j) = N c + N g'x - g' sum a + 1/2 N x'Hx - x'H sum a + 1/2 sum a'Ha.
        let (c, g, h) = &self.lyap;
        let n = self.neighbours as f64;
        let mut sum_a = DVector::zeros(nx);
        let mut quad = 0.0;
        for t in data.targets {
            let a = DVector::from_column_slice(&t[tp * nx..]);
            quad += 0.5 * (a.transpose() * h * &a)[(0, 0)];
            sum_a += a;
        }
        let q_lin = g * n - h * &sum_a;
        let c0 = n * c - g.dot(&sum_a) + quad;
        self.subproblem.set_terminal(q_lin.as_slice(), c0, data.beta);
    }

    /// Solves the agent's subproblem at one step.
    pub fn solve(&mut self, data: &StepData) -> Plan {
        let Layout { tp, nu, .. } = self.layout;
        let (u_min, u_max) = (self.agent.u_min.clone(), self.agent.u_max.clone());
        let clamp = |u: &[f64]| -> Vec<f64> {
            u.iter()
                .enumerate()
                .map(|(i, v)| v.clamp(u_min[i % nu], u_max[i % nu]))
                .collect()
        };
        let mut ubar = clamp(data.u_guess);
        let mut xbar = self.rollout(data.x0, &ubar);
        let mut current = self.evaluate(&ubar, &xbar, data);
        let full_radius = self.full_radius();
        let mut radius = full_radius;
        let mut z = vec![0.0; self.layout.n()];
        let mut solves = 0;
        let mut converged = false;
        let mut last_step = f64::INFINITY;
        let mut failure = None;
        while solves < self.settings.max_iterations {
            self.assemble(&ubar, &xbar, data, radius);
            solves += 1;
            match self.subproblem.solve(&mut z) {
                ConicStatus::Solved => {}
                ConicStatus::Infeasible if radius < full_radius => {
                    radius = full_radius;
                    continue;
                }
                ConicStatus::Infeasible => {
                    let (group, detail) = self.diagnose(&ubar, &xbar, data);
                    failure = Some(SolveStatus::Infeasible { group, detail });
                    break;
                }
                ConicStatus::IterationLimit => {
                    failure = Some(SolveStatus::SolverFailure("conic solver iteration limit".into()));
                    break;
                }
                ConicStatus::Failed(why) => {
                    failure = Some(SolveStatus::SolverFailure(format!("conic solver: {why}")));
                    break;
                }
            }
            let u_new = clamp(&z[..tp * nu]);
            let x_new = self.rollout(data.x0, &u_new);
            let candidate = self.evaluate(&u_new, &x_new, data);
            let step = u_new.iter().zip(&ubar).map(|(n, o)| (n - o).abs()).fold(0.0, f64::max);
            let (m_new, m_old) = (self.merit(&candidate), self.merit(&current));
            if m_new <= m_old + 1e-9 * (1.0 + m_old.abs()) || self.settings.real_time {
                ubar = u_new;
                xbar = x_new;
                current = candidate;
                last_step = step;
                radius = (2.0 * radius).min(full_radius);
                if step < self.settings.step_tolerance || self.exact || self.settings.real_time {
                    converged = true;
                    break;
                }
            } else {
                radius = 0.25 * step;
                if radius < self.settings.step_tolerance {
                    // The model cannot improve further at this resolution.
                    last_step = step;
                    converged = true;
                    break;
                }
            }
        }
        let status = failure.unwrap_or_else(|| self.classify(&current, converged, last_step, solves));
        Plan {
            u: ubar,
            x: xbar,
            rho: current.rho,
            terminal: current.terminal,
            status,
            solves,
            dhcbf_margin: -current.dhcbf,
            compat_margin: -current.compat,
        }
    }

    /// A trust region that contains the whole input box.
    fn full_radius(&self) -> f64 {
        self.agent
            .u_max
            .iter()
            .zip(&self.agent.u_min)
            .map(|(h, l)| h - l)
            .fold(0.0, f64::max)
    }

    fn classify(&self, e: &Evaluation, converged: bool, step: f64, solves: usize) -> SolveStatus {
        let tol = self.settings.feasibility_tolerance;
        let worst = [
            ("DHCBF", e.dhcbf),
            ("state bounds", e.bounds),
            ("compatibility", e.compat),
        ]
        .into_iter()
        .fold(("", 0.0), |acc, g| if g.1 > acc.1 { g } else { acc });
        // Negative entries are margins, not violations: the fold starts at 0.
        if worst.1 > 100.0 * tol {
            return SolveStatus::IterationLimit { violation: worst.1 };
        }
        if worst.1 > tol {
            return SolveStatus::Inexact {
                what: format!("{} violated on the rollout", worst.0),
                by: worst.1,
            };
        }
        if !converged {
            return SolveStatus::Inexact {
                what: format!("not converged after {solves} convex solves; last step"),
                by: step,
            };
        }
        SolveStatus::Solved
    }

    /// Names the constraint group that makes the linearised program infeasible
    /// (the first whose relaxation restores feasibility), with a detail.
    fn diagnose(&mut self, ubar: &[f64], xbar: &[f64], data: &StepData) -> (String, String) {
        let full = self.full_radius();
        let mut z = vec![0.0; self.layout.n()];
        for group in [Group::Compatibility, Group::Dhcbf, Group::StateBounds] {
            self.assemble(ubar, xbar, data, full);
            let saved = self.subproblem.relax(group, true, self.eta_cap);
            let status = self.subproblem.solve(&mut z);
            self.subproblem.restore(saved);
            if status == ConicStatus::Solved {
                let detail = if group == Group::Dhcbf {
                    self.stage_zero_dhcbf(data.x0)
                } else {
                    String::new()
                };
                return (group.name().to_string(), detail);
            }
        }
        (
            "several constraint groups together (compatibility, DHCBF, state bounds)".to_string(),
            String::new(),
        )
    }

    /// Whether some admissible input meets psi_m(x(0), u) >= 0 for every
    /// barrier: if not, no horizon helps (the paper's Assumption `asp1` fails
    /// at this state). Checked on a grid of the input box, vertices included.
    fn stage_zero_dhcbf(&self, x0: &[f64]) -> String {
        let a = &self.agent;
        let nu = a.nu();
        let points = 21usize;
        let mut best = f64::NEG_INFINITY;
        let mut u = vec![0.0; nu];
        let mut psi = Vec::new();
        for index in 0..points.pow(nu as u32) {
            let mut rest = index;
            for (i, ui) in u.iter_mut().enumerate() {
                let s = (rest % points) as f64 / (points - 1) as f64;
                rest /= points;
                *ui = a.u_min[i] + s * (a.u_max[i] - a.u_min[i]);
            }
            let worst = a
                .barriers
                .iter()
                .map(|b| {
                    psi.resize(b.barrier.relative_degree() + 1, 0.0);
                    b.barrier.psi(x0, &u, &a.params, &b.params, &b.phi, &mut psi);
                    psi[psi.len() - 1]
                })
                .fold(f64::INFINITY, f64::min);
            best = best.max(worst);
        }
        if best < 0.0 {
            format!(" at stage 0: no admissible input gives psi_m >= 0 (best {best:.3e}; Assumption asp1 fails here)")
        } else {
            format!(" over the horizon: stage 0 alone is feasible (best psi_m {best:.3e}), later stages are not")
        }
    }
}

/// Cost and constraint values of one rollout.
struct Evaluation {
    cost: f64,
    /// max over stages and barriers of -psi_m (negative: the smallest margin).
    dhcbf: f64,
    /// Largest state-bound violation (0 if none).
    bounds: f64,
    /// max over stages of ||x(k) - x^a(k)||_Q - eta (negative: margin; -inf if inactive).
    compat: f64,
    rho: f64,
    terminal: f64,
}

/// F with F'F = M for a symmetric positive semidefinite M.
fn psd_factor(m: &DMatrix<f64>) -> DMatrix<f64> {
    let eig = m.clone().symmetric_eigen();
    let sqrt = eig.eigenvalues.map(|l| l.max(0.0).sqrt());
    DMatrix::from_diagonal(&sqrt) * eig.eigenvectors.transpose()
}
