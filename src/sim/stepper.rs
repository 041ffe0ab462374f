//! The arm loop one camera frame per call, for a caller that drives it (the Python
//! `Sim`): the same `ArmLoop` frames as [`run_arm`](super::arm::run_arm), with the camera
//! inline, each frame's command the law's or the caller's.
//!
//! A frame is sensed (picture taken, due image processed, the law's twist known) before
//! the caller decides; [`ArmStepper::step`] then commands it, runs the physics of its
//! interval and senses the next one. Stepping with [`FrameCommand::Law`] every frame gives
//! the telemetry of `run_arm` with the camera inline, row for row.

use crate::geometry::Twist;
use crate::na::{Isometry3, Matrix3, Point2};
use crate::outcome::{Stop, StopReason};
use crate::report::TelemetryRow;
use crate::robot::{Arm, TwistMapper, VisualInstance};

use super::arm::{ArmLoop, ArmLoopConfig, Camera, FrameCommand, Sensed, Started};
use super::outcome::{NoObserver, RunOutcome};
use super::source::FeatureSource;
use super::SimError;

/// Why a step was refused; the loop is unchanged.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// The run has ended; nothing more can be stepped.
    #[error("the run has ended ({0}); reset to start again")]
    Ended(String),
    /// The command does not fit the arm or is not finite.
    #[error("{0}")]
    BadCommand(String),
}

/// What the paper's law would command at the current frame, from its processed image.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoReport {
    /// The law's twist `[v; ω]` in its frame (eye-in-hand: the camera's optical frame).
    pub twist: Twist,
    /// e_v = p_e − p_ed (pixels, pixels, log ratio).
    pub e_v: [f64; 3],
    /// e_ω = Θ − Θ_d, radians.
    pub e_omega: [f64; 3],
    /// ẑ₁* the command used, metres.
    pub depth_estimate: f64,
    /// The projective homography G of the image (unit Frobenius norm).
    pub homography: Matrix3<f64>,
}

/// The loop as the caller sees it at the current frame.
#[derive(Debug, Clone)]
pub struct StepObservation {
    /// Frame index.
    pub index: usize,
    /// Simulated time, seconds.
    pub t: f64,
    /// The controller's feature pixels (undistorted) of this frame, `None` where missing.
    pub features: Vec<Option<[f64; 2]>>,
    /// Joint positions (encoders).
    pub joints: Vec<f64>,
    /// The true camera optical frame in the world (world ← camera).
    pub camera_pose: Isometry3<f64>,
    /// The law's output of the image processed this frame (`None` when none was).
    pub servo: Option<ServoReport>,
    /// The scene camera and the visuals in its scene, to render this frame's picture.
    pub view: (Isometry3<f64>, Vec<VisualInstance>),
    /// The camera twist the arm realised at this frame (encoders through the Jacobian), in
    /// the law's frame F: [v_x, v_y, v_z, ω_x, ω_y, ω_z], m/s and rad/s.
    pub realised_twist: [f64; 6],
}

/// The arm loop, stepped by the caller.
pub struct ArmStepper {
    arm: Arm,
    source: Box<dyn FeatureSource + Send>,
    cfg: ArmLoopConfig,
    mapper: TwistMapper,
    run: ArmLoop,
    desired_pixels: Vec<Point2<f64>>,
    /// The frame waiting for its command (`None` once the run ended).
    sensed: Option<Sensed>,
    stop: Option<Stop>,
}

impl ArmStepper {
    /// Set the loop up (as [`run_arm`](super::arm::run_arm) does) and sense frame 0. A run
    /// that ends at its first frame is already [`done`](Self::is_done). The camera is
    /// inline whatever `cfg.overlap_camera` says (the telemetry is the same).
    pub fn start(
        mut arm: Arm,
        mut source: Box<dyn FeatureSource + Send>,
        mut cfg: ArmLoopConfig,
    ) -> Result<Self, SimError> {
        cfg.overlap_camera = false;
        let (mut run, desired_pixels) = match ArmLoop::start(&mut arm, source.as_mut(), &cfg, None)?
        {
            Started::Ready(run, desired_pixels) => (*run, desired_pixels),
            // Only a caller's interrupt flag ends a set-up early, and this one has none.
            Started::Interrupted(outcome) => {
                return Err(SimError::Interrupted {
                    during: outcome.stop.message,
                })
            }
        };
        let mapper = TwistMapper::new(cfg.mapping)?;
        let sensed = {
            let mut src = run.undistorted(source.as_mut(), &cfg);
            let mut camera = Camera::Inline(&mut src);
            run.sense(0, &arm, &mut camera, &cfg, &mut NoObserver)
        };
        let (sensed, stop) = match sensed {
            Ok(s) => (Some(s), None),
            Err(stop) => (None, Some(stop)),
        };
        Ok(Self {
            arm,
            source,
            cfg,
            mapper,
            run,
            desired_pixels,
            sensed,
            stop,
        })
    }

    /// Command the current frame (`command`), run the physics of its interval and sense
    /// the next frame. A refused command leaves the loop as it was.
    pub fn step(&mut self, command: &FrameCommand) -> Result<(), StepError> {
        self.check(command)?;
        let Some(sensed) = self.sensed.take() else {
            let why = self.stop.as_ref().map_or("", |s| s.message.as_str());
            return Err(StepError::Ended(why.to_string()));
        };
        let mut src = self.run.undistorted(self.source.as_mut(), &self.cfg);
        let mut camera = Camera::Inline(&mut src);
        let result = self.run.step_frame(
            sensed,
            command,
            (&mut self.arm, &mut camera),
            &self.mapper,
            &self.cfg,
            &mut NoObserver,
        );
        match result {
            Ok(Some(next)) => self.sensed = Some(next),
            Ok(None) => self.stop = Some(Stop::duration_elapsed()),
            Err(stop) => self.stop = Some(stop),
        }
        Ok(())
    }

    /// Refuse a command of the wrong length or with non-finite values.
    fn check(&self, command: &FrameCommand) -> Result<(), StepError> {
        let (what, values, expected): (&str, Vec<f64>, usize) = match command {
            FrameCommand::Law => return Ok(()),
            FrameCommand::Twist(t) => ("twist", t.to_array().to_vec(), 6),
            FrameCommand::JointVelocities(q) => ("joint_velocities", q.clone(), self.arm.dof()),
        };
        if values.len() != expected {
            return Err(StepError::BadCommand(format!(
                "{what} has {} values; this arm needs {expected}",
                values.len()
            )));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(StepError::BadCommand(format!(
                "{what}[{i}] is {}: commands must be finite",
                values[i]
            )));
        }
        Ok(())
    }

    /// Whether the run has ended ([`stop`](Self::stop) says how).
    pub fn is_done(&self) -> bool {
        self.sensed.is_none()
    }

    /// How the run ended (`None` while it goes on).
    pub fn stop(&self) -> Option<&Stop> {
        self.stop.as_ref()
    }

    /// The arm.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    /// The loop's settings.
    pub fn config(&self) -> &ArmLoopConfig {
        &self.cfg
    }

    /// The features' pixels in the (first) desired image.
    pub fn desired_features(&self) -> &[Point2<f64>] {
        &self.desired_pixels
    }

    /// The rows recorded so far (one per commanded frame).
    pub fn rows(&self) -> &[TelemetryRow] {
        self.run.rows()
    }

    /// The current frame as the caller sees it; after the end, the last recorded frame
    /// with the arm at rest.
    pub fn observation(&self) -> StepObservation {
        let conf = &self.cfg.configuration;
        let (index, row, q, tool) = match &self.sensed {
            Some(s) => (s.index, Some(&s.row), s.q.clone(), s.tool),
            None => {
                let state = self.arm.state();
                let index = self.run.rows().len().saturating_sub(1);
                (index, self.run.rows().last(), state.q, state.camera_pose)
            }
        };
        let servo = self.run.servo_now.as_ref().map(|o| ServoReport {
            twist: o.command,
            e_v: o.errors.e_v.into(),
            e_omega: o.errors.e_omega.into(),
            depth_estimate: o.depth_estimate,
            homography: o.measurement.projective.g,
        });
        StepObservation {
            index,
            t: row.map_or(0.0, |r| r.t),
            features: row.map_or_else(Vec::new, |r| r.features.clone()),
            joints: q,
            camera_pose: conf.world_camera(&tool),
            servo: if self.sensed.is_some() { servo } else { None },
            view: (
                conf.view(&tool),
                conf.scene_visuals(&tool, self.arm.visuals()),
            ),
            realised_twist: row.map_or([0.0; 6], |r| r.twist_real),
        }
    }

    /// The outcome so far: how the run ended, or (while it goes on) an interrupted run
    /// at the current frame.
    pub fn outcome(&self) -> RunOutcome {
        let stop = self.stop.clone().unwrap_or_else(|| {
            let t = self.sensed.as_ref().map_or(0.0, |s| s.row.t);
            Stop::new(
                StopReason::Interrupted,
                format!("stepped to t = {t:.3} s; the run goes on"),
            )
        });
        let mut outcome = self.run.snapshot(stop, &self.desired_pixels);
        outcome.stage_times = self.run.stage_times(self.source.render_seconds());
        outcome
    }
}
