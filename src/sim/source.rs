//! Where the loops get feature pixels from, and the set-up they share: the reference image,
//! the desired images (teach by showing) and the [`VisualServo`] pipeline.

use crate::camera::Intrinsics;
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

/// Ideal features: the points projected with A, with optional seeded Gaussian noise.
#[derive(Debug, Clone)]
pub struct ProjectedFeatures {
    intrinsics: Intrinsics,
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
            points_world,
            noise,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl FeatureSource for ProjectedFeatures {
    fn observe(&mut self, t_wc: &Isometry3<f64>) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        let mut out = Vec::with_capacity(self.points_world.len());
        for (i, p) in self.points_world.iter().enumerate() {
            let px = self
                .intrinsics
                .project_world(t_wc, p)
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

/// What both loops need to build their pipeline.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ServoSetup<'a> {
    pub servo: &'a ServoConfig,
    pub desired: &'a DesiredMotion,
    pub frames: usize,
    pub frame_dt: f64,
    pub trajectory_half_window: usize,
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
    let mut shot = |pose: &Isometry3<f64>, which: &str| {
        source.observe(pose).map_err(|e| SimError::NotInView {
            which: which.to_string(),
            reason: e.reason,
        })
    };
    let reference_pixels = shot(reference_pose, "reference")?;
    shot(initial_pose, "initial")?;
    let desired_images = if setup.desired.is_tracking() {
        (0..=setup.frames)
            .map(|k| shot(&setup.desired.pose_at(k as f64 * setup.frame_dt), "desired"))
            .collect::<Result<Vec<_>, _>>()?
    } else {
        vec![shot(&setup.desired.pose_at(0.0), "desired")?]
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
