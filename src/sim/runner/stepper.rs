//! A scenario's arm run one camera frame at a time: the loop [`super::run_scenario`] drives
//! to its end with the scenario's law, and a caller (the Python `Sim`) drives with twists
//! or joint velocities of their own. Both go through [`ArmStepper`], so a run stepped with
//! [`Command::Law`] has the telemetry of `run`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::geometry::Twist;
use crate::na::{Isometry3, Matrix3};
use crate::outcome::Stop;
use crate::pattern::Target;
use crate::report::{telemetry_columns, ReportError, Summary, TelemetryRow};
use crate::robot::{Arm, VisualInstance};
use crate::scenario::{Scenario, SimMode};
use crate::sensor::Degradation;
use crate::sim::arm::{ArmStepper, Command, StepError};
use crate::sim::{FeatureSource, NoObserver, RunObserver, RunOutcome, View};

use super::output::{summarise, Finish, Outputs};
use super::{
    arm_loop_config, intrinsics_of, load_arm, target_of, ArmJoints, FeatureMode, ProjectedFeatures,
    RenderedFeatures, RunError, RunOptions, RunOutput,
};
use crate::sim::rendered::{NoisyRendered, ProjectedNoise};

/// Where a stepped run's feature pixels come from.
enum Source {
    Projected(ProjectedFeatures),
    Rendered(Box<NoisyRendered>),
}

impl Source {
    fn as_dyn(&mut self) -> &mut (dyn FeatureSource + Send) {
        match self {
            Source::Projected(p) => p,
            Source::Rendered(r) => r.as_mut(),
        }
    }
}

/// What the scenario's law would command at a frame, for comparing a law of one's own.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoView {
    /// The paper's law's camera twist (v_c, ω_c), camera frame.
    pub twist: Twist,
    /// e_v = p_e − p_ed.
    pub e_v: [f64; 3],
    /// e_ω = Θ − Θ_d, radians.
    pub e_omega: [f64; 3],
    /// The z₁* the law used, metres.
    pub depth_estimate: f64,
}

/// The frame measured last (or, once the run has ended, its last row).
#[derive(Debug, Clone)]
pub struct Observation {
    /// Frame index.
    pub index: usize,
    /// Frame time, seconds.
    pub t: f64,
    /// Feature pixels that reached the controller this frame (`None` when missing: the
    /// latency warm-up, a lost or dropped frame).
    pub features: Vec<Option<[f64; 2]>>,
    /// Feature pixels in the (first) desired image.
    pub desired_features: Vec<[f64; 2]>,
    /// G, reference pixels → current pixels (p ∝ G p*), when the pipeline ran this frame.
    pub homography: Option<Matrix3<f64>>,
    /// Joint angles (encoders), rad.
    pub joints: Vec<f64>,
    /// The true camera pose (world ← optical frame).
    pub camera_pose: Isometry3<f64>,
    /// What the scenario's law would command now (`None` without pipeline output).
    pub servo: Option<ServoView>,
    /// The arm's visuals now, for [`Stepper::camera_image`].
    pub visuals: Vec<VisualInstance>,
}

/// A scenario's arm run, stepped one camera frame at a time.
pub struct Stepper {
    scenario: Scenario,
    target: Target,
    arm: Arm,
    source: Source,
    joints: ArmJoints,
    n_features: usize,
    core: ArmStepper,
    wall: Instant,
    first_frame: Option<Instant>,
}

impl Stepper {
    /// Build the scenario's arm run (validated, the arm placed, the reference and desired
    /// images taken) and measure frame 0. The camera runs inline (`sim.overlap_camera`
    /// changes wall time only, never telemetry). A free-flying scenario is an options error.
    pub fn new(s: &Scenario, base_dir: &Path, features: FeatureMode) -> Result<Self, RunError> {
        s.validate(base_dir)?;
        target_of(s, base_dir)
            .validate()
            .map_err(RunError::Target)?;
        let mut stepper = Self::build(s, base_dir, features, false)?;
        stepper.first_frame = Some(Instant::now());
        let arm = &mut stepper.arm;
        let source = stepper.source.as_dyn();
        // Frame 0 takes no command; the law's is as good as any.
        stepper
            .core
            .step(arm, source, &Command::Law, &mut NoObserver)
            .map_err(|e| RunError::Options(e.to_string()))?;
        Ok(stepper)
    }

    /// The run of a validated scenario set up, no frame measured; `overlap` keeps the
    /// scenario's camera thread.
    pub(super) fn build(
        s: &Scenario,
        base_dir: &Path,
        features: FeatureMode,
        overlap: bool,
    ) -> Result<Self, RunError> {
        let wall = Instant::now();
        if s.sim.mode != SimMode::Arm {
            return Err(RunError::Options(
                "stepping a run needs sim.mode = \"arm\" (this scenario is free-flying)".into(),
            ));
        }
        let target = target_of(s, base_dir);
        let mut arm = load_arm(s, base_dir)?;
        let mut cfg = arm_loop_config(s, base_dir, &mut arm)?;
        cfg.overlap_camera &= overlap;
        let joints = ArmJoints::of(&arm);
        let mut source = source_of(s, &target, features, &cfg.points_world)?;
        let core = ArmStepper::start(&mut arm, source.as_dyn(), &cfg)?;
        Ok(Self {
            scenario: s.clone(),
            target,
            n_features: cfg.points_world.len(),
            arm,
            source,
            joints,
            core,
            wall,
            first_frame: None,
        })
    }

    /// One camera frame with `command`: the frame measured last gets it (through the
    /// mapping's limits), the physics runs one frame interval, the next frame is measured.
    pub fn step(&mut self, command: &Command) -> Result<(), StepError> {
        self.core.step(
            &mut self.arm,
            self.source.as_dyn(),
            command,
            &mut NoObserver,
        )
    }

    /// Drive the run to its end with the law, `observer` watching every frame (on the
    /// camera thread when the run was built with the scenario's overlap).
    pub(super) fn run_to_end(&mut self, observer: &mut dyn RunObserver) {
        self.core
            .run_to_end(&mut self.arm, self.source.as_dyn(), observer);
    }

    /// Whether the run has ended.
    pub fn done(&self) -> bool {
        self.core.done()
    }

    /// How the run ended (`None` while it goes on).
    pub fn stop(&self) -> Option<&Stop> {
        self.core.stop()
    }

    /// The joint names (URDF), in the order of the joint vectors.
    pub fn joint_names(&self) -> &[String] {
        &self.joints.names
    }

    /// The frame period, seconds: one step's simulated time.
    pub fn frame_dt(&self) -> f64 {
        self.core.frame_dt()
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The frame measured last: waiting for its command, or the last row once the run
    /// has ended.
    pub fn observation(&self) -> Observation {
        let none = TelemetryRow::default();
        let (row, joints, servo, homography) = match self.core.pending() {
            Some((row, q, out)) => (
                row,
                q.to_vec(),
                out.map(|o| ServoView {
                    twist: o.command,
                    e_v: o.errors.e_v.into(),
                    e_omega: o.errors.e_omega.into(),
                    depth_estimate: o.depth_estimate,
                }),
                out.map(|o| o.measurement.projective.g),
            ),
            None => {
                let row = self.core.rows().last().unwrap_or(&none);
                (row, row.q.clone(), None, None)
            }
        };
        Observation {
            index: self.core.last_frame(),
            t: row.t,
            features: row.features.clone(),
            desired_features: self
                .core
                .desired_pixels()
                .iter()
                .map(|p| [p.x, p.y])
                .collect(),
            homography,
            joints,
            camera_pose: self
                .core
                .camera_pose()
                .copied()
                .unwrap_or_else(Isometry3::identity),
            servo,
            visuals: self.arm.visuals(),
        }
    }

    /// The camera picture of `observation` as the renderer draws it (before the camera's
    /// blur and noise); `None` with projected features.
    pub fn camera_image(
        &mut self,
        observation: &Observation,
    ) -> Result<Option<image::RgbaImage>, RunError> {
        let Source::Rendered(r) = &mut self.source else {
            return Ok(None);
        };
        let view = View {
            t_wc: observation.camera_pose,
            visuals: &observation.visuals,
        };
        Ok(Some(r.inner.camera_image(&view)?))
    }

    /// The outcome so far (see [`ArmStepper::outcome`]).
    pub fn outcome(&self) -> RunOutcome {
        let mut source_seconds = 0.0;
        if let Source::Rendered(r) = &self.source {
            source_seconds = r.render_seconds();
        }
        self.core.outcome(source_seconds)
    }

    /// The rows of the frames acted on so far.
    pub fn rows(&self) -> &[TelemetryRow] {
        self.core.rows()
    }

    /// The summary of the run so far (as `summary.json` would have it).
    pub fn summary(&self) -> Summary {
        let outcome = self.outcome();
        let mut times = outcome.stage_times;
        times.setup = self.setup_seconds(times.setup);
        summarise(
            &self.scenario,
            &outcome,
            &outcome.stop,
            &self.joints.limits,
            self.wall.elapsed().as_secs_f64(),
            times,
        )
    }

    /// The telemetry so far as columns, named and ordered as in `telemetry.csv`.
    pub fn telemetry(&self) -> Result<Vec<(String, Vec<f64>)>, ReportError> {
        telemetry_columns(self.core.rows(), &self.joints.names, self.n_features)
    }

    /// Write the run so far into `out` as the CLI does (telemetry, summary, plots; no
    /// frame dumps).
    pub fn write(&self, out: &Path) -> Result<RunOutput, RunError> {
        let opts = RunOptions {
            out_dir: Some(PathBuf::from(out)),
            ..RunOptions::default()
        };
        let mut outputs = Outputs::prepare(&self.scenario, &opts)?;
        outputs.start_telemetry(&self.joints.names, self.n_features)?;
        let mut write_error = None;
        if let Some(w) = outputs.telemetry.as_mut() {
            write_error = self.core.rows().iter().find_map(|r| w.write_row(r).err());
        }
        let fin = Finish {
            wall: self.wall,
            first_frame: self.first_frame,
            joint_limits: self.joints.limits.clone(),
            joint_names: self.joints.names.clone(),
            dumps: Vec::new(),
            renderer: None,
            target: &self.target,
            adapter: self.adapter(),
            write_error,
        };
        Ok(outputs.finish(&self.scenario, self.outcome(), fin))
    }

    /// The adapter the renderer uses, in words (`None` with projected features).
    pub fn adapter(&self) -> Option<String> {
        match &self.source {
            Source::Rendered(r) => Some(r.inner.adapter_info()),
            Source::Projected(_) => None,
        }
    }

    /// The renderer, once the run is over (for frame dumps).
    pub(super) fn into_renderer(self) -> Option<RenderedFeatures> {
        match self.source {
            Source::Rendered(r) => Some(r.inner),
            Source::Projected(_) => None,
        }
    }

    /// The joints of the arm.
    pub(super) fn joints(&self) -> &ArmJoints {
        &self.joints
    }

    /// The number of features.
    pub(super) fn n_features(&self) -> usize {
        self.n_features
    }

    /// Set-up time: until the first frame when it was stepped, else the loop's own.
    fn setup_seconds(&self, loop_setup: f64) -> f64 {
        self.first_frame
            .map_or(loop_setup, |f| f.duration_since(self.wall).as_secs_f64())
    }
}

/// The scenario's feature source: the ideal projection, or the renderer and detector.
fn source_of(
    s: &Scenario,
    target: &Target,
    features: FeatureMode,
    points_world: &[crate::na::Point3<f64>],
) -> Result<Source, RunError> {
    let intr = intrinsics_of(s);
    Ok(match features {
        FeatureMode::Projected => Source::Projected(
            ProjectedFeatures::new(
                intr,
                points_world.to_vec(),
                s.camera.pixel_noise_px,
                s.sim.seed,
            )
            .with_distortion(s.camera.distortion),
        ),
        FeatureMode::Rendered => {
            let degradation = Degradation::new(s.camera.blur_px, s.camera.image_noise, s.sim.seed);
            Source::Rendered(Box::new(NoisyRendered {
                inner: RenderedFeatures::new(target.clone(), intr, s.camera.samples)?
                    .with_distortion(s.camera.distortion)?
                    .with_degradation(degradation),
                noise: ProjectedNoise::new(s.camera.pixel_noise_px, s.sim.seed),
            }))
        }
    })
}
