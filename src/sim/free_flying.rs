//! The ideal free-flying camera bed: a fast mode, like ViSP's vpSimulatorCamera but with
//! the full homography front end in the loop.

use super::source::{prepare_servo, FeatureSource, ProjectedFeatures, ServoSetup};
use crate::camera::Intrinsics;
use crate::control::{
    EstimatorConfig, Gains, LawConfig, RealisedMotion, ServoConfig, ServoError, ServoOutput,
};
use crate::geometry::{log_so3, se3_exp_body, Twist};
use crate::homography::{EstimateOptions, NormalTrackerConfig};
use crate::na::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

/// Errors of a simulation bed.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The arm could not be set up or driven.
    #[error(transparent)]
    Robot(#[from] crate::robot::RobotError),
    /// A setting is out of range.
    #[error("invalid {field}: {why}")]
    InvalidConfig {
        /// Which setting.
        field: &'static str,
        /// What is wrong.
        why: String,
    },
    /// The target is not (wholly) visible in an image the run needs before it starts.
    #[error("the target is not in view of the {which} camera: {reason}")]
    NotInView {
        /// "reference", "initial" or "desired".
        which: String,
        /// What the feature source said.
        reason: String,
    },
    /// The pipeline failed before the run started.
    #[error(transparent)]
    Servo(#[from] ServoError),
}

pub use crate::scenario::DesiredMotion;

/// Translation (m) and rotation (rad) error between two camera poses.
pub fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let dt = (a.translation.vector - b.translation.vector).norm();
    let dr = log_so3(&(a.rotation.inverse() * b.rotation).to_rotation_matrix()).norm();
    (dt, dr)
}

/// Settings of the free-flying camera bed.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeFlyingConfig {
    /// Feature points in the world, in id order (id 0 is the paper's feature 1).
    pub points_world: Vec<Point3<f64>>,
    /// Camera pose at t = 0.
    pub initial_pose: Isometry3<f64>,
    /// The reference camera F*; `None` takes the camera at t = 0, as in the paper.
    pub reference_pose: Option<Isometry3<f64>>,
    /// The desired camera pose or trajectory (turned into desired images).
    pub desired: DesiredMotion,
    /// Camera (and control) rate, Hz; the twist is held between frames.
    pub camera_rate_hz: f64,
    /// Run length, seconds.
    pub duration_s: f64,
    /// The pipeline: intrinsics A, gains, estimator, homography options, prior normal.
    pub servo: ServoConfig,
    /// Gaussian pixel noise σ on every image (reference and desired included).
    pub pixel_noise_px: f64,
    /// Images reach the controller this many frames late.
    pub latency_frames: usize,
    /// Noise seed.
    pub seed: u64,
    /// Half window (samples) of the desired-trajectory smoother.
    pub trajectory_half_window: usize,
}

impl FreeFlyingConfig {
    /// MATH.md's reference set-up: f = 800 px, 640×480, 4 points on a 0.1 m square at
    /// 0.5 m in front of the desired camera, start 0.146 m and 20° off, ẑ_1*(0) = 0.5 z_1*,
    /// 1 kHz, K = 1, γ_1 = 2e-6, γ_2 = 1, N = 20.
    pub fn reference_setup() -> Self {
        let intrinsics = Intrinsics::centered(800.0, 640, 480);
        // World = desired camera frame; the plane z = 0.5 faces it.
        let points_world = vec![
            Point3::new(-0.05, -0.05, 0.5),
            Point3::new(0.05, -0.05, 0.5),
            Point3::new(0.05, 0.05, 0.5),
            Point3::new(-0.05, 0.05, 0.5),
        ];
        let desired = Isometry3::identity();
        // 0.146 m off and 20.2° rotated: looking at a point beside the target centre and
        // rolled about the optical axis. (With K_ω = 1, ė_ω = −K_ω e_ω gives θ(10 s) =
        // θ₀ e^{−10}: a 0.001° floor at 10 s needs θ₀ < 22°.)
        let p0 = Vector3::new(0.1, -0.08, -0.07);
        let look =
            UnitQuaternion::rotation_between(&Vector3::z(), &(Vector3::new(0.07, -0.07, 0.5) - p0))
                .unwrap_or_else(UnitQuaternion::identity);
        let roll = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 20f64.to_radians());
        let initial_pose = Isometry3::from_parts(Translation3::from(p0), look * roll);
        let z_true = initial_pose.inverse_transform_point(&points_world[0]).z;
        Self {
            points_world,
            initial_pose,
            reference_pose: None,
            desired: DesiredMotion::Fixed(desired),
            camera_rate_hz: 1000.0,
            duration_s: 10.0,
            servo: ServoConfig {
                intrinsics,
                gains: Gains::default(),
                estimator: EstimatorConfig {
                    z_hat0: 0.5 * z_true,
                    ..Default::default()
                },
                estimate: EstimateOptions::default(),
                tracker: NormalTrackerConfig::default(),
                law: LawConfig::default(),
            },
            pixel_noise_px: 0.0,
            latency_frames: 0,
            seed: 1,
            trajectory_half_window: 4,
        }
    }
}

/// One camera frame of a free-flying run.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameLog {
    /// Frame time.
    pub t: f64,
    /// Ground-truth camera pose.
    pub pose: Isometry3<f64>,
    /// Ground-truth desired pose.
    pub desired_pose: Isometry3<f64>,
    /// ‖p_wc − p_wd‖, metres.
    pub translation_error_m: f64,
    /// Angle of R_wcᵀ R_wd, radians.
    pub rotation_error_rad: f64,
    /// e_v.
    pub e_v: Vector3<f64>,
    /// e_ω.
    pub e_omega: Vector3<f64>,
    /// ẑ_1* used at this frame.
    pub depth_estimate: f64,
    /// λ_z.
    pub lambda_z: f64,
    /// Commanded twist.
    pub command: Twist,
    /// Largest reconstruction error over the features in F*, metres.
    pub reconstruction_max_error_m: f64,
    /// The feature pixels the controller saw, in id order.
    pub pixels: Vec<Point2<f64>>,
}

/// The result of a free-flying run.
#[derive(Debug, Clone, PartialEq)]
pub struct FreeFlyingRun {
    /// One entry per processed frame.
    pub frames: Vec<FrameLog>,
    /// The true z_1*.
    pub depth_true: f64,
    /// Finite-excitation time T (first λ_z > 0).
    pub excitation_time: Option<f64>,
    /// Why the run stopped early (features lost, pipeline failure), if it did.
    pub stop_reason: Option<String>,
    /// Reconstructed feature coordinates in F* at the last frame.
    pub reconstruction_reference: Vec<Vector3<f64>>,
    /// True feature coordinates in F*.
    pub truth_reference: Vec<Vector3<f64>>,
    /// Pixels of the features in the first desired image.
    pub desired_pixels: Vec<Point2<f64>>,
}

impl FreeFlyingRun {
    /// The last frame.
    pub fn last(&self) -> Option<&FrameLog> {
        self.frames.last()
    }
}

/// Run the ideal free-flying camera bed: the camera pose is integrated exactly from the
/// commanded twist (SE(3) exponential, twist held between frames); points are projected
/// with A, optionally with seeded pixel noise and latency; the full homography front end,
/// controller and estimator run on every frame.
pub fn run_free_flying(cfg: &FreeFlyingConfig) -> Result<FreeFlyingRun, SimError> {
    if !(cfg.camera_rate_hz.is_finite() && cfg.camera_rate_hz > 0.0) {
        return Err(SimError::InvalidConfig {
            field: "camera_rate_hz",
            why: format!("{} is not a positive rate", cfg.camera_rate_hz),
        });
    }
    if !(cfg.duration_s.is_finite() && cfg.duration_s > 0.0) {
        return Err(SimError::InvalidConfig {
            field: "duration_s",
            why: format!("{} is not a positive duration", cfg.duration_s),
        });
    }
    if !(cfg.pixel_noise_px.is_finite() && cfg.pixel_noise_px >= 0.0) {
        return Err(SimError::InvalidConfig {
            field: "pixel_noise_px",
            why: format!("{} must be ≥ 0", cfg.pixel_noise_px),
        });
    }
    let dt = 1.0 / cfg.camera_rate_hz;
    let frames = (cfg.duration_s * cfg.camera_rate_hz).round() as usize;
    let mut source = ProjectedFeatures::new(
        cfg.servo.intrinsics,
        cfg.points_world.clone(),
        cfg.pixel_noise_px,
        cfg.seed,
    );
    let reference_pose = cfg.reference_pose.unwrap_or(cfg.initial_pose);
    let (mut servo, desired_pixels) = prepare_servo(
        &mut source,
        &reference_pose,
        &cfg.initial_pose,
        &ServoSetup {
            servo: &cfg.servo,
            desired: &cfg.desired,
            frames,
            frame_dt: dt,
            trajectory_half_window: cfg.trajectory_half_window,
        },
    )?;

    let truth_reference: Vec<Vector3<f64>> = cfg
        .points_world
        .iter()
        .map(|p| reference_pose.inverse_transform_point(p).coords)
        .collect();
    let depth_true = truth_reference[0].z;

    let mut pose = cfg.initial_pose;
    let mut command = Twist::zero();
    let mut last_integral = Twist::zero();
    // Images in flight: (capture time, pixels, realised motion up to that time).
    let mut queue: std::collections::VecDeque<(f64, Vec<Point2<f64>>, RealisedMotion)> =
        Default::default();
    let mut logs = Vec::with_capacity(frames);
    let mut stop_reason = None;
    let mut last_out: Option<ServoOutput> = None;
    for k in 0..=frames {
        let t = k as f64 * dt;
        match source.observe(&pose) {
            Ok(px) => queue.push_back((
                t,
                px,
                RealisedMotion {
                    twist: command,
                    twist_integral: last_integral,
                },
            )),
            Err(loss) => {
                stop_reason = Some(format!("features lost at t = {t:.3} s: {}", loss.reason));
                break;
            }
        }
        if queue.len() > cfg.latency_frames {
            let (t_img, px, realised) = queue.pop_front().unwrap_or_default();
            match servo.step(t_img, &px, &realised, dt) {
                Ok(out) => {
                    command = out.command;
                    let desired_pose = cfg.desired.pose_at(t);
                    let (te, re) = pose_error(&pose, &desired_pose);
                    let rec_err = out
                        .reconstruction
                        .points_reference
                        .iter()
                        .zip(&truth_reference)
                        .map(|(a, b)| (a - b).norm())
                        .fold(0.0, f64::max);
                    logs.push(FrameLog {
                        t,
                        pose,
                        desired_pose,
                        translation_error_m: te,
                        rotation_error_rad: re,
                        e_v: out.errors.e_v,
                        e_omega: out.errors.e_omega,
                        depth_estimate: out.depth_estimate,
                        lambda_z: out.lambda_z,
                        command,
                        reconstruction_max_error_m: rec_err,
                        pixels: px,
                    });
                    last_out = Some(out);
                }
                Err(e) => {
                    stop_reason = Some(format!("pipeline failed at t = {t:.3} s: {e}"));
                    break;
                }
            }
        }
        if k == frames {
            break;
        }
        let (dr, dp) = se3_exp_body(&command, dt);
        pose *= Isometry3::from_parts(
            Translation3::from(dp),
            UnitQuaternion::from_rotation_matrix(&dr),
        );
        last_integral = Twist::new(command.v * dt, command.w * dt);
    }
    Ok(FreeFlyingRun {
        frames: logs,
        depth_true,
        excitation_time: servo.estimator().excitation_time(),
        stop_reason,
        reconstruction_reference: last_out
            .map(|o| o.reconstruction.points_reference)
            .unwrap_or_default(),
        truth_reference,
        desired_pixels,
    })
}
