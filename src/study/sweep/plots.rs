//! Plots of a sweep: each metric against each numeric grid axis, the median as a line and
//! the 5–95 % band shaded, one line per combination of the other axes' values.

use super::aggregate::{by_grid_point, metric_values, quantile, Metric};
use super::spec::SweepSpec;
use super::table::RunRecord;
use super::SweepError;
use crate::report::chart::{framed_chart, render, span, DrawError, Frame, Legend, Swatch, XyChart};
use crate::report::{PlotOptions, ReportError};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Plot size, pixels.
const SIZE: (u32, u32) = (900, 600);

/// One line of a plot: its label and, per x value, (x, p5, median, p95); the percentiles
/// may be +∞ (never reached).
struct Line {
    label: String,
    points: Vec<[f64; 4]>,
}

/// The lines of `metric` against axis `axis`: the runs of every grid point with the same
/// values on the other axes pooled per x value. Points whose median is not finite (never
/// reached) are left out.
fn lines(
    spec: &SweepSpec,
    groups: &BTreeMap<u64, Vec<&RunRecord>>,
    metric: &Metric,
    axis: usize,
    xs: &[f64],
) -> Vec<Line> {
    let mut by_rest: BTreeMap<Vec<usize>, BTreeMap<usize, Vec<&RunRecord>>> = BTreeMap::new();
    for (point, runs) in groups {
        let mut idx = spec.grid_indices(*point);
        let xi = idx.remove(axis);
        by_rest
            .entry(idx)
            .or_default()
            .entry(xi)
            .or_default()
            .extend(runs.iter().copied());
    }
    let other: Vec<&str> = spec
        .grid
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != axis)
        .map(|(_, a)| a.key.as_str())
        .collect();
    by_rest
        .into_iter()
        .map(|(rest, per_x)| {
            let label = other
                .iter()
                .zip(&rest)
                .zip(spec.grid.iter().enumerate().filter(|(i, _)| *i != axis))
                .map(|((k, vi), (_, a))| format!("{k} = {}", super::spec::cell(&a.values[*vi])))
                .collect::<Vec<_>>()
                .join(", ");
            let mut points: Vec<[f64; 4]> = per_x
                .into_iter()
                .filter_map(|(xi, runs)| {
                    let v = metric_values(metric, runs);
                    let med = quantile(&v, 0.5)?;
                    med.is_finite().then(|| {
                        let lo = quantile(&v, 0.05).unwrap_or(med);
                        let hi = quantile(&v, 0.95).unwrap_or(med);
                        [xs[xi], lo, med, hi]
                    })
                })
                .collect();
            points.sort_by(|a, b| a[0].total_cmp(&b[0]));
            Line { label, points }
        })
        .filter(|l| !l.points.is_empty())
        .collect()
}

/// Plot every metric against every numeric grid axis with at least two values; returns
/// the files written (`plot_<metric>_vs_<axis>.png`).
pub fn write_plots(
    dir: &Path,
    spec: &SweepSpec,
    records: &BTreeMap<u64, RunRecord>,
    metrics: &[Metric],
) -> Result<Vec<PathBuf>, SweepError> {
    let groups = by_grid_point(spec, records);
    let mut files = Vec::new();
    for (axis, a) in spec.grid.iter().enumerate() {
        let Some(xs) = a.numeric_values().filter(|v| v.len() >= 2) else {
            continue;
        };
        for m in metrics {
            let ls = lines(spec, &groups, m, axis, &xs);
            if ls.is_empty() {
                continue;
            }
            let name = format!("plot_{}_vs_{}.png", m.column, a.key.replace('.', "_"));
            let path = dir.join(name);
            draw(&path, &a.key, m, &ls).map_err(SweepError::Plot)?;
            files.push(path);
        }
    }
    Ok(files)
}

/// Values on a log10 axis when they are all positive and span more than a factor 20.
fn use_log(ls: &[Line]) -> bool {
    let vals = ls
        .iter()
        .flat_map(|l| l.points.iter().flat_map(|p| [p[1], p[3]]));
    let (lo, hi) = vals
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, 0.0f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    lo > 0.0 && hi / lo > 20.0
}

/// The caption and axis descriptions of a sweep plot.
struct Labels {
    caption: String,
    x: String,
    y: String,
}

fn draw(path: &Path, axis: &str, metric: &Metric, ls: &[Line]) -> Result<(), ReportError> {
    let log = use_log(ls);
    let y = |v: f64| if log { v.log10() } else { v };
    let xr = span(
        ls.iter().flat_map(|l| l.points.iter().map(|p| p[0])),
        0.0..1.0,
    );
    let yr = span(
        ls.iter()
            .flat_map(|l| l.points.iter().flat_map(|p| [y(p[1]), y(p[2]), y(p[3])])),
        0.0..1.0,
    );
    // A band edge at +∞ (more than 5 % of runs never reached a time) runs off the top.
    let top = yr.end;
    let y = move |v: f64| if v.is_finite() { y(v) } else { top };
    let labels = Labels {
        caption: format!("{} vs {axis}", metric.label),
        x: match crate::report::unit_of_key(axis) {
            Some(unit) => format!("{axis} [{unit}]"),
            None => axis.to_string(),
        },
        y: if log {
            format!("log10 {}", metric.label)
        } else {
            metric.label.to_string()
        },
    };
    let opts = PlotOptions {
        width: SIZE.0,
        height: SIZE.1,
        labels: true,
    };
    let mut legend = Legend::new(14);
    for (i, l) in ls.iter().enumerate().filter(|(_, l)| !l.label.is_empty()) {
        let c = Palette99::pick(i).to_rgba();
        legend.add(l.label.clone(), Swatch::Line(RGBColor(c.0, c.1, c.2), 2));
    }
    if !legend.is_empty() {
        legend.add(
            "5-95 % of runs",
            Swatch::Band(RGBAColor(120, 120, 120, 0.3)),
        );
    }
    render(path, &opts, |root, text| {
        let (area, column) = legend.split(root, text);
        let frame = Frame {
            caption: (&labels.caption, 22),
            label_areas: (45, 70),
            desc: (Some(&labels.x), Some(&labels.y)),
            ..Frame::default()
        };
        let mut chart = framed_chart(&area, &frame, text, xr, yr)?;
        for (i, l) in ls.iter().enumerate() {
            draw_band_and_median(&mut chart, l, Palette99::pick(i).to_rgba(), &y)?;
        }
        legend.draw(column.as_ref(), 45)
    })
}

/// One line of a sweep plot: the 5–95 % band shaded, the median as a line with dots;
/// `y` maps a value to the axis.
fn draw_band_and_median(
    chart: &mut XyChart<'_, '_>,
    l: &Line,
    colour: RGBAColor,
    y: &impl Fn(f64) -> f64,
) -> Result<(), DrawError> {
    let mut band: Vec<(f64, f64)> = l.points.iter().map(|p| (p[0], y(p[3]))).collect();
    band.extend(l.points.iter().rev().map(|p| (p[0], y(p[1]))));
    chart.draw_series(std::iter::once(Polygon::new(
        band,
        colour.mix(0.2).filled(),
    )))?;
    let median: Vec<(f64, f64)> = l.points.iter().map(|p| (p[0], y(p[2]))).collect();
    chart.draw_series(LineSeries::new(median.clone(), colour.stroke_width(2)))?;
    chart.draw_series(
        median
            .into_iter()
            .map(|p| Circle::new(p, 3, colour.filled())),
    )?;
    Ok(())
}
