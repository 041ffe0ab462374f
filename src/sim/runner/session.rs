//! A scenario run one camera frame at a time ([`Session`]): the scenario checked and built
//! as [`run_scenario`](super::run_scenario) does, the arm loop stepped by the caller
//! ([`ArmStepper`]), and at any time the summary and the files the CLI writes.
//!
//! Only arm scenarios step: the free-flying bed runs whole.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::control::Observation;
use crate::features::front_end::FrontEnd;
use crate::na::Point2;
use crate::na::{Isometry3, Point3};
use crate::outcome::Stop;
use crate::pattern::Target;
use crate::report::{telemetry_header, TelemetryRow, TRACKING_COLUMNS};
use crate::robot::Arm;
use crate::scenario::{Scenario, SimMode};
use crate::sensor::Degradation;
use crate::sim::arm::{ArmLoopConfig, FrameCommand, ProjectedFeatures, View};
use crate::sim::rendered::{NoisyRendered, ProjectedNoise};
use crate::sim::stepper::{ArmStepper, StepError, StepObservation};
use crate::sim::{Configuration, FeatureLoss, FeatureSource, PictureSetup, SimError};

use super::output::{Finish, Outputs};
use super::{
    check_options, front_ends, intrinsics_of, load_arm, name_the_picture, ArmJoints, FeatureMode,
    RenderedFeatures, RunError, RunOptions, RunOutput, SceneStart,
};

/// A scenario's arm loop, stepped by the caller.
pub struct Session {
    scenario: Scenario,
    features: FeatureMode,
    stepper: ArmStepper,
    joints: ArmJoints,
    /// The target in the world as the scenario places it.
    target: Target,
    /// The target in the loop's scene (eye-to-hand: held at its start pose).
    scene_target: Target,
    start: Option<SceneStart>,
    adapter: Option<String>,
    wall: Instant,
    /// A renderer for the caller's pictures, built on the first one asked for.
    camera: Option<RenderedFeatures>,
}

impl Session {
    /// Check the scenario and its options as a run does (the same preflight as `check` and
    /// `run`; a set-up failing on the images names the setting to blame), build the arm, its loop and the
    /// feature source, and sense frame 0. Free-flying scenarios are refused.
    pub fn start(s: &Scenario, base_dir: &Path, features: FeatureMode) -> Result<Self, RunError> {
        let wall = Instant::now();
        let opts = RunOptions {
            features,
            ..RunOptions::default()
        };
        check_options(s, &opts)?;
        if s.sim.mode != SimMode::Arm {
            return Err(RunError::Options(
                "stepping needs sim.mode = \"arm\": the free-flying bed runs whole (run)".into(),
            ));
        }
        let mut plan = super::Plan::new(s, base_dir)?;
        let target = plan.target().clone();
        let arm = plan.take_arm()?;
        let cfg = super::build::arm_loop_config_of(s, &target, &arm)?;
        let joints = arm_joints(&arm, &cfg);
        let scene_target = cfg.configuration.scene_target(&target);
        let start = scene_start(&cfg, &scene_target);
        let scene = (&cfg.points_world[..], cfg.picture.as_ref());
        let source = SceneSource::of(s, features, &scene_target, scene)?;
        let adapter = source.adapter();
        let stepper = ArmStepper::start(arm, Box::new(source), cfg)
            .map_err(|e| name_the_untrackable(e, s, features, &scene_target))
            .map_err(|e| super::first_frame::blame_set_up(s, base_dir, features, e))?;
        Ok(Self {
            scenario: s.clone(),
            features,
            stepper,
            joints,
            target,
            scene_target,
            start,
            adapter,
            wall,
            camera: None,
        })
    }

    /// Command the current frame and advance to the next (see [`ArmStepper::step`]).
    pub fn step(&mut self, command: &FrameCommand) -> Result<(), StepError> {
        self.stepper.step(command)
    }

    /// The current frame.
    pub fn observation(&self) -> StepObservation {
        self.stepper.observation()
    }

    /// The stepper (the arm, the loop's settings, the rows).
    pub fn stepper(&self) -> &ArmStepper {
        &self.stepper
    }

    /// How the run ended (`None` while it goes on).
    pub fn stop(&self) -> Option<&Stop> {
        self.stepper.stop()
    }

    /// The rows recorded so far.
    pub fn rows(&self) -> &[TelemetryRow] {
        self.stepper.rows()
    }

    /// The telemetry's columns, as in `telemetry.csv`.
    pub fn telemetry_columns(&self) -> Vec<String> {
        let mut columns = telemetry_header(&self.joints.names, self.features_count());
        if self.stepper.config().picture.is_some() {
            columns.extend(TRACKING_COLUMNS.iter().map(|c| c.to_string()));
        }
        columns
    }

    fn features_count(&self) -> usize {
        self.stepper.config().points_world.len()
    }

    /// The run so far, as [`run_scenario`](super::run_scenario) would return it had it
    /// ended now (an unfinished run counts as interrupted), with its files written into
    /// `out_dir` when given: telemetry, summary, plots and the page (no frame dumps or
    /// animation).
    pub fn output(&self, out_dir: Option<&Path>) -> Result<RunOutput, RunError> {
        let s = &self.scenario;
        let opts = RunOptions {
            out_dir: out_dir.map(PathBuf::from),
            features: self.features,
            ..RunOptions::default()
        };
        let mut outputs = Outputs::prepare(s, &opts)?;
        outputs.start_telemetry(&self.joints.names, self.features_count(), self.is_picture())?;
        let mut write_error = None;
        if let Some(w) = outputs.telemetry.as_mut() {
            write_error = self.rows().iter().find_map(|r| w.write_row(r).err());
        }
        let finish = Finish {
            wall: self.wall,
            first_frame: None,
            joints: self.joints.info.clone(),
            soft_margin: self.joints.soft_margin,
            dumps: Vec::new(),
            inliers: Default::default(),
            anim: Vec::new(),
            renderer: None,
            target: self.start.as_ref().map_or(&self.target, |st| &st.target),
            initial_camera: self.start.as_ref().map(|st| st.camera),
            adapter: self.adapter.clone(),
            write_error,
            raw: None,
        };
        Ok(outputs.finish(s, self.stepper.outcome(), finish))
    }

    fn is_picture(&self) -> bool {
        self.stepper.config().picture.is_some()
    }

    /// The camera's picture of `view` (a frame's scene camera and visuals), before the
    /// sensor's blur and noise, as RGBA. Builds a renderer on the first call.
    pub fn image(
        &mut self,
        view: &(crate::na::Isometry3<f64>, Vec<crate::robot::VisualInstance>),
    ) -> Result<image::RgbaImage, RunError> {
        let camera = match self.camera.as_mut() {
            Some(c) => c,
            None => {
                let s = &self.scenario;
                let rf = RenderedFeatures::new(
                    self.scene_target.clone(),
                    intrinsics_of(s),
                    s.camera.samples,
                )?
                .with_distortion(s.camera.distortion)?;
                self.camera.insert(rf)
            }
        };
        Ok(camera.camera_image(&View {
            t_wc: view.0,
            visuals: &view.1,
        })?)
    }
}

/// The columns of `telemetry.csv` for a run of `s` that recorded `rows` (the joints' names
/// are the robot's: arm scenarios load it).
pub fn telemetry_columns(
    s: &Scenario,
    base_dir: &Path,
    rows: &[TelemetryRow],
) -> Result<Vec<String>, RunError> {
    let names = match s.sim.mode {
        SimMode::Arm => load_arm(s, base_dir)?.joint_names().to_vec(),
        SimMode::FreeFlying => Vec::new(),
    };
    let n_features = rows.first().map_or(0, |r| r.features.len());
    let mut columns = telemetry_header(&names, n_features);
    if s.target_is_picture() {
        columns.extend(TRACKING_COLUMNS.iter().map(|c| c.to_string()));
    }
    Ok(columns)
}

/// The controlled joints of `arm`, for the results.
pub(super) fn arm_joints(arm: &Arm, cfg: &ArmLoopConfig) -> ArmJoints {
    let info = arm
        .joint_names()
        .iter()
        .zip(arm.joint_limits())
        .zip(arm.joint_is_prismatic())
        .map(|((name, l), prismatic)| crate::report::JointInfo {
            name: name.clone(),
            lower: l.lower,
            upper: l.upper,
            velocity: l.velocity,
            prismatic,
        })
        .collect();
    ArmJoints {
        names: arm.joint_names().to_vec(),
        info,
        soft_margin: cfg.mapping.limit_margin_rad,
    }
}

/// Eye-to-hand, where the run starts (the scene's target and the fixed camera).
pub(super) fn scene_start(cfg: &ArmLoopConfig, scene_target: &Target) -> Option<SceneStart> {
    match &cfg.configuration {
        Configuration::EyeInHand { .. } => None,
        Configuration::EyeToHand(e) => Some(SceneStart {
            target: scene_target.clone(),
            camera: e.camera,
        }),
    }
}

/// The scenario's feature source: projected or rendered, dots or a picture (the one the
/// arm loop of [`run_scenario`](super::run_scenario) and [`Session`] use, and the
/// free-flying bed for a rendered picture).
pub(super) enum SceneSource {
    /// The dots projected with A.
    Projected(ProjectedFeatures),
    /// A picture's grid projected with A.
    ProjectedPicture(crate::sim::ProjectedPicture),
    /// The dots rendered and detected.
    Dots(Box<NoisyRendered>),
    /// A picture rendered and tracked by its front end.
    Picture(Box<crate::sim::RenderedPicture>),
}

impl SceneSource {
    /// The source of `s` with `features` over the scene's `target`, whose dots are
    /// `points_world` (world frame) or whose picture is set up as `picture`.
    pub(super) fn of(
        s: &Scenario,
        features: FeatureMode,
        target: &Target,
        (points_world, picture): (&[Point3<f64>], Option<&PictureSetup>),
    ) -> Result<Self, RunError> {
        let intr = intrinsics_of(s);
        let (noise, seed) = (s.camera.pixel_noise_px, s.sim.seed);
        let degradation = Degradation::new(s.camera.blur_px, s.camera.image_noise, seed);
        Ok(match (picture, features) {
            (None, FeatureMode::Projected) => Self::Projected(
                ProjectedFeatures::new(intr, points_world.to_vec(), noise, seed)
                    .with_distortion(s.camera.distortion),
            ),
            (Some(picture), FeatureMode::Projected) => Self::ProjectedPicture(
                crate::sim::ProjectedPicture::new(intr, picture.grid_world.clone(), noise, seed)
                    .with_distortion(s.camera.distortion),
            ),
            (None, FeatureMode::Rendered) => Self::Dots(Box::new(NoisyRendered {
                inner: RenderedFeatures::new(target.clone(), intr, s.camera.samples)?
                    .with_distortion(s.camera.distortion)?
                    .with_degradation(degradation),
                noise: ProjectedNoise::new(noise, seed),
            })),
            (Some(picture), FeatureMode::Rendered) => {
                let kind = s.features.front_end_for(true).map_err(RunError::Options)?;
                let factory = front_ends::factory_of(kind, s).ok_or_else(|| {
                    RunError::Options(format!(
                        "the {} front end does not track pictures",
                        kind.name()
                    ))
                })?;
                let inner = RenderedFeatures::new(target.clone(), intr, s.camera.samples)?;
                Self::Picture(Box::new(
                    crate::sim::RenderedPicture::new(
                        inner,
                        intr,
                        picture.virtual_world[1..].to_vec(),
                        kind.name(),
                        factory,
                    )
                    .with_distortion(s.camera.distortion)?
                    .with_degradation(degradation),
                ))
            }
        })
    }

    /// The renderer's adapter in words (`None` when nothing is rendered).
    pub(super) fn adapter(&self) -> Option<String> {
        self.renderer().map(RenderedFeatures::adapter_info)
    }

    fn renderer(&self) -> Option<&RenderedFeatures> {
        match self {
            Self::Projected(_) | Self::ProjectedPicture(_) => None,
            Self::Dots(d) => Some(&d.inner),
            Self::Picture(p) => Some(&p.inner),
        }
    }

    /// The renderer, for the frame dumps after the run.
    pub(super) fn into_renderer(self) -> Option<RenderedFeatures> {
        match self {
            Self::Projected(_) | Self::ProjectedPicture(_) => None,
            Self::Dots(d) => Some(d.inner),
            Self::Picture(p) => Some(p.inner),
        }
    }

    fn source(&mut self) -> &mut (dyn FeatureSource + Send) {
        match self {
            Self::Projected(p) => p,
            Self::ProjectedPicture(p) => p,
            Self::Dots(d) => d.as_mut(),
            Self::Picture(p) => p.as_mut(),
        }
    }

    /// [`SceneSource::source`], to read.
    fn source_ref(&self) -> &(dyn FeatureSource + Send) {
        match self {
            Self::Projected(p) => p,
            Self::ProjectedPicture(p) => p,
            Self::Dots(d) => d.as_ref(),
            Self::Picture(p) => p.as_ref(),
        }
    }
}

impl FeatureSource for SceneSource {
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
        self.source().observe(view)
    }

    fn observe_taught(&mut self, path: &[Isometry3<f64>]) -> Result<Observation, FeatureLoss> {
        self.source().observe_taught(path)
    }

    fn carry(&mut self, path: &[Isometry3<f64>]) -> Result<(), FeatureLoss> {
        self.source().carry(path)
    }

    fn take_front_end(&mut self, reference: &[Point2<f64>]) -> Option<Box<dyn FrontEnd>> {
        self.source().take_front_end(reference)
    }

    fn observe_with(
        &mut self,
        view: &View<'_>,
        front_end: &mut dyn FrontEnd,
    ) -> Result<Observation, FeatureLoss> {
        self.source().observe_with(view, front_end)
    }

    fn observe_mean(
        &mut self,
        view: &View<'_>,
        n: usize,
        go_on: &mut dyn FnMut(usize) -> bool,
    ) -> Result<Option<Observation>, FeatureLoss> {
        self.source().observe_mean(view, n, go_on)
    }

    fn observe_taught_mean(
        &mut self,
        path: &[Isometry3<f64>],
        n: usize,
        go_on: &mut dyn FnMut(usize) -> bool,
    ) -> Result<Option<Observation>, FeatureLoss> {
        self.source().observe_taught_mean(path, n, go_on)
    }

    fn averages_images(&self) -> bool {
        self.source_ref().averages_images()
    }

    fn render_seconds(&self) -> f64 {
        self.source_ref().render_seconds()
    }

    fn keep_images(&mut self, keep: bool) {
        self.source().keep_images(keep)
    }

    fn last_image(&self) -> Option<&image::RgbaImage> {
        self.source_ref().last_image()
    }
}

/// A reference image the front end cannot track at all, named by its picture file (for
/// a rendered picture; other errors as they are).
pub(super) fn name_the_untrackable(
    e: SimError,
    s: &Scenario,
    features: FeatureMode,
    target: &Target,
) -> RunError {
    let front_end = (s.target_is_picture() && features == FeatureMode::Rendered)
        .then(|| s.features.front_end_for(true).ok())
        .flatten();
    match front_end {
        Some(kind) => name_the_picture(e.into(), target, kind),
        None => e.into(),
    }
}

/// On a CPU rasteriser (llvmpipe) the camera of a dot pattern draws only the tracked
/// windows of a frame, a few thousand pixels, and handing them to rasteriser threads costs
/// more than it saves: with `LP_NUM_THREADS` unset, images of dots up to one megapixel are
/// drawn on the calling thread (measured: the default scenario 18.5× → 20× real time on 2
/// cores). A picture is drawn whole every frame, and there the threads win (measured on 2
/// cores: the picture scenario's render stage 1.72 s inline against 1.03 s threaded), so
/// picture scenarios keep llvmpipe's threads. The CLI and the Python package call it
/// before the first renderer is made; GPUs ignore it.
pub fn prefer_inline_rasteriser(s: &Scenario) {
    let pixels = s.camera.width as u64 * s.camera.height as u64;
    let windows_only = !s.target_is_picture() && pixels <= 1_000_000;
    if std::env::var_os("LP_NUM_THREADS").is_none() && windows_only {
        std::env::set_var("LP_NUM_THREADS", "0");
    }
}
