//! The `homography-servo` command line: a thin layer over the library.
//!
//! Subcommands:
//! - `run SCENARIO [--out DIR] [--frames] [--animation] [--set key=value ...]`: simulate,
//!   print the summary, write telemetry, summary, plots, report.html (and frames, the
//!   animation). Exit status: 0 converged,
//!   1 error, 2 usage error, 3 ended without converging, 4 interrupted (`sweep` and
//!   `compare` too).
//! - `check SCENARIO [--set key=value ...]`: validate and build the scene without running.
//! - `render SCENARIO [--out DIR]`: the first camera and outside frames as PNG.
//! - `sweep SWEEP --out DIR [--jobs N] [--shard K/N] [--projected] [--keep-runs]`: many
//!   runs over a grid and random draws, resumable; `merge OUT DIR...` combines shards.
//! - `compare SCENARIO --laws paper,classic-2.5d,ibvs,pbvs [--projected] [--set ...]
//!   --out DIR`: the same scenario under each law, side by side.

use anyhow::Context;
use clap::{Parser, Subcommand};
use homography_servo::control::LawKind;
use homography_servo::outcome::StopReason;
use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{self, FeatureMode, RunError, RunOptions};
use homography_servo::study::sweep::{self, Shard, SweepEvent, SweepOptions, SweepSpec};
use homography_servo::study::{self, CompareOptions};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// Homography-based (2.5D) visual servoing of a camera-in-hand arm, simulated end to end.
#[derive(Debug, Parser)]
#[command(name = "homography-servo", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Load and validate a scenario file and print a short description of it.
    Check {
        /// The scenario TOML file.
        scenario: PathBuf,
        /// Override a field, e.g. `--set camera.pixel_noise_px=0.5` (repeatable; the value
        /// is parsed as TOML, else taken as a string).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run a scenario: print the summary, write results with `--out`.
    Run {
        /// The scenario TOML file.
        scenario: PathBuf,
        /// Write telemetry.csv, summary.json and plots here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Also dump camera (and outside) view PNGs every `output.frames_every` frames.
        #[arg(long)]
        frames: bool,
        /// Also write animation.gif (as `output.animation = true`); needs `--out`.
        #[arg(long)]
        animation: bool,
        /// Use ideal projected features instead of rendering (no GPU or Mesa needed).
        #[arg(long)]
        projected: bool,
        /// Override a field (repeatable), as for `check`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run a scenario under several control laws and write them side by side.
    Compare {
        /// The scenario TOML file.
        scenario: PathBuf,
        /// Comma-separated laws: paper, classic-2.5d, ibvs, pbvs.
        #[arg(long, default_value = "paper,classic-2.5d,ibvs,pbvs", value_parser = parse_law_list)]
        laws: Laws,
        /// Use ideal projected features instead of rendering.
        #[arg(long)]
        projected: bool,
        /// Override a field (repeatable), as for `check`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Output folder: comparison.csv, comparison.md, plots and one folder per law.
        #[arg(long)]
        out: PathBuf,
    },
    /// Render the first camera frame and an outside view of a scenario.
    Render {
        /// The scenario TOML file.
        scenario: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "out/render")]
        out: PathBuf,
        /// Override a field (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run a scenario's servo over a folder of camera frames (PNG or JPEG, sorted by
    /// name): a run's `raw/` or a real camera's. Writes telemetry.csv, summary.json, the
    /// plots and report.html.
    Replay {
        /// The folder of frames.
        frames: PathBuf,
        /// The scenario whose camera, front end, law and set-up the servo has.
        #[arg(long)]
        scenario: PathBuf,
        /// A CSV file whose `t` column times the frames (default: the twists file's `t`,
        /// else the camera rate from 0).
        #[arg(long)]
        times: Option<PathBuf>,
        /// A CSV file of realised camera twists, `t,vreal_x,…,wreal_z` (and the
        /// integrals `vint_x,…,wint_z` when given): a run's telemetry.csv or raw/motion.csv.
        #[arg(long)]
        twists: Option<PathBuf>,
        /// A CSV file of the frames' ground truth (`t`, `translation_error_mm`,
        /// `rotation_error_deg`, `depth_true`, `image_error_px`, `cam_ref_x..z`), one row
        /// per frame: a simulated run's telemetry.csv.
        #[arg(long)]
        truth: Option<PathBuf>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Override a field of the scenario (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run a sweep file: many runs over a grid and random draws, on all cores. Rerunning
    /// into the same folder resumes it.
    Sweep(SweepArgs),
    /// Combine the folders of a sweep's shards into one.
    Merge {
        /// Output folder.
        out: PathBuf,
        /// Shard folders.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
    },
}

/// Arguments of `sweep`.
#[derive(Debug, clap::Args)]
struct SweepArgs {
    /// The sweep TOML file.
    sweep: PathBuf,
    /// Output folder (sweep.json, runs.csv, aggregate.csv/.md, plots).
    #[arg(long)]
    out: PathBuf,
    /// Worker threads (at least 1). Default: all cores.
    #[arg(long, value_parser = parse_jobs)]
    jobs: Option<usize>,
    /// Run only shard K of N (run ids with id mod N = K - 1).
    #[arg(long, value_name = "K/N")]
    shard: Option<Shard>,
    /// Use ideal projected features instead of rendering.
    #[arg(long)]
    projected: bool,
    /// Keep each run's telemetry, summary and plots in OUT/runs/<id>/.
    #[arg(long)]
    keep_runs: bool,
}

/// `--laws`: the laws of a comparison, checked as the arguments are parsed.
#[derive(Debug, Clone)]
struct Laws(Vec<LawKind>);

fn parse_law_list(list: &str) -> Result<Laws, String> {
    study::parse_laws(list).map(Laws).map_err(|e| e.to_string())
}

/// `--jobs N`: a whole number of workers, at least 1.
fn parse_jobs(text: &str) -> Result<usize, String> {
    match text.trim().parse::<usize>() {
        Ok(0) => Err("need at least one worker".into()),
        Ok(n) => Ok(n),
        Err(_) => Err("not a whole number of workers".into()),
    }
}

/// An error in the command's arguments found after clap parsed them (an override that
/// does not fit the scenario): exit status 2, like clap's own.
#[derive(Debug)]
struct Usage(anyhow::Error);

impl std::fmt::Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.0)
    }
}

impl std::error::Error for Usage {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.0.source()
    }
}

/// Load a scenario, apply `--set` overrides and validate it against its own directory.
fn load_scenario(path: &Path, set: &[String]) -> anyhow::Result<Scenario> {
    let scenario = parse_scenario(path, set)?;
    scenario.validate(&scenario.default_base_dir())?;
    Ok(scenario)
}

/// Load a scenario and apply `--set` overrides, without validating it (its plan does).
fn parse_scenario(path: &Path, set: &[String]) -> anyhow::Result<Scenario> {
    let mut scenario = Scenario::from_file(path)?;
    scenario.apply_overrides(set).map_err(|e| Usage(e.into()))?;
    Ok(scenario)
}

/// Plan the set-up of `s`, loaded from `path`, once ([`runner::Plan`]): its validation
/// errors read as [`load_scenario`]'s, the checks' as `doing` the file ("running …").
fn plan_of(s: &Scenario, path: &Path, doing: &str) -> anyhow::Result<runner::Plan> {
    runner::Plan::new(s, &s.default_base_dir()).map_err(|e| match e {
        RunError::Scenario(e) => anyhow::Error::from(e),
        e => anyhow::Error::from(e).context(format!("{doing} {}", path.display())),
    })
}

/// Refuse an `--out` that is a file (or lies under one) before any work, naming the file.
fn check_out(out: &std::path::Path) -> anyhow::Result<()> {
    homography_servo::report::check_is_folder(out)?;
    Ok(())
}

/// Exit statuses of the binary (documented in the README).
mod exit {
    /// The run converged; `check` and `render` succeeded.
    pub const CONVERGED: u8 = 0;
    /// An error: the run could not start, or its results could not be written.
    pub const ERROR: u8 = 1;
    /// A usage error (clap's own code), of every subcommand: bad arguments (`--jobs 0`,
    /// `--laws foo`, `--shard 0/2`, a `--set` that does not fit the scenario) or
    /// contradicting options.
    pub const USAGE: u8 = 2;
    /// The run ended without converging (duration elapsed, diverged, features lost,
    /// a pipeline stage failed); its results are written.
    pub const NOT_CONVERGED: u8 = 3;
    /// The run, sweep or comparison was interrupted (SIGINT, SIGTERM); its results so far
    /// are written (a sweep resumes from them).
    pub const INTERRUPTED: u8 = 4;
}

/// An ending of `run` that is not an error of the tool: the status it exits with.
#[derive(Debug)]
struct Ended {
    code: u8,
    message: String,
}

impl std::fmt::Display for Ended {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Ended {}

/// Give Mesa a private runtime folder when the environment has none (it complains on
/// stderr otherwise, even on runs that succeed).
fn ensure_runtime_dir() {
    use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
    if std::env::var_os("XDG_RUNTIME_DIR").is_some() {
        return;
    }
    let user = std::env::var("USER").unwrap_or_else(|_| "user".into());
    let dir = std::env::temp_dir().join(format!("homography-servo-runtime-{user}"));
    let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
    let private = std::fs::metadata(&dir)
        .is_ok_and(|m| m.is_dir() && m.permissions().mode() & 0o777 == 0o700);
    if private {
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

/// SIGINT and SIGTERM set this flag; the run stops at its next frame and writes results.
fn feature_mode(projected: bool) -> FeatureMode {
    if projected {
        FeatureMode::Projected
    } else {
        FeatureMode::Rendered
    }
}

fn install_interrupt() -> Arc<AtomicBool> {
    let flag = Arc::new(AtomicBool::new(false));
    let f = flag.clone();
    if let Err(e) = ctrlc::set_handler(move || f.store(true, Ordering::SeqCst)) {
        tracing::warn!("cannot install the interrupt handler: {e}");
    }
    flag
}

fn main() -> ExitCode {
    ensure_runtime_dir();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| {
                tracing_subscriber::EnvFilter::new("warn,homography_servo=info")
            }),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::from(exit::CONVERGED),
        Err(e) => {
            if let Some(ended) = e.downcast_ref::<Ended>() {
                eprintln!("{ended}");
                return ExitCode::from(ended.code);
            }
            // The error chain, outermost first, by the library's one rule.
            let causes = homography_servo::error_text::causes(e.as_ref());
            eprintln!("error: {e}");
            for text in causes.iter().skip(1) {
                eprintln!("  caused by: {text}");
            }
            let usage = e.chain().any(|c| {
                matches!(c.downcast_ref::<RunError>(), Some(RunError::Options(_)))
                    || c.downcast_ref::<Usage>().is_some()
            });
            ExitCode::from(if usage { exit::USAGE } else { exit::ERROR })
        }
    }
}

/// `sweep`: run the sweep with a progress bar over runs, then print the aggregate table;
/// exit 4 when interrupted before it completed.
fn run_sweep_command(args: SweepArgs) -> anyhow::Result<()> {
    let SweepArgs {
        sweep: file,
        out,
        jobs,
        shard,
        projected,
        keep_runs,
    } = args;
    let file = &file;
    check_out(&out)?;
    let spec = SweepSpec::from_file(file)?;
    let mut opts = SweepOptions::new(&out, feature_mode(projected));
    if let Some(j) = jobs {
        opts.jobs = j;
    }
    opts.shard = shard.unwrap_or_default();
    opts.keep_runs = keep_runs;
    // Ctrl-C / SIGTERM: start no further run; the runs in flight finish and are recorded,
    // so a rerun resumes where this one stopped.
    opts.stop = install_interrupt();
    let bar = sweep_bar();
    let report = sweep::run_sweep(&spec, &opts, &mut |ev| match *ev {
        SweepEvent::Planned {
            total_runs,
            in_shard,
            recorded,
            pending,
        } => {
            eprintln!(
                "sweep {}: {total_runs} runs, {in_shard} in shard {}/{}, {recorded} already recorded, {pending} to run on {} workers",
                file.display(),
                opts.shard.index,
                opts.shard.count,
                opts.jobs.min(pending.max(1) as usize)
            );
            bar.set_length(pending);
            bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
        }
        SweepEvent::RunDone { failed, .. } => {
            bar.inc(1);
            if failed > 0 {
                bar.set_message(format!("{failed} failed"));
            }
        }
    })
    .map_err(|e| match e {
        // More shards than runs is a usage error, like a malformed --shard.
        e @ sweep::SweepError::Shard { .. } => anyhow::Error::from(Usage(e.into())),
        e => anyhow::Error::from(e),
    })
    .with_context(|| format!("sweep {}", file.display()))?;
    bar.finish_and_clear();
    print_sweep_report(&report, &out);
    if !report.complete && opts.stop.load(Ordering::SeqCst) {
        let recorded = report.skipped + report.ran;
        return Err(Ended {
            code: exit::INTERRUPTED,
            message: format!(
                "sweep {} interrupted: {recorded} of {} runs of the shard recorded in {}; rerun the same command to resume",
                file.display(),
                report.in_shard,
                out.display()
            ),
        }
        .into());
    }
    Ok(())
}

/// The sweep's progress bar over runs, hidden until the sweep says how many it runs.
fn sweep_bar() -> ProgressBar {
    let bar = ProgressBar::hidden();
    bar.set_style(
        ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs [{elapsed_precise}, ETA {eta_precise}] {msg}",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// What a sweep ran, its rate, the aggregate table (or how to finish it) and where.
fn print_sweep_report(report: &sweep::SweepReport, out: &Path) {
    let per_min = if report.wall_time_s > 0.0 {
        report.ran as f64 * 60.0 / report.wall_time_s
    } else {
        0.0
    };
    println!(
        "ran {} runs ({} failed) in {:.1} s ({per_min:.1} runs/min); {} skipped as recorded",
        report.ran, report.failed, report.wall_time_s, report.skipped
    );
    match &report.aggregate_md {
        Some(md) => println!("{md}"),
        None => println!("incomplete: rerun the same command to finish the remaining runs"),
    }
    println!("results in {}", out.display());
}

/// `merge`: combine shard folders; an error when runs are still missing.
fn run_merge_command(out: PathBuf, dirs: &[PathBuf]) -> anyhow::Result<()> {
    check_out(&out)?;
    let report = sweep::merge_sweeps(&out, dirs)?;
    println!(
        "merged {} of {} runs into {}",
        report.runs,
        report.total_runs,
        out.display()
    );
    if let Some(md) = &report.aggregate_md {
        println!("{md}");
    }
    if !report.missing.is_empty() {
        let first: Vec<String> = report.missing.iter().take(10).map(u64::to_string).collect();
        anyhow::bail!(
            "{} runs are missing (ids {}{}); run `sweep --out {}` to complete them",
            report.missing.len(),
            first.join(", "),
            if report.missing.len() > 10 {
                ", ..."
            } else {
                ""
            },
            out.display()
        );
    }
    Ok(())
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Sweep(args) => run_sweep_command(args),
        Command::Merge { out, dirs } => run_merge_command(out, &dirs),
        Command::Check { scenario, set } => run_check_command(&scenario, &set),
        Command::Compare {
            scenario,
            laws,
            projected,
            set,
            out,
        } => run_compare_command(&scenario, laws.0, feature_mode(projected), &set, &out),
        Command::Render { scenario, out, set } => run_render_command(&scenario, &out, &set),
        Command::Replay {
            frames,
            scenario,
            times,
            twists,
            truth,
            out,
            set,
        } => {
            let opts = runner::ReplayOptions {
                frames,
                times,
                twists,
                truth,
                out_dir: Some(out),
                interrupt: Some(install_interrupt()),
            };
            run_replay_command(&scenario, &set, &opts)
        }
        Command::Run {
            scenario,
            out,
            frames,
            animation,
            projected,
            set,
        } => {
            if let Some(out) = &out {
                check_out(out)?;
            }
            let s = parse_scenario(&scenario, &set)?;
            runner::prefer_inline_rasteriser(&s);
            let opts = RunOptions {
                out_dir: out.clone(),
                frames,
                animation,
                features: feature_mode(projected),
                interrupt: Some(install_interrupt()),
            };
            let mut plan = plan_of(&s, &scenario, "running")?;
            let output = run_with_bar(&mut plan, &opts)
                .with_context(|| format!("running {}", scenario.display()))?;
            report_run(&output, out.as_deref())
        }
    }
}

/// `check`: the scenario described, then the notes of its checks and first-frame dry run.
fn run_check_command(scenario: &Path, set: &[String]) -> anyhow::Result<()> {
    let s = parse_scenario(scenario, set)?;
    let planned = runner::Plan::new(&s, &s.default_base_dir());
    if let Err(RunError::Scenario(e)) = planned {
        return Err(e.into());
    }
    println!("{}", s.describe());
    let notes = planned
        .and_then(|mut plan| runner::check_plan(&mut plan))
        .with_context(|| format!("checking {}", scenario.display()))?;
    for n in notes {
        println!("  {n}");
    }
    println!("ok: {} is valid", scenario.display());
    Ok(())
}

/// `compare`: every law on the scenario, the table printed; exit 4 when interrupted.
fn run_compare_command(
    scenario: &Path,
    laws: Vec<LawKind>,
    features: FeatureMode,
    set: &[String],
    out: &Path,
) -> anyhow::Result<()> {
    check_out(out)?;
    let s = load_scenario(scenario, set)?;
    let interrupt = install_interrupt();
    let opts = CompareOptions {
        laws,
        features,
        out_dir: out.to_path_buf(),
        workers: 0,
        interrupt: Some(interrupt.clone()),
    };
    let cmp = study::compare(&s, &s.default_base_dir(), &opts)
        .with_context(|| format!("comparing laws on {}", scenario.display()))?;
    print!(
        "{}",
        homography_servo::report::comparison_markdown(&cmp.rows)
    );
    println!("results in {}", out.display());
    let interrupted = cmp.outcomes.iter().any(|o| {
        o.run
            .as_ref()
            .is_ok_and(|r| r.summary.stop_reason == StopReason::Interrupted)
    });
    if interrupted || interrupt.load(Ordering::SeqCst) {
        return Err(Ended {
            code: exit::INTERRUPTED,
            message: format!(
                "comparison interrupted: the runs so far are written in {}",
                out.display()
            ),
        }
        .into());
    }
    Ok(())
}

/// `render`: the first camera frame and an outside view into `out`, then what the front
/// end makes of the first frame (a failing one is drawn all the same, and said on stderr).
fn run_render_command(scenario: &Path, out: &Path, set: &[String]) -> anyhow::Result<()> {
    check_out(out)?;
    let s = parse_scenario(scenario, set)?;
    let mut plan = plan_of(&s, scenario, "rendering")?;
    let rendered = runner::render_plan(&mut plan, out)
        .with_context(|| format!("rendering {}", scenario.display()))?;
    for f in &rendered.files {
        println!("wrote {}", f.display());
    }
    match rendered.first_frame {
        Ok(note) => println!("{note}"),
        Err(e) => {
            let e = anyhow::Error::from(e);
            eprintln!("warning: drawn, but {e:#}");
        }
    }
    Ok(())
}

/// `replay`: the servo over the frames, the summary printed; exit 1 when a frame could
/// not be read or the pipeline failed on one, 4 when interrupted (results written).
fn run_replay_command(
    scenario: &Path,
    set: &[String],
    opts: &runner::ReplayOptions,
) -> anyhow::Result<()> {
    if let Some(out) = &opts.out_dir {
        check_out(out)?;
    }
    let s = load_scenario(scenario, set)?;
    runner::prefer_inline_rasteriser(&s);
    let output = runner::replay(&s, &s.default_base_dir(), opts).with_context(|| {
        format!(
            "replaying {} with {}",
            opts.frames.display(),
            scenario.display()
        )
    })?;
    let summary = serde_json::to_string_pretty(&output.summary)?;
    println!("{summary}");
    if let Some(out) = &opts.out_dir {
        eprintln!(
            "results in {} ({} files)",
            out.display(),
            output.files.len()
        );
    }
    let code = match output.summary.end {
        runner::ReplayEnd::Completed => return Ok(()),
        runner::ReplayEnd::Interrupted => exit::INTERRUPTED,
        runner::ReplayEnd::Failed => exit::ERROR,
    };
    Err(Ended {
        code,
        message: output.summary.message.clone(),
    }
    .into())
}

/// Run with a progress bar on stderr.
fn run_with_bar(plan: &mut runner::Plan, opts: &RunOptions) -> Result<runner::RunOutput, RunError> {
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {percent:>3}% sim {msg} [{elapsed_precise}]")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let result = runner::run_plan_with_progress(plan, opts, &mut |t, d| {
        bar.set_position(((t / d).clamp(0.0, 1.0) * 1000.0) as u64);
        bar.set_message(format!("{t:.2} s"));
    });
    bar.finish_and_clear();
    result
}

/// Print the summary and where the results are; turn the ending into the exit status.
fn report_run(output: &runner::RunOutput, out: Option<&std::path::Path>) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string_pretty(&output.summary)?);
    if let Some(a) = &output.adapter {
        println!("renderer: {a}");
    }
    let st = output.stage_times;
    println!(
        "stage wall time: setup {:.2} s, render {:.2} s, detect {:.2} s, control {:.2} s, mapping {:.2} s, physics {:.2} s, output {:.2} s",
        st.setup, st.render, st.detect, st.control, st.mapping, st.physics, st.output
    );
    if let Some(dir) = out {
        println!(
            "results in {} ({} files)",
            dir.display(),
            output.files.len()
        );
        if !output.foreign_files.is_empty() {
            println!(
                "note: {} files in {} were not written by this tool and were left in place",
                output.foreign_files.len(),
                dir.display()
            );
        }
    }
    if let Some(e) = &output.write_error {
        return Err(anyhow::anyhow!("results could not be written: {e}"));
    }
    let code = match output.summary.stop_reason {
        _ if output.summary.converged => return Ok(()),
        StopReason::Interrupted => exit::INTERRUPTED,
        _ => exit::NOT_CONVERGED,
    };
    let message = if code == exit::INTERRUPTED {
        format!("{}; the results so far are written", output.stop_message)
    } else {
        format!("the run did not converge: {}", output.stop_message)
    };
    Err(Ended { code, message }.into())
}
