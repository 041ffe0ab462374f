//! The camera-in-hand arm loop: physics at its rate, the camera at its rate, features →
//! homography → controller → joint mapping, the command held between frames, and the
//! estimator fed the realised twist from the encoders.

use std::time::Instant;

use crate::control::{RealisedMotion, ServoConfig, ServoOutput};
use crate::geometry::Twist;
use crate::na::{Isometry3, Point2, Point3};
use crate::outcome::{Stage, Stop, StopCriteria, StopReason};
use crate::report::TelemetryRow;
use crate::robot::{Arm, JointCommand, MappingConfig, TwistMapper, VisualInstance};

use super::core::{LoopCore, Timing, Truth};
use super::outcome::{FrameEvent, RunObserver, RunOutcome};
use super::source::{prepare_servo, CameraModel, Dropout, ServoSetup, Undistorted};
pub use super::source::{FeatureLoss, FeatureSource, ProjectedFeatures, View};
use super::{DesiredMotion, SimError};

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
    /// Stop criteria (the scenario's `[stop]`).
    pub stop: StopCriteria,
    /// True feature coordinates in the world, for the reconstruction error.
    pub points_world: Vec<Point3<f64>>,
    /// The true camera and its imperfections (the controller's belief is in `servo`).
    pub camera: CameraModel,
    /// The true optical frame relative to the one the arm's kinematics place (the mount
    /// the twist → joint mapping believes in): true = believed × this.
    pub camera_mount_error: Isometry3<f64>,
    /// Seed of the dropped frames.
    pub seed: u64,
    /// With ≥ 1 frame of latency, render and detect each frame on a second thread while
    /// the physics of the next interval runs (same telemetry, less wall time).
    pub overlap_camera: bool,
}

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
/// with features from `source`. Every ending after the start (convergence, the duration,
/// divergence, feature loss, a failing stage, a stop requested by `observer`) is a
/// [`RunOutcome`] with the telemetry so far and the arm brought to rest; `Err` means the
/// run could not start. This is [`ArmStepper`] driven by the scenario's own law to the end.
pub fn run_arm(
    arm: &mut Arm,
    source: &mut (dyn FeatureSource + Send),
    cfg: &ArmLoopConfig,
    observer: &mut dyn RunObserver,
) -> Result<RunOutcome, SimError> {
    let mut stepper = ArmStepper::start(arm, source, cfg)?;
    stepper.run_to_end(arm, source, observer);
    Ok(stepper.outcome(source.render_seconds()))
}

/// What the caller commands for the coming frame interval; every command goes through the
/// same limits and dynamics as the law's.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Command {
    /// The scenario's own law: its twist through the twist → joint mapping, zero velocity
    /// on a frame without pipeline output (latency warm-up, lost features).
    #[default]
    Law,
    /// A camera twist (v_c, ω_c) in the camera's optical frame, m/s and rad/s, through the
    /// twist → joint mapping ([`TwistMapper::try_map`]).
    Twist(Twist),
    /// Joint velocities, rad/s, in [`Arm::joint_names`] order, through the mapping's
    /// velocity and position limits ([`TwistMapper::limit_joint_velocities`]).
    JointVelocities(Vec<f64>),
}

/// Why a step was refused (the run is left as it was).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// A joint velocity command of the wrong length.
    #[error("joint velocity command has {got} values; the arm has {expected} joints")]
    CommandLength {
        /// The arm's joints.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// A command with a NaN or infinite value.
    #[error("{what} command {values:?} is not finite")]
    NotFinite {
        /// "twist" or "joint velocity".
        what: &'static str,
        /// The values given.
        values: Vec<f64>,
    },
    /// The run has already ended.
    #[error("the run has ended ({0}); start a new one")]
    Ended(String),
    /// The loop renders on the camera thread (overlapped), so it cannot be stepped.
    #[error("this loop renders on the camera thread (overlap_camera with latency); start it with overlap_camera = false to step it")]
    Overlapped,
}

/// A frame measured and processed, waiting for the caller's command.
struct Pending {
    row: TelemetryRow,
    q: Vec<f64>,
    out: Option<ServoOutput>,
}

/// The arm loop one camera frame at a time. [`ArmStepper::start`] sets the run up;
/// the first [`ArmStepper::step`] measures frame 0, and each later one applies its command
/// to the frame measured last (mapping, limits, the stop criteria), runs the physics of one
/// frame interval and measures the next frame. [`run_arm`] is this stepper driven with
/// [`Command::Law`] until [`ArmStepper::done`], so a run stepped with the law has the same
/// telemetry.
pub struct ArmStepper {
    run: ArmLoop,
    mapper: TwistMapper,
    cfg: ArmLoopConfig,
    desired_pixels: Vec<Point2<f64>>,
    rendered_in_setup: f64,
    overlapped: bool,
    /// Index of the next frame to measure.
    next: usize,
    pending: Option<Pending>,
    stop: Option<Stop>,
}

impl ArmStepper {
    /// Place the arm, take the reference and desired images and build the pipeline; no
    /// frame is measured yet. `Err` means the run could not start.
    pub fn start(
        arm: &mut Arm,
        source: &mut (dyn FeatureSource + Send),
        cfg: &ArmLoopConfig,
    ) -> Result<Self, SimError> {
        let started = Instant::now();
        let timing = Timing::new(cfg.camera_rate_hz, cfg.duration_s, arm.dt())?;
        let mapper = TwistMapper::new(cfg.mapping)?;
        apply_initial_condition(arm, &cfg.initial)?;
        let initial_camera_pose = arm.state().camera_pose * cfg.camera_mount_error;
        let reference_pose = cfg.reference_pose.unwrap_or(initial_camera_pose);
        let mut source = undistorted(source, cfg);
        let initial_visuals = arm.visuals();
        let (servo, desired_pixels) = prepare_servo(
            &mut source,
            &reference_pose,
            &View {
                t_wc: initial_camera_pose,
                visuals: &initial_visuals,
            },
            &ServoSetup::new(
                &cfg.servo,
                &cfg.desired,
                (timing.frames, timing.frame_dt),
                cfg.trajectory_half_window,
                &cfg.camera,
            ),
        )?;
        let truth = Truth::new(
            cfg.camera.intrinsics,
            cfg.points_world.clone(),
            reference_pose,
        );
        let overlapped = cfg.overlap_camera && cfg.latency_frames >= 1;
        // Overlapped, each image reaches the queue one frame after its capture.
        let queue_latency = cfg.latency_frames - usize::from(overlapped);
        let mut run = ArmLoop {
            core: LoopCore::new(servo, truth, queue_latency, cfg.stop),
            dropout: Dropout::new(cfg.camera.dropout_probability, cfg.seed),
            outcome_rows: Vec::with_capacity(timing.frames + 1),
            camera_poses: Vec::with_capacity(timing.frames + 1),
            desired_poses: Vec::with_capacity(timing.frames + 1),
            qdot_cmd: vec![0.0; arm.dof()],
            integral: Twist::zero(),
            max_violation: violation(arm, &arm.state().q),
            timing,
        };
        run.core.times.setup = started.elapsed().as_secs_f64();
        Ok(Self {
            run,
            mapper,
            cfg: cfg.clone(),
            desired_pixels,
            rendered_in_setup: source.render_seconds(),
            overlapped,
            next: 0,
            pending: None,
            stop: None,
        })
    }

    /// One camera frame with `command` (see the type's documentation), the camera inline.
    /// A command of the wrong length or with non-finite values, a step after the end, or
    /// a stepper whose camera runs on its own thread is refused with the run unchanged;
    /// everything that ends the run (a mapping failure included) ends it with its results.
    pub fn step(
        &mut self,
        arm: &mut Arm,
        source: &mut (dyn FeatureSource + Send),
        command: &Command,
        observer: &mut dyn RunObserver,
    ) -> Result<(), StepError> {
        self.check(arm, command)?;
        let mut source = undistorted(source, &self.cfg);
        self.advance(arm, &mut Camera::Inline(&mut source), command, observer);
        Ok(())
    }

    /// Refuse a command that cannot be applied, before anything moves.
    fn check(&self, arm: &Arm, command: &Command) -> Result<(), StepError> {
        if let Some(stop) = &self.stop {
            return Err(StepError::Ended(stop.message.clone()));
        }
        if self.overlapped {
            return Err(StepError::Overlapped);
        }
        match command {
            Command::Law => Ok(()),
            Command::Twist(t) if !t.is_finite() => Err(StepError::NotFinite {
                what: "twist",
                values: t.to_array().to_vec(),
            }),
            Command::Twist(_) => Ok(()),
            Command::JointVelocities(q) if q.len() != arm.dof() => Err(StepError::CommandLength {
                expected: arm.dof(),
                got: q.len(),
            }),
            Command::JointVelocities(q) if !q.iter().all(|v| v.is_finite()) => {
                Err(StepError::NotFinite {
                    what: "joint velocity",
                    values: q.clone(),
                })
            }
            Command::JointVelocities(_) => Ok(()),
        }
    }

    /// Drive the run to its end with the scenario's law (on the camera thread when the
    /// configuration overlaps the camera with the physics).
    pub fn run_to_end(
        &mut self,
        arm: &mut Arm,
        source: &mut (dyn FeatureSource + Send),
        observer: &mut dyn RunObserver,
    ) {
        let mut source = undistorted(source, &self.cfg);
        if self.overlapped {
            self.frames_overlapped(arm, &mut source, observer);
        } else {
            self.frames(arm, &mut Camera::Inline(&mut source), observer);
        }
    }

    /// Whether the run has ended.
    pub fn done(&self) -> bool {
        self.stop.is_some()
    }

    /// How the run ended (`None` while it goes on).
    pub fn stop(&self) -> Option<&Stop> {
        self.stop.as_ref()
    }

    /// The rows of the frames acted on so far (a frame measured and waiting for its
    /// command is not among them).
    pub fn rows(&self) -> &[TelemetryRow] {
        &self.run.outcome_rows
    }

    /// The frame measured last, waiting for its command: its row so far (truth, features,
    /// the pipeline's signals), the joint angles it was measured at, and what the
    /// scenario's law would command now (`None` on a frame without pipeline output).
    pub fn pending(&self) -> Option<(&TelemetryRow, &[f64], Option<&ServoOutput>)> {
        self.pending
            .as_ref()
            .map(|p| (&p.row, &p.q[..], p.out.as_ref()))
    }

    /// The frame period, seconds: one step's simulated time.
    pub fn frame_dt(&self) -> f64 {
        self.run.timing.frame_dt
    }

    /// The index of the frame measured last.
    pub fn last_frame(&self) -> usize {
        self.next.saturating_sub(1)
    }

    /// The true camera pose of the frame measured last.
    pub fn camera_pose(&self) -> Option<&Isometry3<f64>> {
        self.run.camera_poses.last()
    }

    /// The pixels of the features in the (first) desired image.
    pub fn desired_pixels(&self) -> &[Point2<f64>] {
        &self.desired_pixels
    }

    /// The outcome so far; while the run goes on its stop is `interrupted` at the last
    /// frame acted on (what stopping now would record). `render_seconds` is the source's
    /// [`FeatureSource::render_seconds`] now (split off the detection time).
    pub fn outcome(&self, render_seconds: f64) -> RunOutcome {
        let stop = self.stop.clone().unwrap_or_else(|| {
            let t = self.run.outcome_rows.last().map_or(0.0, |r| r.t);
            Stop::new(
                StopReason::Interrupted,
                format!("in progress at t = {t:.3} s"),
            )
        });
        let mut times = self.run.core.times;
        times.render = render_seconds - self.rendered_in_setup;
        times.detect = (times.detect - times.render).max(0.0);
        self.run.outcome(stop, times, &self.desired_pixels)
    }

    /// Every frame with the law until one ends the run.
    fn frames(&mut self, arm: &mut Arm, camera: &mut Camera<'_>, observer: &mut dyn RunObserver) {
        while self.stop.is_none() {
            self.advance(arm, camera, &Command::Law, observer);
        }
    }

    /// [`ArmStepper::frames`] with the camera on its own thread: the image of frame k is
    /// rendered and detected while the physics of the interval after k runs, and reaches
    /// the controller at frame k + 1 (so this needs ≥ 1 frame of latency, which it then
    /// takes from). The telemetry is the same as with the camera inline.
    fn frames_overlapped(
        &mut self,
        arm: &mut Arm,
        source: &mut (dyn FeatureSource + Send),
        observer: &mut dyn RunObserver,
    ) {
        let (requests, jobs) = std::sync::mpsc::channel::<Request>();
        let (done, results) = std::sync::mpsc::channel::<Observed>();
        std::thread::scope(|scope| {
            scope.spawn(move || {
                while let Ok((t_wc, visuals)) = jobs.recv() {
                    let t0 = Instant::now();
                    let observed = source.observe(&View {
                        t_wc,
                        visuals: &visuals,
                    });
                    if done.send((observed, t0.elapsed().as_secs_f64())).is_err() {
                        break;
                    }
                }
            });
            let mut camera = Camera::Overlapped {
                requests,
                results,
                pending: None,
            };
            self.frames(arm, &mut camera, observer);
        });
    }

    /// Act on the pending frame with `command` (its end, the duration's end, the physics
    /// of the interval after it), then measure the next frame. Whatever ends the run is
    /// recorded in `self.stop`, the arm brought to rest unless the duration elapsed.
    fn advance(
        &mut self,
        arm: &mut Arm,
        camera: &mut Camera<'_>,
        command: &Command,
        observer: &mut dyn RunObserver,
    ) {
        if self.stop.is_some() {
            return;
        }
        if let Some(pending) = self.pending.take() {
            let t = pending.row.t;
            if let Err(stop) = self.act(arm, pending, command, observer) {
                return self.end(arm, stop);
            }
            if self.next > self.run.timing.frames {
                self.stop = Some(Stop::duration_elapsed());
                return;
            }
            if let Err(stop) = self.run.physics(arm, t) {
                return self.end(arm, stop);
            }
        }
        self.sense(arm, camera, observer);
    }

    /// Measure and process the next frame; a frame whose processing failed is recorded
    /// and ends the run at once.
    fn sense(&mut self, arm: &mut Arm, camera: &mut Camera<'_>, observer: &mut dyn RunObserver) {
        let index = self.next;
        self.next += 1;
        let t = index as f64 * self.run.timing.frame_dt;
        match self.run.sense(index, t, arm, camera, &self.cfg, observer) {
            Err(stop) => self.end(arm, stop),
            Ok((row, q, Ok(out))) => self.pending = Some(Pending { row, q, out }),
            Ok((row, _, Err(stop))) => {
                // The failure is the ending, whatever streaming the row says.
                let _ = observer.on_row(&row);
                self.run.outcome_rows.push(row);
                self.end(arm, stop);
            }
        }
    }

    /// The frame's command, then the stop criteria on its row; the row is streamed and
    /// kept.
    fn act(
        &mut self,
        arm: &Arm,
        pending: Pending,
        command: &Command,
        observer: &mut dyn RunObserver,
    ) -> Result<(), Stop> {
        let Pending { mut row, q, out } = pending;
        let law = out.as_ref().map(|o| &o.command);
        let result = self
            .run
            .command(arm, &self.mapper, &q, law, command, &mut row);
        let verdict = result.and_then(|_| match self.run.core.judge(&row) {
            Some(stop) => Err(stop),
            None => Ok(()),
        });
        let streamed = observer.on_row(&row);
        self.run.outcome_rows.push(row);
        verdict.and(streamed)
    }

    /// End the run with `stop`, the arm brought to rest.
    fn end(&mut self, arm: &mut Arm, stop: Stop) {
        self.run.come_to_rest(arm);
        self.stop = Some(stop);
    }
}

/// The source seen through the believed lens model (features undistorted with it).
fn undistorted<'a>(
    source: &'a mut (dyn FeatureSource + Send),
    cfg: &ArmLoopConfig,
) -> Undistorted<'a> {
    Undistorted {
        inner: source,
        believed: cfg.servo.intrinsics,
        lens: cfg.camera.believed_distortion,
    }
}

/// A measurement from the camera thread and the seconds it took.
type Observed = (Result<Vec<Point2<f64>>, FeatureLoss>, f64);

/// A frame's row so far, the joint angles it was measured at, and the pipeline's output
/// (or the stop its failure causes).
type Sensed = (TelemetryRow, Vec<f64>, Result<Option<ServoOutput>, Stop>);

/// A picture for the camera thread to take: the camera pose and the arm's visuals.
type Request = (Isometry3<f64>, Vec<VisualInstance>);

/// Where a frame's picture is taken.
enum Camera<'s> {
    /// Measured in the loop, before the frame's control.
    Inline(&'s mut (dyn FeatureSource + Send)),
    /// Measured on the camera thread during the next physics interval.
    Overlapped {
        requests: std::sync::mpsc::Sender<Request>,
        results: std::sync::mpsc::Receiver<Observed>,
        /// The capture in flight: its time and realised motion.
        pending: Option<(f64, RealisedMotion)>,
    },
}

fn camera_thread_stopped(t: f64) -> Stop {
    Stop::failed(
        StopReason::PipelineFailed,
        Stage::Render,
        format!("the camera thread stopped at t = {t:.3} s"),
    )
}

/// The state of an arm run between frames.
struct ArmLoop {
    core: LoopCore,
    dropout: Dropout,
    timing: Timing,
    outcome_rows: Vec<TelemetryRow>,
    camera_poses: Vec<Isometry3<f64>>,
    desired_poses: Vec<Isometry3<f64>>,
    /// The joint velocity command held until the next frame.
    qdot_cmd: Vec<f64>,
    /// ∫ realised twist over the current frame interval.
    integral: Twist,
    max_violation: f64,
}

impl ArmLoop {
    /// The run's outcome with `stop` and the stage times `times`.
    fn outcome(
        &self,
        stop: Stop,
        times: crate::outcome::StageTimes,
        desired_pixels: &[Point2<f64>],
    ) -> RunOutcome {
        let (reconstruction_rms_m, reconstruction_max_m) = self.core.reconstruction_errors();
        RunOutcome {
            depth_true: self.core.truth.depth(),
            rows: self.outcome_rows.clone(),
            stop,
            excitation_time: self.core.servo.estimator().excitation_time(),
            reconstruction_rms_m,
            reconstruction_max_m,
            max_joint_limit_violation: Some(self.max_violation),
            frames_dropped: self.dropout.dropped,
            camera_poses: self.camera_poses.clone(),
            desired_poses: self.desired_poses.clone(),
            desired_features: desired_pixels.iter().map(|p| [p.x, p.y]).collect(),
            stage_times: times,
        }
    }

    /// The measuring half of a camera frame: observe, process the image that is due.
    /// Returns the row so far, the joint angles, and the pipeline's output (or the stop
    /// its failure causes, the row then being final); `Err` ends the run without a row.
    fn sense(
        &mut self,
        index: usize,
        t: f64,
        arm: &Arm,
        camera: &mut Camera<'_>,
        cfg: &ArmLoopConfig,
        observer: &mut dyn RunObserver,
    ) -> Result<Sensed, Stop> {
        let state = arm.state();
        let camera_pose = state.camera_pose * cfg.camera_mount_error;
        observer.on_frame(&FrameEvent {
            index,
            t,
            camera_pose,
            arm: Some(arm),
        })?;
        let realised = RealisedMotion {
            twist: state.realised_twist,
            twist_integral: std::mem::replace(&mut self.integral, Twist::zero()),
        };
        self.capture(camera, t, (camera_pose, arm.visuals()), realised)?;
        let desired_pose = cfg.desired.pose_at(t);
        let mut row = self.core.row(t, &camera_pose, &desired_pose);
        row.twist_real = state.realised_twist.to_array();
        row.q = state.q.clone();
        row.qd = state.qdot;
        self.camera_poses.push(camera_pose);
        self.desired_poses.push(desired_pose);
        let processed = self.core.process(t, self.timing.frame_dt, &mut row);
        Ok((row, state.q, processed))
    }

    /// Take this frame's picture of the camera pose and the arm's visuals: measured now
    /// (inline), or handed to the camera thread after collecting the previous frame's
    /// measurement (overlapped). Either way the measurements reach the queue in capture
    /// order, each with its own realised motion.
    fn capture(
        &mut self,
        camera: &mut Camera<'_>,
        t: f64,
        (t_wc, visuals): Request,
        realised: RealisedMotion,
    ) -> Result<(), Stop> {
        match camera {
            Camera::Inline(source) => {
                let t0 = Instant::now();
                let observed = source.observe(&View {
                    t_wc,
                    visuals: &visuals,
                });
                self.core.times.detect += t0.elapsed().as_secs_f64();
                let observed = self.dropout.apply(t, observed);
                self.core.push(t, observed, realised);
            }
            Camera::Overlapped {
                requests,
                results,
                pending,
            } => {
                if let Some((t_prev, realised_prev)) = pending.take() {
                    let (observed, seconds) =
                        results.recv().map_err(|_| camera_thread_stopped(t))?;
                    self.core.times.detect += seconds;
                    let observed = self.dropout.apply(t_prev, observed);
                    self.core.push(t_prev, observed, realised_prev);
                }
                requests
                    .send((t_wc, visuals))
                    .map_err(|_| camera_thread_stopped(t))?;
                *pending = Some((t, realised));
            }
        }
        Ok(())
    }

    /// The joint command of this frame: the law's twist (zero velocity when it has none
    /// this frame), the caller's twist, or the caller's joint velocities, each through the
    /// mapping's limits. A caller's twist is recorded as the commanded twist; joint
    /// velocities have none (non-finite).
    fn command(
        &mut self,
        arm: &Arm,
        mapper: &TwistMapper,
        q: &[f64],
        law: Option<&Twist>,
        command: &Command,
        row: &mut TelemetryRow,
    ) -> Result<(), Stop> {
        let t0 = Instant::now();
        let mapped = match (command, law) {
            (Command::Law, None) => {
                self.qdot_cmd.iter_mut().for_each(|v| *v = 0.0);
                return Ok(());
            }
            (Command::Law, Some(twist)) => mapper.try_map(arm, q, twist),
            (Command::Twist(twist), _) => {
                row.twist_cmd = twist.to_array();
                mapper.try_map(arm, q, twist)
            }
            (Command::JointVelocities(qdot), _) => {
                row.twist_cmd = [f64::NAN; 6];
                mapper.limit_joint_velocities(arm, q, qdot)
            }
        };
        self.core.times.mapping += t0.elapsed().as_secs_f64();
        let cmd: JointCommand = mapped.map_err(|e| {
            Stop::failed(
                StopReason::PipelineFailed,
                Stage::Mapping,
                format!("mapping failed at t = {:.3} s: {e}", row.t),
            )
        })?;
        self.qdot_cmd.clone_from(&cmd.qdot);
        row.position_limited = !cmd.position_limited.is_empty();
        row.velocity_saturated = cmd.velocity_scale < 1.0 - 1e-12;
        row.damped = cmd.damping > 0.0;
        Ok(())
    }

    /// The physics steps of one frame interval with the held command.
    fn physics(&mut self, arm: &mut Arm, t: f64) -> Result<(), Stop> {
        let t0 = Instant::now();
        let dt = arm.dt();
        let failed = |why: String| {
            Stop::failed(
                StopReason::PipelineFailed,
                Stage::Physics,
                format!("physics failed at t = {t:.3} s: {why}"),
            )
        };
        for _ in 0..self.timing.steps_per_frame {
            arm.step(&self.qdot_cmd)
                .map_err(|e| failed(e.to_string()))?;
            let s = arm.state();
            if !s.realised_twist.is_finite() || s.q.iter().any(|v| !v.is_finite()) {
                return Err(failed("the state became non-finite".into()));
            }
            self.integral.v += s.realised_twist.v * dt;
            self.integral.w += s.realised_twist.w * dt;
            self.max_violation = self.max_violation.max(violation(arm, &s.q));
        }
        self.core.times.physics += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Stop safely: zero joint velocity for one frame interval, the motors hold the arm.
    fn come_to_rest(&mut self, arm: &mut Arm) {
        let zero = vec![0.0; arm.dof()];
        for _ in 0..self.timing.steps_per_frame {
            if arm.step(&zero).is_err() {
                break;
            }
        }
    }
}
