//! What one agent process recorded (its agents' columns of the run, the
//! states and inputs of every agent as it heard them, what it logged),
//! written to `part.bin` in the encoding of `wire.rs`, and the merge of
//! every process's part into the run of the whole problem.

use crate::wire::{Reader, WireError, Writer};
use dsmpc::{Agent, Fallback, Outcome, Problem, Run, Timing};
use std::collections::BTreeSet;

const MAGIC: &[u8; 4] = b"DSMR";
const VERSION: u8 = 3;

/// One process's share of a run.
#[derive(Clone, Debug)]
pub struct Part {
    /// The agents it ran, in index order.
    pub local: Vec<usize>,
    /// Its run (of the other agents, only their states and applied inputs
    /// as their estimates told them, NaN where none came).
    pub run: Run,
    /// What it logged: peers lost, messages rejected or missing.
    pub log: Vec<String>,
}

impl Part {
    /// The bytes of `part.bin`.
    pub fn encode(&self) -> Vec<u8> {
        let (run, local) = (&self.run, &self.local);
        let mut w = Writer::default();
        w.0.extend_from_slice(MAGIC);
        w.u8(VERSION);
        w.u32(run.states[0].len());
        w.u32(local.len());
        local.iter().for_each(|&i| w.u32(i));
        w.u32(run.steps());
        match &run.outcome {
            Outcome::Completed => w.u8(0),
            Outcome::Infeasible { step, agent, cause } => {
                w.u8(1);
                w.u32(*step);
                w.str(agent);
                w.status(cause);
            }
            Outcome::Interrupted { step } => {
                w.u8(2);
                w.u32(*step);
            }
            Outcome::Refused { reason } => {
                w.u8(3);
                w.str(reason);
            }
        }
        for states in &run.states {
            states.iter().for_each(|x| w.f64s(x));
        }
        for t in 0..run.steps() {
            let timing = &run.timings[t];
            w.f64(timing.round);
            w.f64(timing.solver);
            w.f64(timing.assembly);
            w.f64s(&timing.conic_solves);
            run.inputs[t].iter().for_each(|u| w.f64s(u));
            for &i in local {
                w.u32(run.barrier_values[t][i].len());
                run.barrier_values[t][i].iter().for_each(|psi| w.f64s(psi));
                w.f64(run.solve_times[t][i]);
                w.status(&run.statuses[t][i]);
                w.u32(run.solves[t][i]);
                w.u32(run.ipm_iterations[t][i]);
                w.f64(run.decay_relaxations[t][i]);
                w.f64(run.etas[t][i]);
                w.f64(run.safety_margins[t][i]);
                w.f64(run.compat_margins[t][i]);
                w.f64s(&run.predictions[t][i]);
            }
        }
        w.u32(run.fallbacks.len());
        for f in &run.fallbacks {
            w.u32(f.step);
            w.str(&f.agent);
            w.status(&f.cause);
            w.u8(u8::from(f.filtered));
        }
        for pairs in [&run.detours, &run.deferrals, &run.encounters, &run.crowded] {
            w.u32(pairs.len());
            for &(step, agent) in pairs {
                w.u32(step);
                w.u32(agent);
            }
        }
        w.u32(self.log.len());
        self.log.iter().for_each(|line| w.str(line));
        w.0
    }

    /// The part in `bytes`, of `problem`.
    pub fn decode(bytes: &[u8], problem: &Problem) -> Result<Part, WireError> {
        let agents = problem.agents().len();
        let mut r = Reader::new(bytes);
        let magic = [r.u8()?, r.u8()?, r.u8()?, r.u8()?];
        if &magic != MAGIC {
            return Err(WireError::Magic);
        }
        let version = r.u8()?;
        if version != VERSION {
            return Err(WireError::Version(version));
        }
        let n = r.u32()?;
        if n != agents {
            return Err(WireError::Tag {
                what: "agent count",
                tag: n.min(255) as u8,
            });
        }
        let count = r.u32()?;
        let local: Vec<usize> = (0..count.min(n)).map(|_| r.u32()).collect::<Result<_, _>>()?;
        if local.len() != count || local.iter().any(|&i| i >= n) {
            return Err(WireError::Tag {
                what: "local agent",
                tag: 0,
            });
        }
        let steps = r.u32()?;
        let outcome = match r.u8()? {
            0 => Outcome::Completed,
            1 => Outcome::Infeasible {
                step: r.u32()?,
                agent: r.str()?,
                cause: r.status()?,
            },
            2 => Outcome::Interrupted { step: r.u32()? },
            3 => Outcome::Refused { reason: r.str()? },
            tag => return Err(WireError::Tag { what: "outcome", tag }),
        };
        let blank = |v: Vec<f64>| vec![v; n];
        let mut run = Run::start(problem);
        run.states.clear();
        run.outcome = outcome;
        for _ in 0..=steps {
            run.states.push(per_agent(&mut r, problem, "states", Agent::nx)?);
        }
        for _ in 0..steps {
            run.timings.push(Timing {
                round: r.f64()?,
                solver: r.f64()?,
                assembly: r.f64()?,
                conic_solves: r.f64s()?,
            });
            let inputs = per_agent(&mut r, problem, "inputs", Agent::nu)?;
            let (mut psi, mut predictions) = (vec![Vec::new(); n], blank(Vec::new()));
            let mut statuses = vec![dsmpc::SolveStatus::Failed(dsmpc::Failure::NotSolved); n];
            let (mut times, mut solves, mut ipm) = (vec![f64::NAN; n], vec![0; n], vec![0; n]);
            let (mut relax, mut etas, mut safety, mut compat) =
                (vec![0.0; n], vec![f64::NAN; n], vec![f64::NAN; n], vec![f64::NAN; n]);
            for &i in &local {
                let barriers = r.u32()?;
                psi[i] = (0..barriers).map(|_| r.f64s()).collect::<Result<_, _>>()?;
                times[i] = r.f64()?;
                statuses[i] = r.status()?;
                solves[i] = r.u32()?;
                ipm[i] = r.u32()?;
                relax[i] = r.f64()?;
                etas[i] = r.f64()?;
                safety[i] = r.f64()?;
                compat[i] = r.f64()?;
                predictions[i] = r.f64s()?;
            }
            run.inputs.push(inputs);
            run.barrier_values.push(psi);
            run.solve_times.push(times);
            run.statuses.push(statuses);
            run.solves.push(solves);
            run.ipm_iterations.push(ipm);
            run.decay_relaxations.push(relax);
            run.etas.push(etas);
            run.safety_margins.push(safety);
            run.compat_margins.push(compat);
            run.predictions.push(predictions);
        }
        for _ in 0..r.u32()? {
            run.fallbacks.push(Fallback {
                step: r.u32()?,
                agent: r.str()?,
                cause: r.status()?,
                filtered: r.u8()? != 0,
            });
        }
        for pairs in [
            &mut run.detours,
            &mut run.deferrals,
            &mut run.encounters,
            &mut run.crowded,
        ] {
            for _ in 0..r.u32()? {
                pairs.push((r.u32()?, r.u32()?));
            }
        }
        let log = (0..r.u32()?).map(|_| r.str()).collect::<Result<_, _>>()?;
        r.finish()?;
        Ok(Part { local, run, log })
    }
}

/// One vector of every agent, each of its dimension `dim`.
fn per_agent(
    r: &mut Reader,
    problem: &Problem,
    what: &'static str,
    dim: fn(&Agent) -> usize,
) -> Result<Vec<Vec<f64>>, WireError> {
    (problem.agents().iter().enumerate())
        .map(|(agent, a)| {
            let v = r.f64s()?;
            match v.len() == dim(a) {
                true => Ok(v),
                false => Err(WireError::Dimension {
                    what,
                    agent,
                    len: v.len(),
                    expected: dim(a),
                }),
            }
        })
        .collect()
}

/// Why parts do not make one run.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("no part to merge")]
    Nothing,
    #[error("agent `{0}` is run by two processes")]
    Twice(String),
}

/// The run of the whole problem from every process's part: each agent's
/// columns from the process that ran it; a step's time is the slowest
/// process's round and the sum of their solver and assembly times.
///
/// An agent of no part (its process died before it wrote one) has the
/// columns of the part that heard it longest: its states and applied
/// inputs as its estimates told them, NaN from where none came on, and
/// nothing of its solves ([`notes`] says which and to when).
pub fn merge(problem: &Problem, parts: &[Part]) -> Result<Run, MergeError> {
    let names = |i: usize| problem.agents()[i].name.clone();
    let mut owner = vec![None; problem.agents().len()];
    for (p, part) in parts.iter().enumerate() {
        for &i in &part.local {
            if owner[i].replace(p).is_some() {
                return Err(MergeError::Twice(names(i)));
            }
        }
    }
    // Processes that disagree on the end (one stopped, or went on where
    // another did not): the records end with the shortest part, and end
    // as it did ([`notes`] says so).
    let first = &(parts.iter().min_by_key(|p| p.run.steps()).ok_or(MergeError::Nothing)?).run;
    // Each agent of no part: (agent, (the part that heard it longest, to which step)).
    let unrecorded: Vec<(usize, (usize, usize))> = (0..owner.len())
        .filter(|&i| owner[i].is_none())
        .map(|i| (i, longest_heard(parts, i)))
        .collect();
    for &(i, (p, _)) in &unrecorded {
        owner[i] = Some(p);
    }
    let owner: Vec<usize> = owner.into_iter().flatten().collect();
    let steps = first.steps();
    let mut fallbacks: Vec<Fallback> = (parts.iter())
        .flat_map(|p| p.run.fallbacks.iter().filter(|f| f.step < steps).cloned())
        .collect();
    let index = |name: &str| problem.agents().iter().position(|a| a.name == name);
    fallbacks.sort_by_key(|f| (f.step, index(&f.agent)));
    let pairs = |of: fn(&Run) -> &Vec<(usize, usize)>| {
        let mut all: Vec<(usize, usize)> = parts.iter().flat_map(|p| of(&p.run).iter().copied()).collect();
        all.sort_unstable();
        all
    };
    let mut barrier_values = columns(parts, &owner, |r| &r.barrier_values);
    let mut states = columns(parts, &owner, |r| &r.states);
    for &(i, (_, last)) in &unrecorded {
        // After the last state heard, what the hearer integrated without
        // the agent's inputs is no state of it.
        states.iter_mut().skip(last + 1).for_each(|x| x[i].fill(f64::NAN));
        // Not known: NaN in the shape of the agent's barriers.
        let barriers = &problem.agents()[i].barriers;
        let unknown: Vec<Vec<f64>> = (barriers.iter())
            .map(|b| vec![f64::NAN; b.barrier.relative_degree() + 1])
            .collect();
        barrier_values.iter_mut().for_each(|v| v[i] = unknown.clone());
    }
    Ok(Run {
        states,
        // Agent processes step the model (`agent.rs` refuses plants).
        measured: Vec::new(),
        inputs: columns(parts, &owner, |r| &r.inputs),
        barrier_values,
        solve_times: columns(parts, &owner, |r| &r.solve_times),
        statuses: columns(parts, &owner, |r| &r.statuses),
        solves: columns(parts, &owner, |r| &r.solves),
        ipm_iterations: columns(parts, &owner, |r| &r.ipm_iterations),
        decay_relaxations: columns(parts, &owner, |r| &r.decay_relaxations),
        etas: columns(parts, &owner, |r| &r.etas),
        safety_margins: columns(parts, &owner, |r| &r.safety_margins),
        compat_margins: columns(parts, &owner, |r| &r.compat_margins),
        timings: (0..steps)
            .map(|t| Timing {
                round: parts.iter().map(|p| p.run.timings[t].round).fold(0.0, f64::max),
                solver: parts.iter().map(|p| p.run.timings[t].solver).sum(),
                assembly: parts.iter().map(|p| p.run.timings[t].assembly).sum(),
                conic_solves: parts
                    .iter()
                    .flat_map(|p| p.run.timings[t].conic_solves.iter().copied())
                    .collect(),
            })
            .collect(),
        fallbacks,
        detours: before(steps, pairs(|r| &r.detours)),
        deferrals: before(steps, pairs(|r| &r.deferrals)),
        encounters: pairs(|r| &r.encounters),
        crowded: before(steps, pairs(|r| &r.crowded)),
        predictions: columns(parts, &owner, |r| &r.predictions),
        outcome: first.outcome.clone(),
    })
}

/// The (step, agent) pairs of the steps before `steps`.
fn before(steps: usize, mut pairs: Vec<(usize, usize)>) -> Vec<(usize, usize)> {
    pairs.retain(|&(t, _)| t < steps);
    pairs
}

/// The part that heard agent `i` longest, and the last step of its states
/// that it heard (0: none but the start).
fn longest_heard(parts: &[Part], i: usize) -> (usize, usize) {
    let heard = |run: &Run| {
        (run.states.iter())
            .rposition(|x| x[i].iter().all(|v| v.is_finite()))
            .unwrap_or(0)
    };
    (parts.iter().enumerate())
        .map(|(p, part)| (p, heard(&part.run)))
        .max_by_key(|&(p, t)| (t, std::cmp::Reverse(p)))
        .unwrap_or((0, 0))
}

/// What the merged records are not: the processes' disagreement on how
/// the run ended, and the agents no part holds (for each, the last step of
/// its states heard by another process).
pub fn notes(problem: &Problem, parts: &[Part]) -> Vec<String> {
    let ends: BTreeSet<String> = (parts.iter())
        .map(|p| format!("{:?} after {} steps", p.run.outcome, p.run.steps()))
        .collect();
    let disagreement = (ends.len() > 1).then(|| {
        let ends: Vec<String> = ends.into_iter().collect();
        format!(
            "the processes disagree on how the run ended ({}): the records end with the shortest",
            ends.join("; ")
        )
    });
    let recorded: Vec<usize> = parts.iter().flat_map(|p| p.local.iter().copied()).collect();
    let unrecorded = (0..problem.agents().len())
        .filter(|i| !recorded.contains(i))
        .map(|i| {
            let (_, last) = longest_heard(parts, i);
            format!(
                "agent `{}`: its process left no record; its states are what the others heard of it, to step {last} (NaN after)",
                problem.agents()[i].name
            )
        });
    disagreement.into_iter().chain(unrecorded).collect()
}

/// One record of every step (`[t][agent]`), each agent's entry from the
/// part of the process that ran it (`owner`).
fn columns<T: Clone>(parts: &[Part], owner: &[usize], field: fn(&Run) -> &Vec<Vec<T>>) -> Vec<Vec<T>> {
    let steps = parts.iter().map(|p| field(&p.run).len()).min().unwrap_or(0);
    (0..steps)
        .map(|t| {
            (0..owner.len())
                .map(|i| field(&parts[owner[i]].run)[t][i].clone())
                .collect()
        })
        .collect()
}
