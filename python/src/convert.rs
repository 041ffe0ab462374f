//! Library types to Python objects: numpy arrays, dicts from JSON.

use homography_servo::na::{Isometry3, Matrix3};
use numpy::{PyArray1, PyArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// A vector as a 1-D float64 array.
pub fn vector<'py>(py: Python<'py>, v: &[f64]) -> Bound<'py, PyAny> {
    PyArray1::from_slice(py, v).into_any()
}

/// Rows of `n` values as an (rows × n) float64 array.
pub fn matrix<'py>(py: Python<'py>, values: Vec<f64>, n: usize) -> PyResult<Bound<'py, PyAny>> {
    let rows = if n == 0 { 0 } else { values.len() / n };
    Ok(PyArray1::from_vec(py, values)
        .reshape([rows, n])?
        .into_any())
}

/// Feature pixels as an N×2 array, NaN where a feature is missing.
pub fn pixels<'py>(py: Python<'py>, px: &[Option<[f64; 2]>]) -> PyResult<Bound<'py, PyAny>> {
    let flat = px.iter().flat_map(|p| p.unwrap_or([f64::NAN; 2])).collect();
    matrix(py, flat, 2)
}

/// A 3×3 matrix as a 3×3 array.
pub fn matrix3<'py>(py: Python<'py>, m: &Matrix3<f64>) -> PyResult<Bound<'py, PyAny>> {
    let rows: Vec<f64> = (0..3)
        .flat_map(|r| (0..3).map(move |c| m[(r, c)]))
        .collect();
    matrix(py, rows, 3)
}

/// A pose (world ← frame) as its 4×4 homogeneous matrix.
pub fn pose<'py>(py: Python<'py>, p: &Isometry3<f64>) -> PyResult<Bound<'py, PyAny>> {
    let h = p.to_homogeneous();
    let rows: Vec<f64> = (0..4)
        .flat_map(|r| (0..4).map(move |c| h[(r, c)]))
        .collect();
    matrix(py, rows, 4)
}

/// Telemetry columns as a dict of name → float64 array, in column order.
pub fn columns<'py>(
    py: Python<'py>,
    columns: Vec<(String, Vec<f64>)>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, values) in columns {
        d.set_item(name, PyArray1::from_vec(py, values))?;
    }
    Ok(d)
}

/// A serialisable value as the Python object `json.loads` makes of it.
pub fn json<'py, T: serde::Serialize>(py: Python<'py>, v: &T) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(v)
        .map_err(|e| pyo3::exceptions::PyValueError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// An RGBA image as an H×W×3 uint8 array (alpha dropped).
pub fn rgb<'py>(
    py: Python<'py>,
    width: u32,
    height: u32,
    rgba: &[u8],
) -> PyResult<Bound<'py, PyAny>> {
    let rgb: Vec<u8> = rgba
        .chunks_exact(4)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    Ok(PyArray1::from_vec(py, rgb)
        .reshape([height as usize, width as usize, 3])?
        .into_any())
}
