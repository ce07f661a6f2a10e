//! What one agent process recorded (its agents' columns of the run, what it
//! logged), written to `part.bin` in the encoding of `wire.rs`, and the
//! merge of every process's part into the run of the whole problem.

use crate::wire::{Reader, WireError, Writer};
use dsmpc::{Fallback, Outcome, Problem, Run, Timing};

const MAGIC: &[u8; 4] = b"DSMR";
const VERSION: u8 = 2;

/// One process's share of a run.
#[derive(Clone, Debug)]
pub struct Part {
    /// The agents it ran, in index order.
    pub local: Vec<usize>,
    /// Its run (the other agents' entries are not its to record).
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
        }
        for states in &run.states {
            local.iter().for_each(|&i| w.f64s(&states[i]));
        }
        for t in 0..run.steps() {
            let timing = &run.timings[t];
            w.f64(timing.round);
            w.f64(timing.solver);
            w.f64(timing.assembly);
            w.f64s(&timing.conic_solves);
            for &i in local {
                w.f64s(&run.inputs[t][i]);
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
            tag => return Err(WireError::Tag { what: "outcome", tag }),
        };
        let blank = |v: Vec<f64>| vec![v; n];
        let mut run = Run::start(problem);
        run.states.clear();
        run.outcome = outcome;
        for _ in 0..=steps {
            let mut states = blank(Vec::new());
            for &i in &local {
                states[i] = r.f64s()?;
            }
            run.states.push(states);
        }
        for _ in 0..steps {
            run.timings.push(Timing {
                round: r.f64()?,
                solver: r.f64()?,
                assembly: r.f64()?,
                conic_solves: r.f64s()?,
            });
            let (mut inputs, mut psi, mut predictions) = (blank(Vec::new()), vec![Vec::new(); n], blank(Vec::new()));
            let mut statuses = vec![dsmpc::SolveStatus::Failed(dsmpc::Failure::NotSolved); n];
            let (mut times, mut solves, mut ipm) = (vec![f64::NAN; n], vec![0; n], vec![0; n]);
            let (mut relax, mut etas, mut safety, mut compat) =
                (vec![0.0; n], vec![f64::NAN; n], vec![f64::NAN; n], vec![f64::NAN; n]);
            for &i in &local {
                inputs[i] = r.f64s()?;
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

/// Why parts do not make one run.
#[derive(Debug, thiserror::Error)]
pub enum MergeError {
    #[error("agent `{0}` is run by no process")]
    Missing(String),
    #[error("agent `{0}` is run by two processes")]
    Twice(String),
    #[error("the processes disagree on how the run ended: {0}")]
    Outcome(String),
}

/// The run of the whole problem from every process's part: each agent's
/// columns from the process that ran it; a step's time is the slowest
/// process's round and the sum of their solver and assembly times.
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
    let owner: Vec<usize> = (owner.iter().enumerate())
        .map(|(i, o)| o.ok_or_else(|| MergeError::Missing(names(i))))
        .collect::<Result<_, _>>()?;
    let first = &parts[0].run;
    if let Some(other) = parts
        .iter()
        .find(|p| p.run.outcome != first.outcome || p.run.steps() != first.steps())
    {
        return Err(MergeError::Outcome(format!(
            "{:?} after {} steps and {:?} after {}",
            first.outcome,
            first.steps(),
            other.run.outcome,
            other.run.steps()
        )));
    }
    let mut fallbacks: Vec<Fallback> = parts.iter().flat_map(|p| p.run.fallbacks.iter().cloned()).collect();
    let index = |name: &str| problem.agents().iter().position(|a| a.name == name);
    fallbacks.sort_by_key(|f| (f.step, index(&f.agent)));
    let pairs = |of: fn(&Run) -> &Vec<(usize, usize)>| {
        let mut all: Vec<(usize, usize)> = parts.iter().flat_map(|p| of(&p.run).iter().copied()).collect();
        all.sort_unstable();
        all
    };
    Ok(Run {
        states: columns(parts, &owner, |r| &r.states),
        inputs: columns(parts, &owner, |r| &r.inputs),
        barrier_values: columns(parts, &owner, |r| &r.barrier_values),
        solve_times: columns(parts, &owner, |r| &r.solve_times),
        statuses: columns(parts, &owner, |r| &r.statuses),
        solves: columns(parts, &owner, |r| &r.solves),
        ipm_iterations: columns(parts, &owner, |r| &r.ipm_iterations),
        decay_relaxations: columns(parts, &owner, |r| &r.decay_relaxations),
        etas: columns(parts, &owner, |r| &r.etas),
        safety_margins: columns(parts, &owner, |r| &r.safety_margins),
        compat_margins: columns(parts, &owner, |r| &r.compat_margins),
        timings: (0..first.steps())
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
        detours: pairs(|r| &r.detours),
        deferrals: pairs(|r| &r.deferrals),
        encounters: pairs(|r| &r.encounters),
        crowded: pairs(|r| &r.crowded),
        predictions: columns(parts, &owner, |r| &r.predictions),
        outcome: first.outcome.clone(),
    })
}

/// One record of every step (`[t][agent]`), each agent's entry from the
/// part of the process that ran it (`owner`).
fn columns<T: Clone>(parts: &[Part], owner: &[usize], field: fn(&Run) -> &Vec<Vec<T>>) -> Vec<Vec<T>> {
    let steps = field(&parts[0].run).len();
    (0..steps)
        .map(|t| {
            (0..owner.len())
                .map(|i| field(&parts[owner[i]].run)[t][i].clone())
                .collect()
        })
        .collect()
}
