//! `runs.csv`: one row per run, appended and flushed as runs finish, rewritten sorted by id
//! when the sweep completes; read back to resume and to merge shards.

use super::ordered::{struct_fields, OrderedMap};
use super::SweepError;
use crate::report::Summary;
use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::path::{Path, PathBuf};

/// The id column.
pub const ID: &str = "id";
/// The error column (empty for runs that returned a summary).
pub const ERROR: &str = "error";
/// The stop reason column, and its value for a run whose pipeline returned an error.
pub const STOP_REASON: &str = "stop_reason";
/// `stop_reason` of a run that returned an error.
pub const PIPELINE_FAILED: &str = "pipeline-failed";

/// Whether a column measures wall-clock time (differs between otherwise identical runs).
pub fn is_timing_column(name: &str) -> bool {
    name == "wall_time_s" || name == "realtime_factor" || name.starts_with("stage_times_s")
}

/// One row: the run id and its cells by column (parameters, summary keys, error).
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// Run id.
    pub id: u64,
    /// `(column, cell)`; an absent column is an empty cell.
    pub cells: Vec<(String, String)>,
}

impl RunRecord {
    /// The record of a run that returned a summary: every summary key, nested objects
    /// flattened to `parent.child`, `null` as an empty cell.
    pub fn from_summary(
        id: u64,
        params: &[(String, String)],
        summary: &Summary,
    ) -> Result<RunRecord, SweepError> {
        let text = serde_json::to_string(summary).map_err(SweepError::Summary)?;
        let map: OrderedMap<serde_json::Value> =
            serde_json::from_str(&text).map_err(SweepError::Summary)?;
        let mut cells = params.to_vec();
        for (k, v) in &map.0 {
            flatten_json(k, v, &mut cells);
        }
        Ok(RunRecord { id, cells })
    }

    /// The record of a run whose pipeline returned an error.
    pub fn failed(id: u64, params: &[(String, String)], error: &str, wall_time_s: f64) -> Self {
        let mut cells = params.to_vec();
        cells.push(("converged".into(), "false".into()));
        cells.push((STOP_REASON.into(), PIPELINE_FAILED.into()));
        cells.push(("wall_time_s".into(), wall_time_s.to_string()));
        // One record per line: the error chain on one line.
        let error = error.split_whitespace().collect::<Vec<_>>().join(" ");
        cells.push((ERROR.into(), error));
        RunRecord { id, cells }
    }

    /// The cell of a column (`None` when absent or empty).
    pub fn get(&self, column: &str) -> Option<&str> {
        self.cells
            .iter()
            .find(|(k, _)| k == column)
            .map(|(_, v)| v.as_str())
            .filter(|v| !v.is_empty())
    }

    /// A number in a column (`None` when absent, empty or not a number).
    pub fn number(&self, column: &str) -> Option<f64> {
        self.get(column).and_then(|v| v.parse().ok())
    }
}

fn flatten_json(key: &str, value: &serde_json::Value, out: &mut Vec<(String, String)>) {
    use serde_json::Value;
    match value {
        Value::Object(m) => {
            for (k, v) in m {
                flatten_json(&format!("{key}.{k}"), v, out);
            }
        }
        Value::Null => out.push((key.to_string(), String::new())),
        Value::String(s) => out.push((key.to_string(), s.clone())),
        other => out.push((key.to_string(), other.to_string())),
    }
}

/// The column order of a table: `id`, the parameters, the summary keys in the order
/// [`Summary`] declares them (nested keys under their parent; unknown keys after, by name),
/// then `error`. Depends only on the set of columns present, not on the order runs finished.
pub fn canonical_header<'a>(
    params: &[String],
    records: impl IntoIterator<Item = &'a RunRecord>,
) -> Vec<String> {
    let declared = struct_fields::<Summary>().unwrap_or(&[]);
    let rank = |col: &str| {
        let top = col.split('.').next().unwrap_or(col);
        declared
            .iter()
            .position(|f| *f == top)
            .unwrap_or(declared.len())
    };
    let mut rest: Vec<String> = Vec::new();
    for r in records {
        for (k, _) in &r.cells {
            if k != ID && k != ERROR && !params.contains(k) && !rest.contains(k) {
                rest.push(k.clone());
            }
        }
    }
    rest.sort_by(|a, b| rank(a).cmp(&rank(b)).then_with(|| a.cmp(b)));
    let mut header = vec![ID.to_string()];
    header.extend(params.iter().cloned());
    header.extend(rest);
    header.push(ERROR.to_string());
    header
}

fn csv_err(path: &Path, source: csv::Error) -> SweepError {
    SweepError::CsvFile {
        path: path.to_path_buf(),
        source,
    }
}

fn write_err(path: &Path, source: std::io::Error) -> SweepError {
    SweepError::Write {
        path: path.to_path_buf(),
        source,
    }
}

fn record_cells<'a>(r: &'a RunRecord, header: &'a [String]) -> Vec<String> {
    header
        .iter()
        .map(|h| {
            if h == ID {
                r.id.to_string()
            } else {
                r.cells
                    .iter()
                    .find(|(k, _)| k == h)
                    .map_or_else(String::new, |(_, v)| v.clone())
            }
        })
        .collect()
}

/// Write `records` (sorted by id) under `header` to `path` atomically (temporary file,
/// then rename).
pub fn write_table(
    path: &Path,
    header: &[String],
    records: &BTreeMap<u64, RunRecord>,
) -> Result<(), SweepError> {
    let tmp = path.with_extension("csv.tmp");
    {
        let file = File::create(&tmp).map_err(|e| write_err(&tmp, e))?;
        let mut w = csv::Writer::from_writer(file);
        w.write_record(header).map_err(|e| csv_err(&tmp, e))?;
        for r in records.values() {
            w.write_record(record_cells(r, header))
                .map_err(|e| csv_err(&tmp, e))?;
        }
        w.flush().map_err(|e| write_err(&tmp, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| write_err(path, e))
}

/// Read a run table (empty cells kept, so the columns survive). A last line without its newline (a sweep killed while writing it) is
/// dropped, and so is the file's tail after it when `truncate` is set, so appending can go
/// on. Missing file: empty table.
pub fn read_table(
    path: &Path,
    truncate: bool,
) -> Result<(Vec<String>, BTreeMap<u64, RunRecord>), SweepError> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Ok((Vec::new(), BTreeMap::new()))
        }
        Err(source) => {
            return Err(SweepError::Read {
                path: path.to_path_buf(),
                source,
            })
        }
    };
    let complete = bytes.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1);
    if truncate && complete < bytes.len() {
        let f = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(|e| write_err(path, e))?;
        f.set_len(complete as u64).map_err(|e| write_err(path, e))?;
    }
    let mut rd = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(&bytes[..complete]);
    let header: Vec<String> = rd
        .headers()
        .map_err(|e| csv_err(path, e))?
        .iter()
        .map(str::to_string)
        .collect();
    if !bytes[..complete].is_empty() && header.first().map(String::as_str) != Some(ID) {
        return Err(SweepError::Csv {
            path: path.to_path_buf(),
            reason: format!("the first column must be `{ID}`"),
        });
    }
    let mut records = BTreeMap::new();
    for (i, row) in rd.records().enumerate() {
        let row = row.map_err(|e| csv_err(path, e))?;
        let line = i + 2;
        let id: u64 = row
            .get(0)
            .and_then(|v| v.parse().ok())
            .ok_or_else(|| SweepError::Csv {
                path: path.to_path_buf(),
                reason: format!("line {line}: `{}` is not a run id", &row[0]),
            })?;
        let cells = header
            .iter()
            .zip(row.iter())
            .skip(1)
            .map(|(k, v)| (k.clone(), v.to_string()))
            .collect();
        if records.insert(id, RunRecord { id, cells }).is_some() {
            return Err(SweepError::Csv {
                path: path.to_path_buf(),
                reason: format!("line {line}: run {id} is recorded twice"),
            });
        }
    }
    Ok((header, records))
}

/// The run table of a sweep in progress: the records so far and the file they are appended
/// to, one flushed line per run.
pub struct RunTable {
    path: PathBuf,
    params: Vec<String>,
    header: Vec<String>,
    records: BTreeMap<u64, RunRecord>,
    file: Option<csv::Writer<File>>,
}

impl RunTable {
    /// Open `path`, keeping the runs already recorded (see [`read_table`]).
    pub fn open(path: &Path, params: Vec<String>) -> Result<RunTable, SweepError> {
        let (header, records) = read_table(path, true)?;
        if let Some(missing) = params
            .iter()
            .find(|p| !header.is_empty() && !header.contains(p))
        {
            return Err(SweepError::Csv {
                path: path.to_path_buf(),
                reason: format!("no column `{missing}`: the table is from another sweep"),
            });
        }
        Ok(RunTable {
            path: path.to_path_buf(),
            params,
            header,
            records,
            file: None,
        })
    }

    /// The runs recorded so far.
    pub fn records(&self) -> &BTreeMap<u64, RunRecord> {
        &self.records
    }

    /// Record a run: append its line (or, when it brings new columns, rewrite the file with
    /// the wider header) and flush.
    pub fn insert(&mut self, record: RunRecord) -> Result<(), SweepError> {
        let id = record.id;
        let widens = record.cells.iter().any(|(k, _)| !self.header.contains(k));
        self.records.insert(id, record);
        if widens || self.header.is_empty() {
            self.file = None;
            self.header = canonical_header(&self.params, self.records.values());
            return write_table(&self.path, &self.header, &self.records);
        }
        if self.file.is_none() {
            let f = OpenOptions::new()
                .append(true)
                .open(&self.path)
                .map_err(|e| write_err(&self.path, e))?;
            self.file = Some(csv::Writer::from_writer(f));
        }
        let (path, header) = (&self.path, &self.header);
        let w = self
            .file
            .as_mut()
            .ok_or_else(|| write_err(path, std::io::ErrorKind::NotFound.into()))?;
        w.write_record(record_cells(&self.records[&id], header))
            .map_err(|e| csv_err(path, e))?;
        w.flush().map_err(|e| write_err(path, e))
    }

    /// Rewrite the file sorted by id under the canonical header; returns the records.
    pub fn finish(mut self) -> Result<BTreeMap<u64, RunRecord>, SweepError> {
        self.file = None;
        let header = canonical_header(&self.params, self.records.values());
        write_table(&self.path, &header, &self.records)?;
        Ok(self.records)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn tmp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("hs-table-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d.join("runs.csv")
    }

    fn rec(id: u64, cells: &[(&str, &str)]) -> RunRecord {
        RunRecord {
            id,
            cells: cells
                .iter()
                .map(|(k, v)| (k.to_string(), v.to_string()))
                .collect(),
        }
    }

    #[test]
    fn header_order_follows_the_summary_declaration() {
        let params = vec!["a.b".to_string()];
        let r1 = rec(
            1,
            &[("a.b", "1"), ("wall_time_s", "0.1"), ("converged", "true")],
        );
        let r2 = rec(0, &[("zz_new", "x"), ("scenario", "s"), ("error", "e")]);
        let h = canonical_header(&params, [&r1, &r2]);
        assert_eq!(
            h,
            [
                "id",
                "a.b",
                "scenario",
                "converged",
                "wall_time_s",
                "zz_new",
                "error"
            ]
        );
        assert_eq!(h, canonical_header(&params, [&r2, &r1]));
    }

    #[test]
    fn appends_widen_and_a_torn_last_line_is_dropped() {
        let p = tmp("torn");
        let params = vec!["k".to_string()];
        let mut t = RunTable::open(&p, params.clone()).unwrap();
        t.insert(rec(3, &[("k", "a,b"), ("converged", "false")]))
            .unwrap();
        t.insert(rec(
            1,
            &[("k", "c"), ("converged", "true"), ("frames", "9")],
        ))
        .unwrap();
        t.insert(rec(2, &[("k", "d"), ("converged", "true")]))
            .unwrap();
        drop(t);
        let mut f = OpenOptions::new().append(true).open(&p).unwrap();
        f.write_all(b"4,half-writ").unwrap();
        drop(f);
        let t = RunTable::open(&p, params.clone()).unwrap();
        assert_eq!(t.records().keys().copied().collect::<Vec<_>>(), [1, 2, 3]);
        assert_eq!(t.records()[&3].get("k"), Some("a,b"));
        assert_eq!(t.records()[&1].number("frames"), Some(9.0));
        assert!(!std::fs::read_to_string(&p).unwrap().contains("half"));
        let all = t.finish().unwrap();
        assert_eq!(all.len(), 3);
        let text = std::fs::read_to_string(&p).unwrap();
        let ids: Vec<&str> = text.lines().skip(1).map(|l| &l[..1]).collect();
        assert_eq!(ids, ["1", "2", "3"]);
        assert!(text.starts_with("id,k,converged,frames,error\n"), "{text}");
    }

    #[test]
    fn nested_summary_objects_flatten_to_dotted_columns() {
        let v: serde_json::Value = serde_json::from_str(
            r#"{"stage_times_s": {"physics": 0.5, "features": 1.25}, "x": null, "ok": true, "r": "converged"}"#,
        )
        .unwrap();
        let mut out = Vec::new();
        for (k, v) in v.as_object().unwrap() {
            flatten_json(k, v, &mut out);
        }
        let get = |k: &str| out.iter().find(|(c, _)| c == k).map(|(_, v)| v.as_str());
        assert_eq!(get("stage_times_s.physics"), Some("0.5"));
        assert_eq!(get("stage_times_s.features"), Some("1.25"));
        assert_eq!(get("x"), Some(""));
        assert_eq!(get("ok"), Some("true"));
        assert_eq!(get("r"), Some("converged"));
        assert_eq!(get("stage_times_s"), None);
    }

    #[test]
    fn failed_runs_are_one_line() {
        let r = RunRecord::failed(5, &[], "renderer:\n  no adapter", 0.5);
        assert_eq!(r.get(STOP_REASON), Some(PIPELINE_FAILED));
        assert_eq!(r.get(ERROR), Some("renderer: no adapter"));
        assert!(is_timing_column("wall_time_s") && is_timing_column("stage_times_s.physics"));
        assert!(!is_timing_column("time_to_1mm_s"));
    }
}
