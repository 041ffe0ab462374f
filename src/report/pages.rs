//! `report.html`: the page of a run, of a comparison of laws and of a sweep, each one
//! self-contained file ([`super::html::Page`]) in the folder it describes.

use super::html::{number_cell, Page};
use super::{unit_of_key, ComparisonRow, ReportError, Summary, COMPARISON_COLUMNS};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// The name of the page in every folder that has one.
pub const REPORT_PAGE: &str = "report.html";

/// What a run's page shows besides its summary.
#[derive(Debug, Clone, Default)]
pub struct RunPage {
    /// The scenario's description.
    pub description: String,
    /// The scenario as TOML, shown folded; empty for none.
    pub scenario_text: String,
    /// The plots written, each `(caption, file)`, in order.
    pub plots: Vec<(String, PathBuf)>,
    /// `animation.gif`, when written.
    pub animation: Option<PathBuf>,
    /// Files beside the page to link to (relative names).
    pub links: Vec<String>,
}

/// The keys of a serialised struct in the order its fields are declared (`serde_json`'s
/// map sorts them): read off the pretty-printed text, whose top-level keys are indented
/// by two spaces.
fn declared_order(pretty: &str) -> Vec<String> {
    pretty
        .lines()
        .filter_map(|l| l.strip_prefix("  \""))
        .filter_map(|l| l.split_once('"').map(|(k, _)| k.to_string()))
        .collect()
}

/// A JSON value as a table cell.
fn cell(v: &Value) -> String {
    match v {
        Value::Null => "-".into(),
        Value::Bool(b) => if *b { "yes" } else { "no" }.into(),
        Value::Number(n) => number_cell(n.as_f64()),
        Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// The rows (quantity, value, unit) of a summary, nested objects (the stage times)
/// flattened as `outer.inner`.
pub fn summary_rows(summary: &Summary) -> Vec<Vec<String>> {
    let pretty = serde_json::to_string_pretty(summary).unwrap_or_default();
    let Ok(Value::Object(map)) = serde_json::to_value(summary) else {
        return Vec::new();
    };
    let mut rows = Vec::new();
    for key in declared_order(&pretty) {
        match map.get(&key) {
            Some(Value::Object(inner)) => {
                let unit = unit_of_key(&key).unwrap_or("");
                for (k, v) in inner {
                    rows.push(vec![format!("{key}.{k}"), cell(v), unit.to_string()]);
                }
            }
            Some(v) => {
                let unit = unit_of_key(&key).unwrap_or("");
                rows.push(vec![key.clone(), cell(v), unit.to_string()]);
            }
            None => {}
        }
    }
    rows
}

fn header(cells: &[&str]) -> Vec<String> {
    cells.iter().map(|c| c.to_string()).collect()
}

/// Write a run's page into `dir` (`report.html`): the description and how the run ended,
/// the summary with units, the animation, every plot, and the scenario.
pub fn write_run_page(
    dir: &Path,
    summary: &Summary,
    run: &RunPage,
) -> Result<PathBuf, ReportError> {
    let title = if run.description.is_empty() {
        "homography-servo run".to_string()
    } else {
        format!("homography-servo run: {}", run.description)
    };
    let mut page = Page::new(&title);
    page.paragraph(&format!("scenario: {}", summary.scenario), None);
    let (verdict, class) = if summary.converged {
        ("converged", "good")
    } else {
        ("did not converge", "bad")
    };
    page.paragraph(&format!("{verdict}: {}", summary.stop_message), Some(class));
    page.heading("summary").table(
        &header(&["quantity", "value", "unit"]),
        &summary_rows(summary),
    );
    if let Some(a) = &run.animation {
        page.heading("animation");
        page.image("the camera view (features, desired positions, trails), the outside view and the errors", a)?;
    }
    if !run.plots.is_empty() {
        page.heading("plots");
        for (caption, file) in &run.plots {
            page.image(caption, file)?;
        }
    }
    if !run.links.is_empty() {
        page.heading("files");
        let links: Vec<(String, String)> =
            run.links.iter().map(|l| (l.clone(), l.clone())).collect();
        page.links(&links);
    }
    if !run.scenario_text.is_empty() {
        page.folded_text("scenario (as run)", &run.scenario_text);
    }
    let path = dir.join(REPORT_PAGE);
    page.write(&path)?;
    Ok(path)
}

/// What a comparison's page shows besides its rows.
#[derive(Debug, Clone, Default)]
pub struct ComparisonPage {
    /// The scenario's description.
    pub description: String,
    /// The overlaid plots, each `(caption, file)`.
    pub plots: Vec<(String, PathBuf)>,
    /// Each law's folder (relative to the page), in table order: its page is linked and
    /// its animation shown beside the others' when there is one.
    pub law_dirs: Vec<(String, PathBuf)>,
}

/// The comparison table turned on its side: one row per quantity (with its unit), one
/// column per law.
pub fn comparison_columns(rows: &[ComparisonRow]) -> (Vec<String>, Vec<Vec<String>>) {
    let mut head = header(&["quantity", "unit"]);
    head.extend(rows.iter().map(|r| r.law.clone()));
    let values: Vec<Value> = rows
        .iter()
        .map(|r| serde_json::to_value(r).unwrap_or(Value::Null))
        .collect();
    let table = COMPARISON_COLUMNS[1..]
        .iter()
        .map(|col| {
            let mut cells = vec![col.to_string(), unit_of_key(col).unwrap_or("").to_string()];
            cells.extend(
                values
                    .iter()
                    .map(|v| cell(v.get(*col).unwrap_or(&Value::Null))),
            );
            cells
        })
        .collect();
    (head, table)
}

/// Write a comparison's page into `dir`: the laws side by side (a column each), the
/// overlaid plots, each law's animation and a link to each law's own page.
pub fn write_comparison_page(
    dir: &Path,
    rows: &[ComparisonRow],
    cmp: &ComparisonPage,
) -> Result<PathBuf, ReportError> {
    let mut page = Page::new(&format!("homography-servo comparison: {}", cmp.description));
    page.paragraph(
        &format!("{} laws on the same scenario and seed", rows.len()),
        None,
    );
    let (head, table) = comparison_columns(rows);
    page.heading("the laws side by side").table(&head, &table);
    if !cmp.plots.is_empty() {
        page.heading("plots");
        for (caption, file) in &cmp.plots {
            page.image(caption, file)?;
        }
    }
    let animations: Vec<(String, PathBuf)> = cmp
        .law_dirs
        .iter()
        .map(|(law, d)| (law.clone(), dir.join(d).join("animation.gif")))
        .filter(|(_, p)| p.is_file())
        .collect();
    if !animations.is_empty() {
        page.heading("animations");
        let side: Vec<(String, &Path)> = animations
            .iter()
            .map(|(l, p)| (l.clone(), p.as_path()))
            .collect();
        page.images_side_by_side(&side)?;
    }
    let links: Vec<(String, String)> = cmp
        .law_dirs
        .iter()
        .filter(|(_, d)| dir.join(d).join(REPORT_PAGE).is_file())
        .map(|(law, d)| {
            (
                format!("{law}: its run's page"),
                format!("{}/{REPORT_PAGE}", d.display()),
            )
        })
        .collect();
    if !links.is_empty() {
        page.heading("each law's run").links(&links);
    }
    let path = dir.join(REPORT_PAGE);
    page.write(&path)?;
    Ok(path)
}

/// Write a sweep's page into `dir`: what was swept, the aggregate table (read back from
/// `aggregate.csv`, each column with its unit) and every plot.
pub fn write_sweep_page(
    dir: &Path,
    title: &str,
    notes: &[String],
    plots: &[PathBuf],
) -> Result<PathBuf, ReportError> {
    let mut page = Page::new(&format!("homography-servo sweep: {title}"));
    for n in notes {
        page.paragraph(n, None);
    }
    let csv_path = dir.join("aggregate.csv");
    let csv_err = |source| ReportError::Csv {
        path: csv_path.clone(),
        source,
    };
    let mut reader = csv::Reader::from_path(&csv_path).map_err(csv_err)?;
    let head: Vec<String> = reader
        .headers()
        .map_err(csv_err)?
        .iter()
        .map(|h| match unit_of_key(h) {
            Some(u) => format!("{h} [{u}]"),
            None => h.to_string(),
        })
        .collect();
    let mut table = Vec::new();
    for rec in reader.records() {
        table.push(rec.map_err(csv_err)?.iter().map(String::from).collect());
    }
    page.heading("aggregate (per grid point: median and 95th percentile)")
        .table(&head, &table);
    if !plots.is_empty() {
        page.heading("plots");
        for p in plots {
            let name = p
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            page.image(&name.replace('_', " "), p)?;
        }
    }
    page.links(&[
        ("every run: runs.csv".into(), "runs.csv".into()),
        ("aggregate.csv".into(), "aggregate.csv".into()),
    ]);
    let path = dir.join(REPORT_PAGE);
    page.write(&path)?;
    Ok(path)
}
