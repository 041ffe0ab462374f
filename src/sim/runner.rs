//! Scenario runner: turns a [`Scenario`] into the arm (or free-flying) loop, runs it, and
//! hands the results to [`crate::report`]. Everything the CLI does is callable from here.

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::camera::Intrinsics;
use crate::control::{EstimatorConfig, Gains, RegressorForm, ServoConfig};
use crate::homography::{EstimateOptions, NormalTrackerConfig};
use crate::na::{Isometry3, Point3, Vector3};
use crate::render::{look_at, save_png, MeshDraw, RenderError, Renderer};
use crate::report::{
    write_standard_plots, ConvergenceCriteria, PlotInputs, PlotOptions, ReportError, StopReason,
    Summary, SummaryInputs, TelemetryRow, TelemetryWriter,
};
use crate::robot::{Arm, MappingConfig, PhysicsConfig, RobotError};
use crate::scenario::{
    EstimatorForm, InitialDepth, ReferenceKind, Scenario, ScenarioError, SimMode,
};
use crate::target::Target;

use super::arm::{
    run_arm, ArmLoopConfig, ArmRun, FeatureSource, FrameEvent, InitialCondition, ProjectedFeatures,
    StageTimes, StopCriteria,
};
pub use super::rendered::RenderedFeatures;
use super::rendered::{NoisyRendered, ProjectedNoise};
use super::{run_free_flying, DesiredMotion, FreeFlyingConfig, SimError};

/// Errors of a scenario run; each names the stage and what went wrong.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The scenario file is invalid.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// The robot could not be loaded or placed.
    #[error("robot: {0}")]
    Robot(#[from] RobotError),
    /// The renderer failed.
    #[error("renderer: {0}")]
    Render(#[from] RenderError),
    /// The loop could not start.
    #[error("simulation: {0}")]
    Sim(#[from] SimError),
    /// Writing results failed.
    #[error("report: {0}")]
    Report(#[from] ReportError),
    /// Something else about the scenario that only shows when it is built.
    #[error("{0}")]
    Setup(String),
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
    /// Dump camera-view (and outside-view) PNGs every `output.frames_every` frames.
    pub frames: bool,
    /// Feature source.
    pub features: FeatureMode,
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct RunOutput {
    /// The summary (also `summary.json`).
    pub summary: Summary,
    /// One row per camera frame (also `telemetry.csv`).
    pub rows: Vec<TelemetryRow>,
    /// The stop reason in words.
    pub stop_message: String,
    /// Wall time per stage.
    pub stage_times: StageTimes,
    /// Adapter used for rendering, if any.
    pub adapter: Option<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Ground-truth camera positions in the world, one per telemetry row.
    pub camera_positions: Vec<[f64; 3]>,
    /// Desired camera positions in the world, one per telemetry row.
    pub desired_positions: Vec<[f64; 3]>,
    /// Desired pixels of the features (first desired image).
    pub desired_features: Vec<[f64; 2]>,
}

/// The world target of a scenario.
pub fn target_of(s: &Scenario, base_dir: &Path) -> Target {
    s.target.to_target(base_dir)
}

/// Camera intrinsics of a scenario.
pub fn intrinsics_of(s: &Scenario) -> Intrinsics {
    s.camera.intrinsics()
}

fn gains_of(s: &Scenario) -> Gains {
    Gains {
        k_omega: s.control.k_omega.diagonal(),
        k_v: s.control.k_v.diagonal(),
    }
}

fn estimator_of(s: &Scenario, depth_true: f64) -> EstimatorConfig {
    let e = &s.estimator;
    let w = e.window_frames.max(1) as usize;
    EstimatorConfig {
        gamma1: e.gamma1,
        gamma2: e.gamma2,
        stack_size: e.stack_size as usize,
        z_hat0: match e.initial_depth() {
            InitialDepth::Absolute(z) => z,
            InitialDepth::Ratio(r) => r * depth_true,
        },
        form: match e.form {
            EstimatorForm::Integral => RegressorForm::Integral { window_frames: w },
            EstimatorForm::SavitzkyGolay => RegressorForm::SavitzkyGolay {
                half_window: (w / 2).max(1),
            },
        },
        min_excitation: e.excitation_threshold,
    }
}

/// The pipeline settings of a scenario, given the true z_1* (for `z_hat0_ratio`).
fn servo_config_of(s: &Scenario, depth_true: f64) -> ServoConfig {
    ServoConfig {
        intrinsics: intrinsics_of(s),
        gains: gains_of(s),
        estimator: estimator_of(s, depth_true),
        estimate: EstimateOptions::default(),
        tracker: NormalTrackerConfig {
            // Default: the plane faces the reference camera (+z in F*).
            prior: s
                .control
                .prior_normal
                .map(Vector3::from)
                .unwrap_or_else(Vector3::z),
            ..Default::default()
        },
        law: s.control.law_config(depth_true),
    }
}

/// Half window of the desired-trajectory smoother, frames.
fn half_window_of(s: &Scenario) -> usize {
    (s.desired.smoother_window_frames as usize / 2).max(1)
}

fn desired_of(s: &Scenario) -> Result<DesiredMotion, RunError> {
    s.desired_motion()
        .ok_or_else(|| RunError::Setup("[desired] does not describe a motion".into()))
}

fn stop_of(s: &Scenario) -> StopCriteria {
    let st = &s.stop;
    StopCriteria {
        translation_tol_m: st.translation_tol_mm * 1e-3,
        rotation_tol_rad: st.rotation_tol_deg.to_radians(),
        depth_tol: st.depth_tol,
        hold_s: st.hold_s,
        stop_when_converged: st.stop_when_converged,
        max_error_growth: st.max_error_growth,
        max_translation_error_m: st.max_translation_error_mm * 1e-3,
        max_rotation_error_rad: st.max_rotation_error_deg.to_radians(),
        feature_loss_grace_frames: match st.on_feature_loss {
            crate::scenario::FeatureLossPolicy::Stop => 0,
            crate::scenario::FeatureLossPolicy::Hold => st.feature_loss_grace_frames as usize,
        },
    }
}

/// Load the scenario's arm (physics at `sim.physics_rate_hz`).
pub fn load_arm(s: &Scenario, base_dir: &Path) -> Result<Arm, RunError> {
    let robot = s
        .robot
        .as_ref()
        .ok_or_else(|| RunError::Setup("mode \"arm\" needs a [robot] section".into()))?;
    let cfg = PhysicsConfig {
        dt: 1.0 / s.sim.physics_rate_hz,
        base_pose: robot.base.to_isometry(),
        package_roots: robot
            .package_roots
            .iter()
            .map(|p| Scenario::resolve_path(base_dir, p))
            .collect(),
        ..PhysicsConfig::default()
    };
    Ok(Arm::load(
        &Scenario::resolve_path(base_dir, &robot.urdf),
        &robot.camera_link,
        &cfg,
    )?)
}

fn initial_of(s: &Scenario) -> Result<InitialCondition, RunError> {
    match (&s.initial.joints, &s.initial.camera_pose) {
        (Some(q), _) => Ok(InitialCondition::Joints(q.clone())),
        (None, Some(p)) => Ok(InitialCondition::CameraPose {
            pose: p.to_isometry(),
            seed: s.initial.ik_seed.clone(),
        }),
        (None, None) => Err(RunError::Setup(
            "[initial] needs `joints` or `camera_pose`".into(),
        )),
    }
}

/// The initial camera pose of a scenario (solving IK on the arm when needed).
fn initial_camera_pose(s: &Scenario, arm: Option<&mut Arm>) -> Result<Isometry3<f64>, RunError> {
    match arm {
        Some(arm) => {
            let init = initial_of(s)?;
            super::arm::apply_initial_condition(arm, &init).map_err(|e| {
                RunError::Setup(format!(
                    "[initial] cannot place the arm (unreachable initial pose?): {e}"
                ))
            })?;
            Ok(arm.state().camera_pose)
        }
        None => s
            .initial
            .camera_pose
            .map(|p| p.to_isometry())
            .ok_or_else(|| {
                RunError::Setup("mode \"free-flying\" needs [initial] camera_pose".into())
            }),
    }
}

/// Checks that need the scene built (not just the file): the URDF loads, the initial pose
/// is reachable, and the target is in view of the reference, initial and desired cameras.
pub fn check_scenario(s: &Scenario, base_dir: &Path) -> Result<Vec<String>, RunError> {
    s.validate(base_dir)?;
    let mut notes = Vec::new();
    let target = target_of(s, base_dir);
    target
        .validate()
        .map_err(|e| RunError::Setup(format!("[target]: {e}")))?;
    let intr = intrinsics_of(s);
    let mut arm = match s.sim.mode {
        SimMode::Arm => {
            let a = load_arm(s, base_dir)?;
            notes.push(format!("robot: {} joints from {}", a.dof(), a.source()));
            Some(a)
        }
        SimMode::FreeFlying => None,
    };
    let pose0 = initial_camera_pose(s, arm.as_mut())?;
    let points = target.dot_centers_world();
    let desired = desired_of(s)?;
    let reference = reference_pose(s, &pose0);
    let dur = s.sim.duration_s;
    for (which, pose) in [
        ("reference", reference),
        ("initial", pose0),
        ("desired (t = 0)", desired.pose_at(0.0)),
        ("desired (end)", desired.pose_at(dur)),
    ] {
        let mut proj = ProjectedFeatures::new(intr, points.clone(), 0.0, 0);
        proj.observe(&pose).map_err(|e| {
            RunError::Setup(format!(
                "target out of view of the {which} camera: {}",
                e.reason
            ))
        })?;
    }
    notes.push(format!(
        "target in view of the reference, initial and desired cameras ({} features)",
        points.len()
    ));
    Ok(notes)
}

fn reference_pose(s: &Scenario, pose0: &Isometry3<f64>) -> Isometry3<f64> {
    match (s.reference.kind, s.reference.camera_pose) {
        (ReferenceKind::Pose, Some(p)) => p.to_isometry(),
        _ => *pose0,
    }
}

/// Render the scenario's first camera frame and an outside view into `out_dir`.
pub fn render_scenario(
    s: &Scenario,
    base_dir: &Path,
    out_dir: &Path,
) -> Result<Vec<PathBuf>, RunError> {
    check_scenario(s, base_dir)?;
    std::fs::create_dir_all(out_dir)
        .map_err(|e| RunError::Setup(format!("cannot create {}: {e}", out_dir.display())))?;
    let target = target_of(s, base_dir);
    let intr = intrinsics_of(s);
    let mut arm = match s.sim.mode {
        SimMode::Arm => Some(load_arm(s, base_dir)?),
        SimMode::FreeFlying => None,
    };
    let pose0 = initial_camera_pose(s, arm.as_mut())?;
    let mut rf = RenderedFeatures::new(target.clone(), intr, s.camera.samples)?;
    let cam = rf.renderer.render_camera(&intr, &pose0)?;
    let p_cam = out_dir.join("camera_0000.png");
    save_png(&cam, &p_cam)?;
    let visuals = arm.as_ref().map(|a| a.visuals()).unwrap_or_default();
    let outside = outside_view(&mut rf.renderer, &intr, &target, &visuals, &pose0)?;
    let p_out = out_dir.join("outside_0000.png");
    save_png(&outside, &p_out)?;
    Ok(vec![p_cam, p_out])
}

/// The library form of a scenario's arm loop (places `arm` at the initial condition to
/// find F* and the true z_1*).
pub fn arm_loop_config(
    s: &Scenario,
    base_dir: &Path,
    arm: &mut Arm,
) -> Result<ArmLoopConfig, RunError> {
    let target = target_of(s, base_dir);
    let points = target.dot_centers_world();
    let pose0 = initial_camera_pose(s, Some(arm))?;
    let reference = reference_pose(s, &pose0);
    let depth_true = reference.inverse_transform_point(&points[0]).z;
    Ok(ArmLoopConfig {
        camera_rate_hz: s.camera.rate_hz,
        duration_s: s.sim.duration_s,
        latency_frames: s.camera.latency_frames as usize,
        // The joint angles just found (IK is not solved twice).
        initial: InitialCondition::Joints(arm.joint_state().0),
        reference_pose: matches!(s.reference.kind, ReferenceKind::Pose).then_some(reference),
        desired: desired_of(s)?,
        servo: servo_config_of(s, depth_true),
        trajectory_half_window: half_window_of(s),
        mapping: MappingConfig {
            command_period: 1.0 / s.camera.rate_hz,
            ..MappingConfig::default()
        },
        stop: stop_of(s),
        points_world: points,
    })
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
pub fn run_scenario_with_progress(
    s: &Scenario,
    base_dir: &Path,
    opts: &RunOptions,
    progress: &mut dyn FnMut(f64, f64),
) -> Result<RunOutput, RunError> {
    let duration = s.sim.duration_s;
    s.validate(base_dir)?;
    let wall = Instant::now();
    let target = target_of(s, base_dir);
    target
        .validate()
        .map_err(|e| RunError::Setup(format!("[target]: {e}")))?;
    let intr = intrinsics_of(s);
    let points = target.dot_centers_world();
    let desired = desired_of(s)?;
    let frame_dir = opts.out_dir.as_ref().map(|d| d.join("frames"));
    if let Some(d) = &opts.out_dir {
        std::fs::create_dir_all(d)
            .map_err(|e| RunError::Setup(format!("cannot create {}: {e}", d.display())))?;
    }
    if let (true, Some(d)) = (opts.frames, &frame_dir) {
        std::fs::create_dir_all(d)
            .map_err(|e| RunError::Setup(format!("cannot create {}: {e}", d.display())))?;
    }
    let mut files = Vec::new();
    let mut adapter = None;

    let (run, joint_limits): (ArmRun, Vec<(f64, f64)>) = match s.sim.mode {
        SimMode::Arm => {
            let mut arm = load_arm(s, base_dir)?;
            let cfg = arm_loop_config(s, base_dir, &mut arm)?;
            let limits = arm
                .joint_limits()
                .iter()
                .map(|l| (l.lower, l.upper))
                .collect();
            let every = s.output.frames_every as usize;
            let run = match opts.features {
                FeatureMode::Projected => {
                    let mut src = ProjectedFeatures::new(
                        intr,
                        points.clone(),
                        s.camera.pixel_noise_px,
                        s.sim.seed,
                    );
                    run_arm(&mut arm, &mut src, &cfg, &mut |ev| progress(ev.t, duration))?
                }
                FeatureMode::Rendered => {
                    let mut src = NoisyRendered {
                        inner: RenderedFeatures::new(target.clone(), intr, s.camera.samples)?,
                        noise: ProjectedNoise::new(s.camera.pixel_noise_px, s.sim.seed),
                    };
                    adapter = Some(src.inner.adapter_info());
                    // Frames to dump are noted during the run and rendered after it: the
                    // renderer is deterministic, so the images are the ones the loop saw.
                    let outside = s.output.write_outside_view;
                    let mut dumps = Vec::new();
                    let run = run_arm(&mut arm, &mut src, &cfg, &mut |ev: &FrameEvent<'_>| {
                        progress(ev.t, duration);
                        if opts.frames && every > 0 && ev.index.is_multiple_of(every) {
                            dumps.push((
                                ev.index,
                                ev.camera_pose,
                                outside.then(|| ev.arm.visuals()),
                            ));
                        }
                    })?;
                    if let Some(dir) = &frame_dir {
                        for (k, pose, visuals) in dumps {
                            let img = src.inner.renderer.render_camera(&intr, &pose)?;
                            let p = dir.join(format!("camera_{k:05}.png"));
                            save_png(&img, &p)?;
                            files.push(p);
                            if let Some(vis) = visuals {
                                let img = outside_view(
                                    &mut src.inner.renderer,
                                    &intr,
                                    &target,
                                    &vis,
                                    &pose,
                                )?;
                                let p = dir.join(format!("outside_{k:05}.png"));
                                save_png(&img, &p)?;
                                files.push(p);
                            }
                        }
                    }
                    run
                }
            };
            (run, limits)
        }
        SimMode::FreeFlying => {
            let pose0 = initial_camera_pose(s, None)?;
            let reference = reference_pose(s, &pose0);
            let depth_true = reference.inverse_transform_point(&points[0]).z;
            let cfg = FreeFlyingConfig {
                points_world: points.clone(),
                initial_pose: pose0,
                reference_pose: matches!(s.reference.kind, ReferenceKind::Pose)
                    .then_some(reference),
                desired: desired.clone(),
                camera_rate_hz: s.camera.rate_hz,
                duration_s: s.sim.duration_s,
                servo: servo_config_of(s, depth_true),
                pixel_noise_px: s.camera.pixel_noise_px,
                latency_frames: s.camera.latency_frames as usize,
                seed: s.sim.seed,
                trajectory_half_window: half_window_of(s),
            };
            let ff = run_free_flying(&cfg)?;
            (free_flying_as_arm_run(&ff, &cfg), Vec::new())
        }
    };
    let wall_time_s = wall.elapsed().as_secs_f64();
    let mut summary = Summary::from_telemetry(
        &run.rows,
        &SummaryInputs {
            scenario: s.origin().to_string(),
            stop_reason: run.stop_reason,
            criteria: ConvergenceCriteria {
                translation_tol_mm: s.stop.translation_tol_mm,
                rotation_tol_deg: s.stop.rotation_tol_deg,
                depth_tol: s.stop.depth_tol,
                hold_s: s.stop.hold_s,
            },
            excitation_threshold: s.estimator.excitation_threshold,
            reconstruction_rms_error_mm: run.reconstruction_rms_m.map(|v| v * 1e3),
            reconstruction_max_error_mm: run.reconstruction_max_m.map(|v| v * 1e3),
            joint_limits: joint_limits.clone(),
            wall_time_s,
        },
    );
    if !joint_limits.is_empty() {
        // The runner saw every physics step, not only the camera frames.
        summary.max_joint_limit_violation_rad = Some(run.max_joint_limit_violation);
    }
    summary.excitation_time_s = run.excitation_time;
    if !matches!(
        run.stop_reason,
        StopReason::Converged | StopReason::DurationElapsed
    ) {
        summary.converged = false;
    }
    if let Some(dir) = &opts.out_dir {
        let dof = run.rows.first().map_or(0, |r| r.q.len());
        let n = points.len();
        let p = dir.join("telemetry.csv");
        let mut w = TelemetryWriter::create(&p, dof, n)?;
        for r in &run.rows {
            w.write_row(r)?;
        }
        w.finish()?;
        files.push(p);
        let p = dir.join("summary.json");
        summary.write_json(&p)?;
        files.push(p);
        if s.output.plots {
            files.extend(write_standard_plots(
                dir,
                &run.rows,
                &PlotInputs {
                    desired_features: run.desired_features.clone(),
                    image_size: (intr.width, intr.height),
                    joint_limits,
                    camera_positions: run.camera_positions.clone(),
                    desired_positions: run.desired_positions.clone(),
                },
                &PlotOptions::default(),
            )?);
        }
    }
    Ok(RunOutput {
        summary,
        rows: run.rows,
        stop_message: run.stop_message,
        stage_times: run.stage_times,
        adapter,
        files,
        camera_positions: run.camera_positions,
        desired_positions: run.desired_positions,
        desired_features: run.desired_features,
    })
}

/// An outside view of arm, camera (a marker box) and target from a fixed viewpoint beside
/// the scene.
fn outside_view(
    renderer: &mut Renderer,
    intr: &Intrinsics,
    target: &Target,
    visuals: &[crate::robot::VisualInstance],
    camera_pose: &Isometry3<f64>,
) -> Result<image::RgbaImage, RunError> {
    let centre =
        Point3::from((target.pose.translation.vector + camera_pose.translation.vector) * 0.5);
    let eye = centre + Vector3::new(-0.6, -1.6, 0.7);
    let view = look_at(eye, centre, Vector3::z())?;
    let marker = std::sync::Arc::new(crate::robot::primitives::box_mesh([0.03, 0.03, 0.06]));
    let mut draws: Vec<MeshDraw<'_>> = visuals.iter().map(MeshDraw::from).collect();
    draws.push(MeshDraw {
        mesh: &marker,
        world_pose: *camera_pose,
        scale: [1.0; 3],
        color: [0.9, 0.3, 0.1, 1.0],
    });
    let outside_intr = Intrinsics::centered(intr.fx.min(700.0), intr.width, intr.height);
    Ok(renderer.render_outside(&outside_intr, &view, &draws)?)
}

fn free_flying_as_arm_run(ff: &super::FreeFlyingRun, cfg: &FreeFlyingConfig) -> ArmRun {
    let rows = ff
        .frames
        .iter()
        .map(|f| TelemetryRow {
            t: f.t,
            e_v: f.e_v.into(),
            e_omega: f.e_omega.into(),
            twist_cmd: f.command.to_array(),
            twist_real: f.command.to_array(),
            z_hat: f.depth_estimate,
            lambda_z: f.lambda_z,
            translation_error_mm: f.translation_error_m * 1e3,
            rotation_error_deg: f.rotation_error_rad.to_degrees(),
            depth_true: ff.depth_true,
            features: f.pixels.iter().map(|p| Some([p.x, p.y])).collect(),
            ..Default::default()
        })
        .collect();
    let errs: Vec<f64> = ff
        .reconstruction_reference
        .iter()
        .zip(&ff.truth_reference)
        .map(|(a, b)| (a - b).norm())
        .collect();
    let (rms, max) = if errs.is_empty() {
        (None, None)
    } else {
        (
            Some((errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt()),
            errs.iter().copied().reduce(f64::max),
        )
    };
    ArmRun {
        rows,
        stop_reason: if ff.stop_reason.is_some() {
            StopReason::FeaturesLost
        } else {
            StopReason::DurationElapsed
        },
        stop_message: ff
            .stop_reason
            .clone()
            .unwrap_or_else(|| "duration elapsed".into()),
        depth_true: ff.depth_true,
        excitation_time: ff.excitation_time,
        reconstruction_rms_m: rms,
        reconstruction_max_m: max,
        max_joint_limit_violation: 0.0,
        camera_positions: ff
            .frames
            .iter()
            .map(|f| f.pose.translation.vector.into())
            .collect(),
        desired_positions: ff
            .frames
            .iter()
            .map(|f| f.desired_pose.translation.vector.into())
            .collect(),
        desired_features: ff.desired_pixels.iter().map(|p| [p.x, p.y]).collect(),
        stage_times: StageTimes::default(),
        initial_camera_pose: cfg.initial_pose,
    }
}
