//! `homography_servo._native`: the Python face of the library. Everything here converts
//! types (scenarios, commands, telemetry, errors) and calls the library; the runs, the
//! step-wise loop and the files written are the library's, shared with the CLI.

mod builder;
mod convert;
mod servo;
mod sim;
mod whole;

use pyo3::prelude::*;

pyo3::create_exception!(
    homography_servo,
    ScenarioError,
    pyo3::exceptions::PyException,
    "A scenario that cannot be read, parsed, overridden or validated; the message is the library's and names the file and the key."
);
pyo3::create_exception!(
    homography_servo,
    RunError,
    pyo3::exceptions::PyException,
    "A run, check, sweep or comparison that cannot start or go on (robot, renderer, options, output folder); the message is the library's, with its causes."
);

pyo3::create_exception!(
    homography_servo,
    ServoError,
    pyo3::exceptions::PyException,
    "An image, time or twist the servo cannot take (wrong size, dtype or shape, time going backwards, NaN), or its pipeline failing on a measured image; the message names the value."
);
pyo3::create_exception!(
    homography_servo,
    FrameRefused,
    ServoError,
    "An image the servo's front end could not measure (track lost, too few points or inliers): no command for it; hand it the next image."
);

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ScenarioError", py.get_type::<ScenarioError>())?;
    m.add("RunError", py.get_type::<RunError>())?;
    m.add_class::<convert::Scenario>()?;
    m.add_class::<whole::Run>()?;
    m.add_class::<sim::Sim>()?;
    m.add_class::<sim::Observation>()?;
    m.add("ServoError", py.get_type::<ServoError>())?;
    m.add("FrameRefused", py.get_type::<FrameRefused>())?;
    m.add_class::<sim::LawCommand>()?;
    m.add_class::<servo::Servo>()?;
    m.add_class::<servo::Command>()?;
    m.add_function(wrap_pyfunction!(whole::run, m)?)?;
    m.add_function(wrap_pyfunction!(whole::check, m)?)?;
    m.add_function(wrap_pyfunction!(whole::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(whole::compare, m)?)?;
    Ok(())
}
