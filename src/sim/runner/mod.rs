//! Scenario runner: turns a [`Scenario`] into the arm (or free-flying) loop, runs it, and
//! hands the results to [`crate::report`]. Everything the CLI does is callable from here.
//!
//! A run that starts always ends with its results: whatever stops it (convergence, the
//! duration, divergence, feature loss, a failing stage, an interrupt, a file that cannot
//! be written), [`run_scenario`] returns a [`RunOutput`] with the summary, and with
//! `out_dir` the telemetry, summary and plots are in the folder. `Err` means the run could
//! not start (bad scenario, options, robot, renderer, output folder).

mod animation;
mod build;
mod first_frame;
mod front_ends;
mod output;
mod outside;
mod picture_view;
mod plan;
mod reach;
mod replay;
mod servo;
mod session;

pub use first_frame::{Culprit, FirstFrameFailure};
pub use picture_view::{picture_view, PictureView};
pub use plan::Plan;

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use crate::na::Isometry3;
use crate::outcome::StageTimes;
use crate::pattern::Target;
use crate::render::RenderError;
use crate::report::{
    claim, mark_folder, save_png_atomic, FolderKind, ReportError, Summary, TelemetryRow,
};
use crate::robot::RobotError;
use crate::scenario::{Scenario, ScenarioError, SimMode};

use build::configuration_of;
pub use build::{arm_loop_config, free_flying_config, intrinsics_of, load_arm, target_of};
use output::{Outputs, RunWatch};
pub use outside::{
    framed_view, outside_intrinsics, outside_view_of, scene_points, ArmSnapshot, OutsideView,
};
pub use reach::describe_joints;
pub use replay::{replay, ReplayEnd, ReplayOptions, ReplayOutput, ReplaySummary};
pub use servo::servo_of_scenario;
pub use session::{prefer_inline_rasteriser, telemetry_columns, Session};

use super::arm::{run_arm, View};
pub use super::rendered::RenderedFeatures;
use super::{run_free_flying_observed, run_free_flying_with, RunOutcome, SimError};

/// Errors that keep a run from starting; each names the stage and what went wrong.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario file is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The options contradict each other or the scenario (a usage error).
    #[error("{0}")]
    Options(String),
    /// The robot could not be loaded or placed.
    #[error(transparent)]
    Robot(#[from] RobotError),
    /// The renderer failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The loop could not start.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// The output folder cannot be used.
    #[error(transparent)]
    Report(#[from] ReportError),
    /// A section the chosen mode needs is missing or incomplete (normally caught by
    /// validation; this is the library's own guard).
    #[error("{section}: {why}")]
    Incomplete {
        /// The scenario section or key.
        section: &'static str,
        /// What is missing.
        why: &'static str,
    },
    /// The arm cannot be placed at a pose the run needs.
    #[error("{what} cannot be reached")]
    Unreachable {
        /// Which pose, in words ("\[initial\] camera_pose", "desired camera pose at t = …").
        what: String,
        /// Why (IK, limits).
        #[source]
        source: RobotError,
    },
    /// The target is not wholly in view of a camera the run needs.
    #[error("target out of view of the {which} camera")]
    NotInView {
        /// Which camera.
        which: &'static str,
        /// What the projection found.
        #[source]
        reason: crate::pattern::NotInView,
    },
    /// A camera the run needs sees too little of a picture target: the part in view
    /// covers less of the image than `features.min_area_fraction`.
    #[error(
        "the {which} camera sees too little of the picture: {}, under features.min_area_fraction = {min_area_fraction}",
        view.describe()
    )]
    PictureTooLittle {
        /// Which camera.
        which: &'static str,
        /// What it sees.
        view: PictureView,
        /// The least share of the image the run accepts.
        min_area_fraction: f64,
    },
    /// The front end cannot track the picture at all from the reference image (too little
    /// texture: the count found and needed are in the source).
    #[error("picture {}: too plain for the {front_end} front end", path.display())]
    PictureUntrackable {
        /// The picture file.
        path: PathBuf,
        /// The front end's name.
        front_end: &'static str,
        /// What the front end reported on the reference image (boxed: it is the largest
        /// variant otherwise).
        #[source]
        source: Box<SimError>,
    },
    /// Links of the arm hide dots from a camera the run needs.
    #[error("the {which} camera does not see the whole target")]
    Occluded {
        /// Which camera ("initial", "desired (t = …)").
        which: String,
        /// The dots hidden and the links in the way.
        #[source]
        loss: super::FeatureLoss,
    },
    /// The target pattern is invalid.
    #[error("[target]")]
    Target(#[source] crate::pattern::TargetError),
    /// The dot detector cannot be configured.
    #[error("feature detector")]
    Detector(#[source] crate::features::FeatureError),
    /// A worker thread stopped without a result.
    #[error("the worker running {0} stopped")]
    Worker(String),
    /// `check`'s dry run of the first frame failed: the run would fail the same way.
    #[error("{}", first_frame_message(culprit.as_ref()))]
    FirstFrame {
        /// The setting whose removal lets the first frame pass, when one does.
        culprit: Option<Culprit>,
        /// What failed.
        #[source]
        source: FirstFrameFailure,
    },
}

/// The headline of a failing first frame: the setting to blame when one is found.
fn first_frame_message(culprit: Option<&Culprit>) -> String {
    match culprit {
        Some(c) => format!(
            "the first frame fails with {c}, and passes without it: that setting is too severe for this set-up"
        ),
        None => "the first frame fails (removing any single camera imperfection does not help)"
            .into(),
    }
}

/// Where feature pixels come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FeatureMode {
    /// Render the camera view with wgpu and detect the dots (the product).
    #[default]
    Rendered,
    /// Project the dot centres with A (no renderer; fast, for tests and comparisons).
    Projected,
}

/// Options of [`run_scenario`].
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// Write telemetry, summary and plots here.
    pub out_dir: Option<PathBuf>,
    /// Dump camera-view (and outside-view) PNGs every `output.frames_every` frames (needs
    /// `out_dir`, rendered features and `output.frames_every > 0`).
    pub frames: bool,
    /// Write `animation.gif` (needs `out_dir`) even when the scenario's
    /// `output.animation` is off. Projected runs are rendered for it after the run.
    pub animation: bool,
    /// Feature source.
    pub features: FeatureMode,
    /// Set to true (from a signal handler, another thread) to end the run at the next
    /// frame with stop reason `interrupted`; its results are written as for any ending.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// What a run produced.
#[derive(Debug)]
pub struct RunOutput {
    /// The summary (also `summary.json`).
    pub summary: Summary,
    /// One row per camera frame (also `telemetry.csv`).
    pub rows: Vec<TelemetryRow>,
    /// The stop reason in words.
    pub stop_message: String,
    /// Wall time per stage (also in the summary).
    pub stage_times: StageTimes,
    /// Adapter used for rendering, if any.
    pub adapter: Option<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Files found in `out_dir` that this tool did not write (left in place).
    pub foreign_files: Vec<PathBuf>,
    /// Set when a result file could not be written (the summary says `write-failed`).
    pub write_error: Option<ReportError>,
    /// Ground-truth camera positions in the world, one per telemetry row.
    pub camera_positions: Vec<[f64; 3]>,
    /// Desired camera positions in the world, one per telemetry row.
    pub desired_positions: Vec<[f64; 3]>,
    /// Desired pixels of the features (first desired image).
    pub desired_features: Vec<[f64; 2]>,
}

/// Checks that need the scene built (not just the file): the URDF loads, the initial pose
/// is reachable, the desired pose (or the desired trajectory, sampled) is reachable within
/// the joint limits (the notes give the chosen joints and their limit margins; the error
/// names the joint that blocks an unreachable pose), no link of the arm hides a dot from
/// the camera at the start or at a sampled desired pose, and the target is in view of the
/// reference, initial and desired cameras.
///
/// Then the first frame is dry-run (rendered): the set-up and the first image through the
/// front end and the pipeline, the same code a run executes; a failure names the
/// setting to blame ([`RunError::FirstFrame`]).
pub fn check_scenario(s: &Scenario, base_dir: &Path) -> Result<Vec<String>, RunError> {
    check_plan(&mut Plan::new(s, base_dir)?)
}

/// [`check_scenario`] of a planned scenario: the plan's notes, then the first frame's dry
/// run on the plan's arm.
pub fn check_plan(plan: &mut Plan) -> Result<Vec<String>, RunError> {
    let mut notes = plan.notes().to_vec();
    notes.push(first_frame::dry_run(plan)?);
    Ok(notes)
}

/// How much of the picture each camera sees (`picture in view: reference 100 % of the
/// picture, 60 % of the image; …`); a camera whose view covers less of the image than
/// `features.min_area_fraction` refuses the scenario.
pub(super) fn picture_view_note(
    s: &Scenario,
    target: &Target,
    cameras: &[(&'static str, Isometry3<f64>)],
) -> Result<String, RunError> {
    let intr = intrinsics_of(s);
    let mut parts = Vec::new();
    for (which, pose) in cameras {
        let Some(view) = picture_view(target, &intr, pose) else {
            continue;
        };
        if view.image_fraction < s.features.min_area_fraction {
            return Err(RunError::PictureTooLittle {
                which,
                view,
                min_area_fraction: s.features.min_area_fraction,
            });
        }
        parts.push(format!("{which} {}", view.describe()));
    }
    Ok(format!("picture in view: {}", parts.join("; ")))
}

/// Render the scenario's first camera frame and an outside view into `out_dir`, a folder
/// of kind `render` held under its lock while the two images are written
/// ([`crate::report::claim`]).
pub fn render_scenario(
    s: &Scenario,
    base_dir: &Path,
    out_dir: &Path,
) -> Result<RenderOutput, RunError> {
    render_plan(&mut Plan::new(s, base_dir)?, out_dir)
}

/// What `render` drew, and what the front end makes of the first frame.
#[derive(Debug)]
pub struct RenderOutput {
    /// The images written: the camera's first frame, then the outside view.
    pub files: Vec<PathBuf>,
    /// The first frame's dry run, as `check` makes it: its note, or why it fails. A scene
    /// whose first frame fails is drawn all the same: looking at it is how a user finds
    /// out why.
    pub first_frame: Result<String, RunError>,
}

/// [`render_scenario`] of a planned scenario: the two images drawn, then the first frame
/// dry-run on the plan's arm.
pub fn render_plan(plan: &mut Plan, out_dir: &Path) -> Result<RenderOutput, RunError> {
    let files = draw_first_frame(plan, out_dir)?;
    let first_frame = first_frame::dry_run(plan);
    Ok(RenderOutput { files, first_frame })
}

/// The camera's first frame and an outside view, written into `out_dir` under its lock.
fn draw_first_frame(plan: &mut Plan, out_dir: &Path) -> Result<Vec<PathBuf>, RunError> {
    let tool0 = plan.tool0();
    let (s, target, arm) = plan.at_start()?;
    let _lock = claim(out_dir, FolderKind::Render)?;
    let intr = intrinsics_of(s);
    let (pose0, target) = configuration_of(s, &tool0).world_at(&tool0, target);
    let mut rf = RenderedFeatures::new(target.clone(), intr, s.camera.samples)?
        .with_distortion(s.camera.distortion)?;
    let snapshot = arm.map(|a| ArmSnapshot::of(a));
    let visuals = snapshot.as_ref().map_or(&[][..], |a| &a.visuals[..]);
    let cam = rf.camera_image(&View {
        t_wc: pose0,
        visuals,
    })?;
    let p_cam = out_dir.join("camera_0000.png");
    save_png_atomic(&cam.into(), &p_cam)?;
    let points = scene_points(&target, &snapshot.iter().collect::<Vec<_>>(), &[pose0]);
    let view = outside_view_of(s, &intr, &points)?;
    let visuals = snapshot.map(|a| a.visuals).unwrap_or_default();
    let outside =
        outside::render_outside_view(rf.renderer_mut(), &view, &visuals, (&pose0, &intr))?;
    let p_out = out_dir.join("outside_0000.png");
    save_png_atomic(&outside.into(), &p_out)?;
    let files = vec![p_cam, p_out];
    mark_folder(out_dir, FolderKind::Render, &files)?;
    Ok(files)
}

/// Run a scenario end to end.
pub fn run_scenario(
    s: &Scenario,
    base_dir: &Path,
    opts: &RunOptions,
) -> Result<RunOutput, RunError> {
    run_scenario_with_progress(s, base_dir, opts, &mut |_, _| {})
}

/// [`run_scenario`], calling `progress(t, duration)` once per camera frame.
///
/// A set-up that fails on the images (the reference or desired image unreadable, a
/// degenerate first homography) is retried without each camera imperfection in turn, and
/// the error names the setting whose removal lets it start ([`RunError::FirstFrame`]), as
/// `check` does.
pub fn run_scenario_with_progress(
    s: &Scenario,
    base_dir: &Path,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64, f64),
) -> Result<RunOutput, RunError> {
    check_options(s, opts)?;
    run_blamed(&mut Plan::new(s, base_dir)?, opts, progress)
}

/// [`run_scenario_with_progress`] of a planned scenario, its wall time counted from the
/// start of the plan.
pub fn run_plan_with_progress(
    plan: &mut Plan,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64, f64),
) -> Result<RunOutput, RunError> {
    check_options(plan.scenario(), opts)?;
    run_blamed(plan, opts, progress)
}

/// A planned run with options that passed [`check_options`]; a set-up failing on the
/// images names the setting to blame.
fn run_blamed(
    plan: &mut Plan,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64, f64),
) -> Result<RunOutput, RunError> {
    let wall = plan.started();
    run_planned(plan, opts, progress, wall)
        .map_err(|e| first_frame::blame_set_up(plan.scenario(), plan.base_dir(), opts.features, e))
}

/// A run of a planned scenario, with options that passed [`check_options`]; its wall time
/// counted from `wall`.
fn run_planned(
    plan: &mut Plan,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64, f64),
    wall: Instant,
) -> Result<RunOutput, RunError> {
    let (s, target, arm) = plan.at_start()?;
    let mut outputs = Outputs::prepare(s, opts)?;
    let mut watch = RunWatch::new(s, opts, progress);
    let (outcome, mut renderer, adapter, joints, start) = match (s.sim.mode, arm) {
        (SimMode::Arm, Some(arm)) => run_on_arm((s, target, arm), opts, &mut outputs, &mut watch)?,
        (SimMode::Arm, None) => return Err(plan::no_arm()),
        (SimMode::FreeFlying, _) => {
            run_free_flying_scenario(s, opts, target, &mut outputs, &mut watch)?
        }
    };
    outputs.telemetry = watch.telemetry.take();
    let finish = output::Finish {
        wall,
        first_frame: watch.first_frame,
        joints: joints.info,
        soft_margin: joints.soft_margin,
        dumps: std::mem::take(&mut watch.dumps),
        inliers: std::mem::take(&mut watch.inliers),
        anim: std::mem::take(&mut watch.anim),
        renderer: renderer.as_mut(),
        target: start.as_ref().map_or(target, |st| &st.target),
        initial_camera: start.as_ref().map(|st| st.camera),
        adapter,
        write_error: watch.write_error.take(),
        raw: watch.raw.take(),
    };
    Ok(outputs.finish(s, outcome, finish))
}

/// Reject option combinations that would silently do nothing.
fn check_options(s: &Scenario, opts: &RunOptions) -> Result<(), RunError> {
    if opts.animation && opts.out_dir.is_none() {
        return Err(RunError::Options(
            "--animation needs --out: animation.gif is written into the output folder".into(),
        ));
    }
    check_raw_frames(s, opts)?;
    if !opts.frames {
        return Ok(());
    }
    let why = if opts.out_dir.is_none() {
        Some("--frames needs --out: frames are written into the output folder".to_string())
    } else if opts.features == FeatureMode::Projected {
        Some("--frames needs rendered features: --projected draws no images".to_string())
    } else if s.output.frames_every == 0 {
        Some("--frames needs output.frames_every > 0 (it is 0)".to_string())
    } else {
        None
    };
    why.map_or(Ok(()), |w| Err(RunError::Options(w)))
}

/// `output.raw_frames` needs images the loop measures: a rendered camera on the arm bed.
fn check_raw_frames(s: &Scenario, opts: &RunOptions) -> Result<(), RunError> {
    let why = match (s.output.raw_frames, opts.features, s.sim.mode) {
        (false, ..) => return Ok(()),
        (true, FeatureMode::Projected, _) => "--projected draws no images",
        (true, _, SimMode::FreeFlying) => {
            "the free-flying bed does not write them (use sim.mode = \"arm\")"
        }
        (true, FeatureMode::Rendered, SimMode::Arm) => return Ok(()),
    };
    Err(RunError::Options(format!(
        "output.raw_frames = true needs the arm bed's rendered camera: {why}"
    )))
}

/// The controlled joints of a run's arm, for the results (none on the free-flying bed).
#[derive(Debug, Clone, Default)]
struct ArmJoints {
    /// URDF names, in the order of `q`.
    names: Vec<String>,
    /// Names, limits and kinds, in the order of `q`.
    info: Vec<crate::report::JointInfo>,
    /// The twist mapping's margin inside the position limits.
    soft_margin: f64,
}

/// What [`run_on_arm`] hands back: the outcome, the renderer (for frame dumps), the
/// adapter in words, the joints, and eye-to-hand the scene's start.
type ArmResult = (
    RunOutcome,
    Option<RenderedFeatures>,
    Option<String>,
    ArmJoints,
    Option<SceneStart>,
);

/// Eye-to-hand, where the run starts: the target on the arm at its start pose and the
/// fixed camera (the outputs judge the picture's view from them).
#[derive(Debug, Clone)]
struct SceneStart {
    target: Target,
    camera: Isometry3<f64>,
}

/// Load the arm, build its loop and run it with the scenario's feature source.
fn run_on_arm(
    (s, target, arm): (&Scenario, &Target, &mut crate::robot::Arm),
    opts: &RunOptions,
    outputs: &mut Outputs,
    watch: &mut RunWatch<'_>,
) -> Result<ArmResult, RunError> {
    let cfg = build::arm_loop_config_of(s, target, arm)?;
    let joints = session::arm_joints(arm, &cfg);
    outputs.start_telemetry(&joints.names, cfg.points_world.len(), cfg.picture.is_some())?;
    watch.telemetry = outputs.telemetry.take();
    let target = &cfg.configuration.scene_target(target);
    let start = session::scene_start(&cfg, target);
    let scene = (&cfg.points_world[..], cfg.picture.as_ref());
    let mut src = session::SceneSource::of(s, opts.features, target, scene)?;
    if s.output.raw_frames {
        watch.raw = outputs.start_raw_frames()?;
        crate::sim::FeatureSource::keep_images(&mut src, watch.raw.is_some());
    }
    let adapter = src.adapter();
    let outcome = run_arm(arm, &mut src, &cfg, watch)
        .map_err(|e| session::name_the_untrackable(e, s, opts.features, target))?;
    Ok((outcome, src.into_renderer(), adapter, joints, start))
}

/// Run the free-flying bed on the scenario. A picture is rendered and tracked by its front
/// end, as on the arm (unless `--projected`: then its grid is projected); dots are always
/// projected there, the bed being the ideal camera of the dot patterns.
fn run_free_flying_scenario(
    s: &Scenario,
    opts: &RunOptions,
    target: &Target,
    outputs: &mut Outputs,
    watch: &mut RunWatch<'_>,
) -> Result<ArmResult, RunError> {
    let cfg = build::free_flying_config_of(s, target)?;
    outputs.start_telemetry(&[], cfg.points_world.len(), cfg.picture.is_some())?;
    watch.telemetry = outputs.telemetry.take();
    let rendered = cfg.picture.is_some() && opts.features == FeatureMode::Rendered;
    if !rendered {
        let outcome = run_free_flying_observed(&cfg, watch)?;
        return Ok((outcome, None, None, ArmJoints::default(), None));
    }
    let scene = (&cfg.points_world[..], cfg.picture.as_ref());
    let mut src = session::SceneSource::of(s, opts.features, target, scene)?;
    let adapter = src.adapter();
    let outcome = run_free_flying_with(&cfg, &mut src, watch)
        .map_err(|e| session::name_the_untrackable(e, s, opts.features, target))?;
    Ok((
        outcome,
        src.into_renderer(),
        adapter,
        ArmJoints::default(),
        None,
    ))
}

/// A reference image the front end cannot track at all, named by its picture file.
fn name_the_picture(e: RunError, target: &Target, kind: crate::scenario::FrontEndKind) -> RunError {
    use crate::features::front_end::TrackError;
    let untrackable = matches!(
        &e,
        RunError::Sim(SimError::NotInView {
            loss: super::FeatureLoss::Tracking {
                source: TrackError::Reference { .. },
                ..
            },
            ..
        })
    );
    match (e, target.picture()) {
        (RunError::Sim(source), Some(picture)) if untrackable => RunError::PictureUntrackable {
            path: picture.source().to_path_buf(),
            front_end: kind.name(),
            source: Box::new(source),
        },
        (e, _) => e,
    }
}
