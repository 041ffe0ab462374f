//! Aggregates of a sweep, grouped by grid point (draws and seeds pooled): run count,
//! failures, converged fraction, median and 95th percentile of the final errors and of the
//! convergence times. Written as `aggregate.csv` and `aggregate.md`.

use super::spec::SweepSpec;
use super::table::{RunRecord, PIPELINE_FAILED, STOP_REASON};
use super::SweepError;
use std::collections::BTreeMap;
use std::path::Path;

/// How a metric treats runs without a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Missing {
    /// Left out (a failed run has no final error).
    Skip,
    /// Counted as never reached (+∞): a time-to-threshold that did not happen.
    Never,
}

/// A summary column aggregated per group.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Metric {
    /// Summary column.
    pub column: &'static str,
    /// Label in tables and plots.
    pub label: &'static str,
    /// Treatment of runs without a value.
    pub missing: Missing,
}

/// The metrics of the aggregate tables and plots.
pub const METRICS: [Metric; 5] = [
    Metric {
        column: "final_translation_error_mm",
        label: "final translation error (mm)",
        missing: Missing::Skip,
    },
    Metric {
        column: "final_rotation_error_deg",
        label: "final rotation error (deg)",
        missing: Missing::Skip,
    },
    Metric {
        column: "final_image_error_px",
        label: "final image error (px)",
        missing: Missing::Skip,
    },
    Metric {
        column: "time_to_1mm_s",
        label: "time to 1 mm (s)",
        missing: Missing::Never,
    },
    Metric {
        column: "time_to_depth_1pct_s",
        label: "time to depth within 1 % (s)",
        missing: Missing::Never,
    },
];

/// The metrics a table has columns for (`final_image_error_px` only when the summary has
/// it).
pub fn metrics_present(header: &[String]) -> Vec<Metric> {
    METRICS
        .iter()
        .copied()
        .filter(|m| header.iter().any(|h| h == m.column))
        .collect()
}

/// The `q`-quantile (0 ≤ q ≤ 1) of sorted values by linear interpolation between order
/// statistics (Hyndman & Fan type 7, numpy's default): position `q (n − 1)`. `None` for no
/// values. +∞ values sort last and make the quantiles that reach them +∞.
pub fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    let n = sorted.len();
    if n == 0 || !(0.0..=1.0).contains(&q) {
        return None;
    }
    let pos = q * (n - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    let (a, b) = (sorted[lo], sorted[hi]);
    if lo == hi || a == b {
        return Some(a);
    }
    if !b.is_finite() {
        return Some(b);
    }
    Some(a + (pos - lo as f64) * (b - a))
}

/// The values of a metric over some runs, sorted (never-reached times as +∞).
pub fn metric_values<'a>(
    metric: &Metric,
    runs: impl IntoIterator<Item = &'a RunRecord>,
) -> Vec<f64> {
    let mut v: Vec<f64> = runs
        .into_iter()
        .filter(|r| metric.missing == Missing::Never || r.get(STOP_REASON) != Some(PIPELINE_FAILED))
        .filter_map(|r| match (r.number(metric.column), metric.missing) {
            (Some(x), _) if !x.is_nan() => Some(x),
            (_, Missing::Never) => Some(f64::INFINITY),
            _ => None,
        })
        .collect();
    v.sort_by(f64::total_cmp);
    v
}

/// One grid point's aggregate.
#[derive(Debug, Clone, PartialEq)]
pub struct GroupStats {
    /// The grid cells, one per axis.
    pub grid: Vec<String>,
    /// Runs recorded.
    pub count: usize,
    /// Runs whose pipeline returned an error.
    pub failed: usize,
    /// Fraction of runs that converged.
    pub converged_fraction: f64,
    /// `(median, p95)` per metric, in the order of [`metrics_present`].
    pub metrics: Vec<(Option<f64>, Option<f64>)>,
}

/// The runs of each grid point, by grid point index.
pub fn by_grid_point<'a>(
    spec: &SweepSpec,
    records: &'a BTreeMap<u64, RunRecord>,
) -> BTreeMap<u64, Vec<&'a RunRecord>> {
    let mut groups: BTreeMap<u64, Vec<&RunRecord>> = BTreeMap::new();
    for r in records.values() {
        groups.entry(spec.grid_point_of(r.id)).or_default().push(r);
    }
    groups
}

/// Aggregate the runs by grid point, in grid order.
pub fn aggregate(
    spec: &SweepSpec,
    records: &BTreeMap<u64, RunRecord>,
    metrics: &[Metric],
) -> Vec<GroupStats> {
    by_grid_point(spec, records)
        .into_iter()
        .map(|(point, runs)| {
            let count = runs.len();
            let failed = runs
                .iter()
                .filter(|r| r.get(STOP_REASON) == Some(PIPELINE_FAILED))
                .count();
            let converged = runs
                .iter()
                .filter(|r| r.get("converged") == Some("true"))
                .count();
            GroupStats {
                grid: spec.grid_cells(point),
                count,
                failed,
                converged_fraction: converged as f64 / count.max(1) as f64,
                metrics: metrics
                    .iter()
                    .map(|m| {
                        let v = metric_values(m, runs.iter().copied());
                        (quantile(&v, 0.5), quantile(&v, 0.95))
                    })
                    .collect(),
            }
        })
        .collect()
}

/// A number for the CSV: shortest round-trip form, `inf` for never, empty for none.
fn csv_number(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_infinite() => "inf".into(),
        Some(x) => x.to_string(),
        None => String::new(),
    }
}

/// A number for the Markdown table: 3 significant digits, `never`, or `–`.
pub fn md_number(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_infinite() => "never".into(),
        Some(0.0) => "0".into(),
        Some(x) if x.abs() >= 1e-3 && x.abs() < 1e5 => {
            let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
            format!("{x:.digits$}")
        }
        Some(x) => format!("{x:.2e}"),
        None => "–".into(),
    }
}

fn metric_slug(m: &Metric) -> &'static str {
    m.column
}

/// Write `aggregate.csv` and `aggregate.md` into `dir`; returns the Markdown text.
pub fn write_aggregates(
    dir: &Path,
    spec: &SweepSpec,
    metrics: &[Metric],
    groups: &[GroupStats],
) -> Result<String, SweepError> {
    let path = dir.join("aggregate.csv");
    let csv_err = |source: csv::Error| SweepError::CsvFile {
        path: path.clone(),
        source,
    };
    let mut w = csv::Writer::from_path(&path).map_err(csv_err)?;
    let mut header: Vec<String> = spec.grid.iter().map(|a| a.key.clone()).collect();
    header.extend(["runs", "failed", "converged_fraction"].map(String::from));
    for m in metrics {
        header.push(format!("{}_median", metric_slug(m)));
        header.push(format!("{}_p95", metric_slug(m)));
    }
    w.write_record(&header).map_err(csv_err)?;
    for g in groups {
        let mut row = g.grid.clone();
        row.push(g.count.to_string());
        row.push(g.failed.to_string());
        row.push(g.converged_fraction.to_string());
        for (med, p95) in &g.metrics {
            row.push(csv_number(*med));
            row.push(csv_number(*p95));
        }
        w.write_record(&row).map_err(csv_err)?;
    }
    w.flush().map_err(|source| SweepError::Write {
        path: path.clone(),
        source,
    })?;
    let md = markdown(spec, metrics, groups);
    let md_path = dir.join("aggregate.md");
    std::fs::write(&md_path, &md).map_err(|source| SweepError::Write {
        path: md_path,
        source,
    })?;
    Ok(md)
}

/// The aggregate as a Markdown table (median / p95 per metric).
pub fn markdown(spec: &SweepSpec, metrics: &[Metric], groups: &[GroupStats]) -> String {
    let mut cols: Vec<String> = spec.grid.iter().map(|a| format!("`{}`", a.key)).collect();
    cols.extend(["runs", "failed", "converged"].map(String::from));
    cols.extend(metrics.iter().map(|m| format!("{} median / p95", m.label)));
    let mut s = format!("| {} |\n", cols.join(" | "));
    s.push_str(&format!("|{}\n", "---|".repeat(cols.len())));
    for g in groups {
        let mut row = g.grid.clone();
        row.push(g.count.to_string());
        row.push(g.failed.to_string());
        row.push(format!("{:.0} %", 100.0 * g.converged_fraction));
        row.extend(
            g.metrics
                .iter()
                .map(|(med, p95)| format!("{} / {}", md_number(*med), md_number(*p95))),
        );
        s.push_str(&format!("| {} |\n", row.join(" | ")));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_numpys_linear_rule() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        // numpy.percentile(range(1, 101), [50, 95, 5]) = 50.5, 95.05, 5.95
        assert_eq!(quantile(&v, 0.5), Some(50.5));
        assert!((quantile(&v, 0.95).unwrap() - 95.05).abs() < 1e-12);
        assert!((quantile(&v, 0.05).unwrap() - 5.95).abs() < 1e-12);
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.5), Some(2.5));
        assert_eq!(quantile(&[7.0], 0.95), Some(7.0));
        assert_eq!(quantile(&[], 0.5), None);
        let never = [1.0, f64::INFINITY, f64::INFINITY];
        assert_eq!(quantile(&never, 0.5), Some(f64::INFINITY));
        assert_eq!(quantile(&[1.0, 2.0, f64::INFINITY], 0.25), Some(1.5));
    }

    #[test]
    fn missing_times_count_as_never_and_failed_runs_have_no_error() {
        let r = |id: u64, cells: &[(&str, &str)]| RunRecord {
            id,
            cells: cells
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        };
        let runs = [
            r(
                0,
                &[
                    ("time_to_1mm_s", "2"),
                    ("final_translation_error_mm", "0.5"),
                ],
            ),
            r(1, &[("final_translation_error_mm", "3")]),
            r(2, &[(STOP_REASON, PIPELINE_FAILED)]),
        ];
        let t = metric_values(&METRICS[3], &runs);
        assert_eq!(t, [2.0, f64::INFINITY, f64::INFINITY]);
        let e = metric_values(&METRICS[0], &runs);
        assert_eq!(e, [0.5, 3.0]);
        assert_eq!(md_number(Some(0.004567)), "0.00457");
        assert_eq!(md_number(Some(12.345)), "12.3");
        assert_eq!(md_number(Some(4.2e-5)), "4.20e-5");
        assert_eq!(md_number(Some(f64::INFINITY)), "never");
    }
}
