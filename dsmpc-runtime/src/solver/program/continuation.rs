//! The shape of the look-ahead's continuation (`lookahead.rs`): its input
//! phases and segments, the price of its slack, and which blocks get one.
//! The layout sizes columns by it, the cost prices by it, the rows follow it.

use super::spec::Block;

/// Constant inputs of the continuation, in as many equal phases (a braking
/// phase and a settling one need two; three leave room to turn).
pub const BLOCKS: usize = 3;

/// Segments of the continuation, each with its rows.
pub const SEGMENTS: usize = 6;

/// Cost per unit of the continuation's largest violation: the merit's
/// default penalty on hard rows (`IterationSettings::merit_penalty`), so
/// that the convex program and the merit weigh a unit of it as they weigh
/// one of a hard row's (its effect on the battery:
/// `docs/reliability.md#battery`).
pub const LOOKAHEAD_WEIGHT: f64 = 1e5;

/// Whether a block gets a look-ahead: it has obstacle barriers to look for.
pub fn applies(blk: &Block, steps: usize) -> bool {
    steps > 0 && blk.agent.barriers.iter().any(|b| b.neighbour.is_none())
}
