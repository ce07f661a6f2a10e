//! Estimated trajectories and the quantities built from them.
//!
//! x_i^a(k|t+1) is the rollout of u^a(k|t+1) = u*(k+1|t) (k < Tp-1) followed by
//! the consensus input tau = sat_U(-K sum_j w_ij y_ij) at the predicted
//! terminal states (`docs/method.md#estimates`,
//! `docs/method.md#consensus-input`). Virtual leaders' estimates
//! are their reference trajectories.

use crate::problem::{Agent, Problem};
use crate::solver::settings::InitialEstimate;
use nalgebra::DVector;
use rayon::prelude::*;

/// A leader's reference over the horizon from step t: r((t + k) delta), k = 0..=horizon.
pub fn leader_trajectory(problem: &Problem, leader: usize, t: usize, horizon: usize) -> Vec<f64> {
    let r = &problem.leaders[leader].reference;
    (0..=horizon)
        .flat_map(|k| r.at((t + k) as f64 * problem.delta))
        .collect()
}

/// The estimates every agent shares at the end of a step.
#[derive(Clone, Debug)]
pub struct Estimates {
    /// x_i^a(k|t), k = 0..=Tp, flattened per agent.
    pub states: Vec<Vec<f64>>,
    /// u_i^a(k|t), k = 0..Tp-1, flattened per agent.
    pub inputs: Vec<Vec<f64>>,
    /// Rounds since each agent's estimate was made: 0 unless a report of
    /// another process did not arrive (a stale estimate).
    pub ages: Vec<usize>,
}

impl Estimates {
    /// The estimates before the first step, by `rule`; u^a = 0.
    pub fn initial(problem: &Problem, rule: InitialEstimate) -> Self {
        let tp = problem.tuning.tp;
        let inputs: Vec<Vec<f64>> = problem.agents.iter().map(|a| vec![0.0; tp * a.nu()]).collect();
        let states = (problem.agents.iter().zip(&inputs))
            .map(|(a, u)| match rule {
                InitialEstimate::Hold => a.x0.repeat(tp + 1),
                InitialEstimate::Rollout => rollout(a, &a.x0, u),
            })
            .collect();
        let ages = vec![0; problem.agents.len()];
        Estimates { states, inputs, ages }
    }

    /// The new estimates of the agents `agents` after applying their plans
    /// (in parallel): shift, append tau, roll out from x(t+1). `u_plans`
    /// and `taus` are in the order of `agents`, `x_next` of all agents.
    pub fn update(
        &mut self,
        problem: &Problem,
        agents: &[usize],
        x_next: &[Vec<f64>],
        u_plans: &[&[f64]],
        taus: &[Vec<f64>],
    ) {
        let new: Vec<(Vec<f64>, Vec<f64>)> = (agents.par_iter().zip(u_plans).zip(taus))
            .map(|((&i, plan), tau)| {
                let a = &problem.agents[i];
                let inputs: Vec<f64> = plan[a.nu()..].iter().chain(tau).copied().collect();
                (rollout(a, &x_next[i], &inputs), inputs)
            })
            .collect();
        for (&i, (states, inputs)) in agents.iter().zip(new) {
            self.states[i] = states;
            self.inputs[i] = inputs;
        }
    }
}

/// The states x(0..=Tp) of agent `a` from `x0` under `inputs` (Tp inputs, flattened).
fn rollout(a: &Agent, x0: &[f64], inputs: &[f64]) -> Vec<f64> {
    let (nx, nu) = (a.nx(), a.nu());
    let tp = inputs.len() / nu;
    let mut states = vec![0.0; (tp + 1) * nx];
    states[..nx].copy_from_slice(x0);
    for k in 0..tp {
        let (done, next) = states.split_at_mut((k + 1) * nx);
        a.model.step(
            &done[k * nx..],
            &inputs[k * nu..(k + 1) * nu],
            &a.params,
            &mut next[..nx],
        );
    }
    states
}

/// The consensus protocol u~_i = sat_U(-K sum_j w_ij (x_i - x_j - d_ij))
/// (`docs/method.md#consensus-input`), for given states of agent i and its
/// neighbours.
pub fn consensus(problem: &Problem, i: usize, x_i: &[f64], neighbours: &[Vec<f64>]) -> Vec<f64> {
    let a = &problem.agents[i];
    let nx = a.nx();
    let xi = DVector::from_column_slice(x_i);
    let mut sum = DVector::zeros(nx);
    for (e, xj) in problem.in_edges(i).zip(neighbours) {
        sum += (&xi - DVector::from_column_slice(&xj[..nx]) - DVector::from_column_slice(&e.offset)) * e.weight;
    }
    let u = -(&a.k * sum);
    u.iter()
        .enumerate()
        .map(|(j, v)| v.clamp(a.u_min[j], a.u_max[j]))
        .collect()
}
