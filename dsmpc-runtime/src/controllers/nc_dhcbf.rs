//! NC-DHCBF (Wang, Ames and Egerstedt 2017, `docs/method.md#baselines`; "NC-CBF" in Table 1): each
//! agent filters the nominal consensus input through a one-step program
//!   min ||u - u_nom||_R^2  s.t.  psi_m(x, u) >= 0,  u in U,  x+ in X,
//! with u_nom = sat_U(-K sum_j w_ij y_ij) from the neighbours' current states.
//!
//! Departures from the source: the continuous-time CBF-QP becomes the
//! discrete-time DHCBF condition of the same psi chain as DSMPC (as the paper
//! compares), solved by the same convex iteration since psi_m is nonlinear
//! in u; the next state is kept inside the state bounds. When the filter is
//! infeasible, fallback mode applies u_nom clipped to U.
//! Inter-agent avoidance barriers (fed by exchanged estimates) are a DSMPC
//! and MPC-DC feature; this controller leaves them out.

use super::policy::Policy;
use crate::estimate::consensus;
use crate::problem::Problem;
use crate::simulation::{neighbour_states, Run, StepRecord};
use crate::solver::convex_iteration::ConvexIteration;
use crate::solver::program::{Block, BlockInput, ProgramSpec, StepInput};
use crate::solver::settings::RunSettings;
use rayon::prelude::*;
use std::time::Instant;

/// NC-DHCBF's filters, one per agent.
pub struct NcDhcbf<'p> {
    problem: &'p Problem,
    settings: RunSettings,
    solvers: Vec<ConvexIteration>,
}

impl<'p> NcDhcbf<'p> {
    /// Sets up every agent's one-step program.
    pub fn new(problem: &'p Problem, settings: &RunSettings) -> Self {
        let solvers = (problem.agents.iter())
            .map(|a| {
                let spec = ProgramSpec {
                    tp: 1,
                    blocks: vec![Block::without_estimates(a)],
                    cost_edges: Vec::new(),
                    terminal: Vec::new(),
                };
                ConvexIteration::new(spec, settings.iteration.clone())
            })
            .collect();
        NcDhcbf {
            problem,
            settings: settings.clone(),
            solvers,
        }
    }
}

impl Policy for NcDhcbf<'_> {
    fn decide(&mut self, run: &mut Run) -> Option<StepRecord> {
        let (problem, settings, t) = (self.problem, &self.settings, run.steps());
        let round_start = Instant::now();
        let states = run.current().to_vec();
        let nominal: Vec<Vec<f64>> = (0..problem.agents.len())
            .map(|i| consensus(problem, i, &states[i], &neighbour_states(problem, run, i, t)))
            .collect();
        let due = settings.compute_deadline.map(|d| round_start + d);
        let results: Vec<_> = (self.solvers.par_iter_mut().enumerate())
            .map(|(i, solver)| {
                let input = StepInput {
                    blocks: vec![BlockInput::at(&states[i], &nominal[i], nominal[i].clone())],
                    ..StepInput::default()
                };
                let start = Instant::now();
                let solution = solver.solve_by(&input, due);
                (solution, start.elapsed().as_secs_f64())
            })
            .collect();
        let mut inputs = Vec::with_capacity(results.len());
        for (i, (solution, _)) in results.iter().enumerate() {
            if solution.status.is_usable() {
                inputs.push(solution.u[0].clone());
                continue;
            }
            if !run.failed(settings, t, &problem.agents[i].name, &solution.status) {
                return None;
            }
            inputs.push(nominal[i].clone());
        }
        Some(StepRecord::new(inputs, &results, Vec::new(), round_start))
    }
}
