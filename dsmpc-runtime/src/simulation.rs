//! The distributed receding horizon (Algorithm `alg1`), in synchronous rounds.
//!
//! At step t every agent solves its subproblem from the estimates shared at
//! the end of step t-1 (Jacobi style, in parallel with rayon: agents share
//! nothing while solving, so results do not depend on the thread count).
//! Then each applies u*(0|t) to the true model and builds its new estimate
//! (eqs. `estimatedu_revised`, `unp_revised`, `nominalu_revised`,
//! `estimatedstate_revised`).

use crate::agent_solver::{AgentSolver, Plan, ScpSettings, SolveStatus, StepData};
use crate::estimate::{compatibility_bound, consensus_input, Estimates};
use crate::problem::{Node, Problem};
use rayon::prelude::*;
use std::time::Instant;

/// What to do when an agent's subproblem fails.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum OnInfeasible {
    /// Stop the run at that step with status infeasible (as Table 1 does).
    #[default]
    Stop,
    /// Apply the agent's own shifted plan (the candidate of the feasibility proof) and go on.
    Fallback,
}

/// Settings of a closed-loop run.
#[derive(Clone, Debug, Default)]
pub struct RunSettings {
    pub on_infeasible: OnInfeasible,
    pub scp: ScpSettings,
}

/// One recorded fallback.
#[derive(Clone, Debug, PartialEq)]
pub struct Fallback {
    pub step: usize,
    pub agent: String,
    pub cause: String,
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Completed,
    /// Agent `agent` could not solve at `step`; the run stopped before applying it.
    Infeasible {
        step: usize,
        agent: String,
        cause: String,
    },
}

/// Everything a run produced, indexed `[step][agent]`.
#[derive(Clone, Debug)]
pub struct Run {
    /// x_i(t), t = 0..=steps (one more than inputs).
    pub states: Vec<Vec<Vec<f64>>>,
    /// u_i(t) applied, t = 0..steps.
    pub inputs: Vec<Vec<Vec<f64>>>,
    /// psi_0..=psi_m of every barrier of the agent at (x(t), u(t)): `[t][i][barrier]`.
    pub barrier_values: Vec<Vec<Vec<Vec<f64>>>>,
    /// Wall time of each agent's subproblem (seconds), convex iterations included.
    pub solve_times: Vec<Vec<f64>>,
    pub statuses: Vec<Vec<SolveStatus>>,
    /// Convex solves per agent and step.
    pub solves: Vec<Vec<usize>>,
    /// eta_i(t) used (infinite: inactive).
    pub etas: Vec<Vec<f64>>,
    /// Smallest psi_m of each agent's plan (0: the DHCBF constraint is active).
    pub dhcbf_margins: Vec<Vec<f64>>,
    /// Smallest compatibility slack of each agent's plan (0: active).
    pub compat_margins: Vec<Vec<f64>>,
    pub fallbacks: Vec<Fallback>,
    pub outcome: Outcome,
}

impl Run {
    /// Number of steps applied.
    pub fn steps(&self) -> usize {
        self.inputs.len()
    }
}

/// Runs DSMPC on `problem` for `problem.steps` steps.
pub fn run_dsmpc(problem: &Problem, settings: &RunSettings) -> Run {
    let n = problem.agents.len();
    let tp = problem.tuning.tp;
    let mut solvers: Vec<AgentSolver> = (0..n)
        .map(|i| {
            AgentSolver::new(
                &problem.agents[i],
                &problem.tuning,
                problem.in_edges(i).count(),
                settings.scp.clone(),
            )
        })
        .collect();
    let mut estimates = Estimates::initial(problem);
    let mut v_prev: Vec<Option<f64>> = vec![None; n];
    let mut states: Vec<Vec<f64>> = problem.agents.iter().map(|a| a.x0.clone()).collect();
    let mut run = Run {
        states: vec![states.clone()],
        inputs: Vec::new(),
        barrier_values: Vec::new(),
        solve_times: Vec::new(),
        statuses: Vec::new(),
        solves: Vec::new(),
        etas: Vec::new(),
        dhcbf_margins: Vec::new(),
        compat_margins: Vec::new(),
        fallbacks: Vec::new(),
        outcome: Outcome::Completed,
    };
    for t in 0..problem.steps {
        let leaders = estimates.leaders(problem, t);
        let data: Vec<(Vec<Vec<f64>>, f64, f64)> = (0..n)
            .map(|i| {
                let targets = estimates.targets(problem, i, &leaders);
                let eta = compatibility_bound(problem, i, &states[i], &estimates.states[i], &targets);
                let lambda = problem.tuning.lambda;
                let beta = match v_prev[i] {
                    Some(v) => lambda * v,
                    None => lambda.powi(tp as i32) * solvers[i].terminal_of(&estimates.states[i], &targets),
                };
                (targets, eta, beta)
            })
            .collect();
        let results: Vec<(Plan, f64)> = solvers
            .par_iter_mut()
            .enumerate()
            .map(|(i, solver)| {
                let (targets, eta, beta) = &data[i];
                let step = StepData {
                    x0: &states[i],
                    u_guess: &estimates.inputs[i],
                    own_estimate: &estimates.states[i],
                    targets,
                    eta: *eta,
                    beta: *beta,
                };
                let start = Instant::now();
                let plan = solver.solve(&step);
                (plan, start.elapsed().as_secs_f64())
            })
            .collect();

        let mut plans = Vec::with_capacity(n);
        for (i, (plan, _)) in results.iter().enumerate() {
            if plan.status.is_usable() {
                plans.push(plan.clone());
                continue;
            }
            let agent = problem.agents[i].name.clone();
            let cause = plan.status.describe();
            match settings.on_infeasible {
                OnInfeasible::Stop => {
                    run.outcome = Outcome::Infeasible { step: t, agent, cause };
                    return run;
                }
                OnInfeasible::Fallback => {
                    run.fallbacks.push(Fallback { step: t, agent, cause });
                    let terminal = solvers[i].terminal_of(&estimates.states[i], &data[i].0);
                    plans.push(estimates.shifted_plan(i, plan.status.clone(), terminal));
                }
            }
        }

        let mut inputs = Vec::with_capacity(n);
        let mut values = Vec::with_capacity(n);
        let mut next_states = Vec::with_capacity(n);
        for (i, plan) in plans.iter().enumerate() {
            let a = &problem.agents[i];
            let u0 = plan.u[..a.nu()].to_vec();
            let mut next = vec![0.0; a.nx()];
            a.model.step(&states[i], &u0, &a.params, &mut next);
            values.push(
                a.barriers
                    .iter()
                    .map(|b| {
                        let mut psi = vec![0.0; b.barrier.relative_degree() + 1];
                        b.barrier.psi(&states[i], &u0, &a.params, &b.params, &b.phi, &mut psi);
                        psi
                    })
                    .collect(),
            );
            inputs.push(u0);
            next_states.push(next);
        }
        let taus: Vec<Vec<f64>> = (0..n).map(|i| consensus_input(problem, i, t, &plans)).collect();
        for i in 0..n {
            estimates.update(problem, i, &next_states[i], &plans[i].u, &taus[i]);
            v_prev[i] = Some(plans[i].terminal);
        }
        states = next_states;
        run.states.push(states.clone());
        run.inputs.push(inputs);
        run.barrier_values.push(values);
        run.solve_times.push(results.iter().map(|r| r.1).collect());
        run.statuses.push(plans.iter().map(|p| p.status.clone()).collect());
        run.solves.push(results.iter().map(|r| r.0.solves).collect());
        run.etas.push(data.iter().map(|d| d.1).collect());
        run.dhcbf_margins.push(plans.iter().map(|p| p.dhcbf_margin).collect());
        run.compat_margins.push(plans.iter().map(|p| p.compat_margin).collect());
    }
    run
}

/// The position of `node` at step `t`, for metrics.
pub fn node_state(problem: &Problem, run: &Run, node: Node, t: usize) -> Vec<f64> {
    match node {
        Node::Agent(j) => run.states[t][j].clone(),
        Node::Leader(l) => problem.leaders[l].reference.at(t as f64 * problem.delta),
    }
}
