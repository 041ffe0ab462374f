//! A run's results: the observer that streams telemetry, notes frames to dump, reports
//! progress and honours the interrupt flag; and the writing of everything at the end,
//! whatever ended the run.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Instant;

use crate::control::RealisedMotion;
use crate::na::{Isometry3, Point2};
use crate::outcome::{Stage, Stop, StopReason};
use crate::pattern::Target;
use crate::report::{
    save_png_atomic, write_run_page, write_scene_ply, write_standard_plots, ErrorMarks, JointInfo,
    OutDir, PictureCounts, PlotInputs, PlotOptions, RawFrameWriter, ReportError, RunPage,
    ScenePlyPoint, Summary, SummaryInputs, TelemetryRow, TelemetryWriter, REPORT_PAGE, TRUTH_RGB,
};
use crate::scenario::Scenario;
use crate::sim::{FrameEvent, PictureOutcome, RunObserver, RunOutcome, View};

use super::animation::{animation_stride, write_animation};
use super::outside::{outside_view_of, render_outside_view, scene_points, ArmSnapshot};
use super::{intrinsics_of, RenderedFeatures, RunError, RunOptions, RunOutput};

/// A frame noted for dumping after the run: index, camera pose, the arm for the outside
/// view, and the target's world pose when the arm carries it.
pub(super) type FrameDump = (
    usize,
    Isometry3<f64>,
    Option<ArmSnapshot>,
    Option<Isometry3<f64>>,
);

/// Watches a running loop for the runner.
pub(super) struct RunWatch<'a> {
    progress: &'a mut dyn FnMut(f64, f64),
    duration: f64,
    interrupt: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
    /// Streams rows while the run goes (with an output folder).
    pub telemetry: Option<TelemetryWriter>,
    /// The first write error of the streaming telemetry.
    pub write_error: Option<ReportError>,
    dump_every: usize,
    /// Frames to render after the run.
    pub dumps: Vec<FrameDump>,
    /// A picture's inliers at the dumped frames, drawn on them.
    pub inliers: BTreeMap<usize, Vec<Point2<f64>>>,
    anim_every: usize,
    /// Frames to render for the animation after the run.
    pub anim: Vec<FrameDump>,
    /// When the first frame began: set-up ends there.
    pub first_frame: Option<Instant>,
    /// Streams the raw frames (`output.raw_frames` with an output folder).
    pub raw: Option<RawFrameWriter>,
}

impl<'a> RunWatch<'a> {
    pub fn new(s: &Scenario, opts: &RunOptions, progress: &'a mut dyn FnMut(f64, f64)) -> Self {
        Self {
            progress,
            duration: s.sim.duration_s,
            interrupt: opts.interrupt.clone(),
            telemetry: None,
            write_error: None,
            dump_every: if opts.frames {
                s.output.frames_every as usize
            } else {
                0
            },
            dumps: Vec::new(),
            inliers: BTreeMap::new(),
            anim_every: if animates(s, opts) {
                animation_stride(s)
            } else {
                0
            },
            anim: Vec::new(),
            first_frame: None,
            raw: None,
        }
    }
}

/// Whether a run writes `animation.gif`: asked for (`output.animation`, `--animation`)
/// and with an output folder.
pub(super) fn animates(s: &Scenario, opts: &RunOptions) -> bool {
    opts.out_dir.is_some() && (s.output.animation || opts.animation)
}

impl RunObserver for RunWatch<'_> {
    fn setup_interrupt(&self) -> Option<&std::sync::atomic::AtomicBool> {
        self.interrupt.as_deref()
    }

    fn on_inliers(&mut self, index: usize, current: &[Point2<f64>]) {
        if self.dump_every > 0 && index.is_multiple_of(self.dump_every) {
            self.inliers.insert(index, current.to_vec());
        }
    }

    fn on_frame(&mut self, ev: &FrameEvent<'_>) -> Result<(), Stop> {
        self.first_frame.get_or_insert_with(Instant::now);
        (self.progress)(ev.t, self.duration);
        if self
            .interrupt
            .as_ref()
            .is_some_and(|f| f.load(Ordering::SeqCst))
        {
            return Err(Stop::new(
                StopReason::Interrupted,
                format!("interrupted at t = {:.3} s", ev.t),
            ));
        }
        let dump = self.dump_every > 0 && ev.index.is_multiple_of(self.dump_every);
        let anim = self.anim_every > 0 && ev.index.is_multiple_of(self.anim_every);
        if dump || anim {
            // The arm as it was: its links in the camera view, and the outside view.
            let noted = (
                ev.index,
                ev.camera_pose,
                ev.arm.map(ArmSnapshot::of),
                ev.target_pose,
            );
            if dump {
                self.dumps.push(noted.clone());
            }
            if anim {
                self.anim.push(noted);
            }
        }
        Ok(())
    }

    fn on_row(&mut self, row: &TelemetryRow) -> Result<(), Stop> {
        let Some(w) = self.telemetry.as_mut() else {
            return Ok(());
        };
        let written = w.write_row(row);
        self.written_or_stop(written, row.t)
    }

    fn wants_raw_frames(&self) -> bool {
        self.raw.is_some()
    }

    fn on_raw_frame(
        &mut self,
        index: usize,
        t: f64,
        image: &image::RgbaImage,
        realised: &RealisedMotion,
    ) -> Result<(), Stop> {
        let Some(w) = self.raw.as_mut() else {
            return Ok(());
        };
        let motion = (
            realised.twist.to_array(),
            realised.twist_integral.to_array(),
        );
        let written = w.write(index, t, image, motion);
        self.written_or_stop(written, t)
    }
}

impl RunWatch<'_> {
    /// A failed write at time `t` as the run's write-failed stop, the error kept.
    fn written_or_stop(&mut self, written: Result<(), ReportError>, t: f64) -> Result<(), Stop> {
        written.map_err(|e| {
            let stop = Stop::failed(
                StopReason::WriteFailed,
                Stage::Output,
                format!("stopped at t = {t:.3} s: {e}"),
            );
            self.write_error = Some(e);
            stop
        })
    }
}

/// The output folder of a run, if any, and what is being written into it.
pub(super) struct Outputs {
    dir: Option<OutDir>,
    foreign: Vec<PathBuf>,
    /// The streaming telemetry writer, handed to the [`RunWatch`] during the run.
    pub telemetry: Option<TelemetryWriter>,
}

/// What [`Outputs::finish`] needs besides the outcome.
pub(super) struct Finish<'a> {
    pub wall: Instant,
    pub first_frame: Option<Instant>,
    /// The controlled joints (none on the free-flying bed).
    pub joints: Vec<JointInfo>,
    /// The twist mapping's margin inside the position limits (the soft limits).
    pub soft_margin: f64,
    pub dumps: Vec<FrameDump>,
    pub inliers: BTreeMap<usize, Vec<Point2<f64>>>,
    /// Frames noted for the animation (empty: none is written).
    pub anim: Vec<FrameDump>,
    pub renderer: Option<&'a mut RenderedFeatures>,
    /// The target as it stands at t = 0 (eye-to-hand: on the arm at its start pose).
    pub target: &'a Target,
    /// The camera at t = 0 when the run's first judged pose is not a camera pose
    /// (eye-to-hand: the fixed camera); `None` takes the first judged pose.
    pub initial_camera: Option<Isometry3<f64>>,
    pub adapter: Option<String>,
    pub write_error: Option<ReportError>,
    /// The raw frames written during the run, to be finished and recorded.
    pub raw: Option<RawFrameWriter>,
}

impl Outputs {
    /// Take the output folder (locked for the run, of kind run) and check it is writable,
    /// before anything is simulated. The run's files go to its staging folder; the
    /// previous run's are replaced only in [`Outputs::finish`].
    pub fn prepare(_s: &Scenario, opts: &RunOptions) -> Result<Self, RunError> {
        let Some(root) = &opts.out_dir else {
            return Ok(Self {
                dir: None,
                foreign: Vec::new(),
                telemetry: None,
            });
        };
        let (dir, previous) = OutDir::prepare(root)?;
        if !previous.removed.is_empty() {
            tracing::info!(
                "{}: {} files of the previous run are replaced when this run's results are complete",
                root.display(),
                previous.removed.len()
            );
        }
        if !previous.foreign.is_empty() {
            tracing::warn!(
                "{}: {} files not written by homography-servo are left in place (e.g. {})",
                root.display(),
                previous.foreign.len(),
                previous.foreign[0].display()
            );
        }
        Ok(Self {
            dir: Some(dir),
            foreign: previous.foreign,
            telemetry: None,
        })
    }

    /// Open the streaming telemetry for the joints `joint_names` (URDF names, in the order
    /// of `q`; none on the free-flying bed) and `n_features` features, with a picture's
    /// tracking columns when `tracking`.
    pub fn start_telemetry(
        &mut self,
        joint_names: &[String],
        n_features: usize,
        tracking: bool,
    ) -> Result<(), RunError> {
        if let Some(dir) = self.dir.as_mut() {
            let path = dir.file("telemetry.csv")?;
            self.telemetry = Some(TelemetryWriter::create_with_tracking(
                path,
                joint_names,
                n_features,
                tracking,
            )?);
        }
        Ok(())
    }

    /// The raw frames' writer (`raw/motion.csv` and the frames beside it), when the run
    /// has an output folder.
    pub fn start_raw_frames(&mut self) -> Result<Option<RawFrameWriter>, RunError> {
        let Some(dir) = self.dir.as_mut() else {
            return Ok(None);
        };
        let path = dir.file("raw/motion.csv")?;
        Ok(Some(RawFrameWriter::create(&path)?))
    }

    /// Write everything the run produced (telemetry, frames, the animation, plots, the
    /// page, then the summary, which records any write failure), swap the results in for
    /// the previous run's, and assemble the [`RunOutput`] (its files named in the output
    /// folder). Each file is tried whatever happened to the ones before it.
    pub fn finish(mut self, s: &Scenario, outcome: RunOutcome, mut fin: Finish<'_>) -> RunOutput {
        let output_started = Instant::now();
        let mut write_error = fin.write_error.take();
        let mut stop = outcome.stop.clone();
        let mut files = Vec::new();
        if let Err(e) = self.write_files(s, &outcome, &mut fin) {
            write_error.get_or_insert(e);
        }
        if let Some(e) = &write_error {
            if stop.reason != StopReason::WriteFailed {
                stop = Stop::failed(StopReason::WriteFailed, Stage::Output, e.to_string());
            }
        }
        let mut times = outcome.stage_times;
        times.setup = fin
            .first_frame
            .map_or(times.setup, |f| f.duration_since(fin.wall).as_secs_f64());
        times.output = output_started.elapsed().as_secs_f64();
        let mut summary = self.summary(s, &outcome, &stop, &fin, times);
        if let Some(dir) = self.dir.as_mut() {
            if let Err(e) = write_page(dir, s, &summary) {
                mark_write_failed(&mut summary, &e);
                write_error.get_or_insert(e);
            }
            let written = dir
                .file("summary.json")
                .and_then(|p| summary.write_json(&p).map(|_| p));
            if let Err(e) = written {
                mark_write_failed(&mut summary, &e);
                write_error.get_or_insert(e);
            }
            if let Err(e) = dir.finish() {
                write_error.get_or_insert(e);
            }
            files = dir.written();
        }
        RunOutput {
            summary,
            stop_message: stop.message,
            stage_times: times,
            adapter: fin.adapter,
            files,
            foreign_files: self.foreign,
            write_error,
            camera_positions: outcome.camera_positions(),
            desired_positions: outcome.desired_positions(),
            desired_features: outcome.desired_features,
            rows: outcome.rows,
        }
    }

    /// Telemetry (renamed into place), frame dumps and the animation (their frames taken
    /// from `fin`) and plots; every step is tried, the first failure returned.
    fn write_files(
        &mut self,
        s: &Scenario,
        outcome: &RunOutcome,
        fin: &mut Finish<'_>,
    ) -> Result<(), ReportError> {
        let Some(dir) = self.dir.as_mut() else {
            return Ok(());
        };
        let mut first: Option<ReportError> = None;
        let mut keep = |r: Result<(), ReportError>| {
            if let Err(e) = r {
                first.get_or_insert(e);
            }
        };
        if let Some(w) = self.telemetry.take() {
            keep(w.finish().map(|_| ()));
        }
        if let Some(w) = fin.raw.take() {
            keep(
                w.finish()
                    .map(|files| files.iter().for_each(|f| dir.record(f))),
            );
        }
        if let Some(rf) = fin.renderer.as_deref_mut() {
            let dumps = std::mem::take(&mut fin.dumps);
            keep(write_frames(dir, s, (dumps, &fin.inliers), rf, fin.target));
        }
        let anim = std::mem::take(&mut fin.anim);
        if !anim.is_empty() {
            keep(animate(dir, s, &anim, fin, outcome));
        }
        if s.output.plots {
            keep(write_plots(dir, s, outcome, fin));
        }
        if let Some(picture) = &outcome.picture {
            keep(dir.file("scene.ply").and_then(|path| {
                write_scene_ply(
                    &path,
                    &scene_ply_points(picture, fin.target),
                    "the reference camera F*",
                )
            }));
        }
        first.map_or(Ok(()), Err)
    }

    fn summary(
        &self,
        s: &Scenario,
        outcome: &RunOutcome,
        stop: &Stop,
        fin: &Finish<'_>,
        stage_times: crate::outcome::StageTimes,
    ) -> Summary {
        let target = fin.target;
        let mut summary = Summary::from_telemetry(
            &outcome.rows,
            &SummaryInputs {
                scenario: s.origin().to_string(),
                stop: stop.clone(),
                criteria: s.stop,
                excitation_time_s: outcome.excitation_time,
                reconstruction_rms_error_mm: outcome.reconstruction_rms_m.map(|v| v * 1e3),
                reconstruction_max_error_mm: outcome.reconstruction_max_m.map(|v| v * 1e3),
                joint_limits: fin.joints.iter().map(|j| (j.lower, j.upper)).collect(),
                max_joint_limit_violation: outcome.max_joint_limit_violation,
                wall_time_s: fin.wall.elapsed().as_secs_f64(),
                stage_times,
                frames_dropped: outcome.frames_dropped,
                picture: outcome.picture.as_ref().map(|p| PictureCounts {
                    reconstruction_points: p.scene.len(),
                    tracked_points_min: p.tracked_points_min,
                    tracked_points_final: p.tracked_points_final,
                    picture_in_view_initial: fin
                        .initial_camera
                        .or_else(|| outcome.camera_poses.first().copied())
                        .and_then(|pose| {
                            super::picture_view(target, &intrinsics_of(s), &pose)
                                .map(|v| v.fraction)
                        }),
                }),
            },
        );
        summary.renderer = fin.adapter.clone();
        summary
    }
}

/// Write the animation of the frames `anim` with the run's renderer, or (a run with
/// projected features has none) one made for it.
fn animate(
    dir: &mut OutDir,
    s: &Scenario,
    anim: &[FrameDump],
    fin: &mut Finish<'_>,
    outcome: &RunOutcome,
) -> Result<(), ReportError> {
    let written = match fin.renderer.as_deref_mut() {
        Some(rf) => write_animation(dir, s, anim, rf, fin.target, outcome),
        None => {
            let path = dir.root().join("animation.gif");
            let mut rf =
                RenderedFeatures::new(fin.target.clone(), intrinsics_of(s), s.camera.samples)
                    .and_then(|rf| rf.with_distortion(s.camera.distortion))
                    .map_err(|e| render_failed(&path, e))?;
            write_animation(dir, s, anim, &mut rf, fin.target, outcome)
        }
    };
    written.map(|_| ())
}

/// The standard plots, recorded in the folder's manifest.
fn write_plots(
    dir: &mut OutDir,
    s: &Scenario,
    outcome: &RunOutcome,
    fin: &Finish<'_>,
) -> Result<(), ReportError> {
    let intr = intrinsics_of(s);
    let inputs = PlotInputs {
        desired_features: outcome.desired_features.clone(),
        image_size: (intr.width, intr.height),
        joints: fin.joints.clone(),
        soft_margin: fin.soft_margin,
        camera_positions: outcome.camera_positions(),
        desired_positions: outcome.desired_positions(),
        error_marks: ErrorMarks::of(&s.stop, outcome.stop.reason, &outcome.rows),
        scene_errors_mm: outcome.picture.as_ref().map_or_else(Vec::new, |p| {
            p.scene
                .iter()
                .map(|q| (q.reconstructed - q.truth).norm() * 1e3)
                .collect()
        }),
    };
    let written =
        write_standard_plots(dir.root(), &outcome.rows, &inputs, &PlotOptions::default())?;
    for p in written {
        dir.record(&p);
    }
    Ok(())
}

/// The plots a run may write and what the page says of each.
const PLOT_CAPTIONS: [(&str, &str); 6] = [
    (
        "errors.png",
        "errors against time (log scale), the tolerances and the time converged",
    ),
    ("depth.png", "the depth estimate against the truth"),
    (
        "features.png",
        "the features' paths in the image, their starts and desired positions",
    ),
    (
        "joints.png",
        "each joint's position and velocity, with the limits where they come near",
    ),
    (
        "camera_path.png",
        "the camera's path in the world, from above and from the side",
    ),
    (
        "reconstruction.png",
        "the scene reconstructed from the estimate",
    ),
];

/// `report.html`: the summary, the animation and the plots that are in the folder.
fn write_page(dir: &mut OutDir, s: &Scenario, summary: &Summary) -> Result<(), ReportError> {
    let root = dir.root().to_path_buf();
    let plots = PLOT_CAPTIONS
        .iter()
        .map(|(f, c)| (c.to_string(), root.join(f)))
        .filter(|(_, p)| p.is_file() && dir.written().contains(p))
        .collect();
    let animation =
        Some(root.join("animation.gif")).filter(|p| p.is_file() && dir.written().contains(p));
    let page = RunPage {
        description: s.description.clone(),
        scenario_text: toml::to_string(s).unwrap_or_default(),
        plots,
        animation,
        links: vec!["telemetry.csv".into(), "summary.json".into()],
    };
    let path = dir.file(REPORT_PAGE)?;
    write_run_page(&root, summary, &page)
        .map(|_| ())
        .inspect_err(|_| {
            let _ = std::fs::remove_file(&path);
        })
}

/// Record in `summary` that a result file could not be written.
fn mark_write_failed(summary: &mut Summary, e: &ReportError) {
    summary.stop_reason = StopReason::WriteFailed;
    summary.failed_stage = Some(Stage::Output);
    summary.stop_message = e.to_string();
    summary.converged = false;
}

/// Render the noted frames (the renderer is deterministic: they are the images the loop
/// saw) and the outside views, into `frames/`. The outside views share one viewpoint,
/// framed on the arm and camera of every noted frame and the target (unless the scenario
/// gives one).
fn write_frames(
    dir: &mut OutDir,
    s: &Scenario,
    (dumps, inliers): (Vec<FrameDump>, &BTreeMap<usize, Vec<Point2<f64>>>),
    rf: &mut RenderedFeatures,
    target: &Target,
) -> Result<(), ReportError> {
    let intr = intrinsics_of(s);
    let outside = s.output.write_outside_view;
    let arms: Vec<&ArmSnapshot> = dumps
        .iter()
        .filter(|_| outside)
        .filter_map(|d| d.2.as_ref())
        .collect();
    let poses: Vec<Isometry3<f64>> = dumps
        .iter()
        .filter(|d| outside && d.2.is_some())
        .map(|d| d.1)
        .collect();
    let view = if arms.is_empty() {
        None
    } else {
        let mut points = scene_points(target, &arms, &poses);
        for p in dumps.iter().filter_map(|d| d.3) {
            points.extend(scene_points(&moved(target, p), &[], &[]));
        }
        Some(
            outside_view_of(s, &intr, &points)
                .map_err(|e| render_failed(&dir.root().join("frames"), e))?,
        )
    };
    for (k, pose, arm, target_pose) in dumps {
        let path = dir.file(format!("frames/camera_{k:05}.png"))?;
        if let Some(p) = target_pose {
            // The target rides on the arm: draw it where it is at this frame.
            rf.renderer_mut()
                .set_target(&moved(target, p))
                .map_err(|e| render_failed(&path, e))?;
        }
        let visuals = arm.as_ref().map_or(&[][..], |a| &a.visuals[..]);
        let img = rf
            .camera_image(&View {
                t_wc: pose,
                visuals,
            })
            .map_err(|e| render_failed(&path, e))?;
        let mut img = img;
        if let Some(points) = inliers.get(&k) {
            draw_inliers(&mut img, points);
        }
        save_png_atomic(&img.into(), &path)?;
        if let (Some(arm), Some(view)) = (arm, &view) {
            let path = dir.file(format!("frames/outside_{k:05}.png"))?;
            let img = render_outside_view(rf.renderer_mut(), view, &arm.visuals, (&pose, &intr))
                .map_err(|e| render_failed(&path, e))?;
            save_png_atomic(&img.into(), &path)?;
        }
    }
    Ok(())
}

/// `target` at the world pose `pose`.
pub(super) fn moved(target: &Target, pose: Isometry3<f64>) -> Target {
    Target {
        pose,
        ..target.clone()
    }
}

fn render_failed(
    path: &std::path::Path,
    source: impl std::error::Error + Send + Sync + 'static,
) -> ReportError {
    ReportError::Render {
        path: path.to_path_buf(),
        source: Box::new(source),
    }
}

/// A picture run's scene for `scene.ply`: each reconstructed point (in F*) coloured with the
/// picture's colour at its true plane point, and the truth.
fn scene_ply_points(picture: &PictureOutcome, target: &Target) -> Vec<ScenePlyPoint> {
    picture
        .scene
        .iter()
        .map(|p| {
            let world = picture.reference_pose * crate::na::Point3::from(p.truth);
            ScenePlyPoint {
                reconstructed: p.reconstructed.into(),
                truth: p.truth.into(),
                rgb: target.color_at_world(&world).unwrap_or(TRUTH_RGB),
            }
        })
        .collect()
}

/// The colour of a picture's inliers on dumped camera frames (green).
const INLIER_RGBA: [u8; 4] = [40, 230, 60, 255];

/// Mark each inlier of a dumped frame with a cross 7 px wide.
fn draw_inliers(img: &mut image::RgbaImage, points: &[Point2<f64>]) {
    let (w, h) = (img.width() as i64, img.height() as i64);
    for p in points.iter().filter(|p| p.x.is_finite() && p.y.is_finite()) {
        let (x, y) = (p.x.round() as i64, p.y.round() as i64);
        for d in -3..=3i64 {
            for (px, py) in [(x + d, y), (x, y + d)] {
                if (0..w).contains(&px) && (0..h).contains(&py) {
                    img.put_pixel(px as u32, py as u32, image::Rgba(INLIER_RGBA));
                }
            }
        }
    }
}
