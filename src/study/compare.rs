//! Control laws side by side: one scenario and seed run under each law (in parallel, each
//! run with its own pipeline), each run's outputs in `DIR/<law>/`, then one table row per
//! law (`comparison.csv`, `comparison.md`) and plots overlaying the laws.
//!
//! Every run is independent and seeded by the scenario, so the results do not depend on
//! the number of workers.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use crate::control::{LawConfig, LawKind};
use crate::report::{
    claim, mark_folder, write_comparison_csv, write_comparison_markdown, write_comparison_page,
    write_comparison_plots, ComparisonPage, ComparisonPlotInputs, ComparisonRow, FolderKind,
    LawTrace, PlotOptions, ReportError, TelemetryRow,
};
use crate::scenario::Scenario;
use crate::sim::runner::{run_scenario, FeatureMode, RunError, RunOptions, RunOutput};

/// Errors of a comparison (a law whose run fails is a row, not an error).
#[derive(Debug, thiserror::Error)]
pub enum CompareError {
    /// No law to compare.
    #[error("no law to compare (choose from {names})", names = law_names())]
    NoLaws,
    /// A name that is not a law.
    #[error("unknown law `{0}` (choose from {names})", names = law_names())]
    UnknownLaw(String),
    /// The same law twice.
    #[error("law `{0}` is listed twice")]
    DuplicateLaw(LawKind),
    /// The output folder cannot be created.
    #[error("cannot create {}: {source}", path.display())]
    CreateDir {
        /// The folder.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// Writing the table or the plots failed.
    #[error(transparent)]
    Report(#[from] ReportError),
}

fn law_names() -> String {
    LawKind::ALL.map(|k| k.name()).join(", ")
}

/// Parse a comma-separated list of law names (`paper,classic-2.5d,ibvs,pbvs`).
pub fn parse_laws(list: &str) -> Result<Vec<LawKind>, CompareError> {
    let mut laws = Vec::new();
    for name in list.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        let law = LawKind::from_name(name).ok_or_else(|| CompareError::UnknownLaw(name.into()))?;
        if laws.contains(&law) {
            return Err(CompareError::DuplicateLaw(law));
        }
        laws.push(law);
    }
    if laws.is_empty() {
        return Err(CompareError::NoLaws);
    }
    Ok(laws)
}

/// Options of [`compare`].
#[derive(Debug, Clone)]
pub struct CompareOptions {
    /// The laws, in table order, each at most once.
    pub laws: Vec<LawKind>,
    /// Feature source of every run.
    pub features: FeatureMode,
    /// Where `comparison.csv`, `comparison.md`, the plots and `<law>/` go.
    pub out_dir: PathBuf,
    /// Runs at a time; 0 = the available cores.
    pub workers: usize,
    /// Set to true to end every run at its next frame (stop reason `interrupted`).
    pub interrupt: Option<Arc<AtomicBool>>,
}

/// One law's run.
#[derive(Debug)]
pub struct LawOutcome {
    /// The law.
    pub law: LawKind,
    /// What its run produced, or why it could not run.
    pub run: Result<RunOutput, RunError>,
}

/// What [`compare`] produced.
#[derive(Debug)]
pub struct Comparison {
    /// One outcome per law, in the order asked.
    pub outcomes: Vec<LawOutcome>,
    /// One table row per law, same order.
    pub rows: Vec<ComparisonRow>,
    /// The comparison files written (not the per-law ones).
    pub files: Vec<PathBuf>,
}

/// Run `scenario` under each law of `opts` and write the comparison.
pub fn compare(
    scenario: &Scenario,
    base_dir: &Path,
    opts: &CompareOptions,
) -> Result<Comparison, CompareError> {
    if opts.laws.is_empty() {
        return Err(CompareError::NoLaws);
    }
    for (i, law) in opts.laws.iter().enumerate() {
        if opts.laws[..i].contains(law) {
            return Err(CompareError::DuplicateLaw(*law));
        }
    }
    let dir = &opts.out_dir;
    // One writer and one kind, held until the comparison is written (each law's run takes
    // its own folder inside this one).
    let _lock = claim(dir, FolderKind::Comparison)?;
    let outcomes = run_laws(scenario, base_dir, opts);
    let rows: Vec<ComparisonRow> = outcomes
        .iter()
        .map(|o| comparison_row(scenario, o))
        .collect();
    let mut files = vec![dir.join("comparison.csv"), dir.join("comparison.md")];
    write_comparison_csv(&files[0], &rows)?;
    write_comparison_markdown(&files[1], &rows)?;
    let mut plots = Vec::new();
    if scenario.output.plots {
        plots = write_plots(scenario, dir, &outcomes)?;
        files.extend(plots.iter().cloned());
    }
    let captions = [
        "translation and rotation errors of every law (log scale)",
        "every law's camera path, from above and from the side",
        "every law's feature trajectories in the image",
    ];
    let page = ComparisonPage {
        description: if scenario.description.is_empty() {
            scenario.origin().to_string()
        } else {
            scenario.description.clone()
        },
        plots: captions.iter().map(|c| c.to_string()).zip(plots).collect(),
        law_dirs: opts
            .laws
            .iter()
            .map(|l| (l.name().to_string(), PathBuf::from(l.name())))
            .collect(),
    };
    files.push(write_comparison_page(dir, &rows, &page)?);
    mark_folder(dir, FolderKind::Comparison, &files)?;
    Ok(Comparison {
        outcomes,
        rows,
        files,
    })
}

/// Each law's run, `opts.workers` at a time, results in the order of `opts.laws`.
fn run_laws(scenario: &Scenario, base_dir: &Path, opts: &CompareOptions) -> Vec<LawOutcome> {
    let n = opts.laws.len();
    let cores = std::thread::available_parallelism().map_or(1, |c| c.get());
    let workers = match opts.workers {
        0 => cores,
        w => w,
    }
    .clamp(1, n);
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<LawOutcome>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                let Some(&law) = opts.laws.get(i) else {
                    break;
                };
                let outcome = run_law(scenario, base_dir, law, opts);
                if let Ok(mut s) = slots.lock() {
                    s[i] = Some(outcome);
                }
            });
        }
    });
    let slots = slots.into_inner().unwrap_or_else(|p| p.into_inner());
    slots
        .into_iter()
        .zip(&opts.laws)
        .map(|(slot, &law)| {
            slot.unwrap_or_else(|| LawOutcome {
                law,
                run: Err(RunError::Worker(format!("law {law}"))),
            })
        })
        .collect()
}

fn run_law(
    scenario: &Scenario,
    base_dir: &Path,
    law: LawKind,
    opts: &CompareOptions,
) -> LawOutcome {
    let mut s = scenario.clone();
    s.control.law = law;
    let run = run_scenario(
        &s,
        base_dir,
        &RunOptions {
            out_dir: Some(opts.out_dir.join(law.name())),
            frames: false,
            animation: false,
            features: opts.features,
            interrupt: opts.interrupt.clone(),
        },
    );
    LawOutcome { law, run }
}

fn stop_reason_name(out: &RunOutput) -> String {
    serde_json::to_value(out.summary.stop_reason)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_else(|| "unknown".to_string())
}

/// The table row of one outcome.
pub fn comparison_row(scenario: &Scenario, outcome: &LawOutcome) -> ComparisonRow {
    let law = outcome.law;
    let out = match &outcome.run {
        Ok(out) => out,
        Err(e) => return failed_row(law, e),
    };
    let m = &out.summary;
    let intr = scenario.camera.intrinsics();
    let estimates = LawConfig {
        kind: law,
        depth_source: scenario.control.depth_source,
        ..LawConfig::default()
    }
    .uses_estimate();
    ComparisonRow {
        law: law.name().into(),
        converged: m.converged,
        stop_reason: stop_reason_name(out),
        time_to_1mm_s: m.time_to_1mm_s,
        time_to_0_1deg_s: m.time_to_0_1deg_s,
        final_translation_error_mm: m.final_translation_error_mm,
        final_rotation_error_deg: m.final_rotation_error_deg,
        final_image_error_px: is_regulation(&out.desired_positions)
            .then(|| final_image_error_px(&out.rows, &out.desired_features))
            .flatten(),
        camera_path_length_m: (!out.camera_positions.is_empty())
            .then(|| path_length(&out.camera_positions)),
        straight_line_m: straight_line(&out.camera_positions, &out.desired_positions),
        max_speed_m_s: max_norm(&out.rows, |r| {
            [r.twist_real[0], r.twist_real[1], r.twist_real[2]]
        }),
        max_angular_speed_rad_s: max_norm(&out.rows, |r| {
            [r.twist_real[3], r.twist_real[4], r.twist_real[5]]
        }),
        min_feature_margin_px: min_feature_margin_px(&out.rows, intr.width, intr.height),
        depth_relative_error: m.depth_relative_error.filter(|_| estimates),
        message: out.stop_message.clone(),
    }
}

fn failed_row(law: LawKind, e: &RunError) -> ComparisonRow {
    let message = crate::error_text::one_line(e);
    // One line per row: a multi-line message (a list of problems) joined with "; ".
    let message = message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ");
    ComparisonRow {
        law: law.name().into(),
        converged: false,
        stop_reason: "pipeline-failed".into(),
        time_to_1mm_s: None,
        time_to_0_1deg_s: None,
        final_translation_error_mm: None,
        final_rotation_error_deg: None,
        final_image_error_px: None,
        camera_path_length_m: None,
        straight_line_m: None,
        max_speed_m_s: None,
        max_angular_speed_rad_s: None,
        min_feature_margin_px: None,
        depth_relative_error: None,
        message,
    }
}

fn write_plots(
    scenario: &Scenario,
    dir: &Path,
    outcomes: &[LawOutcome],
) -> Result<Vec<PathBuf>, CompareError> {
    let ok: Vec<(LawKind, &RunOutput)> = outcomes
        .iter()
        .filter_map(|o| o.run.as_ref().ok().map(|r| (o.law, r)))
        .collect();
    let traces: Vec<LawTrace<'_>> = ok
        .iter()
        .map(|(law, r)| LawTrace {
            law: law.name(),
            rows: &r.rows,
            camera_positions: &r.camera_positions,
        })
        .collect();
    let first = ok.first().map(|(_, r)| *r);
    let intr = scenario.camera.intrinsics();
    let inputs = ComparisonPlotInputs {
        desired_positions: first
            .map(|r| r.desired_positions.clone())
            .unwrap_or_default(),
        desired_features: first
            .map(|r| r.desired_features.clone())
            .unwrap_or_default(),
        image_size: (intr.width, intr.height),
    };
    Ok(write_comparison_plots(
        dir,
        &traces,
        &inputs,
        &PlotOptions::default(),
    )?)
}

/// True when the desired camera does not move (every desired position is the first).
pub fn is_regulation(desired_positions: &[[f64; 3]]) -> bool {
    desired_positions
        .first()
        .is_some_and(|d0| desired_positions.iter().all(|d| d == d0))
}

/// Length of a polyline, metres.
pub fn path_length(positions: &[[f64; 3]]) -> f64 {
    positions
        .windows(2)
        .map(|w| dist3(&w[0], &w[1]))
        .filter(|d| d.is_finite())
        .sum()
}

fn dist3(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Distance from the first camera position to the last desired position.
pub fn straight_line(camera: &[[f64; 3]], desired: &[[f64; 3]]) -> Option<f64> {
    let d = dist3(camera.first()?, desired.last()?);
    d.is_finite().then_some(d)
}

fn max_norm(rows: &[TelemetryRow], part: impl Fn(&TelemetryRow) -> [f64; 3]) -> Option<f64> {
    rows.iter()
        .map(|r| {
            let v = part(r);
            (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
        })
        .filter(|v| v.is_finite())
        .reduce(f64::max)
}

/// The closest any detected feature came to the image border over the run, pixels (the
/// image spans −0.5 … width − 0.5 with pixel centres at integers).
pub fn min_feature_margin_px(rows: &[TelemetryRow], width: u32, height: u32) -> Option<f64> {
    let (w, h) = (width as f64, height as f64);
    rows.iter()
        .flat_map(|r| r.features.iter().flatten())
        .filter(|p| p[0].is_finite() && p[1].is_finite())
        .map(|p| {
            (p[0] + 0.5)
                .min(w - 0.5 - p[0])
                .min(p[1] + 0.5)
                .min(h - 0.5 - p[1])
        })
        .reduce(f64::min)
}

/// The largest distance of a feature from its desired pixel at the last frame where
/// every feature was seen.
pub fn final_image_error_px(rows: &[TelemetryRow], desired: &[[f64; 2]]) -> Option<f64> {
    let last = rows
        .iter()
        .rev()
        .find(|r| !r.features.is_empty() && r.features.iter().all(Option::is_some))?;
    if last.features.len() != desired.len() {
        return None;
    }
    last.features
        .iter()
        .flatten()
        .zip(desired)
        .map(|(p, d)| ((p[0] - d[0]).powi(2) + (p[1] - d[1]).powi(2)).sqrt())
        .filter(|e| e.is_finite())
        .reduce(f64::max)
}

/// The largest distance, in pixels, of any feature's image trajectory from the straight
/// segment joining its first pixel to its desired pixel (0 for perfectly straight paths).
pub fn image_line_deviation_px(rows: &[TelemetryRow], desired: &[[f64; 2]]) -> Option<f64> {
    let mut worst: Option<f64> = None;
    for (i, end) in desired.iter().enumerate() {
        let path: Vec<[f64; 2]> = rows
            .iter()
            .filter_map(|r| r.features.get(i).copied().flatten())
            .collect();
        let Some(start) = path.first() else {
            continue;
        };
        for p in &path {
            let d = segment_distance(p, start, end);
            worst = Some(worst.map_or(d, |w| w.max(d)));
        }
    }
    worst
}

fn segment_distance(p: &[f64; 2], a: &[f64; 2], b: &[f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let s = if len2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p[0] - a[0] - s * dx).powi(2) + (p[1] - a[1] - s * dy).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows_with(features: &[Vec<Option<[f64; 2]>>]) -> Vec<TelemetryRow> {
        features
            .iter()
            .enumerate()
            .map(|(k, f)| TelemetryRow {
                t: k as f64,
                features: f.clone(),
                twist_real: [0.3, 0.4, 0.0, 0.0, 0.0, -2.0 * k as f64],
                ..Default::default()
            })
            .collect()
    }

    #[test]
    fn law_lists_parse_with_clear_errors() {
        assert_eq!(
            parse_laws("paper,classic-2.5d, ibvs,pbvs").unwrap(),
            LawKind::ALL.to_vec()
        );
        let e = parse_laws("paper,ibs").unwrap_err().to_string();
        assert!(e.contains("`ibs`") && e.contains("classic-2.5d"), "{e}");
        assert!(matches!(
            parse_laws("pbvs,pbvs"),
            Err(CompareError::DuplicateLaw(LawKind::Pbvs))
        ));
        assert!(matches!(parse_laws(" , "), Err(CompareError::NoLaws)));
    }

    #[test]
    fn path_metrics_on_known_geometry() {
        // A right angle of legs 3 and 4: length 7, straight line 5.
        let p = [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 4.0, 0.0]];
        assert!((path_length(&p) - 7.0).abs() < 1e-12);
        assert_eq!(straight_line(&p, &[[3.0, 4.0, 0.0]]), Some(5.0));
        assert_eq!(straight_line(&[], &[[3.0, 4.0, 0.0]]), None);
        assert!(is_regulation(&[[1.0, 2.0, 3.0]; 3]));
        assert!(!is_regulation(&p));
        assert!(!is_regulation(&[]));
    }

    #[test]
    fn image_metrics_on_known_tracks() {
        // Feature 0 goes (100, 100) → (110, 105) → (120, 100): 5 px off the straight line
        // to its desired pixel (120, 100). Feature 1 is lost in the last frame.
        let rows = rows_with(&[
            vec![Some([100.0, 100.0]), Some([10.0, 470.0])],
            vec![Some([110.0, 105.0]), Some([20.0, 460.0])],
            vec![Some([120.0, 100.0]), None],
        ]);
        let desired = [[120.0, 100.0], [30.0, 450.0]];
        assert!((image_line_deviation_px(&rows, &desired).unwrap() - 5.0).abs() < 1e-12);
        // Last frame with every feature: the second one, errors √(10²+5²) and √(10²+10²).
        let e = final_image_error_px(&rows, &desired).unwrap();
        assert!((e - 200f64.sqrt()).abs() < 1e-12, "{e}");
        // Closest to a border: feature 1 at v = 470 in a 480-high image: 9.5 px.
        assert!((min_feature_margin_px(&rows, 640, 480).unwrap() - 9.5).abs() < 1e-12);
        assert_eq!(min_feature_margin_px(&[], 640, 480), None);
        assert!(
            (max_norm(&rows, |r| [r.twist_real[0], r.twist_real[1], 0.0]).unwrap() - 0.5).abs()
                < 1e-12
        );
        assert_eq!(max_norm(&rows, |r| [0.0, 0.0, r.twist_real[5]]), Some(4.0));
    }
}
