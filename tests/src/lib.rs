//! Integration and trybuild tests of the dsmpc workspace (see `tests/`).

pub mod fleets;
