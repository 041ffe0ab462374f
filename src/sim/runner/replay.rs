//! `replay`: the servo of a scenario run over a folder of camera frames (a run's `raw/`,
//! or a real camera's), timed by a CSV file or the camera rate and fed the realised twists
//! of another, with the results a run writes: `telemetry.csv` (the run's columns, the
//! ground truth's cells empty unless a truth file gives them: a simulated run's own
//! `telemetry.csv`), `summary.json`, the plots and `report.html`.
//!
//! Frames are the folder's PNG and JPEG files sorted by name. Every frame's header is read
//! before the servo is built, so a frame of the wrong size or one that is no image is
//! refused before any work, by name; a frame whose pixels then fail to decode ends the
//! replay with what was processed written. An interrupt ends it at the next frame, with
//! its results written.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Instant;

use serde::Serialize;

use crate::control::RealisedMotion;
use crate::geometry::Twist;
use crate::na::Vector3;
use crate::report::{
    plot_depth, plot_errors, read_times, read_truth, read_twists, write_atomic, ErrorMarks,
    FolderKind, OutDir, Page, PlotOptions, RealisedRow, TelemetryRow, TelemetryWriter, TruthRow,
};
use crate::scenario::Scenario;
use crate::servo::{Servo, ServoCommand, ServoRefusal};

use super::{servo_of_scenario, RunError};

/// What `replay` is given besides the scenario.
#[derive(Debug, Clone, Default)]
pub struct ReplayOptions {
    /// The folder of frames.
    pub frames: PathBuf,
    /// A CSV file whose `t` column times the frames (default: the twists file's, else
    /// the camera rate from t = 0).
    pub times: Option<PathBuf>,
    /// A CSV file of realised twists, one row per frame (default: the last command).
    pub twists: Option<PathBuf>,
    /// A CSV file of the frames' ground truth ([`crate::report::TRUTH_COLUMNS`]), one row
    /// per frame at the frames' times: a simulated run's `telemetry.csv`.
    pub truth: Option<PathBuf>,
    /// Where the results go.
    pub out_dir: Option<PathBuf>,
    /// Raised to stop at the next frame.
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// How a replay ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReplayEnd {
    /// Every frame was run through the servo.
    Completed,
    /// Stopped by an interrupt.
    Interrupted,
    /// A frame could not be read, or the pipeline failed on one.
    Failed,
}

/// A replay's headline numbers (`summary.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplaySummary {
    /// How it ended.
    pub end: ReplayEnd,
    /// Why, in words.
    pub message: String,
    /// The front end that measured the frames.
    pub front_end: String,
    /// Frames in the folder.
    pub frames: usize,
    /// Frames run through the servo.
    pub processed: usize,
    /// Frames the servo refused (the first few reasons in `refusals`).
    pub refused: usize,
    /// The first refusals, "frame_00012.png: …".
    pub refusals: Vec<String>,
    /// ‖e_v‖ and ‖e_ω‖ of the last commanded frame.
    pub final_e_v_norm: Option<f64>,
    /// ‖e_ω‖ of the last commanded frame, radians.
    pub final_e_omega_norm: Option<f64>,
    /// ẑ₁* after the last frame, metres.
    pub final_depth_estimate: f64,
    /// Whether the realised twists came from a file (else the servo's own commands).
    pub realised_from_file: bool,
    /// Whether that file held the exact integrals (else the trapezoid rule).
    pub exact_integrals: bool,
    /// The last frame's translation error against the desired pose, mm (with a truth
    /// file).
    pub final_translation_error_mm: Option<f64>,
    /// The last frame's rotation error against the desired pose, degrees (with a truth
    /// file).
    pub final_rotation_error_deg: Option<f64>,
    /// The true z₁*, metres (with a truth file).
    pub depth_true: Option<f64>,
    /// Wall time, seconds.
    pub wall_s: f64,
}

/// A replay's rows and summary.
#[derive(Debug, Clone)]
pub struct ReplayOutput {
    /// One row per frame processed (refused frames with empty feature cells).
    pub rows: Vec<TelemetryRow>,
    /// The summary.
    pub summary: ReplaySummary,
    /// The files written.
    pub files: Vec<PathBuf>,
}

impl ReplayOutput {
    /// Whether every frame was processed.
    pub fn completed(&self) -> bool {
        self.summary.end == ReplayEnd::Completed
    }
}

/// Replay the frames of `opts` through the servo of scenario `s`. `Err` when the replay
/// cannot start (scenario, frames, CSV files, output folder); once it starts, every
/// ending returns its output, written.
pub fn replay(
    s: &Scenario,
    base_dir: &Path,
    opts: &ReplayOptions,
) -> Result<ReplayOutput, RunError> {
    let wall = Instant::now();
    let frames = list_frames(&opts.frames)?;
    let twists = opts.twists.as_deref().map(read_twists).transpose()?;
    let times = match (&opts.times, &twists) {
        (Some(path), _) => Some(read_times(path)?),
        (None, Some(rows)) => Some(rows.iter().map(|r| r.t).collect()),
        (None, None) => None,
    };
    check_rows(
        &frames,
        &opts.frames,
        "--twists",
        twists.as_ref().map(Vec::len),
    )?;
    check_rows(
        &frames,
        &opts.frames,
        "--times",
        times.as_ref().map(Vec::len),
    )?;
    let truth = opts.truth.as_deref().map(read_truth).transpose()?;
    check_rows(
        &frames,
        &opts.frames,
        "--truth",
        truth.as_ref().map(Vec::len),
    )?;
    check_headers(&frames, (s.camera.width, s.camera.height))?;
    let mut out = match &opts.out_dir {
        Some(root) => Some(OutDir::prepare_as(root, FolderKind::Replay)?.0),
        None => None,
    };
    let mut servo = servo_of_scenario(s, base_dir)?;
    let n_features = servo.pipeline().reference_pixels().len();
    let mut writer = match out.as_mut() {
        Some(dir) => Some(TelemetryWriter::create_with_tracking(
            dir.file("telemetry.csv")?,
            &[],
            n_features,
            servo.pipeline().is_picture(),
        )?),
        None => None,
    };
    let feed = Feed {
        times: times.as_deref(),
        twists: twists.as_deref(),
        truth: truth.as_deref(),
        frame_dt: servo.frame_dt(),
    };
    feed.check_truth_times(opts.truth.as_deref())?;
    let mut state = Loop::new(&servo, frames.len(), twists.as_ref());
    state.run(&mut servo, &frames, &feed, opts, writer.as_mut());
    state.summary.wall_s = wall.elapsed().as_secs_f64();
    let files = match out.as_mut() {
        Some(dir) => write_results(dir, writer, &state)?,
        None => Vec::new(),
    };
    Ok(ReplayOutput {
        rows: state.rows,
        summary: state.summary,
        files,
    })
}

/// The PNG and JPEG files of `dir`, sorted by name; refused when there is none.
fn list_frames(dir: &Path) -> Result<Vec<PathBuf>, RunError> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        RunError::Options(format!(
            "cannot read the frames folder {}: {e}",
            dir.display()
        ))
    })?;
    let mut frames: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && is_image_name(p))
        .collect();
    frames.sort();
    if frames.is_empty() {
        return Err(RunError::Options(format!(
            "the frames folder {} holds no PNG or JPEG file",
            dir.display()
        )));
    }
    Ok(frames)
}

fn is_image_name(p: &Path) -> bool {
    let ext = p.extension().and_then(|e| e.to_str()).unwrap_or("");
    matches!(ext.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg")
}

/// A CSV file must have one row per frame.
fn check_rows(
    frames: &[PathBuf],
    dir: &Path,
    what: &str,
    rows: Option<usize>,
) -> Result<(), RunError> {
    match rows {
        Some(n) if n != frames.len() => Err(RunError::Options(format!(
            "{what} has {n} rows, the frames folder {} holds {} frames: one row per frame",
            dir.display(),
            frames.len()
        ))),
        _ => Ok(()),
    }
}

/// Every frame's header read: an image of the camera's size, by name.
fn check_headers(frames: &[PathBuf], (w, h): (u32, u32)) -> Result<(), RunError> {
    for path in frames {
        let size = image::image_dimensions(path).map_err(|e| {
            RunError::Options(format!("the frame {} is not an image: {e}", path.display()))
        })?;
        if size != (w, h) {
            return Err(RunError::Options(format!(
                "the frame {} is {}×{} px, the camera is {w}×{h} px (camera.width, camera.height)",
                path.display(),
                size.0,
                size.1
            )));
        }
    }
    Ok(())
}

/// What times and feeds each frame.
struct Feed<'a> {
    times: Option<&'a [f64]>,
    twists: Option<&'a [RealisedRow]>,
    truth: Option<&'a [TruthRow]>,
    frame_dt: f64,
}

impl Feed<'_> {
    /// A truth file's rows must be at the frames' times (to a nanosecond).
    fn check_truth_times(&self, path: Option<&Path>) -> Result<(), RunError> {
        let (Some(truth), Some(path)) = (self.truth, path) else {
            return Ok(());
        };
        match truth
            .iter()
            .enumerate()
            .find(|(k, row)| (row.t - self.t(*k)).abs() > 1e-9)
        {
            Some((k, row)) => Err(RunError::Options(format!(
                "--truth {}: row {} is at t = {} s, its frame at t = {} s",
                path.display(),
                k + 1,
                row.t,
                self.t(k)
            ))),
            None => Ok(()),
        }
    }

    /// Frame `k`'s ground truth written into its row.
    fn fill_truth(&self, k: usize, row: &mut TelemetryRow) {
        let Some(truth) = self.truth.and_then(|t| t.get(k)) else {
            return;
        };
        let [te, re, depth, image, x, y, z] = truth.values;
        row.translation_error_mm = te;
        row.rotation_error_deg = re;
        row.depth_true = depth;
        row.image_error_px = image;
        row.camera_in_reference = [x, y, z];
    }

    fn t(&self, k: usize) -> f64 {
        self.times.map_or(k as f64 * self.frame_dt, |t| t[k])
    }

    fn realised(&self, k: usize) -> Option<(Twist, Option<Twist>)> {
        let row = self.twists?.get(k)?;
        let twist = |a: &[f64; 6]| Twist {
            v: Vector3::new(a[0], a[1], a[2]),
            w: Vector3::new(a[3], a[4], a[5]),
        };
        Some((twist(&row.twist), row.integral.as_ref().map(twist)))
    }
}

/// The replay's rows and summary as they grow.
struct Loop {
    rows: Vec<TelemetryRow>,
    summary: ReplaySummary,
    n_features: usize,
}

impl Loop {
    fn new(servo: &Servo, frames: usize, twists: Option<&Vec<RealisedRow>>) -> Self {
        Self {
            rows: Vec::with_capacity(frames),
            n_features: servo.pipeline().reference_pixels().len(),
            summary: ReplaySummary {
                end: ReplayEnd::Completed,
                message: String::new(),
                front_end: servo.front_end_name().to_string(),
                frames,
                processed: 0,
                refused: 0,
                refusals: Vec::new(),
                final_e_v_norm: None,
                final_e_omega_norm: None,
                final_depth_estimate: servo.depth_estimate(),
                realised_from_file: twists.is_some(),
                exact_integrals: twists.is_some_and(|r| r.iter().all(|r| r.integral.is_some())),
                final_translation_error_mm: None,
                final_rotation_error_deg: None,
                depth_true: None,
                wall_s: 0.0,
            },
        }
    }

    fn run(
        &mut self,
        servo: &mut Servo,
        frames: &[PathBuf],
        feed: &Feed<'_>,
        opts: &ReplayOptions,
        mut writer: Option<&mut TelemetryWriter>,
    ) {
        for (k, path) in frames.iter().enumerate() {
            if opts
                .interrupt
                .as_ref()
                .is_some_and(|f| f.load(Ordering::SeqCst))
            {
                self.end(
                    ReplayEnd::Interrupted,
                    format!("interrupted before {}", path.display()),
                );
                return;
            }
            let row = match self.frame(servo, path, feed, k) {
                Ok(row) => row,
                Err(why) => return self.end(ReplayEnd::Failed, why),
            };
            if let Some(w) = writer.as_deref_mut() {
                if let Err(e) = w.write_row(&row) {
                    self.rows.push(row);
                    return self.end(ReplayEnd::Failed, e.to_string());
                }
            }
            self.rows.push(row);
        }
        let n = frames.len();
        self.end(ReplayEnd::Completed, format!("{n} frames replayed"));
    }

    fn end(&mut self, end: ReplayEnd, message: String) {
        self.summary.end = end;
        self.summary.message = message;
    }

    /// One frame through the servo: its row, or why the replay must stop.
    fn frame(
        &mut self,
        servo: &mut Servo,
        path: &Path,
        feed: &Feed<'_>,
        k: usize,
    ) -> Result<TelemetryRow, String> {
        let image = image::open(path)
            .map_err(|e| format!("the frame {} does not decode: {e}", path.display()))?
            .to_rgba8();
        let t = feed.t(k);
        let realised = feed.realised(k);
        let updated = match realised {
            Some((twist, Some(integral))) => servo.update_with_motion(
                &image,
                t,
                RealisedMotion {
                    twist,
                    twist_integral: integral,
                },
            ),
            Some((twist, None)) => servo.update(&image, t, Some(twist)),
            None => servo.update(&image, t, None),
        };
        self.summary.processed += 1;
        self.summary.final_depth_estimate = servo.depth_estimate();
        let mut row = self.empty_row(t, servo, realised.map(|r| r.0));
        feed.fill_truth(k, &mut row);
        if feed.truth.is_some() {
            self.summary.final_translation_error_mm = Some(row.translation_error_mm);
            self.summary.final_rotation_error_deg = Some(row.rotation_error_deg);
            self.summary.depth_true = Some(row.depth_true);
        }
        match updated {
            Ok(cmd) => self.record(&mut row, &cmd),
            Err(refusal) if refusal.is_frame() => self.refuse(path, &refusal),
            Err(ServoRefusal::Pipeline(e)) => {
                self.rows.push(row);
                return Err(format!("the pipeline failed on {}: {e}", path.display()));
            }
            Err(other) => {
                return Err(format!("{} refused: {other}", path.display()));
            }
        }
        Ok(row)
    }

    fn empty_row(&self, t: f64, servo: &Servo, realised: Option<Twist>) -> TelemetryRow {
        TelemetryRow {
            t,
            z_hat: servo.depth_estimate(),
            lambda_z: servo.pipeline().estimator().lambda_z(),
            twist_real: realised.map_or([f64::NAN; 6], |r| r.to_array()),
            features: vec![None; self.n_features],
            reconstruction_error_mm: vec![f64::NAN; self.n_features],
            translation_error_mm: f64::NAN,
            rotation_error_deg: f64::NAN,
            depth_true: f64::NAN,
            image_error_px: f64::NAN,
            camera_in_reference_estimate: [f64::NAN; 3],
            camera_in_reference: [f64::NAN; 3],
            ..Default::default()
        }
    }

    fn record(&mut self, row: &mut TelemetryRow, cmd: &ServoCommand) {
        let out = &cmd.output;
        row.features = out.features.iter().map(|p| Some([p.x, p.y])).collect();
        row.features_valid = true;
        row.e_v = out.errors.e_v.into();
        row.e_omega = out.errors.e_omega.into();
        row.twist_cmd = out.command.to_array();
        row.z_hat = out.depth_estimate;
        row.lambda_z = out.lambda_z;
        let r = out.measurement.solution.rotation;
        row.camera_in_reference_estimate = (-(r.transpose() * out.reconstruction.x_f)).into();
        if let Some(tracked) = &out.tracked {
            row.tracking = Some(crate::sim::core::tracking_stats(&tracked.quality));
        }
        self.summary.final_e_v_norm = Some(out.errors.e_v.norm());
        self.summary.final_e_omega_norm = Some(out.errors.e_omega.norm());
    }

    fn refuse(&mut self, path: &Path, refusal: &ServoRefusal) {
        self.summary.refused += 1;
        if self.summary.refusals.len() < 10 {
            let name = path
                .file_name()
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
            self.summary.refusals.push(format!("{name}: {refusal}"));
        }
    }
}

/// The telemetry finished, the summary, the plots and the page, then swapped into place.
fn write_results(
    dir: &mut OutDir,
    writer: Option<TelemetryWriter>,
    state: &Loop,
) -> Result<Vec<PathBuf>, RunError> {
    if let Some(w) = writer {
        w.finish()?;
    }
    let json = serde_json::to_vec_pretty(&state.summary)
        .map_err(|e| RunError::Options(format!("cannot encode the summary: {e}")))?;
    write_atomic(&dir.file("summary.json")?, &json)?;
    let opts = PlotOptions::default();
    let errors = dir.file("errors.png")?;
    plot_errors(&errors, &state.rows, &ErrorMarks::default(), &opts)?;
    let depth = dir.file("depth.png")?;
    plot_depth(&depth, &state.rows, &opts)?;
    write_page(&dir.file("report.html")?, state, (&errors, &depth))?;
    dir.finish()?;
    Ok(dir.written())
}

/// `report.html`: how the replay ended, its summary and its plots.
fn write_page(path: &Path, state: &Loop, (errors, depth): (&Path, &Path)) -> Result<(), RunError> {
    let s = &state.summary;
    let mut page = Page::new("homography-servo replay");
    page.heading("Replay")
        .paragraph(&format!("{}: {}", end_name(s.end), s.message), None);
    let cell = |v: Option<f64>| v.map_or_else(|| "—".to_string(), |v| format!("{v:.6}"));
    let rows = vec![
        vec!["front end".to_string(), s.front_end.clone()],
        vec!["frames".into(), s.frames.to_string()],
        vec!["processed".into(), s.processed.to_string()],
        vec!["refused".into(), s.refused.to_string()],
        vec!["final |e_v| [-]".into(), cell(s.final_e_v_norm)],
        vec!["final |e_w| [rad]".into(), cell(s.final_e_omega_norm)],
        vec![
            "final depth estimate [m]".into(),
            cell(Some(s.final_depth_estimate)),
        ],
        vec!["true depth [m]".into(), cell(s.depth_true)],
        vec![
            "final translation error [mm]".into(),
            cell(s.final_translation_error_mm),
        ],
        vec![
            "final rotation error [deg]".into(),
            cell(s.final_rotation_error_deg),
        ],
        vec![
            "realised twists".into(),
            match (s.realised_from_file, s.exact_integrals) {
                (true, true) => "from the file, with their integrals".into(),
                (true, false) => "from the file, integrated by the trapezoid rule".into(),
                (false, _) => "the servo's own commands".to_string(),
            },
        ],
    ];
    page.table(&["".to_string(), "value".to_string()], &rows);
    page.image("error norms against time (log scale)", errors)?;
    page.image("the depth estimate", depth)?;
    page.write(path)?;
    Ok(())
}

/// How a replay ended, as `summary.json` spells it.
fn end_name(end: ReplayEnd) -> &'static str {
    match end {
        ReplayEnd::Completed => "completed",
        ReplayEnd::Interrupted => "interrupted",
        ReplayEnd::Failed => "failed",
    }
}
