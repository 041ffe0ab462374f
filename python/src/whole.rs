//! Whole runs (`run`), and the thin wrappers of `check`, `sweep` and `compare`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::Duration;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use homography_servo::sim::runner::{self, FeatureMode, RunOptions, RunOutput};
use homography_servo::study::{self, sweep as sweeps, CompareOptions};

use crate::convert::{other_err, run_err, scenario_arg, telemetry_dict, to_python};

/// How often the caller's thread looks for a signal (Ctrl-C) while a run goes on.
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// A finished run: its summary, how it ended, its telemetry and the files written.
#[pyclass(module = "homography_servo", frozen)]
pub struct Run {
    summary: Py<PyAny>,
    telemetry: Py<PyDict>,
    #[pyo3(get)]
    stop_reason: String,
    #[pyo3(get)]
    stop_message: String,
    #[pyo3(get)]
    converged: bool,
    #[pyo3(get)]
    files: Vec<PathBuf>,
    /// Telemetry rows (camera frames).
    frames: usize,
}

#[pymethods]
impl Run {
    /// The summary (as `summary.json`): a dict.
    #[getter]
    fn summary(&self, py: Python<'_>) -> Py<PyAny> {
        self.summary.clone_ref(py)
    }

    /// The telemetry (as `telemetry.csv`): column name → float64 array, NaN where the
    /// file has an empty cell.
    #[getter]
    fn telemetry(&self, py: Python<'_>) -> Py<PyDict> {
        self.telemetry.clone_ref(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "Run(stop_reason={:?}, converged={}, frames={})",
            self.stop_reason, self.converged, self.frames
        )
    }
}

impl Run {
    /// The Python form of a run's output; `columns` are the telemetry's.
    pub fn of(
        py: Python<'_>,
        output: &RunOutput,
        columns: &[String],
        tracking: bool,
    ) -> PyResult<Self> {
        Ok(Self {
            summary: to_python(py, &output.summary)?.unbind(),
            telemetry: telemetry_dict(py, columns, &output.rows, tracking)?.unbind(),
            stop_reason: output.summary.stop_reason.as_str().to_string(),
            stop_message: output.stop_message.clone(),
            converged: output.summary.converged,
            files: output.files.clone(),
            frames: output.rows.len(),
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

/// Run `job` on a worker thread with the GIL released; the caller's thread wakes every
/// [`SIGNAL_POLL`] to look for signals. On Ctrl-C (or any signal whose handler raises)
/// `interrupt` is set, the job is waited for (it ends at its next frame and writes its
/// results), and the handler's exception is returned beside the job's result.
pub fn interruptible<T: Send + 'static>(
    py: Python<'_>,
    interrupt: Arc<AtomicBool>,
    job: impl FnOnce() -> T + Send + 'static,
) -> PyResult<(T, Option<PyErr>)> {
    let (done, mut result) = mpsc::channel();
    let worker = std::thread::spawn(move || {
        let _ = done.send(job());
    });
    let mut raised = None;
    loop {
        // The receiver travels into the GIL-free wait and back (it is Send, not Sync).
        let (back, got) = py.detach(move || {
            let got = result.recv_timeout(SIGNAL_POLL);
            (result, got)
        });
        result = back;
        match got {
            Ok(value) => {
                let _ = worker.join();
                return Ok((value, raised));
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {
                if raised.is_none() {
                    if let Err(e) = py.check_signals() {
                        interrupt.store(true, Ordering::SeqCst);
                        raised = Some(e);
                    }
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                let _ = worker.join();
                return Err(crate::RunError::new_err(
                    "the run's worker thread stopped without a result (a bug: please report it)",
                ));
            }
        }
    }
}

/// Run a scenario whole, as `homography-servo run` does, and return its `Run`.
///
/// `scenario` is a `Scenario` or a path; `set` a dict of dotted keys (`--set`); `projected`
/// uses ideal projected features; `out` writes the results there; `frames` dumps camera
/// views (needs `out`). The GIL is released while it runs. Ctrl-C ends the run at its
/// next frame, writes its results and raises KeyboardInterrupt, whose `run` attribute is
/// the `Run` so far. Raises ScenarioError or RunError when it cannot start.
#[pyfunction]
#[pyo3(signature = (scenario, *, set=None, projected=false, out=None, frames=false))]
pub fn run(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    set: Option<&Bound<'_, PyDict>>,
    projected: bool,
    out: Option<PathBuf>,
    frames: bool,
) -> PyResult<Run> {
    let s = scenario_arg(scenario, set)?;
    runner::prefer_inline_rasteriser(&s.inner);
    let interrupt = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        out_dir: out,
        frames,
        animation: false,
        features: features(projected),
        interrupt: Some(interrupt.clone()),
    };
    let (inner, base) = (s.inner.clone(), s.base_dir.clone());
    let (result, raised) = interruptible(py, interrupt, move || {
        let output = runner::run_scenario(&inner, &base, &opts)?;
        let columns = runner::telemetry_columns(&inner, &base, &output.rows)?;
        Ok::<_, runner::RunError>((output, columns))
    })?;
    let (output, columns) = result.map_err(|e| run_err(&e))?;
    let run = Run::of(py, &output, &columns, s.inner.target_is_picture())?;
    match raised {
        Some(e) => {
            let run = Py::new(py, run)?;
            let _ = e.value(py).setattr("run", run);
            Err(e)
        }
        None => Ok(run),
    }
}

/// Check a scenario as `homography-servo check` does: validate it and build the scene
/// without running. Returns the notes; raises ScenarioError or RunError.
#[pyfunction]
#[pyo3(signature = (scenario, set=None))]
pub fn check(
    scenario: &Bound<'_, PyAny>,
    set: Option<&Bound<'_, PyDict>>,
) -> PyResult<Vec<String>> {
    let s = scenario_arg(scenario, set)?;
    runner::check_scenario(&s.inner, &s.base_dir).map_err(|e| run_err(&e))
}

/// Run a sweep file into `out` as `homography-servo sweep` does (resumable; `jobs`
/// workers, default all cores; `shard` as "K/N"). Returns a dict: runs ran, failed,
/// skipped, whether complete, the aggregate table (Markdown) and the files. Ctrl-C starts
/// no further run, lets the runs in flight finish, then raises KeyboardInterrupt.
#[pyfunction]
#[pyo3(signature = (file, out, jobs=None, shard=None, projected=false))]
pub fn sweep(
    py: Python<'_>,
    file: PathBuf,
    out: PathBuf,
    jobs: Option<usize>,
    shard: Option<String>,
    projected: bool,
) -> PyResult<Py<PyAny>> {
    let spec = sweeps::SweepSpec::from_file(&file).map_err(|e| other_err(&e))?;
    let mut opts = sweeps::SweepOptions::new(&out, features(projected));
    if let Some(j) = jobs {
        if j == 0 {
            return Err(PyValueError::new_err("jobs: need at least one worker"));
        }
        opts.jobs = j;
    }
    if let Some(k_of_n) = shard {
        opts.shard = k_of_n
            .parse()
            .map_err(|e: sweeps::SweepError| other_err(&e))?;
    }
    let interrupt = opts.stop.clone();
    let (result, raised) = interruptible(py, interrupt, move || {
        sweeps::run_sweep(&spec, &opts, &mut |_| {})
    })?;
    let report = result.map_err(|e| other_err(&e))?;
    if let Some(e) = raised {
        return Err(e);
    }
    let dict = PyDict::new(py);
    dict.set_item("total_runs", report.total_runs)?;
    dict.set_item("in_shard", report.in_shard)?;
    dict.set_item("ran", report.ran)?;
    dict.set_item("failed", report.failed)?;
    dict.set_item("skipped", report.skipped)?;
    dict.set_item("complete", report.complete)?;
    dict.set_item("aggregate_md", report.aggregate_md)?;
    dict.set_item("files", report.files)?;
    dict.set_item("wall_time_s", report.wall_time_s)?;
    Ok(dict.into_any().unbind())
}

/// Run the scenario under each law of `laws` (a list of names or "paper,ibvs,..."), as
/// `homography-servo compare` does, into `out`. Returns the comparison's rows as dicts.
#[pyfunction]
#[pyo3(signature = (scenario, laws, out, *, set=None, projected=false))]
pub fn compare(
    py: Python<'_>,
    scenario: &Bound<'_, PyAny>,
    laws: &Bound<'_, PyAny>,
    out: PathBuf,
    set: Option<&Bound<'_, PyDict>>,
    projected: bool,
) -> PyResult<Py<PyAny>> {
    let s = scenario_arg(scenario, set)?;
    let names: String = match laws.extract::<Vec<String>>() {
        Ok(list) if !laws.is_instance_of::<pyo3::types::PyString>() => list.join(","),
        _ => laws.extract()?,
    };
    let interrupt = Arc::new(AtomicBool::new(false));
    let opts = CompareOptions {
        laws: study::parse_laws(&names).map_err(|e| other_err(&e))?,
        features: features(projected),
        out_dir: out,
        workers: 0,
        interrupt: Some(interrupt.clone()),
    };
    let (inner, base) = (s.inner.clone(), s.base_dir.clone());
    let (result, raised) =
        interruptible(py, interrupt, move || study::compare(&inner, &base, &opts))?;
    let cmp = result.map_err(|e| other_err(&e))?;
    if let Some(e) = raised {
        return Err(e);
    }
    Ok(to_python(py, &cmp.rows)?.unbind())
}
