//! The arm loop: physics at its rate, the camera at its rate, features → homography →
//! controller → joint mapping, the command held between frames, and the estimator fed the
//! realised twist from the encoders. The arm carries the camera or the target
//! ([`Configuration`]); the loop itself is the same.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use crate::control::{Observation, RealisedMotion, ServoConfig, ServoOutput};
use crate::geometry::Twist;
use crate::na::{Isometry3, Point2, Point3};
use crate::outcome::{Stage, Stop, StopCriteria, StopReason};
use crate::report::TelemetryRow;
use crate::robot::{Arm, JointCommand, MappingConfig, TwistMapper, VisualInstance};

use super::core::{servo_of_run, LoopCore, Timing, Truth};
use super::outcome::{FrameEvent, RunObserver, RunOutcome};
use super::source::{
    interrupted_or, prepare_servo, CameraModel, Dropout, PictureSetup, ServoSetup, Undistorted,
};
pub use super::source::{FeatureLoss, FeatureSource, ProjectedFeatures, View};
use super::{Configuration, DesiredMotion, SimError};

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
    /// Desired pose or trajectory of the judged frame (the camera eye-in-hand, the target
    /// eye-to-hand), rendered into desired images.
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
    /// Which of camera and target the arm carries, with the camera mount or hand–eye
    /// error the mapping does not know about.
    pub configuration: Configuration,
    /// Seed of the dropped frames.
    pub seed: u64,
    /// With ≥ 1 frame of latency, render and detect each frame on a second thread while
    /// the physics of the next interval runs (same telemetry, less wall time).
    pub overlap_camera: bool,
    /// A picture target's virtual points and settings (then `points_world` holds the
    /// virtual points); `None` for dots.
    pub picture: Option<PictureSetup>,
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
/// run could not start.
pub fn run_arm(
    arm: &mut Arm,
    source: &mut (dyn FeatureSource + Send),
    cfg: &ArmLoopConfig,
    observer: &mut dyn RunObserver,
) -> Result<RunOutcome, SimError> {
    let (mut run, desired_pixels) =
        match ArmLoop::start(arm, source, cfg, observer.setup_interrupt())? {
            Started::Ready(run, desired_pixels) => (run, desired_pixels),
            Started::Interrupted(outcome) => return Ok(*outcome),
        };
    let mapper = TwistMapper::new(cfg.mapping)?;
    let mut source = run.undistorted(source, cfg);
    let stop = if run.overlapped {
        run.frames_overlapped(arm, &mut source, &mapper, cfg, observer)
    } else {
        run.frames(
            arm,
            &mut Camera::Inline(&mut source),
            &mapper,
            cfg,
            observer,
        )
    };
    run.end_times(source.render_seconds());
    Ok(run.outcome(stop, &desired_pixels))
}

/// What a caller commands for one frame instead of (or as) the law.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum FrameCommand {
    /// The law's twist, mapped to the joints (what [`run_arm`] does every frame).
    #[default]
    Law,
    /// A twist `[v; ω]` in the law's frame (eye-in-hand: the camera's, in its optical
    /// frame), mapped to the joints like the law's.
    Twist(Twist),
    /// Joint velocities, through the mapper's limits
    /// ([`TwistMapper::limit_joint_velocities`]).
    JointVelocities(Vec<f64>),
}

/// A measurement from the camera thread and the seconds it took.
type Observed = (Result<Observation, FeatureLoss>, f64);

/// A picture for the camera thread to take: the camera pose and the arm's visuals.
type Request = (Isometry3<f64>, Vec<VisualInstance>);

/// Where a frame's picture is taken.
pub(super) enum Camera<'s> {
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

/// What the joints are asked for in one frame.
enum Wanted {
    /// A tool twist for the mapper.
    Twist(Twist),
    /// Joint velocities for the mapper's limits.
    Joints(Vec<f64>),
}

/// How [`ArmLoop::start`] ended: the loop ready for its first frame with the first desired
/// image's pixels, or the outcome of a set-up the caller interrupted.
pub(super) enum Started {
    /// Both boxed: the loop holds the whole pipeline, the outcome a summary's worth.
    Ready(Box<ArmLoop>, Vec<Point2<f64>>),
    Interrupted(Box<RunOutcome>),
}

/// The state of an arm run between frames.
pub(super) struct ArmLoop {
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
    /// Render and detect on the camera thread ([`ArmLoopConfig::overlap_camera`] with ≥ 1
    /// frame of latency).
    pub(super) overlapped: bool,
    /// Seconds the source had rendered when the set-up ended.
    rendered_in_setup: f64,
    /// The pipeline's output of the frame sensed last (`None` when no image was processed).
    pub(super) servo_now: Option<ServoOutput>,
}

/// A frame after its image was processed, before its command: the row so far, the
/// encoders and tool pose it was taken at, and the law's tool twist (or the stop the
/// pipeline asked for).
pub(super) struct Sensed {
    pub(super) index: usize,
    pub(super) row: TelemetryRow,
    pub(super) q: Vec<f64>,
    pub(super) tool: Isometry3<f64>,
    law: Result<Option<Twist>, Stop>,
}

impl ArmLoop {
    /// Place the arm, prepare the pipeline (reference and desired images from `source`)
    /// and the loop's state before frame 0; also returns the desired pixels.
    pub(super) fn start(
        arm: &mut Arm,
        source: &mut (dyn FeatureSource + Send),
        cfg: &ArmLoopConfig,
        interrupt: Option<&AtomicBool>,
    ) -> Result<Started, SimError> {
        let started = Instant::now();
        let (prepared, truth, timing) = Self::prepare(arm, source, cfg, interrupt)?;
        let (pipeline, desired_pixels) = match interrupted_or(prepared, &truth, started)? {
            Ok(prepared) => prepared,
            Err(outcome) => return Ok(Started::Interrupted(Box::new(outcome))),
        };
        let lens = (cfg.servo.intrinsics, cfg.camera.believed_distortion);
        let servo = servo_of_run(pipeline, source, lens, timing.frame_dt)?;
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
            overlapped,
            rendered_in_setup: source.render_seconds(),
            servo_now: None,
        };
        run.core.times.setup = started.elapsed().as_secs_f64();
        Ok(Started::Ready(Box::new(run), desired_pixels))
    }

    /// Place the arm at its initial condition and prepare the pipeline from `source` (the
    /// reference image, the initial view, the desired images): the set-up of
    /// [`ArmLoop::start`], which a servo fed from outside shares. Returns the prepared
    /// pipeline with the first desired image's pixels (or the set-up's error, an interrupt
    /// among them), the ground truth and the loop's timing.
    #[allow(clippy::type_complexity)]
    pub(crate) fn prepare(
        arm: &mut Arm,
        source: &mut (dyn FeatureSource + Send),
        cfg: &ArmLoopConfig,
        interrupt: Option<&AtomicBool>,
    ) -> Result<
        (
            Result<(crate::control::VisualServo, Vec<Point2<f64>>), SimError>,
            Truth,
            Timing,
        ),
        SimError,
    > {
        let timing = Timing::new(cfg.camera_rate_hz, cfg.duration_s, arm.dt())?;
        timing.check_latency(cfg.latency_frames)?;
        TwistMapper::new(cfg.mapping)?;
        apply_initial_condition(arm, &cfg.initial)?;
        let tool0 = arm.state().camera_pose;
        let initial_camera_pose = cfg.configuration.view(&tool0);
        let reference_pose = cfg.reference_pose.unwrap_or(initial_camera_pose);
        let desired_view = cfg.configuration.desired_view(&cfg.desired);
        let initial_visuals = cfg.configuration.scene_visuals(&tool0, arm.visuals());
        let prepared = prepare_servo(
            &mut Undistorted {
                inner: source,
                believed: cfg.servo.intrinsics,
                lens: cfg.camera.believed_distortion,
            },
            &reference_pose,
            &View {
                t_wc: initial_camera_pose,
                visuals: &initial_visuals,
            },
            &ServoSetup::new(
                &cfg.servo,
                &desired_view,
                (timing.frames, timing.frame_dt),
                cfg.trajectory_half_window,
                &cfg.camera,
            )
            .with_picture(cfg.picture.as_ref())
            .with_interrupt(interrupt),
        );
        let truth = Truth::new(
            cfg.camera.intrinsics,
            cfg.points_world.clone(),
            reference_pose,
        );
        Ok((prepared, truth, timing))
    }

    /// `source` as the pipeline sees it: undistorted with the believed lens.
    pub(super) fn undistorted<'s>(
        &self,
        source: &'s mut (dyn FeatureSource + Send),
        cfg: &ArmLoopConfig,
    ) -> Undistorted<'s> {
        Undistorted {
            inner: source,
            believed: cfg.servo.intrinsics,
            lens: cfg.camera.believed_distortion,
        }
    }

    /// Split the source's render time out of the detect time, at the end of the run.
    pub(super) fn end_times(&mut self, rendered: f64) {
        self.core.times = self.stage_times(rendered);
    }

    /// The stage times with the source's render time (`rendered`, seconds since it was
    /// built) split out of the detect time, which measured both.
    pub(super) fn stage_times(&self, rendered: f64) -> crate::outcome::StageTimes {
        let mut times = self.core.times;
        times.render = rendered - self.rendered_in_setup;
        times.detect = (times.detect - times.render).max(0.0);
        times
    }

    /// The rows recorded so far.
    pub(super) fn rows(&self) -> &[TelemetryRow] {
        &self.outcome_rows
    }

    /// The run's outcome once it ended with `stop`.
    fn outcome(mut self, stop: Stop, desired_pixels: &[Point2<f64>]) -> RunOutcome {
        let rows = std::mem::take(&mut self.outcome_rows);
        let camera_poses = std::mem::take(&mut self.camera_poses);
        let desired_poses = std::mem::take(&mut self.desired_poses);
        RunOutcome {
            rows,
            camera_poses,
            desired_poses,
            ..self.snapshot(stop, desired_pixels)
        }
    }

    /// The outcome so far, as if the run ended now with `stop` (the loop goes on).
    pub(super) fn snapshot(&self, stop: Stop, desired_pixels: &[Point2<f64>]) -> RunOutcome {
        let (reconstruction_rms_m, reconstruction_max_m) = self.core.reconstruction_errors();
        RunOutcome {
            depth_true: self.core.truth.depth(),
            rows: self.outcome_rows.clone(),
            stop,
            excitation_time: self.core.servo.pipeline().estimator().excitation_time(),
            reconstruction_rms_m,
            reconstruction_max_m,
            max_joint_limit_violation: Some(self.max_violation),
            frames_dropped: self.dropout.dropped,
            camera_poses: self.camera_poses.clone(),
            desired_poses: self.desired_poses.clone(),
            desired_features: desired_pixels.iter().map(|p| [p.x, p.y]).collect(),
            stage_times: self.core.times,
            picture: self.core.picture_outcome(),
        }
    }

    /// Every frame until one ends the run; the arm is brought to rest before returning.
    fn frames(
        &mut self,
        arm: &mut Arm,
        camera: &mut Camera<'_>,
        mapper: &TwistMapper,
        cfg: &ArmLoopConfig,
        observer: &mut dyn RunObserver,
    ) -> Stop {
        let mut sensed = match self.sense(0, arm, camera, cfg, observer) {
            Ok(sensed) => sensed,
            Err(stop) => {
                self.come_to_rest(arm);
                return stop;
            }
        };
        let mut step = |sensed| {
            let command = &FrameCommand::Law;
            self.step_frame(sensed, command, (arm, camera), mapper, cfg, observer)
        };
        loop {
            match step(sensed) {
                Ok(Some(next)) => sensed = next,
                Ok(None) => return Stop::duration_elapsed(),
                Err(stop) => return stop,
            }
        }
    }

    /// Finish the sensed frame with `command` (record and judge its row), then run the
    /// physics of its interval and sense the next frame. `Ok(None)` after the last frame;
    /// on any ending the arm is brought to rest.
    pub(super) fn step_frame(
        &mut self,
        sensed: Sensed,
        command: &FrameCommand,
        (arm, camera): (&mut Arm, &mut Camera<'_>),
        mapper: &TwistMapper,
        cfg: &ArmLoopConfig,
        observer: &mut dyn RunObserver,
    ) -> Result<Option<Sensed>, Stop> {
        let k = sensed.index;
        let t = sensed.row.t;
        let result = self
            .act(sensed, command, arm, mapper, cfg, observer)
            .and_then(|_| {
                if k == self.timing.frames {
                    return Ok(None);
                }
                self.physics(arm, t, &cfg.configuration)?;
                self.sense(k + 1, arm, camera, cfg, observer).map(Some)
            });
        if result.is_err() {
            self.come_to_rest(arm);
        }
        result
    }

    /// [`ArmLoop::frames`] with the camera on its own thread: the image of frame k is
    /// rendered and detected while the physics of the interval after k runs, and reaches
    /// the controller at frame k + 1 (so this needs ≥ 1 frame of latency, which it then
    /// takes from). The telemetry is the same as with the camera inline.
    fn frames_overlapped(
        &mut self,
        arm: &mut Arm,
        source: &mut (dyn FeatureSource + Send),
        mapper: &TwistMapper,
        cfg: &ArmLoopConfig,
        observer: &mut dyn RunObserver,
    ) -> Stop {
        let (requests, jobs) = std::sync::mpsc::channel::<Request>();
        let (done, results) = std::sync::mpsc::channel::<Observed>();
        // The servo lends its front end to the camera thread, which measures each image
        // as it is drawn, and takes it back when the run ends.
        let mut lent = self.core.servo.take_front_end();
        std::thread::scope(|scope| {
            let camera_thread = scope.spawn(move || {
                while let Ok((t_wc, visuals)) = jobs.recv() {
                    let t0 = Instant::now();
                    let view = View {
                        t_wc,
                        visuals: &visuals,
                    };
                    let observed = match lent.as_deref_mut() {
                        Some(front_end) => source.observe_with(&view, front_end),
                        None => source.observe(&view),
                    };
                    if done.send((observed, t0.elapsed().as_secs_f64())).is_err() {
                        break;
                    }
                }
                lent
            });
            let mut camera = Camera::Overlapped {
                requests,
                results,
                pending: None,
            };
            let stop = self.frames(arm, &mut camera, mapper, cfg, observer);
            drop(camera);
            if let Ok(Some(front_end)) = camera_thread.join() {
                self.core.servo.set_front_end(front_end);
            }
            stop
        })
    }

    /// The first half of frame `index`: tell the observer, take the picture, process the
    /// image that is due. An `Err` (the observer's stop, a failed capture) ends the run
    /// before the frame has a row.
    pub(super) fn sense(
        &mut self,
        index: usize,
        arm: &Arm,
        camera: &mut Camera<'_>,
        cfg: &ArmLoopConfig,
        observer: &mut dyn RunObserver,
    ) -> Result<Sensed, Stop> {
        let t = index as f64 * self.timing.frame_dt;
        let state = arm.state();
        let (tool, conf) = (state.camera_pose, &cfg.configuration);
        observer.on_frame(&FrameEvent {
            index,
            t,
            camera_pose: conf.world_camera(&tool),
            arm: Some(arm),
            target_pose: conf.carried_target(&tool),
        })?;
        let realised_twist = conf.law_twist(&tool, &state.realised_twist);
        let realised = RealisedMotion {
            twist: realised_twist,
            twist_integral: std::mem::replace(&mut self.integral, Twist::zero()),
        };
        let view = conf.view(&tool);
        let visuals = conf.scene_visuals(&tool, arm.visuals());
        self.capture(camera, t, (view, visuals), realised)?;
        if let (true, Camera::Inline(source)) = (observer.wants_raw_frames(), &*camera) {
            if let Some(image) = source.last_image() {
                observer.on_raw_frame(index, t, image, &realised)?;
            }
        }
        let desired_pose = cfg.desired.pose_at(t);
        let mut row = self
            .core
            .row(t, &view, &conf.desired_view_at(&cfg.desired, t));
        let judged = conf.judged(&tool);
        let (te, re) = super::pose_error(&judged, &desired_pose);
        row.translation_error_mm = te * 1e3;
        row.rotation_error_deg = re.to_degrees();
        row.twist_real = realised_twist.to_array();
        row.q = state.q.clone();
        row.qd = state.qdot;
        self.camera_poses.push(judged);
        self.desired_poses.push(desired_pose);
        let processed = self.core.process(t, &mut row);
        let law = processed.map(|out| {
            let law = out.as_ref().map(|o| conf.tool_twist(&tool, &o.command));
            self.servo_now = out;
            law
        });
        Ok(Sensed {
            index,
            row,
            q: state.q,
            tool,
            law,
        })
    }

    /// The second half of a frame: the joint command (the law's or the caller's), then
    /// the row recorded and judged.
    fn act(
        &mut self,
        sensed: Sensed,
        command: &FrameCommand,
        arm: &Arm,
        mapper: &TwistMapper,
        cfg: &ArmLoopConfig,
        observer: &mut dyn RunObserver,
    ) -> Result<(), Stop> {
        let Sensed {
            index,
            mut row,
            q,
            tool,
            law,
        } = sensed;
        let result = law.and_then(|law| {
            let wanted = self.wanted(law, command, &tool, cfg, &mut row);
            let achieved = self.command(arm, mapper, &q, wanted, &mut row)?;
            if let (FrameCommand::JointVelocities(_), Some(achieved)) = (command, achieved) {
                row.twist_cmd = cfg.configuration.law_twist(&tool, &achieved).to_array();
            }
            Ok(())
        });
        let verdict = result.and_then(|_| match self.core.judge(&row) {
            Some(stop) => Err(stop),
            None => Ok(()),
        });
        if let Some(tracked) = self.core.last_out.as_ref().and_then(|o| o.tracked.as_ref()) {
            observer.on_inliers(index, &tracked.current);
        }
        let streamed = observer.on_row(&row);
        self.outcome_rows.push(row);
        verdict.and(streamed)
    }

    /// What the joints are asked for this frame: the law's tool twist (`law`, `None` when
    /// no image was processed), or the caller's twist (in the law's frame, recorded as
    /// the commanded twist) or joint velocities.
    fn wanted(
        &self,
        law: Option<Twist>,
        command: &FrameCommand,
        tool: &Isometry3<f64>,
        cfg: &ArmLoopConfig,
        row: &mut TelemetryRow,
    ) -> Option<Wanted> {
        match command {
            FrameCommand::Law => law.map(Wanted::Twist),
            FrameCommand::Twist(twist) => {
                row.twist_cmd = twist.to_array();
                Some(Wanted::Twist(cfg.configuration.tool_twist(tool, twist)))
            }
            FrameCommand::JointVelocities(qdot) => Some(Wanted::Joints(qdot.clone())),
        }
    }

    /// The joint command for the wanted motion (zero when there is none this frame),
    /// through the mapper and its limits; returns the tool twist it achieves.
    fn command(
        &mut self,
        arm: &Arm,
        mapper: &TwistMapper,
        q: &[f64],
        wanted: Option<Wanted>,
        row: &mut TelemetryRow,
    ) -> Result<Option<Twist>, Stop> {
        let Some(wanted) = wanted else {
            self.qdot_cmd.iter_mut().for_each(|v| *v = 0.0);
            return Ok(None);
        };
        let t0 = Instant::now();
        let mapped = match &wanted {
            Wanted::Twist(twist) => mapper.try_map(arm, q, twist),
            Wanted::Joints(qdot) => mapper.limit_joint_velocities(arm, q, qdot),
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
        Ok(Some(cmd.achieved_twist))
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
                let view = View {
                    t_wc,
                    visuals: &visuals,
                };
                let observed = match self.core.servo.front_end_mut() {
                    Some(front_end) => source.observe_with(&view, front_end),
                    None => source.observe(&view),
                };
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

    /// The physics steps of one frame interval with the held command, integrating the
    /// realised twist as the law sees it.
    fn physics(&mut self, arm: &mut Arm, t: f64, conf: &Configuration) -> Result<(), Stop> {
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
            let twist = conf.law_twist(&s.camera_pose, &s.realised_twist);
            self.integral.v += twist.v * dt;
            self.integral.w += twist.w * dt;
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
