//! `run`: one controller on a problem with `dsmpc run`'s options, and its
//! results as numpy arrays, dicts and the command line's files; the
//! settings as keywords, for `run` and the stepped `Controller`.

use crate::arrays::{array, padded};
use crate::problem::Problem;
use clap::{CommandFactory, Parser};
use dsmpc::cli::SettingsArgs;
use dsmpc::{Method, Metrics, RunSettings};
use pyo3::exceptions::{PyIOError, PyRuntimeError, PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};
use std::ffi::CString;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;
use std::sync::Arc;

/// How often a run checks for Python's signals (Ctrl-C).
const SIGNAL_CHECK: std::time::Duration = std::time::Duration::from_millis(50);

/// Settings as keywords: `dsmpc run`'s options (the same names, `-`
/// spelled `_`; `docs/reference/commands.md`), read by the command line's
/// own parser. A flag is `True` or `False`, `None` leaves an option at its
/// default; an unknown name or a bad value is a `ValueError` naming it.
pub(crate) fn settings_args(settings: Option<&Bound<'_, PyDict>>) -> PyResult<SettingsArgs> {
    #[derive(clap::Parser)]
    #[command(
        name = "settings",
        no_binary_name = true,
        disable_help_flag = true,
        disable_version_flag = true
    )]
    struct Keywords {
        #[command(flatten)]
        settings: SettingsArgs,
    }
    let command = Keywords::command();
    let mut args = Vec::new();
    for (key, value) in settings.into_iter().flatten() {
        let key: String = key.extract()?;
        let long = key.replace('_', "-");
        let option = (command.get_arguments())
            .find(|a| a.get_long() == Some(long.as_str()) && !key.contains('-'))
            .ok_or_else(|| PyValueError::new_err(format!("unknown setting `{key}`")))?;
        if value.is_none() {
            continue;
        }
        if option.get_action().takes_values() {
            args.push(format!("--{long}={}", value.str()?));
            continue;
        }
        let on = value.cast::<PyBool>().map_err(|_| {
            PyValueError::new_err(format!(
                "setting `{key}`: True or False, not {}",
                value.repr().map_or_else(|_| "?".into(), |r| r.to_string())
            ))
        })?;
        if on.is_true() {
            args.push(format!("--{long}"));
        }
    }
    Ok(Keywords::try_parse_from(&args).map_err(keyword_error)?.settings)
}

/// The parser's rejection of a keyword's value, in the keyword's name.
fn keyword_error(e: clap::Error) -> PyErr {
    use clap::error::{ContextKind, ContextValue};
    let text = |kind| match e.get(kind) {
        Some(ContextValue::String(s)) => s.clone(),
        _ => String::new(),
    };
    let option = text(ContextKind::InvalidArg);
    let keyword = option
        .trim_start_matches("--")
        .split(' ')
        .next()
        .unwrap_or_default()
        .replace('-', "_");
    let value = text(ContextKind::InvalidValue);
    let message = match e.get(ContextKind::ValidValue) {
        Some(ContextValue::Strings(valid)) => format!("{keyword}: unknown value `{value}` ({})", valid.join(", ")),
        _ => {
            let rendered = e.to_string();
            let reason = rendered.lines().next().unwrap_or_default();
            let reason = reason
                .rsplit("': ")
                .next()
                .unwrap_or(reason)
                .trim_start_matches("error: ");
            format!("{keyword}: `{value}`: {reason}")
        }
    };
    PyValueError::new_err(message)
}

/// The method called `controller`, `problem` with the overrides and the
/// run settings of `settings`; warns (`UserWarning`) where `dsmpc run` warns.
pub(crate) fn setup(
    py: Python<'_>,
    problem: &Problem,
    controller: &str,
    settings: Option<&Bound<'_, PyDict>>,
) -> PyResult<(Method, dsmpc::Problem, RunSettings)> {
    let method = dsmpc::cli::controller(controller).map_err(PyValueError::new_err)?;
    let (problem, settings) = (settings_args(settings)?)
        .setup((*problem.inner).clone())
        .map_err(PyValueError::new_err)?;
    for warning in dsmpc::cli::run_warnings(&problem, &settings) {
        let message = CString::new(warning.replace('\0', " ")).unwrap_or_default();
        PyErr::warn(py, &py.get_type::<PyUserWarning>(), &message, 1)?;
    }
    Ok((method, problem, settings))
}

/// Runs `controller` on `problem` with the settings of `dsmpc run` as
/// keywords ([`settings_args`]). The GIL is released while it runs; Ctrl-C
/// (or any signal whose handler raises) stops it within a step and raises
/// here. Warns (`UserWarning`) where `dsmpc run` warns.
#[pyfunction]
#[pyo3(signature = (problem, controller = "dsmpc", **settings))]
pub fn run(py: Python<'_>, problem: &Problem, controller: &str, settings: Option<&Bound<'_, PyDict>>) -> PyResult<Run> {
    let (controller, problem, settings) = setup(py, problem, controller, settings)?;
    let cancel = settings.cancel.clone();
    let (outcome, signal) = py.detach(|| {
        std::thread::scope(|scope| {
            let worker = scope.spawn(|| {
                catch_unwind(AssertUnwindSafe(|| {
                    let run = dsmpc::run_controller(&problem, controller, &settings);
                    let metrics = Metrics::for_controller(&problem, &run, controller);
                    (run, metrics)
                }))
            });
            // Python runs its signal handlers only on the main thread with
            // the GIL: check them here while the run goes on in the worker,
            // and stop the run (within a step) when one raises.
            let mut signal = None;
            while !worker.is_finished() {
                std::thread::sleep(SIGNAL_CHECK);
                if signal.is_none() {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        cancel.cancel();
                        signal = Some(e);
                    }
                }
            }
            (worker.join().unwrap_or_else(Err), signal)
        })
    });
    let (run, metrics) = outcome.map_err(|panic| {
        let what = (panic.downcast_ref::<&str>().map(|s| s.to_string()))
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_default();
        PyRuntimeError::new_err(format!("dsmpc failed inside the run (a bug, please report it): {what}"))
    })?;
    if let Some(reason) = &metrics.refusal {
        return Err(PyValueError::new_err(format!("refused: {reason}")));
    }
    let run = Run {
        problem: Arc::new(problem),
        run,
        metrics,
        controller,
    };
    match signal {
        // The steps taken before the interrupt travel with it, as `e.run`.
        Some(e) => {
            e.value(py).setattr("run", run)?;
            Err(e)
        }
        None => Ok(run),
    }
}

/// A finished run: the records of every step, the metrics and the command
/// line's files. Each array property builds new arrays on access.
#[pyclass(frozen, module = "dsmpc")]
pub struct Run {
    problem: Arc<dsmpc::Problem>,
    run: dsmpc::Run,
    metrics: Metrics,
    controller: Method,
}

impl Run {
    /// The records `run` of `controller` on `problem`, with their metrics.
    pub(crate) fn new(problem: Arc<dsmpc::Problem>, run: dsmpc::Run, controller: Method) -> Run {
        let metrics = Metrics::for_controller(&problem, &run, controller);
        Run {
            problem,
            run,
            metrics,
            controller,
        }
    }
}

/// A dict with one entry per agent, in the problem's order.
fn per_agent<'py>(
    py: Python<'py>,
    problem: &dsmpc::Problem,
    mut entry: impl FnMut(usize, &dsmpc::Agent) -> PyResult<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let dict = PyDict::new(py);
    for (i, a) in problem.agents().iter().enumerate() {
        dict.set_item(&a.name, entry(i, a)?)?;
    }
    Ok(dict)
}

#[pymethods]
impl Run {
    /// The controller's name.
    #[getter]
    fn controller(&self) -> &'static str {
        self.controller.name()
    }

    /// The problem as run (with `tp`, `gamma` and `steps` overridden).
    #[getter]
    fn problem(&self) -> Problem {
        Problem {
            inner: self.problem.clone(),
        }
    }

    /// The agents' names, in the problem's order.
    #[getter]
    fn agents(&self) -> Vec<String> {
        self.problem.agents().iter().map(|a| a.name.clone()).collect()
    }

    /// t * delta for every state recorded, shape (steps + 1,).
    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let delta = self.problem.delta();
        let t: Vec<f64> = (0..self.run.states.len()).map(|t| t as f64 * delta).collect();
        array(py, &t, &[t.len()])
    }

    /// Each agent's states x(t), t = 0..=steps: shape (steps + 1, nx).
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        per_agent(py, &self.problem, |i, a| {
            let rows: Vec<&[f64]> = self.run.states.iter().map(|s| s[i].as_slice()).collect();
            padded(py, &rows, a.nx())
        })
    }

    /// Each agent's states as its controller measured them, t = 0..=steps:
    /// shape (steps + 1, nx); `states` itself where the plant is the model.
    #[getter]
    fn measured<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let measured = if self.run.measured.is_empty() {
            &self.run.states
        } else {
            &self.run.measured
        };
        per_agent(py, &self.problem, |i, a| {
            let rows: Vec<&[f64]> = measured.iter().map(|s| s[i].as_slice()).collect();
            padded(py, &rows, a.nx())
        })
    }

    /// Each agent's applied inputs u(t), t = 0..steps: shape (steps, nu).
    #[getter]
    fn inputs<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        per_agent(py, &self.problem, |i, a| {
            let rows: Vec<&[f64]> = self.run.inputs.iter().map(|u| u[i].as_slice()).collect();
            padded(py, &rows, a.nu())
        })
    }

    /// Each agent's state names, the columns of `states`.
    #[getter]
    fn state_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        per_agent(py, &self.problem, |_, a| {
            Ok(a.model.state_names().into_pyobject(py)?.into_any())
        })
    }

    /// Each agent's input names, the columns of `inputs`.
    #[getter]
    fn input_names<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        per_agent(py, &self.problem, |_, a| {
            Ok(a.model.input_names().into_pyobject(py)?.into_any())
        })
    }

    /// psi_0..psi_m of each agent's barriers at (x(t), u(t)): per agent a
    /// dict from the obstacle's name (`agent <name>` for a neighbour's
    /// avoidance barrier) to shape (steps, m + 1).
    #[getter]
    fn psi<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        per_agent(py, &self.problem, |i, a| {
            let barriers = PyDict::new(py);
            for (j, b) in a.barriers.iter().enumerate() {
                let name = match b.neighbour {
                    Some(n) => format!("agent {}", self.problem.agents()[n.agent].name),
                    None => b.label.clone(),
                };
                let rows: Vec<&[f64]> = (self.run.barrier_values.iter())
                    .map(|v| v[i].get(j).map_or(&[][..], |p| p.as_slice()))
                    .collect();
                barriers.set_item(name, padded(py, &rows, b.barrier.relative_degree() + 1)?)?;
            }
            Ok(barriers.into_any())
        })
    }

    /// Each agent's predicted positions p(k|t), k = 0..=tp, at every step:
    /// shape (steps, tp + 1, position dimension); empty for controllers
    /// without a horizon, NaN where a step has no plan.
    #[getter]
    fn predictions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let stages = self.problem.tuning().tp + 1;
        per_agent(py, &self.problem, |i, a| {
            let dim = a.position_indices().len();
            let rows: Vec<&[f64]> = self.run.predictions.iter().map(|p| p[i].as_slice()).collect();
            let flat = padded(py, &rows, stages * dim)?;
            flat.call_method1("reshape", ((rows.len(), stages, dim),))
        })
    }

    /// The metrics, as `metrics.json` holds them
    /// (`docs/reference/metrics.md`).
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let json = serde_json::to_string(&self.metrics).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        py.import("json")?.call_method1("loads", (json,))
    }

    /// The one-line summary `dsmpc run` prints.
    #[getter]
    fn summary(&self) -> String {
        self.metrics.summary()
    }

    /// Writes `metrics.json`, `trajectory.csv`, `run.svg` and `replay.html`
    /// into the directory `out` (made if missing), as `dsmpc run --out` does.
    fn write(&self, out: PathBuf) -> PyResult<()> {
        dsmpc::write_run(&self.problem, &self.run, &self.metrics, &out).map_err(io_error)
    }

    /// Writes `metrics.json`.
    fn write_metrics(&self, path: PathBuf) -> PyResult<()> {
        dsmpc::write_metrics(&path, &self.metrics).map_err(|e| io_error_at(&path, e))
    }

    /// Writes `trajectory.csv` (`docs/reference/metrics.md#trajectory-csv`).
    fn write_trajectory(&self, path: PathBuf) -> PyResult<()> {
        dsmpc::write_trajectory(&path, &self.problem, &self.run).map_err(|e| io_error_at(&path, e))
    }

    /// Writes the run's figure (SVG): the paths in the plane, the
    /// formation error and the barriers over time.
    #[pyo3(signature = (path, title = None))]
    fn write_figure(&self, path: PathBuf, title: Option<String>) -> PyResult<()> {
        let title = title.unwrap_or_else(|| format!("{}: {}", self.problem.name(), self.metrics.summary()));
        dsmpc::run_figure(&path, &self.problem, &self.run, &title)
            .map_err(|e| PyIOError::new_err(format!("{}: {e}", path.display())))
    }

    /// Writes the replay page (one self-contained HTML file).
    fn write_replay(&self, path: PathBuf) -> PyResult<()> {
        dsmpc::write_replay(&path, &self.problem, &self.run, &self.metrics).map_err(|e| io_error_at(&path, e))
    }

    fn __repr__(&self) -> String {
        format!("Run({:?}, {})", self.problem.name(), self.metrics.summary())
    }
}

fn io_error(e: std::io::Error) -> PyErr {
    PyIOError::new_err(e.to_string())
}

fn io_error_at(path: &std::path::Path, e: std::io::Error) -> PyErr {
    PyIOError::new_err(format!("{}: {e}", path.display()))
}
