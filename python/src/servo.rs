//! `Servo`: the library's image-fed [`homography_servo::servo::Servo`], built from a
//! scenario; `update` takes a numpy image and returns a [`Command`] of numpy arrays.

use std::sync::Mutex;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use homography_servo::control::ServoOutput;
use homography_servo::geometry::Twist;
use homography_servo::na::{Matrix3, Vector3};
use homography_servo::servo::{Servo as Inner, ServoRefusal};
use homography_servo::sim::runner;

use crate::convert::{chain, image_of, run_err, scenario_arg, vector};
use crate::{FrameRefused, ServoError};

/// What the law commands for one image, and what the pipeline computed on the way.
#[pyclass(module = "homography_servo", frozen, get_all)]
pub struct Command {
    /// The image's time, seconds (None for a Sim's own law).
    t: Option<f64>,
    /// The camera twist [v_x, v_y, v_z, ω_x, ω_y, ω_z] in the camera's optical frame
    /// (m/s, rad/s), to hold until the next image.
    twist: Py<PyArray1<f64>>,
    /// e_v = p_e − p_ed (pixels, pixels, log ratio).
    e_v: Py<PyArray1<f64>>,
    /// e_ω = Θ − Θ_d, radians.
    e_omega: Py<PyArray1<f64>>,
    /// ẑ₁*, the depth estimate the command used, metres.
    depth_estimate: f64,
    /// λ_z of the history stack.
    lambda_z: f64,
    /// The projective homography G (p ∝ G p*), 3×3.
    homography: Py<PyArray2<f64>>,
    /// R (F* into F), 3×3.
    rotation: Py<PyArray2<f64>>,
    /// x_f / d*, 3.
    x_f_over_d: Py<PyArray1<f64>>,
    /// n*, the plane's normal in F* (None when the decomposition left it to the tracker).
    normal: Option<Py<PyArray1<f64>>>,
    /// The law's feature pixels, N×2.
    features: Py<PyArray2<f64>>,
    /// The reconstructed points in F* (the features, then a picture's inliers), M×3, metres.
    points: Py<PyArray2<f64>>,
    /// The front end's statistics: points, inliers, area_px, iterations,
    /// photometric_rms, outlier_fraction.
    quality: Py<PyDict>,
}

#[pymethods]
impl Command {
    fn __repr__(&self) -> String {
        format!(
            "Command(t={:?}, depth_estimate={})",
            self.t, self.depth_estimate
        )
    }
}

fn matrix(py: Python<'_>, m: &Matrix3<f64>) -> Py<PyArray2<f64>> {
    Array2::from_shape_fn((3, 3), |(i, j)| m[(i, j)])
        .into_pyarray(py)
        .unbind()
}

fn vec3(py: Python<'_>, v: &Vector3<f64>) -> Py<PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice()).unbind()
}

fn rows<const N: usize>(py: Python<'_>, pts: Vec<[f64; N]>) -> PyResult<Py<PyArray2<f64>>> {
    let n = pts.len();
    Array2::from_shape_vec((n, N), pts.concat())
        .map(|a| a.into_pyarray(py).unbind())
        .map_err(|e| ServoError::new_err(e.to_string()))
}

impl Command {
    /// The command of a pipeline output (and the front end's statistics, when measured).
    pub fn of(
        py: Python<'_>,
        t: Option<f64>,
        out: &ServoOutput,
        quality: Option<&homography_servo::features::front_end::Quality>,
    ) -> PyResult<Self> {
        let q = PyDict::new(py);
        if let Some(qu) = quality {
            q.set_item("points", qu.points)?;
            q.set_item("inliers", qu.inliers)?;
            q.set_item("area_px", qu.area_px)?;
            q.set_item("iterations", qu.iterations)?;
            q.set_item("photometric_rms", qu.photometric_rms)?;
            q.set_item("outlier_fraction", qu.outlier_fraction)?;
        }
        let mut points: Vec<[f64; 3]> = out
            .reconstruction
            .points_reference
            .iter()
            .map(|p| [p.x, p.y, p.z])
            .collect();
        if let Some(tracked) = &out.tracked {
            points.extend(tracked.points_reference.iter().map(|p| [p.x, p.y, p.z]));
        }
        let solution = &out.measurement.solution;
        Ok(Self {
            t,
            twist: PyArray1::from_slice(py, &out.command.to_array()).unbind(),
            e_v: vec3(py, &out.errors.e_v),
            e_omega: vec3(py, &out.errors.e_omega),
            depth_estimate: out.depth_estimate,
            lambda_z: out.lambda_z,
            homography: matrix(py, &out.measurement.projective.g),
            rotation: matrix(py, solution.rotation.matrix()),
            x_f_over_d: vec3(py, &solution.t_over_d),
            normal: solution.normal.as_ref().map(|n| vec3(py, n)),
            features: rows(py, out.features.iter().map(|p| [p.x, p.y]).collect())?,
            points: rows(py, points)?,
            quality: q.unbind(),
        })
    }
}

/// The homography-based servo of a scenario, fed camera images: the scenario's camera,
/// front end, law, gains and estimator, its reference and desired images made as `run`
/// makes them. `update` is what a real robot's loop calls at each image.
#[pyclass(module = "homography_servo", frozen)]
pub struct Servo {
    inner: Mutex<Inner>,
}

#[pymethods]
impl Servo {
    /// The servo of `scenario` (a Scenario or a path; `set` a dict of dotted keys, or
    /// keyword arguments with `__` for the dots: `camera__rate_hz=15`), raising
    /// ScenarioError or RunError as `run` does; or, without a scenario, the servo of a real
    /// camera from keyword arguments named as the scenario's keys: `intrinsics` (fx, fy,
    /// u0, v0, skew, width, height), `reference` (F*, a numpy image), `region` (a
    /// picture's 4 corners in F*, in order) or `target` (a dot pattern, as `[target]`),
    /// `desired` (one image, or a list of (t, image)), `shown` (images tracked before the
    /// desired ones), `approach` (images from F* to the start), `front_end`, `features`,
    /// `control`, `estimator` (dicts of those sections; `estimator.z_hat0` in metres is
    /// needed), `distortion` ([k1, k2, p1, p2] believed), `rate_hz`, `seed`; raising
    /// ServoError naming the key.
    #[new]
    #[pyo3(signature = (scenario=None, *, set=None, intrinsics=None, reference=None,
        region=None, target=None, desired=None, shown=None, approach=None, front_end=None,
        features=None, control=None, estimator=None, distortion=None, rate_hz=None,
        seed=None, **overrides))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        scenario: Option<&Bound<'_, PyAny>>,
        set: Option<&Bound<'_, PyDict>>,
        intrinsics: Option<&Bound<'_, PyAny>>,
        reference: Option<&Bound<'_, PyAny>>,
        region: Option<&Bound<'_, PyAny>>,
        target: Option<&Bound<'_, PyDict>>,
        desired: Option<&Bound<'_, PyAny>>,
        shown: Option<&Bound<'_, PyAny>>,
        approach: Option<&Bound<'_, PyAny>>,
        front_end: Option<String>,
        features: Option<&Bound<'_, PyDict>>,
        control: Option<&Bound<'_, PyDict>>,
        estimator: Option<&Bound<'_, PyDict>>,
        distortion: Option<&Bound<'_, PyAny>>,
        rate_hz: Option<f64>,
        seed: Option<u64>,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Self> {
        let kw = crate::builder::Kwargs {
            intrinsics,
            reference,
            region,
            target,
            desired,
            shown,
            approach,
            front_end,
            sections: [features, control, estimator],
            distortion,
            rate_hz,
            seed,
        };
        let inner = match (scenario, intrinsics) {
            (Some(scenario), None) => {
                if let Some(key) = kw.first_given() {
                    return Err(ServoError::new_err(format!(
                        "{key}: a servo of a scenario takes its settings from the scenario \
                         (set=...); {key} is for a servo built from intrinsics and images"
                    )));
                }
                Self::of_scenario(py, scenario, set, overrides)?
            }
            (None, Some(_)) => {
                if let Some(key) = overrides.and_then(|o| o.keys().iter().next()) {
                    return Err(ServoError::new_err(format!(
                        "{key}: not a keyword of a servo built without a scenario"
                    )));
                }
                crate::builder::servo_of(py, &kw)?
            }
            (Some(_), Some(_)) => {
                return Err(ServoError::new_err(
                    "intrinsics: give a scenario or the camera's intrinsics (and images), not both",
                ))
            }
            (None, None) => {
                return Err(ServoError::new_err(
                    "intrinsics: give a scenario, or the camera's intrinsics with the reference and desired images",
                ))
            }
        };
        Ok(Self {
            inner: Mutex::new(inner),
        })
    }

    /// One camera image taken at `t` seconds (increasing): an H×W uint8 grey array, or
    /// H×W×3 RGB or H×W×4 RGBA, of the camera's size. `realised_twist` is the camera twist
    /// the robot realised at `t`, [v_x, v_y, v_z, ω_x, ω_y, ω_z] in the camera frame
    /// (None: the last command). Returns the Command; raises FrameRefused for an image
    /// the front end could not measure (the servo goes on with the next) and ServoError
    /// for an image, time or twist it cannot take, or a failing pipeline.
    #[pyo3(signature = (image, t, realised_twist=None))]
    fn update(
        &self,
        py: Python<'_>,
        image: &Bound<'_, PyAny>,
        t: f64,
        realised_twist: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Command> {
        let rgba = image_of(image)?;
        let realised = realised_twist.map(twist_of).transpose()?;
        let mut servo = self
            .inner
            .lock()
            .map_err(|_| ServoError::new_err("the servo failed in another thread"))?;
        let servo: &mut Inner = &mut servo;
        let updated = py.detach(|| servo.update(&rgba, t, realised));
        match updated {
            Ok(cmd) => Command::of(py, Some(cmd.t), &cmd.output, Some(&cmd.quality)),
            Err(e) if e.is_frame() => Err(FrameRefused::new_err(chain(&e))),
            Err(e @ ServoRefusal::Pipeline(_)) => Err(ServoError::new_err(chain(&e))),
            Err(e) => Err(ServoError::new_err(chain(&e))),
        }
    }

    /// The image size the servo takes, (width, height) pixels.
    #[getter]
    fn image_size(&self) -> PyResult<(u32, u32)> {
        Ok(self.lock()?.image_size())
    }

    /// ẑ₁* now, metres.
    #[getter]
    fn depth_estimate(&self) -> PyResult<f64> {
        Ok(self.lock()?.depth_estimate())
    }

    /// The front end's name.
    #[getter]
    fn front_end(&self) -> PyResult<&'static str> {
        Ok(self.lock()?.front_end_name())
    }

    fn __repr__(&self) -> PyResult<String> {
        let s = self.lock()?;
        Ok(format!(
            "Servo(front_end={:?}, depth_estimate={})",
            s.front_end_name(),
            s.depth_estimate()
        ))
    }
}

impl Servo {
    /// The servo of a scenario with its overrides (`set`, then the keywords).
    fn of_scenario(
        py: Python<'_>,
        scenario: &Bound<'_, PyAny>,
        set: Option<&Bound<'_, PyDict>>,
        overrides: Option<&Bound<'_, PyDict>>,
    ) -> PyResult<Inner> {
        let merged = PyDict::new(py);
        if let Some(set) = set {
            merged.update(set.as_mapping())?;
        }
        if let Some(kw) = overrides {
            for (k, v) in kw.iter() {
                let key: String = k.extract()?;
                merged.set_item(key.replace("__", "."), v)?;
            }
        }
        let s = scenario_arg(scenario, Some(&merged))?;
        let (sc, base) = (s.inner.clone(), s.base_dir.clone());
        runner::prefer_inline_rasteriser(&sc);
        py.detach(move || runner::servo_of_scenario(&sc, &base))
            .map_err(|e| run_err(&e))
    }

    fn lock(&self) -> PyResult<std::sync::MutexGuard<'_, Inner>> {
        self.inner
            .lock()
            .map_err(|_| ServoError::new_err("the servo failed in another thread"))
    }
}

/// Six finite numbers as a twist.
fn twist_of(v: &Bound<'_, PyAny>) -> PyResult<Twist> {
    let v = vector(v, "realised_twist")?;
    if v.len() != 6 {
        return Err(ServoError::new_err(format!(
            "realised_twist has {} values; it is [v_x, v_y, v_z, w_x, w_y, w_z] (6 values)",
            v.len()
        )));
    }
    Ok(Twist::new(
        Vector3::new(v[0], v[1], v[2]),
        Vector3::new(v[3], v[4], v[5]),
    ))
}
