//! The application layer of dsmpc, on top of the runtime core: scenario
//! files (TOML) and the catalogue of declarations they name, scenario
//! generators, the paper's Table 1 grid, benchmarks, run reports, figures
//! and replay pages.
//!
//! The core (`dsmpc-runtime`) knows nothing of files, plots or terminals;
//! everything here does.

pub mod bench;
mod catalog;
pub mod crossing;
mod describe;
pub mod generate;
mod plot;
mod replay;
mod report;
mod scenario;
pub mod table;
pub mod tasks;
pub mod zoo;

pub use catalog::Catalog;
pub use describe::{describe_model, describe_problem};
pub use plot::{overview_figure, run_figure};
pub use replay::{write_index, write_replay, IndexEntry};
pub use report::{run_and_write, write_metrics, write_run, write_trajectory};
pub use scenario::{
    build as build_scenario, builder as scenario_builder, load as load_scenario, parse as parse_scenario, schema,
    ScenarioError,
};
