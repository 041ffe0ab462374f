//! The `homography-servo` command line: a thin layer over the library.
//!
//! Subcommands:
//! - `check SCENARIO [--set key=value ...]`: load, override, validate and describe a
//!   scenario.
//!
//! `run` (simulate a scenario, writing telemetry, summary and plots) and `render` (render
//! frames of a scenario) are added alongside, calling `homography_servo::sim`; add them as
//! variants of [`Command`] and arms of the `match` in [`main`].

use clap::{Parser, Subcommand};
use homography_servo::scenario::Scenario;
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
    // `Run { .. }` and `Render { .. }` go here (they call homography_servo::sim).
}

/// Load a scenario, apply `--set` overrides and validate it against its own directory.
fn load_scenario(path: &PathBuf, set: &[String]) -> anyhow::Result<Scenario> {
    let mut scenario = Scenario::from_file(path)?;
    scenario.apply_overrides(set)?;
    scenario.validate(&scenario.default_base_dir())?;
    Ok(scenario)
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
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
            println!("ok: {} is valid", scenario.display());
        }
    }
    Ok(())
}
