//! `Scenario`: a scenario file loaded, with the CLI's overrides (`--set`) and validation.

use std::path::PathBuf;

use homography_servo::scenario::Scenario as Inner;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::{describe, ScenarioError};

/// A scenario: the TOML schema of the CLI (unknown keys rejected, every default defined
/// once). Relative paths in it are resolved against the folder of its file (the current
/// folder for `from_toml`).
#[pyclass(module = "homography_servo")]
#[derive(Clone)]
pub struct Scenario {
    pub inner: Inner,
}

#[pymethods]
impl Scenario {
    /// Read and parse a scenario file; errors name the file, the line and the key.
    #[staticmethod]
    fn from_file(path: PathBuf) -> PyResult<Self> {
        let inner = Inner::from_file(&path).map_err(|e| ScenarioError::new_err(describe(&e)))?;
        Ok(Self { inner })
    }

    /// Parse scenario text; `name` stands for it in error messages.
    #[staticmethod]
    #[pyo3(signature = (text, name = "<toml>"))]
    fn from_toml(text: &str, name: &str) -> PyResult<Self> {
        let inner =
            Inner::from_str(text, name).map_err(|e| ScenarioError::new_err(describe(&e)))?;
        Ok(Self { inner })
    }

    /// Override one field, as `--set key=value` does: `key` is a dotted path of the schema
    /// (`"camera.pixel_noise_px"`), `value` a bool, int, float, str, list or dict. An
    /// unknown key or a value of the wrong type raises ScenarioError naming it, and leaves
    /// the scenario unchanged. Returns the scenario, so calls chain.
    fn set<'py>(
        mut slf: PyRefMut<'py, Self>,
        key: &str,
        value: &Bound<'py, PyAny>,
    ) -> PyResult<PyRefMut<'py, Self>> {
        let literal = toml_literal(value)?;
        slf.inner
            .apply_overrides(&[format!("{key}={literal}")])
            .map_err(|e| ScenarioError::new_err(describe(&e)))?;
        Ok(slf)
    }

    /// The value of one field (dotted path, defaults included) as a Python value; an
    /// unknown key raises ScenarioError naming it.
    fn get<'py>(&self, py: Python<'py>, key: &str) -> PyResult<Bound<'py, PyAny>> {
        let tree = toml::Value::try_from(&self.inner)
            .map_err(|e| ScenarioError::new_err(e.to_string()))?;
        let mut v = &tree;
        for part in key.split('.') {
            v = v.get(part).ok_or_else(|| {
                ScenarioError::new_err(format!(
                    "{}: unknown key `{key}` (no `{part}` there)",
                    self.inner.origin()
                ))
            })?;
        }
        crate::convert::json(py, v)
    }

    /// Check the whole scenario (ranges, files, combinations), as `run` and `check` do.
    fn validate(&self) -> PyResult<()> {
        self.inner
            .validate(&self.inner.default_base_dir())
            .map_err(|e| ScenarioError::new_err(describe(&e)))
    }

    /// The scenario as TOML (every field, defaults included).
    fn to_toml(&self) -> PyResult<String> {
        toml::to_string(&self.inner).map_err(|e| ScenarioError::new_err(e.to_string()))
    }

    /// Where the scenario came from (its file, or the name given to `from_toml`).
    #[getter]
    fn origin(&self) -> String {
        self.inner.origin().to_string()
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?})", self.inner.origin())
    }

    fn __str__(&self) -> String {
        self.inner.describe()
    }
}

/// A scenario argument: a `Scenario`, or the path of a file; then `set` (a dict of
/// key → value, or a list of `"key=value"` strings) applied in order.
pub fn scenario_arg(arg: &Bound<'_, PyAny>, set: Option<&Bound<'_, PyAny>>) -> PyResult<Inner> {
    let mut s = match arg.cast::<Scenario>() {
        Ok(s) => s.borrow().inner.clone(),
        Err(_) => {
            let path: PathBuf = arg.extract().map_err(|_| {
                PyTypeError::new_err("scenario must be a Scenario or the path of a scenario file")
            })?;
            Inner::from_file(&path).map_err(|e| ScenarioError::new_err(describe(&e)))?
        }
    };
    if let Some(set) = set {
        let assignments = assignments(set)?;
        s.apply_overrides(&assignments)
            .map_err(|e| ScenarioError::new_err(describe(&e)))?;
    }
    Ok(s)
}

/// `{"camera.rate_hz": 60}` or `["camera.rate_hz=60"]` as `--set` assignments.
fn assignments(set: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    if let Ok(d) = set.cast::<PyDict>() {
        return d
            .iter()
            .map(|(k, v)| Ok(format!("{}={}", k.extract::<String>()?, toml_literal(&v)?)))
            .collect();
    }
    set.extract::<Vec<String>>().map_err(|_| {
        PyTypeError::new_err("set must be a dict of key → value or a list of \"key=value\" strings")
    })
}

/// A Python value written as a TOML literal (the right-hand side of `--set`).
fn toml_literal(v: &Bound<'_, PyAny>) -> PyResult<String> {
    Ok(toml_value(v)?.to_string())
}

fn toml_value(v: &Bound<'_, PyAny>) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract()?));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items: PyResult<Vec<toml::Value>> = v.try_iter()?.map(|x| toml_value(&x?)).collect();
        return Ok(toml::Value::Array(items?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut table = toml::map::Map::new();
        for (k, x) in d.iter() {
            table.insert(k.extract::<String>()?, toml_value(&x)?);
        }
        return Ok(toml::Value::Table(table));
    }
    // numpy scalars and other numbers.
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(PyValueError::new_err(format!(
        "cannot write {} as a scenario value (use bool, int, float, str, list or dict)",
        v.repr()?
    )))
}
