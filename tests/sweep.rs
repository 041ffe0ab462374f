//! Sweeps end to end (projected features, short runs): shards run as separate processes
//! and merged equal the unsharded sweep, worker counts do not change results, interrupted
//! sweeps resume without redoing runs, failed runs get rows, bad sweep files name the key.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::Ordering;

use homography_servo::sim::runner::FeatureMode;
use homography_servo::study::sweep::{
    is_timing_column, read_table, run_sweep, RunRecord, SweepEvent, SweepOptions, SweepSpec,
    PIPELINE_FAILED,
};

mod common;
use common::EXE;

/// Write a sweep file on the default scenario with `body` after the `scenario` line.
fn sweep_file(dir: &Path, body: &str) -> PathBuf {
    common::write_sweep_file(dir, "sweep.toml", body)
}

/// 2 noise levels × 2 patterns × 2 random starts × 2 seeds = 16 runs of 0.5 s.
const SMALL: &str = r#"seeds = [1, 2]
[set]
"sim.duration_s" = 0.5
[grid]
"camera.pixel_noise_px" = [0.0, 0.3]
"target.pattern" = ["four-dots", "grid3x3"]
[random]
draws = 2
"initial.camera_pose.xyz.0" = { uniform = [0.33, 0.37] }
"#;

/// Run the binary, printing the command and what it wrote.
fn cli(args: &[&str]) -> Output {
    let out = common::cli(args);
    println!(
        "$ homography-servo {}\n{}{}",
        args.join(" "),
        common::stdout(&out),
        common::stderr(&out)
    );
    out
}

fn sweep_cli(file: &Path, out: &Path, extra: &[&str]) -> Output {
    let o = common::sweep_projected(file, out, extra);
    assert!(o.status.success(), "sweep {extra:?} failed");
    o
}

/// The rows of a run table by id, each as `(column, cell)`.
type Rows = BTreeMap<u64, Vec<(String, String)>>;

/// A run's cells without its timing columns.
fn without_timing(r: &RunRecord) -> Vec<(String, String)> {
    r.cells
        .iter()
        .filter(|(k, _)| !is_timing_column(k))
        .cloned()
        .collect()
}

/// A table without its timing columns: header and rows.
fn table_without_timing(dir: &Path) -> (Vec<String>, Rows) {
    let (header, records) = read_table(&dir.join("runs.csv"), false).unwrap();
    (
        header,
        records
            .iter()
            .map(|(id, r)| (*id, without_timing(r)))
            .collect(),
    )
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// The aggregate and plot files of a folder (name → bytes).
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.starts_with("aggregate.") || n.starts_with("plot_") || n == "report.html")
        .map(|n| (n.clone(), read(&dir.join(&n))))
        .collect()
}

#[test]
fn shards_merged_equal_the_unsharded_sweep_whatever_the_jobs() {
    let dir = common::empty_dir("sweep-shards");
    let file = sweep_file(&dir, SMALL);
    let one = dir.join("jobs1");
    let two = dir.join("jobs2");
    sweep_cli(&file, &one, &["--jobs", "1"]);
    sweep_cli(&file, &two, &["--jobs", "2"]);
    // The two shards as two processes at once.
    let shard = |k: &str| {
        Command::new(EXE)
            .arg("sweep")
            .arg(&file)
            .arg("--out")
            .arg(dir.join(format!("shard{k}")))
            .args(["--projected", "--jobs", "1", "--shard", &format!("{k}/2")])
            .spawn()
            .unwrap()
    };
    let (mut a, mut b) = (shard("1"), shard("2"));
    assert!(a.wait().unwrap().success() && b.wait().unwrap().success());
    let merged = dir.join("merged");
    let m = cli(&[
        "merge",
        merged.to_str().unwrap(),
        dir.join("shard1").to_str().unwrap(),
        dir.join("shard2").to_str().unwrap(),
    ]);
    assert!(m.status.success());

    let (header, rows) = table_without_timing(&one);
    assert_eq!(rows.len(), 16);
    assert_eq!(
        rows.keys().copied().collect::<Vec<_>>(),
        (0..16).collect::<Vec<_>>()
    );
    assert_eq!(
        &header[..5],
        [
            "id",
            "camera.pixel_noise_px",
            "target.pattern",
            "initial.camera_pose.xyz.0",
            "sim.seed"
        ]
    );
    assert!(header.iter().any(|h| h == "final_translation_error_mm"));
    assert!(header.iter().any(|h| h == "wall_time_s"));
    // Shards hold their share only.
    let (_, s1) = table_without_timing(&dir.join("shard1"));
    assert!(s1.keys().all(|id| id % 2 == 0) && s1.len() == 8);
    for other in [&two, &merged] {
        assert_eq!(table_without_timing(other), (header.clone(), rows.clone()));
        assert_eq!(outputs(other), outputs(&one), "{}", other.display());
    }
    let files = outputs(&one);
    assert!(files.contains_key("aggregate.md") && files.contains_key("aggregate.csv"));
    assert!(files.contains_key("report.html"));
    assert!(files
        .keys()
        .any(|k| k == "plot_final_translation_error_mm_vs_camera_pixel_noise_px.png"));
    // The random start is applied through the array-index key: the reference camera (and
    // so z_1*) moves with it; seeds pool the same start.
    let (_, records) = read_table(&one.join("runs.csv"), false).unwrap();
    let depth = |id: u64| records[&id].number("depth_true_m").unwrap();
    let x0 = |id: u64| records[&id].number("initial.camera_pose.xyz.0").unwrap();
    assert_eq!(x0(0), x0(1));
    assert_ne!(x0(0), x0(2));
    assert_ne!(depth(0), depth(2));
    assert!((0.33..0.37).contains(&x0(2)));
    // 16 runs grouped by the 4 grid points.
    let agg = String::from_utf8(files["aggregate.csv"].clone()).unwrap();
    assert_eq!(agg.lines().count(), 5, "{agg}");
    assert!(agg.lines().skip(1).all(|l| l.contains(",4,0,")), "{agg}");
}

/// Library sweep of `file` into `out` with one worker; stops after `stop_after` runs.
fn library_sweep(
    file: &Path,
    out: &Path,
    stop_after: Option<u64>,
) -> (homography_servo::study::sweep::SweepReport, Vec<u64>) {
    let spec = SweepSpec::from_file(file).unwrap();
    let mut opts = SweepOptions::new(out, FeatureMode::Projected);
    opts.jobs = 1;
    let stop = opts.stop.clone();
    let mut ran = Vec::new();
    let report = run_sweep(&spec, &opts, &mut |ev| {
        if let SweepEvent::RunDone { id, done, .. } = *ev {
            ran.push(id);
            if Some(done) == stop_after {
                stop.store(true, Ordering::SeqCst);
            }
        }
    })
    .unwrap();
    (report, ran)
}

#[test]
fn an_interrupted_sweep_resumes_without_redoing_runs() {
    let dir = common::empty_dir("sweep-resume");
    let file = sweep_file(&dir, SMALL);
    let out = dir.join("out");
    let (first, ran_first) = library_sweep(&file, &out, Some(5));
    assert_eq!((first.ran, first.complete), (5, false));
    assert!(first.aggregate_md.is_none() && !out.join("aggregate.csv").exists());
    // A sweep killed while writing leaves a torn last line; it is discarded.
    let mut text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    text.push_str("11,0.3,grid3x3,0.3");
    std::fs::write(out.join("runs.csv"), text).unwrap();
    let (second, ran_second) = library_sweep(&file, &out, None);
    assert_eq!((second.skipped, second.ran), (5, 11));
    assert!(second.complete && second.aggregate_md.is_some());
    assert!(ran_second.iter().all(|id| !ran_first.contains(id)));
    let mut all: Vec<u64> = ran_first.iter().chain(&ran_second).copied().collect();
    all.sort_unstable();
    assert_eq!(all, (0..16).collect::<Vec<_>>());
    let text = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    assert_eq!(text.lines().count(), 17);
    // Same table as a sweep that was never interrupted.
    let fresh = dir.join("fresh");
    library_sweep(&file, &fresh, None);
    assert_eq!(table_without_timing(&out), table_without_timing(&fresh));
    assert_eq!(outputs(&out), outputs(&fresh));
}

#[test]
fn a_killed_sweep_process_resumes_where_it_stopped() {
    let dir = common::empty_dir("sweep-kill");
    let file = sweep_file(
        &dir,
        "[set]\n\"sim.duration_s\" = 1.0\n[random]\ndraws = 24\n\"initial.camera_pose.xyz.1\" = { uniform = [0.08, 0.14] }\n",
    );
    let out = dir.join("out");
    let mut child = Command::new(EXE)
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--projected", "--jobs", "1"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let runs = out.join("runs.csv");
    let lines = || std::fs::read_to_string(&runs).map_or(0, |t| t.lines().count());
    let t0 = std::time::Instant::now();
    while lines() < 4 && t0.elapsed().as_secs() < 120 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let (_, before) = read_table(&runs, false).unwrap();
    assert!(
        before.len() >= 3 && before.len() < 24,
        "{} runs recorded",
        before.len()
    );
    let o = sweep_cli(&file, &out, &["--jobs", "2"]);
    let stdout = common::stdout(&o);
    let expect = format!("ran {} runs (0 failed)", 24 - before.len());
    assert!(stdout.contains(&expect), "{stdout}");
    assert!(
        stdout.contains(&format!("{} skipped as recorded", before.len())),
        "{stdout}"
    );
    let (_, after) = read_table(&runs, false).unwrap();
    assert_eq!(
        after.keys().copied().collect::<Vec<_>>(),
        (0..24).collect::<Vec<_>>()
    );
    for (id, r) in &before {
        assert_eq!(
            without_timing(r),
            without_timing(&after[id]),
            "run {id} changed"
        );
    }
}

#[test]
fn a_failing_run_gets_a_row_and_the_sweep_goes_on() {
    let dir = common::empty_dir("sweep-fail");
    // x = -1.2 m is out of the arm's reach: inverse kinematics fails at run time.
    let file = sweep_file(
        &dir,
        "[set]\n\"sim.duration_s\" = 0.4\n\"stop.max_translation_error_mm\" = 5000.0\n[grid]\n\"initial.camera_pose.xyz.0\" = [-1.2, 0.35]\n",
    );
    let out = dir.join("out");
    let (report, _) = library_sweep(&file, &out, None);
    assert_eq!((report.ran, report.failed, report.complete), (2, 1, true));
    let (header, records) = read_table(&out.join("runs.csv"), false).unwrap();
    assert_eq!(header.last().map(String::as_str), Some("error"));
    assert_eq!(records[&0].get("stop_reason"), Some(PIPELINE_FAILED));
    assert_eq!(records[&0].get("converged"), Some("false"));
    assert!(
        records[&0].get("error").unwrap().contains("IK"),
        "{:?}",
        records[&0]
    );
    assert_eq!(records[&1].get("stop_reason"), Some("duration-elapsed"));
    assert_eq!(records[&1].get("error"), None);
    let md = report.aggregate_md.unwrap();
    assert!(md.contains("| -1.2 | 1 | 1 | 0 % |"), "{md}");
}

#[test]
fn keep_runs_keeps_each_runs_folder_and_nothing_else_by_default() {
    let dir = common::empty_dir("sweep-keep");
    let file = sweep_file(
        &dir,
        "seeds = [1, 2]\n[set]\n\"sim.duration_s\" = 0.4\n\"output.plots\" = false\n",
    );
    let kept = dir.join("kept");
    let plain = dir.join("plain");
    sweep_cli(&file, &kept, &["--keep-runs"]);
    sweep_cli(&file, &plain, &[]);
    for id in ["0", "1"] {
        let run = kept.join("runs").join(id);
        assert!(run.join("summary.json").is_file() && run.join("telemetry.csv").is_file());
        assert!(
            run.join("report.html").is_file(),
            "each kept run has its page"
        );
    }
    let names: Vec<String> = std::fs::read_dir(&plain)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    assert!(!plain.join("runs").exists(), "{names:?}");
    assert!(
        names.iter().all(|n| n == "sweep.json"
            || n == ".homography-servo-files"
            || n == "runs.csv"
            || n == "report.html"
            || n.starts_with("aggregate.")),
        "{names:?}"
    );
}

#[test]
fn bad_sweep_files_give_errors_naming_the_key_before_any_run() {
    let dir = common::empty_dir("sweep-bad");
    let cases = [
        ("sweeps = 3\n", "sweeps"),
        (
            "[grid]\n\"camera.pixel_noise_px\" = []\n",
            "camera.pixel_noise_px",
        ),
        (
            "[random]\ndraws = 2\n\"initial.camera_pose.xyz.0\" = { uniform = [1, 0] }\n",
            "initial.camera_pose.xyz.0",
        ),
        (
            "[grid]\n\"camera.focal_px\" = [500, 800]\n",
            "camera.focal_px",
        ),
        (
            "[grid]\n\"initial.camera_pose.xyz.3\" = [0.1, 0.2]\n",
            "initial.camera_pose.xyz.3",
        ),
        (
            "[grid]\n\"camera.pixel_noise_px\" = [0.5, -1.0]\n",
            "camera.pixel_noise_px",
        ),
        ("[set]\n\"sim.duration\" = 1.0\n", "sim.duration"),
        (
            "[random]\ndraws = 2\n\"estimator.stack_size\" = { uniform = [5, 20] }\n",
            "estimator.stack_size",
        ),
    ];
    for (i, (body, key)) in cases.iter().enumerate() {
        let file = sweep_file(&dir, body);
        let out = dir.join(format!("out{i}"));
        let o = cli(&[
            "sweep",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--projected",
        ]);
        let stderr = common::stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{body}");
        assert!(stderr.contains(key), "{body}: {stderr}");
        assert!(stderr.contains("sweep.toml"), "{body}: {stderr}");
        assert!(!out.exists(), "{body}: a run started");
    }
    // Results of another sweep are not mixed in.
    let out = dir.join("mixed");
    let a = sweep_file(&dir, "[set]\n\"sim.duration_s\" = 0.4\n");
    sweep_cli(&a, &out, &[]);
    let b = sweep_file(&dir, "[set]\n\"sim.duration_s\" = 0.5\n");
    let o = cli(&[
        "sweep",
        b.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--projected",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(common::stderr(&o).contains("holds another sweep"));
    let o = cli(&["sweep", b.to_str().unwrap(), "--out", "x", "--shard", "3/2"]);
    assert!(common::stderr(&o).contains("3/2"));
    // More shards than runs: some shard would hold none (an empty aggregate, exit 0).
    let four = sweep_file(
        &dir,
        "[grid]\n\"camera.pixel_noise_px\" = [0.0, 0.1, 0.2, 0.3]\n",
    );
    let few = dir.join("few");
    let o = cli(&[
        "sweep",
        four.to_str().unwrap(),
        "--out",
        few.to_str().unwrap(),
        "--shard",
        "5/8",
    ]);
    let stderr = common::stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("5/8") && stderr.contains("4 runs"),
        "{stderr}"
    );
    assert!(!few.exists(), "a shard started");
    // A folder that is no sweep's is named as such when merged.
    let plain = dir.join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    let merged = dir.join("merged-plain");
    let o = cli(&["merge", merged.to_str().unwrap(), plain.to_str().unwrap()]);
    let stderr = common::stderr(&o);
    assert!(
        stderr.contains("is not a sweep folder") && !stderr.contains("another sweep"),
        "{stderr}"
    );
    // The size refusal names every factor of its product.
    let huge = sweep_file(&dir, "seeds = [1, 2, 3]\n[grid]\n\"camera.pixel_noise_px\" = [0.0, 0.1]\n[random]\ndraws = 100000000\n\"estimator.stack_size\" = { uniform = [5, 20] }\n");
    let o = cli(&[
        "sweep",
        huge.to_str().unwrap(),
        "--out",
        dir.join("huge").to_str().unwrap(),
    ]);
    let stderr = common::stderr(&o);
    assert!(stderr.contains("= 2 × 100000000 × 3"), "{stderr}");
}

#[test]
fn a_sweep_file_with_an_unknown_key_is_named_once() {
    let dir = common::empty_dir("sweep-bad-key");
    let file = common::write_sweep_file(&dir, "bad.toml", "bogus = 3\n");
    let out = dir.join("out");
    let o = common::cli(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    let err = common::failed(&o);
    assert!(err.contains("bad.toml"), "{err}");
    assert_eq!(err.matches("unknown field `bogus`").count(), 1, "{err}");
    assert!(!out.join("runs.csv").exists());
}

/// Every shipped study in `studies/` parses, its base scenario loads and every key it sets
/// or varies is checked against it (`SweepSpec::load_and_check`), and each run's overrides
/// give a scenario that validates.
#[test]
fn every_shipped_study_loads_and_checks_its_keys() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("studies");
    let mut checked = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let spec = SweepSpec::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
        let base = spec
            .load_and_check()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let runs = spec.total_runs().unwrap();
        assert!(runs >= 1, "{}", path.display());
        for id in [0, runs - 1] {
            let mut s = base.clone();
            s.apply_overrides(&spec.plan(id).overrides)
                .unwrap_or_else(|e| panic!("{} run {id}: {e}", path.display()));
            s.validate(&s.default_base_dir())
                .unwrap_or_else(|e| panic!("{} run {id}: {e}", path.display()));
        }
        checked.push(path.file_name().unwrap().to_string_lossy().into_owned());
    }
    checked.sort();
    assert!(
        checked.len() >= 5 && checked.iter().any(|n| n == "picture-degraded.toml"),
        "{checked:?}"
    );
}
