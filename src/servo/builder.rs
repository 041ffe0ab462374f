//! A [`Servo`] built from what a user with a real camera has, without a scenario: the
//! believed intrinsics (and lens), the reference image F* with the target in it, the
//! desired images, the front end and the law's settings.
//!
//! The settings are the scenario's own sections ([`FeaturesConfig`] for `[features]`,
//! [`ControlConfig`] for `[control]`, [`EstimatorConfig`] for `[estimator]`), so one name
//! has one meaning and every default is defined once; the camera period defaults to
//! `camera.rate_hz`'s, the smoother to `desired.smoother_window_frames`'s, the RANSAC seed
//! to `sim.seed`'s.
//!
//! The set-up is the simulator's (`sim::source::prepare_servo`), fed images instead of
//! poses:
//! - a picture's front end is built on F* and the region of the target there (its four
//!   corners in order, pixels as the camera sees them). The virtual feature points are the
//!   region's centre p₁* (where its diagonals cross: the image of the centre of a planar
//!   quadrilateral's, under any homography) then its corners, all undistorted with the
//!   believed lens;
//! - the dots' front end is the detector on F*, and their undistorted pixels are p_i*;
//! - the desired images are tracked in order from F* by a teaching front end, a copy of the
//!   run's ([`FrontEnd::boxed_clone`]), so the run's front end is untouched. Images shown
//!   before the desired ones carry the teaching front end to a desired view beyond its
//!   basin from F*, as the simulator's teaching path does;
//! - images of the approach (from F* to where the servo starts) carry the run's front end
//!   there; the last is checked to show enough of the target, as a run's start is.

use image::RgbaImage;

use super::image_in::{check_size, ImageError};
use super::setup::{picture_config, picture_front_end, servo_config, smoother_half_window};
use super::{undistort_measurement, undistort_pixels, Servo, ServoParts};
use crate::camera::{CameraError, Distortion, Intrinsics};
use crate::control::{
    EstimatorConfig, InitialDepth, Observation, ServoConfig, ServoError, VisualServo,
};
use crate::features::dots::DotsFrontEnd;
use crate::features::front_end::{polygon_area, FrontEnd, Region, TrackError};
use crate::features::raster::Gray;
use crate::features::{FeatureConfig, FeatureDetector};
use crate::na::Point2;
use crate::pattern::Target;
use crate::scenario::{CameraConfig, ControlConfig, DesiredConfig, FeaturesConfig, SimConfig};

/// What the target is and where it lies in the reference image.
#[derive(Debug, Clone, PartialEq)]
pub enum TargetInReference {
    /// A picture: the corners of its region in F*, in order around it (either
    /// orientation), pixels as the camera sees them (distorted by the lens, if any).
    Picture(Vec<Point2<f64>>),
    /// A dot pattern as printed: its layout, side and dot radius (`pattern`, `size_m`,
    /// `dot_radius_m`; its pose is not used). The detector finds the dots in F* itself.
    Dots(Target),
}

/// The desired images: regulation to one image, or tracking a timed sequence, each
/// reached from F* through the images shown before it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DesiredImages {
    /// Images tracked in order from F* before the first desired image, not desired
    /// themselves: a desired view far from F* reached in steps inside the front end's
    /// basin (teach by showing).
    pub shown: Vec<RgbaImage>,
    /// The desired images and their times t_k, seconds, in the clock of
    /// [`Servo::update`], evenly spaced (t_k = t_0 + k Δ): the desired trajectory is
    /// sampled at that spacing. One image is regulation (its time then does not matter).
    pub timed: Vec<(f64, RgbaImage)>,
}

impl DesiredImages {
    /// Regulation towards `image`.
    pub fn regulation(image: RgbaImage) -> Self {
        Self {
            shown: Vec::new(),
            timed: vec![(0.0, image)],
        }
    }

    /// Tracking the images `timed` (t_k, image_k), tracked in order from F*.
    pub fn tracking(timed: Vec<(f64, RgbaImage)>) -> Self {
        Self {
            shown: Vec::new(),
            timed,
        }
    }

    /// The same desired images, reached from F* through `shown` first.
    pub fn shown_after(mut self, shown: Vec<RgbaImage>) -> Self {
        self.shown = shown;
        self
    }
}

/// Why a servo could not be built; each names the value at fault.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    /// The believed intrinsics are not usable.
    #[error("the believed intrinsics ({intrinsics}): {source}")]
    Intrinsics {
        /// The intrinsics given.
        intrinsics: Intrinsics,
        /// What is wrong with them.
        #[source]
        source: CameraError,
    },
    /// A number handed in is not usable.
    #[error("{what} = {value} is not usable: {why}")]
    Value {
        /// Which value (the scenario's key where there is one).
        what: &'static str,
        /// Its value, as text.
        value: String,
        /// What it should be.
        why: String,
    },
    /// Something the servo needs was not given.
    #[error("no {what}: {how}")]
    Missing {
        /// What is missing.
        what: &'static str,
        /// How to give it.
        how: &'static str,
    },
    /// An image does not fit the camera.
    #[error("{which}: {source}")]
    Image {
        /// Which image ("the reference image", "desired image 2", ...).
        which: String,
        /// Why.
        #[source]
        source: ImageError,
    },
    /// The picture's region in F* is not a usable quadrilateral.
    #[error("the region {corners:?} in the reference image: {why}")]
    Region {
        /// The corners given, pixels.
        corners: Vec<[f64; 2]>,
        /// What is wrong.
        why: String,
    },
    /// The front end could not be built on F*, or could not track an image.
    #[error("{which}, {front_end} front end: {source}")]
    Track {
        /// Which image.
        which: String,
        /// The front end's name.
        front_end: &'static str,
        /// What it reported (the counts found and needed).
        #[source]
        source: TrackError,
    },
    /// The pipeline refused its settings or an image measured.
    #[error("{which}: {source}")]
    Pipeline {
        /// What it was given.
        which: String,
        /// Why.
        #[source]
        source: ServoError,
    },
}

/// Builds a [`Servo`] for a real camera: see the module documentation.
#[derive(Debug, Clone)]
pub struct ServoBuilder {
    believed: Intrinsics,
    lens: Distortion,
    frame_dt: f64,
    features: FeaturesConfig,
    control: ControlConfig,
    estimator: EstimatorConfig,
    seed: u64,
    smoother_window_frames: u32,
    reference: Option<(RgbaImage, TargetInReference)>,
    approach: Vec<RgbaImage>,
    desired: Option<DesiredImages>,
}

/// What the set-up builds before the desired images: the run's front end on F* and the
/// pipeline on the reference pixels.
struct Start {
    front_end: Box<dyn FrontEnd>,
    pipeline: VisualServo,
}

impl ServoBuilder {
    /// A builder for a camera believed to have `believed` (the image size included), with
    /// every setting at its scenario default.
    pub fn new(believed: Intrinsics) -> Self {
        Self {
            believed,
            lens: Distortion::default(),
            frame_dt: 1.0 / CameraConfig::default().rate_hz,
            features: FeaturesConfig::default(),
            control: ControlConfig::default(),
            estimator: EstimatorConfig::default(),
            seed: SimConfig::default().seed,
            smoother_window_frames: DesiredConfig::default().smoother_window_frames,
            reference: None,
            approach: Vec::new(),
            desired: None,
        }
    }

    /// The lens the controller believes in (`calibration.distortion`): measured pixels
    /// are undistorted through it, the direct trackers warp through it.
    pub fn lens(mut self, lens: Distortion) -> Self {
        self.lens = lens;
        self
    }

    /// The camera rate, Hz (`camera.rate_hz`): the nominal period 1/rate over which eq. 15
    /// is integrated after each image.
    pub fn rate_hz(mut self, rate_hz: f64) -> Self {
        self.frame_dt = 1.0 / rate_hz;
        self
    }

    /// `[features]`: the front end and its settings.
    pub fn features(mut self, features: FeaturesConfig) -> Self {
        self.features = features;
        self
    }

    /// `[control]`: the law, K_ω, K_v, the prior normal, the classic laws' depth source.
    pub fn control(mut self, control: ControlConfig) -> Self {
        self.control = control;
        self
    }

    /// `[estimator]`: eq. 15's settings; ẑ₁*(0) must be given in metres (`z_hat0`): a
    /// ratio to the true depth needs a truth a real camera does not have.
    pub fn estimator(mut self, estimator: EstimatorConfig) -> Self {
        self.estimator = estimator;
        self
    }

    /// The seed of the pipeline's RANSAC (`sim.seed`).
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// The desired-trajectory smoother's window, frames (`desired.smoother_window_frames`).
    pub fn smoother_window_frames(mut self, frames: u32) -> Self {
        self.smoother_window_frames = frames;
        self
    }

    /// The reference image F* and where the target is in it.
    pub fn reference(mut self, image: RgbaImage, target: TargetInReference) -> Self {
        self.reference = Some((image, target));
        self
    }

    /// Images from F* to where the servo starts, in order: they carry the run's front end
    /// there (for a start beyond its basin from F*); the last must show enough of the
    /// target. None (the default): the first image handed to [`Servo::update`] is tracked
    /// from F*.
    pub fn approach(mut self, images: Vec<RgbaImage>) -> Self {
        self.approach = images;
        self
    }

    /// The desired images.
    pub fn desired(mut self, desired: DesiredImages) -> Self {
        self.desired = Some(desired);
        self
    }

    /// The servo: every value checked, the front end built on F*, the desired images
    /// tracked, the approach followed.
    pub fn build(self) -> Result<Servo, BuildError> {
        self.check_camera()?;
        let (reference, target) = self.reference.as_ref().ok_or(BuildError::Missing {
            what: "reference image",
            how: "give F* and the target in it (ServoBuilder::reference)",
        })?;
        let desired = self.desired.as_ref().ok_or(BuildError::Missing {
            what: "desired image",
            how: "give one for regulation or a timed list for tracking (ServoBuilder::desired)",
        })?;
        self.check_image("the reference image", reference)?;
        let (t0, dt) = desired_timing(&desired.timed, self.frame_dt)?;
        let config = self.servo_config()?;
        let mut start = match target {
            TargetInReference::Picture(corners) => {
                self.picture_start(config, reference, corners)?
            }
            TargetInReference::Dots(dots) => self.dots_start(config, reference, dots)?,
        };
        let observations = self.teach(&start, desired)?;
        self.carry(&mut start)?;
        let half_window = smoother_half_window(self.smoother_window_frames);
        start
            .pipeline
            .set_desired_observations(t0, dt, &observations, half_window)
            .map_err(|source| BuildError::Pipeline {
                which: "the desired images".into(),
                source,
            })?;
        Servo::new(ServoParts {
            front_end: start.front_end,
            pipeline: start.pipeline,
            believed: self.believed,
            lens: self.lens,
            frame_dt: self.frame_dt,
        })
        .map_err(|e| BuildError::Value {
            what: "the camera period",
            value: self.frame_dt.to_string(),
            why: e.to_string(),
        })
    }

    /// The intrinsics, the lens and the period must be finite (and A invertible).
    fn check_camera(&self) -> Result<(), BuildError> {
        self.believed
            .validate()
            .map_err(|source| BuildError::Intrinsics {
                intrinsics: self.believed,
                source,
            })?;
        if !self.lens.is_finite() {
            return Err(BuildError::Value {
                what: "the believed lens (calibration.distortion)",
                value: format!("{:?}", <[f64; 4]>::from(self.lens)),
                why: "every coefficient must be finite".into(),
            });
        }
        if !(self.frame_dt.is_finite() && self.frame_dt > 0.0) {
            return Err(BuildError::Value {
                what: "camera.rate_hz",
                value: (1.0 / self.frame_dt).to_string(),
                why: "it must be a positive, finite number of images per second".into(),
            });
        }
        Ok(())
    }

    /// `image` must be the camera's size, and not empty.
    fn check_image(&self, which: &str, image: &RgbaImage) -> Result<(), BuildError> {
        check_size(image, (self.believed.width, self.believed.height)).map_err(|source| {
            BuildError::Image {
                which: which.to_string(),
                source,
            }
        })
    }

    /// The pipeline's settings: ẑ₁*(0) must be an absolute depth.
    fn servo_config(&self) -> Result<ServoConfig, BuildError> {
        match self.estimator.initial_depth() {
            InitialDepth::Absolute(z) if z.is_finite() && z > 0.0 => {}
            InitialDepth::Absolute(z) => {
                return Err(BuildError::Value {
                    what: "estimator.z_hat0",
                    value: z.to_string(),
                    why: "ẑ₁*(0) must be a positive depth in metres".into(),
                })
            }
            InitialDepth::Ratio(r) => {
                return Err(BuildError::Value {
                    what: "estimator.z_hat0",
                    value: format!("none (z_hat0_ratio {r})"),
                    why: "give ẑ₁*(0) in metres: a ratio to the true depth needs the truth, \
                          which a real camera does not have"
                        .into(),
                })
            }
        }
        Ok(servo_config(
            self.believed,
            &self.control,
            self.estimator,
            None,
        ))
    }

    /// The front end kind for the target, as `features.front_end` or the target's default.
    fn front_end_kind(&self, picture: bool) -> Result<crate::scenario::FrontEndKind, BuildError> {
        self.features
            .front_end_for(picture)
            .map_err(|why| BuildError::Value {
                what: "features.front_end",
                value: self
                    .features
                    .front_end
                    .map_or("the default".into(), |k| format!("\"{}\"", k.name())),
                why,
            })
    }

    /// A picture's run front end on F* and its region, and the pipeline on the virtual
    /// points (the region's centre, then its corners, undistorted).
    fn picture_start(
        &self,
        config: ServoConfig,
        reference: &RgbaImage,
        corners: &[Point2<f64>],
    ) -> Result<Start, BuildError> {
        let kind = self.front_end_kind(true)?;
        let size = (self.believed.width, self.believed.height);
        check_region(corners, &self.believed)?;
        let virtual_reference = virtual_points(corners, &self.believed, &self.lens)?;
        let grey = Gray::from_rgba(reference);
        let lens = (self.believed, self.lens);
        let front_end =
            picture_front_end(kind, &self.features, lens, &grey, corners).map_err(|source| {
                BuildError::Track {
                    which: "the reference image".into(),
                    front_end: kind.name(),
                    source,
                }
            })?;
        let picture = picture_config(&self.features, self.seed, size);
        let pipeline =
            VisualServo::for_picture(config, virtual_reference, picture).map_err(|source| {
                BuildError::Pipeline {
                    which: "the settings".into(),
                    source,
                }
            })?;
        Ok(Start {
            front_end,
            pipeline,
        })
    }

    /// The dots' front end on F* (the detector through the believed lens), and the
    /// pipeline on their undistorted pixels.
    fn dots_start(
        &self,
        config: ServoConfig,
        reference: &RgbaImage,
        dots: &Target,
    ) -> Result<Start, BuildError> {
        let kind = self.front_end_kind(false)?;
        let bad_target = |why: String| BuildError::Value {
            what: "the dot pattern",
            value: format!(
                "{} (size_m {}, dot_radius_m {})",
                crate::scenario::schema_name(&dots.pattern),
                dots.size_m,
                dots.dot_radius_m
            ),
            why,
        };
        dots.validate().map_err(|e| bad_target(e.to_string()))?;
        if dots.dot_count() < 4 {
            return Err(bad_target(
                "the servo needs a pattern of at least 4 dots".into(),
            ));
        }
        let mut detector = FeatureDetector::new(FeatureConfig::default())
            .map_err(|e| bad_target(e.to_string()))?;
        detector.set_lens(self.believed, self.lens);
        let front_end =
            DotsFrontEnd::on_reference(detector, dots.clone(), reference).map_err(|source| {
                BuildError::Track {
                    which: "the reference image".into(),
                    front_end: kind.name(),
                    source,
                }
            })?;
        let pixels = undistort_pixels(front_end.reference(), &self.believed, &self.lens).map_err(
            |(id, p)| BuildError::Value {
                what: "a dot of the reference image",
                value: format!("dot {id} at ({:.1}, {:.1})", p.x, p.y),
                why: "it cannot be undistorted with the believed lens".into(),
            },
        )?;
        let pipeline = VisualServo::new(config, pixels).map_err(|source| BuildError::Pipeline {
            which: "the settings".into(),
            source,
        })?;
        Ok(Start {
            front_end: Box::new(front_end),
            pipeline,
        })
    }

    /// The desired images' observations, tracked in order from F* (the shown images
    /// first) by a copy of the run's front end.
    fn teach(
        &self,
        start: &Start,
        desired: &DesiredImages,
    ) -> Result<Vec<Observation>, BuildError> {
        let mut teacher = start.front_end.boxed_clone();
        for (k, image) in desired.shown.iter().enumerate() {
            self.observe(
                &mut teacher,
                &start.pipeline,
                &format!("shown image {k}"),
                image,
            )?;
        }
        desired
            .timed
            .iter()
            .enumerate()
            .map(|(k, (_, image))| {
                let which = format!("desired image {k}");
                self.observe(&mut teacher, &start.pipeline, &which, image)
            })
            .collect()
    }

    /// The run's front end carried along the approach images; the last must show enough
    /// of the target for the pipeline.
    fn carry(&self, start: &mut Start) -> Result<(), BuildError> {
        let mut last = None;
        for (k, image) in self.approach.iter().enumerate() {
            let which = format!("approach image {k}");
            let seen = self.observe(&mut start.front_end, &start.pipeline, &which, image)?;
            last = Some((which, seen));
        }
        match last {
            Some((which, seen)) => match start.pipeline.inspect(&seen) {
                Ok(_) => Ok(()),
                Err(source) => Err(BuildError::Pipeline { which, source }),
            },
            None => Ok(()),
        }
    }

    /// `image` (named `which`) tracked by `front_end`, undistorted, as the pipeline's
    /// observation.
    fn observe(
        &self,
        front_end: &mut Box<dyn FrontEnd>,
        pipeline: &VisualServo,
        which: &str,
        image: &RgbaImage,
    ) -> Result<Observation, BuildError> {
        self.check_image(which, image)?;
        let name = front_end.name();
        let lost = |source| BuildError::Track {
            which: which.to_string(),
            front_end: name,
            source,
        };
        let measured = front_end.track_rgba(image, None).map_err(lost)?;
        let m = undistort_measurement(measured, &self.believed, &self.lens).map_err(|(_, p)| {
            BuildError::Value {
                what: "a measured pixel",
                value: format!("({:.1}, {:.1}) in {which}", p.x, p.y),
                why: "it cannot be undistorted with the believed lens".into(),
            }
        })?;
        Ok(match pipeline.is_picture() {
            true => Observation::Picture(m),
            false => Observation::Dots(m.current),
        })
    }
}

/// The desired trajectory's (t₀, Δ) from the desired images' times: evenly spaced and
/// increasing, Δ = (t_last − t₀)/(n − 1); one image (regulation) takes Δ = `frame_dt`.
fn desired_timing(timed: &[(f64, RgbaImage)], frame_dt: f64) -> Result<(f64, f64), BuildError> {
    let bad = |value: String, why: &str| BuildError::Value {
        what: "the desired images' times",
        value,
        why: why.to_string(),
    };
    let times: Vec<f64> = timed.iter().map(|(t, _)| *t).collect();
    match times[..] {
        [] => Err(bad("[]".into(), "give at least one desired image")),
        [t0] if t0.is_finite() => Ok((t0, frame_dt)),
        [t0, .., t_last] => {
            let dt = (t_last - t0) / (times.len() - 1) as f64;
            let even = times
                .iter()
                .enumerate()
                .all(|(k, t)| t.is_finite() && (t - (t0 + k as f64 * dt)).abs() <= 1e-6 * dt.abs());
            match even && dt.is_finite() && dt > 0.0 {
                true => Ok((t0, dt)),
                false => Err(bad(
                    format!("{times:?}"),
                    "they must be finite, increasing and evenly spaced (t_k = t_0 + k Δ)",
                )),
            }
        }
        _ => Err(bad(format!("{times:?}"), "times must be finite")),
    }
}

/// The region must have four finite corners spanning an area, and overlap the image of
/// `camera` (pixel centres at integers: the image spans −0.5 … width − 0.5). Corners may
/// lie outside the image, as those of a picture larger than the view do: the front end
/// tracks the part inside.
fn check_region(corners: &[Point2<f64>], camera: &Intrinsics) -> Result<(), BuildError> {
    let bad = |why: String| BuildError::Region {
        corners: corners.iter().map(|p| [p.x, p.y]).collect(),
        why,
    };
    if corners.len() != 4 {
        return Err(bad(format!(
            "{} corners given; a region has 4 (the picture's corners, in order)",
            corners.len()
        )));
    }
    if let Some((i, p)) = corners
        .iter()
        .enumerate()
        .find(|(_, p)| !(p.x.is_finite() && p.y.is_finite()))
    {
        return Err(bad(format!("corner {i} ({}, {}) is not finite", p.x, p.y)));
    }
    if Region::new(corners).is_none() {
        return Err(bad("its corners span no area".into()));
    }
    if polygon_area(&clipped_to_image(corners, camera)).abs() <= 0.0 {
        return Err(bad(format!(
            "it lies outside the {}×{} image",
            camera.width, camera.height
        )));
    }
    Ok(())
}

/// The polygon `vertices` clipped to the image of `camera` (Sutherland–Hodgman against
/// the four edges x = −0.5, x = width − 0.5, y = −0.5, y = height − 0.5).
fn clipped_to_image(vertices: &[Point2<f64>], camera: &Intrinsics) -> Vec<Point2<f64>> {
    let (x1, y1) = (camera.width as f64 - 0.5, camera.height as f64 - 0.5);
    // Each edge as (axis, bound, keep the side below the bound).
    let edges = [
        (0, -0.5, false),
        (0, x1, true),
        (1, -0.5, false),
        (1, y1, true),
    ];
    let mut poly = vertices.to_vec();
    for (axis, bound, below) in edges {
        let inside = |p: &Point2<f64>| (p[axis] <= bound) == below || p[axis] == bound;
        let mut out = Vec::with_capacity(poly.len() + 1);
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            if inside(&a) {
                out.push(a);
            }
            if inside(&a) != inside(&b) {
                let s = (bound - a[axis]) / (b[axis] - a[axis]);
                out.push(a + (b - a) * s);
            }
        }
        poly = out;
    }
    poly
}

/// The virtual points p_v* of a region: its corners undistorted with the believed lens
/// (as given under a zero lens), preceded by the crossing of their diagonals (c₀c₂ and c₁c₃), the picture's centre p₁*.
fn virtual_points(
    corners: &[Point2<f64>],
    believed: &Intrinsics,
    lens: &Distortion,
) -> Result<Vec<Point2<f64>>, BuildError> {
    let bad = |why: String| BuildError::Region {
        corners: corners.iter().map(|p| [p.x, p.y]).collect(),
        why,
    };
    let ideal = match lens.is_zero() {
        true => corners.to_vec(),
        false => undistort_pixels(corners, believed, lens).map_err(|(i, _)| {
            bad(format!(
                "corner {i} cannot be undistorted with the believed lens"
            ))
        })?,
    };
    let centre = diagonal_crossing(&ideal).ok_or_else(|| {
        bad("its diagonals do not cross inside it (not a convex quadrilateral)".into())
    })?;
    let mut points = vec![centre];
    points.extend(ideal);
    Ok(points)
}

/// Where the diagonals c₀c₂ and c₁c₃ of a quadrilateral cross: c₀ + s (c₂ − c₀) with
/// s = ((c₁ − c₀) × (c₃ − c₁)) / ((c₂ − c₀) × (c₃ − c₁)), `None` unless 0 < s < 1 and the
/// crossing lies strictly inside both diagonals (a convex quadrilateral).
fn diagonal_crossing(c: &[Point2<f64>]) -> Option<Point2<f64>> {
    let cross = |a: crate::na::Vector2<f64>, b: crate::na::Vector2<f64>| a.x * b.y - a.y * b.x;
    let (d0, d1) = (c[2] - c[0], c[3] - c[1]);
    let denom = cross(d0, d1);
    if denom == 0.0 || !denom.is_finite() {
        return None;
    }
    let s = cross(c[1] - c[0], d1) / denom;
    let u = cross(c[1] - c[0], d0) / denom;
    let inside = |x: f64| x > 0.0 && x < 1.0;
    (inside(s) && inside(u)).then(|| c[0] + d0 * s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::na::Vector2;

    fn square() -> Vec<Point2<f64>> {
        vec![
            Point2::new(100.0, 100.0),
            Point2::new(300.0, 100.0),
            Point2::new(300.0, 300.0),
            Point2::new(100.0, 300.0),
        ]
    }

    /// The crossing of a square's diagonals is its centre; of a projected square, the
    /// projection of the centre (a homography keeps incidences); a bow tie has none.
    #[test]
    fn the_centre_is_where_the_diagonals_cross() {
        let c = diagonal_crossing(&square()).unwrap();
        assert!((c - Point2::new(200.0, 200.0)).norm() < 1e-12);
        let h = crate::na::Matrix3::new(1.1, 0.2, 5.0, -0.1, 0.9, 3.0, 1e-4, -2e-4, 1.0);
        let map = |p: &Point2<f64>| {
            let q = h * p.to_homogeneous();
            Point2::new(q.x / q.z, q.y / q.z)
        };
        let warped: Vec<_> = square().iter().map(map).collect();
        let c = diagonal_crossing(&warped).unwrap();
        assert!((c - map(&Point2::new(200.0, 200.0))).norm() < 1e-9, "{c}");
        let mut bow = square();
        bow.swap(1, 2);
        assert!(diagonal_crossing(&bow).is_none());
    }

    #[test]
    fn a_region_needs_four_corners_overlapping_the_image() {
        let vga = Intrinsics::centered(800.0, 640, 480);
        let e = check_region(&square()[..3], &vga).unwrap_err();
        assert!(e.to_string().contains("3 corners given"), "{e}");
        let far: Vec<_> = square()
            .iter()
            .map(|p| p + Vector2::new(900.0, 0.0))
            .collect();
        let e = check_region(&far, &vga).unwrap_err();
        assert!(
            e.to_string().contains("lies outside the 640×480 image"),
            "{e}"
        );
        assert!(e.to_string().contains("[1000.0, 100.0]"), "{e}");
        // Partly outside, as a picture larger than the view: accepted.
        let mut part = square();
        part[1] = Point2::new(700.0, -50.0);
        assert!(check_region(&part, &vga).is_ok());
        let mut nan = square();
        nan[0].x = f64::NAN;
        let e = check_region(&nan, &vga).unwrap_err();
        assert!(
            e.to_string().contains("corner 0 (NaN, 100) is not finite"),
            "{e}"
        );
        let flat = vec![Point2::new(1.0, 1.0); 4];
        let e = check_region(&flat, &vga).unwrap_err();
        assert!(e.to_string().contains("no area"), "{e}");
        assert!(check_region(&square(), &vga).is_ok());
    }

    /// Clipping keeps a region inside the image whole and cuts one across its edge.
    #[test]
    fn clipping_to_the_image_cuts_at_its_edges() {
        let vga = Intrinsics::centered(800.0, 640, 480);
        assert!((polygon_area(&clipped_to_image(&square(), &vga)).abs() - 40_000.0).abs() < 1e-9);
        let across: Vec<_> = square()
            .iter()
            .map(|p| p - Vector2::new(200.0, 0.0))
            .collect();
        // x from −100 to 100, kept from −0.5: 100.5 × 200 px².
        let area = polygon_area(&clipped_to_image(&across, &vga)).abs();
        assert!((area - 100.5 * 200.0).abs() < 1e-9, "{area}");
    }

    /// The virtual points are the centre then the corners, through a zero lens unchanged.
    #[test]
    fn virtual_points_are_the_centre_then_the_corners() {
        let a = Intrinsics::centered(800.0, 640, 480);
        let v = virtual_points(&square(), &a, &Distortion::default()).unwrap();
        assert_eq!(v.len(), 5);
        assert!((v[0] - Point2::new(200.0, 200.0)).norm() < 1e-12);
        assert_eq!(&v[1..], &square()[..]);
    }

    #[test]
    fn desired_times_must_be_evenly_spaced() {
        let img = || RgbaImage::new(1, 1);
        let even = vec![(1.0, img()), (1.5, img()), (2.0, img())];
        assert_eq!(desired_timing(&even, 0.1).unwrap(), (1.0, 0.5));
        assert_eq!(desired_timing(&[(3.0, img())], 0.1).unwrap(), (3.0, 0.1));
        let uneven = vec![(0.0, img()), (0.1, img()), (0.5, img())];
        let e = desired_timing(&uneven, 0.1).unwrap_err();
        assert!(e.to_string().contains("[0.0, 0.1, 0.5]"), "{e}");
        let back = vec![(1.0, img()), (0.0, img())];
        assert!(desired_timing(&back, 0.1).is_err());
        assert!(desired_timing(&[], 0.1).is_err());
        assert!(desired_timing(&[(f64::NAN, img())], 0.1).is_err());
    }

    #[test]
    fn a_ratio_for_the_initial_depth_is_refused() {
        let b = ServoBuilder::new(Intrinsics::centered(800.0, 640, 480));
        let e = b.servo_config().unwrap_err();
        assert!(e.to_string().contains("estimator.z_hat0"), "{e}");
        let b = b.estimator(EstimatorConfig {
            z_hat0: Some(0.4),
            ..Default::default()
        });
        assert_eq!(
            b.servo_config().unwrap().estimator.initial_depth(),
            InitialDepth::Absolute(0.4)
        );
    }

    #[test]
    fn non_finite_intrinsics_and_rates_are_refused_by_name() {
        let mut a = Intrinsics::centered(800.0, 640, 480);
        a.fx = f64::NAN;
        let e = ServoBuilder::new(a).check_camera().unwrap_err();
        assert!(e.to_string().contains("believed intrinsics"), "{e}");
        let b = ServoBuilder::new(Intrinsics::centered(800.0, 640, 480));
        let e = b.clone().rate_hz(0.0).check_camera().unwrap_err();
        assert!(e.to_string().contains("camera.rate_hz = 0"), "{e}");
        assert!(b.rate_hz(f64::NAN).check_camera().is_err());
    }
}
