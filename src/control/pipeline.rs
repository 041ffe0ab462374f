//! The [`VisualServo`] pipeline, the only place the stages are wired: pixels → homography
//! to the reference image → error signals against the desired trajectory → control law →
//! depth estimator → reconstruction.

use super::estimator::{DepthEstimator, EstimatorConfig, EstimatorSample};
use super::law::{DepthSource, Gains, LawConfig, LawInputs, ViewPose};
use super::reconstruction::{reconstruct, Reconstruction};
use super::signals::{p_e, DesiredSignals, ErrorSignals};
use super::trajectory::DesiredTrajectory;
use super::ControlError;
use crate::camera::Intrinsics;
use crate::geometry::{log_so3, Twist};
use crate::homography::{
    measure, EstimateOptions, HomographyError, HomographyMeasurement, NormalTracker,
    NormalTrackerConfig,
};
use crate::na::{Point2, Rotation3, Vector3};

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
    /// Scene reconstructed with the law's z_1* and n*.
    pub reconstruction: Reconstruction,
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
        }
        .with_reference_as_desired())
    }

    fn with_reference_as_desired(mut self) -> Self {
        let p = self.reference_pixels[0];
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

    /// (p_ed, Θ_d) of one desired image and its view, via its homography to the reference.
    fn desired_sample(
        &mut self,
        pixels: &[Point2<f64>],
    ) -> Result<([f64; 6], GoalView), ServoError> {
        let m = self.measure(pixels)?;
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
        Ok(([pe.x, pe.y, pe.z, th.x, th.y, th.z], view))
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
        let mut samples = Vec::with_capacity(images.len());
        let mut views = Vec::with_capacity(images.len());
        for img in images {
            let (sample, view) = self.desired_sample(img)?;
            samples.push(sample);
            views.push(view);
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
        Ok(())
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
            DepthSource::Estimate | DepthSource::Fixed => self.config.estimator.z_hat0,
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
        let measurement = self.measure(pixels)?;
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
            self.estimator.observe(&EstimatorSample {
                t,
                errors,
                p_ed: desired_now.p_ed,
                p_ed_dot: desired_now.p_ed_dot,
                twist: realised.twist,
                twist_integral: realised.twist_integral,
            })?;
            // The gradient term uses φ of the ω_c applied over the coming interval.
            self.estimator.advance(&errors.e_v, &out.phi, dt_next)?;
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
        })
    }
}
