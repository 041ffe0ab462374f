//! The ideal free-flying camera bed: a fast mode, like ViSP's vpSimulatorCamera but with
//! the full homography front end in the loop.

use super::core::{servo_of_run, LoopCore, Timing, Truth};
use super::outcome::{FrameEvent, NoObserver, RunObserver, RunOutcome};
pub use super::source::CameraModel;
use super::source::{
    interrupted_or, prepare_servo, Dropout, FeatureLoss, FeatureSource, PictureSetup,
    ProjectedFeatures, ServoSetup, Undistorted, View,
};
use super::ProjectedPicture;
use crate::camera::Intrinsics;
use crate::control::{EstimatorConfig, Gains, LawConfig, RealisedMotion, ServoConfig, ServoError};
use crate::geometry::{log_so3, se3_exp_body, Twist};
use crate::homography::{EstimateOptions, NormalTrackerConfig};
use crate::na::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use crate::outcome::{Stop, StopCriteria};
use crate::report::TelemetryRow;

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
    /// The target is not (wholly) visible in an image the run needs before it starts (out
    /// of view, undetectable, or hidden by the arm), or a picture's front end cannot track
    /// that image.
    #[error("{}", not_in_view_message(which, loss))]
    NotInView {
        /// "reference", "initial" or "desired".
        which: String,
        /// What the feature source said.
        #[source]
        loss: FeatureLoss,
    },
    /// The pipeline failed before the run started.
    #[error(transparent)]
    Servo(#[from] ServoError),
    /// The caller's interrupt flag was raised during the set-up (the beds turn this into
    /// an `interrupted` outcome with no frames).
    #[error("interrupted during the set-up ({during})")]
    Interrupted {
        /// What the set-up was doing, in words.
        during: String,
    },
}

/// "the desired camera does not see the whole target: …", or for a picture's front end
/// that lost track (the picture may be wholly in view) "the desired image is not tracked:
/// points: …".
fn not_in_view_message(which: &str, loss: &FeatureLoss) -> String {
    match loss {
        FeatureLoss::Tracking { .. } => format!("the {which} image is not tracked: {loss}"),
        loss => format!("the {which} camera does not see the whole target: {loss}"),
    }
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
    /// Stop criteria (divergence, convergence, feature loss).
    pub stop: StopCriteria,
    /// The true camera and its imperfections; `servo.intrinsics` is what the controller
    /// believes.
    pub camera: CameraModel,
    /// A picture target (then `points_world` holds its virtual points and the source
    /// projects `picture.grid_world`); `None` for dots.
    pub picture: Option<PictureSetup>,
}

impl FreeFlyingConfig {
    /// The reference set-up (docs/conventions.md): f = 800 px, 640×480, 4 points on a 0.1 m square at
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
                    z_hat0: Some(0.5 * z_true),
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
            stop: StopCriteria::default(),
            camera: CameraModel::ideal(intrinsics),
            picture: None,
        }
    }
}

/// Run the ideal free-flying camera bed: the camera pose is integrated exactly from the
/// commanded twist (SE(3) exponential, twist held between frames); points are projected
/// with A, optionally with seeded pixel noise and latency; the full homography front end,
/// controller and estimator run on every frame. Returns the same [`RunOutcome`] as the
/// arm loop (no joint columns); the realised twist is the command.
pub fn run_free_flying(cfg: &FreeFlyingConfig) -> Result<RunOutcome, SimError> {
    run_free_flying_observed(cfg, &mut NoObserver)
}

/// The ideal feature source of a free-flying run: the dots, or the picture's grid,
/// projected with A (through the lens) and seeded pixel noise.
fn projected_source(cfg: &FreeFlyingConfig) -> Box<dyn FeatureSource + Send> {
    match &cfg.picture {
        None => Box::new(
            ProjectedFeatures::new(
                cfg.camera.intrinsics,
                cfg.points_world.clone(),
                cfg.pixel_noise_px,
                cfg.seed,
            )
            .with_distortion(cfg.camera.distortion),
        ),
        Some(picture) => Box::new(
            ProjectedPicture::new(
                cfg.camera.intrinsics,
                picture.grid_world.clone(),
                cfg.pixel_noise_px,
                cfg.seed,
            )
            .with_distortion(cfg.camera.distortion),
        ),
    }
}

/// [`run_free_flying`] with an observer (progress, streaming telemetry, interrupts).
pub fn run_free_flying_observed(
    cfg: &FreeFlyingConfig,
    observer: &mut dyn RunObserver,
) -> Result<RunOutcome, SimError> {
    let mut projected = projected_source(cfg);
    run_free_flying_with(cfg, projected.as_mut(), observer)
}

/// [`run_free_flying_observed`] with the caller's feature source instead of the ideal
/// projection: a rendered picture tracked by its front end, or a source of the caller's
/// own. The source sees the true camera (with its lens); the bed undistorts what it
/// reports through the believed lens, as for the projection.
pub fn run_free_flying_with(
    cfg: &FreeFlyingConfig,
    features: &mut (dyn FeatureSource + Send),
    observer: &mut dyn RunObserver,
) -> Result<RunOutcome, SimError> {
    let started = std::time::Instant::now();
    if !(cfg.pixel_noise_px.is_finite() && cfg.pixel_noise_px >= 0.0) {
        return Err(SimError::InvalidConfig {
            field: "pixel_noise_px",
            why: format!("{} must be ≥ 0", cfg.pixel_noise_px),
        });
    }
    let dt_nominal = 1.0 / cfg.camera_rate_hz;
    let timing = Timing::new(cfg.camera_rate_hz, cfg.duration_s, dt_nominal)?;
    timing.check_latency(cfg.latency_frames)?;
    let mut source = Undistorted {
        inner: features,
        believed: cfg.servo.intrinsics,
        lens: cfg.camera.believed_distortion,
    };
    let reference_pose = cfg.reference_pose.unwrap_or(cfg.initial_pose);
    let prepared = prepare_servo(
        &mut source,
        &reference_pose,
        &View::target_only(cfg.initial_pose),
        &ServoSetup::new(
            &cfg.servo,
            &cfg.desired,
            (timing.frames, timing.frame_dt),
            cfg.trajectory_half_window,
            &cfg.camera,
        )
        .with_picture(cfg.picture.as_ref())
        .with_interrupt(observer.setup_interrupt()),
    );
    let truth = Truth::new(
        cfg.camera.intrinsics,
        cfg.points_world.clone(),
        reference_pose,
    );
    let (pipeline, desired_pixels) = match interrupted_or(prepared, &truth, started)? {
        Ok(prepared) => prepared,
        Err(outcome) => return Ok(outcome),
    };
    let lens = (cfg.servo.intrinsics, cfg.camera.believed_distortion);
    let servo = servo_of_run(pipeline, &mut source, lens, timing.frame_dt)?;
    let mut run = FreeFlyingLoop {
        core: LoopCore::new(servo, truth, cfg.latency_frames, cfg.stop),
        dropout: Dropout::new(cfg.camera.dropout_probability, cfg.seed),
        pose: cfg.initial_pose,
        command: Twist::zero(),
        last_integral: Twist::zero(),
        rows: Vec::with_capacity(timing.frames + 1),
        camera_poses: Vec::with_capacity(timing.frames + 1),
        desired_poses: Vec::with_capacity(timing.frames + 1),
    };
    run.core.times.setup = started.elapsed().as_secs_f64();
    let rendered_in_setup = source.render_seconds();
    let stop = run.frames(&mut source, cfg, timing, observer);
    // The source's drawing counts as the render stage, not as detection.
    let times = &mut run.core.times;
    times.render = source.render_seconds() - rendered_in_setup;
    times.detect = (times.detect - times.render).max(0.0);
    Ok(run.into_outcome(stop, desired_pixels))
}

impl FreeFlyingLoop {
    /// The run's outcome once it stopped with `stop`; `desired_pixels` are the features of
    /// the first desired image.
    fn into_outcome(self, stop: Stop, desired_pixels: Vec<Point2<f64>>) -> RunOutcome {
        let (reconstruction_rms_m, reconstruction_max_m) = self.core.reconstruction_errors();
        RunOutcome {
            depth_true: self.core.truth.depth(),
            frames_dropped: self.dropout.dropped,
            rows: self.rows,
            stop,
            excitation_time: self.core.servo.pipeline().estimator().excitation_time(),
            reconstruction_rms_m,
            reconstruction_max_m,
            max_joint_limit_violation: None,
            camera_poses: self.camera_poses,
            desired_poses: self.desired_poses,
            desired_features: desired_pixels.iter().map(|p| [p.x, p.y]).collect(),
            stage_times: self.core.times,
            picture: self.core.picture_outcome(),
        }
    }
}

/// The state of a free-flying run between frames.
struct FreeFlyingLoop {
    core: LoopCore,
    dropout: Dropout,
    pose: Isometry3<f64>,
    /// The twist held until the next frame.
    command: Twist,
    /// The motion over the last frame interval (the command times dt).
    last_integral: Twist,
    rows: Vec<TelemetryRow>,
    camera_poses: Vec<Isometry3<f64>>,
    desired_poses: Vec<Isometry3<f64>>,
}

impl FreeFlyingLoop {
    fn frames(
        &mut self,
        source: &mut dyn FeatureSource,
        cfg: &FreeFlyingConfig,
        timing: Timing,
        observer: &mut dyn RunObserver,
    ) -> Stop {
        let dt = timing.frame_dt;
        for k in 0..=timing.frames {
            let t = k as f64 * dt;
            if let Err(stop) = self.frame(k, t, source, cfg, observer) {
                return stop;
            }
            if k == timing.frames {
                break;
            }
            let (dr, dp) = se3_exp_body(&self.command, dt);
            self.pose *= Isometry3::from_parts(
                Translation3::from(dp),
                UnitQuaternion::from_rotation_matrix(&dr),
            );
            self.last_integral = Twist::new(self.command.v * dt, self.command.w * dt);
        }
        Stop::duration_elapsed()
    }

    fn frame(
        &mut self,
        index: usize,
        t: f64,
        source: &mut dyn FeatureSource,
        cfg: &FreeFlyingConfig,
        observer: &mut dyn RunObserver,
    ) -> Result<(), Stop> {
        observer.on_frame(&FrameEvent {
            index,
            t,
            camera_pose: self.pose,
            arm: None,
            target_pose: None,
        })?;
        let t0 = std::time::Instant::now();
        let view = View::target_only(self.pose);
        let observed = match self.core.servo.front_end_mut() {
            Some(front_end) => source.observe_with(&view, front_end),
            None => source.observe(&view),
        };
        self.core.times.detect += t0.elapsed().as_secs_f64();
        let observed = self.dropout.apply(t, observed);
        let realised = RealisedMotion {
            twist: self.command,
            twist_integral: self.last_integral,
        };
        let desired_pose = cfg.desired.pose_at(t);
        let mut row = self.core.row(t, &self.pose, &desired_pose);
        self.camera_poses.push(self.pose);
        self.desired_poses.push(desired_pose);
        self.core.push(t, observed, realised);
        let processed = self.core.process(t, &mut row);
        let verdict = match processed {
            Ok(out) => {
                self.command = out.map_or_else(Twist::zero, |o| o.command);
                self.core.judge(&row).map_or(Ok(()), Err)
            }
            Err(stop) => {
                self.command = Twist::zero();
                Err(stop)
            }
        };
        row.twist_real = self.command.to_array();
        if let Some(tracked) = self.core.last_out.as_ref().and_then(|o| o.tracked.as_ref()) {
            observer.on_inliers(index, &tracked.current);
        }
        let streamed = observer.on_row(&row);
        self.rows.push(row);
        verdict.and(streamed)
    }
}
