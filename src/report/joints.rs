//! The joint plot: per joint, its position and its velocity against time in the units a
//! person reads (degrees, or millimetres for a prismatic joint), each panel scaled to the
//! joint's motion, with the limits drawn where the motion comes near them.

use super::chart::{
    colour, framed_chart, render, span, time_span, Area, DrawError, Frame, Legend, Series, Swatch,
};
use super::telemetry::TelemetryRow;
use super::{PlotOptions, ReportError};
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;

/// What the joint plot knows of one controlled joint.
#[derive(Debug, Clone, PartialEq)]
pub struct JointInfo {
    /// URDF name.
    pub name: String,
    /// Lower position limit, rad (m for a prismatic joint); −∞ when unbounded.
    pub lower: f64,
    /// Upper position limit; +∞ when unbounded.
    pub upper: f64,
    /// Velocity limit, rad/s (m/s); +∞ or non-positive when unknown.
    pub velocity: f64,
    /// A prismatic joint (positions in m, drawn in mm) rather than a revolute one (rad,
    /// drawn in degrees).
    pub prismatic: bool,
}

impl JointInfo {
    /// A revolute joint named `name` with position limits `(lower, upper)` and no known
    /// velocity limit.
    pub fn revolute(name: impl Into<String>, (lower, upper): (f64, f64)) -> Self {
        JointInfo {
            name: name.into(),
            lower,
            upper,
            velocity: f64::INFINITY,
            prismatic: false,
        }
    }

    /// Factor from the joint's SI unit to the plotted one, and the plotted unit's name.
    fn unit(&self) -> (f64, &'static str) {
        if self.prismatic {
            (1e3, "mm")
        } else {
            (180.0 / std::f64::consts::PI, "deg")
        }
    }
}

/// Height of one joint's row of panels, px: the plot is at least this many times the
/// number of joints tall ([`joint_plot_height`]).
const ROW_PX: u32 = 150;

/// The height the joint plot of `dof` joints is drawn at when `height` is asked for: tall
/// enough for every joint's row to stay readable.
pub fn joint_plot_height(height: u32, dof: usize) -> u32 {
    height.max((dof as u32).saturating_mul(ROW_PX).saturating_add(40))
}

/// Smallest span of a panel's axis, in plotted units (deg or mm, per second for
/// velocities): a joint that barely moves is not blown up into noise.
const MIN_SPAN: f64 = 2.0;

/// A limit is drawn when it lies within this share of the panel's span (at least
/// [`MIN_SPAN`]) beyond the motion; farther ones are named in the caption only.
const NEAR: f64 = 0.5;

/// The axis range of `values` (plotted units): their span, at least [`MIN_SPAN`] wide,
/// widened to include each of `limits` that is near ([`NEAR`]); and the limits drawn.
fn scaled_range(values: &[f64], limits: &[f64]) -> (Range<f64>, Vec<f64>) {
    let r = span(values.iter().copied(), -1.0..1.0);
    let mid = 0.5 * (r.start + r.end);
    let half = (0.5 * (r.end - r.start)).max(0.5 * MIN_SPAN);
    let (lo, hi) = (mid - half, mid + half);
    let reach = NEAR * (hi - lo);
    let near: Vec<f64> = limits
        .iter()
        .copied()
        .filter(|l| l.is_finite() && *l >= lo - reach && *l <= hi + reach)
        .collect();
    let (lo, hi) = near
        .iter()
        .fold((lo, hi), |(lo, hi), l| (lo.min(*l), hi.max(*l)));
    let pad = 0.04 * (hi - lo);
    ((lo - pad)..(hi + pad), near)
}

/// The finite `(t, value × scale)` of joint `j` taken by `value` from the rows.
fn joint_series(
    rows: &[TelemetryRow],
    j: usize,
    scale: f64,
    value: fn(&TelemetryRow) -> &[f64],
) -> Vec<(f64, f64)> {
    rows.iter()
        .filter_map(|r| value(r).get(j).map(|v| (r.t, v * scale)))
        .filter(|(t, v)| t.is_finite() && v.is_finite())
        .collect()
}

/// A limit's value as text: `±∞` spelled out, else three significant figures.
fn limit_text(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.1}")
    } else if v > 0.0 {
        "+inf".into()
    } else {
        "-inf".into()
    }
}

/// The light red of the zone between a soft limit and its limit.
const ZONE: RGBAColor = RGBAColor(214, 39, 40, 0.12);
/// The soft limits' colour.
const SOFT: RGBColor = RGBColor(255, 127, 14);

/// One panel's content: the series, its axis description, caption, the limits to draw
/// (hard, then soft) and the zones between them.
struct Panel {
    caption: String,
    y_desc: String,
    pts: Vec<(f64, f64)>,
    hard: Vec<f64>,
    soft: Vec<f64>,
    colour: RGBColor,
}

/// Draw one panel over the time range `x`: the series, the near hard limits dashed red,
/// the near soft limits dashed orange with the zone beyond them shaded.
fn draw_panel(area: &Area<'_>, p: Panel, x: Range<f64>, text: bool) -> Result<(), DrawError> {
    let (y, near) = p.range();
    let frame = Frame {
        caption: (&p.caption, 13),
        margin: 5,
        label_areas: (34, 62),
        desc: (Some("t [s]"), Some(&p.y_desc)),
        tick_counts: Some((6, 4)),
        ..Frame::default()
    };
    let mut chart = framed_chart(area, &frame, text, x.clone(), y.clone())?;
    // The zone between each soft limit and its hard limit, where the mapping holds the
    // joint, shaded (clipped to the panel).
    for (h, s) in p.hard.iter().zip(&p.soft) {
        if near.contains(s) && h.is_finite() {
            let (a, b) = (h.clamp(y.start, y.end), s.clamp(y.start, y.end));
            let zone = Rectangle::new([(x.start, a), (x.end, b)], ZONE.filled());
            chart.draw_series(std::iter::once(zone))?;
        }
    }
    for v in &near {
        let c = if p.hard.contains(v) { RED } else { SOFT };
        chart.draw_dashed(vec![(x.start, *v), (x.end, *v)], c)?;
    }
    chart.draw_line(p.pts, p.colour, 2)?;
    Ok(())
}

impl Panel {
    /// The axis range and the limits drawn on it ([`scaled_range`]).
    fn range(&self) -> (Range<f64>, Vec<f64>) {
        let values: Vec<f64> = self.pts.iter().map(|q| q.1).collect();
        let limits: Vec<f64> = self.hard.iter().chain(&self.soft).copied().collect();
        scaled_range(&values, &limits)
    }
}

/// The legend of the joint plot: the series, and the marks some panel draws.
fn joint_legend(panels: &[[Panel; 2]]) -> Legend {
    let drawn = panels.iter().flatten().map(|p| (p, p.range().1));
    let (mut hard, mut soft) = (false, false);
    for (p, near) in drawn {
        hard |= near.iter().any(|v| p.hard.contains(v));
        soft |= near.iter().any(|v| p.soft.contains(v));
    }
    let mut legend = Legend::new(13);
    legend
        .add("position", Swatch::Line(colour(0), 2))
        .add("velocity", Swatch::Line(colour(2), 2));
    if hard {
        legend.add("limit", Swatch::Dashed(RED));
    }
    if soft {
        legend
            .add("soft limit", Swatch::Dashed(SOFT))
            .add("held by the mapping", Swatch::Band(ZONE.mix(2.0)));
    }
    legend
}

/// Joint positions and velocities against time: one row per joint, its position on the
/// left (degrees; mm for prismatic joints) and its velocity on the right (deg/s; mm/s),
/// each panel scaled to the joint's motion. Limits are drawn dashed where the motion
/// comes near them and named in the caption always: the position limits in red, the soft
/// limits `soft_margin` inside them (where the twist mapping stops a joint moving on) in
/// orange with the zone beyond shaded, the velocity limits in red. A joint of the rows
/// without a [`JointInfo`] is drawn as a revolute joint without limits.
pub fn plot_joints(
    path: impl AsRef<Path>,
    rows: &[TelemetryRow],
    joints: &[JointInfo],
    soft_margin: f64,
    opts: &PlotOptions,
) -> Result<(), ReportError> {
    let dof = rows
        .iter()
        .map(|r| r.q.len())
        .max()
        .unwrap_or(0)
        .max(joints.len());
    let x = time_span(rows);
    let panels: Vec<[Panel; 2]> = (0..dof)
        .map(|j| {
            let info = joints.get(j).cloned().unwrap_or_else(|| {
                JointInfo::revolute(format!("q{j}"), (f64::NEG_INFINITY, f64::INFINITY))
            });
            [0, 1].map(|which| joint_panel(rows, j, &info, soft_margin, which))
        })
        .collect();
    let legend = joint_legend(&panels);
    render(path.as_ref(), opts, |root, text| {
        if dof == 0 {
            return Ok(());
        }
        let (plots, column) = legend.split(root, text);
        for (row, pair) in plots.split_evenly((dof, 1)).iter().zip(panels) {
            let (left, right) = row.split_horizontally(row.dim_in_pixel().0 / 2);
            for (area, panel) in [left, right].iter().zip(pair) {
                draw_panel(area, panel, x.clone(), text)?;
            }
        }
        legend.draw(column.as_ref(), 10)
    })
}

/// Panel `which` (0: position, 1: velocity) of joint `j`.
fn joint_panel(
    rows: &[TelemetryRow],
    j: usize,
    info: &JointInfo,
    soft_margin: f64,
    which: usize,
) -> Panel {
    let (k, unit) = info.unit();
    let caption;
    let y_desc;
    let (pts, hard, soft, colour_of) = if which == 0 {
        let (lo, hi) = (info.lower * k, info.upper * k);
        let m = if soft_margin.is_finite() {
            soft_margin.max(0.0) * k
        } else {
            0.0
        };
        let bounded = lo.is_finite() && hi.is_finite() && hi - lo > 2.0 * m;
        let soft = if bounded && m > 0.0 {
            vec![lo + m, hi - m]
        } else {
            Vec::new()
        };
        caption = format!(
            "{} (q{j}) [{unit}], limits {} .. {}",
            info.name,
            limit_text(lo),
            limit_text(hi)
        );
        y_desc = format!("q [{unit}]");
        (
            joint_series(rows, j, k, |r| &r.q),
            vec![lo, hi],
            soft,
            colour(0),
        )
    } else {
        let v = info.velocity * k;
        let known = v.is_finite() && v > 0.0;
        caption = if known {
            format!("{} velocity [{unit}/s], limit +/-{v:.1}", info.name)
        } else {
            format!("{} velocity [{unit}/s]", info.name)
        };
        y_desc = format!("dq/dt [{unit}/s]");
        let hard = if known { vec![-v, v] } else { Vec::new() };
        (
            joint_series(rows, j, k, |r| &r.qd),
            hard,
            Vec::new(),
            colour(2),
        )
    };
    Panel {
        caption,
        y_desc,
        pts,
        hard,
        soft,
        colour: colour_of,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::test_support::temp_dir;

    /// Joint 0 swings ±10° about 0 far from its ±180° limits; joint 1 creeps up to 2° below
    /// its upper limit of 60°; joint 2 is prismatic, moving 20 mm.
    fn rows() -> Vec<TelemetryRow> {
        (0..150)
            .map(|k| {
                let t = k as f64 / 30.0;
                let d = (-t).exp();
                TelemetryRow {
                    t,
                    q: vec![
                        0.1745 * (2.0 * t).sin(),
                        (58.0 - 30.0 * d).to_radians(),
                        0.1 + 0.02 * (1.0 - d),
                    ],
                    qd: vec![0.349 * (2.0 * t).cos(), (30.0 * d).to_radians(), 0.02 * d],
                    ..Default::default()
                }
            })
            .collect()
    }

    fn joints() -> Vec<JointInfo> {
        let pi = std::f64::consts::PI;
        vec![
            JointInfo {
                velocity: 0.4,
                ..JointInfo::revolute("swing", (-pi, pi))
            },
            JointInfo {
                velocity: 3.0,
                ..JointInfo::revolute("creep", (-1.0, 60f64.to_radians()))
            },
            JointInfo {
                velocity: 0.5,
                prismatic: true,
                ..JointInfo::revolute("slide", (0.0, 0.5))
            },
        ]
    }

    #[test]
    fn panels_are_in_degrees_and_millimetres_scaled_to_the_motion() {
        let rows = rows();
        let js = joints();
        let panel = |j: usize, which: usize| joint_panel(&rows, j, &js[j], 0.05, which);
        // The swing's ±10° fills its axis; its ±180° limits are far and not drawn.
        let (y, near) = panel(0, 0).range();
        assert!(near.is_empty(), "{near:?}");
        assert!(
            y.start > -12.0 && y.end < 12.0 && y.start < -9.9 && y.end > 9.9,
            "{y:?}"
        );
        // Its velocity, ±20°/s, comes near its ±22.9°/s limit: drawn.
        let (_, near) = panel(0, 1).range();
        assert_eq!(near.len(), 2, "{near:?}");
        // The creeping joint ends 2° below its limit: the limit and the soft limit 2.9°
        // inside it are drawn, the far lower limit is not.
        let creep = panel(1, 0);
        let (y, near) = creep.range();
        assert!(y.end >= 60.0 && y.start > 20.0, "{y:?}");
        assert!(near.iter().any(|v| (v - 60.0).abs() < 1e-9), "{near:?}");
        assert!(
            near.iter()
                .any(|v| (v - (60.0 - 0.05f64.to_degrees())).abs() < 1e-9),
            "{near:?}"
        );
        assert!(creep.caption.contains("[deg]"), "{}", creep.caption);
        // The slide is in millimetres: 100 → 120 mm.
        let slide = panel(2, 0);
        assert!(slide.caption.contains("[mm]") && slide.y_desc == "q [mm]");
        let (y, _) = slide.range();
        assert!(
            y.start > 90.0 && y.start < 101.0 && y.end > 119.0 && y.end < 130.0,
            "{y:?}"
        );
        assert_eq!(panel(2, 1).y_desc, "dq/dt [mm/s]");
        // The legend names the marks drawn.
        let panels: Vec<[Panel; 2]> = (0..3).map(|j| [panel(j, 0), panel(j, 1)]).collect();
        let legend = joint_legend(&panels);
        assert!(legend.names().contains(&"limit") && legend.names().contains(&"soft limit"));
    }

    #[test]
    fn the_joint_plot_has_a_row_of_panels_per_joint() {
        let dir = temp_dir("joints");
        let p = dir.join("joints.png");
        let opts = PlotOptions {
            width: 900,
            height: joint_plot_height(300, 3),
            labels: true,
        };
        assert_eq!(opts.height, 3 * ROW_PX + 40);
        plot_joints(&p, &rows(), &joints(), 0.05, &opts).unwrap();
        let img = image::open(&p).unwrap().to_rgb8();
        assert_eq!(img.dimensions(), (900, opts.height));
        // Each joint's row has the position's blue and the velocity's green.
        let row_h = opts.height / 3;
        for j in 0..3 {
            let band = (j * row_h..(j + 1) * row_h).flat_map(|y| (0..900).map(move |x| (x, y)));
            let (mut blue, mut green) = (0, 0);
            for (x, y) in band {
                match img.get_pixel(x, y).0 {
                    [31, 119, 180] => blue += 1,
                    [44, 160, 44] => green += 1,
                    _ => {}
                }
            }
            assert!(
                blue > 100 && green > 100,
                "joint {j}: {blue} blue, {green} green px"
            );
        }
    }
}
