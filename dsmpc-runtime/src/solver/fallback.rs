//! What a first input does at the current state, and the safest one on a
//! grid: the filter of fallback inputs (`docs/method.md#fallback`) and the test
//! of the feasibility assumption (`docs/method.md#feasibility-assumption`).
//!
//! Two kinds of margin, ranked in this order: `hard`, whose violation is a
//! collision or a bound violation in the next steps whatever comes later
//! (the next state's bounds; h of every obstacle barrier from the first
//! stage u(0) decides to the end of the horizon with u held; the guards
//! against the others' reach, `program/guard.rs`), and `psi`,
//! the DHCBF condition psi_m(x, u) >= 0 that keeps the safe set invariant
//! (made robust as the program's stage 0 is, against a declared plant's
//! misses: `program/robust.rs`).
//! When no input meets both, keeping out of collision now comes first.

use crate::moving_chain::Buffers;
use crate::problem::Agent;
use crate::solver::program::robust;
use crate::solver::program::SafetyForm;
use crate::solver::reach::Reach;

/// The margins of one input at one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StageZero {
    /// Smallest of the next state's bound slacks, of h of each obstacle
    /// barrier over the held-input rollout and of the guards.
    pub hard: f64,
    /// Smallest psi_m(x, u) over the barriers (neighbours along their
    /// estimates, `moving_chain.rs`).
    pub psi: f64,
}

impl StageZero {
    /// Both margins met.
    pub fn is_safe(&self) -> bool {
        self.hard >= 0.0 && self.psi >= 0.0
    }

    /// The smaller margin.
    pub fn margin(&self) -> f64 {
        self.hard.min(self.psi)
    }
}

/// The margins of input u at state x, u held for the steps the barriers
/// look ahead; `targets` are the others' estimates (by slot) and `reaches`
/// their reaches at the guards.
pub fn stage_zero(a: &Agent, x: &[f64], u: &[f64], targets: &[Vec<f64>], reaches: &[Reach], tp: usize) -> StageZero {
    margins(a, x, u, (targets, reaches), tp, &tightenings(a, x, u, targets))
}

/// What each barrier's psi_m must keep above zero at x (`robust.rs`): the
/// same for every input, since the levels below m do not depend on it.
fn tightenings(a: &Agent, x: &[f64], u: &[f64], targets: &[Vec<f64>]) -> Vec<f64> {
    let robust = &mut robust::Buffers::default();
    (a.barriers.iter())
        .map(|b| {
            let other = b.neighbour.map(|n| &targets[n.slot][..a.nx()]);
            robust::tightening(a, b, SafetyForm::Dhcbf, (x, u), other, robust)
        })
        .collect()
}

/// [`stage_zero`] with the barriers' `tightenings`.
fn margins(
    a: &Agent,
    x: &[f64],
    u: &[f64],
    (targets, reaches): (&[Vec<f64>], &[Reach]),
    tp: usize,
    tightenings: &[f64],
) -> StageZero {
    let nx = a.nx();
    let steps = a
        .barriers
        .iter()
        .map(|b| b.barrier.relative_degree())
        .max()
        .unwrap_or(1)
        .max(tp)
        .max(1);
    let mut held = x.to_vec();
    held.resize((steps + 1) * nx, 0.0);
    for k in 0..steps {
        let (done, next) = held.split_at_mut((k + 1) * nx);
        a.model.step(&done[k * nx..], u, &a.params, &mut next[..nx]);
    }
    let next = &held[nx..2 * nx];
    let mut hard = (0..nx)
        .map(|k| (a.x_max[k] - next[k]).min(next[k] - a.x_min[k]))
        .fold(f64::INFINITY, f64::min);
    let buffers = &mut Buffers::default();
    hard = hard.min(crate::solver::reach::smallest_margin(
        a,
        steps.min(tp),
        &held,
        targets,
        reaches,
        &[],
        buffers,
    ));
    let mut psi = f64::INFINITY;
    for (b, tightening) in a.barriers.iter().zip(tightenings) {
        let value = crate::moving_chain::psi_m_at(b, a, &held, u, 0, targets, steps.min(tp), buffers);
        psi = psi.min(value - tightening);
        if b.neighbour.is_none() {
            let m = b.barrier.relative_degree();
            for k in m..=steps {
                let xk = &held[k * nx..(k + 1) * nx];
                let grad = &mut buffers.grad;
                grad.resize(nx, 0.0);
                hard = hard.min(b.barrier.h_gradient(xk, &b.params, grad));
            }
        }
    }
    StageZero { hard, psi }
}

/// On a grid of the input box (21 points per input, vertices included): the
/// input closest to `prefer` among the safe ones ([`StageZero::is_safe`]);
/// if there is none, the one with the largest psi margin among those with a
/// hard margin, and failing that the one with the largest hard margin.
pub fn safest_input(
    a: &Agent,
    x: &[f64],
    targets: &[Vec<f64>],
    reaches: &[Reach],
    tp: usize,
    prefer: Option<&[f64]>,
) -> (Vec<f64>, StageZero) {
    let points = 21usize;
    let nu = a.nu();
    let mut u = vec![0.0; nu];
    let rank = |s: &StageZero, distance: f64| -> (u8, f64) {
        match (s.hard >= 0.0, s.psi >= 0.0) {
            (true, true) => (2, -distance),
            (true, false) => (1, s.psi),
            _ => (0, s.hard),
        }
    };
    let tightenings = tightenings(a, x, &a.u_min, targets);
    let mut best: Option<(Vec<f64>, StageZero, (u8, f64))> = None;
    for index in 0..points.pow(nu as u32) {
        let mut rest = index;
        for (i, ui) in u.iter_mut().enumerate() {
            let s = (rest % points) as f64 / (points - 1) as f64;
            rest /= points;
            *ui = a.u_min[i] + s * (a.u_max[i] - a.u_min[i]);
        }
        let margins = margins(a, x, &u, (targets, reaches), tp, &tightenings);
        let distance = prefer.map_or(0.0, |p| u.iter().zip(p).map(|(a, b)| (a - b).powi(2)).sum());
        let r = rank(&margins, distance);
        if best.as_ref().is_none_or(|b| r > b.2) {
            best = Some((u.clone(), margins, r));
        }
    }
    match best {
        Some((u, margins, _)) => (u, margins),
        None => (u, stage_zero(a, x, &vec![0.0; nu], targets, reaches, tp)),
    }
}
