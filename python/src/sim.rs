//! `Sim`: the scenario's arm run one camera frame per call, with the caller's command or
//! the scenario's law; `Observation` and `Servo`: what a frame shows.

use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

use homography_servo::geometry::Twist;
use homography_servo::na::Vector3;
use homography_servo::sim::runner::{self, FeatureMode, Observation as Frame, Stepper};
use homography_servo::sim::{Command, StepError};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::runs::Run;
use crate::scenario::scenario_arg;
use crate::{convert, describe, run_error, RunError};

/// A scenario's arm run, stepped one camera frame per call. Every command goes through the
/// same twist → joint mapping, limits and dynamics as the scenario's own law; stepped with
/// no command, the run is the one `run` makes (same telemetry).
#[pyclass(module = "homography_servo", frozen)]
pub struct Sim {
    scenario: homography_servo::scenario::Scenario,
    features: FeatureMode,
    stepper: Mutex<Stepper>,
}

impl Sim {
    fn lock(&self) -> MutexGuard<'_, Stepper> {
        // A panic while stepping cannot leave the stepper half-updated for Python: the
        // library never panics on a step, and a poisoned lock still holds a whole value.
        self.stepper.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn start(&self, py: Python<'_>) -> PyResult<Stepper> {
        let s = &self.scenario;
        let features = self.features;
        py.detach(|| Stepper::new(s, &s.default_base_dir(), features))
            .map_err(run_error)
    }
}

/// The command of `step`'s arguments (none: the law).
fn command(twist: Option<Vec<f64>>, joint_velocities: Option<Vec<f64>>) -> PyResult<Command> {
    match (twist, joint_velocities) {
        (Some(_), Some(_)) => Err(PyValueError::new_err(
            "give a twist or joint velocities, not both",
        )),
        (Some(t), None) => {
            if t.len() != 6 {
                return Err(PyValueError::new_err(format!(
                    "twist has {} values; it is [v_x, v_y, v_z, w_x, w_y, w_z] (6 values, m/s and rad/s, camera frame)",
                    t.len()
                )));
            }
            Ok(Command::Twist(Twist::new(
                Vector3::new(t[0], t[1], t[2]),
                Vector3::new(t[3], t[4], t[5]),
            )))
        }
        (None, Some(q)) => Ok(Command::JointVelocities(q)),
        (None, None) => Ok(Command::Law),
    }
}

fn step_error(e: StepError) -> PyErr {
    match e {
        StepError::Ended(_) | StepError::Overlapped => RunError::new_err(describe(&e)),
        StepError::CommandLength { .. } | StepError::NotFinite { .. } => {
            PyValueError::new_err(describe(&e))
        }
    }
}

#[pymethods]
impl Sim {
    /// Build the run of `scenario` (a Scenario or a path; `set` as for `run`) and measure
    /// its first frame. `projected` uses ideal projected features (no renderer, no images).
    #[new]
    #[pyo3(signature = (scenario, projected = false, *, set = None))]
    fn new(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        projected: bool,
        set: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let s = scenario_arg(scenario, set)?;
        runner::ensure_runtime_dir();
        runner::prefer_inline_rasteriser(&s);
        let features = if projected {
            FeatureMode::Projected
        } else {
            FeatureMode::Rendered
        };
        let stepper = py
            .detach(|| Stepper::new(&s, &s.default_base_dir(), features))
            .map_err(run_error)?;
        Ok(Self {
            scenario: s,
            features,
            stepper: Mutex::new(stepper),
        })
    }

    /// Start the run again from its initial condition; returns the first frame.
    fn reset(slf: Bound<'_, Self>) -> PyResult<Observation> {
        let py = slf.py();
        let fresh = slf.get().start(py)?;
        *slf.get().lock() = fresh;
        Self::observation(slf)
    }

    /// Advance one camera frame. `twist` = [v_x, v_y, v_z, ω_x, ω_y, ω_z] (m/s, rad/s, in
    /// the camera's optical frame) or `joint_velocities` (rad/s, one per joint) is applied
    /// to the frame observed last, through the mapping's limits, for one frame interval;
    /// with neither, the scenario's law commands. Returns the next frame. A command of the
    /// wrong length or with NaN raises ValueError (nothing moves); a step after the end
    /// raises RunError.
    #[pyo3(signature = (twist = None, joint_velocities = None))]
    fn step(
        slf: Bound<'_, Self>,
        twist: Option<Vec<f64>>,
        joint_velocities: Option<Vec<f64>>,
    ) -> PyResult<Observation> {
        let py = slf.py();
        let cmd = command(twist, joint_velocities)?;
        let sim = slf.get();
        // The lock is taken and released with the GIL released, so a thread holding the
        // GIL and waiting for the lock never blocks this one.
        py.detach(|| sim.lock().step(&cmd)).map_err(step_error)?;
        Self::observation(slf)
    }

    /// The frame observed last (the last frame once the run has ended).
    #[getter]
    fn observation(slf: Bound<'_, Self>) -> PyResult<Observation> {
        let frame = slf.get().lock().observation();
        Observation::of(slf.py(), frame, slf.clone().unbind())
    }

    /// Whether the run has ended (converged, diverged, features lost, duration elapsed, …).
    #[getter]
    fn done(&self) -> bool {
        self.lock().done()
    }

    /// Why the run ended (as `Run.stop_reason`), None while it goes on.
    #[getter]
    fn stop_reason(&self, py: Python<'_>) -> PyResult<Option<String>> {
        match self.lock().stop() {
            Some(stop) => Ok(Some(convert::json(py, &stop.reason)?.extract()?)),
            None => Ok(None),
        }
    }

    /// The stop reason in words, None while the run goes on.
    #[getter]
    fn stop_message(&self) -> Option<String> {
        self.lock().stop().map(|s| s.message.clone())
    }

    /// The joint names (URDF), in the order of `joints` and `joint_velocities`.
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.lock().joint_names().to_vec()
    }

    /// The camera matrix A the controller believes in (3×3: fx, skew, u0; 0, fy, v0;
    /// 0, 0, 1), for laws of one's own that need normalised coordinates A⁻¹ p.
    #[getter]
    fn intrinsics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let a = runner::believed_intrinsics_of(&self.scenario);
        let m =
            homography_servo::na::Matrix3::new(a.fx, a.skew, a.u0, 0.0, a.fy, a.v0, 0.0, 0.0, 1.0);
        convert::matrix3(py, &m)
    }

    /// The camera frame period, seconds (one `step`).
    #[getter]
    fn frame_dt(&self) -> f64 {
        self.lock().frame_dt()
    }

    /// The summary of the run so far (dict, as in `summary.json`); while the run goes on
    /// its stop reason is "interrupted" (what stopping now would record).
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let summary = self.lock().summary();
        Ok(convert::json(py, &summary)?.cast_into::<PyDict>()?)
    }

    /// The telemetry so far: column name → float64 array, as `Run.telemetry`, one row per
    /// frame that received its command.
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let columns = self
            .lock()
            .telemetry()
            .map_err(|e| RunError::new_err(describe(&e)))?;
        convert::columns(py, columns)
    }

    /// Write the run so far into `out` as the CLI does (telemetry.csv, summary.json,
    /// plots); returns it as a `Run`.
    fn write(&self, py: Python<'_>, out: PathBuf) -> PyResult<Run> {
        let output = py.detach(|| self.lock().write(&out)).map_err(run_error)?;
        Run::of(py, &output)
    }

    fn __repr__(&self) -> String {
        let stepper = self.lock();
        let t = stepper.observation().t;
        format!(
            "Sim({:?}, t={t:.3}, done={})",
            self.scenario.origin(),
            if stepper.done() { "True" } else { "False" }
        )
    }
}

/// What the scenario's law would command at a frame (to compare a law of one's own with).
#[pyclass(module = "homography_servo", frozen)]
pub struct Servo {
    /// The paper's law's camera twist [v_x, v_y, v_z, ω_x, ω_y, ω_z], camera frame.
    #[pyo3(get)]
    twist: Py<PyAny>,
    /// e_v = p_e − p_ed (pixels, pixels, log depth ratio).
    #[pyo3(get)]
    e_v: Py<PyAny>,
    /// e_ω = Θ − Θ_d (rad).
    #[pyo3(get)]
    e_omega: Py<PyAny>,
    /// The depth z₁* the law used (its estimate ẑ₁* for the paper's law), metres.
    #[pyo3(get)]
    depth_estimate: f64,
}

/// One camera frame: time, features, homography, joints, the true camera pose, and what
/// the scenario's law would command. `image` is drawn when first read.
#[pyclass(module = "homography_servo", frozen)]
pub struct Observation {
    /// Frame index.
    #[pyo3(get)]
    index: usize,
    /// Time, seconds.
    #[pyo3(get)]
    t: f64,
    /// Feature pixels that reached the controller, N×2, NaN where missing.
    #[pyo3(get)]
    features: Py<PyAny>,
    /// Feature pixels in the desired image, N×2.
    #[pyo3(get)]
    desired_features: Py<PyAny>,
    /// G (3×3): reference pixels → current pixels, p ∝ G p*; None without pipeline output.
    #[pyo3(get)]
    homography: Option<Py<PyAny>>,
    /// Joint angles, rad.
    #[pyo3(get)]
    joints: Py<PyAny>,
    /// True camera pose, world ← optical frame, 4×4.
    #[pyo3(get)]
    camera_pose: Py<PyAny>,
    /// What the scenario's law would command now (None without pipeline output).
    #[pyo3(get)]
    servo: Option<Py<Servo>>,
    frame: Frame,
    sim: Py<Sim>,
    image: pyo3::sync::PyOnceLock<Option<Py<PyAny>>>,
}

impl Observation {
    fn of(py: Python<'_>, frame: Frame, sim: Py<Sim>) -> PyResult<Self> {
        let servo = match &frame.servo {
            Some(s) => Some(Py::new(
                py,
                Servo {
                    twist: convert::vector(py, &s.twist.to_array()).unbind(),
                    e_v: convert::vector(py, &s.e_v).unbind(),
                    e_omega: convert::vector(py, &s.e_omega).unbind(),
                    depth_estimate: s.depth_estimate,
                },
            )?),
            None => None,
        };
        let desired: Vec<Option<[f64; 2]>> =
            frame.desired_features.iter().map(|p| Some(*p)).collect();
        Ok(Self {
            index: frame.index,
            t: frame.t,
            features: convert::pixels(py, &frame.features)?.unbind(),
            desired_features: convert::pixels(py, &desired)?.unbind(),
            homography: match &frame.homography {
                Some(g) => Some(convert::matrix3(py, g)?.unbind()),
                None => None,
            },
            joints: convert::vector(py, &frame.joints).unbind(),
            camera_pose: convert::pose(py, &frame.camera_pose)?.unbind(),
            servo,
            frame,
            sim,
            image: pyo3::sync::PyOnceLock::new(),
        })
    }
}

#[pymethods]
impl Observation {
    /// The camera picture of this frame, H×W×3 uint8, as the renderer draws it (before
    /// the camera's blur and noise); None with projected features. Drawn on first read.
    #[getter]
    fn image(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        let image = self.image.get_or_try_init(py, || -> PyResult<_> {
            let sim = self.sim.get();
            let drawn = py
                .detach(|| sim.lock().camera_image(&self.frame))
                .map_err(run_error)?;
            match drawn {
                Some(img) => Ok(Some(
                    convert::rgb(py, img.width(), img.height(), img.as_raw())?.unbind(),
                )),
                None => Ok(None),
            }
        })?;
        Ok(image.as_ref().map(|i| i.clone_ref(py)))
    }

    fn __repr__(&self) -> String {
        format!(
            "Observation(index={}, t={:.3}, servo={})",
            self.index,
            self.t,
            if self.servo.is_some() { "…" } else { "None" }
        )
    }
}
