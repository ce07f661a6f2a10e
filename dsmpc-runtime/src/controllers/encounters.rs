//! Encounters (`docs/method.md#encounters`): the agents an agent keeps its
//! distance from without an edge between them.
//!
//! Every agent with avoidance keeps its distance from every other agent
//! whose position has as many coordinates, formation neighbour or not. A
//! neighbour's commitment has rows of its own; the others' fill a fixed
//! number of encounter slots, the nearest first, so that each program keeps
//! its layout. Which others are near is found on a uniform grid over the
//! boxes around their commitments, not by looking at all pairs. The slots
//! only steer the plans: what keeps the distance is the check of every
//! candidate against every commitment and lower-index candidate it comes
//! near (`commitments.rs`), so an agent met beyond its slots, or missed by
//! the search, costs a deferred plan, never a collision.

use crate::problem::{Agent, Problem};
use crate::proximity::{Bounds, Grid};
use crate::solver::program::commitment::at;
use crate::solver::reach;
use crate::solver::settings::RunSettings;

/// The lookout's reach ball enumerates at most 2^8 input vertices per agent
/// (once, when the loop is set up).
const LOOKOUT_VERTEX_BITS: usize = 8;

/// Whether agent i keeps its distance from agent j through its encounter
/// slots: j is not joined to it by an edge (those have rows of their own)
/// and its position has as many coordinates.
pub fn meets(problem: &Problem, i: usize, j: usize) -> bool {
    let (a, b) = (&problem.agents[i], &problem.agents[j]);
    i != j
        && a.encounters.is_some()
        && a.position_indices().len() == b.position_indices().len()
        && !a.barriers.iter().any(|x| x.neighbour.is_some_and(|n| n.agent == j))
}

/// The smallest distance between two position trajectories of `dim`
/// coordinates, stage by stage (each held at its last position once it
/// has ended).
pub fn closest(p: &[f64], q: &[f64], dim: usize) -> f64 {
    let stages = (p.len() / dim).max(q.len() / dim);
    (0..stages)
        .map(|k| {
            let (x, y) = (at(p, dim, k), at(q, dim, k));
            x.iter().zip(y).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

/// The boxes around every agent's commitment heard (`None` without one).
pub fn boxes(problem: &Problem, commitments: &[(Vec<f64>, bool)]) -> Vec<Option<Bounds>> {
    (problem.agents.iter().zip(commitments))
        .map(|(a, (c, heard))| Bounds::of(c, a.position_indices().len()).filter(|_| *heard))
        .collect()
}

/// How far an agent's position can get from where its record takes it
/// within the horizon (a reach radius, `solver/reach.rs`, from its start
/// over the vertices of its first inputs): how much farther than the
/// distance another's commitment may be and still take a slot.
pub fn lookout(a: &Agent, tp: usize) -> f64 {
    if a.encounters.is_none() {
        return 0.0;
    }
    let free = (LOOKOUT_VERTEX_BITS / a.nu().max(1)).clamp(1, tp);
    reach::ball(a, &a.x0, tp, free).radius
}

/// Agent i's encounter slots at this step: the commitments of the agents it
/// meets ([`meets`]) that come within the distance and both agents'
/// lookouts of its own commitment `own`, nearest first, at most its slots
/// (empty slots stay empty: their rows ask nothing). Returns the agents
/// chosen and how many more were that near.
pub fn fill(
    problem: &Problem,
    i: usize,
    (own, lookouts): (&[f64], &[f64]),
    commitments: &[(Vec<f64>, bool)],
    grid: &Grid,
    slots: &mut [Vec<f64>],
) -> (Vec<usize>, usize) {
    let a: &Agent = &problem.agents[i];
    let Some(e) = &a.encounters else { return (Vec::new(), 0) };
    let dim = a.position_indices().len();
    let widest = lookouts.iter().copied().fold(0.0, f64::max);
    let mut found = Vec::new();
    if let Some(query) = Bounds::of(own, dim) {
        grid.near(&query.grown(e.distance + lookouts[i] + widest), &mut found);
    }
    let mut near: Vec<(f64, usize)> = (found.into_iter())
        .filter(|&j| meets(problem, i, j))
        .map(|j| (closest(own, &commitments[j].0, dim), j))
        .filter(|&(gap, j)| gap < e.distance + lookouts[i] + lookouts[j])
        .collect();
    near.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let more = near.len().saturating_sub(slots.len());
    near.truncate(slots.len());
    for (k, &(_, j)) in near.iter().enumerate() {
        slots[k].clone_from(&commitments[j].0);
    }
    slots[near.len()..].iter_mut().for_each(Vec::clear);
    (near.into_iter().map(|(_, j)| j).collect(), more)
}

/// Why a run with `settings` cannot keep the distance that its agents
/// with encounter slots ask for, if it cannot (the run then refuses to
/// start, [`crate::Outcome::Refused`]): the slots are filled from the
/// others' commitments of the last round, which need backups (declared or
/// derived) and synchronous rounds. `encounters = 0` (formation neighbours
/// only, kept by their guards) is never refused.
pub fn refusal(problem: &Problem, settings: &RunSettings) -> Option<String> {
    let first = problem.agents.iter().find(|a| a.encounters.is_some())?;
    let (agent, why) = if settings.iteration.backup_steps == 0 {
        (
            first,
            "without backups (backup_steps = 0) there are no commitments".to_string(),
        )
    } else if settings.estimate_delay > 0 {
        let why = format!(
            "with estimates {} rounds late the commitments are not the last round's",
            settings.estimate_delay
        );
        (first, why)
    } else {
        let a = (problem.agents.iter()).find(|a| a.encounters.is_some() && !a.has_backup())?;
        (a, "its model declares no backup and its inputs do not move its position within two steps (a jerk input), so no brake is derived and it commits to nothing".to_string())
    };
    Some(format!(
        "agent `{}` (model `{}`) keeps its distance from the agents it meets, which this run cannot: {why}; \
         set `[avoidance] encounters = 0` (formation neighbours only) or keep the backups (docs/method.md#encounters)",
        agent.name,
        agent.model.name()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closest_holds_the_shorter_trajectory_at_its_end() {
        // p stays at the origin; q passes it at stage 3, 0.5 beside it.
        let p = [0.0, 0.0];
        let q = [3.0, 0.5, 2.0, 0.5, 1.0, 0.5, 0.0, 0.5, -1.0, 0.5];
        assert!((closest(&p, &q, 2) - 0.5).abs() < 1e-12);
    }
}
