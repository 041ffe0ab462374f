//! Sweeps: many runs of one scenario over a grid of values and seeded random draws, on all
//! cores, resumable, sharded for a cluster and merged, with aggregate tables and plots.
//!
//! A sweep file ([`SweepSpec`]) names a base scenario, fixed overrides, grid axes and random
//! keys. [`run_sweep`] runs the share of the runs a [`Shard`] owns on `jobs` worker threads
//! (each run builds its own pipeline) and writes into the output folder:
//! - `sweep.json`: what the sweep is (its keys, values, the scenario's text, the feature
//!   mode); a folder holds one sweep, so rerunning into it resumes it.
//! - `runs.csv`: one row per run: `id`, every varied parameter, every summary key, `error`.
//!   Rows are appended and flushed as runs finish; at the end the file is rewritten sorted
//!   by id, so it does not depend on the number of workers. Rerunning skips the runs
//!   recorded; a half-written last line is dropped.
//! - `aggregate.csv`, `aggregate.md`: per grid point (draws and seeds pooled) the run
//!   count, failures, converged fraction, median and 95th percentile of each metric.
//! - `plot_<metric>_vs_<axis>.png`: each metric against each numeric grid axis.
//!
//! [`merge_sweeps`] combines shard folders into one, giving the files an unsharded sweep
//! gives.

mod aggregate;
mod ordered;
mod plots;
mod spec;
mod table;

pub use aggregate::{
    aggregate, markdown, metrics_present, quantile, GroupStats, Metric, Missing, METRICS,
};
pub use ordered::{struct_fields, OrderedMap};
pub use plots::write_plots;
pub use spec::{cell, Distribution, GridAxis, RunPlan, SweepSpec, MAX_RUNS, SEED_KEY};
pub use table::{
    canonical_header, is_timing_column, read_table, RunRecord, RunTable, ERROR, ID,
    PIPELINE_FAILED, STOP_REASON,
};

use crate::error_text::one_line as error_chain;
use crate::report::{
    claim as claim_folder, mark_folder, write_sweep_page, FolderKind, ReportError,
};
use crate::scenario::{Scenario, ScenarioError};
use crate::sim::runner::{run_scenario, FeatureMode, RunError, RunOptions};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Errors of sweeps and merges; each names the file, folder or key.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// A file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The sweep file is not valid TOML or does not fit the schema (unknown key, wrong type).
    #[error("{}: {}", path.display(), source.to_string().trim_end())]
    Parse {
        /// The sweep file.
        path: PathBuf,
        /// The TOML/serde error (line, column and key).
        #[source]
        source: toml::de::Error,
    },
    /// A key of the sweep file has an unusable value.
    #[error("{}: `{key}`: {reason}", path.display())]
    Key {
        /// The sweep file.
        path: PathBuf,
        /// The key.
        key: String,
        /// What is wrong.
        reason: String,
    },
    /// A key the sweep sets or varies does not fit the base scenario.
    #[error("{}: `{key}` does not fit the scenario", path.display())]
    Scenario {
        /// The sweep file.
        path: PathBuf,
        /// The key (`scenario` when the scenario itself cannot be loaded).
        key: String,
        /// The scenario's error (boxed: it is large and this path is cold).
        #[source]
        source: Box<ScenarioError>,
    },
    /// A run table is malformed.
    #[error("{}: {reason}", path.display())]
    Csv {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A table could not be read or written as CSV.
    #[error("{}: {source}", path.display())]
    CsvFile {
        /// The file.
        path: PathBuf,
        /// The CSV error.
        #[source]
        source: csv::Error,
    },
    /// A folder's sweep manifest is not one.
    #[error("{}: not a sweep manifest: {source}", path.display())]
    Manifest {
        /// The manifest file.
        path: PathBuf,
        /// The JSON error.
        #[source]
        source: serde_json::Error,
    },
    /// The sweep manifest could not be serialised.
    #[error("cannot serialise {}: {source}", path.display())]
    ManifestJson {
        /// The manifest file.
        path: PathBuf,
        /// The JSON error.
        #[source]
        source: serde_json::Error,
    },
    /// A summary could not be turned into a row.
    #[error("cannot tabulate a run summary: {0}")]
    Summary(#[source] serde_json::Error),
    /// A plot could not be drawn or saved (the error names the file).
    #[error(transparent)]
    Plot(ReportError),
    /// The output folder is a file, in use by another process, or holds results of
    /// another kind.
    #[error(transparent)]
    Folder(ReportError),
    /// `--shard K/N` is malformed.
    #[error("--shard {given}: {reason}")]
    Shard {
        /// As given.
        given: String,
        /// What is wrong.
        reason: String,
    },
    /// A folder to merge is no sweep's.
    #[error("{} is not a sweep folder: it has no {MANIFEST}", dir.display())]
    NotSweep {
        /// The folder.
        dir: PathBuf,
    },
    /// A folder holds results of another sweep.
    #[error("{} holds another sweep: {reason}", dir.display())]
    DifferentSweep {
        /// The folder.
        dir: PathBuf,
        /// What differs.
        reason: String,
    },
    /// Two shard folders disagree about a run.
    #[error("run {id} differs between {} and {} (column `{column}`)", first.display(), second.display())]
    Conflict {
        /// Run id.
        id: u64,
        /// The folders.
        first: PathBuf,
        /// The folders.
        second: PathBuf,
        /// The first column that differs.
        column: String,
    },
    /// `merge` was given no folder.
    #[error("merge needs at least one sweep folder")]
    NoFolders,
}

/// The share of a sweep's runs one process runs: ids with `id mod count == index − 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based shard number (`K` of `K/N`).
    pub index: u64,
    /// Number of shards (`N`).
    pub count: u64,
}

impl Default for Shard {
    fn default() -> Self {
        Shard { index: 1, count: 1 }
    }
}

impl Shard {
    /// Whether run `id` belongs to this shard.
    pub fn contains(&self, id: u64) -> bool {
        id % self.count == self.index - 1
    }
}

impl std::str::FromStr for Shard {
    type Err = SweepError;

    /// `K/N` with `1 ≤ K ≤ N` (Slurm's `$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`).
    fn from_str(s: &str) -> Result<Shard, SweepError> {
        let bad = |reason: &str| SweepError::Shard {
            given: s.to_string(),
            reason: reason.to_string(),
        };
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| bad("expected K/N, e.g. 2/8"))?;
        let k: u64 = k
            .trim()
            .parse()
            .map_err(|_| bad("K is not a whole number"))?;
        let n: u64 = n
            .trim()
            .parse()
            .map_err(|_| bad("N is not a whole number"))?;
        if n == 0 || k == 0 || k > n {
            return Err(bad("need 1 ≤ K ≤ N"));
        }
        Ok(Shard { index: k, count: n })
    }
}

/// Options of [`run_sweep`].
#[derive(Debug, Clone)]
pub struct SweepOptions {
    /// Output folder.
    pub out_dir: PathBuf,
    /// Worker threads (at least 1).
    pub jobs: usize,
    /// The share of runs to run.
    pub shard: Shard,
    /// Feature source of every run.
    pub features: FeatureMode,
    /// Keep each run's own results in `out_dir/runs/<id>/`.
    pub keep_runs: bool,
    /// When set, workers start no further run (runs in flight finish and are recorded).
    pub stop: Arc<AtomicBool>,
}

impl SweepOptions {
    /// All runs, all cores, projected or rendered features, nothing kept.
    pub fn new(out_dir: impl Into<PathBuf>, features: FeatureMode) -> Self {
        SweepOptions {
            out_dir: out_dir.into(),
            jobs: default_jobs(),
            shard: Shard::default(),
            features,
            keep_runs: false,
            stop: Arc::new(AtomicBool::new(false)),
        }
    }
}

/// The number of cores.
pub fn default_jobs() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// What a sweep reports as it goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SweepEvent {
    /// Before the first run.
    Planned {
        /// Runs of the whole sweep.
        total_runs: u64,
        /// Runs of this shard.
        in_shard: u64,
        /// Runs of this shard already recorded (skipped).
        recorded: u64,
        /// Runs to do now.
        pending: u64,
    },
    /// A run was recorded.
    RunDone {
        /// Its id.
        id: u64,
        /// Runs recorded so far in this call.
        done: u64,
        /// Runs to do in this call.
        pending: u64,
        /// Of those done, how many returned an error.
        failed: u64,
    },
}

/// What a sweep did.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepReport {
    /// Runs of the whole sweep.
    pub total_runs: u64,
    /// Runs of this shard.
    pub in_shard: u64,
    /// Runs found recorded and skipped.
    pub skipped: u64,
    /// Runs done by this call.
    pub ran: u64,
    /// Of those, runs whose pipeline returned an error (recorded as `pipeline-failed`).
    pub failed: u64,
    /// Whether every run of the shard is recorded (aggregates are written only then).
    pub complete: bool,
    /// The aggregate table (Markdown), when complete.
    pub aggregate_md: Option<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
    /// Wall time of the runs of this call, seconds.
    pub wall_time_s: f64,
}

/// `sweep.json`: what a sweep folder holds. Folders with equal manifests (apart from the
/// scenario's file name) hold runs of the same sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    /// The base scenario file.
    scenario_file: PathBuf,
    /// Its text when the sweep started.
    scenario_text: String,
    /// `rendered` or `projected`.
    features: String,
    /// Runs of the whole sweep.
    total_runs: u64,
    /// The sweep in canonical TOML ([`SweepSpec::canonical_toml`]).
    sweep: String,
}

const MANIFEST: &str = "sweep.json";
const RUNS: &str = "runs.csv";

fn features_name(f: FeatureMode) -> &'static str {
    match f {
        FeatureMode::Rendered => "rendered",
        FeatureMode::Projected => "projected",
    }
}

impl Manifest {
    fn of(spec: &SweepSpec, features: FeatureMode) -> Result<Manifest, SweepError> {
        let scenario_text =
            std::fs::read_to_string(&spec.scenario_path).map_err(|source| SweepError::Read {
                path: spec.scenario_path.clone(),
                source,
            })?;
        Ok(Manifest {
            scenario_file: spec.scenario_path.clone(),
            scenario_text,
            features: features_name(features).to_string(),
            total_runs: spec.total_runs()?,
            sweep: spec.canonical_toml(),
        })
    }

    /// The sweep a manifest describes (`path` names it in messages).
    fn spec(&self, path: &Path) -> Result<SweepSpec, SweepError> {
        SweepSpec::from_canonical(&self.sweep, &self.scenario_file, path)
    }

    /// What differs from `other`, if anything (the scenario's file name may).
    fn difference(&self, other: &Manifest) -> Option<&'static str> {
        if self.scenario_text != other.scenario_text {
            Some("the base scenario's text differs")
        } else if self.features != other.features {
            Some("the feature mode (rendered / projected) differs")
        } else if self.sweep != other.sweep || self.total_runs != other.total_runs {
            Some("the sweep's keys or values differ")
        } else {
            None
        }
    }

    fn read(dir: &Path) -> Result<Option<Manifest>, SweepError> {
        let path = dir.join(MANIFEST);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(SweepError::Read { path, source }),
        };
        serde_json::from_str(&text)
            .map(Some)
            .map_err(|source| SweepError::Manifest { path, source })
    }

    fn write(&self, dir: &Path) -> Result<(), SweepError> {
        let path = dir.join(MANIFEST);
        let text =
            serde_json::to_string_pretty(self).map_err(|source| SweepError::ManifestJson {
                path: path.clone(),
                source,
            })?;
        std::fs::write(&path, text + "\n").map_err(|source| SweepError::Write { path, source })
    }
}

fn create_dir(dir: &Path) -> Result<(), SweepError> {
    std::fs::create_dir_all(dir).map_err(|source| SweepError::Write {
        path: dir.to_path_buf(),
        source,
    })
}

/// Claim `dir` (already locked) for the sweep of `manifest`: write the manifest, or check
/// the one there.
fn claim(dir: &Path, manifest: &Manifest) -> Result<(), SweepError> {
    match Manifest::read(dir)? {
        Some(m) => match m.difference(manifest) {
            Some(reason) => Err(SweepError::DifferentSweep {
                dir: dir.to_path_buf(),
                reason: reason.to_string(),
            }),
            None => Ok(()),
        },
        None => manifest.write(dir),
    }
}

/// Record the kind of `dir` and the files (names in it) in its folder manifest.
fn mark(dir: &Path, kind: FolderKind, names: &[&str]) -> Result<(), SweepError> {
    let files: Vec<PathBuf> = names.iter().map(PathBuf::from).collect();
    mark_files(dir, kind, &files)
}

fn mark_files(dir: &Path, kind: FolderKind, files: &[PathBuf]) -> Result<(), SweepError> {
    mark_folder(dir, kind, files).map_err(SweepError::Folder)
}

/// Run one planned run on a copy of the base scenario; errors and panics become a
/// `pipeline-failed` record.
fn execute(spec: &SweepSpec, base: &Scenario, plan: &RunPlan, opts: &SweepOptions) -> RunRecord {
    let wall = Instant::now();
    let run = || -> Result<crate::report::Summary, RunError> {
        let mut s = base.clone();
        s.apply_overrides(spec.varied_overrides(plan))?;
        let out_dir = opts
            .keep_runs
            .then(|| opts.out_dir.join("runs").join(plan.id.to_string()));
        let run_opts = RunOptions {
            out_dir,
            frames: false,
            animation: false,
            features: opts.features,
            // Ctrl-C stops the sweep between runs (`opts.stop`), never inside one: an
            // interrupted run would be recorded and not rerun on resume.
            interrupt: None,
        };
        Ok(run_scenario(&s, &s.default_base_dir(), &run_opts)?.summary)
    };
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(run));
    let failed =
        |msg: String| RunRecord::failed(plan.id, &plan.params, &msg, wall.elapsed().as_secs_f64());
    match outcome {
        Ok(Ok(summary)) => RunRecord::from_summary(plan.id, &plan.params, &summary)
            .unwrap_or_else(|e| failed(error_chain(&e))),
        Ok(Err(e)) => failed(error_chain(&e)),
        Err(panic) => {
            let msg = panic
                .downcast_ref::<&str>()
                .map(|s| s.to_string())
                .or_else(|| panic.downcast_ref::<String>().cloned())
                .unwrap_or_else(|| "unknown panic".into());
            failed(format!("the run panicked: {msg}"))
        }
    }
}

/// The state the workers share: the table and the counts.
struct Sink<'a> {
    table: RunTable,
    progress: &'a mut (dyn FnMut(&SweepEvent) + Send),
    done: u64,
    failed: u64,
    pending: u64,
    error: Option<SweepError>,
}

impl Sink<'_> {
    fn record(&mut self, record: RunRecord) {
        let id = record.id;
        if record.get(STOP_REASON) == Some(PIPELINE_FAILED) {
            self.failed += 1;
        }
        if let Err(e) = self.table.insert(record) {
            self.error.get_or_insert(e);
            return;
        }
        self.done += 1;
        (self.progress)(&SweepEvent::RunDone {
            id,
            done: self.done,
            pending: self.pending,
            failed: self.failed,
        });
    }
}

/// Run `pending` on `jobs` threads, each taking the next id in order; records go into the
/// sink as they finish.
fn run_pending(
    spec: &SweepSpec,
    base: &Scenario,
    pending: &[u64],
    opts: &SweepOptions,
    sink: &Mutex<Sink<'_>>,
) {
    let next = AtomicUsize::new(0);
    let failed_write = AtomicBool::new(false);
    let workers = opts.jobs.clamp(1, pending.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                if opts.stop.load(Ordering::SeqCst) || failed_write.load(Ordering::SeqCst) {
                    break;
                }
                let Some(&id) = pending.get(next.fetch_add(1, Ordering::SeqCst)) else {
                    break;
                };
                let record = execute(spec, base, &spec.plan(id), opts);
                let mut s = sink.lock().unwrap_or_else(|p| p.into_inner());
                s.record(record);
                if s.error.is_some() {
                    failed_write.store(true, Ordering::SeqCst);
                }
            });
        }
    });
}

/// Run a sweep (its shard's share), resuming what `opts.out_dir` already holds. Every key
/// is checked against the scenario before any run; a run that returns an error is
/// recorded as `pipeline-failed` and the sweep goes on. `progress` hears of the plan and of
/// every recorded run.
pub fn run_sweep(
    spec: &SweepSpec,
    opts: &SweepOptions,
    progress: &mut (dyn FnMut(&SweepEvent) + Send),
) -> Result<SweepReport, SweepError> {
    let total_runs = spec.total_runs()?;
    if opts.shard.count > total_runs {
        return Err(SweepError::Shard {
            given: format!("{}/{}", opts.shard.index, opts.shard.count),
            reason: format!(
                "the sweep has {total_runs} runs, fewer than the {} shards: some shards would \
                 hold none (use at most {total_runs} shards)",
                opts.shard.count
            ),
        });
    }
    let base = spec.load_and_check()?;
    let manifest = Manifest::of(spec, opts.features)?;
    // One writer and one kind: held until the sweep returns (its runs' folders inside it
    // are written under this lock).
    let _lock = claim_folder(&opts.out_dir, FolderKind::Sweep).map_err(SweepError::Folder)?;
    claim(&opts.out_dir, &manifest)?;
    mark(&opts.out_dir, FolderKind::Sweep, &[MANIFEST, RUNS])?;
    if opts.keep_runs {
        create_dir(&opts.out_dir.join("runs"))?;
    }
    let table = RunTable::open(&opts.out_dir.join(RUNS), spec.param_columns())?;
    let shard_ids: Vec<u64> = (0..total_runs)
        .filter(|&id| opts.shard.contains(id))
        .collect();
    let pending: Vec<u64> = shard_ids
        .iter()
        .copied()
        .filter(|id| !table.records().contains_key(id))
        .collect();
    let skipped = (shard_ids.len() - pending.len()) as u64;
    progress(&SweepEvent::Planned {
        total_runs,
        in_shard: shard_ids.len() as u64,
        recorded: skipped,
        pending: pending.len() as u64,
    });
    let wall = Instant::now();
    let sink = Mutex::new(Sink {
        table,
        progress,
        done: 0,
        failed: 0,
        pending: pending.len() as u64,
        error: None,
    });
    run_pending(spec, &base, &pending, opts, &sink);
    let sink = sink.into_inner().unwrap_or_else(|p| p.into_inner());
    let wall_time_s = wall.elapsed().as_secs_f64();
    if let Some(e) = sink.error {
        return Err(e);
    }
    let (ran, failed) = (sink.done, sink.failed);
    let records = sink.table.finish()?;
    let complete = shard_ids.iter().all(|id| records.contains_key(id));
    let mut files = vec![opts.out_dir.join(MANIFEST), opts.out_dir.join(RUNS)];
    let mut aggregate_md = None;
    if complete {
        let (md, written) = write_summaries(&opts.out_dir, spec, &records)?;
        aggregate_md = Some(md);
        files.extend(written);
    }
    mark_files(&opts.out_dir, FolderKind::Sweep, &files)?;
    Ok(SweepReport {
        total_runs,
        in_shard: shard_ids.len() as u64,
        skipped,
        ran,
        failed,
        complete,
        aggregate_md,
        files,
        wall_time_s,
    })
}

/// Aggregates and plots of the records; returns the Markdown table and the files.
fn write_summaries(
    dir: &Path,
    spec: &SweepSpec,
    records: &BTreeMap<u64, RunRecord>,
) -> Result<(String, Vec<PathBuf>), SweepError> {
    let header = canonical_header(&spec.param_columns(), records.values());
    let metrics = metrics_present(&header);
    let groups = aggregate(spec, records, &metrics);
    let md = aggregate::write_aggregates(dir, spec, &metrics, &groups)?;
    let mut files = vec![dir.join("aggregate.csv"), dir.join("aggregate.md")];
    let plots = write_plots(dir, spec, records, &metrics)?;
    let failed: usize = groups.iter().map(|g| g.failed).sum();
    let notes = [
        format!(
            "base scenario {}; {} runs ({failed} failed), {} grid points × {} draws × {} seeds",
            spec.scenario_path.display(),
            records.len(),
            groups.len(),
            spec.draws,
            spec.seeds.len().max(1)
        ),
        format!(
            "grid: {}",
            spec.grid
                .iter()
                .map(|a| format!("{} ({} values)", a.key, a.values.len()))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    ];
    let base = spec
        .scenario_path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    let keys: Vec<&str> = spec.grid.iter().map(|a| a.key.as_str()).collect();
    let title = if keys.is_empty() {
        format!("{base}, random draws")
    } else {
        format!("{base} over {}", keys.join(" × "))
    };
    let page = write_sweep_page(dir, &title, &notes, &plots).map_err(SweepError::Plot)?;
    files.extend(plots);
    files.push(page);
    Ok((md, files))
}

/// What a merge did.
#[derive(Debug, Clone, PartialEq)]
pub struct MergeReport {
    /// Runs of the whole sweep.
    pub total_runs: u64,
    /// Runs found in the folders.
    pub runs: u64,
    /// Ids of the runs no folder holds (the merged folder can be completed with `sweep`).
    pub missing: Vec<u64>,
    /// The aggregate table (Markdown), when no run is missing.
    pub aggregate_md: Option<String>,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// The first non-timing column where two records of one run differ.
fn conflicting_column(a: &RunRecord, b: &RunRecord) -> Option<String> {
    let cols = a.cells.iter().chain(&b.cells).map(|(k, _)| k);
    cols.filter(|k| !is_timing_column(k))
        .find(|k| a.get(k) != b.get(k))
        .cloned()
}

/// Combine the folders of a sweep's shards into `out`: the same `sweep.json`, `runs.csv`,
/// aggregates and plots an unsharded sweep writes. The folders must hold the same sweep; a
/// run found in two must agree (apart from timing columns). When runs are missing, the
/// merged table and manifest are written (a `sweep` into `out` completes them) and the
/// aggregates are not.
pub fn merge_sweeps(out: &Path, dirs: &[PathBuf]) -> Result<MergeReport, SweepError> {
    let first_dir = dirs.first().ok_or(SweepError::NoFolders)?;
    let read_manifest = |dir: &Path| {
        Manifest::read(dir)?.ok_or_else(|| SweepError::NotSweep {
            dir: dir.to_path_buf(),
        })
    };
    let manifest = read_manifest(first_dir)?;
    let mut records: BTreeMap<u64, (RunRecord, &PathBuf)> = BTreeMap::new();
    for dir in dirs {
        if let Some(reason) = read_manifest(dir)?.difference(&manifest) {
            return Err(SweepError::DifferentSweep {
                dir: dir.clone(),
                reason: format!("{reason} (from {})", first_dir.display()),
            });
        }
        let (_, table) = read_table(&dir.join(RUNS), false)?;
        for (id, r) in table {
            match records.get(&id) {
                Some((seen, from)) => {
                    if let Some(column) = conflicting_column(seen, &r) {
                        return Err(SweepError::Conflict {
                            id,
                            first: from.to_path_buf(),
                            second: dir.clone(),
                            column,
                        });
                    }
                }
                None => {
                    records.insert(id, (r, dir));
                }
            }
        }
    }
    let records: BTreeMap<u64, RunRecord> =
        records.into_iter().map(|(id, (r, _))| (id, r)).collect();
    let spec = manifest.spec(&first_dir.join(MANIFEST))?;
    // One writer and one kind; a folder holding another sweep is refused, not replaced.
    let _lock = claim_folder(out, FolderKind::Merge).map_err(SweepError::Folder)?;
    claim(out, &manifest)?;
    mark(out, FolderKind::Merge, &[MANIFEST, RUNS])?;
    let header = canonical_header(&spec.param_columns(), records.values());
    table::write_table(&out.join(RUNS), &header, &records)?;
    let missing: Vec<u64> = (0..manifest.total_runs)
        .filter(|id| !records.contains_key(id))
        .collect();
    let mut files = vec![out.join(MANIFEST), out.join(RUNS)];
    let mut aggregate_md = None;
    if missing.is_empty() {
        let (md, written) = write_summaries(out, &spec, &records)?;
        aggregate_md = Some(md);
        files.extend(written);
    }
    mark_files(out, FolderKind::Merge, &files)?;
    Ok(MergeReport {
        total_runs: manifest.total_runs,
        runs: records.len() as u64,
        missing,
        aggregate_md,
        files,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_ids() {
        let shards: Vec<Shard> = (1..=3).map(|k| format!("{k}/3").parse().unwrap()).collect();
        for id in 0..30 {
            assert_eq!(shards.iter().filter(|s| s.contains(id)).count(), 1);
        }
        assert!(Shard::default().contains(17));
        for bad in ["0/3", "4/3", "1/0", "2", "a/b", "-1/2"] {
            let e = bad.parse::<Shard>().unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }
}
