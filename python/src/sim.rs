//! The step-wise `Sim`: the library's [`Session`], one camera frame per call.

use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard};

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use homography_servo::geometry::Twist;
use homography_servo::na::{Isometry3, Vector3};
use homography_servo::robot::VisualInstance;
use homography_servo::sim::arm::FrameCommand;
use homography_servo::sim::runner::{self, FeatureMode, Session};
use homography_servo::sim::stepper::{StepError, StepObservation};

use crate::convert::{run_err, scenario_arg, telemetry_dict, to_python, vector, Scenario};
use crate::RunError;

/// What the paper's law would command now, from the image processed this frame.
#[pyclass(module = "homography_servo", frozen, get_all)]
pub struct LawCommand {
    /// The law's camera twist [v_x, v_y, v_z, ω_x, ω_y, ω_z] (m/s, rad/s, optical frame).
    twist: Py<PyArray1<f64>>,
    /// e_v = p_e − p_ed (pixels, pixels, log ratio).
    e_v: Py<PyArray1<f64>>,
    /// e_ω = Θ − Θ_d, radians.
    e_omega: Py<PyArray1<f64>>,
    /// ẑ₁*, the depth estimate the command used, metres.
    depth_estimate: f64,
}

#[pymethods]
impl LawCommand {
    fn __repr__(&self) -> String {
        format!("LawCommand(depth_estimate={})", self.depth_estimate)
    }
}

/// One camera frame of a `Sim`.
#[pyclass(module = "homography_servo")]
pub struct Observation {
    /// Simulated time, seconds.
    #[pyo3(get)]
    t: f64,
    /// Frame index.
    #[pyo3(get)]
    index: usize,
    /// The controller's feature pixels, N×2 (undistorted), NaN where missing.
    #[pyo3(get)]
    features: Py<PyArray2<f64>>,
    /// The features' pixels in the desired image, N×2.
    #[pyo3(get)]
    desired_features: Py<PyArray2<f64>>,
    /// The projective homography G of this frame's image, 3×3 (None when none was
    /// processed).
    #[pyo3(get)]
    homography: Option<Py<PyArray2<f64>>>,
    /// Joint positions, radians (metres for prismatic joints).
    #[pyo3(get)]
    joints: Py<PyArray1<f64>>,
    /// The true camera optical frame in the world (world ← camera), 4×4.
    #[pyo3(get)]
    camera_pose: Py<PyArray2<f64>>,
    /// What the paper's law would command now (None when no image was processed).
    #[pyo3(get)]
    servo: Option<Py<LawCommand>>,
    /// The camera twist the arm realised at this frame, [v_x, v_y, v_z, ω_x, ω_y, ω_z] in
    /// the camera frame (m/s, rad/s): what to hand `Servo.update` as `realised_twist`.
    #[pyo3(get)]
    realised_twist: Py<PyArray1<f64>>,
    sim: Option<Py<Sim>>,
    view: Option<(Isometry3<f64>, Vec<VisualInstance>)>,
    image: Option<Py<PyArray3<u8>>>,
}

#[pymethods]
impl Observation {
    /// The rendered camera frame, H×W×3 uint8 (before the sensor's blur and noise);
    /// None for a projected Sim. Rendered on first access.
    #[getter]
    fn image(&mut self, py: Python<'_>) -> PyResult<Option<Py<PyArray3<u8>>>> {
        if let Some(img) = &self.image {
            return Ok(Some(img.clone_ref(py)));
        }
        let (Some(sim), Some(view)) = (&self.sim, &self.view) else {
            return Ok(None);
        };
        let rgba = {
            let sim = sim.borrow(py);
            let mut session = sim.session()?;
            session.image(view).map_err(|e| run_err(&e))?
        };
        let (w, h) = (rgba.width() as usize, rgba.height() as usize);
        let rgb: Vec<u8> = rgba.pixels().flat_map(|p| [p[0], p[1], p[2]]).collect();
        let arr = Array3::from_shape_vec((h, w, 3), rgb)
            .map_err(|e| RunError::new_err(e.to_string()))?
            .into_pyarray(py)
            .unbind();
        self.image = Some(arr.clone_ref(py));
        self.view = None;
        Ok(Some(arr))
    }

    fn __repr__(&self) -> String {
        format!("Observation(index={}, t={:.4})", self.index, self.t)
    }
}

/// The arm loop one camera frame per `step`, driven by the scenario's law or by the
/// caller's twist or joint velocities. Only arm scenarios step (free-flying ones raise
/// RunError: `run` them whole).
#[pyclass(module = "homography_servo", frozen)]
pub struct Sim {
    scenario: Scenario,
    projected: bool,
    session: Mutex<Session>,
    /// Whether the session is at frame 0 and unstepped (a reset need not rebuild it).
    fresh: Mutex<bool>,
}

impl Sim {
    fn session(&self) -> PyResult<MutexGuard<'_, Session>> {
        self.session
            .lock()
            .map_err(|_| RunError::new_err("the Sim failed in an earlier call; make a new one"))
    }

    fn start(scenario: &Scenario, projected: bool) -> PyResult<Session> {
        let features = if projected {
            FeatureMode::Projected
        } else {
            FeatureMode::Rendered
        };
        runner::prefer_inline_rasteriser(&scenario.inner);
        Session::start(&scenario.inner, &scenario.base_dir, features).map_err(|e| run_err(&e))
    }

    fn observe(slf: &Bound<'_, Self>, session: &Session) -> PyResult<Observation> {
        let py = slf.py();
        let obs = session.observation();
        let desired: Vec<[f64; 2]> = session
            .stepper()
            .desired_features()
            .iter()
            .map(|p| [p.x, p.y])
            .collect();
        let projected = slf.get().projected;
        observation(
            py,
            obs,
            &desired,
            (!projected).then(|| slf.clone().unbind()),
        )
    }
}

/// The command of a step's arguments.
fn command_of(
    twist: Option<&Bound<'_, PyAny>>,
    joint_velocities: Option<&Bound<'_, PyAny>>,
) -> PyResult<FrameCommand> {
    match (twist, joint_velocities) {
        (Some(_), Some(_)) => Err(PyValueError::new_err(
            "give twist or joint_velocities, not both",
        )),
        (Some(t), None) => {
            let v = vector(t, "twist")?;
            if v.len() != 6 {
                return Err(PyValueError::new_err(format!(
                    "twist has {} values; it is [v_x, v_y, v_z, w_x, w_y, w_z] (6 values)",
                    v.len()
                )));
            }
            Ok(FrameCommand::Twist(Twist::new(
                Vector3::new(v[0], v[1], v[2]),
                Vector3::new(v[3], v[4], v[5]),
            )))
        }
        (None, Some(q)) => Ok(FrameCommand::JointVelocities(vector(
            q,
            "joint_velocities",
        )?)),
        (None, None) => Ok(FrameCommand::Law),
    }
}

#[pymethods]
impl Sim {
    /// A step-wise run of `scenario` (a Scenario or a path; `set` a dict of dotted keys),
    /// rendered, or with ideal projected features when `projected`. Raises ScenarioError
    /// or RunError as `run` does, and RunError for a free-flying scenario.
    #[new]
    #[pyo3(signature = (scenario, projected=false, *, set=None))]
    fn new(
        scenario: &Bound<'_, PyAny>,
        projected: bool,
        set: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let scenario = scenario_arg(scenario, set)?;
        let session = Self::start(&scenario, projected)?;
        Ok(Self {
            scenario,
            projected,
            session: Mutex::new(session),
            fresh: Mutex::new(true),
        })
    }

    /// Start again from frame 0 (the scenario's initial pose and seed); returns frame 0.
    fn reset(slf: &Bound<'_, Self>) -> PyResult<Observation> {
        let this = slf.get();
        let mut fresh = this
            .fresh
            .lock()
            .map_err(|_| RunError::new_err("poisoned"))?;
        let mut session = this.session()?;
        if !*fresh {
            *session = Self::start(&this.scenario, this.projected)?;
            *fresh = true;
        }
        Self::observe(slf, &session)
    }

    /// Command the current frame and advance one camera frame; returns the next frame.
    /// `twist`: the camera twist [v_x, v_y, v_z, ω_x, ω_y, ω_z] (m/s, rad/s) in the
    /// camera's optical frame; `joint_velocities`: one per joint (rad/s or m/s); neither:
    /// the scenario's law. Every command goes through the same joint limits and dynamics.
    /// A command of the wrong length, with NaN, or both given raises ValueError; stepping
    /// after the end raises RunError.
    #[pyo3(signature = (twist=None, joint_velocities=None))]
    fn step(
        slf: &Bound<'_, Self>,
        twist: Option<&Bound<'_, PyAny>>,
        joint_velocities: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Observation> {
        let command = command_of(twist, joint_velocities)?;
        let this = slf.get();
        let mut guard = this.session()?;
        *this
            .fresh
            .lock()
            .map_err(|_| RunError::new_err("poisoned"))? = false;
        let session: &mut Session = &mut guard;
        let stepped = slf.py().detach(|| session.step(&command));
        match stepped {
            Ok(()) => Self::observe(slf, session),
            Err(StepError::BadCommand(m)) => Err(PyValueError::new_err(m)),
            Err(e @ StepError::Ended(_)) => Err(RunError::new_err(e.to_string())),
        }
    }

    /// The controller's intrinsics (fx, fy, u0, v0) in pixels: the camera as the law
    /// believes it, the one the features' pixels are undistorted to.
    #[getter]
    fn intrinsics(&self) -> PyResult<(f64, f64, f64, f64)> {
        let session = self.session()?;
        let a = session.stepper().config().servo.intrinsics;
        Ok((a.fx, a.fy, a.u0, a.v0))
    }

    /// The joints' names (URDF), in the order of `joints` and `joint_velocities`.
    #[getter]
    fn joint_names(&self) -> PyResult<Vec<String>> {
        Ok(self.session()?.stepper().arm().joint_names().to_vec())
    }

    /// The camera frame interval, seconds (one `step`).
    #[getter]
    fn frame_dt(&self) -> f64 {
        1.0 / self.scenario.inner.camera.rate_hz
    }

    /// Whether the run has ended.
    #[getter]
    fn done(&self) -> PyResult<bool> {
        Ok(self.session()?.stop().is_some())
    }

    /// Why the run ended (as in summary.json), None while it goes on.
    #[getter]
    fn stop_reason(&self) -> PyResult<Option<String>> {
        Ok(self
            .session()?
            .stop()
            .map(|s| s.reason.as_str().to_string()))
    }

    /// The summary so far, a dict as summary.json (an unfinished run counts as
    /// interrupted at the current frame).
    fn summary(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let output = self.session()?.output(None).map_err(|e| run_err(&e))?;
        Ok(to_python(py, &output.summary)?.unbind())
    }

    /// The telemetry so far: column name → float64 array, as telemetry.csv.
    fn telemetry<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let session = self.session()?;
        let tracking = self.scenario.inner.target_is_picture();
        telemetry_dict(py, &session.telemetry_columns(), session.rows(), tracking)
    }

    /// Write the run so far into `out` as the CLI does (telemetry.csv, summary.json, the
    /// plots, report.html); returns the files written.
    fn write(&self, out: PathBuf) -> PyResult<Vec<PathBuf>> {
        let output = self
            .session()?
            .output(Some(&out))
            .map_err(|e| run_err(&e))?;
        match output.write_error {
            Some(e) => Err(RunError::new_err(format!(
                "results could not be written: {e}"
            ))),
            None => Ok(output.files),
        }
    }

    fn __repr__(&self) -> PyResult<String> {
        let session = self.session()?;
        Ok(format!(
            "Sim({:?}, frame={}, done={})",
            self.scenario.inner.origin(),
            session.rows().len(),
            session.stop().is_some()
        ))
    }
}

/// A 4×4 homogeneous matrix of a pose.
fn matrix4(pose: &Isometry3<f64>) -> Array2<f64> {
    let m = pose.to_homogeneous();
    Array2::from_shape_fn((4, 4), |(i, j)| m[(i, j)])
}

/// The Python observation of a frame; `sim` renders its image on demand.
fn observation(
    py: Python<'_>,
    obs: StepObservation,
    desired: &[[f64; 2]],
    sim: Option<Py<Sim>>,
) -> PyResult<Observation> {
    let rows = |pts: Vec<[f64; 2]>| {
        let n = pts.len();
        Array2::from_shape_vec((n, 2), pts.concat()).map(|a| a.into_pyarray(py).unbind())
    };
    let bad = |e: numpy::ndarray::ShapeError| RunError::new_err(e.to_string());
    let features = obs
        .features
        .iter()
        .map(|f| f.unwrap_or([f64::NAN; 2]))
        .collect();
    let homography = obs.servo.as_ref().map(|s| {
        let g = s.homography;
        Array2::from_shape_fn((3, 3), |(i, j)| g[(i, j)])
            .into_pyarray(py)
            .unbind()
    });
    let servo = match &obs.servo {
        Some(s) => Some(Py::new(
            py,
            LawCommand {
                twist: PyArray1::from_slice(py, &s.twist.to_array()).unbind(),
                e_v: PyArray1::from_slice(py, &s.e_v).unbind(),
                e_omega: PyArray1::from_slice(py, &s.e_omega).unbind(),
                depth_estimate: s.depth_estimate,
            },
        )?),
        None => None,
    };
    Ok(Observation {
        t: obs.t,
        index: obs.index,
        features: rows(features).map_err(bad)?,
        desired_features: rows(desired.to_vec()).map_err(bad)?,
        homography,
        joints: PyArray1::from_vec(py, obs.joints).unbind(),
        camera_pose: matrix4(&obs.camera_pose).into_pyarray(py).unbind(),
        servo,
        realised_twist: PyArray1::from_slice(py, &obs.realised_twist).unbind(),
        view: sim.is_some().then_some(obs.view),
        sim,
        image: None,
    })
}
