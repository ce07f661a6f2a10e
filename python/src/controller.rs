//! `Controller`: a method stepped from Python with measured states, for a
//! robot, a simulator or a plant written in numpy; the GIL is released
//! while a step is solved.

use crate::arrays::{array, padded};
use crate::problem::Problem;
use crate::run::{setup, Run};
use dsmpc::{Method, RunSettings, StepError};
use pyo3::buffer::PyBuffer;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyMapping};
use std::sync::{Arc, Mutex, MutexGuard};

self_cell::self_cell!(
    /// The runtime's controller and the problem it borrows.
    struct Stepped {
        owner: Arc<dsmpc::Problem>,
        #[covariant]
        dependent: Stepper,
    }
);

type Stepper<'p> = dsmpc::Controller<'p>;

impl Stepped {
    fn start(problem: Arc<dsmpc::Problem>, method: Method, settings: &RunSettings) -> Stepped {
        Stepped::new(problem, |p| dsmpc::Controller::new(p, method, settings))
    }
}

/// A method (DSMPC or a baseline) stepped with the agents' states as
/// measured: `step` takes x(t) of every agent and gives u(t). Settings are
/// `run`'s keywords.
#[pyclass(module = "dsmpc")]
pub struct Controller {
    method: Method,
    settings: RunSettings,
    /// The problem as run (with the overrides).
    problem: Arc<dsmpc::Problem>,
    /// Behind a lock only because a Python class must be shareable between
    /// threads; Python's borrow of `self` already serialises its use.
    stepped: Mutex<Stepped>,
}

/// A step's failure as a Python exception: a bad state or a refusal is a
/// `ValueError`, a stopped run a `RuntimeError`.
fn step_error(e: StepError) -> PyErr {
    match &e {
        StepError::Count { .. } | StepError::State { .. } => PyValueError::new_err(e.to_string()),
        StepError::Stopped(dsmpc::Outcome::Refused { .. }) => PyValueError::new_err(e.to_string()),
        StepError::Stopped(_) => PyRuntimeError::new_err(e.to_string()),
    }
}

impl Controller {
    fn problem(&self) -> &dsmpc::Problem {
        &self.problem
    }

    /// The runtime's controller (a step that panicked leaves it as it was).
    fn stepped(&self) -> MutexGuard<'_, Stepped> {
        self.stepped.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A dict with one entry per agent, in the problem's order.
    fn per_agent<'py>(
        &self,
        py: Python<'py>,
        mut entry: impl FnMut(usize, &dsmpc::Agent) -> PyResult<Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for (i, a) in self.problem().agents().iter().enumerate() {
            dict.set_item(&a.name, entry(i, a)?)?;
        }
        Ok(dict)
    }

    /// Every agent's state from `states`, in the problem's order.
    fn states_of(&self, states: &Bound<'_, PyMapping>) -> PyResult<Vec<Vec<f64>>> {
        let agents = self.problem().agents();
        for key in states.keys()? {
            let name: String = key
                .extract()
                .map_err(|_| PyValueError::new_err("agents are named by strings"))?;
            if !agents.iter().any(|a| a.name == name) {
                return Err(PyValueError::new_err(format!("no agent `{name}` in the problem")));
            }
        }
        (agents.iter())
            .map(|a| {
                let value = (states.get_item(&a.name))
                    .map_err(|_| PyValueError::new_err(format!("agent `{}`: no state given", a.name)))?;
                // A one-dimensional float64 array is copied at once; other
                // sequences value by value.
                let buffer = PyBuffer::<f64>::get(&value).ok().filter(|b| b.dimensions() == 1);
                let copied = buffer.map(|b| b.to_vec(value.py()));
                copied.unwrap_or_else(|| value.extract::<Vec<f64>>()).map_err(|_| {
                    PyValueError::new_err(format!(
                        "agent `{}`: a state is a sequence of {} numbers",
                        a.name,
                        a.nx()
                    ))
                })
            })
            .collect()
    }
}

#[pymethods]
impl Controller {
    /// `controller` on `problem` (with `tp`, `gamma` overridden where
    /// given), from its initial states, with `run`'s settings as keywords.
    #[new]
    #[pyo3(signature = (problem, controller = "dsmpc", **settings))]
    fn new(
        py: Python<'_>,
        problem: &Problem,
        controller: &str,
        settings: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let (method, problem, settings) = setup(py, problem, controller, settings)?;
        let problem = Arc::new(problem);
        let stepped = Mutex::new(Stepped::start(problem.clone(), method, &settings));
        Ok(Controller {
            method,
            settings,
            problem,
            stepped,
        })
    }

    /// The controller's name.
    #[getter]
    fn controller(&self) -> &'static str {
        self.method.name()
    }

    /// The agents' names, in the problem's order.
    #[getter]
    fn agents(&self) -> Vec<String> {
        self.problem().agents().iter().map(|a| a.name.clone()).collect()
    }

    /// The steps taken so far.
    #[getter]
    fn steps(&self) -> usize {
        self.stepped().borrow_dependent().steps()
    }

    /// Step t: every agent's input u(t) (agent name to array) from its
    /// state x(t) as measured (agent name to a sequence of numbers). From
    /// the second step on these states are also where the last step led,
    /// and go into the record. A bad state (an unknown or missing agent, a
    /// wrong length, NaN) is a `ValueError` naming the agent; nothing
    /// recorded is lost.
    fn step<'py>(&mut self, py: Python<'py>, states: &Bound<'py, PyMapping>) -> PyResult<Bound<'py, PyDict>> {
        let states = self.states_of(states)?;
        let stepped = self.stepped.get_mut().unwrap_or_else(|e| e.into_inner());
        let inputs = py
            .detach(|| stepped.with_dependent_mut(|_, c| c.step(&states).map(<[Vec<f64>]>::to_vec)))
            .map_err(step_error)?;
        self.per_agent(py, |i, _| array(py, &inputs[i], &[inputs[i].len()]))
    }

    /// The wall time of the last step in Rust (s), without Python's part.
    #[getter]
    fn step_seconds(&self) -> f64 {
        self.stepped().borrow_dependent().step_seconds()
    }

    /// Each agent's plan at the last step: its predicted states x(k|t),
    /// k = 0..=tp, shape (tp + 1, nx); shape (0, nx) for a method without
    /// a horizon or before the first step.
    #[getter]
    fn plans<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let stepped = self.stepped();
        let plans = stepped.borrow_dependent().plans();
        self.per_agent(py, |i, a| {
            let rows: Vec<&[f64]> = plans[i].chunks(a.nx()).collect();
            padded(py, &rows, a.nx())
        })
    }

    /// Each agent's status at the last step: how its program ended
    /// (`"solved"`, ...; a centralised method's one program for every
    /// agent), `None` before the first step.
    #[getter]
    fn status<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let stepped = self.stepped();
        let statuses = stepped.borrow_dependent().statuses();
        self.per_agent(py, |i, _| {
            Ok(statuses[i].map(|s| s.to_string()).into_pyobject(py)?.into_any())
        })
    }

    /// Whether each agent fell back at the last step (applied its plan of
    /// record, or a shifted or safe input, instead of a solution).
    #[getter]
    fn fell_back<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let fell = self.stepped().borrow_dependent().fell_back();
        self.per_agent(py, |i, _| Ok(fell[i].into_pyobject(py)?.to_owned().into_any()))
    }

    /// The records of every step whose next states were given, with their
    /// metrics, as `run` returns them.
    #[getter]
    fn run(&self) -> Run {
        let mut run = self.stepped().borrow_dependent().run().clone();
        run.drop_unrecorded_events();
        Run::new(self.problem.clone(), run, self.method)
    }

    /// Starts again from the problem's initial states, with the same settings.
    fn reset(&mut self) {
        self.stepped = Mutex::new(Stepped::start(self.problem.clone(), self.method, &self.settings));
    }

    fn __repr__(&self) -> String {
        format!(
            "Controller({:?}, {:?}, steps {})",
            self.problem().name(),
            self.method.name(),
            self.steps()
        )
    }
}
