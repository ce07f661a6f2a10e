//! A request to stop a run early, set from outside the run (a signal
//! handler, another thread, Python's Ctrl-C) and read by every step loop
//! between steps. The core installs no signal handler: whoever owns the
//! process decides what an interrupt means.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// A shared stop flag: clones share it. A run whose settings carry a
/// cancelled flag stops before its next step, with its records up to the
/// last finished step and the outcome [`crate::Outcome::Interrupted`].
#[derive(Clone, Debug, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// A flag not yet set.
    pub fn new() -> Self {
        Cancel::default()
    }

    /// Asks every run holding this flag to stop before its next step.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Whether a stop was asked.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}
