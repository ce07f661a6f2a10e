//! Centralised MPC (`docs/method.md#centralised-mpc`): all agents in one program with the
//! true coupling, the reference optimum that DSMPC approximates.
//!
//!   min sum_i [sum_k sum_j ||x_i(k) - x_j(k) - d_ij||_Q^2 + ||u_i(k)||_R^2 + rho_i^2]
//!   s.t. dynamics, bounds, psi_m(x_i(k), u_i(k)) >= 0 (the DHCBF rows of
//!        `docs/method.md#dhcbf-rows`, as DSMPC), and for every agent the
//!        terminal set of DSMPC's DCLF (`docs/method.md#terminal-dclf`):
//!        sum_j v(x_i(Tp) - x_j(Tp) - d_ij) <= beta_i + rho_i,
//!
//! with the neighbours' predicted states as variables instead of estimates,
//! and no compatibility constraint. beta_i follows `docs/method.md#terminal-dclf` with the
//! terminal value the previous solution reached. The initial guess is the
//! previous solution shifted by one step, its last input repeated. When the
//! program fails, fallback mode applies that shifted plan.
//! Inter-agent avoidance barriers (fed by exchanged estimates) are a DSMPC
//! and MPC-DC feature; this controller leaves them out.

use super::policy::Policy;
use crate::controllers::clf_cbf::other;
use crate::estimate::leader_trajectory;
use crate::problem::Problem;
use crate::simulation::{Run, StepRecord, CENTRALISED};
use crate::solver::convex_iteration::ConvexIteration;
use crate::solver::program::{Block, BlockInput, CostEdge, ProgramSpec, StepInput, TerminalGroup};
use crate::solver::settings::RunSettings;
use std::time::Instant;

fn program(problem: &Problem) -> ProgramSpec {
    let blocks = problem.agents.iter().map(Block::without_estimates).collect();
    let cost_edges = problem
        .edges
        .iter()
        .map(|e| CostEdge {
            block: e.to,
            other: other(e.from),
            offset: e.offset.clone(),
        })
        .collect();
    let terminal = (0..problem.agents.len())
        .map(|i| TerminalGroup {
            block: i,
            edges: problem.in_edges(i).map(|e| (other(e.from), e.offset.clone())).collect(),
            slack: Some(1.0),
        })
        .collect();
    ProgramSpec {
        tp: problem.tuning.tp,
        blocks,
        cost_edges,
        terminal,
    }
}

/// u(1..Tp-1) followed by u(Tp-1) again.
fn shift(u: &[f64], nu: usize) -> Vec<f64> {
    let mut s = u[nu..].to_vec();
    s.extend_from_slice(&u[u.len() - nu..]);
    s
}

/// Centralised MPC: one program over every agent.
pub struct Centralized<'p> {
    problem: &'p Problem,
    settings: RunSettings,
    solver: ConvexIteration,
    /// The last plan shifted (the next guess).
    guess: Vec<Vec<f64>>,
    /// The terminal values the last solution reached.
    v_prev: Option<Vec<f64>>,
}

impl<'p> Centralized<'p> {
    /// Sets up the program over every agent.
    pub fn new(problem: &'p Problem, settings: &RunSettings) -> Self {
        let tp = problem.tuning.tp;
        Centralized {
            problem,
            settings: settings.clone(),
            solver: ConvexIteration::new(program(problem), settings.iteration.clone()),
            guess: problem.agents.iter().map(|a| vec![0.0; tp * a.nu()]).collect(),
            v_prev: None,
        }
    }
}

impl Policy for Centralized<'_> {
    fn decide(&mut self, run: &mut Run) -> Option<StepRecord> {
        let (problem, settings, t) = (self.problem, &self.settings, run.steps());
        let (tp, lambda) = (problem.tuning.tp, problem.tuning.lambda);
        let n = problem.agents.len();
        let round_start = Instant::now();
        let states = run.current().to_vec();
        let mut input = StepInput {
            blocks: (states.iter().zip(&self.guess))
                .map(|(x, g)| BlockInput::at(x, g, vec![0.0; g.len()]))
                .collect(),
            targets: (0..problem.leaders.len())
                .map(|l| leader_trajectory(problem, l, t, tp))
                .collect(),
            beta: vec![0.0; n],
            reference_shift: Vec::new(),
        };
        input.beta = match &self.v_prev {
            Some(v) => v.iter().map(|v| lambda * v).collect(),
            None => {
                let still: Vec<Vec<f64>> = states.iter().map(|x| x.repeat(tp + 1)).collect();
                (0..n)
                    .map(|g| lambda.powi(tp as i32) * self.solver.terminal_value(g, &still, &input))
                    .collect()
            }
        };
        let start = Instant::now();
        let solution = (self.solver).solve_by(&input, settings.compute_deadline.map(|d| round_start + d));
        let time = start.elapsed().as_secs_f64();
        let predicted_states = if solution.status.is_usable() {
            solution.x.clone()
        } else {
            Vec::new()
        };
        let plan = if solution.status.is_usable() {
            self.v_prev = Some(solution.terminal.clone());
            solution.u.clone()
        } else {
            if !run.failed(settings, t, CENTRALISED, &solution.status) {
                return None;
            }
            self.guess.clone()
        };
        let nu = |i: usize| problem.agents[i].nu();
        self.guess = (0..n).map(|i| shift(&plan[i], nu(i))).collect();
        let inputs = (0..n).map(|i| plan[i][..nu(i)].to_vec()).collect();
        let mut record = StepRecord::new(inputs, &[(solution, time)], Vec::new(), round_start);
        record.predicted_states = predicted_states;
        Some(record)
    }
}
