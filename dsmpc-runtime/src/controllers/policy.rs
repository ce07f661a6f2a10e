//! What each method implements to be stepped (`controller.rs`): decide a
//! step from the states recorded, conclude it once its next states are.

use crate::simulation::{Run, StepRecord};

/// How one method decides a step: what each of its kinds implements.
pub(crate) trait Policy: Send {
    /// Step `run.steps()` decided from the last states recorded in `run`
    /// (its events, such as fallbacks, recorded there). `None` when the run
    /// stops here (its outcome set to say how).
    fn decide(&mut self, run: &mut Run) -> Option<StepRecord>;
    /// The end of the step recorded last in `run`, now that its x(t+1) is
    /// known: estimates built and shared, the others' heard.
    fn conclude(&mut self, _run: &mut Run) {}
    /// Ends: what the exchange logged.
    fn close(&mut self) -> Vec<String> {
        Vec::new()
    }
}
