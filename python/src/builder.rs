//! `Servo(intrinsics=..., reference=..., ...)`: the library's
//! [`homography_servo::servo::ServoBuilder`] from keyword arguments, without a scenario.
//! The settings' dicts are the scenario's sections (`features`, `control`, `estimator`,
//! `target` for dots), read by the same serde schema, so a key means what it means in a
//! scenario file and an unknown one is refused by name.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use serde::de::DeserializeOwned;

use homography_servo::camera::{Distortion, Intrinsics};
use homography_servo::na::Point2;
use homography_servo::scenario::{FeaturesConfig, TargetConfig};
use homography_servo::servo::{DesiredImages, ServoBuilder, TargetInReference};

use crate::convert::{chain, image_of, vector};
use crate::ServoError;

/// The keyword arguments of a servo built without a scenario.
pub struct Kwargs<'a, 'py> {
    /// The believed intrinsics: fx, fy, u0, v0, (skew), width, height.
    pub intrinsics: Option<&'a Bound<'py, PyAny>>,
    /// F*, a numpy image.
    pub reference: Option<&'a Bound<'py, PyAny>>,
    /// A picture's four corners in F*.
    pub region: Option<&'a Bound<'py, PyAny>>,
    /// A dot pattern, as the scenario's `[target]`.
    pub target: Option<&'a Bound<'py, PyDict>>,
    /// One image, or a list of (t, image).
    pub desired: Option<&'a Bound<'py, PyAny>>,
    /// Images shown before the desired ones.
    pub shown: Option<&'a Bound<'py, PyAny>>,
    /// Images from F* to the start.
    pub approach: Option<&'a Bound<'py, PyAny>>,
    /// `features.front_end`.
    pub front_end: Option<String>,
    /// `[features]`, `[control]`, `[estimator]`.
    pub sections: [Option<&'a Bound<'py, PyDict>>; 3],
    /// `calibration.distortion`, [k1, k2, p1, p2].
    pub distortion: Option<&'a Bound<'py, PyAny>>,
    /// `camera.rate_hz`.
    pub rate_hz: Option<f64>,
    /// `sim.seed`.
    pub seed: Option<u64>,
}

impl Kwargs<'_, '_> {
    /// The first keyword given besides `intrinsics` (none may be given with a scenario).
    pub fn first_given(&self) -> Option<&'static str> {
        let [features, control, estimator] = self.sections;
        [
            ("reference", self.reference.is_some()),
            ("region", self.region.is_some()),
            ("target", self.target.is_some()),
            ("desired", self.desired.is_some()),
            ("shown", self.shown.is_some()),
            ("approach", self.approach.is_some()),
            ("front_end", self.front_end.is_some()),
            ("features", features.is_some()),
            ("control", control.is_some()),
            ("estimator", estimator.is_some()),
            ("distortion", self.distortion.is_some()),
            ("rate_hz", self.rate_hz.is_some()),
            ("seed", self.seed.is_some()),
        ]
        .into_iter()
        .find_map(|(key, given)| given.then_some(key))
    }
}

fn err(key: &str, why: impl std::fmt::Display) -> PyErr {
    ServoError::new_err(format!("{key}: {why}"))
}

/// A Python error (a bad image or vector) as a ServoError naming `key`.
fn named(py: Python<'_>, key: &str, e: PyErr) -> PyErr {
    err(key, e.value(py))
}

/// The numpy image `value`, named `key` when refused.
fn image_named(key: &str, value: &Bound<'_, PyAny>) -> PyResult<image::RgbaImage> {
    image_of(value).map_err(|e| named(value.py(), key, e))
}

/// A dict read as the section type `T` (through JSON, with the section's own defaults and
/// its refusal of unknown keys), the error naming `key`.
fn section<T: DeserializeOwned>(key: &str, dict: &Bound<'_, PyDict>) -> PyResult<T> {
    let json = dict.py().import("json")?;
    let text: String = json
        .call_method1("dumps", (dict,))
        .map_err(|e| err(key, format!("not a dict of plain values ({e})")))?
        .extract()?;
    serde_json::from_str(&text).map_err(|e| err(key, e))
}

/// A list (or tuple) of numpy images, each named `key[k]`.
fn images(key: &str, value: &Bound<'_, PyAny>) -> PyResult<Vec<image::RgbaImage>> {
    if !(value.is_instance_of::<PyList>() || value.is_instance_of::<PyTuple>()) {
        return Err(err(key, "expected a list of images"));
    }
    value
        .try_iter()?
        .enumerate()
        .map(|(k, v)| image_named(&format!("{key}[{k}]"), &v?))
        .collect()
}

/// `desired`: one image (regulation), or a list of (t, image) pairs (tracking).
fn desired_of(value: &Bound<'_, PyAny>) -> PyResult<DesiredImages> {
    if !value.is_instance_of::<PyList>() {
        let image = image_named("desired", value)?;
        return Ok(DesiredImages::regulation(image));
    }
    let mut timed = Vec::new();
    for (k, pair) in value.try_iter()?.enumerate() {
        let key = format!("desired[{k}]");
        let (t, image): (f64, Bound<'_, PyAny>) = pair?
            .extract()
            .map_err(|_| err(&key, "expected a (t, image) pair"))?;
        timed.push((t, image_named(&key, &image)?));
    }
    Ok(DesiredImages::tracking(timed))
}

/// `region`: four [u, v] corners.
fn region_of(value: &Bound<'_, PyAny>) -> PyResult<Vec<Point2<f64>>> {
    value
        .try_iter()
        .map_err(|_| err("region", "expected a list of [u, v] corners"))?
        .enumerate()
        .map(|(k, c)| {
            let key = format!("region[{k}]");
            let v = vector(&c?, &key).map_err(|e| named(value.py(), &key, e))?;
            match v[..] {
                [u, v] => Ok(Point2::new(u, v)),
                _ => Err(err(&key, "a corner is [u, v]")),
            }
        })
        .collect()
}

/// The target in F*: a picture's `region`, or a dot pattern's `target`; not both.
fn target_of(kw: &Kwargs<'_, '_>) -> PyResult<TargetInReference> {
    match (kw.region, kw.target) {
        (Some(r), None) => Ok(TargetInReference::Picture(region_of(r)?)),
        (None, Some(t)) => {
            let config: TargetConfig = section("target", t)?;
            Ok(TargetInReference::Dots(
                config.to_target(std::path::Path::new(".")),
            ))
        }
        (Some(_), Some(_)) => Err(err(
            "region",
            "give either region (a picture) or target (a dot pattern), not both",
        )),
        (None, None) => Err(err(
            "region",
            "give region (a picture's 4 corners in the reference) or target (a dot pattern)",
        )),
    }
}

/// The builder of `kw`, every value converted and named.
pub fn builder_of(kw: &Kwargs<'_, '_>) -> PyResult<ServoBuilder> {
    let dict = kw.intrinsics.and_then(|i| i.cast::<PyDict>().ok());
    let intrinsics: Intrinsics = match dict {
        Some(d) => section("intrinsics", d)?,
        None => {
            return Err(err(
                "intrinsics",
                "expected a dict of fx, fy, u0, v0, width, height",
            ))
        }
    };
    let mut b = ServoBuilder::new(intrinsics);
    let [features, control, estimator] = kw.sections;
    let mut features: FeaturesConfig = features
        .map(|d| section("features", d))
        .transpose()?
        .unwrap_or_default();
    if let Some(kind) = &kw.front_end {
        features.front_end = Some(
            serde_json::from_value(serde_json::Value::String(kind.clone()))
                .map_err(|e| err("front_end", e))?,
        );
    }
    b = b.features(features);
    if let Some(d) = control {
        b = b.control(section("control", d)?);
    }
    if let Some(d) = estimator {
        b = b.estimator(section("estimator", d)?);
    }
    if let Some(d) = kw.distortion {
        let v = vector(d, "distortion").map_err(|e| named(d.py(), "distortion", e))?;
        let k: [f64; 4] = v
            .try_into()
            .map_err(|_| err("distortion", "it is [k1, k2, p1, p2]"))?;
        b = b.lens(Distortion::from(k));
    }
    if let Some(r) = kw.rate_hz {
        b = b.rate_hz(r);
    }
    if let Some(s) = kw.seed {
        b = b.seed(s);
    }
    let reference = kw
        .reference
        .ok_or_else(|| err("reference", "F*, the reference image, is needed"))?;
    let reference = image_named("reference", reference)?;
    b = b.reference(reference, target_of(kw)?);
    let desired = kw
        .desired
        .ok_or_else(|| err("desired", "the desired image(s) are needed"))?;
    let mut desired = desired_of(desired)?;
    if let Some(s) = kw.shown {
        desired = desired.shown_after(images("shown", s)?);
    }
    b = b.desired(desired);
    if let Some(a) = kw.approach {
        b = b.approach(images("approach", a)?);
    }
    Ok(b)
}

/// The servo of `kw`; a refusal is a ServoError with the builder's message.
pub fn servo_of(py: Python<'_>, kw: &Kwargs<'_, '_>) -> PyResult<homography_servo::servo::Servo> {
    let builder = builder_of(kw)?;
    py.detach(move || builder.build())
        .map_err(|e| ServoError::new_err(chain(&e)))
}
