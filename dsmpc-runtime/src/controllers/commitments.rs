//! Plans of record and the commit-and-check rule between agents
//! (`docs/method.md#commitments`).
//!
//! An agent whose model declares a backup always has a plan of record:
//! inputs and states from its current state on, ending with the backup at
//! rest. It applies the record's first input, whatever its solve gives.
//! Its commitment, which the others keep their distance from, is the
//! record's positions. After solving, each agent reports its new plan with
//! its backup tail (its candidate); the candidate becomes its record only
//! if it keeps every distance from the others' records and from the
//! candidates of the lower-index agents, all heard this round, of every
//! agent it avoids and comes near (formation neighbours and encounters,
//! `encounters.rs`). Otherwise, or when its solve fails, the agent keeps
//! its record, one step on.
//!
//! Why that is safe: every candidate adopted keeps the distance from the
//! others' records (its program's rows, `program/commitment.rs`, steer it
//! there, and the check makes sure); a higher-index
//! candidate adopted keeps it from every lower-index candidate too, adopted
//! or not. So the records of any two agents keep their distance at every
//! future step if they did at the last, and each agent follows its record.

use crate::backup::{brake, Brake};
use crate::problem::Agent;
use crate::solver::program::commitment::{at, h_against, inter_agent};

/// What an agent does from now on if it never plans again.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Record {
    /// u(0..), nu per stage.
    pub inputs: Vec<f64>,
    /// x(0..), one more stage than the inputs: x(0) is the current state.
    pub states: Vec<f64>,
}

impl Record {
    /// The backup alone from x (the record before the first plan).
    pub fn backup_from(a: &Agent, x: &[f64], steps: usize, tp: usize) -> Record {
        let mut r = Record {
            inputs: Vec::new(),
            states: x.to_vec(),
        };
        r.continue_with_backup(a, steps, tp);
        r
    }

    /// The plan x(0..=Tp), u(0..Tp-1) continued by the backup from x(Tp).
    pub fn of_plan(a: &Agent, inputs: &[f64], states: &[f64], steps: usize, tp: usize) -> Record {
        let mut r = Record {
            inputs: inputs.to_vec(),
            states: states.to_vec(),
        };
        r.continue_with_backup(a, steps, tp);
        r
    }

    /// Rolls the backup on from the last state until at rest (at most
    /// `steps` steps); then, while it has fewer than `tp` inputs, again
    /// from its last state (at rest: one step that repeats it).
    fn continue_with_backup(&mut self, a: &Agent, steps: usize, tp: usize) {
        let (nx, nu) = (a.nx(), a.nu());
        let mut tail = Brake::default();
        loop {
            brake(a, &self.states[self.states.len() - nx..], steps, &mut tail);
            self.inputs.extend_from_slice(&tail.inputs);
            self.states.extend_from_slice(&tail.states[nx..]);
            if tail.inputs.is_empty() || self.inputs.len() >= tp * nu {
                return;
            }
        }
    }

    /// One step on: the first stage dropped, the backup continued if fewer
    /// than `tp` inputs are left.
    pub fn shift(&mut self, a: &Agent, steps: usize, tp: usize) {
        self.inputs.drain(..a.nu());
        self.states.drain(..a.nx());
        if self.inputs.len() < tp * a.nu() {
            self.continue_with_backup(a, steps, tp);
        }
    }

    /// The positions of its states: the commitment the others avoid.
    pub fn positions(&self, a: &Agent) -> Vec<f64> {
        let position = a.position_indices();
        (self.states.chunks(a.nx()))
            .flat_map(|x| position.iter().map(move |&k| x[k]))
            .collect()
    }

    /// Its first Tp inputs and Tp + 1 states: the plan it applies.
    pub fn plan(&self, a: &Agent, tp: usize) -> (Vec<f64>, Vec<f64>) {
        (
            self.inputs[..tp * a.nu()].to_vec(),
            self.states[..(tp + 1) * a.nx()].to_vec(),
        )
    }
}

/// Whether agent `i`'s candidate `record` keeps its distance from each agent
/// of `others` ((agent, distance), those it must keep it from and comes near):
/// from that agent's commitment where heard (`commitment`), and for a
/// lower-index agent from its candidate too (`candidate`: `None` when its
/// report did not come, then nothing can be checked and the candidate is
/// not adopted; `Some(empty)` when it has none), at every stage after the
/// first.
pub fn keeps_clear<'c>(
    a: &Agent,
    i: usize,
    record: &Record,
    others: &[(usize, f64)],
    candidate: impl Fn(usize) -> Option<&'c [f64]>,
    commitment: impl Fn(usize) -> Option<&'c [f64]>,
) -> bool {
    let Some(barrier) = inter_agent(a) else { return true };
    let (nx, dim) = (a.nx(), a.position_indices().len());
    let (mut scratch, mut gx) = (Vec::new(), vec![0.0; nx]);
    let stages = record.states.len() / nx;
    let mut clear = |other: &[f64], distance: f64| {
        let longest = stages.max(other.len() / dim);
        (1..longest).all(|k| {
            let x = &record.states[k.min(stages - 1) * nx..][..nx];
            h_against(barrier, x, at(other, dim, k), distance, &mut scratch, &mut gx) >= 0.0
        })
    };
    others.iter().all(|&(j, distance)| {
        let from_record = commitment(j).is_none_or(|c| c.is_empty() || clear(c, distance));
        from_record
            && (j > i
                || match candidate(j) {
                    None => false,
                    Some(c) => c.is_empty() || clear(c, distance),
                })
    })
}
