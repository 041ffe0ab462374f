//! The camera-in-hand arm loop: physics at its rate, the camera at its rate, features →
//! homography → controller → joint mapping, the command held between frames, and the
//! estimator fed the realised twist from the encoders.

use std::collections::VecDeque;
use std::time::Instant;

use crate::control::{RealisedMotion, ServoConfig, ServoOutput};
use crate::geometry::Twist;
use crate::na::{Isometry3, Point2, Point3, Vector3};
use crate::report::{StopReason, TelemetryRow};
use crate::robot::{Arm, MappingConfig, TwistMapper};

use super::source::{prepare_servo, ServoSetup};
pub use super::source::{FeatureLoss, FeatureSource, ProjectedFeatures};
use super::{pose_error, DesiredMotion, SimError};

/// How the run starts.
#[derive(Debug, Clone, PartialEq)]
pub enum InitialCondition {
    /// Joint angles.
    Joints(Vec<f64>),
    /// A camera pose reached by inverse kinematics from `seed`, or (without one) the
    /// solution farthest from the joint limits over several deterministic seeds.
    CameraPose {
        /// Requested optical-frame pose in the world.
        pose: Isometry3<f64>,
        /// IK seed (joint angles).
        seed: Option<Vec<f64>>,
    },
}

/// When a run ends before its duration, and when it counts as converged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StopCriteria {
    /// Converged below this translation error, metres.
    pub translation_tol_m: f64,
    /// ... and this rotation error, radians.
    pub rotation_tol_rad: f64,
    /// ... and (when given) this relative depth error.
    pub depth_tol: Option<f64>,
    /// For this long, seconds.
    pub hold_s: f64,
    /// End the run once converged.
    pub stop_when_converged: bool,
    /// Diverged when the translation error exceeds this multiple of its initial value.
    pub max_error_growth: f64,
    /// Diverged above this translation error, metres.
    pub max_translation_error_m: f64,
    /// Diverged above this rotation error, radians.
    pub max_rotation_error_rad: f64,
    /// Frames the features may stay lost (zero velocity held) before the run ends.
    pub feature_loss_grace_frames: usize,
}

impl Default for StopCriteria {
    fn default() -> Self {
        Self {
            translation_tol_m: 1e-3,
            rotation_tol_rad: 0.1f64.to_radians(),
            depth_tol: None,
            hold_s: 1.0,
            stop_when_converged: false,
            max_error_growth: 10.0,
            max_translation_error_m: 0.5,
            max_rotation_error_rad: 120f64.to_radians(),
            feature_loss_grace_frames: 0,
        }
    }
}

/// Settings of the arm loop (the library form of a scenario).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmLoopConfig {
    /// Camera rate, Hz (the physics rate is the arm's).
    pub camera_rate_hz: f64,
    /// Run length, seconds.
    pub duration_s: f64,
    /// Images reach the controller this many frames late.
    pub latency_frames: usize,
    /// Initial configuration.
    pub initial: InitialCondition,
    /// F*; `None` takes the camera at t = 0.
    pub reference_pose: Option<Isometry3<f64>>,
    /// Desired camera pose or trajectory (rendered into desired images).
    pub desired: DesiredMotion,
    /// The pipeline: intrinsics A, gains, estimator, homography options, prior normal.
    pub servo: ServoConfig,
    /// Half window of the desired-trajectory smoother, frames.
    pub trajectory_half_window: usize,
    /// Twist → joint mapping.
    pub mapping: MappingConfig,
    /// Stop criteria.
    pub stop: StopCriteria,
    /// True feature coordinates in the world, for the reconstruction error.
    pub points_world: Vec<Point3<f64>>,
}

/// Wall time spent per stage over a run, seconds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StageTimes {
    /// Rendering and feature extraction (the feature source).
    pub features: f64,
    /// Homography, controller and estimator.
    pub control: f64,
    /// Twist → joint mapping.
    pub mapping: f64,
    /// Physics steps.
    pub physics: f64,
}

/// What a frame callback sees.
pub struct FrameEvent<'a> {
    /// Frame index.
    pub index: usize,
    /// Frame time.
    pub t: f64,
    /// Ground-truth camera pose.
    pub camera_pose: Isometry3<f64>,
    /// The arm, for outside views.
    pub arm: &'a Arm,
}

/// The result of an arm run.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmRun {
    /// One row per camera frame.
    pub rows: Vec<TelemetryRow>,
    /// Why it ended.
    pub stop_reason: StopReason,
    /// The same in words.
    pub stop_message: String,
    /// True z_1*.
    pub depth_true: f64,
    /// Finite-excitation time T.
    pub excitation_time: Option<f64>,
    /// RMS and max reconstruction error over the features at the last frame, metres.
    pub reconstruction_rms_m: Option<f64>,
    /// Max reconstruction error, metres.
    pub reconstruction_max_m: Option<f64>,
    /// Largest joint-limit violation seen at any physics step, radians (or metres).
    pub max_joint_limit_violation: f64,
    /// Camera positions per frame (world).
    pub camera_positions: Vec<[f64; 3]>,
    /// Desired camera positions per frame (world).
    pub desired_positions: Vec<[f64; 3]>,
    /// Desired pixels of the features (first desired image).
    pub desired_features: Vec<[f64; 2]>,
    /// Wall time per stage.
    pub stage_times: StageTimes,
    /// The camera pose at t = 0 (F* by default).
    pub initial_camera_pose: Isometry3<f64>,
}

/// An image on its way to the controller: capture time, what was measured, and the
/// realised motion up to the capture.
type InFlight = (f64, Result<Vec<Point2<f64>>, FeatureLoss>, RealisedMotion);

fn violation(arm: &Arm, q: &[f64]) -> f64 {
    arm.joint_limits()
        .iter()
        .zip(q)
        .map(|(l, &x)| (l.lower - x).max(x - l.upper).max(0.0))
        .fold(0.0, f64::max)
}

/// Put the arm at its initial configuration (IK when a camera pose is requested).
pub fn apply_initial_condition(arm: &mut Arm, initial: &InitialCondition) -> Result<(), SimError> {
    let q = match initial {
        InitialCondition::Joints(q) => q.clone(),
        InitialCondition::CameraPose {
            pose,
            seed: Some(seed),
        } => arm.solve_ik(pose, seed)?,
        InitialCondition::CameraPose { pose, seed: None } => arm.solve_ik_spread(pose, 12, 0)?,
    };
    arm.set_configuration(&q)?;
    Ok(())
}

/// Run the camera-in-hand loop on `arm` (already loaded; its physics rate is the loop's)
/// with features from `source`. `on_frame` is called once per camera frame (frame dumps).
pub fn run_arm(
    arm: &mut Arm,
    source: &mut dyn FeatureSource,
    cfg: &ArmLoopConfig,
    on_frame: &mut dyn FnMut(&FrameEvent<'_>),
) -> Result<ArmRun, SimError> {
    let bad = |field: &'static str, why: String| SimError::InvalidConfig { field, why };
    if !(cfg.camera_rate_hz.is_finite() && cfg.camera_rate_hz > 0.0) {
        return Err(bad(
            "camera_rate_hz",
            format!("{} is not a positive rate", cfg.camera_rate_hz),
        ));
    }
    if !(cfg.duration_s.is_finite() && cfg.duration_s > 0.0) {
        return Err(bad(
            "duration_s",
            format!("{} is not a positive duration", cfg.duration_s),
        ));
    }
    let physics_dt = arm.dt();
    let frame_dt_nominal = 1.0 / cfg.camera_rate_hz;
    let steps_per_frame = (frame_dt_nominal / physics_dt).round().max(1.0) as usize;
    let frame_dt = steps_per_frame as f64 * physics_dt;
    let frames = (cfg.duration_s / frame_dt).round() as usize;
    let mapper = TwistMapper::new(cfg.mapping)?;

    apply_initial_condition(arm, &cfg.initial)?;
    let state0 = arm.state();
    let initial_camera_pose = state0.camera_pose;
    let reference_pose = cfg.reference_pose.unwrap_or(initial_camera_pose);
    let (mut servo, desired_pixels) = prepare_servo(
        source,
        &reference_pose,
        &initial_camera_pose,
        &ServoSetup {
            servo: &cfg.servo,
            desired: &cfg.desired,
            frames,
            frame_dt,
            trajectory_half_window: cfg.trajectory_half_window,
        },
    )?;
    let desired_features = desired_pixels.iter().map(|p| [p.x, p.y]).collect();

    let truth_reference: Vec<Vector3<f64>> = cfg
        .points_world
        .iter()
        .map(|p| reference_pose.inverse_transform_point(p).coords)
        .collect();
    let depth_true = truth_reference.first().map_or(f64::NAN, |p| p.z);

    let mut times = StageTimes::default();
    let mut rows = Vec::with_capacity(frames + 1);
    let mut camera_positions = Vec::with_capacity(frames + 1);
    let mut desired_positions = Vec::with_capacity(frames + 1);
    let mut queue: VecDeque<InFlight> = VecDeque::new();
    let mut qdot_cmd = vec![0.0; arm.dof()];
    let mut integral = Twist::zero();
    let mut max_violation = violation(arm, &state0.q);
    let mut lost_frames = 0usize;
    let mut last_out: Option<ServoOutput> = None;
    let mut initial_error: Option<f64> = None;
    let mut converged_since: Option<f64> = None;
    let (mut stop_reason, mut stop_message) = (
        StopReason::DurationElapsed,
        String::from("duration elapsed"),
    );

    for k in 0..=frames {
        let t = k as f64 * frame_dt;
        let state = arm.state();
        let t0 = Instant::now();
        let observed = source.observe(&state.camera_pose);
        times.features += t0.elapsed().as_secs_f64();
        queue.push_back((
            t,
            observed,
            RealisedMotion {
                twist: state.realised_twist,
                twist_integral: integral,
            },
        ));
        integral = Twist::zero();
        on_frame(&FrameEvent {
            index: k,
            t,
            camera_pose: state.camera_pose,
            arm,
        });

        let desired_pose = cfg.desired.pose_at(t);
        let (te, re) = pose_error(&state.camera_pose, &desired_pose);
        let mut row = TelemetryRow {
            t,
            twist_real: state.realised_twist.to_array(),
            q: state.q.clone(),
            qd: state.qdot.clone(),
            translation_error_mm: te * 1e3,
            rotation_error_deg: re.to_degrees(),
            depth_true,
            z_hat: servo.estimator().depth_estimate(),
            lambda_z: servo.estimator().lambda_z(),
            ..Default::default()
        };
        camera_positions.push(state.camera_pose.translation.vector.into());
        desired_positions.push(desired_pose.translation.vector.into());

        let mut halt: Option<(StopReason, String)> = None;
        if queue.len() > cfg.latency_frames {
            let (t_img, observed, realised) = queue.pop_front().expect("queue is non-empty");
            match observed {
                Ok(px) => {
                    lost_frames = 0;
                    row.features = px.iter().map(|p| Some([p.x, p.y])).collect();
                    let t1 = Instant::now();
                    let step = servo.step(t_img, &px, &realised, frame_dt);
                    times.control += t1.elapsed().as_secs_f64();
                    match step {
                        Ok(out) => {
                            let t2 = Instant::now();
                            let cmd = mapper.map(arm, &state.q, &out.command);
                            times.mapping += t2.elapsed().as_secs_f64();
                            qdot_cmd = cmd.qdot.clone();
                            row.e_v = out.errors.e_v.into();
                            row.e_omega = out.errors.e_omega.into();
                            row.twist_cmd = out.command.to_array();
                            row.z_hat = out.depth_estimate;
                            row.lambda_z = out.lambda_z;
                            row.position_limited = !cmd.position_limited.is_empty();
                            row.velocity_saturated = cmd.velocity_scale < 1.0 - 1e-12;
                            row.damped = cmd.damping > 0.0;
                            last_out = Some(out);
                        }
                        Err(e) => {
                            halt = Some((
                                StopReason::Failed,
                                format!("pipeline failed at t = {t:.3} s: {e}"),
                            ));
                        }
                    }
                }
                Err(loss) => {
                    lost_frames += 1;
                    qdot_cmd.iter_mut().for_each(|v| *v = 0.0);
                    if lost_frames > cfg.stop.feature_loss_grace_frames {
                        halt = Some((
                            StopReason::FeaturesLost,
                            format!("features lost at t = {t_img:.3} s: {}", loss.reason),
                        ));
                    }
                }
            }
        }
        // Divergence and convergence from ground truth.
        if halt.is_none() {
            let init = *initial_error.get_or_insert(te.max(1e-6));
            if !(te <= cfg.stop.max_translation_error_m) || !(re <= cfg.stop.max_rotation_error_rad)
            {
                halt = Some((
                    StopReason::Diverged,
                    format!(
                        "pose error {:.1} mm / {:.1}° past the divergence limit at t = {t:.3} s",
                        te * 1e3,
                        re.to_degrees()
                    ),
                ));
            } else if te > cfg.stop.max_error_growth * init {
                halt = Some((
                    StopReason::Diverged,
                    format!("translation error grew {:.1}× at t = {t:.3} s", te / init),
                ));
            }
            let depth_ok = cfg
                .stop
                .depth_tol
                .is_none_or(|d| ((row.z_hat - depth_true) / depth_true).abs() < d);
            if te < cfg.stop.translation_tol_m && re < cfg.stop.rotation_tol_rad && depth_ok {
                let since = *converged_since.get_or_insert(t);
                if cfg.stop.stop_when_converged && t - since >= cfg.stop.hold_s {
                    halt = Some((StopReason::Converged, format!("converged at t = {t:.3} s")));
                }
            } else {
                converged_since = None;
            }
        }
        rows.push(row);
        if let Some((r, m)) = halt {
            stop_reason = r;
            stop_message = m;
            // Stop safely: zero joint velocity, let the motors hold the arm.
            let zero = vec![0.0; arm.dof()];
            for _ in 0..steps_per_frame {
                arm.step(&zero)?;
            }
            break;
        }
        if k == frames {
            break;
        }
        let t3 = Instant::now();
        for _ in 0..steps_per_frame {
            arm.step(&qdot_cmd)?;
            let s = arm.state();
            if !s.realised_twist.is_finite() || s.q.iter().any(|v| !v.is_finite()) {
                return Err(SimError::InvalidConfig {
                    field: "physics",
                    why: format!("the physics produced a non-finite state at t = {t:.3} s"),
                });
            }
            integral.v += s.realised_twist.v * physics_dt;
            integral.w += s.realised_twist.w * physics_dt;
            max_violation = max_violation.max(violation(arm, &s.q));
        }
        times.physics += t3.elapsed().as_secs_f64();
    }

    let (reconstruction_rms_m, reconstruction_max_m) = match &last_out {
        Some(out) if out.reconstruction.points_reference.len() == truth_reference.len() => {
            let errs: Vec<f64> = out
                .reconstruction
                .points_reference
                .iter()
                .zip(&truth_reference)
                .map(|(a, b)| (a - b).norm())
                .collect();
            let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt();
            (Some(rms), errs.iter().copied().reduce(f64::max))
        }
        _ => (None, None),
    };
    Ok(ArmRun {
        rows,
        stop_reason,
        stop_message,
        depth_true,
        excitation_time: servo.estimator().excitation_time(),
        reconstruction_rms_m,
        reconstruction_max_m,
        max_joint_limit_violation: max_violation,
        camera_positions,
        desired_positions,
        desired_features,
        stage_times: times,
        initial_camera_pose,
    })
}
