//! Conversions between Python and the library: scenarios, errors, values, telemetry.

use std::path::PathBuf;

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use homography_servo::report::TelemetryRow;
use homography_servo::scenario::{Scenario as Inner, ScenarioError as InnerScenarioError};
use homography_servo::sim::runner::RunError as InnerRunError;

use crate::{RunError, ScenarioError};

/// The error and its causes in one message, outermost first, a cause its parent already
/// shows left out (as the CLI prints them).
pub fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    homography_servo::error_text::one_line(e)
}

/// A scenario error as `ScenarioError`.
pub fn scenario_err(e: &InnerScenarioError) -> PyErr {
    ScenarioError::new_err(chain(e))
}

/// A run error as `ScenarioError` (the scenario's own) or `RunError`.
pub fn run_err(e: &InnerRunError) -> PyErr {
    match e {
        InnerRunError::Scenario(s) => scenario_err(s),
        other => RunError::new_err(chain(other)),
    }
}

/// Any other library error as `RunError`.
pub fn other_err(e: &(dyn std::error::Error + 'static)) -> PyErr {
    RunError::new_err(chain(e))
}

/// A scenario: parsed from a file or text, changed key by key with the CLI's `--set`.
#[pyclass(module = "homography_servo", from_py_object)]
#[derive(Clone)]
pub struct Scenario {
    pub inner: Inner,
    /// Where relative paths (the robot, a picture) are found.
    pub base_dir: PathBuf,
}

#[pymethods]
impl Scenario {
    /// Read and parse a scenario file; relative paths in it are found beside it.
    /// Raises ScenarioError naming the file, the line and the key.
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        let inner = Inner::from_file(&path).map_err(|e| scenario_err(&e))?;
        let base_dir = inner.default_base_dir();
        Ok(Self { inner, base_dir })
    }

    /// Parse scenario text; relative paths are found in `base_dir` (default: the current
    /// folder). Raises ScenarioError.
    #[staticmethod]
    #[pyo3(signature = (text, base_dir=None))]
    fn from_toml(text: &str, base_dir: Option<PathBuf>) -> PyResult<Self> {
        let inner = Inner::from_str(text, "<toml>").map_err(|e| scenario_err(&e))?;
        Ok(Self {
            inner,
            base_dir: base_dir.unwrap_or_else(|| PathBuf::from(".")),
        })
    }

    /// Set one dotted key, as `--set key=value` does: `set("camera.pixel_noise_px", 0.5)`.
    /// Values are bool, int, float, str or lists of them. An unknown key or a value of the
    /// wrong type raises ScenarioError naming the key; the scenario is then unchanged.
    fn set(&mut self, key: &str, value: &Bound<'_, PyAny>) -> PyResult<()> {
        let assignment = format!("{key}={}", toml_literal(value)?);
        self.inner
            .apply_overrides(&[assignment])
            .map_err(|e| scenario_err(&e))
    }

    /// Validate the whole scenario (bounds, files) as a run does; raises ScenarioError.
    fn validate(&self) -> PyResult<()> {
        self.inner
            .validate(&self.base_dir)
            .map_err(|e| scenario_err(&e))
    }

    /// The scenario as TOML text.
    fn to_toml(&self) -> PyResult<String> {
        toml_text(&self.inner)
    }

    /// The folder relative paths are found in.
    #[getter]
    fn base_dir(&self) -> PathBuf {
        self.base_dir.clone()
    }

    /// Where the scenario came from (its file, or `<toml>`).
    #[getter]
    fn origin(&self) -> String {
        self.inner.origin().to_string()
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?})", self.inner.origin())
    }
}

fn toml_text(s: &Inner) -> PyResult<String> {
    toml::to_string(s).map_err(|e| ScenarioError::new_err(e.to_string()))
}

/// A Python value as a TOML literal for an override.
fn toml_literal(value: &Bound<'_, PyAny>) -> PyResult<String> {
    if value.is_instance_of::<PyBool>() {
        return Ok(if value.extract::<bool>()? {
            "true"
        } else {
            "false"
        }
        .into());
    }
    // Python's int and anything that is one by `__index__` (numpy's integers): written in
    // full, so that a value beyond TOML's range is refused by the scenario naming the key.
    let integer = match value.is_instance_of::<PyInt>() {
        true => Some(value.clone()),
        false if value.hasattr("__index__")? && !value.is_instance_of::<PyFloat>() => {
            Some(value.call_method0("__index__")?)
        }
        false => None,
    };
    if let Some(integer) = integer {
        return Ok(integer.str()?.to_string());
    }
    if value.is_instance_of::<PyFloat>() {
        let v: f64 = value.extract()?;
        return Ok(match v {
            v if v.is_nan() => "nan".into(),
            v if v.is_infinite() => if v > 0.0 { "inf" } else { "-inf" }.into(),
            v => format!("{v:?}"),
        });
    }
    if value.is_instance_of::<PyString>() {
        let s: String = value.extract()?;
        return Ok(format!(
            "\"{}\"",
            s.replace('\\', "\\\\").replace('"', "\\\"")
        ));
    }
    if value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>() {
        let items: PyResult<Vec<String>> = value.try_iter()?.map(|v| toml_literal(&v?)).collect();
        return Ok(format!("[{}]", items?.join(", ")));
    }
    if let Ok(v) = value.extract::<f64>() {
        return Ok(format!("{v:?}"));
    }
    Err(PyValueError::new_err(format!(
        "cannot set a scenario key to {} (use bool, int, float, str or a list)",
        value.repr()?
    )))
}

/// The scenario of a `scenario` argument (a `Scenario`, or a path to read) with the
/// overrides of `set` (a dict of key → value, applied in order) and validated, as the CLI's
/// `load_scenario` does.
pub fn scenario_arg(
    scenario: &Bound<'_, PyAny>,
    set: Option<&Bound<'_, PyDict>>,
) -> PyResult<Scenario> {
    let mut s = match scenario.extract::<Scenario>() {
        Ok(s) => s,
        Err(_) => {
            let path: PathBuf = scenario.extract().map_err(|_| {
                PyValueError::new_err("scenario: expected a Scenario or a path to a scenario file")
            })?;
            Scenario::from_file(path)?
        }
    };
    if let Some(set) = set {
        for (k, v) in set.iter() {
            let key: String = k.extract()?;
            s.set(&key, &v)?;
        }
    }
    s.validate()?;
    Ok(s)
}

/// A 1-D float64 array of `value` (a list, tuple or array), or a `ValueError` naming `what`.
pub fn vector(value: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let py = value.py();
    let arr = py
        .import("numpy")?
        .call_method1("asarray", (value, "float64"))
        .map_err(|e| PyValueError::new_err(format!("{what}: not a vector of numbers ({e})")))?;
    let arr = arr
        .cast_into::<PyArrayDyn<f64>>()
        .map_err(|_| PyValueError::new_err(format!("{what}: not a vector of numbers")))?;
    if arr.ndim() != 1 {
        return Err(PyValueError::new_err(format!(
            "{what}: expected a 1-D vector, got shape {:?}",
            arr.shape()
        )));
    }
    Ok(arr.to_vec()?)
}

/// Telemetry rows as a dict of column name → float64 array (NaN where `telemetry.csv` has
/// an empty cell), in the file's column order.
pub fn telemetry_dict<'py>(
    py: Python<'py>,
    columns: &[String],
    rows: &[TelemetryRow],
    tracking: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let mut by_column: Vec<Vec<f64>> = vec![Vec::with_capacity(rows.len()); columns.len()];
    for row in rows {
        for (col, v) in by_column.iter_mut().zip(row.values(tracking)) {
            col.push(v);
        }
    }
    let dict = PyDict::new(py);
    for (name, values) in columns.iter().zip(by_column) {
        dict.set_item(name, PyArray1::from_vec(py, values))?;
    }
    Ok(dict)
}

/// A JSON-serialisable value as Python objects (through `json.loads`).
pub fn to_python<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyAny>> {
    let text = serde_json::to_string(value).map_err(|e| RunError::new_err(e.to_string()))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// A numpy uint8 image (H×W, H×W×3, H×W×4) as RGBA; other dtypes and shapes are refused
/// naming what was given.
pub(crate) fn image_of(image: &Bound<'_, PyAny>) -> PyResult<image::RgbaImage> {
    let array: PyReadonlyArrayDyn<'_, u8> = image.extract().map_err(|_| {
        let what = image
            .getattr("dtype")
            .map(|d| format!("an array of dtype {d}"))
            .unwrap_or_else(|_| format!("a {}", image.get_type()));
        crate::ServoError::new_err(format!(
            "the image must be a numpy uint8 array (H×W grey, H×W×3 RGB or H×W×4 RGBA), not {what}"
        ))
    })?;
    let shape = array.shape().to_vec();
    let (h, w, c) = match shape[..] {
        [h, w] => (h, w, 1),
        [h, w, c] => (h, w, c),
        _ => {
            return Err(crate::ServoError::new_err(format!(
                "the image has shape {shape:?}: it must be H×W, H×W×3 or H×W×4"
            )))
        }
    };
    let bytes: Vec<u8> = array.as_array().iter().copied().collect();
    homography_servo::servo::image_from_bytes(w, h, c, &bytes)
        .map_err(|e| crate::ServoError::new_err(e.to_string()))
}
