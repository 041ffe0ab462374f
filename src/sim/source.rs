//! Where the loops get feature pixels from, and the set-up they share: the reference image,
//! the desired images (teach by showing) and the [`VisualServo`] pipeline.

use crate::camera::{Distortion, Intrinsics};
use crate::control::{ServoConfig, VisualServo};
use crate::features::FeatureError;
use crate::na::{Isometry3, Point2, Point3};
use crate::occlusion::{HiddenDot, Occlusion};
use crate::outcome::Stage;
use crate::render::{RenderConfig, RenderError};
use crate::robot::VisualInstance;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use super::{DesiredMotion, SimError};

/// What the camera looks at in one frame: where it is, and the arm's visuals where the
/// physics put them (empty for the target alone: the free-flying bed, the reference and
/// desired images).
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    /// Pose of the optical frame in the world.
    pub t_wc: Isometry3<f64>,
    /// Bodies that may stand between the camera and the target.
    pub visuals: &'a [VisualInstance],
}

impl View<'static> {
    /// The target alone, seen from `t_wc`.
    pub fn target_only(t_wc: Isometry3<f64>) -> Self {
        Self { t_wc, visuals: &[] }
    }
}

/// Why features could not be measured in one image.
#[derive(Debug, thiserror::Error)]
pub enum FeatureLoss {
    /// A feature does not project into the image.
    #[error("feature {id} is out of view")]
    OutOfView {
        /// The feature's id.
        id: usize,
    },
    /// Links of the arm stand between the camera and some dots.
    #[error("{}", describe_hidden(hidden))]
    Occluded {
        /// The dots hidden, in id order, each with the link in the way.
        hidden: Vec<HiddenDot>,
        /// What the detector reported on the image (none for the ideal projection).
        #[source]
        detector: Option<FeatureError>,
    },
    /// The detector found no usable set of dots.
    #[error(transparent)]
    Undetected(FeatureError),
    /// The camera delivered no image this frame (seeded dropout).
    #[error("frame at t = {t:.3} s dropped")]
    Dropped {
        /// Capture time, seconds.
        t: f64,
    },
    /// A detection lies where the believed lens model cannot be inverted.
    #[error("feature {id} at ({:.1}, {:.1}) cannot be undistorted", pixel.x, pixel.y)]
    NotUndistortable {
        /// The feature's id.
        id: usize,
        /// The detected pixel.
        pixel: Point2<f64>,
    },
    /// The renderer failed: a stage failure, not a loss of features.
    #[error(transparent)]
    Render(RenderError),
    /// A feature source of the caller's own lost its features.
    #[error(transparent)]
    Source(Box<dyn std::error::Error + Send + Sync>),
}

impl FeatureLoss {
    /// The stage that failed, when this is a failure (the run then ends as
    /// pipeline-failed) rather than features out of view, hidden or undetectable.
    pub fn failed_stage(&self) -> Option<Stage> {
        matches!(self, FeatureLoss::Render(_)).then_some(Stage::Render)
    }

    /// Whether the features are hidden by the arm (the run ends as features-occluded).
    pub fn is_occlusion(&self) -> bool {
        matches!(self, FeatureLoss::Occluded { .. })
    }
}

/// "dots 1, 2 hidden behind link `wrist`; dot 3 partly hidden behind link `flange`".
fn describe_hidden(hidden: &[HiddenDot]) -> String {
    let mut groups: Vec<(&str, bool, Vec<usize>)> = Vec::new();
    for h in hidden {
        match groups.iter_mut().find(|g| g.0 == h.link && g.1 == h.centre) {
            Some(g) => g.2.push(h.id),
            None => groups.push((&h.link, h.centre, vec![h.id])),
        }
    }
    let parts: Vec<String> = groups
        .iter()
        .map(|(link, centre, ids)| {
            let ids: Vec<String> = ids.iter().map(|i| i.to_string()).collect();
            format!(
                "{} {} {}hidden behind link `{link}`",
                if ids.len() == 1 { "dot" } else { "dots" },
                ids.join(", "),
                if *centre { "" } else { "partly " },
            )
        })
        .collect();
    parts.join("; ")
}

/// Where the loop gets feature pixels from: the renderer plus the dot detector, or an ideal
/// projection of the known points (the fast mode and the tests' control).
pub trait FeatureSource {
    /// Pixels of every feature, in id order, in the camera `view`. A source draws or
    /// tests the view's visuals so that dots they hide are not seen.
    fn observe(&mut self, view: &View<'_>) -> Result<Vec<Point2<f64>>, FeatureLoss>;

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
    /// The field of view, for the visuals that may hide points.
    occlusion: Occlusion,
}

/// The near distance of the field of view, metres: the renderer's near clipping distance,
/// so that both sources see the same bodies.
pub(crate) fn near_m() -> f64 {
    RenderConfig::default().near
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
            occlusion: Occlusion::new(&intrinsics, &Distortion::default(), near_m()),
        }
    }

    /// The same, seen through a lens with `distortion`.
    pub fn with_distortion(mut self, distortion: Distortion) -> Self {
        self.distortion = distortion;
        self.occlusion = Occlusion::new(&self.intrinsics, &distortion, near_m());
        self
    }
}

impl FeatureSource for ProjectedFeatures {
    /// Every point projected (out of view: an error), then the lines of sight the view's
    /// visuals block (occluded: an error).
    fn observe(&mut self, view: &View<'_>) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        let t_wc = &view.t_wc;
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
                .ok_or(FeatureLoss::OutOfView { id: i })?;
            out.push(match &self.noise {
                Some(n) => Point2::new(
                    px.x + n.sample(&mut self.rng),
                    px.y + n.sample(&mut self.rng),
                ),
                None => px,
            });
        }
        let in_view = self.occlusion.in_view(t_wc, view.visuals);
        let hidden = self
            .occlusion
            .hidden_points(t_wc, &self.points_world, &in_view);
        if !hidden.is_empty() {
            return Err(FeatureLoss::Occluded {
                hidden,
                detector: None,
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
    fn observe(&mut self, view: &View<'_>) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        let px = self.inner.observe(view)?;
        if self.lens.is_zero() {
            return Ok(px);
        }
        px.iter()
            .enumerate()
            .map(|(i, p)| {
                self.believed
                    .undistort_pixel(p, &self.lens)
                    .ok_or(FeatureLoss::NotUndistortable { id: i, pixel: *p })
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
            return Err(FeatureLoss::Dropped { t });
        }
        observed
    }
}

/// The average of `n` captures of `view` (each with its own noise).
fn averaged(
    source: &mut dyn FeatureSource,
    view: &View<'_>,
    n: usize,
) -> Result<Vec<Point2<f64>>, FeatureLoss> {
    let mut sum = source.observe(view)?;
    for _ in 1..n {
        for (s, p) in sum.iter_mut().zip(source.observe(view)?) {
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

/// Capture the reference image at `reference_pose`, check the `initial` view (with the arm's
/// visuals where it starts, so a link in front of the lens is found now), render the
/// desired images (one for regulation, one per frame for tracking) and build the pipeline.
/// Returns it with the pixels of the first desired image.
pub(crate) fn prepare_servo(
    source: &mut dyn FeatureSource,
    reference_pose: &Isometry3<f64>,
    initial: &View<'_>,
    setup: &ServoSetup<'_>,
) -> Result<(VisualServo, Vec<Point2<f64>>), SimError> {
    let mut shot_of = |view: &View<'_>, which: &str, n: usize| {
        averaged(source, view, n).map_err(|loss| SimError::NotInView {
            which: which.to_string(),
            loss,
        })
    };
    let reference_view = View::target_only(*reference_pose);
    let reference_pixels = shot_of(&reference_view, "reference", setup.reference_captures)?;
    shot_of(initial, "initial", 1)?;
    let mut shot =
        |pose: &Isometry3<f64>, which: &str, n: usize| shot_of(&View::target_only(*pose), which, n);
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
