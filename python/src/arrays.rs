//! Results as numpy arrays: float64, C order, writable, one copy from the
//! run's records (numpy is imported, not linked, so the wheel stays abi3).

use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyByteArray, PyTuple};

/// A float64 array of `shape` holding `data` (row-major; `data.len()` is
/// the product of `shape`). `numpy.frombuffer` is looked up once: a
/// stepped controller builds arrays at every step.
pub fn array<'py>(py: Python<'py>, data: &[f64], shape: &[usize]) -> PyResult<Bound<'py, PyAny>> {
    static FROMBUFFER: PyOnceLock<Py<PyAny>> = PyOnceLock::new();
    debug_assert_eq!(data.len(), shape.iter().product::<usize>());
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_ne_bytes()).collect();
    let buffer = PyByteArray::new(py, &bytes);
    let flat = FROMBUFFER
        .import(py, "numpy", "frombuffer")?
        .call1((buffer, "float64"))?;
    match shape {
        [_] => Ok(flat),
        _ => flat.call_method1("reshape", (PyTuple::new(py, shape)?,)),
    }
}

/// Rows of possibly different lengths as a (rows, width) array, missing
/// values NaN.
pub fn padded<'py>(py: Python<'py>, rows: &[&[f64]], width: usize) -> PyResult<Bound<'py, PyAny>> {
    let mut data = vec![f64::NAN; rows.len() * width];
    for (r, row) in rows.iter().enumerate() {
        let n = row.len().min(width);
        data[r * width..r * width + n].copy_from_slice(&row[..n]);
    }
    array(py, &data, &[rows.len(), width])
}
