//! The drawing every plot shares: an RGB buffer saved as PNG ([`render`]), a chart framed
//! the same way everywhere ([`Frame`], [`framed_chart`]), its series ([`Series`]) and
//! legend beside the chart ([`Legend`]), the axis ranges ([`span`], [`log_span`], [`time_span`],
//! [`square_span`]) and the camera-path views ([`path_view_chart`]).
//!
//! Captions, label areas and axis descriptions are drawn only when there is text (labels
//! asked for and a font found): without text a chart has no label areas, so nothing of
//! its axes but the mesh is drawn.

use super::plots::font_available;
use super::telemetry::TelemetryRow;
use super::{PlotOptions, ReportError};
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::drawing::DrawingAreaErrorKind;
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;

/// The font family name plots use.
pub(crate) const FAMILY: &str = "sans-serif";

/// A plotters error while drawing into the bitmap of a plot.
pub type DrawError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// The drawing area of a plot (or of one of its panels).
pub(crate) type Area<'b> = DrawingArea<BitMapBackend<'b>, Shift>;

/// A chart on the bitmap of a plot with x and y coordinates `X`, `Y`.
pub(crate) type Chart<'a, 'b, X, Y> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<X, Y>>;

/// A chart with linear f64 axes.
pub(crate) type XyChart<'a, 'b> = Chart<'a, 'b, RangedCoordf64, RangedCoordf64>;

/// Draw into an RGB buffer of `opts`' size with `draw` (told whether text can be drawn),
/// then save it as PNG at `path` (atomically).
pub(crate) fn render<F>(path: &Path, opts: &PlotOptions, draw: F) -> Result<(), ReportError>
where
    F: FnOnce(&Area<'_>, bool) -> Result<(), DrawError>,
{
    let size_err = || ReportError::PlotSize {
        path: path.to_path_buf(),
        width: opts.width,
        height: opts.height,
    };
    let bytes = (opts.width as usize)
        .checked_mul(opts.height as usize)
        .and_then(|n| n.checked_mul(3))
        .filter(|&n| n > 0)
        .ok_or_else(size_err)?;
    let text = opts.labels && font_available();
    let mut buf = vec![0u8; bytes];
    {
        let draw_err = |source| ReportError::Draw {
            path: path.to_path_buf(),
            source,
        };
        let root =
            BitMapBackend::with_buffer(&mut buf, (opts.width, opts.height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        draw(&root, text).map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    let img = image::RgbImage::from_raw(opts.width, opts.height, buf).ok_or_else(size_err)?;
    super::save_png_atomic(&image::DynamicImage::ImageRgb8(img), path)
}

/// How the y tick labels are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(crate) enum Ticks {
    /// plotters' default.
    #[default]
    Plain,
    /// One significant digit and an exponent (`1e-3`), for log scales.
    Exponent,
}

/// How a chart is framed: caption, margin, label areas, axis descriptions and ticks. All
/// but the margin only count when there is text.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame<'c> {
    /// The caption and its font size.
    pub caption: (&'c str, u32),
    /// Space around the chart, px.
    pub margin: u32,
    /// Height of the x label area (below) and width of the y label area (left), px.
    pub label_areas: (u32, u32),
    /// Descriptions of the x and y axes.
    pub desc: (Option<&'c str>, Option<&'c str>),
    /// How the y ticks are written.
    pub y_ticks: Ticks,
    /// Numbers of x and y ticks, where not plotters' default.
    pub tick_counts: Option<(usize, usize)>,
}

impl Default for Frame<'_> {
    fn default() -> Self {
        Frame {
            caption: ("", 22),
            margin: 15,
            label_areas: (40, 70),
            desc: (None, None),
            y_ticks: Ticks::Plain,
            tick_counts: None,
        }
    }
}

/// A chart on `area` over `x` × `y`, framed by `frame`, with its mesh drawn.
pub(crate) fn framed_chart<'a, 'b, X, Y>(
    area: &'a Area<'b>,
    frame: &Frame<'_>,
    text: bool,
    x: X,
    y: Y,
) -> Result<Chart<'a, 'b, X::CoordDescType, Y::CoordDescType>, DrawError>
where
    X: AsRangedCoord<Value = f64>,
    Y: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
    Y::CoordDescType: ValueFormatter<f64>,
{
    let mut b = ChartBuilder::on(area);
    b.margin(frame.margin);
    if text {
        b.caption(frame.caption.0, (FAMILY, frame.caption.1))
            .x_label_area_size(frame.label_areas.0)
            .y_label_area_size(frame.label_areas.1);
    }
    let mut chart = b.build_cartesian_2d(x, y)?;
    let exponent = |v: &f64| format!("{v:.0e}");
    let mut mesh = chart.configure_mesh();
    if text {
        if let Some(d) = frame.desc.0 {
            mesh.x_desc(d);
        }
        if let Some(d) = frame.desc.1 {
            mesh.y_desc(d);
        }
        if frame.y_ticks == Ticks::Exponent {
            mesh.y_label_formatter(&exponent);
        }
        if let Some((nx, ny)) = frame.tick_counts {
            mesh.x_labels(nx).y_labels(ny);
        }
    }
    mesh.draw()?;
    Ok(chart)
}

/// The series every plot draws, on any chart of `(f64, f64)` points. Their legend
/// entries are a [`Legend`] beside the chart, never on it.
pub(crate) trait Series {
    /// The drawing error.
    type Error;

    /// A line series of `colour` and `width` px.
    fn draw_line(
        &mut self,
        pts: Vec<(f64, f64)>,
        colour: RGBColor,
        width: u32,
    ) -> Result<(), Self::Error>;

    /// A dashed line series of `colour` (1 px), for limits and tolerances.
    fn draw_dashed(&mut self, pts: Vec<(f64, f64)>, colour: RGBColor) -> Result<(), Self::Error>;

    /// A filled dot of `radius` px at the first point of a path, marking where it starts.
    fn draw_start(
        &mut self,
        pts: &[(f64, f64)],
        radius: u32,
        colour: RGBColor,
    ) -> Result<(), Self::Error>;

    /// Black crosses at `pts` (desired positions), `size_width` = (size, stroke width) in
    /// px.
    fn draw_crosses(
        &mut self,
        pts: impl IntoIterator<Item = (f64, f64)>,
        size_width: (u32, u32),
    ) -> Result<(), Self::Error>;
}

impl<'a, DB, CT> Series for ChartContext<'a, DB, CT>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate<From = (f64, f64)>,
{
    type Error = DrawingAreaErrorKind<DB::ErrorType>;

    fn draw_line(
        &mut self,
        pts: Vec<(f64, f64)>,
        colour: RGBColor,
        width: u32,
    ) -> Result<(), Self::Error> {
        self.draw_series(LineSeries::new(pts, colour.stroke_width(width)))?;
        Ok(())
    }

    fn draw_dashed(&mut self, pts: Vec<(f64, f64)>, colour: RGBColor) -> Result<(), Self::Error> {
        self.draw_series(DashedLineSeries::new(pts, 6, 4, colour.stroke_width(1)))?;
        Ok(())
    }

    fn draw_start(
        &mut self,
        pts: &[(f64, f64)],
        radius: u32,
        colour: RGBColor,
    ) -> Result<(), Self::Error> {
        if let Some(&start) = pts.first() {
            self.draw_series(std::iter::once(Circle::new(start, radius, colour.filled())))?;
        }
        Ok(())
    }

    fn draw_crosses(
        &mut self,
        pts: impl IntoIterator<Item = (f64, f64)>,
        (size, width): (u32, u32),
    ) -> Result<(), Self::Error> {
        let style = BLACK.stroke_width(width);
        self.draw_series(pts.into_iter().map(|p| Cross::new(p, size, style)))?;
        Ok(())
    }
}

/// What a legend entry shows beside its name.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Swatch {
    /// A line of this colour and width, px.
    Line(RGBColor, u32),
    /// A dashed line of this colour.
    Dashed(RGBColor),
    /// A black cross (desired positions).
    Cross,
    /// A dot of this colour (where a path starts).
    Dot(RGBColor),
    /// A shaded box of this colour (a band, a zone).
    Band(RGBAColor),
}

/// The legend of a plot: its entries drawn in a column to the right of the chart, so that
/// it never covers the data ([`Legend::split`], then [`Legend::draw`]).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Legend {
    entries: Vec<(String, Swatch)>,
    font: u32,
}

/// Most features a legend names one by one.
pub(crate) const MAX_FEATURE_ENTRIES: usize = 8;

/// Width of a legend entry's swatch and the gaps around it, px.
const SWATCH_PX: u32 = 44;

impl Legend {
    /// An empty legend with text of `font` px.
    pub fn new(font: u32) -> Self {
        Legend {
            entries: Vec::new(),
            font,
        }
    }

    /// Add an entry.
    pub fn add(&mut self, name: impl Into<String>, swatch: Swatch) -> &mut Self {
        self.entries.push((name.into(), swatch));
        self
    }

    /// One entry per feature (`feature i` in [`colour`]`(i)`), or a single one for them
    /// all when there are more than [`MAX_FEATURE_ENTRIES`] (a picture's tracked points).
    pub fn features(&mut self, n: usize) -> &mut Self {
        if n > MAX_FEATURE_ENTRIES {
            return self.add(
                format!("features 0-{} (colours cycle)", n - 1),
                Swatch::Line(colour(0), 2),
            );
        }
        for i in 0..n {
            self.add(format!("feature {i}"), Swatch::Line(colour(i), 2));
        }
        self
    }

    /// True without entries.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// The entries' names, in order.
    #[cfg(test)]
    pub fn names(&self) -> Vec<&str> {
        self.entries.iter().map(|e| e.0.as_str()).collect()
    }

    /// The column's width for `area`: the widest name (as the font measures it) plus the
    /// swatch, at most 40 % of the area.
    fn width(&self, area: &Area<'_>) -> u32 {
        let style = TextStyle::from((FAMILY, self.font).into_font());
        let widest = self
            .entries
            .iter()
            .map(|(name, _)| {
                area.estimate_text_size(name, &style)
                    .map_or(name.chars().count() as u32 * self.font * 3 / 5, |s| s.0)
            })
            .max()
            .unwrap_or(0);
        (widest + SWATCH_PX + 16).min(area.dim_in_pixel().0 * 2 / 5)
    }

    /// `area` split into the chart's part and, with text and entries, the legend's column
    /// on its right.
    pub fn split<'b>(&self, area: &Area<'b>, text: bool) -> (Area<'b>, Option<Area<'b>>) {
        if !text || self.entries.is_empty() {
            return (area.clone(), None);
        }
        let w = area.dim_in_pixel().0;
        let (chart, column) = area.split_horizontally(w.saturating_sub(self.width(area)));
        (chart, Some(column))
    }

    /// Draw the entries down `column` (from [`Legend::split`]), from `top` px.
    pub fn draw(&self, column: Option<&Area<'_>>, top: i32) -> Result<(), DrawError> {
        let Some(area) = column else {
            return Ok(());
        };
        let step = (self.font as i32 * 3) / 2;
        for (k, (name, swatch)) in self.entries.iter().enumerate() {
            let y = top + step * k as i32 + step / 2;
            draw_swatch(area, *swatch, (4, y))?;
            let style = (FAMILY, self.font).into_font().color(&BLACK);
            let pos = (SWATCH_PX as i32, y - self.font as i32 / 2);
            area.draw(&Text::new(name.clone(), pos, style))?;
        }
        Ok(())
    }
}

/// One swatch, its left end at `(x, y)` (the entry's middle line), 32 px long.
fn draw_swatch(area: &Area<'_>, swatch: Swatch, (x, y): (i32, i32)) -> Result<(), DrawError> {
    let line = |c: RGBColor, w: u32| PathElement::new(vec![(x, y), (x + 32, y)], c.stroke_width(w));
    match swatch {
        Swatch::Line(c, w) => area.draw(&line(c, w.max(2))),
        Swatch::Dashed(c) => {
            for k in 0..3 {
                let x0 = x + 12 * k;
                area.draw(&PathElement::new(
                    vec![(x0, y), (x0 + 7, y)],
                    c.stroke_width(2),
                ))?;
            }
            Ok(())
        }
        Swatch::Cross => area.draw(&Cross::new((x + 16, y), 6, BLACK.stroke_width(2))),
        Swatch::Dot(c) => area.draw(&Circle::new((x + 16, y), 5, c.filled())),
        Swatch::Band(c) => area.draw(&Rectangle::new([(x, y - 6), (x + 32, y + 6)], c.filled())),
    }
}

/// The colour of series `i` (a ten-colour qualitative palette's first eight, cycled).
pub(crate) fn colour(i: usize) -> RGBColor {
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

/// A non-degenerate range covering the finite values (with 5 % padding); `fallback` when
/// there is none.
pub(crate) fn span(values: impl IntoIterator<Item = f64>, fallback: Range<f64>) -> Range<f64> {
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
pub(crate) fn log_span(values: impl IntoIterator<Item = f64>) -> Range<f64> {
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

/// The time axis of a run: its times, from 0 (or an earlier first time) on.
pub(crate) fn time_span(rows: &[TelemetryRow]) -> Range<f64> {
    let r = span(rows.iter().map(|r| r.t), 0.0..1.0);
    let start = rows
        .first()
        .map_or(0.0, |r| if r.t.is_finite() { r.t } else { 0.0 });
    start
        .min(r.start)
        .max(if start >= 0.0 { 0.0 } else { start })..r.end
}

/// Square ranges (equal scales on both axes) centred on the [`span`]s of `xs` and `ys`,
/// as wide as the larger of them.
pub(crate) fn square_span(
    xs: impl IntoIterator<Item = f64>,
    ys: impl IntoIterator<Item = f64>,
) -> (Range<f64>, Range<f64>) {
    let xr = span(xs, -0.5..0.5);
    let yr = span(ys, -0.5..0.5);
    let half = 0.5 * (xr.end - xr.start).max(yr.end - yr.start);
    let (cx, cy) = (0.5 * (xr.start + xr.end), 0.5 * (yr.start + yr.end));
    (cx - half..cx + half, cy - half..cy + half)
}

/// The points `(t, value)` a log-scale chart can draw: finite, value positive.
pub(crate) fn log_points(pts: impl IntoIterator<Item = (f64, f64)>) -> Vec<(f64, f64)> {
    pts.into_iter()
        .filter(|(t, v)| t.is_finite() && v.is_finite() && *v > 0.0)
        .collect()
}

/// The finite points of `ps`, projected on x and the world axis `axis` (1: y, 2: z).
pub(crate) fn project_path(ps: &[[f64; 3]], axis: usize) -> Vec<(f64, f64)> {
    ps.iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .map(|p| (p[0], p[axis]))
        .collect()
}

/// Image-plane path of feature `i` over the rows: its finite pixels, in order.
pub(crate) fn feature_path(rows: &[TelemetryRow], i: usize) -> Vec<(f64, f64)> {
    rows.iter()
        .filter_map(|r| r.features.get(i).copied().flatten())
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .map(|p| (p[0], p[1]))
        .collect()
}

/// The image plane of a `w` × `h` camera (pixel centres at integers, v growing downwards
/// as in the image), framed with `caption`.
pub(crate) fn image_plane_chart<'a, 'b>(
    root: &'a Area<'b>,
    caption: &str,
    (w, h): (f64, f64),
    text: bool,
) -> Result<XyChart<'a, 'b>, DrawError> {
    let frame = Frame {
        caption: (caption, 22),
        label_areas: (40, 60),
        desc: (Some("u [px]"), Some("v [px]")),
        ..Frame::default()
    };
    framed_chart(root, &frame, text, -0.5..w - 0.5, h - 0.5..-0.5)
}

/// The views of camera paths, side by side: from above (x–y) and from the side (x–z),
/// each as the world axis it shows against x and its name.
pub(crate) const PATH_VIEWS: [(usize, &str); 2] = [(1, "y"), (2, "z")];

/// The chart of one of the [`PATH_VIEWS`] on `panel`: equal scales covering every finite
/// position of `points`, captioned `caption` (text and font size).
pub(crate) fn path_view_chart<'a, 'b>(
    panel: &'a Area<'b>,
    points: &[[f64; 3]],
    (axis, name): (usize, &str),
    caption: (&str, u32),
    text: bool,
) -> Result<XyChart<'a, 'b>, DrawError> {
    let finite = || points.iter().filter(|p| p.iter().all(|v| v.is_finite()));
    let (x, y) = square_span(finite().map(|p| p[0]), finite().map(|p| p[axis]));
    let y_desc = format!("{name} [m]");
    let frame = Frame {
        caption,
        label_areas: (40, 60),
        desc: (Some("x [m]"), Some(&y_desc)),
        ..Frame::default()
    };
    framed_chart(panel, &frame, text, x, y)
}
