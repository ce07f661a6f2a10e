//! What one rollout costs and how far it is from feasible, family by
//! family, on the states the vehicles would really reach.

use crate::moving_chain::Buffers;
use crate::solver::program::{bounds, commitment, compatibility, cost, safety, terminal};
use crate::solver::program::{ProgramSpec, StepInput, AVOIDANCE_WEIGHT};
use crate::solver::reach;
use crate::solver::status::Group;

/// Cost and constraint values of one rollout.
pub struct Evaluation {
    pub cost: f64,
    /// Largest violation of any safety row, state bound, compatibility
    /// cone, hard terminal bound or backup row (that one filled by the
    /// convex iteration, which holds the backup's rows).
    pub violations: [(Group, f64); 6],
    /// Smallest inter-agent guard value h over every block: against the
    /// others' commitments and, where none is heard, their reach
    /// (`program/commitment.rs`, `program/guard.rs`).
    pub guard: f64,
    pub terminal: Vec<f64>,
    pub safety_margin: Vec<f64>,
    pub compat_margin: Vec<f64>,
}

impl Default for Evaluation {
    fn default() -> Self {
        Evaluation {
            cost: 0.0,
            violations: [(Group::Guard, 0.0); 6],
            guard: f64::INFINITY,
            terminal: Vec::new(),
            safety_margin: Vec::new(),
            compat_margin: Vec::new(),
        }
    }
}

impl Evaluation {
    pub fn worst(&self) -> (Group, f64) {
        self.violations
            .iter()
            .copied()
            .fold(self.violations[0], |a, v| if v.1 > a.1 { v } else { a })
    }

    pub fn total_violation(&self) -> f64 {
        self.violations.iter().map(|v| v.1).sum()
    }

    /// Records the backup rows' largest violation.
    pub fn set_backup(&mut self, by: f64) {
        self.violations[5] = (Group::Backup, by);
    }
}

/// Evaluates trajectories (u, x) of every block of `spec` into `out`, family by family.
pub fn evaluate(
    spec: &ProgramSpec,
    work: &mut Buffers,
    u: &[Vec<f64>],
    x: &[Vec<f64>],
    input: &StepInput,
    out: &mut Evaluation,
) {
    let tp = spec.tp;
    let mut cost = 0.0;
    let (mut safety, mut bounds, mut compat, mut terminal_violation) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    out.safety_margin.clear();
    out.compat_margin.clear();
    out.terminal.clear();
    let (mut guard_margin, mut guard_violation) = (f64::INFINITY, 0.0_f64);
    for (bi, blk) in spec.blocks.iter().enumerate() {
        let a = &blk.agent;
        cost::add_inputs(spec, bi, &u[bi], input, &mut cost);
        // Hard rows (obstacles) and soft ones (avoidance, `program/mod.rs`).
        let (hard, soft) = safety::margins(blk, tp, &u[bi], &x[bi], input, work);
        cost += AVOIDANCE_WEIGHT * (-soft).max(0.0);
        let given = &input.blocks[bi];
        let guard = reach::smallest_margin(a, tp, &x[bi], &input.targets, &given.reaches, &given.commitments, work)
            .min(commitment::smallest_margin(a, tp, &x[bi], &given.commitments, work));
        guard_margin = guard_margin.min(guard);
        safety = safety.max(-hard);
        guard_violation = guard_violation.max(-guard);
        out.safety_margin.push(hard.min(soft));
        bounds = bounds.max(bounds::state_violation(a, tp, &x[bi]));
        let slack = match blk.compatibility {
            true => compatibility::margin(a, tp, &x[bi], input, bi),
            false => f64::INFINITY,
        };
        compat = compat.max(-slack);
        out.compat_margin.push(slack);
    }
    cost::add_coupling(spec, x, input, &mut cost);
    for (g, group) in spec.terminal.iter().enumerate() {
        let v = terminal::value(spec, group, x, input);
        let excess = (v - input.beta[g]).max(0.0);
        match group.slack {
            Some(w) => cost += w * excess * excess,
            None => terminal_violation = terminal_violation.max(excess),
        }
        out.terminal.push(v);
    }
    out.cost = cost;
    out.violations = [
        (Group::Safety(spec.blocks[0].safety), safety.max(0.0)),
        (Group::Guard, guard_violation),
        (Group::StateBounds, bounds),
        (Group::Compatibility, compat.max(0.0)),
        (Group::Terminal, terminal_violation),
        (Group::Backup, 0.0),
    ];
    out.guard = guard_margin;
}
