//! Estimated neighbour trajectories and the quantities built from them.
//!
//! x_i^a(k|t+1) is the rollout of u^a(k|t+1) = u*(k+1|t) (k < Tp-1) followed by
//! the consensus input tau = sat_U(-K sum_j w_ij y_ij) at the predicted
//! terminal states (eqs. `estimatedu_revised`, `unp_revised`,
//! `nominalu_revised`, `estimatedstate_revised`). Virtual leaders' estimates
//! are their reference trajectories.

use crate::agent_solver::{Plan, SolveStatus};
use crate::problem::{Node, Problem};
use nalgebra::{DMatrix, DVector};

/// sqrt(y'Qy).
pub fn q_norm(q: &DMatrix<f64>, y: &[f64]) -> f64 {
    let y = DVector::from_column_slice(y);
    (y.transpose() * q * &y)[(0, 0)].max(0.0).sqrt()
}

/// The estimates every agent shares at the end of a step.
#[derive(Clone, Debug)]
pub struct Estimates {
    /// x_i^a(k|t), k = 0..=Tp, flattened per agent.
    pub states: Vec<Vec<f64>>,
    /// u_i^a(k|t), k = 0..Tp-1, flattened per agent.
    pub inputs: Vec<Vec<f64>>,
}

impl Estimates {
    /// x^a(k|0) = x(0) for every k (the paper's initialisation), u^a = 0.
    pub fn initial(problem: &Problem) -> Self {
        let tp = problem.tuning.tp;
        Estimates {
            states: problem.agents.iter().map(|a| a.x0.repeat(tp + 1)).collect(),
            inputs: problem.agents.iter().map(|a| vec![0.0; tp * a.nu()]).collect(),
        }
    }

    /// The leaders' reference over the horizon from step t: r((t + k) delta), k = 0..=Tp.
    pub fn leaders(&self, problem: &Problem, t: usize) -> Vec<Vec<f64>> {
        let tp = problem.tuning.tp;
        problem
            .leaders
            .iter()
            .map(|l| {
                (0..=tp)
                    .flat_map(|k| l.reference.at((t + k) as f64 * problem.delta))
                    .collect()
            })
            .collect()
    }

    /// Per neighbour j of agent i: a_j(k) = x_j^a(k|t) + d_ij, k = 0..=Tp.
    pub fn targets(&self, problem: &Problem, i: usize, leaders: &[Vec<f64>]) -> Vec<Vec<f64>> {
        problem
            .in_edges(i)
            .map(|e| {
                let source = match e.from {
                    Node::Agent(j) => &self.states[j],
                    Node::Leader(l) => &leaders[l],
                };
                let nx = e.offset.len();
                source
                    .iter()
                    .enumerate()
                    .map(|(idx, x)| x + e.offset[idx % nx])
                    .collect()
            })
            .collect()
    }

    /// The new estimate of agent i after applying its plan: shift, append tau, roll out from x(t+1).
    pub fn update(&mut self, problem: &Problem, i: usize, x_next: &[f64], u_plan: &[f64], tau: &[f64]) {
        let a = &problem.agents[i];
        let (nx, nu) = (a.nx(), a.nu());
        let tp = problem.tuning.tp;
        let inputs: Vec<f64> = u_plan[nu..].iter().chain(tau).copied().collect();
        let mut states = vec![0.0; (tp + 1) * nx];
        states[..nx].copy_from_slice(x_next);
        for k in 0..tp {
            let (done, next) = states.split_at_mut((k + 1) * nx);
            a.model.step(
                &done[k * nx..],
                &inputs[k * nu..(k + 1) * nu],
                &a.params,
                &mut next[..nx],
            );
        }
        self.states[i] = states;
        self.inputs[i] = inputs;
    }

    /// The agent's own shifted previous plan: the candidate solution of the
    /// feasibility proof, applied when its subproblem fails in fallback mode.
    pub fn shifted_plan(&self, i: usize, status: SolveStatus, terminal: f64) -> Plan {
        Plan {
            u: self.inputs[i].clone(),
            x: self.states[i].clone(),
            rho: 0.0,
            terminal,
            status,
            solves: 0,
            dhcbf_margin: f64::NAN,
            compat_margin: f64::NAN,
        }
    }
}

/// eta_i(t) of eq. `compatibility`, with zeta of eq. `zeta` (weighted norms).
/// Infinite (the constraint is inactive) for Tp < 2 or when every zeta is 0:
/// the estimates are already in formation and the ratio is undefined.
pub fn compatibility_bound(problem: &Problem, i: usize, x: &[f64], own: &[f64], targets: &[Vec<f64>]) -> f64 {
    let tp = problem.tuning.tp;
    let q = &problem.agents[i].q;
    let nx = x.len();
    if tp < 2 {
        return f64::INFINITY;
    }
    let diff = |a: &[f64], b: &[f64]| -> Vec<f64> { a.iter().zip(b).map(|(x, y)| x - y).collect() };
    let numerator: f64 = targets.iter().map(|t| q_norm(q, &diff(x, &t[..nx]))).sum();
    let zeta: f64 = targets
        .iter()
        .map(|t| {
            (1..tp)
                .map(|k| q_norm(q, &diff(&own[k * nx..(k + 1) * nx], &t[k * nx..(k + 1) * nx])))
                .fold(0.0, f64::max)
        })
        .sum();
    if zeta <= 1e-12 {
        return f64::INFINITY;
    }
    problem.tuning.gamma * numerator / (problem.delta * (tp as f64 - 1.0) * zeta)
}

/// tau_i = sat_U(-K sum_j w_ij (x_i*(Tp|t) - x_j*(Tp|t) - d_ij)) from this step's plans.
pub fn consensus_input(problem: &Problem, i: usize, t: usize, plans: &[Plan]) -> Vec<f64> {
    let a = &problem.agents[i];
    let (nx, tp) = (a.nx(), problem.tuning.tp);
    let terminal = |p: &Plan| p.x[tp * nx..(tp + 1) * nx].to_vec();
    let xi = DVector::from_vec(terminal(&plans[i]));
    let mut sum = DVector::zeros(nx);
    for e in problem.in_edges(i) {
        let xj = match e.from {
            Node::Agent(j) => DVector::from_vec(terminal(&plans[j])),
            Node::Leader(l) => DVector::from_vec(problem.leaders[l].reference.at((t + tp) as f64 * problem.delta)),
        };
        sum += (&xi - xj - DVector::from_column_slice(&e.offset)) * e.weight;
    }
    let u = -(&a.k * sum);
    u.iter()
        .enumerate()
        .map(|(j, v)| v.clamp(a.u_min[j], a.u_max[j]))
        .collect()
}
