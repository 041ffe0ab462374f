//! The comparison of control laws on one scenario: `comparison.csv`, `comparison.md` (one
//! row per law) and plots overlaying the laws, one colour per law.

use super::chart::{
    colour, feature_path, framed_chart, image_plane_chart, log_points, log_span, path_view_chart,
    project_path, render, Frame, Legend, Series, Swatch, Ticks, PATH_VIEWS,
};
use super::telemetry::TelemetryRow;
use super::{write_atomic, PlotOptions, ReportError};
use plotters::prelude::*;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One law's line of the comparison. Absent values (never reached, not computable, not
/// applicable) are empty cells.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ComparisonRow {
    /// The law's name.
    pub law: String,
    /// Whether the run met the convergence criteria.
    pub converged: bool,
    /// Why the run ended (`pipeline-failed` when it could not run).
    pub stop_reason: String,
    /// Time after which the translation error stays below 1 mm, s.
    pub time_to_1mm_s: Option<f64>,
    /// Time after which the rotation error stays below 0.1°, s.
    pub time_to_0_1deg_s: Option<f64>,
    /// Translation error at the last frame, mm.
    pub final_translation_error_mm: Option<f64>,
    /// Rotation error at the last frame, degrees.
    pub final_rotation_error_deg: Option<f64>,
    /// Largest distance of a feature from its desired pixel at the last frame (regulation).
    pub final_image_error_px: Option<f64>,
    /// Length of the camera path, m.
    pub camera_path_length_m: Option<f64>,
    /// Distance from the start to the (final) desired camera position, m.
    pub straight_line_m: Option<f64>,
    /// Largest realised linear camera speed, m/s.
    pub max_speed_m_s: Option<f64>,
    /// Largest realised angular camera speed, rad/s.
    pub max_angular_speed_rad_s: Option<f64>,
    /// Closest any feature came to the image border, px.
    pub min_feature_margin_px: Option<f64>,
    /// |ẑ₁* − z₁*| / z₁* at the end, for laws that estimate the depth.
    pub depth_relative_error: Option<f64>,
    /// The stop message, or the error of a run that failed.
    pub message: String,
}

/// The CSV columns, in order.
pub const COMPARISON_COLUMNS: [&str; 15] = [
    "law",
    "converged",
    "stop_reason",
    "time_to_1mm_s",
    "time_to_0_1deg_s",
    "final_translation_error_mm",
    "final_rotation_error_deg",
    "final_image_error_px",
    "camera_path_length_m",
    "straight_line_m",
    "max_speed_m_s",
    "max_angular_speed_rad_s",
    "min_feature_margin_px",
    "depth_relative_error",
    "message",
];

/// Write the rows as CSV with a header line (atomically: a partial file, then renamed).
pub fn write_comparison_csv(path: &Path, rows: &[ComparisonRow]) -> Result<(), ReportError> {
    let csv_err = |e: csv::Error| ReportError::Csv {
        path: path.to_path_buf(),
        source: e,
    };
    let mut w = csv::Writer::from_writer(Vec::new());
    if rows.is_empty() {
        w.write_record(COMPARISON_COLUMNS).map_err(csv_err)?;
    }
    for r in rows {
        w.serialize(r).map_err(csv_err)?;
    }
    let bytes = w.into_inner().map_err(|e| csv_err(e.into_error().into()))?;
    write_atomic(path, &bytes)
}

fn cell(v: Option<f64>) -> String {
    match v {
        None => String::new(),
        Some(x) if x != 0.0 && x.abs() < 1e-3 => format!("{x:.2e}"),
        Some(x) if x.abs() >= 100.0 => format!("{x:.1}"),
        Some(x) => format!("{x:.4}"),
    }
}

/// The rows as a Markdown table (numbers rounded for reading; the CSV keeps them whole).
pub fn comparison_markdown(rows: &[ComparisonRow]) -> String {
    let mut out = format!("| {} |\n", COMPARISON_COLUMNS.join(" | "));
    out.push_str(&format!("|{}\n", "---|".repeat(COMPARISON_COLUMNS.len())));
    for r in rows {
        let nums = [
            r.time_to_1mm_s,
            r.time_to_0_1deg_s,
            r.final_translation_error_mm,
            r.final_rotation_error_deg,
            r.final_image_error_px,
            r.camera_path_length_m,
            r.straight_line_m,
            r.max_speed_m_s,
            r.max_angular_speed_rad_s,
            r.min_feature_margin_px,
            r.depth_relative_error,
        ];
        let mut cells = vec![
            r.law.clone(),
            r.converged.to_string(),
            r.stop_reason.clone(),
        ];
        cells.extend(nums.into_iter().map(cell));
        cells.push(r.message.replace('|', "\\|"));
        out.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    out
}

/// Write [`comparison_markdown`] to `path` (atomically).
pub fn write_comparison_markdown(path: &Path, rows: &[ComparisonRow]) -> Result<(), ReportError> {
    write_atomic(path, comparison_markdown(rows).as_bytes())
}

/// One law's run as the overlaid plots draw it.
#[derive(Debug, Clone, Copy)]
pub struct LawTrace<'a> {
    /// The law's name (legend).
    pub law: &'a str,
    /// Its telemetry.
    pub rows: &'a [TelemetryRow],
    /// Its camera positions in the world, one per row.
    pub camera_positions: &'a [[f64; 3]],
}

/// A number read off a telemetry row.
type RowValue = fn(&TelemetryRow) -> f64;

/// One entry per law, in its colour, and `extra` after them.
fn law_legend(traces: &[LawTrace<'_>], extra: &[(&str, Swatch)]) -> Legend {
    let mut legend = Legend::new(14);
    for (i, tr) in traces.iter().enumerate() {
        legend.add(tr.law, Swatch::Line(colour(i), 2));
    }
    for (name, swatch) in extra {
        legend.add(*name, *swatch);
    }
    legend
}

/// Ground-truth translation (mm) and rotation (°) errors of every law against time, log
/// scale, one panel each.
pub fn plot_law_errors(
    path: &Path,
    traces: &[LawTrace<'_>],
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let panels: [(&str, &str, RowValue); 2] = [
        ("translation error", "error [mm]", |r| {
            r.translation_error_mm
        }),
        ("rotation error", "error [deg]", |r| r.rotation_error_deg),
    ];
    let t_end = traces
        .iter()
        .flat_map(|t| t.rows.iter().map(|r| r.t))
        .filter(|t| t.is_finite())
        .fold(1e-3, f64::max);
    let legend = law_legend(traces, &[]);
    render(path, opts, |root, text| {
        let (plots, column) = legend.split(root, text);
        for (area, (name, unit, value)) in plots.split_evenly((2, 1)).iter().zip(panels) {
            let y = log_span(traces.iter().flat_map(|t| t.rows.iter().map(value)));
            let frame = Frame {
                caption: (name, 18),
                margin: 10,
                label_areas: (40, 70),
                desc: (Some("t [s]"), Some(unit)),
                y_ticks: Ticks::Exponent,
                ..Frame::default()
            };
            let mut chart = framed_chart(area, &frame, text, 0.0..t_end, y.log_scale())?;
            for (i, tr) in traces.iter().enumerate() {
                let pts = log_points(tr.rows.iter().map(|r| (r.t, value(r))));
                chart.draw_line(pts, colour(i), 2)?;
            }
        }
        legend.draw(column.as_ref(), 40)
    })
}

/// Every law's camera path, top (x–y) and side (x–z) views on equal scales, the start and
/// the desired positions marked.
pub fn plot_law_camera_paths(
    path: &Path,
    traces: &[LawTrace<'_>],
    desired: &[[f64; 3]],
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let all: Vec<[f64; 3]> = traces
        .iter()
        .flat_map(|t| t.camera_positions.iter())
        .chain(desired)
        .copied()
        .collect();
    let captions = ["camera paths: x-y", "camera paths: x-z"];
    let legend = law_legend(
        traces,
        &[("start", Swatch::Dot(BLACK)), ("desired", Swatch::Cross)],
    );
    render(path, opts, |root, text| {
        let (area, column) = legend.split(root, text);
        let panels = area.split_evenly((1, 2));
        for ((panel, view), caption) in panels.iter().zip(PATH_VIEWS).zip(captions) {
            let mut chart = path_view_chart(panel, &all, view, (caption, 18), text)?;
            for (i, tr) in traces.iter().enumerate() {
                let pts = project_path(tr.camera_positions, view.0);
                chart.draw_start(&pts, 4, colour(i))?;
                chart.draw_line(pts, colour(i), 2)?;
            }
            chart.draw_crosses(project_path(desired, view.0), (6, 1))?;
        }
        legend.draw(column.as_ref(), 45)
    })
}

/// Every law's feature trajectories in the image plane (v down), one colour per law, the
/// desired pixels marked by crosses.
pub fn plot_law_features(
    path: &Path,
    traces: &[LawTrace<'_>],
    desired: &[[f64; 2]],
    image_size: (u32, u32),
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let (w, h) = (image_size.0.max(1) as f64, image_size.1.max(1) as f64);
    let legend = law_legend(traces, &[("desired", Swatch::Cross)]);
    render(path, opts, |root, text| {
        let (area, column) = legend.split(root, text);
        let mut chart =
            image_plane_chart(&area, "feature trajectories (image plane)", (w, h), text)?;
        for (i, tr) in traces.iter().enumerate() {
            let n = tr.rows.iter().map(|r| r.features.len()).max().unwrap_or(0);
            for f in 0..n {
                chart.draw_line(feature_path(tr.rows, f), colour(i), 2)?;
            }
        }
        let marks = desired
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(|p| (p[0], p[1]));
        chart.draw_crosses(marks, (8, 2))?;
        legend.draw(column.as_ref(), 45)
    })
}

/// What the overlaid plots share besides the traces.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ComparisonPlotInputs {
    /// Desired camera positions in the world.
    pub desired_positions: Vec<[f64; 3]>,
    /// Desired feature pixels.
    pub desired_features: Vec<[f64; 2]>,
    /// Image (width, height), pixels.
    pub image_size: (u32, u32),
}

/// Write `errors.png`, `camera_paths.png` and `features.png` into `dir`.
pub fn write_comparison_plots(
    dir: &Path,
    traces: &[LawTrace<'_>],
    inputs: &ComparisonPlotInputs,
    opts: &PlotOptions,
) -> Result<Vec<PathBuf>, ReportError> {
    let errors = dir.join("errors.png");
    plot_law_errors(&errors, traces, opts)?;
    let paths = dir.join("camera_paths.png");
    plot_law_camera_paths(&paths, traces, &inputs.desired_positions, opts)?;
    let features = dir.join("features.png");
    plot_law_features(
        &features,
        traces,
        &inputs.desired_features,
        inputs.image_size,
        opts,
    )?;
    Ok(vec![errors, paths, features])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::test_support::{decaying_rows, temp_dir};

    fn row(law: &str, t1: Option<f64>, message: &str) -> ComparisonRow {
        ComparisonRow {
            law: law.into(),
            converged: t1.is_some(),
            stop_reason: "duration-elapsed".into(),
            time_to_1mm_s: t1,
            time_to_0_1deg_s: None,
            final_translation_error_mm: Some(0.004),
            final_rotation_error_deg: Some(1e-5),
            final_image_error_px: None,
            camera_path_length_m: Some(0.2),
            straight_line_m: Some(0.15),
            max_speed_m_s: Some(0.1),
            max_angular_speed_rad_s: Some(0.4),
            min_feature_margin_px: Some(120.0),
            depth_relative_error: None,
            message: message.into(),
        }
    }

    #[test]
    fn csv_has_the_columns_and_empty_cells_for_absent_values() {
        let dir = temp_dir("cmp");
        let p = dir.join("comparison.csv");
        let rows = [
            row("paper", Some(3.2), "duration elapsed"),
            row("ibvs", None, "failed: \"quoted\", with comma"),
        ];
        write_comparison_csv(&p, &rows).unwrap();
        let mut r = csv::Reader::from_path(&p).unwrap();
        let header: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(header, COMPARISON_COLUMNS);
        let recs: Vec<csv::StringRecord> = r.records().map(|x| x.unwrap()).collect();
        assert_eq!(recs.len(), 2);
        assert_eq!(&recs[0][3], "3.2");
        assert_eq!(&recs[1][3], "");
        assert_eq!(&recs[1][14], "failed: \"quoted\", with comma");
        let md = comparison_markdown(&rows);
        assert_eq!(md.lines().count(), 4);
        assert!(
            md.lines().nth(2).unwrap().starts_with("| paper | true |"),
            "{md}"
        );
        let err = write_comparison_csv(&dir.join("missing/c.csv"), &rows).unwrap_err();
        assert!(err.to_string().contains("missing/c.csv"), "{err}");
    }

    #[test]
    fn overlaid_plots_are_written() {
        let dir = temp_dir("cmp-plots");
        let a = decaying_rows(3.0);
        let mut b = decaying_rows(3.0);
        for r in &mut b {
            r.translation_error_mm *= 2.0;
        }
        let pa: Vec<[f64; 3]> = (0..a.len()).map(|k| [0.4, 0.001 * k as f64, 0.4]).collect();
        let pb: Vec<[f64; 3]> = (0..b.len())
            .map(|k| [0.4 + 0.001 * k as f64, 0.0, 0.4])
            .collect();
        let traces = [
            LawTrace {
                law: "a",
                rows: &a,
                camera_positions: &pa,
            },
            LawTrace {
                law: "b",
                rows: &b,
                camera_positions: &pb,
            },
        ];
        let inputs = ComparisonPlotInputs {
            desired_positions: vec![[0.4, 0.0, 0.4]],
            desired_features: vec![[240.0, 160.0]],
            image_size: (640, 480),
        };
        let opts = PlotOptions {
            width: 640,
            height: 480,
            labels: true,
        };
        let files = write_comparison_plots(&dir, &traces, &inputs, &opts).unwrap();
        assert_eq!(files.len(), 3);
        for f in files {
            let img = image::open(&f).unwrap().to_rgb8();
            assert_eq!(img.dimensions(), (640, 480));
            let inked = img.pixels().filter(|p| p.0 != [255, 255, 255]).count();
            assert!(inked > 500, "{} is nearly blank", f.display());
        }
    }
}
