//! Where the loops get feature pixels from, and the set-up they share: the reference image,
//! the desired images (teach by showing) and the [`VisualServo`] pipeline.

use crate::camera::{Distortion, Intrinsics};
use crate::control::{ServoConfig, VisualServo};
use crate::na::{Isometry3, Point2, Point3};
use crate::outcome::Stage;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::{DesiredMotion, SimError};

/// Why features could not be measured in one image.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureLoss {
    /// What happened, in words (names the features).
    pub reason: String,
    /// `Some` when a stage failed (the renderer, say) rather than the features being out
    /// of view or undetectable; the run then ends as pipeline-failed.
    pub failed_stage: Option<Stage>,
}

impl FeatureLoss {
    /// The features are not visible or not detectable in this image.
    pub fn lost(reason: impl Into<String>) -> Self {
        Self {
            reason: reason.into(),
            failed_stage: None,
        }
    }

    /// A stage of the feature source failed.
    pub fn failed(stage: Stage, reason: impl Into<String>) -> Self {
        Self {
            reason: reason.into(),
            failed_stage: Some(stage),
        }
    }
}

/// Where the loop gets feature pixels from: the renderer plus the dot detector, or an ideal
/// projection of the known points (the fast mode and the tests' control).
pub trait FeatureSource {
    /// Pixels of every feature, in id order, seen by a camera with optical-frame pose `t_wc`.
    fn observe(&mut self, t_wc: &Isometry3<f64>) -> Result<Vec<Point2<f64>>, FeatureLoss>;

    /// Wall time spent rendering so far, seconds (the rest of `observe` is detection).
    fn render_seconds(&self) -> f64 {
        0.0
    }
}

/// Ideal features: the points projected with A (through the lens distortion, if any),
/// with optional seeded Gaussian noise.
#[derive(Debug, Clone)]
pub struct ProjectedFeatures {
    intrinsics: Intrinsics,
    distortion: Distortion,
    points_world: Vec<Point3<f64>>,
    noise: Option<Normal<f64>>,
    rng: ChaCha8Rng,
}

impl ProjectedFeatures {
    /// A projection of `points_world` with noise σ = `noise_px` (0 for none).
    pub fn new(
        intrinsics: Intrinsics,
        points_world: Vec<Point3<f64>>,
        noise_px: f64,
        seed: u64,
    ) -> Self {
        let noise = (noise_px.is_finite() && noise_px > 0.0)
            .then(|| Normal::new(0.0, noise_px).ok())
            .flatten();
        Self {
            intrinsics,
            distortion: Distortion::default(),
            points_world,
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// The same, seen through a lens with `distortion`.
    pub fn with_distortion(mut self, distortion: Distortion) -> Self {
        self.distortion = distortion;
        self
    }
}

impl FeatureSource for ProjectedFeatures {
    fn observe(&mut self, t_wc: &Isometry3<f64>) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        let mut out = Vec::with_capacity(self.points_world.len());
        for (i, p) in self.points_world.iter().enumerate() {
            let p_cam = t_wc.inverse_transform_point(p);
            let px = (p_cam.z > 0.0)
                .then(|| {
                    let m = p_cam.coords / p_cam.z;
                    self.intrinsics
                        .distorted_pixel_of_normalized(&m, &self.distortion)
                })
                .filter(|px| px.x.is_finite() && px.y.is_finite())
                .filter(|px| self.intrinsics.contains(px, 0.0))
                .ok_or_else(|| FeatureLoss::lost(format!("feature {i} is out of view")))?;
            out.push(match &self.noise {
                Some(n) => Point2::new(
                    px.x + n.sample(&mut self.rng),
                    px.y + n.sample(&mut self.rng),
                ),
                None => px,
            });
        }
        Ok(out)
    }
}

/// The true camera and what a real camera does to its measurements, shared by both beds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// The true intrinsics: what renders and projects (the controller's belief is
    /// `ServoConfig::intrinsics`).
    pub intrinsics: Intrinsics,
    /// The true lens distortion.
    pub distortion: Distortion,
    /// The distortion the controller believes; detections are undistorted with it (and
    /// the believed intrinsics) before the pipeline.
    pub believed_distortion: Distortion,
    /// Probability that a frame delivers no features.
    pub dropout_probability: f64,
    /// Captures averaged into the reference image.
    pub reference_captures: usize,
    /// Captures averaged into each desired image.
    pub desired_captures: usize,
}

impl CameraModel {
    /// A perfect camera with intrinsics `a`, believed exactly, one capture per image.
    pub fn ideal(a: Intrinsics) -> Self {
        Self {
            intrinsics: a,
            distortion: Distortion::default(),
            believed_distortion: Distortion::default(),
            dropout_probability: 0.0,
            reference_captures: 1,
            desired_captures: 1,
        }
    }
}

/// Detections undistorted with the believed intrinsics and distortion:
/// p = A undistort(A⁻¹ p_d). The identity when the believed distortion is zero.
pub(crate) struct Undistorted<'a> {
    pub inner: &'a mut (dyn FeatureSource + Send),
    pub believed: Intrinsics,
    pub lens: Distortion,
}

impl FeatureSource for Undistorted<'_> {
    fn observe(&mut self, t_wc: &Isometry3<f64>) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        let px = self.inner.observe(t_wc)?;
        if self.lens.is_zero() {
            return Ok(px);
        }
        px.iter()
            .enumerate()
            .map(|(i, p)| {
                self.believed.undistort_pixel(p, &self.lens).ok_or_else(|| {
                    FeatureLoss::lost(format!(
                        "feature {i} at ({:.1}, {:.1}) cannot be undistorted",
                        p.x, p.y
                    ))
                })
            })
            .collect()
    }

    fn render_seconds(&self) -> f64 {
        self.inner.render_seconds()
    }
}

/// Seeded dropped frames: with probability p a frame delivers no features.
#[derive(Debug, Clone)]
pub(crate) struct Dropout {
    probability: f64,
    rng: ChaCha8Rng,
    /// Frames dropped so far.
    pub dropped: usize,
}

impl Dropout {
    /// Dropouts with probability `p`, drawn from their own stream of `seed`.
    pub fn new(p: f64, seed: u64) -> Self {
        Self {
            probability: p,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x6472_6f70_6f75_7421),
            dropped: 0,
        }
    }

    /// The observation, or a dropped frame.
    pub fn apply(
        &mut self,
        t: f64,
        observed: Result<Vec<Point2<f64>>, FeatureLoss>,
    ) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        if self.probability <= 0.0 {
            return observed;
        }
        let draw: f64 = rand::Rng::gen(&mut self.rng);
        if draw < self.probability {
            self.dropped += 1;
            return Err(FeatureLoss::lost(format!("frame at t = {t:.3} s dropped")));
        }
        observed
    }
}

/// The average of `n` captures from `pose` (each with its own noise).
fn averaged(
    source: &mut dyn FeatureSource,
    pose: &Isometry3<f64>,
    n: usize,
) -> Result<Vec<Point2<f64>>, FeatureLoss> {
    let mut sum = source.observe(pose)?;
    for _ in 1..n {
        for (s, p) in sum.iter_mut().zip(source.observe(pose)?) {
            s.coords += p.coords;
        }
    }
    let k = n.max(1) as f64;
    Ok(sum
        .into_iter()
        .map(|p| Point2::from(p.coords / k))
        .collect())
}

/// What both loops need to build their pipeline.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ServoSetup<'a> {
    pub servo: &'a ServoConfig,
    pub desired: &'a DesiredMotion,
    pub frames: usize,
    pub frame_dt: f64,
    pub trajectory_half_window: usize,
    pub reference_captures: usize,
    pub desired_captures: usize,
}

impl<'a> ServoSetup<'a> {
    /// The set-up of a run of `frames` frames of `frame_dt` with `camera`'s captures.
    pub fn new(
        servo: &'a ServoConfig,
        desired: &'a DesiredMotion,
        (frames, frame_dt): (usize, f64),
        trajectory_half_window: usize,
        camera: &CameraModel,
    ) -> Self {
        Self {
            servo,
            desired,
            frames,
            frame_dt,
            trajectory_half_window,
            reference_captures: camera.reference_captures,
            desired_captures: camera.desired_captures,
        }
    }
}

/// Capture the reference image at `reference_pose`, check the initial view, render the
/// desired images (one for regulation, one per frame for tracking) and build the pipeline.
/// Returns it with the pixels of the first desired image.
pub(crate) fn prepare_servo(
    source: &mut dyn FeatureSource,
    reference_pose: &Isometry3<f64>,
    initial_pose: &Isometry3<f64>,
    setup: &ServoSetup<'_>,
) -> Result<(VisualServo, Vec<Point2<f64>>), SimError> {
    let mut shot = |pose: &Isometry3<f64>, which: &str, n: usize| {
        averaged(source, pose, n).map_err(|e| SimError::NotInView {
            which: which.to_string(),
            reason: e.reason,
        })
    };
    let reference_pixels = shot(reference_pose, "reference", setup.reference_captures)?;
    shot(initial_pose, "initial", 1)?;
    let n = setup.desired_captures;
    let desired_images = if setup.desired.is_tracking() {
        (0..=setup.frames)
            .map(|k| {
                shot(
                    &setup.desired.pose_at(k as f64 * setup.frame_dt),
                    "desired",
                    n,
                )
            })
            .collect::<Result<Vec<_>, _>>()?
    } else {
        vec![shot(&setup.desired.pose_at(0.0), "desired", n)?]
    };
    let mut servo = VisualServo::new(*setup.servo, reference_pixels)?;
    servo.set_desired_images(
        0.0,
        setup.frame_dt,
        &desired_images,
        setup.trajectory_half_window,
    )?;
    let first = desired_images.into_iter().next().unwrap_or_default();
    Ok((servo, first))
}
