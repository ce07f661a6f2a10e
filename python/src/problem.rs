//! Problems from scenario files, text and dicts, checked as the command
//! line checks them.

use crate::module::catalog;
use crate::scenario_dict::to_toml;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;
use std::sync::Arc;

pyo3::create_exception!(
    dsmpc,
    ScenarioError,
    PyValueError,
    "A rejected scenario, with the command line's message; its attributes `file`, `line` (0: none), `field` and `message` say where and what."
);

/// A rejection as a `ScenarioError`, its parts as attributes. `text_lines`:
/// whether the lines are the user's (a file or text) or of a dict's TOML.
fn scenario_error(py: Python<'_>, e: dsmpc::ScenarioError, text_lines: bool) -> PyErr {
    let line = if text_lines { e.line } else { 0 };
    let text = if text_lines {
        e.to_string()
    } else {
        format!("{}: {}: {}", e.file, e.field, e.message)
    };
    let err = ScenarioError::new_err(text);
    let value = err.value(py);
    let set = (value.setattr("file", e.file))
        .and_then(|_| value.setattr("line", line))
        .and_then(|_| value.setattr("field", e.field))
        .and_then(|_| value.setattr("message", e.message));
    set.err().unwrap_or(err)
}

/// A validated multi-agent problem: agents, leaders, edges, obstacles and
/// tuning, as a scenario file describes it.
#[pyclass(frozen, module = "dsmpc")]
pub struct Problem {
    pub(crate) inner: Arc<dsmpc::Problem>,
}

#[pymethods]
impl Problem {
    /// The scenario's name.
    #[getter]
    fn name(&self) -> &str {
        self.inner.name()
    }

    /// The sampling time delta (s).
    #[getter]
    fn delta(&self) -> f64 {
        self.inner.delta()
    }

    /// The number of steps a run takes.
    #[getter]
    fn steps(&self) -> usize {
        self.inner.steps()
    }

    /// The prediction horizon Tp.
    #[getter]
    fn tp(&self) -> usize {
        self.inner.tuning().tp
    }

    /// The compatibility gain gamma.
    #[getter]
    fn gamma(&self) -> f64 {
        self.inner.tuning().gamma
    }

    /// The agents' names, in the problem's order.
    #[getter]
    fn agents(&self) -> Vec<String> {
        self.inner.agents().iter().map(|a| a.name.clone()).collect()
    }

    /// Each agent's model, by name.
    #[getter]
    fn models(&self) -> Vec<(String, &'static str)> {
        (self.inner.agents().iter())
            .map(|a| (a.name.clone(), a.model.name()))
            .collect()
    }

    /// Each agent's initial state x(0), by name.
    #[getter]
    fn initial_states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for a in self.inner.agents() {
            dict.set_item(&a.name, crate::arrays::array(py, &a.x0, &[a.nx()])?)?;
        }
        Ok(dict)
    }

    /// Each agent's model parameters, by agent and parameter name (the
    /// model's `delta` included).
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for a in self.inner.agents() {
            let params = PyDict::new(py);
            for (name, value) in a.model.param_names().iter().zip(&a.params) {
                params.set_item(name, value)?;
            }
            dict.set_item(&a.name, params)?;
        }
        Ok(dict)
    }

    /// What the problem describes (`dsmpc check`).
    fn describe(&self) -> String {
        dsmpc::describe_problem(&self.inner)
    }

    /// What a start already breaks under the backup brake, one line per
    /// agent and barrier (`dsmpc check`; empty: every start is viable).
    #[pyo3(signature = (backup_steps = dsmpc::IterationSettings::default().backup_steps))]
    fn unviable_starts(&self, backup_steps: usize) -> Vec<String> {
        (dsmpc::unviable_starts(&self.inner, backup_steps).iter())
            .map(|u| u.to_string())
            .collect()
    }

    fn __repr__(&self) -> String {
        let p = &self.inner;
        format!(
            "Problem({:?}, {} agents, {} obstacles, {} steps, delta {}, tp {})",
            p.name(),
            p.agents().len(),
            p.obstacles().len(),
            p.steps(),
            p.delta(),
            p.tuning().tp
        )
    }
}

impl Problem {
    fn new(problem: dsmpc::Problem) -> Problem {
        Problem {
            inner: Arc::new(problem),
        }
    }
}

/// Reads and validates a scenario file (TOML), as `dsmpc run` does.
#[pyfunction]
pub fn load(py: Python<'_>, path: PathBuf) -> PyResult<Problem> {
    let problem = dsmpc::load_scenario(&path, catalog()).map_err(|e| scenario_error(py, e, true))?;
    Ok(Problem::new(problem))
}

/// Parses and validates scenario text; `file` names it in errors.
#[pyfunction]
#[pyo3(signature = (text, file = "<string>"))]
pub fn parse(py: Python<'_>, text: &str, file: &str) -> PyResult<Problem> {
    let problem = dsmpc::parse_scenario(text, file, catalog()).map_err(|e| scenario_error(py, e, true))?;
    Ok(Problem::new(problem))
}

/// Validates a scenario given as a dict of a scenario file's shape (the
/// same keys and tables; lists of dicts for `agents`, `leaders`, `edges`
/// and `obstacles`; numpy arrays where the file has lists).
#[pyfunction]
#[pyo3(signature = (scenario, name = "<dict>"))]
pub fn build(py: Python<'_>, scenario: &Bound<'_, PyDict>, name: &str) -> PyResult<Problem> {
    let text = to_toml(scenario)?;
    let problem = dsmpc::parse_scenario(&text, name, catalog()).map_err(|e| scenario_error(py, e, false))?;
    Ok(Problem::new(problem))
}
