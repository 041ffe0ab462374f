//! The `homography-servo` command line: a thin layer over the library.
//!
//! Subcommands:
//! - `run SCENARIO [--out DIR] [--frames] [--set key=value ...]`: simulate, print the
//!   summary, write telemetry, summary, plots (and frames); exit 2 when it did not converge.
//! - `check SCENARIO [--set key=value ...]`: validate and build the scene without running.
//! - `render SCENARIO [--out DIR]`: the first camera and outside frames as PNG.
//! - `compare SCENARIO --laws paper,classic-2.5d,ibvs,pbvs [--projected] [--set ...]
//!   --out DIR`: the same scenario under each law, side by side.

use anyhow::Context;
use clap::{Parser, Subcommand};
use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{self, FeatureMode, RunOptions};
use homography_servo::study::{self, CompareOptions};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;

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
        #[arg(long, default_value = "paper,classic-2.5d,ibvs,pbvs")]
        laws: String,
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
}

/// Load a scenario, apply `--set` overrides and validate it against its own directory.
fn load_scenario(path: &PathBuf, set: &[String]) -> anyhow::Result<Scenario> {
    let mut scenario = Scenario::from_file(path)?;
    scenario.apply_overrides(set)?;
    scenario.validate(&scenario.default_base_dir())?;
    Ok(scenario)
}

fn feature_mode(projected: bool) -> FeatureMode {
    if projected {
        FeatureMode::Projected
    } else {
        FeatureMode::Rendered
    }
}

/// The run finished but did not converge (distinct from errors, which exit 1).
#[derive(Debug)]
struct NotConverged(String);

impl std::fmt::Display for NotConverged {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "the run did not converge: {}", self.0)
    }
}

impl std::error::Error for NotConverged {}

fn main() -> ExitCode {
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
        Ok(()) => ExitCode::SUCCESS,
        Err(e) if e.is::<NotConverged>() => {
            eprintln!("{e}");
            ExitCode::from(2)
        }
        Err(e) => {
            // The error chain, outermost first (no backtrace noise).
            eprintln!("error: {e}");
            for cause in e.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Check { scenario, set } => {
            let s = load_scenario(&scenario, &set)?;
            println!("{}", s.describe());
            let notes = runner::check_scenario(&s, &s.default_base_dir())
                .with_context(|| format!("checking {}", scenario.display()))?;
            for n in notes {
                println!("  {n}");
            }
            println!("ok: {} is valid", scenario.display());
        }
        Command::Render { scenario, out, set } => {
            let s = load_scenario(&scenario, &set)?;
            let files = runner::render_scenario(&s, &s.default_base_dir(), &out)
                .with_context(|| format!("rendering {}", scenario.display()))?;
            for f in files {
                println!("wrote {}", f.display());
            }
        }
        Command::Compare {
            scenario,
            laws,
            projected,
            set,
            out,
        } => {
            let s = load_scenario(&scenario, &set)?;
            let opts = CompareOptions {
                laws: study::parse_laws(&laws)?,
                features: feature_mode(projected),
                out_dir: out.clone(),
                workers: 0,
            };
            let cmp = study::compare(&s, &s.default_base_dir(), &opts)
                .with_context(|| format!("comparing laws on {}", scenario.display()))?;
            print!(
                "{}",
                homography_servo::report::comparison_markdown(&cmp.rows)
            );
            println!("results in {}", out.display());
        }
        Command::Run {
            scenario,
            out,
            frames,
            projected,
            set,
        } => {
            let s = load_scenario(&scenario, &set)?;
            let bar = ProgressBar::new(1000);
            bar.set_style(
                ProgressStyle::with_template(
                    "{bar:40} {percent:>3}% sim {msg} [{elapsed_precise}]",
                )
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            let opts = RunOptions {
                out_dir: out.clone(),
                frames,
                features: feature_mode(projected),
            };
            let result = runner::run_scenario_with_progress(
                &s,
                &s.default_base_dir(),
                &opts,
                &mut |t, d| {
                    bar.set_position(((t / d).clamp(0.0, 1.0) * 1000.0) as u64);
                    bar.set_message(format!("{t:.2} s"));
                },
            );
            bar.finish_and_clear();
            let output = result.with_context(|| format!("running {}", scenario.display()))?;
            println!("{}", serde_json::to_string_pretty(&output.summary)?);
            if let Some(a) = &output.adapter {
                println!("renderer: {a}");
            }
            let st = output.stage_times;
            println!(
                "stage wall time: features {:.2} s, control {:.2} s, mapping {:.2} s, physics {:.2} s",
                st.features, st.control, st.mapping, st.physics
            );
            if let Some(dir) = &out {
                println!(
                    "results in {} ({} files)",
                    dir.display(),
                    output.files.len()
                );
            }
            if !output.summary.converged {
                return Err(NotConverged(output.stop_message).into());
            }
        }
    }
    Ok(())
}
