//! A Python dict of a scenario file's shape as that file's TOML text, so
//! that a dict goes through the very loader and checks a file does.

use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use toml::Value;

/// The dict as TOML text.
pub fn to_toml(scenario: &Bound<'_, PyDict>) -> PyResult<String> {
    toml::to_string(&table(scenario, "scenario")?)
        .map_err(|e| PyTypeError::new_err(format!("scenario: not representable as TOML: {e}")))
}

/// A dict as a table, at `place`.
fn table(d: &Bound<'_, PyDict>, place: &str) -> PyResult<toml::Table> {
    let mut table = toml::Table::new();
    for (k, item) in d.iter() {
        let key: String = k
            .extract()
            .map_err(|_| PyTypeError::new_err(format!("{place}: keys must be strings, found {k}")))?;
        let inner = value(&item, &format!("{place}.{key}"))?;
        table.insert(key, inner);
    }
    Ok(table)
}

/// One value, at `place` (for messages: `agents[1].x0`).
fn value(v: &Bound<'_, PyAny>, place: &str) -> PyResult<Value> {
    if let Ok(b) = v.cast::<PyBool>() {
        return Ok(Value::Boolean(b.is_true()));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(Value::Integer(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(Value::Float(v.extract()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(Value::String(s.to_cow()?.into_owned()));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(Value::Table(table(d, place)?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items = v
            .try_iter()?
            .enumerate()
            .map(|(k, item)| value(&item?, &format!("{place}[{k}]")));
        return Ok(Value::Array(items.collect::<PyResult<_>>()?));
    }
    // numpy arrays and scalars: as the lists and numbers they hold.
    if v.hasattr("tolist")? {
        let plain = v.call_method0("tolist")?;
        if !plain.is(v) && !plain.hasattr("tolist")? {
            return value(&plain, place);
        }
    }
    let type_name = v.get_type().name()?;
    Err(PyTypeError::new_err(format!(
        "{place}: a scenario holds numbers, strings, booleans, lists and dicts, found {type_name}"
    )))
}
