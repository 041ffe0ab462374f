//! The [`VisualServo`] pipeline, the only place the stages are wired: pixels → homography
//! to the reference image → error signals against the desired trajectory → control law →
//! depth estimator → reconstruction.
//!
//! Two kinds of [`Observation`] enter it. The dots give every feature's pixel in id order,
//! and feature 1 is dot 0. A picture target gives a front end's [`Measurement`]:
//! correspondences between reference and current pixels (any number, any subset of the
//! picture) and perhaps G itself. Its features are then *virtual points*: fixed points of
//! the reference plane chosen in F* (the picture's centre first, then the corners of its
//! region), mapped through G each frame, p_v ∝ G p_v*, with α_v = 1/(e₃ᵀ H m_v*). The
//! law, the estimator and the reconstruction of the virtual points are then the dots'
//! (`docs/conventions.md`, "The virtual feature point"), whatever points are tracked.

use super::estimator::{DepthEstimator, EstimatorConfig, EstimatorSample};
use super::law::{DepthSource, Gains, LawConfig, LawInputs, ViewPose};
use super::reconstruction::{reconstruct, reconstruct_on_plane, Reconstruction};
use super::signals::{p_e, DesiredSignals, ErrorSignals};
use super::trajectory::DesiredTrajectory;
use super::ControlError;
use crate::camera::Intrinsics;
use crate::features::front_end::{hull_area, Measurement, Quality, TrackError};
use crate::geometry::{log_so3, Twist};
use crate::homography::{
    estimate_projective, measure, measure_projective, EstimateOptions, HomographyError,
    HomographyMeasurement, NormalTracker, NormalTrackerConfig, ProjectiveHomography, RansacOptions,
};
use crate::na::{Matrix3, Point2, Rotation3, Vector3};

/// Settings of the [`VisualServo`] pipeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoConfig {
    /// Camera intrinsics A.
    pub intrinsics: Intrinsics,
    /// K_ω, K_v.
    pub gains: Gains,
    /// Depth estimator settings.
    pub estimator: EstimatorConfig,
    /// Homography estimation options.
    pub estimate: EstimateOptions,
    /// Normal tracker settings (prior normal).
    pub tracker: NormalTrackerConfig,
    /// The control law and its depth source.
    pub law: LawConfig,
}

/// One image as the pipeline receives it.
#[derive(Debug, Clone, PartialEq)]
pub enum Observation {
    /// The dots' pixels in feature-id order (feature 1 is dot 0).
    Dots(Vec<Point2<f64>>),
    /// A picture target measured by a front end against the reference image.
    Picture(Measurement),
}

/// Settings of the picture path: how G is estimated from correspondences, and how many
/// well-spread inliers an image needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PictureConfig {
    /// RANSAC over the correspondences when the front end gives no G.
    pub ransac: RansacOptions,
    /// Fewest inliers an image may have.
    pub min_points: usize,
    /// Least area of the current image the inliers' convex hull may span, px².
    pub min_area_px: f64,
}

/// Which points the law regulates.
#[derive(Debug, Clone, Copy, PartialEq)]
enum FeatureKind {
    /// The dots, feature 1 being dot 0.
    Dots,
    /// Virtual points of the reference plane mapped through G (the reference pixels are
    /// theirs, p₁* first).
    Virtual(PictureConfig),
}

/// The tracked points of a picture frame that agree with G, and their reconstruction.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackedPoints {
    /// Their pixels in F*.
    pub reference: Vec<Point2<f64>>,
    /// Their pixels in the current image.
    pub current: Vec<Point2<f64>>,
    /// m̄_i* = (d̂*/(n*ᵀ m_i*)) m_i*: each point reconstructed in F* on the identified
    /// plane, metres.
    pub points_reference: Vec<Vector3<f64>>,
    /// The front end's statistics, with the inliers and area of G's fit.
    pub quality: Quality,
}

/// One image in the pipeline's terms: the law's feature pixels (the dots, or the virtual
/// points G p_v*), the homography measurement, and for a picture its inliers.
struct Frame {
    pixels: Vec<Point2<f64>>,
    measurement: HomographyMeasurement,
    tracked: Option<Inliers>,
}

/// A picture's inliers: their reference pixels, their current pixels, and the tracking
/// quality of the image.
type Inliers = (Vec<Point2<f64>>, Vec<Point2<f64>>, Quality);

/// One desired image: (p_ed, Θ_d) as six numbers, its view, and the law's feature pixels
/// in it.
type DesiredSample = ([f64; 6], GoalView, Vec<Point2<f64>>);

/// What a desired image says relative to F*: R_d, x_fd/d*, the depth ratios α_id and the
/// normalised coordinates of its features (what IBVS and PBVS regulate towards).
#[derive(Debug, Clone, PartialEq)]
pub struct GoalView {
    /// R_d (F* into F_d).
    pub rotation: Rotation3<f64>,
    /// x_fd / d*.
    pub t_over_d: Vector3<f64>,
    /// α_id = z_i*/z_id.
    pub alphas: Vec<f64>,
    /// m_id = A⁻¹ p_id.
    pub m: Vec<Vector3<f64>>,
}

/// The desired images as views, the k-th taken at t0 + k dt (one for regulation).
#[derive(Debug, Clone, PartialEq)]
struct GoalViews {
    t0: f64,
    dt: f64,
    views: Vec<GoalView>,
}

impl GoalViews {
    /// The view of the desired image nearest to time `t` (held at the ends).
    fn at(&self, t: f64) -> Option<&GoalView> {
        let last = self.views.len().checked_sub(1)?;
        let k = ((t - self.t0) / self.dt).round();
        let k = if k.is_finite() {
            k.clamp(0.0, last as f64) as usize
        } else {
            0
        };
        self.views.get(k)
    }
}

/// The realised camera motion handed to the estimator (from encoders, or exact in the
/// free-flying bed).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RealisedMotion {
    /// Realised twist at the frame instant.
    pub twist: Twist,
    /// ∫ realised twist since the previous frame.
    pub twist_integral: Twist,
}

/// What one frame of the pipeline produced.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoOutput {
    /// The commanded camera twist.
    pub command: Twist,
    /// Error signals.
    pub errors: ErrorSignals,
    /// Desired signals used.
    pub desired: DesiredSignals,
    /// φ with the commanded ω_c.
    pub phi: Vector3<f64>,
    /// z_1* used for this command: ẑ_1* before the update when the law runs on the
    /// estimate, else the true or fixed depth of its depth source.
    pub depth_estimate: f64,
    /// λ_z of the history stack.
    pub lambda_z: f64,
    /// The homography measurement.
    pub measurement: HomographyMeasurement,
    /// Scene reconstructed with the law's z_1* and n* (the features: dots or virtual
    /// points).
    pub reconstruction: Reconstruction,
    /// A picture's tracked inliers, reconstructed on the same plane (`None` for dots).
    pub tracked: Option<TrackedPoints>,
    /// The law's feature pixels: the dots', or the virtual points G p_v*.
    pub features: Vec<Point2<f64>>,
}

/// Errors of the pipeline: the homography or the control room.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ServoError {
    /// Homography estimation or decomposition failed.
    #[error(transparent)]
    Homography(#[from] HomographyError),
    /// Control signals failed.
    #[error(transparent)]
    Control(#[from] ControlError),
    /// Too few tracked points, or points spanning too little of the image, remain.
    #[error(transparent)]
    Tracking(#[from] TrackError),
    /// The observation does not match the pipeline (dots given to a picture's, or the
    /// reverse).
    #[error("the pipeline was built for {expected} but was given {given}")]
    WrongObservation {
        /// What the pipeline regulates.
        expected: &'static str,
        /// What it was given.
        given: &'static str,
    },
}

/// The loop from pixels to a camera twist: homography to the reference image, error
/// signals against the desired trajectory, the configured law (the paper's eqs. 13–14 by
/// default), eq. 15 when the law runs on the estimate, reconstruction.
#[derive(Debug, Clone)]
pub struct VisualServo {
    config: ServoConfig,
    reference_pixels: Vec<Point2<f64>>,
    m_star: Vec<Vector3<f64>>,
    tracker: NormalTracker,
    trajectory: DesiredTrajectory,
    goals: GoalViews,
    estimator: DepthEstimator,
    features: FeatureKind,
    /// The feature pixels of the first desired image.
    desired_features: Vec<Point2<f64>>,
}

impl VisualServo {
    /// A pipeline with reference image `reference_pixels` (F*) and, until
    /// [`Self::set_desired_images`] is called, the reference as the desired image.
    pub fn new(
        config: ServoConfig,
        reference_pixels: Vec<Point2<f64>>,
    ) -> Result<Self, ServoError> {
        config.gains.validate()?;
        config.law.validate()?;
        let estimator = DepthEstimator::new(config.estimator)?;
        if reference_pixels.len() < 4 {
            return Err(HomographyError::TooFewPoints(reference_pixels.len()).into());
        }
        if reference_pixels
            .iter()
            .any(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(ControlError::NonFinite("reference pixel").into());
        }
        let m_star = reference_pixels
            .iter()
            .map(|p| config.intrinsics.normalized_of_pixel(p))
            .collect();
        Ok(Self {
            config,
            reference_pixels,
            m_star,
            tracker: NormalTracker::new(config.tracker),
            trajectory: DesiredTrajectory::Constant {
                p_ed: Vector3::zeros(),
                theta_d: Vector3::zeros(),
            },
            goals: GoalViews {
                t0: 0.0,
                dt: 1.0,
                views: Vec::new(),
            },
            estimator,
            features: FeatureKind::Dots,
            desired_features: Vec::new(),
        }
        .with_reference_as_desired())
    }

    /// A pipeline for a picture target whose law regulates the virtual points with
    /// reference pixels `virtual_reference` (p₁*, the picture's centre in F*, first; at
    /// least four, no three collinear, all on the plane in front of F*).
    pub fn for_picture(
        config: ServoConfig,
        virtual_reference: Vec<Point2<f64>>,
        picture: PictureConfig,
    ) -> Result<Self, ServoError> {
        let mut servo = Self::new(config, virtual_reference)?;
        servo.features = FeatureKind::Virtual(picture);
        Ok(servo)
    }

    fn with_reference_as_desired(mut self) -> Self {
        let p = self.reference_pixels[0];
        self.desired_features = self.reference_pixels.clone();
        self.trajectory = DesiredTrajectory::Constant {
            p_ed: p_e(&p, 1.0),
            theta_d: Vector3::zeros(),
        };
        self.goals.views = vec![GoalView {
            rotation: Rotation3::identity(),
            t_over_d: Vector3::zeros(),
            alphas: vec![1.0; self.m_star.len()],
            m: self.m_star.clone(),
        }];
        self
    }

    /// The homography of `pixels` to the reference image, decomposed and selected.
    fn measure(&mut self, pixels: &[Point2<f64>]) -> Result<HomographyMeasurement, ServoError> {
        Ok(measure(
            &self.reference_pixels,
            pixels,
            &self.config.intrinsics,
            &self.config.estimate,
            &mut self.tracker,
        )?)
    }

    /// The image of `observation` in the pipeline's terms.
    fn frame_of(&mut self, observation: &Observation) -> Result<Frame, ServoError> {
        match (self.features, observation) {
            (FeatureKind::Dots, Observation::Dots(pixels)) => Ok(Frame {
                measurement: self.measure(pixels)?,
                pixels: pixels.clone(),
                tracked: None,
            }),
            (FeatureKind::Virtual(picture), Observation::Picture(m)) => {
                self.frame_of_picture(m, &picture)
            }
            (FeatureKind::Dots, Observation::Picture(_)) => Err(ServoError::WrongObservation {
                expected: "dots",
                given: "a picture measurement",
            }),
            (FeatureKind::Virtual(_), Observation::Dots(_)) => Err(ServoError::WrongObservation {
                expected: "a picture",
                given: "dot pixels",
            }),
        }
    }

    /// A picture's frame: G (the front end's, or RANSAC + LM over the correspondences),
    /// the inliers checked for count and spread, then H normalised and decomposed on the
    /// virtual points, whose current pixels are G p_v*.
    fn frame_of_picture(
        &mut self,
        m: &Measurement,
        picture: &PictureConfig,
    ) -> Result<Frame, ServoError> {
        let (projective, reference, current, quality) = self.fit_picture(m, picture)?;
        let pixels = self
            .reference_pixels
            .iter()
            .map(|p| transfer(&projective.g, p))
            .collect::<Option<Vec<_>>>()
            .ok_or_else(|| {
                HomographyError::Degenerate("a virtual point maps to infinity".into())
            })?;
        let measurement = measure_projective(
            projective,
            &self.reference_pixels,
            &self.config.intrinsics,
            &mut self.tracker,
        )?;
        Ok(Frame {
            pixels,
            measurement,
            tracked: Some((reference, current, quality)),
        })
    }

    /// G of a picture measurement with its inlier correspondences and their quality; too
    /// few inliers, or inliers spanning too little of the image, are a [`TrackError`].
    #[allow(clippy::type_complexity)]
    fn fit_picture(
        &self,
        m: &Measurement,
        picture: &PictureConfig,
    ) -> Result<
        (
            ProjectiveHomography,
            Vec<Point2<f64>>,
            Vec<Point2<f64>>,
            Quality,
        ),
        ServoError,
    > {
        let too_few = |inliers: usize, area_px: f64| TrackError::TooFewPoints {
            points: m.quality.points.max(m.reference.len()),
            inliers,
            area_px,
            min_points: picture.min_points,
            min_area_px: picture.min_area_px,
        };
        let n = m.reference.len();
        if n < picture.min_points.max(4) || m.current.len() != n {
            return Err(too_few(n.min(m.current.len()), hull_area(&m.current)).into());
        }
        let projective = match m.homography {
            Some(g) => given_projective(&g, m)?,
            None => {
                let opts = EstimateOptions {
                    ransac: Some(picture.ransac),
                    ..self.config.estimate
                };
                estimate_projective(&m.reference, &m.current, &opts)?
            }
        };
        let pick = |pts: &[Point2<f64>]| -> Vec<Point2<f64>> {
            pts.iter()
                .zip(&projective.inliers)
                .filter(|(_, &ok)| ok)
                .map(|(p, _)| *p)
                .collect()
        };
        let (reference, current) = (pick(&m.reference), pick(&m.current));
        let area_px = hull_area(&current);
        let inliers = if m.homography.is_some() {
            m.quality.inliers.min(current.len())
        } else {
            current.len()
        };
        if inliers < picture.min_points || !(area_px >= picture.min_area_px) {
            return Err(too_few(inliers, area_px).into());
        }
        let quality = Quality {
            points: m.quality.points.max(n),
            inliers,
            area_px,
            ..m.quality
        };
        Ok((projective, reference, current, quality))
    }

    /// (p_ed, Θ_d) of one desired image and its view, via its homography to the reference.
    fn desired_sample(&mut self, observation: &Observation) -> Result<DesiredSample, ServoError> {
        let Frame {
            pixels,
            measurement: m,
            ..
        } = self.frame_of(observation)?;
        let pe = p_e(&pixels[0], m.euclidean.alphas[0]);
        let th = log_so3(&m.solution.rotation);
        let view = GoalView {
            rotation: m.solution.rotation,
            t_over_d: m.solution.t_over_d,
            alphas: m.euclidean.alphas,
            m: pixels
                .iter()
                .map(|p| self.config.intrinsics.normalized_of_pixel(p))
                .collect(),
        };
        Ok(([pe.x, pe.y, pe.z, th.x, th.y, th.z], view, pixels))
    }

    /// Desired images (teach by showing): one image gives regulation; several, sampled
    /// every `dt` from `t0`, give a smoothed tracking trajectory.
    pub fn set_desired_images(
        &mut self,
        t0: f64,
        dt: f64,
        images: &[Vec<Point2<f64>>],
        half_window: usize,
    ) -> Result<(), ServoError> {
        let observations: Vec<Observation> =
            images.iter().cloned().map(Observation::Dots).collect();
        self.set_desired_observations(t0, dt, &observations, half_window)
    }

    /// Desired images as observations (dots or picture measurements), as
    /// [`Self::set_desired_images`].
    pub fn set_desired_observations(
        &mut self,
        t0: f64,
        dt: f64,
        images: &[Observation],
        half_window: usize,
    ) -> Result<(), ServoError> {
        let mut samples = Vec::with_capacity(images.len());
        let mut views = Vec::with_capacity(images.len());
        let mut first = None;
        for img in images {
            let (sample, view, pixels) = self.desired_sample(img)?;
            samples.push(sample);
            views.push(view);
            first.get_or_insert(pixels);
        }
        self.trajectory = match samples.len() {
            0 => return Err(ControlError::Trajectory("no desired image".into()).into()),
            1 | 2 => {
                let s = samples[samples.len() - 1];
                DesiredTrajectory::Constant {
                    p_ed: Vector3::new(s[0], s[1], s[2]),
                    theta_d: Vector3::new(s[3], s[4], s[5]),
                }
            }
            _ => DesiredTrajectory::from_samples(t0, dt, &samples, half_window)?,
        };
        self.goals = GoalViews { t0, dt, views };
        self.desired_features = first.unwrap_or_default();
        Ok(())
    }

    /// The feature pixels of the first desired image (the reference's until desired images
    /// are set): the dots', or the virtual points'.
    pub fn desired_features(&self) -> Vec<Point2<f64>> {
        self.desired_features.clone()
    }

    /// How well a picture observation would serve (its inliers, their area), without
    /// changing the pipeline's state; a [`TrackError`] when too few well-spread inliers
    /// remain. Dots are always fine (their detector has judged them).
    pub fn inspect(&self, observation: &Observation) -> Result<Option<Quality>, ServoError> {
        match (self.features, observation) {
            (FeatureKind::Virtual(picture), Observation::Picture(m)) => {
                Ok(Some(self.fit_picture(m, &picture)?.3))
            }
            (FeatureKind::Dots, Observation::Dots(_)) => Ok(None),
            _ => Err(ServoError::WrongObservation {
                expected: if self.is_picture() {
                    "a picture"
                } else {
                    "dots"
                },
                given: "the other kind of observation",
            }),
        }
    }

    /// Whether the features are a picture's virtual points.
    pub fn is_picture(&self) -> bool {
        matches!(self.features, FeatureKind::Virtual(_))
    }

    /// The desired trajectory in use.
    pub fn trajectory(&self) -> &DesiredTrajectory {
        &self.trajectory
    }

    /// The depth estimator.
    pub fn estimator(&self) -> &DepthEstimator {
        &self.estimator
    }

    /// The normal tracker.
    pub fn normal_tracker(&self) -> &NormalTracker {
        &self.tracker
    }

    /// The reference pixels p_i*.
    pub fn reference_pixels(&self) -> &[Point2<f64>] {
        &self.reference_pixels
    }

    /// z_1* of the law's depth source: the estimate (always for the paper's law), the truth
    /// or the fixed initial estimate.
    fn law_depth(&self) -> f64 {
        let law = &self.config.law;
        if law.uses_estimate() {
            return self.estimator.depth_estimate();
        }
        match law.depth_source {
            DepthSource::True => law.depth_true.unwrap_or(f64::NAN),
            // Resolved: the estimator refused a config without it.
            DepthSource::Estimate | DepthSource::Fixed => {
                self.config.estimator.z_hat0.unwrap_or(f64::NAN)
            }
        }
    }

    /// R_d and the features of the desired image of time `t` reconstructed in F_d with
    /// `depth` and `normal`, for the laws that regulate towards them.
    fn goal_reconstruction(
        &self,
        t: f64,
        depth: f64,
        normal: &Vector3<f64>,
    ) -> Result<Option<(Rotation3<f64>, Reconstruction)>, ServoError> {
        if !self.config.law.kind.needs_goal_view() {
            return Ok(None);
        }
        let Some(view) = self.goals.at(t) else {
            return Ok(None);
        };
        let rec = reconstruct(
            depth,
            normal,
            &self.m_star,
            &view.m,
            &view.alphas,
            &view.t_over_d,
        )?;
        Ok(Some((view.rotation, rec)))
    }

    /// The desired signals at `t`, and the ones the law uses: the values at `t` with the
    /// derivatives of the middle of the hold interval. The command is held for `dt_next`;
    /// with the derivatives at t, a zero-order hold leaves a steady tracking error of about
    /// Θ̈_d Δt / (2K), at mid-interval it is O(Δt²).
    fn desired_signals(&self, t: f64, dt_next: f64) -> (DesiredSignals, DesiredSignals) {
        let desired_now = self.trajectory.eval(t);
        let ahead = self.trajectory.eval(t + 0.5 * dt_next.max(0.0));
        let desired = DesiredSignals {
            p_ed_dot: ahead.p_ed_dot,
            theta_d_dot: ahead.theta_d_dot,
            ..desired_now
        };
        (desired_now, desired)
    }

    /// One frame: pixels captured at time `t` (in feature-id order), the realised motion up
    /// to `t`, and the time `dt_next` until the next frame (the estimator is integrated
    /// over it).
    pub fn step(
        &mut self,
        t: f64,
        pixels: &[Point2<f64>],
        realised: &RealisedMotion,
        dt_next: f64,
    ) -> Result<ServoOutput, ServoError> {
        if let FeatureKind::Virtual(_) = self.features {
            return Err(ServoError::WrongObservation {
                expected: "a picture",
                given: "dot pixels",
            });
        }
        let frame = Frame {
            measurement: self.measure(pixels)?,
            pixels: pixels.to_vec(),
            tracked: None,
        };
        self.step_frame(t, frame, realised, dt_next)
    }

    /// One frame from an observation (dots, or a picture's measurement), as [`Self::step`].
    pub fn step_observed(
        &mut self,
        t: f64,
        observation: &Observation,
        realised: &RealisedMotion,
        dt_next: f64,
    ) -> Result<ServoOutput, ServoError> {
        let frame = self.frame_of(observation)?;
        self.step_frame(t, frame, realised, dt_next)
    }

    /// The law, the estimator and the reconstruction on one frame's features.
    fn step_frame(
        &mut self,
        t: f64,
        frame: Frame,
        realised: &RealisedMotion,
        dt_next: f64,
    ) -> Result<ServoOutput, ServoError> {
        let Frame {
            pixels,
            measurement,
            tracked,
        } = frame;
        let (desired_now, desired) = self.desired_signals(t, dt_next);
        let alpha1 = measurement.euclidean.alphas[0];
        let errors = ErrorSignals::new(
            &measurement.solution.rotation,
            alpha1,
            &pixels[0],
            &self.config.intrinsics,
            &desired,
        )?;
        let depth = self.law_depth();
        let m_cur: Vec<_> = pixels
            .iter()
            .map(|p| self.config.intrinsics.normalized_of_pixel(p))
            .collect();
        let normal = measurement
            .solution
            .normal
            .unwrap_or_else(|| self.tracker.normal());
        let reconstruction = reconstruct(
            depth,
            &normal,
            &self.m_star,
            &m_cur,
            &measurement.euclidean.alphas,
            &measurement.solution.t_over_d,
        )?;
        let tracked = tracked
            .map(|(reference, current, quality)| {
                self.tracked_points(reference, current, quality, reconstruction.d_star, &normal)
            })
            .transpose()?;
        let goal = self.goal_reconstruction(t, depth, &normal)?;
        let inputs = LawInputs {
            errors: &errors,
            desired: &desired,
            depth,
            current: ViewPose {
                rotation: &measurement.solution.rotation,
                reconstruction: &reconstruction,
            },
            goal: goal.as_ref().map(|(rotation, reconstruction)| ViewPose {
                rotation,
                reconstruction,
            }),
        };
        let out = self.config.law.command(&inputs, &self.config.gains)?;
        if self.config.law.uses_estimate() {
            self.learn_depth(t, &errors, &desired_now, realised, &out.phi, dt_next)?;
        }
        Ok(ServoOutput {
            command: out.twist,
            errors,
            desired,
            phi: out.phi,
            depth_estimate: depth,
            lambda_z: self.estimator.lambda_z(),
            measurement,
            reconstruction,
            tracked,
            features: pixels,
        })
    }

    /// Eq. 15 on this frame: the history stack takes the frame's sample (error signals,
    /// desired signals and the realised motion), then ẑ₁* is integrated over the coming
    /// interval `dt_next`; the gradient term uses φ of the ω_c applied over it.
    fn learn_depth(
        &mut self,
        t: f64,
        errors: &ErrorSignals,
        desired_now: &DesiredSignals,
        realised: &RealisedMotion,
        phi: &Vector3<f64>,
        dt_next: f64,
    ) -> Result<(), ServoError> {
        self.estimator.observe(&EstimatorSample {
            t,
            errors: *errors,
            p_ed: desired_now.p_ed,
            p_ed_dot: desired_now.p_ed_dot,
            twist: realised.twist,
            twist_integral: realised.twist_integral,
        })?;
        self.estimator.advance(&errors.e_v, phi, dt_next)?;
        Ok(())
    }

    /// A picture's inliers reconstructed on the plane n*ᵀ m̄* = d̂*.
    fn tracked_points(
        &self,
        reference: Vec<Point2<f64>>,
        current: Vec<Point2<f64>>,
        quality: Quality,
        d_star: f64,
        normal: &Vector3<f64>,
    ) -> Result<TrackedPoints, ServoError> {
        let m_star: Vec<_> = reference
            .iter()
            .map(|p| self.config.intrinsics.normalized_of_pixel(p))
            .collect();
        let points_reference = reconstruct_on_plane(d_star, normal, &m_star)?;
        Ok(TrackedPoints {
            reference,
            current,
            points_reference,
            quality,
        })
    }
}

/// p ∝ G p*, dehomogenised; `None` at infinity or behind.
fn transfer(g: &Matrix3<f64>, p: &Point2<f64>) -> Option<Point2<f64>> {
    let x = g * Vector3::new(p.x, p.y, 1.0);
    let q = Point2::new(x.x / x.z, x.y / x.z);
    (x.z.abs() > 1e-300 && q.x.is_finite() && q.y.is_finite()).then_some(q)
}

/// A front end's G as a projective homography over its correspondences (all inliers),
/// with the RMS of its forward transfer error.
fn given_projective(
    g: &Matrix3<f64>,
    m: &Measurement,
) -> Result<ProjectiveHomography, HomographyError> {
    let norm = g.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(HomographyError::Degenerate(
            "the front end's homography is not finite".into(),
        ));
    }
    let mut sum = 0.0;
    for (r, c) in m.reference.iter().zip(&m.current) {
        let q = transfer(g, r).ok_or_else(|| {
            HomographyError::Degenerate(
                "the front end's homography maps a point to infinity".into(),
            )
        })?;
        sum += (q - c).norm_squared();
    }
    Ok(ProjectiveHomography {
        g: g / norm,
        inliers: vec![true; m.reference.len()],
        rms_transfer_px: (sum / m.reference.len().max(1) as f64).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::exp_so3;
    use crate::na::{Isometry3, Point3, Translation3, UnitQuaternion};

    /// The reference set-up's camera looking at a 0.2 × 0.15 m picture on the plane z = 0.5
    /// (world), seen from F* (turned a little) and from a current camera that sees only part
    /// of it.
    struct Scene {
        a: Intrinsics,
        reference: Isometry3<f64>,
        current: Isometry3<f64>,
        centre: Point3<f64>,
        corners: Vec<Point3<f64>>,
        grid: Vec<Point3<f64>>,
    }

    fn scene() -> Scene {
        let pose = |t: [f64; 3], r: [f64; 3]| {
            Isometry3::from_parts(
                Translation3::new(t[0], t[1], t[2]),
                UnitQuaternion::from_rotation_matrix(&exp_so3(&Vector3::from(r))),
            )
        };
        let on_plane = |x: f64, y: f64| Point3::new(x, y, 0.5);
        let grid = (0..15)
            .flat_map(|i| (0..11).map(move |j| (i, j)))
            .map(|(i, j)| {
                on_plane(
                    -0.1 + 0.2 * i as f64 / 14.0,
                    -0.075 + 0.15 * j as f64 / 10.0,
                )
            })
            .collect();
        Scene {
            a: Intrinsics::centered(800.0, 640, 480),
            reference: pose([0.03, -0.02, 0.05], [0.05, -0.08, 0.3]),
            // Closer, shifted and turned: the picture's left part leaves the image.
            current: pose([0.09, 0.01, 0.22], [-0.1, 0.12, -0.2]),
            centre: on_plane(0.0, 0.0),
            corners: vec![
                on_plane(-0.1, -0.075),
                on_plane(0.1, -0.075),
                on_plane(0.1, 0.075),
                on_plane(-0.1, 0.075),
            ],
            grid,
        }
    }

    fn config(a: Intrinsics) -> ServoConfig {
        ServoConfig {
            intrinsics: a,
            gains: Gains::default(),
            estimator: EstimatorConfig {
                z_hat0: Some(0.3),
                ..Default::default()
            },
            estimate: EstimateOptions::default(),
            tracker: NormalTrackerConfig::default(),
            law: LawConfig::default(),
        }
    }

    fn picture_config() -> PictureConfig {
        PictureConfig {
            ransac: RansacOptions::default(),
            min_points: 12,
            min_area_px: 2000.0,
        }
    }

    /// The grid points seen by both cameras as a measurement (no G given).
    fn measurement(s: &Scene) -> Measurement {
        let (reference, current): (Vec<_>, Vec<_>) = s
            .grid
            .iter()
            .filter_map(|p| {
                let r = s.a.project_world(&s.reference, p)?;
                let c = s.a.project_world(&s.current, p)?;
                (s.a.contains(&r, 0.0) && s.a.contains(&c, 0.0)).then_some((r, c))
            })
            .unzip();
        Measurement {
            reference,
            current,
            homography: None,
            quality: Quality::default(),
        }
    }

    fn servo(s: &Scene) -> VisualServo {
        let virtual_reference = std::iter::once(&s.centre)
            .chain(&s.corners)
            .map(|p| s.a.project_world(&s.reference, p).unwrap())
            .collect();
        VisualServo::for_picture(config(s.a), virtual_reference, picture_config()).unwrap()
    }

    #[test]
    fn virtual_feature_point_matches_the_truth_in_a_partial_view() {
        let s = scene();
        let m = measurement(&s);
        // Part of the picture is out of view: fewer points than the grid, centre included.
        assert!(m.reference.len() < s.grid.len() && m.reference.len() > 30);
        let mut servo = servo(&s);
        let out = servo
            .step_observed(
                0.0,
                &Observation::Picture(m),
                &RealisedMotion::default(),
                0.01,
            )
            .unwrap();
        let p1 = s.a.project_world(&s.current, &s.centre).unwrap();
        let z_star = s.reference.inverse_transform_point(&s.centre).z;
        let z = s.current.inverse_transform_point(&s.centre).z;
        assert!(
            (out.features[0] - p1).norm() < 1e-8,
            "{:?} vs {p1:?}",
            out.features[0]
        );
        assert!((out.errors.alpha1 - z_star / z).abs() < 1e-10);
        // Every virtual point (the corners too, out of the image or not) is the truth.
        for (px, p) in out
            .features
            .iter()
            .zip(std::iter::once(&s.centre).chain(&s.corners))
        {
            let truth = s.a.project(&s.current.inverse_transform_point(p)).unwrap();
            assert!((px - truth).norm() < 1e-7);
        }
        // e_v against the reference as the desired image: [u₁ − u₁*, v₁ − v₁*, −ln α₁].
        let p1_star = s.a.project_world(&s.reference, &s.centre).unwrap();
        let e_v = Vector3::new(p1.x - p1_star.x, p1.y - p1_star.y, -(z_star / z).ln());
        assert!((out.errors.e_v - e_v).norm() < 1e-8);
        // R of the decomposition is the true rotation F* → F.
        let r_true = s.current.rotation.inverse() * s.reference.rotation;
        let r = UnitQuaternion::from_rotation_matrix(&out.measurement.solution.rotation);
        assert!(r.angle_to(&r_true) < 1e-9);
        // The tracked points reconstructed with the true depth would be exact; with ẑ₁* they
        // are scaled by ẑ₁*/z₁*.
        let tracked = out.tracked.unwrap();
        assert_eq!(tracked.quality.inliers, tracked.reference.len());
        let scale = 0.3 / z_star;
        for (px, rec) in tracked.reference.iter().zip(&tracked.points_reference) {
            let truth = s
                .grid
                .iter()
                .map(|p| s.reference.inverse_transform_point(p).coords)
                .find(|p| (s.a.project(&Point3::from(*p)).unwrap() - px).norm() < 1e-9)
                .unwrap();
            assert!((rec - truth * scale).norm() < 1e-9);
        }
    }

    #[test]
    fn a_given_homography_is_used_as_it_is() {
        let s = scene();
        let mut m = measurement(&s);
        let estimated = estimate_projective(&m.reference, &m.current, &Default::default())
            .unwrap()
            .g;
        m.homography = Some(estimated * -3.0);
        m.quality.inliers = m.reference.len();
        let mut servo = servo(&s);
        let out = servo
            .step_observed(
                0.0,
                &Observation::Picture(m),
                &RealisedMotion::default(),
                0.01,
            )
            .unwrap();
        let p1 = s.a.project_world(&s.current, &s.centre).unwrap();
        assert!((out.features[0] - p1).norm() < 1e-8);
        assert!(out.measurement.projective.rms_transfer_px < 1e-8);
    }

    #[test]
    fn too_few_or_bunched_points_are_a_tracking_error() {
        let s = scene();
        let full = measurement(&s);
        let mut servo = servo(&s);
        let mut few = full.clone();
        few.reference.truncate(8);
        few.current.truncate(8);
        let err = servo
            .step_observed(
                0.0,
                &Observation::Picture(few),
                &RealisedMotion::default(),
                0.01,
            )
            .unwrap_err();
        assert!(
            matches!(
                err,
                ServoError::Tracking(TrackError::TooFewPoints { points: 8, .. })
            ),
            "{err}"
        );
        // Enough points but all within a few pixels of one another.
        let mut bunched = full.clone();
        let c = bunched.current[0];
        let r = bunched.reference[0];
        for (k, (pr, pc)) in bunched
            .reference
            .iter_mut()
            .zip(bunched.current.iter_mut())
            .enumerate()
        {
            let d = Vector3::new((k % 5) as f64, (k / 5) as f64, 0.0);
            *pr = Point2::new(r.x + d.x, r.y + d.y);
            *pc = Point2::new(c.x + d.x, c.y + d.y);
        }
        let err = servo
            .step_observed(
                0.0,
                &Observation::Picture(bunched),
                &RealisedMotion::default(),
                0.01,
            )
            .unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("need at least 12 spanning 2000 px²"), "{msg}");
        // Dots handed to a picture's pipeline are refused, not misread.
        let err = servo
            .step(0.0, &full.current, &RealisedMotion::default(), 0.01)
            .unwrap_err();
        assert!(matches!(err, ServoError::WrongObservation { .. }));
    }
}
