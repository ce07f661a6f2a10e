//! A controller you step: the inputs of one step from the agents' states as
//! measured, for a robot, a simulator or a plant of one's own. A run of
//! dsmpc is this controller stepped with the nominal plant (every agent's
//! own model, `simulation::nominal_next`).
//!
//! Each step is decided from x(t) and recorded once the states it led to,
//! x(t+1), are known: the next step's measurement, or the nominal plant's.
//! So the record holds complete steps only, and what the controller
//! believed (its plans) beside what happened (the states measured).

use super::centralized::Centralized;
use super::clf_cbf::{ClfCbf, SLACK_WEIGHT};
use super::distributed::Distributed;
use super::encounters::refusal;
use super::exchange::Exchange;
use super::method::Method;
use super::nc_dhcbf::NcDhcbf;
use super::policy::Policy;
use crate::cancel::Cancel;
use crate::problem::Problem;
use crate::simulation::{nominal_next, Outcome, Run, StepRecord};
use crate::solver::program::SafetyForm;
use crate::solver::settings::RunSettings;
use crate::solver::status::SolveStatus;
use std::time::Instant;

/// Why a step was not taken. Nothing recorded before it is lost.
#[derive(Clone, Debug, PartialEq)]
pub enum StepError {
    /// `given` states for the controller's `expected` agents.
    Count {
        /// The agents the controller runs.
        expected: usize,
        /// The states given.
        given: usize,
    },
    /// Agent `agent`'s state cannot be used: `reason` says why.
    State {
        /// The agent's name.
        agent: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The run has stopped (a failure in stop mode, an interrupt, or
    /// refused at its start): how it ended.
    Stopped(Outcome),
}

impl std::fmt::Display for StepError {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self {
            StepError::Count { expected, given } => {
                write!(f, "{given} states given, for {expected} agents")
            }
            StepError::State { agent, reason } => write!(f, "agent `{agent}`: {reason}"),
            StepError::Stopped(Outcome::Refused { reason }) => write!(f, "refused: {reason}"),
            StepError::Stopped(Outcome::Infeasible { step, agent, cause }) => {
                write!(f, "stopped at step {step}: agent `{agent}`'s program: {cause}")
            }
            StepError::Stopped(Outcome::Interrupted { step }) => write!(f, "interrupted before step {step}"),
            StepError::Stopped(Outcome::Completed) => f.write_str("the run has stopped"),
        }
    }
}

impl std::error::Error for StepError {}

/// A method (DSMPC or a baseline) on a problem's agents, stepped with their
/// states: `step` takes x(t) and gives u(t), `advance` takes a step with
/// the nominal plant.
pub struct Controller<'p> {
    problem: &'p Problem,
    method: Method,
    policy: Box<dyn Policy + 'p>,
    /// Every step recorded (of agents not local: their states and inputs
    /// where heard, NaN elsewhere).
    run: Run,
    /// Asked, the run stops before its next step.
    cancel: Cancel,
    /// The agents it runs, in index order.
    local: Vec<usize>,
    /// The decision of the step taken last, waiting for the states it led to.
    pending: Option<StepRecord>,
    /// The local agents' inputs of that step, in `local` order.
    inputs: Vec<Vec<f64>>,
    /// The step decided last, recorded or not.
    decided: Option<usize>,
    /// Every agent's plan at that step once it is recorded (x(0..=Tp|t),
    /// empty: none; while it waits, `pending` holds them).
    plans: Vec<Vec<f64>>,
    /// The wall time of the last call to `step` (s).
    step_seconds: f64,
}

impl<'p> Controller<'p> {
    /// `method` on every agent of `problem`, from its initial states.
    pub fn new(problem: &'p Problem, method: Method, settings: &RunSettings) -> Self {
        let local = (0..problem.agents.len()).collect();
        Controller::with_policy(problem, (method, settings), local, policy(problem, method, settings))
    }

    /// The agents `local` (indices) of a distributed method, which hear the
    /// others through `exchange`: the controller on one robot's computer,
    /// or one process of a run over several.
    pub fn of_agents(
        problem: &'p Problem,
        method: Method,
        settings: &RunSettings,
        mut local: Vec<usize>,
        exchange: Box<dyn Exchange + Send + 'p>,
    ) -> Result<Self, String> {
        let safety = method.distributed_safety().ok_or_else(|| {
            format!(
                "{} runs every agent in one place: only dsmpc and mpc-dc run on a part of them",
                method.name()
            )
        })?;
        local.sort_unstable();
        local.dedup();
        if let Some(i) = local.iter().find(|&&i| i >= problem.agents.len()) {
            return Err(format!(
                "agent index {i}: the problem has {} agents",
                problem.agents.len()
            ));
        }
        let policy = Distributed::partition(problem, safety, settings, local.clone(), exchange);
        Ok(Controller::with_policy(
            problem,
            (method, settings),
            local,
            Box::new(policy),
        ))
    }

    fn with_policy(
        problem: &'p Problem,
        (method, settings): (Method, &RunSettings),
        local: Vec<usize>,
        policy: Box<dyn Policy + 'p>,
    ) -> Self {
        // Only the distributed methods keep encounters (the others have no
        // avoidance between agents, `docs/method.md#baselines`).
        let refusal = method.distributed_safety().and_then(|_| refusal(problem, settings));
        Controller {
            problem,
            method,
            policy,
            run: Run::start(problem).refused_if(refusal),
            cancel: settings.cancel.clone(),
            inputs: Vec::with_capacity(local.len()),
            local,
            pending: None,
            decided: None,
            plans: Vec::new(),
            step_seconds: 0.0,
        }
    }

    /// The method it runs.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The agents it runs, in index order.
    pub fn local(&self) -> &[usize] {
        &self.local
    }

    /// The records of every step whose next states are known (and the
    /// events of the step decided last: [`Run::drop_unrecorded_events`]
    /// leaves them out).
    pub fn run(&self) -> &Run {
        &self.run
    }

    /// The steps decided so far (the last one perhaps not yet recorded).
    pub fn steps(&self) -> usize {
        self.run().steps() + usize::from(self.pending.is_some())
    }

    /// Step t: the inputs u(t) of the local agents (in [`Controller::local`]
    /// order) from their states x(t) as measured, in the same order. From
    /// t = 1 on these are also the states step t-1 led to, and go into its
    /// record. The first step's estimates of the others are built from the
    /// problem's initial states, so those should be the first measurement.
    pub fn step(&mut self, states: &[Vec<f64>]) -> Result<&[Vec<f64>], StepError> {
        let start = Instant::now();
        self.check(states)?;
        let measured = self.all_states(states);
        match self.pending.take() {
            Some(decided) => self.complete(decided, measured),
            None if self.run.steps() == 0 => {
                let x0 = &mut self.run.states[0];
                for &i in &self.local {
                    x0[i].clone_from(&measured[i]);
                }
            }
            None => {}
        }
        let decided = self.decide();
        self.step_seconds = start.elapsed().as_secs_f64();
        decided?;
        Ok(&self.inputs)
    }

    /// The states the step decided last led to, as measured: records that
    /// step without deciding another (the end of a run in a world).
    pub fn finish(&mut self, states: &[Vec<f64>]) -> Result<(), StepError> {
        self.check(states)?;
        let measured = self.all_states(states);
        if let Some(decided) = self.pending.take() {
            self.complete(decided, measured);
        }
        Ok(())
    }

    /// The wall time of the last call to [`Controller::step`] (s): what a
    /// step costs the computer it runs on, the previous step's record and
    /// the exchange included.
    pub fn step_seconds(&self) -> f64 {
        self.step_seconds
    }

    /// One step with the nominal plant: the step decided (or a new one from
    /// the last states recorded) applied to every agent's own model, and
    /// recorded. False once the run has stopped.
    pub fn advance(&mut self) -> bool {
        if self.pending.is_none() && self.decide().is_err() {
            return false;
        }
        let Some(decided) = self.pending.take() else {
            return false;
        };
        let next = nominal_next(self.problem, self.run.current(), &decided.inputs);
        self.complete(decided, next);
        true
    }

    /// Each local agent's status at the step decided last: how its program
    /// ended (for a centralised method, the one program's), or `None` before
    /// the first step.
    pub fn statuses(&self) -> Vec<Option<&SolveStatus>> {
        let statuses = match (&self.pending, self.decided) {
            (Some(decided), _) => &decided.statuses[..],
            (None, Some(t)) => &self.run.statuses[t][..],
            (None, None) => return vec![None; self.local.len()],
        };
        (self.local.iter())
            .map(|&i| statuses.get(i).or(statuses.first()))
            .collect()
    }

    /// Each local agent's plan at the step decided last, x(0..=Tp|t)
    /// flattened (empty for a method without a horizon, or before the first
    /// step).
    pub fn plans(&self) -> Vec<&[f64]> {
        let plans = self.pending.as_ref().map_or(&self.plans, |d| &d.predicted_states);
        (self.local.iter())
            .map(|&i| plans.get(i).map_or(&[][..], Vec::as_slice))
            .collect()
    }

    /// Whether each local agent fell back at the step decided last (applied
    /// its plan of record, or a shifted or safe input, instead of a solution).
    pub fn fell_back(&self) -> Vec<bool> {
        let fell = |t: usize, name: &str| {
            (self.run.fallbacks.iter().rev())
                .take_while(|f| f.step >= t)
                .any(|f| f.step == t && (f.agent == name || f.agent == crate::simulation::CENTRALISED))
        };
        (self.local.iter())
            .map(|&i| self.decided.is_some_and(|t| fell(t, &self.problem.agents[i].name)))
            .collect()
    }

    /// Ends: the records of every complete step (a step decided whose next
    /// states never came is not among them, nor are its events) and what
    /// the exchange logged.
    pub fn close(mut self) -> (Run, Vec<String>) {
        let log = self.policy.close();
        self.run.drop_unrecorded_events();
        (self.run, log)
    }

    /// The states given are one per local agent, each of its model's size
    /// and finite.
    fn check(&self, states: &[Vec<f64>]) -> Result<(), StepError> {
        if states.len() != self.local.len() {
            let (expected, given) = (self.local.len(), states.len());
            return Err(StepError::Count { expected, given });
        }
        for (&i, x) in self.local.iter().zip(states) {
            let a = &self.problem.agents[i];
            let reason = if x.len() != a.nx() {
                format!("a state of {} values, its model has {}", x.len(), a.nx())
            } else if let Some(k) = x.iter().position(|v| !v.is_finite()) {
                format!("state `{}` is {}", a.model.state_names()[k], x[k])
            } else {
                continue;
            };
            return Err(StepError::State {
                agent: a.name.clone(),
                reason,
            });
        }
        Ok(())
    }

    /// Every agent's state: the local agents' from `states`, NaN for the
    /// others until heard.
    fn all_states(&self, states: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let mut all: Vec<Vec<f64>> = (self.problem.agents.iter()).map(|a| vec![f64::NAN; a.nx()]).collect();
        for (&i, x) in self.local.iter().zip(states) {
            all[i].clone_from(x);
        }
        all
    }

    /// Decides the next step from the last states recorded.
    fn decide(&mut self) -> Result<(), StepError> {
        let run = &mut self.run;
        let going = run.outcome == Outcome::Completed && !run.interrupted(&self.cancel, run.steps());
        let decided = going.then(|| self.policy.decide(run)).flatten();
        let decided = decided.ok_or_else(|| StepError::Stopped(self.run.outcome.clone()))?;
        self.inputs.clear();
        self.inputs
            .extend(self.local.iter().map(|&i| decided.inputs[i].clone()));
        self.decided = Some(self.run.steps());
        self.pending = Some(decided);
        Ok(())
    }

    /// Records the step `decided` with the states `next` it led to.
    fn complete(&mut self, decided: StepRecord, next: Vec<Vec<f64>>) {
        self.plans = self.run.record(self.problem, decided, next);
        self.policy.conclude(&mut self.run);
    }
}

/// How `method` decides the steps of every agent of `problem`.
fn policy<'p>(problem: &'p Problem, method: Method, settings: &RunSettings) -> Box<dyn Policy + 'p> {
    match method {
        Method::Dsmpc => Box::new(Distributed::new(problem, SafetyForm::Dhcbf, settings)),
        Method::MpcDc => Box::new(Distributed::new(problem, SafetyForm::Distance, settings)),
        Method::NcDhcbf => Box::new(NcDhcbf::new(problem, settings)),
        Method::ClfCbf => Box::new(ClfCbf::new(problem, None, settings)),
        Method::ClfCbfRelaxed => Box::new(ClfCbf::new(problem, Some(SLACK_WEIGHT), settings)),
        Method::Centralized => Box::new(Centralized::new(problem, settings)),
    }
}
