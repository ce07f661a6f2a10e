//! dsmpc from Python: the Rust API as an extension module, a thin skin
//! over the facade crate (`dsmpc`).
//!
//! - [`init`] fills a Python module with dsmpc's functions and classes,
//!   for a catalogue of declarations: the `dsmpc` package itself (feature
//!   `module`) holds the built-in models; an extension module of one's own
//!   (the crate in `template/`) adds its declared vehicles.
//! - Scenarios come from files, text or Python dicts of the file's shape,
//!   through the scenario loader and the problem builder's checks; a
//!   rejection is `dsmpc.ScenarioError` with the command line's message.
//! - `run` takes `dsmpc run`'s options as keywords and releases the GIL
//!   while it runs; results come back as numpy arrays and dicts.
//! - `Controller` is a method stepped with measured states (a robot, a
//!   simulator, a plant in numpy), with the same keywords.
//!
//! Everything Python is behind feature `python` (off by default), so that
//! `cargo test --workspace` builds no PyO3 extension; maturin turns it on
//! (`pyproject.toml`). The Python API is documented in
//! `docs/guide/python.md` and typed in `dsmpc.pyi`.

#[cfg(feature = "python")]
mod arrays;
#[cfg(feature = "python")]
mod controller;
#[cfg(feature = "python")]
mod problem;
#[cfg(feature = "python")]
mod run;
#[cfg(feature = "python")]
mod scenario_dict;

#[cfg(feature = "python")]
pub use pyo3;

#[cfg(feature = "python")]
pub use module::init;

#[cfg(feature = "python")]
mod module {
    use crate::controller::Controller;
    use crate::problem::{build, load, parse, Problem, ScenarioError};
    use crate::run::{run, Run};
    use dsmpc::Catalog;
    use pyo3::prelude::*;
    use std::sync::OnceLock;

    /// The declarations scenarios of this extension module can name.
    static CATALOG: OnceLock<Catalog> = OnceLock::new();

    /// The catalogue given to [`init`] (the built-in one if none was).
    pub(crate) fn catalog() -> &'static Catalog {
        CATALOG.get_or_init(Catalog::built_in)
    }

    /// Fills `module` with dsmpc's Python API, whose scenarios name the
    /// declarations of `catalog` (the first catalogue given wins: one per
    /// extension module).
    pub fn init(module: &Bound<'_, PyModule>, catalog: Catalog) -> PyResult<()> {
        let _ = CATALOG.set(catalog);
        module.add("__version__", env!("CARGO_PKG_VERSION"))?;
        module.add("ScenarioError", module.py().get_type::<ScenarioError>())?;
        module.add_class::<Problem>()?;
        module.add_class::<Run>()?;
        module.add_class::<Controller>()?;
        module.add_function(wrap_pyfunction!(load, module)?)?;
        module.add_function(wrap_pyfunction!(parse, module)?)?;
        module.add_function(wrap_pyfunction!(build, module)?)?;
        module.add_function(wrap_pyfunction!(run, module)?)?;
        module.add_function(wrap_pyfunction!(controllers, module)?)?;
        module.add_function(wrap_pyfunction!(describe_models, module)?)?;
        Ok(())
    }

    /// The controllers `run` takes, by name: DSMPC and the paper's baselines.
    #[pyfunction]
    fn controllers() -> Vec<&'static str> {
        dsmpc::Method::ALL.iter().map(|c| c.name()).collect()
    }

    /// Every model scenarios can name, with its barriers, their relative
    /// degrees and its formation Lyapunov function (`dsmpc models`).
    #[pyfunction]
    fn describe_models() -> String {
        catalog().describe()
    }

    /// The `dsmpc` package: the built-in models.
    #[cfg(feature = "module")]
    #[pymodule]
    #[pyo3(name = "dsmpc")]
    fn dsmpc_module(module: &Bound<'_, PyModule>) -> PyResult<()> {
        init(module, Catalog::built_in())
    }
}
