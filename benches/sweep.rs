//! Sweep throughput: 8 rendered runs of the default scenario (`scenarios/regulation.toml`,
//! 10 simulated seconds each) as one sweep, with 1 worker and with 2, through the library.
//! Prints runs per minute and the speed-up; no timing is asserted. Each configuration runs
//! `HS_SWEEP_BENCH_REPEATS` times (default 2, alternating) and the best is reported, which
//! damps the noise of a shared machine.
//!
//!   cargo bench --bench sweep

use homography_servo::sim::runner::FeatureMode;
use homography_servo::study::sweep::{run_sweep, SweepOptions, SweepSpec};
use std::path::Path;

const RUNS: usize = 8;

fn runs_per_minute(spec: &SweepSpec, jobs: usize, out: &Path) -> f64 {
    let _ = std::fs::remove_dir_all(out);
    let mut opts = SweepOptions::new(out, FeatureMode::Rendered);
    opts.jobs = jobs;
    let report = run_sweep(spec, &opts, &mut |_| {}).expect("sweep");
    assert_eq!(report.ran as usize, RUNS, "every run recorded");
    assert_eq!(report.failed, 0, "no run failed");
    report.ran as f64 * 60.0 / report.wall_time_s
}

fn main() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let d = std::env::temp_dir().join("hs-bench-xdg");
        let _ = std::fs::create_dir_all(&d);
        std::env::set_var("XDG_RUNTIME_DIR", d);
    }
    let dir = std::env::temp_dir().join(format!("hs-bench-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp folder");
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/regulation.toml");
    let seeds: Vec<String> = (1..=RUNS).map(|s| s.to_string()).collect();
    let text = format!(
        "scenario = {:?}\nseeds = [{}]\n",
        scenario.display().to_string(),
        seeds.join(", ")
    );
    let spec = SweepSpec::from_str(&text, &dir.join("bench.toml")).expect("sweep file");
    let repeats: usize = std::env::var("HS_SWEEP_BENCH_REPEATS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2);
    let (mut one, mut two) = (0.0f64, 0.0f64);
    for r in 0..repeats {
        let a = runs_per_minute(&spec, 1, &dir.join("jobs1"));
        let b = runs_per_minute(&spec, 2, &dir.join("jobs2"));
        println!("repeat {r}: --jobs 1 {a:.1} runs/min, --jobs 2 {b:.1} runs/min");
        one = one.max(a);
        two = two.max(b);
    }
    println!(
        "sweep of {RUNS} rendered default runs: --jobs 1 {one:.1} runs/min, --jobs 2 {two:.1} runs/min, speed-up {:.2}x (best of {repeats})",
        two / one
    );
    let _ = std::fs::remove_dir_all(&dir);
}
