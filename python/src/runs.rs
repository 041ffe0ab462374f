//! Whole runs (`run`, `Run`) and the thin wrappers `check`, `sweep`, `compare`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError};
use std::sync::Arc;
use std::time::Duration;

use homography_servo::report::telemetry_columns;
use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{self, FeatureMode, RunOptions, RunOutput};
use homography_servo::study::sweep::{self, Shard, SweepOptions, SweepSpec};
use homography_servo::study::{self, CompareOptions};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::scenario::scenario_arg;
use crate::{convert, describe, run_error, RunError};

/// How often a run in progress looks for Ctrl-C (and other signals) in Python.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// The results of a whole run: its summary, how it ended, its telemetry.
#[pyclass(module = "homography_servo", frozen)]
pub struct Run {
    /// The summary, as in `summary.json` (dict).
    #[pyo3(get)]
    summary: Py<PyDict>,
    /// Why the run ended: "converged", "duration-elapsed", "diverged", "features-lost",
    /// "features-occluded", "pipeline-failed", "interrupted" or "write-failed".
    #[pyo3(get)]
    stop_reason: String,
    /// The stop reason in words.
    #[pyo3(get)]
    stop_message: String,
    /// Whether the run converged (the summary's `converged`).
    #[pyo3(get)]
    converged: bool,
    /// Column name → float64 array, the columns of `telemetry.csv` with its values
    /// (flags 0/1, missing values NaN).
    #[pyo3(get)]
    telemetry: Py<PyDict>,
    /// Files written (with `out`).
    #[pyo3(get)]
    files: Vec<PathBuf>,
    /// The renderer's adapter in words (None with projected features).
    #[pyo3(get)]
    adapter: Option<String>,
}

#[pymethods]
impl Run {
    fn __repr__(&self) -> String {
        format!(
            "Run(stop_reason={:?}, converged={})",
            self.stop_reason,
            if self.converged { "True" } else { "False" }
        )
    }
}

impl Run {
    /// The Python face of a run's output.
    pub fn of(py: Python<'_>, out: &RunOutput) -> PyResult<Self> {
        let summary = convert::json(py, &out.summary)?.cast_into::<PyDict>()?;
        let stop_reason = convert::json(py, &out.summary.stop_reason)?.extract()?;
        let n_features = out.desired_features.len();
        let columns = telemetry_columns(&out.rows, &out.joint_names, n_features)
            .map_err(|e| RunError::new_err(describe(&e)))?;
        Ok(Self {
            summary: summary.unbind(),
            stop_reason,
            stop_message: out.stop_message.clone(),
            converged: out.summary.converged,
            telemetry: convert::columns(py, columns)?.unbind(),
            files: out.files.clone(),
            adapter: out.adapter.clone(),
        })
    }
}

fn features(projected: bool) -> FeatureMode {
    if projected {
        FeatureMode::Projected
    } else {
        FeatureMode::Rendered
    }
}

/// Run a scenario end to end, as `homography-servo run` does (same telemetry, same files
/// with `out`, frame dumps with `frames`). The GIL is released while it runs. Ctrl-C ends
/// the run at its next frame with its results kept (written to `out`), then raises
/// KeyboardInterrupt with the `Run` as its `run` attribute.
#[pyfunction]
#[pyo3(signature = (scenario, *, set = None, projected = false, out = None, frames = false))]
pub fn run(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    set: Option<&Bound<'_, PyAny>>,
    projected: bool,
    out: Option<PathBuf>,
    frames: bool,
) -> PyResult<Run> {
    let s = scenario_arg(scenario, set)?;
    runner::ensure_runtime_dir();
    runner::prefer_inline_rasteriser(&s);
    let interrupt = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        out_dir: out,
        frames,
        features: features(projected),
        interrupt: Some(interrupt.clone()),
    };
    let (done, result) = mpsc::channel();
    let worker = std::thread::spawn(move || {
        let output = runner::run_scenario(&s, &s.default_base_dir(), &opts);
        let _ = done.send(output);
    });
    let (output, signal) = wait_for(py, result, &interrupt);
    let _ = worker.join();
    let output = output.map_err(run_error)?;
    let run = Run::of(py, &output)?;
    match signal {
        None => Ok(run),
        Some(err) => {
            err.value(py).setattr("run", Py::new(py, run)?)?;
            Err(err)
        }
    }
}

/// Wait for the worker's result with the GIL released, looking for signals between
/// waits; the first signal's exception (Ctrl-C: KeyboardInterrupt) sets `interrupt` and is
/// returned with the result of the run it ended.
fn wait_for<T>(
    py: Python<'_>,
    mut result: mpsc::Receiver<Result<T, runner::RunError>>,
    interrupt: &AtomicBool,
) -> (Result<T, runner::RunError>, Option<PyErr>)
where
    T: Send,
{
    let mut signal = None;
    loop {
        // The receiver is not Sync: it goes into the GIL-free closure and comes back.
        let (received, back) = py.detach(move || (result.recv_timeout(SIGNAL_POLL), result));
        result = back;
        match received {
            Ok(r) => return (r, signal),
            Err(RecvTimeoutError::Timeout) => {
                if signal.is_none() {
                    if let Err(e) = py.check_signals() {
                        interrupt.store(true, Ordering::SeqCst);
                        signal = Some(e);
                    }
                }
            }
            Err(RecvTimeoutError::Disconnected) => {
                let stopped = runner::RunError::Worker("the run".into());
                return (Err(stopped), signal);
            }
        }
    }
}

/// Validate a scenario and build its scene without running it, as `homography-servo
/// check` does; returns the notes it prints (robot, reachability, view).
#[pyfunction]
#[pyo3(signature = (scenario, set = None))]
pub fn check(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    set: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<String>> {
    let s = scenario_arg(scenario, set)?;
    py.detach(|| runner::check_scenario(&s, &s.default_base_dir()))
        .map_err(run_error)
}

/// Run a sweep file into `out` (resumable), as `homography-servo sweep` does; returns
/// its report (dict: total_runs, in_shard, skipped, ran, failed, complete, aggregate_md,
/// files, wall_time_s). `shard` is "K/N".
#[pyfunction]
#[pyo3(signature = (file, out, jobs = None, shard = None, projected = false, keep_runs = false))]
pub fn sweep<'py>(
    py: Python<'py>,
    file: PathBuf,
    out: PathBuf,
    jobs: Option<usize>,
    shard: Option<&str>,
    projected: bool,
    keep_runs: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let spec = SweepSpec::from_file(&file).map_err(|e| RunError::new_err(describe(&e)))?;
    let mut opts = SweepOptions::new(&out, features(projected));
    if let Some(j) = jobs {
        if j == 0 {
            return Err(PyValueError::new_err("jobs = 0: need at least one worker"));
        }
        opts.jobs = j;
    }
    if let Some(k) = shard {
        opts.shard = k
            .parse::<Shard>()
            .map_err(|e| PyValueError::new_err(describe(&e)))?;
    }
    opts.keep_runs = keep_runs;
    let report = py
        .detach(|| sweep::run_sweep(&spec, &opts, &mut |_| {}))
        .map_err(|e| RunError::new_err(describe(&e)))?;
    let d = PyDict::new(py);
    d.set_item("total_runs", report.total_runs)?;
    d.set_item("in_shard", report.in_shard)?;
    d.set_item("skipped", report.skipped)?;
    d.set_item("ran", report.ran)?;
    d.set_item("failed", report.failed)?;
    d.set_item("complete", report.complete)?;
    d.set_item("aggregate_md", report.aggregate_md)?;
    d.set_item("files", report.files)?;
    d.set_item("wall_time_s", report.wall_time_s)?;
    Ok(d)
}

/// Run a scenario under each of `laws` ("paper,ibvs" or a list of names) and write the
/// comparison into `out`, as `homography-servo compare` does; returns the comparison
/// table's rows (list of dicts).
#[pyfunction]
#[pyo3(signature = (scenario, laws, out, *, set = None, projected = false))]
pub fn compare<'py>(
    py: Python<'py>,
    scenario: &Bound<'py, PyAny>,
    laws: &Bound<'py, PyAny>,
    out: PathBuf,
    set: Option<&Bound<'py, PyAny>>,
    projected: bool,
) -> PyResult<Bound<'py, PyList>> {
    let s: Scenario = scenario_arg(scenario, set)?;
    let names: String = match laws.extract::<String>() {
        Ok(list) => list,
        Err(_) => laws.extract::<Vec<String>>()?.join(","),
    };
    let laws = study::parse_laws(&names).map_err(|e| PyValueError::new_err(describe(&e)))?;
    runner::ensure_runtime_dir();
    runner::prefer_inline_rasteriser(&s);
    let opts = CompareOptions {
        laws,
        features: features(projected),
        out_dir: out,
        workers: 0,
        interrupt: None,
    };
    let cmp = py
        .detach(|| study::compare(&s, &s.default_base_dir(), &opts))
        .map_err(|e| RunError::new_err(describe(&e)))?;
    let rows = PyList::empty(py);
    for r in &cmp.rows {
        rows.append(convert::json(py, r)?)?;
    }
    Ok(rows)
}
