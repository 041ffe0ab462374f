//! Telemetry CSV, summary JSON, plots and the output folder. No simulation dependency: the
//! runner hands rows and facts in; this module writes files.
//!
//! Every file is written under a hidden partial name and renamed into place when whole
//! ([`write_atomic`], [`TelemetryWriter`]), so a crash never leaves half a file under a
//! real name; [`OutDir`] locks a run's folder, checks it is writable and of kind run,
//! stages the results and swaps them in for what the previous run into it wrote (and only
//! that) when they are complete.
//!
//! - [`TelemetryWriter`] writes `telemetry.csv`, one [`TelemetryRow`] per camera frame;
//!   [`read_telemetry_csv`] reads it back.
//! - [`Summary::from_telemetry`] computes the headline numbers; [`Summary::write_json`]
//!   writes `summary.json`.
//! - [`write_comparison_csv`], [`write_comparison_markdown`] and
//!   [`write_comparison_plots`] write the side-by-side comparison of control laws.
//! - [`plot_errors`], [`plot_depth`], [`plot_feature_paths`], [`plot_joints`],
//!   [`plot_camera_path`] (or [`write_standard_plots`]) draw PNGs.

mod animation;
pub(crate) mod chart;
mod comparison;
mod html;
mod joints;
mod out_dir;
mod pages;
mod plots;
mod raw;
mod scene;
mod scene_plot;
mod summary;
mod telemetry;
mod units;

pub use animation::{
    animation_path, AnimationFrame, AnimationLayout, AnimationStats, AnimationWriter,
    MAX_ANIMATION_FRAMES,
};
pub use chart::DrawError;
pub use comparison::{
    comparison_markdown, plot_law_camera_paths, plot_law_errors, plot_law_features,
    write_comparison_csv, write_comparison_markdown, write_comparison_plots, ComparisonPlotInputs,
    ComparisonRow, LawTrace, COMPARISON_COLUMNS,
};
pub use html::{base64, Page};
pub use out_dir::{
    check_is_folder, claim, folder_kind, mark_folder, partial_path, save_png_atomic,
    save_rgba_png_atomic, write_atomic, FolderError, FolderKind, FolderLock, OutDir, PreviousRun,
    LOCK, MANIFEST, STAGING,
};
pub use pages::{
    comparison_columns, summary_rows, write_comparison_page, write_run_page, write_sweep_page,
    ComparisonPage, RunPage, REPORT_PAGE,
};

pub use joints::{joint_plot_height, plot_joints, JointInfo};
pub use plots::{
    font_available, plot_camera_path, plot_depth, plot_errors, plot_feature_paths,
    plot_reconstruction, registered_font, write_standard_plots, ErrorMarks, PlotInputs,
    PlotOptions,
};
pub use raw::{
    raw_frame_name, read_times, read_truth, read_twists, RawFrameWriter, RealisedRow, TruthRow,
    INTEGRAL_COLUMNS, REALISED_COLUMNS, TRUTH_COLUMNS,
};
pub use scene::{scene_ply, write_scene_ply, ScenePlyPoint, TRUTH_RGB};
pub use summary::{time_below, PictureCounts, Summary, SummaryInputs};
pub use telemetry::{
    read_telemetry_csv, telemetry_header, Telemetry, TelemetryRow, TelemetryWriter, TrackingStats,
    TRACKING_COLUMNS,
};
pub use units::unit_of_key;

use std::path::{Path, PathBuf};

/// Errors of the report writers; every variant names the file.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// Creating or writing a file failed.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// Opening or reading a file failed.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file read back is not in the expected format.
    #[error("{}:{line}: {reason}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A telemetry row does not fit the columns the file was created with.
    #[error("{}: telemetry row has {got} {what}, the file has columns for {expected}", path.display())]
    Shape {
        /// The file.
        path: PathBuf,
        /// Which part of the row.
        what: &'static str,
        /// The count the header was written for.
        expected: usize,
        /// The count in the row.
        got: usize,
    },
    /// Drawing a plot failed.
    #[error("cannot draw plot {}: {source}", path.display())]
    Draw {
        /// The file.
        path: PathBuf,
        /// The plotting error.
        #[source]
        source: DrawError,
    },
    /// A plot of this size cannot be drawn.
    #[error(
        "cannot draw plot {}: plot size {width}x{height} must be non-zero and fit in memory",
        path.display()
    )]
    PlotSize {
        /// The file.
        path: PathBuf,
        /// Width asked for, pixels.
        width: u32,
        /// Height asked for, pixels.
        height: u32,
    },
    /// Rendering a picture of the scene (a camera frame, the outside view) failed.
    #[error("cannot render {}: {source}", path.display())]
    Render {
        /// The file.
        path: PathBuf,
        /// What failed: the renderer, or placing the outside view.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// Encoding or saving a PNG failed.
    #[error("cannot save image {}: {source}", path.display())]
    Image {
        /// The file.
        path: PathBuf,
        /// The image error.
        source: image::ImageError,
    },
    /// Writing a CSV table failed.
    #[error("cannot write {}: {source}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// The CSV error.
        #[source]
        source: csv::Error,
    },
    /// Serialising JSON failed.
    #[error("cannot serialise {}: {source}", path.display())]
    Json {
        /// The file.
        path: PathBuf,
        /// The JSON error.
        source: serde_json::Error,
    },
    /// The output folder is a file, in use by another writer, or of another kind.
    #[error(transparent)]
    Folder(#[from] FolderError),
}

impl ReportError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        ReportError::Write {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn read(path: &Path, source: std::io::Error) -> Self {
        ReportError::Read {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn parse(path: &Path, line: usize, reason: impl Into<String>) -> Self {
        ReportError::Parse {
            path: path.to_path_buf(),
            line,
            reason: reason.into(),
        }
    }
}

/// Shared helpers of the report unit tests.
#[cfg(test)]
pub(crate) mod test_support {
    use super::TelemetryRow;
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A fresh empty directory under the system temp dir.
    pub fn temp_dir(tag: &str) -> PathBuf {
        static N: AtomicUsize = AtomicUsize::new(0);
        let d = std::env::temp_dir().join(format!(
            "hs-report-{tag}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A synthetic run: errors decaying as e^{-t}, depth estimate converging to 0.5 m, a
    /// 2-joint arm and 4 features (the last one lost after 2 s), at 30 Hz for `secs`.
    pub fn decaying_rows(secs: f64) -> Vec<TelemetryRow> {
        let n = (secs * 30.0).round() as usize + 1;
        (0..n)
            .map(|k| {
                let t = k as f64 / 30.0;
                let d = (-t).exp();
                TelemetryRow {
                    t,
                    e_v: [10.0 * d, -5.0 * d, 0.1 * d],
                    e_omega: [0.2 * d, 0.0, -0.1 * d],
                    twist_cmd: [0.01 * d, 0.0, 0.0, 0.0, 0.02 * d, 0.0],
                    twist_real: [0.009 * d, 0.0, 0.0, 0.0, 0.019 * d, 0.0],
                    z_hat: 0.5 - 0.25 * (-2.0 * t).exp(),
                    lambda_z: if t >= 0.5 { 1.0 } else { 0.0 },
                    q: vec![0.1 * t.sin(), -0.2 + 0.01 * t],
                    qd: vec![0.1 * t.cos(), 0.01],
                    position_limited: k % 7 == 0,
                    velocity_saturated: k % 11 == 0,
                    damped: k % 13 == 0,
                    features_valid: t <= 2.0,
                    features: (0..4)
                        .map(|i| {
                            if i == 3 && t > 2.0 {
                                None
                            } else {
                                Some([
                                    240.0 + 160.0 * (i % 2) as f64 + 30.0 * d,
                                    160.0 + 160.0 * (i / 2) as f64 - 20.0 * d,
                                ])
                            }
                        })
                        .collect(),
                    translation_error_mm: 150.0 * d,
                    rotation_error_deg: 25.0 * d,
                    depth_true: 0.5,
                    image_error_px: 40.0 * d,
                    reconstruction_error_mm: (0..4).map(|i| 2.0 * d + i as f64).collect(),
                    camera_in_reference_estimate: [0.01 * d, 0.0, -0.02],
                    camera_in_reference: [0.01 * d, 0.0, -0.02 + 1e-4],
                    tracking: None,
                }
            })
            .collect()
    }
}
