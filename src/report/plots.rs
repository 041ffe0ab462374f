//! PNG plots of a run, drawn with plotters into an RGB buffer and saved with `image`.
//!
//! Text needs a TrueType font (plotters' `ab_glyph` backend has none built in). The first
//! call looks for one (`$HOMOGRAPHY_SERVO_FONT`, then common system paths such as DejaVu
//! Sans) and registers it; without one, plots are drawn without any text rather than
//! failing.

use super::telemetry::TelemetryRow;
use super::ReportError;
use plotters::coord::Shift;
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

/// The font family name plots use.
pub(super) const FAMILY: &str = "sans-serif";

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

fn plot_err(path: &Path, e: impl std::fmt::Display) -> ReportError {
    ReportError::Plot {
        path: path.to_path_buf(),
        reason: e.to_string(),
    }
}

/// Draw into an RGB buffer with `draw`, then save it as PNG at `path`.
pub(super) fn render<F>(path: &Path, opts: &PlotOptions, draw: F) -> Result<(), ReportError>
where
    F: FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>, bool) -> Result<(), String>,
{
    if opts.width == 0 || opts.height == 0 {
        return Err(plot_err(path, "plot size must be non-zero"));
    }
    let text = opts.labels && font_available();
    let mut buf = vec![0u8; opts.width as usize * opts.height as usize * 3];
    {
        let root =
            BitMapBackend::with_buffer(&mut buf, (opts.width, opts.height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        draw(&root, text).map_err(|e| plot_err(path, e))?;
        root.present().map_err(|e| plot_err(path, e))?;
    }
    let img = image::RgbImage::from_raw(opts.width, opts.height, buf)
        .ok_or_else(|| plot_err(path, "buffer size mismatch"))?;
    super::save_png_atomic(&image::DynamicImage::ImageRgb8(img), path)
}

pub(super) fn s<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// A non-degenerate range covering the finite values (with 5 % padding).
pub(super) fn span(values: impl IntoIterator<Item = f64>, fallback: Range<f64>) -> Range<f64> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in values {
        if v.is_finite() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() || !hi.is_finite() {
        return fallback;
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.05 * lo.abs().max(1e-3)
    };
    (lo - pad)..(hi + pad)
}

/// A log range covering the positive finite values, padded to whole decades.
pub(super) fn log_span(values: impl IntoIterator<Item = f64>) -> Range<f64> {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for v in values {
        if v.is_finite() && v > 0.0 {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    if !lo.is_finite() {
        return 1e-6..1.0;
    }
    let lo = 10f64.powf(lo.log10().floor());
    let mut hi = 10f64.powf(hi.log10().ceil());
    if hi <= lo {
        hi = lo * 10.0;
    }
    lo..hi
}

pub(super) fn time_span(rows: &[TelemetryRow]) -> Range<f64> {
    let r = span(rows.iter().map(|r| r.t), 0.0..1.0);
    let start = rows
        .first()
        .map_or(0.0, |r| if r.t.is_finite() { r.t } else { 0.0 });
    start
        .min(r.start)
        .max(if start >= 0.0 { 0.0 } else { start })..r.end
}

fn norm(v: &[f64]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// A chart of the image plane of a `w` × `h` camera (pixel centres at integers, v growing
/// downwards as in the image), with its mesh drawn: the feature-path plots share it.
pub(super) fn image_plane_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    caption: &str,
    (w, h): (f64, f64),
    text: bool,
) -> Result<
    ChartContext<
        'a,
        BitMapBackend<'b>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    String,
> {
    let mut b = ChartBuilder::on(root);
    b.margin(15);
    if text {
        b.caption(caption, (FAMILY, 22))
            .x_label_area_size(40)
            .y_label_area_size(60);
    }
    let mut chart = b
        .build_cartesian_2d(-0.5..w - 0.5, h - 0.5..-0.5)
        .map_err(s)?;
    let mut mesh = chart.configure_mesh();
    if text {
        mesh.x_desc("u [px]").y_desc("v [px]");
    } else {
        mesh.x_label_formatter(&|_| String::new())
            .y_label_formatter(&|_| String::new());
    }
    mesh.draw().map_err(s)?;
    Ok(chart)
}

/// The legend box, in the style every plot uses.
pub(super) fn draw_legend<'a, DB, CT>(
    chart: &mut ChartContext<'a, DB, CT>,
    font: u32,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FAMILY, font))
        .draw()
        .map_err(s)
}

/// A line series of `colour`, with a legend entry when `label` is given.
pub(super) fn draw_line<'a, DB, X, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    pts: Vec<(f64, f64)>,
    colour: RGBColor,
    width: u32,
    label: Option<&str>,
) -> Result<(), String>
where
    DB: DrawingBackend + 'a,
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let drawn = chart
        .draw_series(LineSeries::new(pts, colour.stroke_width(width)))
        .map_err(s)?;
    if let Some(name) = label {
        drawn.label(name).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
        });
    }
    Ok(())
}

pub(super) fn colour(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
    ];
    C[i % C.len()]
}

/// Error norms against time on a log scale: ground-truth translation (mm) and rotation (°)
/// errors, ‖e_v‖ and ‖e_ω‖ (rad). Non-positive values are left out (log scale).
pub fn plot_errors(
    path: impl AsRef<Path>,
    rows: &[TelemetryRow],
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let path = path.as_ref();
    let series: Vec<(&str, Vec<(f64, f64)>)> = vec![
        (
            "translation error [mm]",
            rows.iter().map(|r| (r.t, r.translation_error_mm)).collect(),
        ),
        (
            "rotation error [deg]",
            rows.iter().map(|r| (r.t, r.rotation_error_deg)).collect(),
        ),
        ("|e_v|", rows.iter().map(|r| (r.t, norm(&r.e_v))).collect()),
        (
            "|e_w| [rad]",
            rows.iter().map(|r| (r.t, norm(&r.e_omega))).collect(),
        ),
        (
            "image error [px]",
            rows.iter().map(|r| (r.t, r.image_error_px)).collect(),
        ),
    ];
    let y = log_span(series.iter().flat_map(|(_, p)| p.iter().map(|q| q.1)));
    let x = time_span(rows);
    render(path, opts, |root, text| {
        let mut b = ChartBuilder::on(root);
        b.margin(15);
        if text {
            b.caption("errors", (FAMILY, 22))
                .x_label_area_size(40)
                .y_label_area_size(70);
        }
        let mut chart = b
            .build_cartesian_2d(x.clone(), y.clone().log_scale())
            .map_err(s)?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc("t [s]")
                .y_label_formatter(&|v| format!("{v:.0e}"));
        } else {
            mesh.x_label_formatter(&|_| String::new())
                .y_label_formatter(&|_| String::new());
        }
        mesh.draw().map_err(s)?;
        for (i, (name, pts)) in series.iter().enumerate() {
            let c = colour(i);
            let pts: Vec<(f64, f64)> = pts
                .iter()
                .copied()
                .filter(|(t, v)| t.is_finite() && v.is_finite() && *v > 0.0)
                .collect();
            draw_line(&mut chart, pts, c, 2, text.then_some(*name))?;
        }
        if text {
            draw_legend(&mut chart, 16)?;
        }
        Ok(())
    })
}

/// Scene reconstruction, the paper's point. Left: every reconstructed feature's error
/// ‖m̄_i*(estimate) − m̄_i*‖ over time (mm, log scale). Right: the camera path in F*
/// recovered from the estimate (−Rᵀ x_f, x_f scaled by the identified depth) against the
/// true path, seen from above (x right, z forward).
pub fn plot_reconstruction(
    path: impl AsRef<Path>,
    rows: &[TelemetryRow],
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let path = path.as_ref();
    let n = rows
        .iter()
        .map(|r| r.reconstruction_error_mm.len())
        .max()
        .unwrap_or(0);
    let errors: Vec<Vec<(f64, f64)>> = (0..n)
        .map(|i| {
            rows.iter()
                .filter_map(|r| r.reconstruction_error_mm.get(i).map(|e| (r.t, *e)))
                .filter(|(t, e)| t.is_finite() && e.is_finite() && *e > 0.0)
                .collect()
        })
        .collect();
    let xz = |p: &[f64; 3]| (p[0], p[2]);
    let truth: Vec<(f64, f64)> = rows.iter().map(|r| xz(&r.camera_in_reference)).collect();
    let est: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| xz(&r.camera_in_reference_estimate))
        .filter(|(x, z)| x.is_finite() && z.is_finite())
        .collect();
    let y_err = log_span(errors.iter().flatten().map(|p| p.1));
    let t = time_span(rows);
    let px = span(truth.iter().chain(&est).map(|p| p.0), -0.1..0.1);
    let pz = span(truth.iter().chain(&est).map(|p| p.1), -0.1..0.1);
    render(path, opts, |root, text| {
        let (left, right) = root.split_horizontally(opts.width / 2);
        let mut b = ChartBuilder::on(&left);
        b.margin(15);
        if text {
            b.caption("reconstruction error per feature [mm]", (FAMILY, 18))
                .x_label_area_size(40)
                .y_label_area_size(70);
        }
        let mut chart = b
            .build_cartesian_2d(t.clone(), y_err.clone().log_scale())
            .map_err(s)?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc("t [s]")
                .y_label_formatter(&|v| format!("{v:.0e}"));
        }
        mesh.draw().map_err(s)?;
        for (i, pts) in errors.iter().enumerate() {
            let label = format!("feature {i}");
            draw_line(
                &mut chart,
                pts.clone(),
                colour(i),
                2,
                text.then_some(label.as_str()),
            )?;
        }
        if text && n > 0 {
            draw_legend(&mut chart, 14)?;
        }
        let mut b = ChartBuilder::on(&right);
        b.margin(15);
        if text {
            b.caption("camera path in F* (top view)", (FAMILY, 18))
                .x_label_area_size(40)
                .y_label_area_size(70);
        }
        let mut chart = b.build_cartesian_2d(px.clone(), pz.clone()).map_err(s)?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc("x [m]").y_desc("z [m]");
        }
        mesh.draw().map_err(s)?;
        draw_line(
            &mut chart,
            truth.clone(),
            RGBColor(120, 120, 120),
            4,
            text.then_some("true"),
        )?;
        draw_line(
            &mut chart,
            est.clone(),
            colour(1),
            2,
            text.then_some("from the estimate"),
        )?;
        if text {
            draw_legend(&mut chart, 14)?;
        }
        Ok(())
    })
}

/// The depth estimate ẑ₁* against the true z₁* over time.
pub fn plot_depth(
    path: impl AsRef<Path>,
    rows: &[TelemetryRow],
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let path = path.as_ref();
    let est: Vec<(f64, f64)> = rows.iter().map(|r| (r.t, r.z_hat)).collect();
    let truth: Vec<(f64, f64)> = rows.iter().map(|r| (r.t, r.depth_true)).collect();
    let y = span(
        est.iter().chain(truth.iter()).map(|p| p.1).chain([0.0]),
        0.0..1.0,
    );
    let x = time_span(rows);
    render(path, opts, |root, text| {
        let mut b = ChartBuilder::on(root);
        b.margin(15);
        if text {
            b.caption("depth z1*: estimate and truth", (FAMILY, 22))
                .x_label_area_size(40)
                .y_label_area_size(70);
        }
        let mut chart = b.build_cartesian_2d(x.clone(), y.clone()).map_err(s)?;
        let mut mesh = chart.configure_mesh();
        if text {
            mesh.x_desc("t [s]").y_desc("depth [m]");
        } else {
            mesh.x_label_formatter(&|_| String::new())
                .y_label_formatter(&|_| String::new());
        }
        mesh.draw().map_err(s)?;
        // Truth first, thin, so the estimate stays visible once it has converged onto it.
        for (i, (name, pts, width)) in [("truth", &truth, 1), ("estimate", &est, 2)]
            .into_iter()
            .enumerate()
        {
            let c = colour(1 - i);
            let pts: Vec<(f64, f64)> = pts
                .iter()
                .copied()
                .filter(|(t, v)| t.is_finite() && v.is_finite())
                .collect();
            draw_line(&mut chart, pts, c, width, text.then_some(name))?;
        }
        if text {
            draw_legend(&mut chart, 16)?;
        }
        Ok(())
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
    let path = path.as_ref();
    let (w, h) = (image_size.0.max(1) as f64, image_size.1.max(1) as f64);
    let n = rows.iter().map(|r| r.features.len()).max().unwrap_or(0);
    render(path, opts, |root, text| {
        let mut chart = image_plane_chart(root, "feature paths (image plane)", (w, h), text)?;
        for i in 0..n {
            let c = colour(i);
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter_map(|r| r.features.get(i).copied().flatten())
                .filter(|p| p[0].is_finite() && p[1].is_finite())
                .map(|p| (p[0], p[1]))
                .collect();
            if let Some(&start) = pts.first() {
                chart
                    .draw_series(std::iter::once(Circle::new(start, 4, c.filled())))
                    .map_err(s)?;
            }
            let drawn = chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(s)?;
            if text {
                drawn.label(format!("feature {i}")).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
            }
        }
        let marks: Vec<(f64, f64)> = desired
            .iter()
            .filter(|p| p[0].is_finite() && p[1].is_finite())
            .map(|p| (p[0], p[1]))
            .collect();
        let drawn = chart
            .draw_series(
                marks
                    .into_iter()
                    .map(|p| Cross::new(p, 8, BLACK.stroke_width(2))),
            )
            .map_err(s)?;
        if text {
            drawn
                .label("desired")
                .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
            draw_legend(&mut chart, 16)?;
        }
        Ok(())
    })
}

/// Joint positions against time, one panel per joint titled with the joint's name (the
/// URDF name and its index in `q`; the index alone where `names` has none), with the position limits drawn as
/// dashed-red horizontal lines (infinite limits are not drawn). `limits` and `names` may
/// be empty or shorter than the number of joints.
pub fn plot_joints(
    path: impl AsRef<Path>,
    rows: &[TelemetryRow],
    limits: &[(f64, f64)],
    names: &[String],
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let path = path.as_ref();
    let dof = rows
        .iter()
        .map(|r| r.q.len())
        .max()
        .unwrap_or(0)
        .max(limits.len());
    let x = time_span(rows);
    render(path, opts, |root, text| {
        if dof == 0 {
            return Ok(());
        }
        let panels = root.split_evenly((dof, 1));
        for (j, panel) in panels.iter().enumerate() {
            let q: Vec<(f64, f64)> = rows
                .iter()
                .filter_map(|r| r.q.get(j).map(|q| (r.t, *q)))
                .filter(|(t, q)| t.is_finite() && q.is_finite())
                .collect();
            let lim = limits.get(j).copied();
            let lim_vals = lim
                .map(|(lo, hi)| vec![lo, hi])
                .unwrap_or_default()
                .into_iter()
                .filter(|v| v.is_finite());
            let y = span(q.iter().map(|p| p.1).chain(lim_vals), -1.0..1.0);
            let mut b = ChartBuilder::on(panel);
            b.margin(5);
            if text {
                let name = names
                    .get(j)
                    .map_or_else(|| format!("q{j}"), |n| format!("{n} (q{j})"));
                b.caption(name, (FAMILY, 13))
                    .x_label_area_size(20)
                    .y_label_area_size(60);
            }
            let mut chart = b.build_cartesian_2d(x.clone(), y).map_err(s)?;
            let mut mesh = chart.configure_mesh();
            if text {
                mesh.x_labels(5).y_labels(3);
            } else {
                mesh.x_label_formatter(&|_| String::new())
                    .y_label_formatter(&|_| String::new());
            }
            mesh.draw().map_err(s)?;
            draw_line(&mut chart, q, colour(0), 2, None)?;
            if let Some((lo, hi)) = lim {
                for v in [lo, hi].into_iter().filter(|v| v.is_finite()) {
                    chart
                        .draw_series(DashedLineSeries::new(
                            vec![(x.start, v), (x.end, v)],
                            6,
                            4,
                            RED.stroke_width(1),
                        ))
                        .map_err(s)?;
                }
            }
        }
        Ok(())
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
    let path = path.as_ref();
    let all = || {
        positions
            .iter()
            .chain(desired.iter())
            .filter(|p| p.iter().all(|v| v.is_finite()))
    };
    render(path, opts, |root, text| {
        let panels = root.split_evenly((1, 2));
        for (k, (panel, (axis, name))) in panels
            .iter()
            .zip([(1usize, "y"), (2usize, "z")])
            .enumerate()
        {
            // Equal scales on both axes: a square range of the larger extent.
            let xr = span(all().map(|p| p[0]), -0.5..0.5);
            let yr = span(all().map(|p| p[axis]), -0.5..0.5);
            let half = 0.5 * (xr.end - xr.start).max(yr.end - yr.start);
            let (cx, cy) = (0.5 * (xr.start + xr.end), 0.5 * (yr.start + yr.end));
            let mut b = ChartBuilder::on(panel);
            b.margin(15);
            if text {
                b.caption(
                    if k == 0 {
                        "camera path: top (x-y)"
                    } else {
                        "camera path: side (x-z)"
                    },
                    (FAMILY, 20),
                )
                .x_label_area_size(40)
                .y_label_area_size(60);
            }
            let mut chart = b
                .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)
                .map_err(s)?;
            let mut mesh = chart.configure_mesh();
            if text {
                mesh.x_desc("x [m]").y_desc(format!("{name} [m]"));
            } else {
                mesh.x_label_formatter(&|_| String::new())
                    .y_label_formatter(&|_| String::new());
            }
            mesh.draw().map_err(s)?;
            let proj = |ps: &[[f64; 3]]| -> Vec<(f64, f64)> {
                ps.iter()
                    .filter(|p| p.iter().all(|v| v.is_finite()))
                    .map(|p| (p[0], p[axis]))
                    .collect()
            };
            let cam = proj(positions);
            let des = proj(desired);
            if let Some(&start) = cam.first() {
                chart
                    .draw_series(std::iter::once(Circle::new(start, 5, colour(0).filled())))
                    .map_err(s)?;
            }
            let drawn = chart
                .draw_series(LineSeries::new(cam, colour(0).stroke_width(2)))
                .map_err(s)?;
            if text {
                drawn.label("camera").legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour(0).stroke_width(2))
                });
            }
            if des.len() == 1 {
                let drawn = chart
                    .draw_series(des.iter().map(|p| Cross::new(*p, 8, BLACK.stroke_width(2))))
                    .map_err(s)?;
                if text {
                    drawn
                        .label("desired")
                        .legend(|(x, y)| Cross::new((x + 10, y), 6, BLACK.stroke_width(2)));
                }
            } else {
                let drawn = chart
                    .draw_series(LineSeries::new(des, BLACK.stroke_width(1)))
                    .map_err(s)?;
                if text {
                    drawn.label("desired").legend(|(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1))
                    });
                }
            }
            if text {
                draw_legend(&mut chart, 14)?;
            }
        }
        Ok(())
    })
}

/// What the standard plot set needs besides the telemetry rows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PlotInputs {
    /// Desired feature pixels to mark on the feature-path plot.
    pub desired_features: Vec<[f64; 2]>,
    /// Image (width, height), pixels.
    pub image_size: (u32, u32),
    /// Joint position limits; empty without an arm (then no joint plot is written).
    pub joint_limits: Vec<(f64, f64)>,
    /// Joint names (URDF), in the order of `q`: the joint plot's legends.
    pub joint_names: Vec<String>,
    /// Camera positions in the world over the run.
    pub camera_positions: Vec<[f64; 3]>,
    /// Desired camera positions in the world (one for regulation).
    pub desired_positions: Vec<[f64; 3]>,
}

/// Write `errors.png`, `depth.png`, `features.png`, `reconstruction.png`,
/// `camera_path.png` and (with joints)
/// `joints.png` into `dir`; returns the files written.
pub fn write_standard_plots(
    dir: impl AsRef<Path>,
    rows: &[TelemetryRow],
    inputs: &PlotInputs,
    opts: &PlotOptions,
) -> Result<Vec<PathBuf>, ReportError> {
    let dir = dir.as_ref();
    let mut written = Vec::new();
    let p = dir.join("errors.png");
    plot_errors(&p, rows, opts)?;
    written.push(p);
    let p = dir.join("depth.png");
    plot_depth(&p, rows, opts)?;
    written.push(p);
    let p = dir.join("features.png");
    plot_feature_paths(&p, rows, &inputs.desired_features, inputs.image_size, opts)?;
    written.push(p);
    let p = dir.join("reconstruction.png");
    plot_reconstruction(&p, rows, opts)?;
    written.push(p);
    let p = dir.join("camera_path.png");
    plot_camera_path(
        &p,
        &inputs.camera_positions,
        &inputs.desired_positions,
        opts,
    )?;
    written.push(p);
    let has_joints = rows.iter().any(|r| !r.q.is_empty()) || !inputs.joint_limits.is_empty();
    if has_joints {
        let p = dir.join("joints.png");
        plot_joints(&p, rows, &inputs.joint_limits, &inputs.joint_names, opts)?;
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
            joint_limits: vec![(-1.0, 1.0), (f64::NEG_INFINITY, f64::INFINITY)],
            joint_names: vec!["shoulder_joint".into(), "elbow_joint".into()],
            camera_positions: (0..100)
                .map(|k| {
                    let d = (-(k as f64) / 20.0).exp();
                    [0.4 - 0.05 * d, 0.11 * d, 0.4 + 0.09 * d]
                })
                .collect(),
            desired_positions: vec![[0.4, 0.0, 0.4]],
        };
        let opts = PlotOptions {
            width: 800,
            height: 600,
            labels: true,
        };
        let files = write_standard_plots(&dir, &rows, &inputs, &opts).unwrap();
        assert_eq!(files.len(), 6);
        for f in &files {
            check_png(f, 800, 600);
        }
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
        plot_errors(dir.join("e.png"), &[], &opts).unwrap();
        let mut rows = decaying_rows(0.5);
        for r in &mut rows {
            r.z_hat = f64::NAN;
            r.translation_error_mm = 0.0;
        }
        plot_depth(dir.join("d.png"), &rows, &opts).unwrap();
        plot_errors(dir.join("e2.png"), &rows, &opts).unwrap();
        plot_camera_path(dir.join("c.png"), &[], &[], &opts).unwrap();
        plot_joints(dir.join("j.png"), &[], &[], &[], &opts).unwrap();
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
