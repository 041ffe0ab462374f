//! Where the loops get feature pixels from, and the set-up they share: the reference image,
//! the desired images (teach by showing) and the [`VisualServo`] pipeline.

use crate::camera::{Distortion, Intrinsics};
use crate::control::{Observation, PictureConfig, ServoConfig, VisualServo};
use crate::features::front_end::{FrontEnd, TrackError};
use crate::features::FeatureError;
use crate::na::{Isometry3, Point2, Point3};
use crate::occlusion::{HiddenDot, Occlusion};
use crate::outcome::Stage;
use crate::render::{RenderConfig, RenderError};
use crate::robot::VisualInstance;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::sync::atomic::{AtomicBool, Ordering};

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
    /// A picture's front end lost track: too few points or too little area remain, or a
    /// direct tracker diverged.
    #[error("{front_end}: {source}")]
    Tracking {
        /// The front end's name.
        front_end: &'static str,
        /// What it reported.
        #[source]
        source: TrackError,
    },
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

/// Where the loop gets its measurements from: the renderer plus the dot detector or a
/// picture's front end, or an ideal projection of the known points (the fast mode and the
/// tests' control).
pub trait FeatureSource {
    /// What the camera `view` shows: every dot's pixel in id order, or a picture's
    /// correspondences with the reference image. A source draws or tests the view's
    /// visuals so that what they hide is not seen.
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss>;

    /// The view at the end of `path` measured as if the camera had been carried along it
    /// (teaching by showing: a desired image far from the reference, beyond a tracker's
    /// basin, is reached through intermediate images). A tracking source follows the path
    /// with a teaching tracker of its own, started at the reference and continued by later
    /// calls, so the run's tracker is untouched; other sources measure the last view
    /// directly (the default).
    fn observe_taught(&mut self, path: &[Isometry3<f64>]) -> Result<Observation, FeatureLoss> {
        match path.last() {
            Some(pose) => self.observe(&View::target_only(*pose)),
            None => Err(FeatureLoss::OutOfView { id: 0 }),
        }
    }

    /// Carry the run's tracker along `path` (from the reference to where the run starts);
    /// nothing for sources that do not track (the default).
    fn carry(&mut self, _path: &[Isometry3<f64>]) -> Result<(), FeatureLoss> {
        Ok(())
    }

    /// The mean of `n` captures of `view` (teaching with averaged captures); `go_on(i)`
    /// is asked before capture i and `Ok(None)` returned once it says stop. The default
    /// averages `n` observations (`mean_of_observations`); a source that tracks drawn
    /// images averages the images and measures their mean once.
    fn observe_mean(
        &mut self,
        view: &View<'_>,
        n: usize,
        go_on: &mut dyn FnMut(usize) -> bool,
    ) -> Result<Option<Observation>, FeatureLoss> {
        mean_of_observations(|| self.observe(view), n, go_on)
    }

    /// [`FeatureSource::observe_taught`] with the view at the end of `path` the mean of
    /// `n` captures, as [`FeatureSource::observe_mean`]. The default measures the first
    /// capture along the path and the others at its end.
    fn observe_taught_mean(
        &mut self,
        path: &[Isometry3<f64>],
        n: usize,
        go_on: &mut dyn FnMut(usize) -> bool,
    ) -> Result<Option<Observation>, FeatureLoss> {
        mean_of_taught_observations(self, path, n, go_on)
    }

    /// Whether [`FeatureSource::observe_mean`] averages images rather than observations
    /// (then a wrapper that transforms observations applies itself to the one mean).
    fn averages_images(&self) -> bool {
        false
    }

    /// Wall time spent rendering so far, seconds (the rest of `observe` is detection).
    fn render_seconds(&self) -> f64 {
        0.0
    }

    /// The front end the set-up left measuring this source's images, handed to the servo
    /// that measures the run's ([`FeatureSource::observe_with`]); `reference` are the
    /// features' pixels in F*. `None` (the default) for a source that measures without
    /// images (a projection).
    fn take_front_end(&mut self, _reference: &[Point2<f64>]) -> Option<Box<dyn FrontEnd>> {
        None
    }

    /// What the camera `view` shows, measured by `front_end` (the servo's): the source
    /// draws what the front end reads ([`FrontEnd::regions`]) and hands it the image. The
    /// default, for sources that draw no image, is [`FeatureSource::observe`].
    fn observe_with(
        &mut self,
        view: &View<'_>,
        _front_end: &mut dyn FrontEnd,
    ) -> Result<Observation, FeatureLoss> {
        self.observe(view)
    }

    /// Keep the image the front end read at each observation, for
    /// [`FeatureSource::last_image`] (sources that draw no image ignore it).
    fn keep_images(&mut self, _keep: bool) {}

    /// The image the front end read at the last observation, exactly (after the camera's
    /// blur and noise; for the dots, the frame buffer whose tracked windows were drawn):
    /// what a servo fed from outside must be handed to measure the same. `None` for a
    /// projected source, or when images are not kept.
    fn last_image(&self) -> Option<&image::RgbaImage> {
        None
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

/// Gaussian pixel noise of σ = `noise_px`; `None` for 0 or a non-finite σ (no noise).
pub(crate) fn pixel_noise(noise_px: f64) -> Option<Normal<f64>> {
    (noise_px.is_finite() && noise_px > 0.0)
        .then(|| Normal::new(0.0, noise_px).ok())
        .flatten()
}

impl ProjectedFeatures {
    /// A projection of `points_world` with noise σ = `noise_px` (0 for none).
    pub fn new(
        intrinsics: Intrinsics,
        points_world: Vec<Point3<f64>>,
        noise_px: f64,
        seed: u64,
    ) -> Self {
        let noise = pixel_noise(noise_px);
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
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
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
        Ok(Observation::Dots(out))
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

impl Undistorted<'_> {
    /// `pixels` undistorted, or the first that cannot be.
    fn undistort(&self, pixels: &[Point2<f64>]) -> Result<Vec<Point2<f64>>, FeatureLoss> {
        crate::servo::undistort_pixels(pixels, &self.believed, &self.lens)
            .map_err(|(id, pixel)| FeatureLoss::NotUndistortable { id, pixel })
    }

    /// The observation with its pixels undistorted: the dots', or both sides of a
    /// picture's correspondences ([`crate::servo::undistort_measurement`]).
    fn undistorted(&self, observation: Observation) -> Result<Observation, FeatureLoss> {
        if self.lens.is_zero() {
            return Ok(observation);
        }
        Ok(match observation {
            Observation::Dots(px) => Observation::Dots(self.undistort(&px)?),
            Observation::Picture(m) => Observation::Picture(
                crate::servo::undistort_measurement(m, &self.believed, &self.lens)
                    .map_err(|(id, pixel)| FeatureLoss::NotUndistortable { id, pixel })?,
            ),
        })
    }
}

impl FeatureSource for Undistorted<'_> {
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
        let observed = self.inner.observe(view)?;
        self.undistorted(observed)
    }

    fn observe_taught(&mut self, path: &[Isometry3<f64>]) -> Result<Observation, FeatureLoss> {
        let observed = self.inner.observe_taught(path)?;
        self.undistorted(observed)
    }

    fn carry(&mut self, path: &[Isometry3<f64>]) -> Result<(), FeatureLoss> {
        self.inner.carry(path)
    }

    fn take_front_end(&mut self, reference: &[Point2<f64>]) -> Option<Box<dyn FrontEnd>> {
        self.inner.take_front_end(reference)
    }

    fn observe_with(
        &mut self,
        view: &View<'_>,
        front_end: &mut dyn FrontEnd,
    ) -> Result<Observation, FeatureLoss> {
        let observed = self.inner.observe_with(view, front_end)?;
        self.undistorted(observed)
    }

    /// A source averaging images gives one mean observation, undistorted once; others
    /// have each capture undistorted, then averaged.
    fn observe_mean(
        &mut self,
        view: &View<'_>,
        n: usize,
        go_on: &mut dyn FnMut(usize) -> bool,
    ) -> Result<Option<Observation>, FeatureLoss> {
        if !self.inner.averages_images() {
            return mean_of_observations(|| self.observe(view), n, go_on);
        }
        let mean = self.inner.observe_mean(view, n, go_on)?;
        mean.map(|m| self.undistorted(m)).transpose()
    }

    fn observe_taught_mean(
        &mut self,
        path: &[Isometry3<f64>],
        n: usize,
        go_on: &mut dyn FnMut(usize) -> bool,
    ) -> Result<Option<Observation>, FeatureLoss> {
        if !self.inner.averages_images() {
            return mean_of_taught_observations(self, path, n, go_on);
        }
        let mean = self.inner.observe_taught_mean(path, n, go_on)?;
        mean.map(|m| self.undistorted(m)).transpose()
    }

    fn averages_images(&self) -> bool {
        self.inner.averages_images()
    }

    fn render_seconds(&self) -> f64 {
        self.inner.render_seconds()
    }

    fn keep_images(&mut self, keep: bool) {
        self.inner.keep_images(keep)
    }

    fn last_image(&self) -> Option<&image::RgbaImage> {
        self.inner.last_image()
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
    pub fn apply<T>(&mut self, t: f64, observed: Result<T, FeatureLoss>) -> Result<T, FeatureLoss> {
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

/// The average of `n` captures: the dots' pixels averaged; a picture's current pixels
/// averaged when every capture tracked the same reference points (the projected grid),
/// else the last capture. `go_on(i)` is asked before capture i: `Ok(None)` once it says
/// stop.
pub fn mean_of_observations(
    mut capture: impl FnMut() -> Result<Observation, FeatureLoss>,
    n: usize,
    go_on: &mut dyn FnMut(usize) -> bool,
) -> Result<Option<Observation>, FeatureLoss> {
    if !go_on(0) {
        return Ok(None);
    }
    let mut sum = capture()?;
    let mut count = 1usize;
    for i in 1..n {
        if !go_on(i) {
            return Ok(None);
        }
        let next = capture()?;
        match (&mut sum, next) {
            (Observation::Dots(sum), Observation::Dots(px)) => {
                for (s, p) in sum.iter_mut().zip(px) {
                    s.coords += p.coords;
                }
                count += 1;
            }
            (Observation::Picture(sum), Observation::Picture(m))
                if m.reference == sum.reference && m.homography.is_none() =>
            {
                for (s, p) in sum.current.iter_mut().zip(m.current) {
                    s.coords += p.coords;
                }
                count += 1;
            }
            (last, other) => {
                *last = other;
                count = 1;
            }
        }
    }
    let k = count as f64;
    Ok(Some(match sum {
        Observation::Dots(px) => {
            Observation::Dots(px.into_iter().map(|p| Point2::from(p.coords / k)).collect())
        }
        Observation::Picture(mut m) => {
            for p in &mut m.current {
                p.coords /= k;
            }
            Observation::Picture(m)
        }
    }))
}

/// [`mean_of_observations`] of `source`'s taught observations: the first capture along
/// `path`, the others at its end.
pub fn mean_of_taught_observations<S: FeatureSource + ?Sized>(
    source: &mut S,
    path: &[Isometry3<f64>],
    n: usize,
    go_on: &mut dyn FnMut(usize) -> bool,
) -> Result<Option<Observation>, FeatureLoss> {
    let end = path.last().copied();
    let mut first = Some(path);
    mean_of_observations(
        || source.observe_taught(first.take().unwrap_or(end.as_slice())),
        n,
        go_on,
    )
}

/// The largest step of a teaching path: 5 mm and 1° between consecutive images, well
/// inside the basin of every front end at the reference set-up's 0.5 m (a few pixels of
/// image motion).
pub const TEACH_STEP_M: f64 = 0.005;
/// The largest rotation of a teaching path step, radians (1°).
pub const TEACH_STEP_RAD: f64 = std::f64::consts::PI / 180.0;

/// Poses from `from` to `to` (excluded, included), no step longer than `TEACH_STEP_M`
/// nor turning more than `TEACH_STEP_RAD`: translation interpolated linearly, rotation
/// along the geodesic (slerp).
pub fn teaching_path(from: &Isometry3<f64>, to: &Isometry3<f64>) -> Vec<Isometry3<f64>> {
    let delta = from.inverse() * to;
    let dist = delta.translation.vector.norm();
    let angle = delta.rotation.angle();
    let steps = (dist / TEACH_STEP_M)
        .max(angle / TEACH_STEP_RAD)
        .ceil()
        .clamp(1.0, 10_000.0) as usize;
    // The last pose is `to` itself, not its interpolation (equal up to rounding).
    (1..steps)
        .map(|k| from.lerp_slerp(to, k as f64 / steps as f64))
        .chain(std::iter::once(*to))
        .collect()
}

/// What a picture target adds to the set-up: its virtual feature points in the world
/// (the centre first, then the corners of its region) and the pipeline's picture settings.
#[derive(Debug, Clone, PartialEq)]
pub struct PictureSetup {
    /// The virtual points O_v on the plane, world coordinates.
    pub virtual_world: Vec<Point3<f64>>,
    /// Plane points a projected source reports (a grid over the picture), world.
    pub grid_world: Vec<Point3<f64>>,
    /// Inlier count and spread, RANSAC.
    pub config: PictureConfig,
}

/// A picture's start must show enough of it: too few or bunched inliers refuse the run,
/// naming the count and the area.
fn check_start(servo: &VisualServo, start: &Observation) -> Result<(), SimError> {
    match servo.inspect(start) {
        Err(crate::control::ServoError::Tracking(source)) => Err(SimError::NotInView {
            which: "initial".into(),
            loss: FeatureLoss::Tracking {
                front_end: "the homography's inliers",
                source,
            },
        }),
        other => other.map(|_| ()).map_err(SimError::from),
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
    pub reference_captures: usize,
    pub desired_captures: usize,
    /// The picture target's virtual points and settings (`None` for dots).
    pub picture: Option<&'a PictureSetup>,
    /// The true intrinsics, for the virtual points' pixels in F*.
    pub intrinsics: Intrinsics,
    /// Raised by the caller to stop the set-up between two images.
    pub interrupt: Option<&'a AtomicBool>,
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
            picture: None,
            intrinsics: camera.intrinsics,
            interrupt: None,
        }
    }

    /// The same set-up, stopped between two images once `flag` is raised.
    pub fn with_interrupt(mut self, flag: Option<&'a AtomicBool>) -> Self {
        self.interrupt = flag;
        self
    }

    /// `Err(Interrupted)` once the caller raised the flag.
    fn check_interrupt(&self, during: impl FnOnce() -> String) -> Result<(), SimError> {
        match self.interrupted() {
            true => Err(SimError::Interrupted { during: during() }),
            false => Ok(()),
        }
    }

    /// Whether the caller raised the flag.
    fn interrupted(&self) -> bool {
        self.interrupt.is_some_and(|f| f.load(Ordering::SeqCst))
    }

    /// The same set-up for a picture target.
    pub fn with_picture(mut self, picture: Option<&'a PictureSetup>) -> Self {
        self.picture = picture;
        self
    }

    /// The pipeline for the reference image: the dots' pixels, or for a picture the
    /// virtual points' pixels in F* (their pinhole projection from the reference pose, as
    /// a user would select them in the reference image).
    fn servo(
        &self,
        reference: Observation,
        reference_pose: &Isometry3<f64>,
    ) -> Result<VisualServo, SimError> {
        match (self.picture, reference) {
            (None, Observation::Dots(px)) => Ok(VisualServo::new(*self.servo, px)?),
            (Some(picture), _) => {
                let pixels = picture
                    .virtual_world
                    .iter()
                    .enumerate()
                    .map(|(id, p)| {
                        self.intrinsics
                            .project_world(reference_pose, p)
                            .ok_or(FeatureLoss::OutOfView { id })
                    })
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|loss| SimError::NotInView {
                        which: "reference".into(),
                        loss,
                    })?;
                Ok(VisualServo::for_picture(
                    *self.servo,
                    pixels,
                    picture.config,
                )?)
            }
            (None, Observation::Picture(_)) => Err(SimError::InvalidConfig {
                field: "features.front_end",
                why: "a picture front end needs a picture target".into(),
            }),
        }
    }
}

/// What a bed does with its set-up's result: the prepared pipeline (`Ok(Ok(…))`), the
/// outcome of a set-up the caller interrupted (`Ok(Err(outcome))`: no frames, z₁* from
/// `truth`, the set-up's wall time since `started`), or the set-up's error.
pub(crate) fn interrupted_or<T>(
    prepared: Result<T, SimError>,
    truth: &super::core::Truth,
    started: std::time::Instant,
) -> Result<Result<T, super::RunOutcome>, SimError> {
    match prepared {
        Ok(prepared) => Ok(Ok(prepared)),
        Err(SimError::Interrupted { during }) => Ok(Err(super::RunOutcome::interrupted_in_setup(
            &during,
            truth.depth(),
            started.elapsed().as_secs_f64(),
        ))),
        Err(e) => Err(e),
    }
}

/// Capture the reference image at `reference_pose`, check the `initial` view (with the arm's
/// visuals where it starts, so a link in front of the lens is found now), measure the
/// desired images (one for regulation, one per frame for tracking; a tracking source
/// follows a teaching path from the reference to them) and build the pipeline.
/// Returns it with the feature pixels of the first desired image.
pub(crate) fn prepare_servo(
    source: &mut dyn FeatureSource,
    reference_pose: &Isometry3<f64>,
    initial: &View<'_>,
    setup: &ServoSetup<'_>,
) -> Result<(VisualServo, Vec<Point2<f64>>), SimError> {
    let not_in_view = |which: &str| {
        let which = which.to_string();
        move |loss| SimError::NotInView { which, loss }
    };
    let reference_view = View::target_only(*reference_pose);
    let n_ref = setup.reference_captures;
    let mut stopped_at = 0;
    let reference = source
        .observe_mean(&reference_view, n_ref, &mut |i| {
            stopped_at = i;
            !setup.interrupted()
        })
        .map_err(not_in_view("reference"))?;
    let Some(reference) = reference else {
        let during = format!("reference captures, {stopped_at} of {n_ref}");
        return Err(SimError::Interrupted { during });
    };
    setup.check_interrupt(|| "teaching the initial view".into())?;
    source
        .carry(&teaching_path(reference_pose, &initial.t_wc))
        .map_err(not_in_view("initial"))?;
    let start = source.observe(initial).map_err(not_in_view("initial"))?;
    let n = setup.desired_captures;
    let poses: Vec<Isometry3<f64>> = if setup.desired.is_tracking() {
        (0..=setup.frames)
            .map(|k| setup.desired.pose_at(k as f64 * setup.frame_dt))
            .collect()
    } else {
        vec![setup.desired.pose_at(0.0)]
    };
    let mut desired_images = Vec::with_capacity(poses.len());
    let mut from = *reference_pose;
    for (k, pose) in poses.iter().enumerate() {
        let path = teaching_path(&from, pose);
        let shot = source
            .observe_taught_mean(&path, n, &mut |_| !setup.interrupted())
            .map_err(not_in_view("desired"))?;
        let Some(shot) = shot else {
            let during = format!("desired images, {k} of {} measured", poses.len());
            return Err(SimError::Interrupted { during });
        };
        desired_images.push(shot);
        from = *pose;
    }
    let mut servo = setup.servo(reference, reference_pose)?;
    check_start(&servo, &start)?;
    servo.set_desired_observations(
        0.0,
        setup.frame_dt,
        &desired_images,
        setup.trajectory_half_window,
    )?;
    let first = servo.desired_features();
    Ok((servo, first))
}
