//! What a closed-loop run records, and the nominal plant: each agent's own
//! model stepped with the inputs its controller chose.

use crate::cancel::Cancel;
use crate::problem::{Node, Problem};
use crate::solver::settings::{OnInfeasible, RunSettings};
use crate::solver::solution::Solution;
use crate::solver::status::{Failure, SolveStatus};
use std::time::Instant;

/// The agent named in failures of a program over all agents.
pub const CENTRALISED: &str = "all (centralised)";

/// One recorded fallback.
#[derive(Clone, Debug, PartialEq)]
pub struct Fallback {
    /// The step at which the agent's program failed.
    pub step: usize,
    /// The agent (or [`CENTRALISED`]).
    pub agent: String,
    /// How its program ended.
    pub cause: SolveStatus,
    /// Whether the fallback plan's first input violated psi_m >= 0, h >= 0
    /// at the stage it decides or the state bounds, and the safest
    /// admissible input was applied instead (`fallback.rs`).
    pub filtered: bool,
}

impl std::fmt::Display for Fallback {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(f, "{}", self.cause)?;
        if self.filtered {
            f.write_str("; the shifted plan's input violates psi_m >= 0, h >= 0 at the stage it decides or the state bounds, applied the safest admissible input instead")?;
        }
        Ok(())
    }
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Every step applied.
    Completed,
    /// Agent `agent` (or "all" for a centralised program) could not solve at
    /// `step`; the run stopped before applying it.
    Infeasible {
        /// The step at which the program failed.
        step: usize,
        /// The agent whose program failed.
        agent: String,
        /// How its program ended.
        cause: SolveStatus,
    },
    /// Not started: the settings cannot keep a safety request the problem
    /// makes (`controllers/encounters.rs`, `refusal`).
    Refused {
        /// What cannot be kept, and what to change.
        reason: String,
    },
    /// Stopped on request ([`RunSettings::cancel`]) before step `step`:
    /// the records hold every step before it.
    Interrupted {
        /// The first step not taken.
        step: usize,
    },
}

/// Everything a run produced, indexed `[step][agent]` unless said otherwise.
#[derive(Clone, Debug)]
pub struct Run {
    /// x_i(t), t = 0..=steps (one more than inputs): what happened.
    pub states: Vec<Vec<Vec<f64>>>,
    /// x_i(t) as the controllers measured it, where that is not `states`
    /// (a simulated plant with noise, `world.rs`); empty otherwise.
    pub measured: Vec<Vec<Vec<f64>>>,
    /// u_i(t) applied, t = 0..steps.
    pub inputs: Vec<Vec<Vec<f64>>>,
    /// psi_0..=psi_m of every barrier of the agent at (x(t), u(t)): `[t][i][barrier]`.
    pub barrier_values: Vec<Vec<Vec<Vec<f64>>>>,
    /// Wall time (s) of each program solved at a step: one per agent for
    /// distributed controllers, one per step for centralised ones.
    pub solve_times: Vec<Vec<f64>>,
    /// Status of each program solved at a step (same indexing as `solve_times`).
    pub statuses: Vec<Vec<SolveStatus>>,
    /// Convex solves of each program.
    pub solves: Vec<Vec<usize>>,
    /// Clarabel's interior-point iterations of each program, over its solves.
    pub ipm_iterations: Vec<Vec<usize>>,
    /// The decay relaxation each program's plan needed (0: none).
    pub decay_relaxations: Vec<Vec<f64>>,
    /// eta_i(t) used by DSMPC (infinite: inactive; empty for other controllers).
    pub etas: Vec<Vec<f64>>,
    /// Smallest safety value (psi_m or h) of each agent's plan (0: active).
    pub safety_margins: Vec<Vec<f64>>,
    /// Smallest compatibility slack of each agent's plan (0: active).
    pub compat_margins: Vec<Vec<f64>>,
    /// Where the time of each step went.
    pub timings: Vec<Timing>,
    /// Every fallback applied, in order.
    pub fallbacks: Vec<Fallback>,
    /// (step, agent) of every plan that was solved but not adopted, the
    /// agent's plan of record applied instead (`controllers/commitments.rs`).
    pub deferrals: Vec<(usize, usize)>,
    /// (agent, other) the first time the other took one of the agent's
    /// encounter slots (`controllers/encounters.rs`).
    pub encounters: Vec<(usize, usize)>,
    /// (step, agent) where more agents were near than the agent has
    /// encounter slots (the rest were checked after its solve only).
    pub crowded: Vec<(usize, usize)>,
    /// Every deadlock detour begun: (step, agent index), in order.
    pub detours: Vec<(usize, usize)>,
    /// Each agent's predicted positions p(0..=Tp|t), flattened: what it
    /// planned at step t (empty for controllers without a horizon).
    pub predictions: Vec<Vec<Vec<f64>>>,
    /// How the run ended.
    pub outcome: Outcome,
}

/// What a controller decided at one step.
pub struct StepRecord {
    pub inputs: Vec<Vec<f64>>,
    pub solve_times: Vec<f64>,
    pub statuses: Vec<SolveStatus>,
    pub solves: Vec<usize>,
    pub ipm_iterations: Vec<usize>,
    pub decay_relaxations: Vec<f64>,
    pub etas: Vec<f64>,
    pub safety_margins: Vec<f64>,
    pub compat_margins: Vec<f64>,
    pub timing: Timing,
    /// Each agent's predicted states x(0..=Tp|t), flattened (empty: none).
    pub predicted_states: Vec<Vec<f64>>,
}

/// Where the time of one step went (s).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Timing {
    /// The whole round: every program, the inputs applied and the estimates built.
    pub round: f64,
    /// Inside the conic solver, summed over programs.
    pub solver: f64,
    /// Assembling the conic programs, summed over programs.
    pub assembly: f64,
    /// Every conic solve of the step.
    pub conic_solves: Vec<f64>,
}

impl StepRecord {
    /// The record of a step whose programs gave `solutions` (with their wall times).
    pub fn new(inputs: Vec<Vec<f64>>, solutions: &[(Solution, f64)], etas: Vec<f64>, round_start: Instant) -> Self {
        StepRecord {
            inputs,
            solve_times: solutions.iter().map(|s| s.1).collect(),
            statuses: solutions.iter().map(|s| s.0.status.clone()).collect(),
            solves: solutions.iter().map(|s| s.0.solves).collect(),
            ipm_iterations: solutions.iter().map(|s| s.0.ipm_iterations).collect(),
            decay_relaxations: solutions.iter().map(|s| s.0.decay_relaxation).collect(),
            etas,
            safety_margins: solutions
                .iter()
                .flat_map(|s| s.0.safety_margin.iter().copied())
                .collect(),
            compat_margins: solutions
                .iter()
                .flat_map(|s| s.0.compat_margin.iter().copied())
                .collect(),
            timing: Timing {
                round: round_start.elapsed().as_secs_f64(),
                solver: solutions.iter().map(|s| s.0.solver_seconds).sum(),
                assembly: solutions.iter().map(|s| s.0.assembly_seconds).sum(),
                conic_solves: solutions
                    .iter()
                    .flat_map(|s| s.0.solve_seconds.iter().copied())
                    .collect(),
            },
            predicted_states: Vec::new(),
        }
    }
}

impl StepRecord {
    /// The record of a partition's step, whose entries are its `local`
    /// agents' in that order, spread to one entry per agent: the others'
    /// are NaN (times, eta, margins), not solved, and none (predictions).
    pub fn spread(self, problem: &Problem, local: &[usize]) -> StepRecord {
        let n = problem.agents.len();
        if local.len() == n {
            return self;
        }
        fn place<T: Clone>(values: Vec<T>, local: &[usize], n: usize, absent: T) -> Vec<T> {
            let mut all = vec![absent; n];
            for (&i, v) in local.iter().zip(values) {
                all[i] = v;
            }
            all
        }
        StepRecord {
            inputs: self.inputs,
            solve_times: place(self.solve_times, local, n, f64::NAN),
            statuses: place(self.statuses, local, n, SolveStatus::Failed(Failure::NotSolved)),
            solves: place(self.solves, local, n, 0),
            ipm_iterations: place(self.ipm_iterations, local, n, 0),
            decay_relaxations: place(self.decay_relaxations, local, n, 0.0),
            etas: place(self.etas, local, n, f64::NAN),
            safety_margins: place(self.safety_margins, local, n, f64::NAN),
            compat_margins: place(self.compat_margins, local, n, f64::NAN),
            timing: self.timing,
            predicted_states: place(self.predicted_states, local, n, Vec::new()),
        }
    }
}

impl Run {
    /// An empty run at the initial states.
    pub fn start(problem: &Problem) -> Run {
        Run {
            states: vec![problem.agents.iter().map(|a| a.x0.clone()).collect()],
            measured: Vec::new(),
            inputs: Vec::new(),
            barrier_values: Vec::new(),
            solve_times: Vec::new(),
            statuses: Vec::new(),
            solves: Vec::new(),
            ipm_iterations: Vec::new(),
            decay_relaxations: Vec::new(),
            etas: Vec::new(),
            safety_margins: Vec::new(),
            compat_margins: Vec::new(),
            timings: Vec::new(),
            fallbacks: Vec::new(),
            deferrals: Vec::new(),
            encounters: Vec::new(),
            crowded: Vec::new(),
            detours: Vec::new(),
            predictions: Vec::new(),
            outcome: Outcome::Completed,
        }
    }

    /// The run refused with `reason`, if there is one.
    pub fn refused_if(mut self, reason: Option<String>) -> Run {
        if let Some(reason) = reason {
            self.outcome = Outcome::Refused { reason };
        }
        self
    }

    /// Whether the run was asked to stop before `step`; if so, records it
    /// as interrupted there.
    pub fn interrupted(&mut self, cancel: &Cancel, step: usize) -> bool {
        if !cancel.is_cancelled() {
            return false;
        }
        self.outcome = Outcome::Interrupted { step };
        true
    }

    /// Records a failed program of `agent` at `step`: stops the run (returns
    /// false) or, in fallback mode, records the fallback (returns true).
    pub fn failed(&mut self, settings: &RunSettings, step: usize, agent: &str, cause: &SolveStatus) -> bool {
        self.fail(settings, step, agent, cause, false)
    }

    /// [`Run::failed`], saying whether the fallback's first input was
    /// replaced by the safest admissible one.
    pub fn fail(
        &mut self,
        settings: &RunSettings,
        step: usize,
        agent: &str,
        cause: &SolveStatus,
        filtered: bool,
    ) -> bool {
        let (agent, cause) = (agent.to_string(), cause.clone());
        if settings.on_infeasible == OnInfeasible::Stop {
            self.outcome = Outcome::Infeasible { step, agent, cause };
            return false;
        }
        self.fallbacks.push(Fallback {
            step,
            agent,
            cause,
            filtered,
        });
        true
    }

    /// Leaves out the events of steps not recorded (a step decided whose
    /// next states never came): fallbacks, deferrals, detours and crowded
    /// slots at or after step [`Run::steps`].
    pub fn drop_unrecorded_events(&mut self) {
        let steps = self.steps();
        self.fallbacks.retain(|f| f.step < steps);
        self.deferrals.retain(|&(t, _)| t < steps);
        self.detours.retain(|&(t, _)| t < steps);
        self.crowded.retain(|&(t, _)| t < steps);
    }

    /// The run as it happened in a world whose states were `happened`
    /// (one per state recorded), where the recorded states are what the
    /// controllers measured: those move to [`Run::measured`], and psi is
    /// taken on what happened.
    pub fn in_world(mut self, problem: &Problem, happened: Vec<Vec<Vec<f64>>>) -> Run {
        debug_assert_eq!(happened.len(), self.states.len());
        self.measured = std::mem::replace(&mut self.states, happened);
        self.barrier_values = (self.states.iter().zip(&self.inputs))
            .map(|(x, u)| barrier_values(problem, x, u))
            .collect();
        self
    }

    /// Number of steps applied.
    pub fn steps(&self) -> usize {
        self.inputs.len()
    }

    /// How many pairs of agents met in an encounter slot (each pair once,
    /// whichever of the two took the other).
    pub fn encounter_pairs(&self) -> usize {
        let mut pairs: Vec<(usize, usize)> = (self.encounters.iter()).map(|&(i, j)| (i.min(j), i.max(j))).collect();
        pairs.sort_unstable();
        pairs.dedup();
        pairs.len()
    }

    /// The current states.
    pub fn current(&self) -> &[Vec<f64>] {
        &self.states[self.states.len() - 1]
    }

    /// Records a step: its decision `step` at the current states and the
    /// states `next` it led to (the plant's, or measured); psi of every
    /// barrier is taken at (x(t), u(t)). Returns the step's predicted
    /// states, of which the record keeps the positions only (a stepped
    /// controller keeps the plans themselves).
    pub fn record(&mut self, problem: &Problem, step: StepRecord, next: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        let values = barrier_values(problem, self.current(), &step.inputs);
        let predictions = (step.predicted_states.iter().zip(&problem.agents))
            .map(|(x, a)| {
                let position = a.position_indices();
                x.chunks(a.nx()).flat_map(|x| position.iter().map(|&k| x[k])).collect()
            })
            .collect();
        self.predictions.push(predictions);
        self.states.push(next);
        self.inputs.push(step.inputs);
        self.barrier_values.push(values);
        self.solve_times.push(step.solve_times);
        self.statuses.push(step.statuses);
        self.solves.push(step.solves);
        self.ipm_iterations.push(step.ipm_iterations);
        self.decay_relaxations.push(step.decay_relaxations);
        self.etas.push(step.etas);
        self.safety_margins.push(step.safety_margins);
        self.compat_margins.push(step.compat_margins);
        self.timings.push(step.timing);
        step.predicted_states
    }
}

/// psi_0..=psi_m of every barrier of every agent at (x(t), u(t)).
fn barrier_values(problem: &Problem, states: &[Vec<f64>], inputs: &[Vec<f64>]) -> Vec<Vec<Vec<f64>>> {
    let mut scratch = Vec::new();
    (problem.agents.iter().enumerate())
        .map(|(i, a)| {
            let position = a.position_indices();
            (a.barriers.iter())
                .map(|b| {
                    let mut psi = vec![0.0; b.barrier.relative_degree() + 1];
                    let neighbour = b.neighbour.map(|n| states[n.agent].as_slice());
                    let params = b.params_at(position, neighbour, &mut scratch);
                    b.barrier
                        .psi(&states[i], &inputs[i], &a.params, params, &b.phi, &mut psi);
                    psi
                })
                .collect()
        })
        .collect()
}

/// x(t+1) of every agent under its model's own step from `states` with
/// `inputs`: the nominal plant, the world as the controllers predict it.
pub fn nominal_next(problem: &Problem, states: &[Vec<f64>], inputs: &[Vec<f64>]) -> Vec<Vec<f64>> {
    (problem.agents.iter().enumerate())
        .map(|(i, a)| {
            let mut next = vec![0.0; a.nx()];
            a.model.step(&states[i], &inputs[i], &a.params, &mut next);
            next
        })
        .collect()
}

/// The state of a graph node at step t: an agent's recorded state, or a leader's reference.
pub fn node_state(problem: &Problem, run: &Run, node: Node, t: usize) -> Vec<f64> {
    node_state_at(problem, &run.states[t], node, t)
}

/// The state of a graph node at step t, given the agents' states then.
fn node_state_at(problem: &Problem, states: &[Vec<f64>], node: Node, t: usize) -> Vec<f64> {
    match node {
        Node::Agent(j) => states[j].clone(),
        Node::Leader(l) => problem.leaders[l].reference.at(t as f64 * problem.delta),
    }
}

/// The states of agent i's neighbours at step t, in edge order.
pub fn neighbour_states(problem: &Problem, run: &Run, i: usize, t: usize) -> Vec<Vec<f64>> {
    problem
        .in_edges(i)
        .map(|e| node_state(problem, run, e.from, t))
        .collect()
}
