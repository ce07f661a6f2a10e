//! Arrival under a persistent disturbance (a slope, a current, a steady
//! wind): integral action on the reference. A push the model does not have
//! holds an agent off its place at the error where the cost of the error
//! balances that of the input which would cancel the push; no quadratic
//! cost removes it. Where an agent's plant declares a disturbance, its
//! references move by the integral of its place error ([`GAIN`]) while the
//! agent has settled near its place ([`NEAR`], [`SETTLED_SPEED`]: an error
//! it is still closing is not an offset, and integrating it would wind the
//! shift up), by at most [`LIMIT`], so that the push is cancelled where the
//! agent is in its place. Like a detour
//! (`detour.rs`) it moves only what the cost and the terminal set read
//! (`StepInput::reference_shift`): the safety rows, guards and bounds are
//! those of every step.

use super::detour::place_error;
use crate::problem::{Agent, Problem};
use crate::simulation::Run;

/// The integral gain (1/s).
pub const GAIN: f64 = 0.5;

/// An agent integrates its error within this distance of its place (m).
pub const NEAR: f64 = 0.5;

/// ... and while its error changes slower than this (m/s), over
/// [`SETTLE_STEPS`] steps (long enough that measurement noise does not
/// look like motion).
pub const SETTLED_SPEED: f64 = 0.1;

/// The steps over which the error's change is taken.
pub const SETTLE_STEPS: usize = 10;

/// The largest shift per position state (m).
pub const LIMIT: f64 = 0.5;

/// Whether agent `a` gets integral action: its plant declares a disturbance.
pub fn applies(a: &Agent) -> bool {
    a.plant.as_ref().is_some_and(|p| p.disturbance.iter().any(|&w| w > 0.0))
}

/// Agent i's reference shift `shift` (state-sized) after step t's states:
/// moved along its place error while it is near its place.
pub fn integrate(problem: &Problem, run: &Run, i: usize, t: usize, shift: &mut Vec<f64>) {
    let a = &problem.agents[i];
    shift.resize(a.nx(), 0.0);
    let Some(error) = place_error(problem, run, i, t) else {
        return;
    };
    let before = t
        .checked_sub(SETTLE_STEPS)
        .and_then(|s| place_error(problem, run, i, s));
    let Some(before) = before else {
        return;
    };
    let change = error
        .iter()
        .zip(&before)
        .map(|(e, b)| (e - b).powi(2))
        .sum::<f64>()
        .sqrt();
    let speed = change / (SETTLE_STEPS as f64 * problem.delta);
    if error.iter().map(|e| e * e).sum::<f64>().sqrt() > NEAR || speed > SETTLED_SPEED {
        return;
    }
    for (&k, e) in a.position_indices().iter().zip(&error) {
        shift[k] = (shift[k] + GAIN * problem.delta * e).clamp(-LIMIT, LIMIT);
    }
}
