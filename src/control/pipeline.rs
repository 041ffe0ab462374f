//! The [`VisualServo`] pipeline, the only place the stages are wired: pixels → homography
//! to the reference image → error signals against the desired trajectory → control law →
//! depth estimator → reconstruction.

use super::estimator::{DepthEstimator, EstimatorConfig, EstimatorSample};
use super::law::{control_law, Gains};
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
use crate::na::{Point2, Vector3};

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
    /// ẑ_1* used for this command (before the update).
    pub depth_estimate: f64,
    /// λ_z of the history stack.
    pub lambda_z: f64,
    /// The homography measurement.
    pub measurement: HomographyMeasurement,
    /// Scene reconstructed with the current ẑ_1* and n*.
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

/// The paper's loop from pixels to a camera twist: homography to the reference image,
/// error signals against the desired trajectory, eqs. 13–14, eq. 15, reconstruction.
#[derive(Debug, Clone)]
pub struct VisualServo {
    config: ServoConfig,
    reference_pixels: Vec<Point2<f64>>,
    m_star: Vec<Vector3<f64>>,
    tracker: NormalTracker,
    trajectory: DesiredTrajectory,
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

    /// (p_ed, Θ_d) of one desired image, via its homography to the reference.
    fn desired_sample(&mut self, pixels: &[Point2<f64>]) -> Result<[f64; 6], ServoError> {
        let m = self.measure(pixels)?;
        let pe = p_e(&pixels[0], m.euclidean.alphas[0]);
        let th = log_so3(&m.solution.rotation);
        Ok([pe.x, pe.y, pe.z, th.x, th.y, th.z])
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
        for img in images {
            samples.push(self.desired_sample(img)?);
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
        let desired_now = self.trajectory.eval(t);
        // The command is held for `dt_next`: feed forward the desired velocities of the
        // middle of that interval. (With the derivatives at t, a zero-order hold leaves a
        // steady tracking error of about Θ̈_d Δt / (2K); at mid-interval it is O(Δt²).)
        let ahead = self.trajectory.eval(t + 0.5 * dt_next.max(0.0));
        let desired = DesiredSignals {
            p_ed_dot: ahead.p_ed_dot,
            theta_d_dot: ahead.theta_d_dot,
            ..desired_now
        };
        let alpha1 = measurement.euclidean.alphas[0];
        let errors = ErrorSignals::new(
            &measurement.solution.rotation,
            alpha1,
            &pixels[0],
            &self.config.intrinsics,
            &desired,
        )?;
        let depth_estimate = self.estimator.depth_estimate();
        let out = control_law(&errors, &desired, depth_estimate, &self.config.gains)?;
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
        let m_cur: Vec<_> = pixels
            .iter()
            .map(|p| self.config.intrinsics.normalized_of_pixel(p))
            .collect();
        let normal = measurement
            .solution
            .normal
            .unwrap_or_else(|| self.tracker.normal());
        let reconstruction = reconstruct(
            depth_estimate,
            &normal,
            &self.m_star,
            &m_cur,
            &measurement.euclidean.alphas,
            &measurement.solution.t_over_d,
        )?;
        Ok(ServoOutput {
            command: out.twist,
            errors,
            desired,
            phi: out.phi,
            depth_estimate,
            lambda_z: self.estimator.lambda_z(),
            measurement,
            reconstruction,
        })
    }
}
