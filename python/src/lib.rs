//! `homography_servo._native`: the Python face of the library. It converts types and
//! releases the GIL; every decision (validation, the loop, limits, files) is the library's,
//! shared with the CLI.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

mod convert;
mod runs;
mod scenario;
mod sim;

create_exception!(
    _native,
    ScenarioError,
    PyException,
    "A scenario that cannot be read, parsed, overridden or validated; the message is the library's (file, key, value)."
);
create_exception!(
    _native,
    RunError,
    PyException,
    "A run, check, sweep or comparison that could not start or go on; the message is the library's."
);

/// The error's text with its causes, each cause once (as the CLI prints them).
pub(crate) fn describe(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = e.to_string();
    let mut shown = text.clone();
    let mut cause = e.source();
    while let Some(c) = cause {
        let line = c.to_string().trim_end().to_string();
        if !shown.contains(&line) {
            text.push_str("\n  caused by: ");
            text.push_str(&line);
        }
        shown = line;
        cause = c.source();
    }
    text
}

/// A library run error as a Python exception: `ScenarioError` for a bad scenario,
/// `ValueError` for contradicting options, `RunError` otherwise.
pub(crate) fn run_error(e: homography_servo::sim::runner::RunError) -> PyErr {
    use homography_servo::sim::runner::RunError as E;
    match &e {
        E::Scenario(_) => ScenarioError::new_err(describe(&e)),
        E::Options(_) => pyo3::exceptions::PyValueError::new_err(describe(&e)),
        _ => RunError::new_err(describe(&e)),
    }
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<runs::Run>()?;
    m.add_class::<sim::Sim>()?;
    m.add_class::<sim::Observation>()?;
    m.add_class::<sim::Servo>()?;
    m.add_function(wrap_pyfunction!(runs::run, m)?)?;
    m.add_function(wrap_pyfunction!(runs::check, m)?)?;
    m.add_function(wrap_pyfunction!(runs::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(runs::compare, m)?)?;
    Ok(())
}
