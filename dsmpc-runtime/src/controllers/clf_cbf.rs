//! CLF-CBF (Ames, Grizzle and Tabuada 2014, `docs/method.md#baselines`): one centralised one-step program over
//! all agents' inputs,
//!   min sum_i ||u_i||_R^2 (+ w sum_e s_e^2)
//!   s.t. v(y_ij(t+1)) <= lambda v(y_ij(t)) (+ s_e)  for every edge (CLF decrease),
//!        psi_m(x_i, u_i) >= 0 for every agent and barrier (DHCBF),  u in U,  x+ in X.
//!
//! The hard variant is the paper's; the relaxed one adds a slack s_e >= 0 per
//! edge costed `SLACK_WEIGHT` s_e^2 and is reported as its own row.
//! Departures from the source: the continuous-time CLF and CBF conditions
//! become their discrete-time forms with the same v, lambda and psi chain as
//! DSMPC; the coupling between u_i and u_j enters through y_ij(t+1) =
//! f(x_i, u_i) - f(x_j, u_j) - d_ij exactly as a rotated cone. When the program
//! is infeasible, fallback mode applies zero inputs (clipped to U).
//! Inter-agent avoidance barriers (fed by exchanged estimates) are a DSMPC
//! and MPC-DC feature; this controller leaves them out.

use super::policy::Policy;
use crate::estimate::leader_trajectory;
use crate::problem::{Node, Problem};
use crate::simulation::{node_state, Run, StepRecord, CENTRALISED};
use crate::solver::convex_iteration::ConvexIteration;
use crate::solver::program::{Block, BlockInput, ProgramSpec, StepInput, TerminalGroup};
use crate::solver::settings::RunSettings;
use std::time::Instant;

/// Weight of each CLF slack squared in the relaxed variant (as rho^2 in DSMPC).
pub const SLACK_WEIGHT: f64 = 1.0;

/// The program: every agent a block; leaders are targets in leader order.
pub fn one_step_program(problem: &Problem, slack: Option<f64>) -> ProgramSpec {
    let blocks = problem.agents.iter().map(Block::without_estimates).collect();
    let terminal = problem
        .edges
        .iter()
        .map(|e| TerminalGroup {
            block: e.to,
            edges: vec![(other(e.from), e.offset.clone())],
            slack,
        })
        .collect();
    ProgramSpec {
        tp: 1,
        blocks,
        cost_edges: Vec::new(),
        terminal,
    }
}

/// A graph node as the other end of a coupling term.
pub fn other(node: Node) -> crate::solver::program::Other {
    match node {
        Node::Agent(j) => crate::solver::program::Other::Block(j),
        Node::Leader(l) => crate::solver::program::Other::Target(l),
    }
}

/// The centralised one-step CLF-CBF program.
pub struct ClfCbf<'p> {
    problem: &'p Problem,
    settings: RunSettings,
    solver: ConvexIteration,
    /// The inputs applied last (the next guess).
    previous: Vec<Vec<f64>>,
}

impl<'p> ClfCbf<'p> {
    /// Sets up the program, its CLF rows hard or (`slack`) penalised.
    pub fn new(problem: &'p Problem, slack: Option<f64>, settings: &RunSettings) -> Self {
        ClfCbf {
            problem,
            settings: settings.clone(),
            solver: ConvexIteration::new(one_step_program(problem, slack), settings.iteration.clone()),
            previous: problem.agents.iter().map(|a| vec![0.0; a.nu()]).collect(),
        }
    }
}

impl Policy for ClfCbf<'_> {
    fn decide(&mut self, run: &mut Run) -> Option<StepRecord> {
        let (problem, settings, t) = (self.problem, &self.settings, run.steps());
        let lambda = problem.tuning.lambda;
        let round_start = Instant::now();
        let states = run.current().to_vec();
        let beta = problem
            .edges
            .iter()
            .map(|e| {
                let a = &problem.agents[e.to];
                let xj = node_state(problem, run, e.from, t);
                let y: Vec<f64> = (0..a.nx()).map(|k| states[e.to][k] - xj[k] - e.offset[k]).collect();
                lambda * a.lyapunov.value(&y, &a.lyapunov_params)
            })
            .collect();
        let input = StepInput {
            blocks: (states.iter().zip(&self.previous).zip(&problem.agents))
                .map(|((x, u), a)| BlockInput::at(x, u, vec![0.0; a.nu()]))
                .collect(),
            targets: (0..problem.leaders.len())
                .map(|l| leader_trajectory(problem, l, t, 1))
                .collect(),
            beta,
            reference_shift: Vec::new(),
        };
        let start = Instant::now();
        let solution = (self.solver).solve_by(&input, settings.compute_deadline.map(|d| round_start + d));
        let time = start.elapsed().as_secs_f64();
        let inputs = if solution.status.is_usable() {
            solution.u.clone()
        } else {
            if !run.failed(settings, t, CENTRALISED, &solution.status) {
                return None;
            }
            problem
                .agents
                .iter()
                .map(|a| (0..a.nu()).map(|k| 0.0_f64.clamp(a.u_min[k], a.u_max[k])).collect())
                .collect()
        };
        self.previous.clone_from(&inputs);
        Some(StepRecord::new(inputs, &[(solution, time)], Vec::new(), round_start))
    }
}
