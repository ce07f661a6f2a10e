//! DSMPC (`docs/method.md#algorithm`) and MPC-DC: the distributed receding horizon in
//! synchronous rounds.
//!
//! At step t every agent solves its own program (`docs/method.md#subproblem`) from the
//! estimates shared at the end of step t-1 (Jacobi style, in parallel with
//! rayon: agents share nothing while solving, so results do not depend on
//! the thread count). Then each applies u*(0|t) to the true model and builds
//! its new estimate (`estimate.rs`).
//!
//! MPC-DC (Ravanshadi et al. 2023, `docs/method.md#baselines`) is the same loop with the
//! same estimates, cost and terminal constraint, but safety as distance
//! constraints h(x(k)) >= 0 on the predicted states k = 1..Tp instead of the
//! DHCBF rows. Departure from the source: its compatibility cones are kept
//! (the same estimate machinery as DSMPC), so the two differ only in safety.

use super::commitments::{keeps_clear, Record};
use super::detour::{self, Detour};
use super::encounters;
use super::exchange::{AllLocal, EstimateReport, Exchange, PlanReport};
use super::integral;
use super::policy::Policy;
use crate::estimate::leader_trajectory;
use crate::estimate::{consensus, Estimates};
use crate::problem::{Agent, Node, Problem};
use crate::proximity::{Bounds, Grid};
use crate::simulation::{Run, StepRecord};
use crate::solver::convex_iteration::ConvexIteration;
use crate::solver::fallback::{safest_input, stage_zero};
use crate::solver::lqr;
use crate::solver::program::compatibility::compatibility_bound;
use crate::solver::program::{Block, BlockInput, CostEdge, Other, ProgramSpec, SafetyForm, StepInput, TerminalGroup};
use crate::solver::reach::{self, Reach};
#[cfg(feature = "fault-injection")]
use crate::solver::settings::FaultKind;
use crate::solver::settings::{InitialEstimate, OnInfeasible, RunSettings, TerminalCost};
use crate::solver::solution::Solution;
#[cfg(feature = "fault-injection")]
use crate::solver::status::{Failure, Group, SolveStatus};
use rayon::prelude::*;
use std::collections::VecDeque;
use std::time::Instant;

/// Weight of rho^2 in the terminal cost (`docs/method.md#cost`).
const RHO_WEIGHT: f64 = 1.0;

/// Agent i's program: its neighbours are targets 0.. in edge order.
pub fn agent_program(problem: &Problem, i: usize, safety: SafetyForm, terminal: TerminalCost) -> ProgramSpec {
    let edges: Vec<(Other, Vec<f64>)> = problem
        .in_edges(i)
        .enumerate()
        .map(|(t, e)| (Other::Target(t), e.offset.clone()))
        .collect();
    let agent = &problem.agents[i];
    let terminal_weight = match terminal {
        TerminalCost::Formation => None,
        TerminalCost::Lqr => lqr::terminal_weight(agent, &first_place(problem, i), edges.len()),
    };
    ProgramSpec {
        tp: problem.tuning.tp,
        blocks: vec![Block {
            agent: agent.clone(),
            safety,
            compatibility: true,
            terminal_weight,
        }],
        cost_edges: edges
            .iter()
            .map(|(o, d)| CostEdge {
                block: 0,
                other: *o,
                offset: d.clone(),
            })
            .collect(),
        terminal: vec![TerminalGroup {
            block: 0,
            edges,
            slack: Some(RHO_WEIGHT),
        }],
    }
}

/// Agent i's place at the start: the mean over its in-edges of the
/// neighbour's state at step 0 plus the edge's offset (its x(0) without edges).
fn first_place(problem: &Problem, i: usize) -> Vec<f64> {
    let nx = problem.agents[i].nx();
    let mut place = vec![0.0; nx];
    let mut count = 0.0;
    for e in problem.in_edges(i) {
        let from = match e.from {
            Node::Agent(j) => problem.agents[j].x0.clone(),
            Node::Leader(l) => problem.leaders[l].reference.at(0.0),
        };
        for (p, (x, d)) in place.iter_mut().zip(from.iter().zip(&e.offset)) {
            *p += x + d;
        }
        count += 1.0;
    }
    match count > 0.0 {
        true => place.iter().map(|p| p / count).collect(),
        false => problem.agents[i].x0.clone(),
    }
}

/// How many rounds old agent j's estimate is as the others receive it:
/// `delay` rounds (or the oldest kept), plus its age then (stale when a
/// report did not arrive); and the set it is in.
fn age_of(history: &VecDeque<Estimates>, delay: usize, j: usize) -> (usize, &Estimates) {
    let kept = delay.min(history.len() - 1);
    (kept + history[kept].ages[j], &history[kept])
}

/// Agent j's estimate as the others receive it, advanced by its age (its
/// last state held at the end).
fn delayed(history: &VecDeque<Estimates>, delay: usize, j: usize, nx: usize) -> Vec<f64> {
    let (age, estimates) = age_of(history, delay, j);
    let x = &estimates.states[j];
    let len = x.len() / nx;
    (0..len)
        .flat_map(|k| {
            let src = (k + age).min(len - 1);
            x[src * nx..(src + 1) * nx].iter().copied()
        })
        .collect()
}

/// The trajectories agent i receives at step t: its in-edges' estimates in
/// edge order, then those of the agents it only avoids (its target slots).
fn received(problem: &Problem, history: &VecDeque<Estimates>, delay: usize, i: usize, t: usize) -> Vec<Vec<f64>> {
    let mut targets: Vec<Vec<f64>> = (problem.in_edges(i))
        .map(|e| match e.from {
            Node::Agent(j) => delayed(history, delay, j, problem.agents[j].nx()),
            Node::Leader(l) => leader_trajectory(problem, l, t, problem.tuning.tp),
        })
        .collect();
    let in_degree = targets.len();
    targets.extend(
        problem.agents[i]
            .avoided_only(in_degree)
            .into_iter()
            .map(|j| delayed(history, delay, j, problem.agents[j].nx())),
    );
    targets
}

/// A replacement for the fallback input `u` if it violates psi_m >= 0 at x,
/// h >= 0 at the stage it decides (the guards for other agents) or the
/// state bounds (`fallback.rs`): after several fallbacks in a row the shifted plan has run out of inputs
/// that were checked against the DHCBF (the appended consensus inputs were
/// not), so the input must be filtered to keep the safe set invariant.
fn safe_first_input(a: &Agent, x: &[f64], u: &[f64], input: &StepInput, tp: usize) -> Option<Vec<f64>> {
    let (targets, reaches) = (&input.targets, &input.blocks[0].reaches);
    if stage_zero(a, x, u, targets, reaches, tp).is_safe() {
        return None;
    }
    Some(safest_input(a, x, targets, reaches, tp, Some(u)).0)
}

/// Agent j's commitment if heard in the last round and on time.
fn heard(commitments: &[(Vec<f64>, bool)], delay: usize, j: usize) -> Option<&[f64]> {
    match &commitments[j] {
        (c, true) if delay == 0 => Some(c),
        _ => None,
    }
}

/// The commitments agent i keeps its distance from (`program/commitment.rs`):
/// one per avoidance barrier, its neighbour's if heard (empty otherwise:
/// the neighbour's reach guards it, `program/guard.rs`), then its encounter
/// slots, filled from `grid` (`encounters.rs`). Returns the agents in the
/// slots and how many more were near.
fn heard_commitments(
    problem: &Problem,
    i: usize,
    (commitments, grid, lookouts): (&[(Vec<f64>, bool)], &Grid, &[f64]),
    delay: usize,
    out: &mut Vec<Vec<f64>>,
) -> (Vec<usize>, usize) {
    let a = &problem.agents[i];
    let avoided = a.barriers.iter().filter_map(|b| b.neighbour);
    out.clear();
    out.extend(avoided.map(|n| heard(commitments, delay, n.agent).map_or(Vec::new(), <[f64]>::to_vec)));
    let neighbours = out.len();
    let slots = a.encounters.as_ref().map_or(0, |e| e.slots);
    out.resize_with(neighbours + slots, Vec::new);
    match heard(commitments, delay, i) {
        Some(own) if slots > 0 => {
            encounters::fill(problem, i, (own, lookouts), commitments, grid, &mut out[neighbours..])
        }
        _ => {
            out[neighbours..].iter_mut().for_each(Vec::clear);
            (Vec::new(), 0)
        }
    }
}

/// The reaches of agent i's neighbours at its guards (`program/guard.rs`), from
/// the states their estimates were rolled out from, `age` rounds ago.
fn neighbour_reaches(problem: &Problem, history: &VecDeque<Estimates>, delay: usize, i: usize) -> Vec<Reach> {
    problem.agents[i]
        .barriers
        .iter()
        .filter_map(|b| b.neighbour.map(|n| (b, n)))
        .map(|(b, n)| {
            let other = &problem.agents[n.agent];
            let (age, estimates) = age_of(history, delay, n.agent);
            let start = &estimates.states[n.agent][..other.nx()];
            reach::of_neighbour(b, other, start, age)
        })
        .collect()
}

/// Agent i's step input of the first round (the others' initial estimates,
/// leaders on their references), with no compatibility bound and a loose
/// terminal bound: one agent's step measured on its own, without a round
/// around it.
pub fn isolated_input(problem: &Problem, i: usize) -> StepInput {
    let history = VecDeque::from([Estimates::initial(problem, InitialEstimate::default())]);
    let (a, initial) = (&problem.agents[i], &history[0]);
    StepInput {
        blocks: vec![BlockInput {
            estimate: initial.states[i].clone(),
            reaches: neighbour_reaches(problem, &history, 0, i),
            ..BlockInput::at(&a.x0, &initial.inputs[i], vec![0.0; problem.tuning.tp * a.nu()])
        }],
        targets: received(problem, &history, 0, i, 0),
        beta: vec![1e3],
        reference_shift: Vec::new(),
    }
}

/// The terminal value v of the agent's own estimate x^a(Tp) against its
/// neighbours' (the DCLF bound's start, and a fallback's terminal value).
fn terminal_of_estimate(solver: &ConvexIteration, input: &StepInput) -> f64 {
    solver.terminal_value(0, std::slice::from_ref(&input.blocks[0].estimate), input)
}

/// Agent `i`'s solve at step t, starting no convex solve after `due`.
#[cfg(not(feature = "fault-injection"))]
fn solve(
    _: &RunSettings,
    _: (usize, usize),
    solver: &mut ConvexIteration,
    (input, due): (&StepInput, Option<Instant>),
    out: &mut Solution,
) {
    solver.solve_within(input, due, out)
}

/// Agent `i`'s solve at step t, starting no convex solve after `due`,
/// with the fault injected there, if any.
#[cfg(feature = "fault-injection")]
fn solve(
    settings: &RunSettings,
    (t, i): (usize, usize),
    solver: &mut ConvexIteration,
    (input, due): (&StepInput, Option<Instant>),
    out: &mut Solution,
) {
    let fault = settings
        .faults
        .iter()
        .find(|f| f.step == t && f.agent == i)
        .map(|f| f.kind);
    match fault {
        None => solver.solve_within(input, due, out),
        Some(FaultKind::IterationLimit) => {
            let group = Group::Safety(solver.spec().blocks[0].safety);
            *out = solver.failure(input, SolveStatus::IterationLimit { group, by: f64::NAN })
        }
        Some(FaultKind::NanEstimate) => {
            let mut corrupted = input.clone();
            if let Some(first) = corrupted.targets.first_mut() {
                first.iter_mut().for_each(|v| *v = f64::NAN);
            }
            solver.solve_within(&corrupted, due, out)
        }
        Some(FaultKind::MissingEstimate) => *out = solver.failure(input, SolveStatus::Failed(Failure::NoEstimate)),
    }
}

/// The distributed loop, one synchronous round at a time, over the agents
/// it runs (all of them unless made with [`Distributed::partition`]).
pub struct Distributed<'p> {
    problem: &'p Problem,
    settings: RunSettings,
    /// The agents this loop runs, in index order.
    local: Vec<usize>,
    /// How they hear the others.
    exchange: Box<dyn Exchange + Send + 'p>,
    /// One per local agent.
    solvers: Vec<ConvexIteration>,
    /// Each local agent's step input, overwritten in place every step.
    inputs: Vec<StepInput>,
    /// Each local agent's last solution and its wall time, overwritten in place.
    results: Vec<(Solution, f64)>,
    /// Every agent's estimate as last heard (the local agents' own).
    estimates: Estimates,
    /// The last estimate sets, newest first, for delayed communication.
    history: VecDeque<Estimates>,
    v_prev: Vec<Option<f64>>,
    /// Each agent's deadlock detour, while one lasts.
    detours: Vec<Option<Detour>>,
    /// Each agent's integral action on its reference (`integral.rs`; empty
    /// where its plant declares no disturbance).
    integrals: Vec<Vec<f64>>,
    /// Each local agent's plan of record (`commitments.rs`), when its model
    /// declares a backup and the settings ask for one.
    records: Vec<Option<Record>>,
    /// Every agent's commitment as last heard (positions from the current
    /// state on; empty: none), and whether it was heard in the last round.
    commitments: Vec<(Vec<f64>, bool)>,
    /// Every agent's encounter lookout (`encounters.rs`).
    lookouts: Vec<f64>,
    /// The local agents' plans and consensus inputs of the round decided,
    /// until it is concluded.
    decided: Option<(Vec<Plan>, Vec<Vec<f64>>)>,
}

impl Policy for Distributed<'_> {
    fn decide(&mut self, run: &mut Run) -> Option<StepRecord> {
        self.decide_round(run)
    }

    fn conclude(&mut self, run: &mut Run) {
        self.conclude_round(run)
    }

    fn close(&mut self) -> Vec<String> {
        self.exchange.close()
    }
}

impl<'p> Distributed<'p> {
    /// Sets up every agent's program (once) at the initial states.
    pub fn new(problem: &'p Problem, safety: SafetyForm, settings: &RunSettings) -> Self {
        let all = (0..problem.agents.len()).collect();
        Distributed::partition(problem, safety, settings, all, Box::new(AllLocal))
    }

    /// The loop of the agents `local` (indices, in increasing order), which
    /// hear the others through `exchange`.
    pub fn partition(
        problem: &'p Problem,
        safety: SafetyForm,
        settings: &RunSettings,
        local: Vec<usize>,
        exchange: Box<dyn Exchange + Send + 'p>,
    ) -> Self {
        let solvers = (local.iter())
            .map(|&i| {
                ConvexIteration::new(
                    agent_program(problem, i, safety, settings.iteration.terminal_cost),
                    settings.iteration.clone(),
                )
            })
            .collect();
        let initial = Estimates::initial(problem, settings.initial_estimate);
        let (steps, tp) = (settings.iteration.backup_steps, problem.tuning.tp);
        // Before the first plan every agent's record is its backup from x(0),
        // which every process can compute alike.
        let initial_records: Vec<Option<Record>> = (problem.agents.iter())
            .map(|a| (steps > 0 && a.has_backup()).then(|| Record::backup_from(a, &a.x0, steps, tp)))
            .collect();
        let commitments = (problem.agents.iter().zip(&initial_records))
            .map(|(a, r)| (r.as_ref().map_or(Vec::new(), |r| r.positions(a)), r.is_some()))
            .collect();
        let records = local.iter().map(|&i| initial_records[i].clone()).collect();
        let mut settings = settings.clone();
        // Detours are DSMPC's; MPC-DC stays the paper's baseline.
        settings.deadlock_resolution &= safety == SafetyForm::Dhcbf;
        Distributed {
            problem,
            settings,
            results: vec![(Solution::default(), 0.0); local.len()],
            inputs: vec![StepInput::default(); local.len()],
            local,
            exchange,
            solvers,
            estimates: initial.clone(),
            history: VecDeque::from([initial]),
            v_prev: vec![None; problem.agents.len()],
            detours: vec![None; problem.agents.len()],
            integrals: vec![Vec::new(); problem.agents.len()],
            records,
            commitments,
            lookouts: (problem.agents.iter()).map(|a| encounters::lookout(a, tp)).collect(),
            decided: None,
        }
    }

    /// The first half of a round: every local agent solves and decides
    /// u*(0|t); `conclude` shares its new estimate once x(t+1) is known.
    fn decide_round(&mut self, run: &mut Run) -> Option<StepRecord> {
        let t = run.steps();
        let round_start = Instant::now();
        let states = run.current().to_vec();
        if self.settings.deadlock_resolution {
            self.update_detours(t, run);
        }
        for &i in &self.local {
            if integral::applies(&self.problem.agents[i]) && self.detours[i].is_none() {
                integral::integrate(self.problem, run, i, t, &mut self.integrals[i]);
            }
        }
        let mut inputs = std::mem::take(&mut self.inputs);
        let met = self.step_inputs(t, &states, &mut inputs);
        record_encounters(run, t, &self.local, met);
        let due = self.settings.compute_deadline.map(|d| round_start + d);
        self.solve_all(t, &inputs, due);
        let planned = self.plans(t, &states, &inputs, run);
        let etas = inputs.iter().map(|x| x.blocks[0].eta).collect();
        self.inputs = inputs;
        let (plans, remote) = planned?;
        let taus = self.consensus_inputs(t, &plans, &remote);
        let problem = self.problem;
        let mut inputs_now: Vec<Vec<f64>> = (problem.agents.iter()).map(|a| vec![f64::NAN; a.nu()]).collect();
        for (&i, p) in self.local.iter().zip(&plans) {
            inputs_now[i] = p.inputs[..problem.agents[i].nu()].to_vec();
        }
        let mut record = StepRecord::new(inputs_now, &self.results, etas, round_start);
        record.predicted_states = plans.iter().map(|p| p.states.clone()).collect();
        self.decided = Some((plans, taus));
        Some(record.spread(problem, &self.local))
    }

    /// The second half of the round decided last, its x(t+1) recorded: the
    /// records shifted, the new estimates built and shared.
    fn conclude_round(&mut self, run: &mut Run) {
        let Some((plans, taus)) = self.decided.take() else {
            return;
        };
        let (problem, t) = (self.problem, run.steps() - 1);
        let next = run.current().to_vec();
        self.shift_records();
        let applied: Vec<&[f64]> = plans.iter().map(|p| p.inputs.as_slice()).collect();
        self.estimates.update(problem, &self.local, &next, &applied, &taus);
        self.hear_estimates(t, run);
        self.history.push_front(self.estimates.clone());
        self.history.truncate(self.settings.estimate_delay + 1);
        for (&i, plan) in self.local.iter().zip(&plans) {
            self.v_prev[i] = Some(plan.terminal);
        }
    }

    /// Shares the local agents' new estimates and takes in the others'
    /// (their states and applied inputs go into the record).
    fn hear_estimates(&mut self, t: usize, run: &mut Run) {
        if self.local.len() == self.problem.agents.len() {
            // No other agent to tell or to hear: no copies of every estimate.
            return;
        }
        let reports: Vec<EstimateReport> = (self.local.iter())
            .map(|&i| EstimateReport {
                agent: i,
                states: self.estimates.states[i].clone(),
                inputs: self.estimates.inputs[i].clone(),
                applied: run.inputs[t][i].clone(),
                commitment: self.commitments[i].0.clone(),
            })
            .collect();
        // Every other agent's estimate ages a round unless its report comes.
        for (j, age) in self.estimates.ages.iter_mut().enumerate() {
            let local = self.local.binary_search(&j).is_ok();
            *age = if local { 0 } else { *age + 1 };
            self.commitments[j].1 &= local;
        }
        for r in self.exchange.estimates(t, &reports) {
            let nx = self.problem.agents[r.agent].nx();
            run.states[t + 1][r.agent].copy_from_slice(&r.states[..nx]);
            run.inputs[t][r.agent] = r.applied;
            self.estimates.states[r.agent] = r.states;
            self.estimates.inputs[r.agent] = r.inputs;
            self.estimates.ages[r.agent] = 0;
            self.commitments[r.agent] = (r.commitment.clone(), !r.commitment.is_empty());
        }
    }

    /// Ends the detours that are over and begins one for every local agent
    /// that has just stalled; the DCLF bound of an agent whose reference
    /// moved restarts from it.
    fn update_detours(&mut self, t: usize, run: &mut Run) {
        for &i in &self.local {
            let over = self.detours[i].as_ref().is_some_and(|d| t >= d.until);
            if over {
                self.detours[i] = None;
                self.v_prev[i] = None;
            }
            if self.detours[i].is_none() && !over {
                if let Some(shift) = detour::start(self.problem, run, i, t) {
                    self.detours[i] = Some(Detour {
                        shift,
                        until: t + detour::DETOUR_STEPS,
                    });
                    self.v_prev[i] = None;
                    run.detours.push((t, i));
                }
            }
        }
    }

    /// Every local agent's step input at step t, from the estimates
    /// received (in parallel), written over the last step's; returns the
    /// agents in each one's encounter slots and how many more were near.
    fn step_inputs(&self, t: usize, states: &[Vec<f64>], inputs: &mut [StepInput]) -> Vec<(Vec<usize>, usize)> {
        let (problem, delay) = (self.problem, self.settings.estimate_delay);
        let (tp, lambda) = (problem.tuning.tp, problem.tuning.lambda);
        let (estimates, history, detours, v_prev) = (&self.estimates, &self.history, &self.detours, &self.v_prev);
        let integrals = &self.integrals;
        let commitments = &self.commitments;
        let grid = Grid::new(encounters::boxes(problem, commitments), smallest_distance(problem));
        let (grid, lookouts) = (&grid, &self.lookouts[..]);
        (self.local.par_iter().zip(&self.solvers).zip(inputs))
            .map(|((&i, solver), input)| {
                let targets = received(problem, history, delay, i, t);
                let eta = compatibility_bound(problem, i, &states[i], &estimates.states[i], &targets);
                input.reference_shift.clear();
                input.reference_shift.extend_from_slice(&integrals[i]);
                if let Some(d) = &detours[i] {
                    input.reference_shift.resize(d.shift.len(), 0.0);
                    input
                        .reference_shift
                        .iter_mut()
                        .zip(&d.shift)
                        .for_each(|(s, d)| *s += d);
                }
                input.targets = targets;
                input.blocks.resize_with(1, BlockInput::default);
                let block = &mut input.blocks[0];
                block.x0.clone_from(&states[i]);
                // The paper's guess: the plan applied last shifted, with the
                // consensus input at its end; a failing solve is retried from the
                // record (`docs/method.md#backup-rows` says why not the other way).
                block.u_guess.clone_from(&estimates.inputs[i]);
                let met = heard_commitments(problem, i, (commitments, grid, lookouts), delay, &mut block.commitments);
                block.estimate.clone_from(&estimates.states[i]);
                block.eta = eta;
                block.u_ref.clear();
                block.u_ref.resize(tp * problem.agents[i].nu(), 0.0);
                block.reaches = neighbour_reaches(problem, history, delay, i);
                // docs/method.md#terminal-dclf: lambda^Tp v(y(Tp|0)) at t = 0, lambda v(y(Tp|t-1)) after.
                let beta = match v_prev[i] {
                    Some(v) => lambda * v,
                    None => lambda.powi(tp as i32) * terminal_of_estimate(solver, input),
                };
                input.beta.clear();
                input.beta.push(beta);
                met
            })
            .collect()
    }

    /// Every local agent solves its program (in parallel), starting no
    /// convex solve after `due`. A solve that fails from the guess is tried
    /// again (before `due`) from the agent's plan of record shifted, which
    /// meets every hard row but those the shifted plan cannot
    /// (`docs/method.md#plan-of-record`).
    fn solve_all(&mut self, t: usize, inputs: &[StepInput], due: Option<Instant>) {
        let (settings, problem) = (&self.settings, self.problem);
        let tp = problem.tuning.tp;
        (self.solvers.par_iter_mut().zip(self.results.par_iter_mut()).zip(inputs))
            .zip(self.local.par_iter().zip(&self.records))
            .for_each(|(((solver, (solution, seconds)), input), (&i, record))| {
                let start = Instant::now();
                solve(settings, (t, i), solver, (input, due), solution);
                let in_time = || due.is_none_or(|due| Instant::now() < due);
                if let Some(r) = record.as_ref().filter(|_| !solution.status.is_usable() && in_time()) {
                    let mut again = input.clone();
                    again.blocks[0].u_guess = r.plan(&problem.agents[i], tp).0;
                    let first = (solution.solves, solution.solver_seconds, solution.assembly_seconds);
                    solve(settings, (t, i), solver, (&again, due), solution);
                    solution.solves += first.0;
                    solution.solver_seconds += first.1;
                    solution.assembly_seconds += first.2;
                }
                *seconds = start.elapsed().as_secs_f64();
            });
    }

    /// Each local agent's plan: its solution, its plan of record
    /// (`commitments.rs`) or (fallback mode, without a record) its shifted
    /// previous plan; with the other agents' plan reports. `None` when a
    /// failure (of any agent: the first by index) stops the run.
    fn plans(
        &mut self,
        t: usize,
        states: &[Vec<f64>],
        inputs: &[StepInput],
        run: &mut Run,
    ) -> Option<(Vec<Plan>, Vec<PlanReport>)> {
        let (problem, settings) = (self.problem, &self.settings);
        let (tp, steps) = (problem.tuning.tp, settings.iteration.backup_steps);
        let mut plans = Vec::with_capacity(self.local.len());
        let mut candidates: Vec<Option<Record>> = Vec::with_capacity(self.local.len());
        let mut stops = Vec::new();
        for (li, (solution, _)) in self.results.iter().enumerate() {
            let (i, agent) = (self.local[li], &problem.agents[self.local[li]]);
            let usable = solution.status.is_usable();
            let candidate = (usable && self.records[li].is_some())
                .then(|| Record::of_plan(agent, &solution.u[0], &solution.x[0], steps, tp));
            candidates.push(candidate);
            if usable {
                plans.push(Plan {
                    inputs: solution.u[0].clone(),
                    states: solution.x[0].clone(),
                    terminal: solution.terminal[0],
                });
                continue;
            }
            if settings.on_infeasible == OnInfeasible::Stop {
                stops.push((i, solution.status.clone()));
                continue;
            }
            let terminal = terminal_of_estimate(&self.solvers[li], &inputs[li]);
            if let Some(record) = &self.records[li] {
                // The plan of record keeps every hard row by construction
                // from the state it predicted, the distance from the
                // others' records included while commitments are heard.
                // With late estimates they are not (`heard`), and a state
                // measured elsewhere (a plant that is not the model) is
                // not the one it predicted: then its first input is
                // filtered at the state measured, as a shifted plan's is.
                let (mut planned, predicted) = record.plan(agent, tp);
                let (nu, measured) = (agent.nu(), &states[i]);
                let unsure = settings.estimate_delay > 0 || predicted[..agent.nx()] != measured[..];
                let replaced = unsure
                    .then(|| safe_first_input(agent, measured, &planned[..nu], &inputs[li], tp))
                    .flatten();
                if let Some(u) = &replaced {
                    planned[..nu].copy_from_slice(u);
                }
                run.fail(settings, t, &agent.name, &solution.status, replaced.is_some());
                plans.push(Plan {
                    inputs: planned,
                    states: predicted,
                    terminal,
                });
                continue;
            }
            let mut shifted = self.estimates.inputs[i].clone();
            let nu = agent.nu();
            let replaced = safe_first_input(agent, &states[i], &shifted[..nu], &inputs[li], tp);
            if let Some(u) = &replaced {
                shifted[..nu].copy_from_slice(u);
            }
            run.fail(settings, t, &agent.name, &solution.status, replaced.is_some());
            plans.push(Plan {
                inputs: shifted,
                states: self.estimates.states[i].clone(),
                terminal,
            });
        }
        let nx_of = |i: usize| problem.agents[i].nx();
        let reports: Vec<PlanReport> = match stops.is_empty() {
            true => (self.local.iter().zip(&plans).zip(&candidates))
                .map(|((&i, p), c)| PlanReport {
                    agent: i,
                    terminal: p.states[tp * nx_of(i)..(tp + 1) * nx_of(i)].to_vec(),
                    stop: None,
                    candidate: c.as_ref().map_or(Vec::new(), |c| c.positions(&problem.agents[i])),
                })
                .collect(),
            false => (stops.iter())
                .map(|(i, status)| PlanReport {
                    agent: *i,
                    terminal: Vec::new(),
                    stop: Some(status.clone()),
                    candidate: Vec::new(),
                })
                .collect(),
        };
        let remote = self.exchange.plans(t, &reports);
        let first_stop = (reports.iter().chain(&remote))
            .filter_map(|r| r.stop.as_ref().map(|s| (r.agent, s)))
            .min_by_key(|(i, _)| *i);
        if let Some((i, status)) = first_stop {
            let status = status.clone();
            run.failed(settings, t, &problem.agents[i].name, &status);
            return None;
        }
        self.commit(t, &mut plans, candidates, (&reports, &remote), run);
        Some((plans, remote))
    }

    /// Adopts each local agent's candidate that keeps clear of the lower-index
    /// agents' candidates (`commitments.rs`); an agent whose candidate is not
    /// adopted applies its plan of record instead, and the deferral is recorded.
    fn commit(
        &mut self,
        t: usize,
        plans: &mut [Plan],
        candidates: Vec<Option<Record>>,
        (local, remote): (&[PlanReport], &[PlanReport]),
        run: &mut Run,
    ) {
        let (problem, tp, delay) = (self.problem, self.problem.tuning.tp, self.settings.estimate_delay);
        let mut reported: Vec<Option<&[f64]>> = vec![None; problem.agents.len()];
        for r in local.iter().chain(remote) {
            reported[r.agent] = Some(&r.candidate);
        }
        let commitments = &self.commitments;
        // Where each agent may be: its record, or its candidate if adopted.
        let boxes = (problem.agents.iter().enumerate())
            .map(|(j, a)| {
                let dim = a.position_indices().len();
                let candidate = reported[j].and_then(|c| Bounds::of(c, dim));
                let record = heard(commitments, delay, j).and_then(|c| Bounds::of(c, dim));
                record.map(|r| r.union(candidate)).or(candidate)
            })
            .collect();
        let grid = Grid::new(boxes, smallest_distance(problem));
        let mut found = Vec::new();
        for (li, candidate) in candidates.into_iter().enumerate() {
            let Some(candidate) = candidate else { continue };
            let (i, agent) = (self.local[li], &problem.agents[self.local[li]]);
            let mut others: Vec<(usize, f64)> = (agent.barriers.iter())
                .filter_map(|b| b.neighbour.map(|n| (n.agent, n.distance)))
                .collect();
            if let (Some(e), Some(own)) = (
                &agent.encounters,
                reported[i].and_then(|c| Bounds::of(c, agent.position_indices().len())),
            ) {
                grid.near(&own.grown(e.distance), &mut found);
                others.extend(
                    found
                        .iter()
                        .filter(|&&j| encounters::meets(problem, i, j))
                        .map(|&j| (j, e.distance)),
                );
            }
            let candidate_of = |j: usize| reported[j];
            let commitment_of = |j: usize| heard(commitments, delay, j);
            if keeps_clear(agent, i, &candidate, &others, candidate_of, commitment_of) {
                self.records[li] = Some(candidate);
                continue;
            }
            let record = self.records[li].as_ref().expect("a candidate has a record");
            (plans[li].inputs, plans[li].states) = record.plan(agent, tp);
            run.deferrals.push((t, i));
        }
    }

    /// The records one step on, after their first input is applied: each
    /// local agent's commitment for the next round.
    fn shift_records(&mut self) {
        let (problem, steps) = (self.problem, self.settings.iteration.backup_steps);
        for (record, &i) in self.records.iter_mut().zip(&self.local) {
            if let Some(r) = record {
                let a = &problem.agents[i];
                r.shift(a, steps, problem.tuning.tp);
                self.commitments[i] = (r.positions(a), true);
            }
        }
    }

    /// tau_i at the predicted terminal states x*(Tp|t) of this step
    /// (`docs/method.md#consensus-input`), for every local agent (in parallel).
    fn consensus_inputs(&self, t: usize, plans: &[Plan], remote: &[PlanReport]) -> Vec<Vec<f64>> {
        let problem = self.problem;
        let tp = problem.tuning.tp;
        let (local, estimates) = (&self.local, &self.estimates);
        // A report that did not come: the terminal state of the last estimate heard.
        let terminal_of = |j: usize| -> &[f64] {
            let nx = problem.agents[j].nx();
            match local.binary_search(&j) {
                Ok(lj) => &plans[lj].states[tp * nx..(tp + 1) * nx],
                Err(_) => (remote.iter().find(|r| r.agent == j))
                    .map_or(&estimates.states[j][tp * nx..(tp + 1) * nx], |r| &r.terminal[..]),
            }
        };
        local
            .par_iter()
            .map(|&i| {
                let others: Vec<Vec<f64>> = problem
                    .in_edges(i)
                    .map(|e| match e.from {
                        Node::Agent(j) => terminal_of(j).to_vec(),
                        Node::Leader(l) => problem.leaders[l].reference.at((t + tp) as f64 * problem.delta),
                    })
                    .collect();
                consensus(problem, i, terminal_of(i), &others)
            })
            .collect()
    }
}

/// Notes in `run` the agents met in each of the `local` agents' encounter
/// slots at step t (`met`, by local agent): each pair once, and the steps
/// where more were near.
fn record_encounters(run: &mut Run, t: usize, local: &[usize], met: Vec<(Vec<usize>, usize)>) {
    for (&i, (others, more)) in local.iter().zip(met) {
        for j in others {
            if !run.encounters.contains(&(i, j)) {
                run.encounters.push((i, j));
            }
        }
        if more > 0 {
            run.crowded.push((t, i));
        }
    }
}

/// The smallest distance any two agents keep (the encounter grids' finest cell).
fn smallest_distance(problem: &Problem) -> f64 {
    (problem.agents.iter())
        .filter_map(|a| a.encounters.as_ref().map(|e| e.distance))
        .fold(f64::INFINITY, f64::min)
}

/// What an agent applies at a step, and what it predicts.
struct Plan {
    /// u(0..Tp-1): the first is applied, the rest shifted into the estimate.
    inputs: Vec<f64>,
    /// x(0..=Tp).
    states: Vec<f64>,
    /// The terminal value v reached (v_prev of the next step).
    terminal: f64,
}
