//! PNG plots of a run, drawn with plotters into an RGB buffer and saved with `image`.
//!
//! Text needs a TrueType font (plotters' `ab_glyph` backend has none built in). The first
//! call looks for one (`$HOMOGRAPHY_SERVO_FONT`, then common system paths such as DejaVu
//! Sans) and registers it; without one, plots are drawn without any text rather than
//! failing.

use super::chart::{
    colour, feature_path, framed_chart, image_plane_chart, log_points, log_span, path_view_chart,
    project_path, render, span, time_span, Area, Chart, DrawError, Frame, Legend, Series, Swatch,
    Ticks, XyChart, FAMILY, PATH_VIEWS,
};
use super::joints::{joint_plot_height, plot_joints, JointInfo};
use super::telemetry::TelemetryRow;
use super::ReportError;
use crate::outcome::{ConvergenceMonitor, StopCriteria, StopReason};
use plotters::prelude::*;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Size and text of the plots.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlotOptions {
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Draw captions, axis labels and legends (only when a font is found).
    pub labels: bool,
}

impl Default for PlotOptions {
    fn default() -> Self {
        Self {
            width: 1000,
            height: 700,
            labels: true,
        }
    }
}

/// Places a TrueType font may be found, in order of preference.
const FONT_CANDIDATES: [&str; 8] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/System/Library/Fonts/Supplemental/Arial.ttf",
    "C:\\Windows\\Fonts\\arial.ttf",
];

static FOUND: OnceLock<Option<PathBuf>> = OnceLock::new();

/// Find and register a font once; true when text can be drawn. Looks at
/// `$HOMOGRAPHY_SERVO_FONT` first, then common system locations.
pub fn font_available() -> bool {
    registered_font().is_some()
}

/// The font file registered for plot text, if one was found (searching on first use).
pub fn registered_font() -> Option<PathBuf> {
    FOUND.get_or_init(register_system_font).clone()
}

fn register_system_font() -> Option<PathBuf> {
    let mut candidates: Vec<PathBuf> = Vec::new();
    if let Some(p) = std::env::var_os("HOMOGRAPHY_SERVO_FONT") {
        candidates.push(PathBuf::from(p));
    }
    candidates.extend(FONT_CANDIDATES.iter().map(PathBuf::from));
    let found = candidates.into_iter().find_map(|p| {
        let bytes = std::fs::read(&p).ok()?;
        // The registry wants 'static bytes; this runs at most once per process.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font(FAMILY, FontStyle::Normal, bytes)
            .ok()
            .map(|_| p)
    });
    match &found {
        Some(p) => tracing::debug!("plot font: {}", p.display()),
        None => tracing::warn!("no TrueType font found: plots are drawn without text"),
    }
    found
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Where a legend column's first entry goes, px from its top: level with the chart's top
/// edge, below the caption.
const LEGEND_TOP: i32 = 45;

/// A chart of values against time on a log scale, framed by `frame` with time on x.
fn log_time_chart<'a, 'b>(
    area: &'a Area<'b>,
    frame: Frame<'_>,
    text: bool,
    t: Range<f64>,
    y: Range<f64>,
) -> Result<LogChart<'a, 'b>, DrawError> {
    let frame = Frame {
        desc: (Some("t [s]"), frame.desc.1),
        y_ticks: Ticks::Exponent,
        ..frame
    };
    framed_chart(area, &frame, text, t, y.log_scale())
}

/// A chart with a linear x axis and a log y axis.
type LogChart<'a, 'b> = Chart<'a, 'b, plotters::coord::types::RangedCoordf64, LogCoord<f64>>;

/// What the error plot marks besides the errors: the convergence tolerances and the time
/// from which the run counts as converged.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorMarks {
    /// The translation tolerance, mm (`stop.translation_tol_mm`).
    pub translation_tol_mm: Option<f64>,
    /// The rotation tolerance, degrees (`stop.rotation_tol_deg`).
    pub rotation_tol_deg: Option<f64>,
    /// The time from which every criterion held to the end, when the run converged, s.
    pub converged_at: Option<f64>,
}

impl ErrorMarks {
    /// The marks of a run that ended for `reason`, judged by `criteria` over `rows` the way
    /// the summary judges it ([`crate::outcome::converged`]).
    pub fn of(criteria: &StopCriteria, reason: StopReason, rows: &[TelemetryRow]) -> Self {
        let mut m = ConvergenceMonitor::new(*criteria);
        for r in rows {
            m.update(&r.frame_errors());
        }
        ErrorMarks {
            translation_tol_mm: Some(criteria.translation_tol_mm),
            rotation_tol_deg: Some(criteria.rotation_tol_deg),
            converged_at: (reason.is_normal_end() && m.has_held())
                .then(|| m.since())
                .flatten(),
        }
    }
}

/// The converged mark's colour.
const CONVERGED: RGBColor = RGBColor(0, 130, 0);

/// The legend of the error plot: the series, then the marks drawn.
fn error_legend(names: &[&str], marks: &ErrorMarks) -> Legend {
    let mut legend = Legend::new(14);
    for (i, name) in names.iter().enumerate() {
        legend.add(*name, Swatch::Line(colour(i), 2));
    }
    if let Some(v) = marks.translation_tol_mm {
        legend.add(format!("tolerance {v} mm"), Swatch::Dashed(colour(0)));
    }
    if let Some(v) = marks.rotation_tol_deg {
        legend.add(format!("tolerance {v} deg"), Swatch::Dashed(colour(1)));
    }
    if let Some(t) = marks.converged_at {
        legend.add(
            format!("converged from {t:.2} s"),
            Swatch::Dashed(CONVERGED),
        );
    }
    legend
}

/// Error norms against time on a log scale: ground-truth translation (mm) and rotation (°)
/// errors, ‖e_v‖ (dimensionless), ‖e_ω‖ (rad) and the image error (px), with the
/// tolerances of `marks` dashed in their error's colour and the time converged as a green
/// vertical line. Non-positive values are left out (log scale).
pub fn plot_errors(
    path: impl AsRef<Path>,
    rows: &[TelemetryRow],
    marks: &ErrorMarks,
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let series: [(&str, Vec<(f64, f64)>); 5] = [
        (
            "translation [mm]",
            rows.iter().map(|r| (r.t, r.translation_error_mm)).collect(),
        ),
        (
            "rotation [deg]",
            rows.iter().map(|r| (r.t, r.rotation_error_deg)).collect(),
        ),
        (
            "|e_v| [-]",
            rows.iter().map(|r| (r.t, norm(&r.e_v))).collect(),
        ),
        (
            "|e_w| [rad]",
            rows.iter().map(|r| (r.t, norm(&r.e_omega))).collect(),
        ),
        (
            "image [px]",
            rows.iter().map(|r| (r.t, r.image_error_px)).collect(),
        ),
    ];
    let tolerances = [marks.translation_tol_mm, marks.rotation_tol_deg];
    let y = log_span(
        series
            .iter()
            .flat_map(|(_, p)| p.iter().map(|q| q.1))
            .chain(tolerances.iter().flatten().copied()),
    );
    let x = time_span(rows);
    let names: Vec<&str> = series.iter().map(|s| s.0).collect();
    let legend = error_legend(&names, marks);
    render(path.as_ref(), opts, |root, text| {
        let (area, column) = legend.split(root, text);
        let frame = Frame {
            caption: ("errors", 22),
            desc: (None, Some("error [mm, deg, rad, px: see legend]")),
            ..Frame::default()
        };
        let mut chart = log_time_chart(&area, frame, text, x.clone(), y.clone())?;
        for (i, (_, pts)) in series.iter().enumerate() {
            chart.draw_line(log_points(pts.iter().copied()), colour(i), 2)?;
        }
        for (i, tol) in tolerances.iter().enumerate() {
            if let Some(v) = tol.filter(|v| v.is_finite() && *v > 0.0) {
                chart.draw_dashed(vec![(x.start, v), (x.end, v)], colour(i))?;
            }
        }
        if let Some(t) = marks.converged_at.filter(|t| t.is_finite()) {
            chart.draw_dashed(vec![(t, y.start), (t, y.end)], CONVERGED)?;
        }
        legend.draw(column.as_ref(), LEGEND_TOP)
    })
}

/// Every reconstructed feature's error ‖m̄_i*(estimate) − m̄_i*‖ against time (mm), the
/// positive finite values of each feature in order.
fn reconstruction_errors(rows: &[TelemetryRow]) -> Vec<Vec<(f64, f64)>> {
    let n = rows
        .iter()
        .map(|r| r.reconstruction_error_mm.len())
        .max()
        .unwrap_or(0);
    (0..n)
        .map(|i| {
            log_points(
                rows.iter()
                    .filter_map(|r| r.reconstruction_error_mm.get(i).map(|e| (r.t, *e))),
            )
        })
        .collect()
}

/// The camera path in F* seen from above (x, z).
struct ReferencePaths {
    /// The true path.
    truth: Vec<(f64, f64)>,
    /// The finite points of the path recovered from the estimate.
    estimate: Vec<(f64, f64)>,
}

impl ReferencePaths {
    fn of(rows: &[TelemetryRow]) -> Self {
        let xz = |p: &[f64; 3]| (p[0], p[2]);
        let truth = rows.iter().map(|r| xz(&r.camera_in_reference)).collect();
        let estimate = rows
            .iter()
            .map(|r| xz(&r.camera_in_reference_estimate))
            .filter(|(x, z)| x.is_finite() && z.is_finite())
            .collect();
        ReferencePaths { truth, estimate }
    }
}

/// The grey of true paths drawn under their estimates.
const TRUTH_GREY: RGBColor = RGBColor(120, 120, 120);

/// The left panel of the reconstruction plot: one error line per feature, log scale.
fn draw_reconstruction_errors(
    area: &Area<'_>,
    errors: &[Vec<(f64, f64)>],
    t: Range<f64>,
    text: bool,
) -> Result<(), DrawError> {
    let frame = Frame {
        caption: ("reconstruction error per feature", 18),
        desc: (None, Some("error [mm]")),
        ..Frame::default()
    };
    let y = log_span(errors.iter().flatten().map(|p| p.1));
    let mut chart = log_time_chart(area, frame, text, t, y)?;
    for (i, pts) in errors.iter().enumerate() {
        chart.draw_line(pts.clone(), colour(i), 2)?;
    }
    Ok(())
}

/// The right panel of the reconstruction plot: the true camera path in F* (wide, grey)
/// and the one recovered from the estimate.
fn draw_reference_paths(
    area: &Area<'_>,
    paths: &ReferencePaths,
    text: bool,
) -> Result<(), DrawError> {
    let (truth, est) = (&paths.truth, &paths.estimate);
    let frame = Frame {
        caption: ("camera path in F* (top view)", 18),
        desc: (Some("x [m]"), Some("z [m]")),
        ..Frame::default()
    };
    let x = span(truth.iter().chain(est).map(|p| p.0), -0.1..0.1);
    let z = span(truth.iter().chain(est).map(|p| p.1), -0.1..0.1);
    let mut chart = framed_chart(area, &frame, text, x, z)?;
    chart.draw_line(truth.clone(), TRUTH_GREY, 4)?;
    chart.draw_line(est.clone(), BLACK, 2)
}

/// Scene reconstruction, the paper's point. Left: every reconstructed feature's error
/// ‖m̄_i*(estimate) − m̄_i*‖ over time (mm, log scale). Right: the camera path in F*
/// recovered from the estimate (−Rᵀ x_f, x_f scaled by the identified depth) against the
/// true path, seen from above (x right, z forward). With `scene_errors_mm` (a picture's
/// points reconstructed at the last frame) a middle panel shows their distribution.
pub fn plot_reconstruction(
    path: impl AsRef<Path>,
    rows: &[TelemetryRow],
    scene_errors_mm: &[f64],
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let errors = reconstruction_errors(rows);
    let paths = ReferencePaths::of(rows);
    let t = time_span(rows);
    let mut legend = Legend::new(14);
    legend
        .features(errors.len())
        .add("true path", Swatch::Line(TRUTH_GREY, 4))
        .add("path from the estimate", Swatch::Line(BLACK, 2));
    render(path.as_ref(), opts, |root, text| {
        let (area, column) = legend.split(root, text);
        let width = area.dim_in_pixel().0;
        if scene_errors_mm.is_empty() {
            let (left, right) = area.split_horizontally(width / 2);
            draw_reconstruction_errors(&left, &errors, t.clone(), text)?;
            draw_reference_paths(&right, &paths, text)?;
        } else {
            let (left, rest) = area.split_horizontally(width / 3);
            let (middle, right) = rest.split_horizontally(width / 3);
            draw_reconstruction_errors(&left, &errors, t.clone(), text)?;
            super::scene_plot::draw_scene_errors(&middle, scene_errors_mm, text)?;
            draw_reference_paths(&right, &paths, text)?;
        }
        legend.draw(column.as_ref(), LEGEND_TOP)
    })
}

/// The depth estimate ẑ₁* against the true z₁* over time.
pub fn plot_depth(
    path: impl AsRef<Path>,
    rows: &[TelemetryRow],
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let est: Vec<(f64, f64)> = rows.iter().map(|r| (r.t, r.z_hat)).collect();
    let truth: Vec<(f64, f64)> = rows.iter().map(|r| (r.t, r.depth_true)).collect();
    let y = span(
        est.iter().chain(truth.iter()).map(|p| p.1).chain([0.0]),
        0.0..1.0,
    );
    let x = time_span(rows);
    let mut legend = Legend::new(16);
    legend
        .add("truth", Swatch::Line(colour(1), 1))
        .add("estimate", Swatch::Line(colour(0), 2));
    render(path.as_ref(), opts, |root, text| {
        let (area, column) = legend.split(root, text);
        let frame = Frame {
            caption: ("depth z1*: estimate and truth", 22),
            desc: (Some("t [s]"), Some("depth [m]")),
            ..Frame::default()
        };
        let mut chart = framed_chart(&area, &frame, text, x.clone(), y.clone())?;
        // Truth first, thin, so the estimate stays visible once it has converged onto it.
        for (i, (pts, width)) in [(&truth, 1), (&est, 2)].into_iter().enumerate() {
            let pts: Vec<(f64, f64)> = pts
                .iter()
                .copied()
                .filter(|(t, v)| t.is_finite() && v.is_finite())
                .collect();
            chart.draw_line(pts, colour(1 - i), width)?;
        }
        legend.draw(column.as_ref(), LEGEND_TOP)
    })
}

/// Image-plane paths of the features (pixel coordinates, v down as in the image), with the
/// desired positions marked by crosses. The axes span the `image_size` (width, height).
pub fn plot_feature_paths(
    path: impl AsRef<Path>,
    rows: &[TelemetryRow],
    desired: &[[f64; 2]],
    image_size: (u32, u32),
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let (w, h) = (image_size.0.max(1) as f64, image_size.1.max(1) as f64);
    let n = rows.iter().map(|r| r.features.len()).max().unwrap_or(0);
    let mut legend = Legend::new(16);
    legend
        .features(n)
        .add("start", Swatch::Dot(BLACK))
        .add("desired", Swatch::Cross);
    render(path.as_ref(), opts, |root, text| {
        let (area, column) = legend.split(root, text);
        let mut chart = image_plane_chart(&area, "feature paths (image plane)", (w, h), text)?;
        for i in 0..n {
            let pts = feature_path(rows, i);
            chart.draw_start(&pts, 4, colour(i))?;
            chart.draw_line(pts, colour(i), 2)?;
        }
        let marks = desired
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(|p| (p[0], p[1]));
        chart.draw_crosses(marks, (8, 2))?;
        legend.draw(column.as_ref(), LEGEND_TOP)
    })
}

/// The camera path in the world: x–y (top view) and x–z (side view) projections of the
/// camera positions, start marked by a dot, with the desired positions (a single point for
/// regulation, a path for tracking) in black.
pub fn plot_camera_path(
    path: impl AsRef<Path>,
    positions: &[[f64; 3]],
    desired: &[[f64; 3]],
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    // A desired position that never moves (regulation) is one point, marked by a cross.
    let still = desired
        .first()
        .filter(|d0| desired.iter().all(|d| d == *d0));
    let desired = still.map_or(desired, std::slice::from_ref);
    let all: Vec<[f64; 3]> = positions.iter().chain(desired).copied().collect();
    let captions = ["camera path: top (x-y)", "camera path: side (x-z)"];
    let mut legend = Legend::new(14);
    legend
        .add("camera", Swatch::Line(colour(0), 2))
        .add("start", Swatch::Dot(colour(0)));
    if desired.len() == 1 {
        legend.add("desired", Swatch::Cross);
    } else if !desired.is_empty() {
        legend.add("desired", Swatch::Line(BLACK, 1));
    }
    render(path.as_ref(), opts, |root, text| {
        let (area, column) = legend.split(root, text);
        let panels = area.split_evenly((1, 2));
        for ((panel, view), caption) in panels.iter().zip(PATH_VIEWS).zip(captions) {
            let mut chart = path_view_chart(panel, &all, view, (caption, 20), text)?;
            let cam = project_path(positions, view.0);
            chart.draw_start(&cam, 5, colour(0))?;
            chart.draw_line(cam, colour(0), 2)?;
            draw_desired_path(&mut chart, project_path(desired, view.0))?;
        }
        legend.draw(column.as_ref(), LEGEND_TOP)
    })
}

/// The desired camera positions of a path view: a cross for a single one (regulation), a
/// thin black line for a path (tracking).
fn draw_desired_path<'a, 'b: 'a>(
    chart: &mut XyChart<'a, 'b>,
    des: Vec<(f64, f64)>,
) -> Result<(), DrawError> {
    if des.len() == 1 {
        return chart.draw_crosses(des, (8, 2));
    }
    chart.draw_series(LineSeries::new(des, BLACK.stroke_width(1)))?;
    Ok(())
}

/// What the standard plot set needs besides the telemetry rows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlotInputs {
    /// Desired feature pixels to mark on the feature-path plot.
    pub desired_features: Vec<[f64; 2]>,
    /// Image (width, height), pixels.
    pub image_size: (u32, u32),
    /// The controlled joints, in the order of `q`; empty without an arm (then no joint
    /// plot is written unless the rows have joints).
    pub joints: Vec<JointInfo>,
    /// How far inside its position limits a joint is held by the twist mapping (its soft
    /// limits), rad (m for prismatic joints).
    pub soft_margin: f64,
    /// Camera positions in the world over the run.
    pub camera_positions: Vec<[f64; 3]>,
    /// Desired camera positions in the world (one for regulation).
    pub desired_positions: Vec<[f64; 3]>,
    /// A picture run's reconstruction errors at the last frame, one per point, mm (empty
    /// for dots).
    pub scene_errors_mm: Vec<f64>,
    /// The tolerances and the time converged, for the error plot.
    pub error_marks: ErrorMarks,
}

/// Write `errors.png`, `depth.png`, `features.png`, `reconstruction.png`,
/// `camera_path.png` and (with joints) `joints.png` into `dir`; returns the files
/// written. The joint plot is drawn taller than `opts` asks when the joints need it
/// ([`joint_plot_height`]).
pub fn write_standard_plots(
    dir: impl AsRef<Path>,
    rows: &[TelemetryRow],
    inputs: &PlotInputs,
    opts: &PlotOptions,
) -> Result<Vec<PathBuf>, ReportError> {
    let dir = dir.as_ref();
    let mut written = Vec::new();
    let p = dir.join("errors.png");
    plot_errors(&p, rows, &inputs.error_marks, opts)?;
    written.push(p);
    let p = dir.join("depth.png");
    plot_depth(&p, rows, opts)?;
    written.push(p);
    let p = dir.join("features.png");
    plot_feature_paths(&p, rows, &inputs.desired_features, inputs.image_size, opts)?;
    written.push(p);
    let p = dir.join("reconstruction.png");
    plot_reconstruction(&p, rows, &inputs.scene_errors_mm, opts)?;
    written.push(p);
    let p = dir.join("camera_path.png");
    plot_camera_path(
        &p,
        &inputs.camera_positions,
        &inputs.desired_positions,
        opts,
    )?;
    written.push(p);
    let dof = rows
        .iter()
        .map(|r| r.q.len())
        .max()
        .unwrap_or(0)
        .max(inputs.joints.len());
    if dof > 0 {
        let p = dir.join("joints.png");
        let tall = PlotOptions {
            height: joint_plot_height(opts.height, dof),
            ..*opts
        };
        plot_joints(&p, rows, &inputs.joints, inputs.soft_margin, &tall)?;
        written.push(p);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::test_support::{decaying_rows, temp_dir};

    fn check_png(path: &Path, w: u32, h: u32) {
        let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert_eq!((img.width(), img.height()), (w, h), "{}", path.display());
        let rgb = img.to_rgb8();
        // Not blank: some pixels are not white.
        let inked = rgb.pixels().filter(|p| p.0 != [255, 255, 255]).count();
        assert!(
            inked > 500,
            "{} is nearly blank ({inked} px)",
            path.display()
        );
    }

    #[test]
    fn standard_plots_are_pngs_of_the_requested_size() {
        let dir = temp_dir("plots");
        let rows = decaying_rows(5.0);
        let inputs = PlotInputs {
            desired_features: vec![
                [240.0, 160.0],
                [400.0, 160.0],
                [240.0, 320.0],
                [400.0, 320.0],
            ],
            image_size: (640, 480),
            joints: vec![
                JointInfo {
                    velocity: 0.5,
                    ..JointInfo::revolute("shoulder_joint", (-1.0, 1.0))
                },
                JointInfo {
                    prismatic: true,
                    ..JointInfo::revolute("slide", (f64::NEG_INFINITY, f64::INFINITY))
                },
            ],
            soft_margin: 0.05,
            error_marks: ErrorMarks {
                translation_tol_mm: Some(1.0),
                rotation_tol_deg: Some(0.1),
                converged_at: Some(5.0),
            },
            camera_positions: (0..100)
                .map(|k| {
                    let d = (-(k as f64) / 20.0).exp();
                    [0.4 - 0.05 * d, 0.11 * d, 0.4 + 0.09 * d]
                })
                .collect(),
            desired_positions: vec![[0.4, 0.0, 0.4]],
            scene_errors_mm: Vec::new(),
        };
        let opts = PlotOptions {
            width: 800,
            height: 600,
            labels: true,
        };
        let files = write_standard_plots(&dir, &rows, &inputs, &opts).unwrap();
        assert_eq!(files.len(), 6);
        for f in &files[..5] {
            check_png(f, 800, 600);
        }
        // Two joints need no more than the height asked for.
        check_png(&files[5], 800, 600);
        // A tracking path (many desired positions) and labels off.
        let opts = PlotOptions {
            width: 640,
            height: 320,
            labels: false,
        };
        let p = dir.join("path.png");
        plot_camera_path(
            &p,
            &inputs.camera_positions,
            &inputs.camera_positions[10..],
            &opts,
        )
        .unwrap();
        check_png(&p, 640, 320);
    }

    #[test]
    fn degenerate_inputs_still_plot_and_bad_paths_are_named() {
        let dir = temp_dir("degenerate");
        let opts = PlotOptions::default();
        // No rows at all, constant and non-finite values: no panic, a valid PNG.
        let marks = ErrorMarks::default();
        plot_errors(dir.join("e.png"), &[], &marks, &opts).unwrap();
        let mut rows = decaying_rows(0.5);
        for r in &mut rows {
            r.z_hat = f64::NAN;
            r.translation_error_mm = 0.0;
        }
        plot_depth(dir.join("d.png"), &rows, &opts).unwrap();
        plot_errors(dir.join("e2.png"), &rows, &marks, &opts).unwrap();
        plot_camera_path(dir.join("c.png"), &[], &[], &opts).unwrap();
        plot_joints(dir.join("j.png"), &[], &[], 0.05, &opts).unwrap();
        for f in ["e.png", "d.png", "e2.png", "c.png", "j.png"] {
            let img = image::open(dir.join(f)).unwrap();
            assert_eq!((img.width(), img.height()), (1000, 700));
        }
        let err = plot_depth(dir.join("nope/d.png"), &rows, &opts).unwrap_err();
        assert!(err.to_string().contains("nope/d.png"), "{err}");
        let err =
            plot_depth(dir.join("z.png"), &rows, &PlotOptions { width: 0, ..opts }).unwrap_err();
        assert!(err.to_string().contains("z.png"), "{err}");
    }

    #[test]
    fn system_font_is_found_when_installed() {
        let dejavu = Path::new(FONT_CANDIDATES[0]);
        if std::env::var_os("HOMOGRAPHY_SERVO_FONT").is_none() && dejavu.is_file() {
            assert_eq!(registered_font().as_deref(), Some(dejavu));
        }
        assert_eq!(font_available(), registered_font().is_some());
    }
}
