//! Nothing a user does loses a result: an output folder has one writer (a second one is
//! refused at once, naming the folder and the running process) and one kind (run, sweep,
//! comparison, merge); a run's results replace the previous ones only when complete, so a
//! killed run leaves them intact. And the exit statuses: 4 for an interrupted `sweep` or
//! `compare`, 2 for every usage error. Runs here are real processes of the built binary
//! with `--projected` features.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

mod common;
use common::{cli, empty_dir, fresh_dir, regulation_path, send_signal, stderr, EXE};

const STAGING: &str = ".homography-servo-staging";
const LOCK: &str = ".homography-servo-lock";

/// `run` on the default scenario, `--projected`, with these overrides, into `out`.
fn run(out: &Path, set: &[&str]) -> Output {
    command(out, set).output().expect("the binary runs")
}

fn command(out: &Path, set: &[&str]) -> Command {
    let mut cmd = Command::new(EXE);
    cmd.arg("run").arg(regulation_path()).arg("--projected");
    for s in set {
        cmd.args(["--set", s]);
    }
    cmd.arg("--out").arg(out);
    cmd
}

/// A run long enough to be caught in the act (3000 s simulated), its output captured.
fn spawn_long(out: &Path) -> Child {
    command(out, &["sim.duration_s=3000"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts")
}

/// Wait (up to 20 s) for `cond`; whether it came.
fn wait_for(mut cond: impl FnMut() -> bool) -> bool {
    let t0 = Instant::now();
    while !cond() {
        if t0.elapsed() > Duration::from_secs(20) {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    true
}

/// Wait until the process `pid` holds `dir` and streams its telemetry into the staging
/// folder.
fn wait_until_writing(dir: &Path, pid: u32) {
    let staged = dir.join(STAGING).join(".telemetry.partial.csv");
    let lock = dir.join(LOCK);
    assert!(
        wait_for(|| staged.is_file()
            && std::fs::read_to_string(&lock).is_ok_and(|t| t.contains(&format!("pid {pid}\n")))),
        "process {pid} never started writing into {}",
        dir.display()
    );
}

fn read(p: &Path) -> Vec<u8> {
    std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&read(&dir.join("summary.json"))).unwrap()
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A sweep file on the default scenario: `draws` random starts of `duration_s` each.
fn sweep_file(dir: &Path, name: &str, draws: u32, duration_s: f64) -> PathBuf {
    let body = format!(
        "[set]\n\"sim.duration_s\" = {duration_s}\n[random]\ndraws = {draws}\n\"initial.camera_pose.xyz.1\" = {{ uniform = [0.08, 0.14] }}\n"
    );
    common::write_sweep_file(dir, name, &body)
}

fn sweep(file: &Path, out: &Path, extra: &[&str]) -> Output {
    common::sweep_projected(file, out, extra)
}

#[test]
fn a_second_writer_is_refused_at_once_naming_the_folder_and_the_process() {
    let out = fresh_dir("two-writers");
    let first = spawn_long(&out);
    let pid = first.id();
    wait_until_writing(&out, pid);
    // The second run, started while the first one writes: refused before simulating.
    let t0 = Instant::now();
    let o = run(&out, &["sim.duration_s=0.5"]);
    let took = t0.elapsed().as_secs_f64();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(took < 10.0, "refused after {took:.1} s");
    assert!(
        o.stdout.is_empty(),
        "nothing was simulated: {}",
        common::stdout(&o)
    );
    assert!(
        err.contains(&format!("the folder {} is in use", out.display())),
        "{err}"
    );
    assert!(err.contains(&format!("process {pid}")), "{err}");
    assert!(
        err.contains("sim.duration_s=3000"),
        "names the command: {err}"
    );
    // A sweep or a comparison into it is refused the same way.
    let dir = empty_dir("two-writers-sweep");
    let file = sweep_file(&dir, "s.toml", 2, 0.5);
    let o = sweep(&file, &out, &[]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains(&format!("process {pid}")),
        "{}",
        stderr(&o)
    );
    // The first run goes on and ends with its own results, all of them.
    assert!(send_signal(&first, "INT"));
    let o = first.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let s = summary(&out);
    assert_eq!(s["stop_reason"], "interrupted");
    let telemetry = homography_servo::report::read_telemetry_csv(out.join("telemetry.csv"))
        .expect("telemetry.csv");
    assert_eq!(
        telemetry.rows.len() as u64,
        s["frames"].as_u64().unwrap(),
        "the summary and the telemetry are of one run"
    );
    assert!(!out.join(STAGING).exists());
    assert!(
        !out.join(LOCK).exists(),
        "the lock file goes with its writer"
    );
}

#[test]
fn a_killed_second_run_leaves_the_first_results_intact() {
    let out = fresh_dir("killed-second");
    let o = run(&out, &["sim.duration_s=0.5"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let files = names(&out);
    let telemetry = read(&out.join("telemetry.csv"));
    let summary_bytes = read(&out.join("summary.json"));
    let mut second = spawn_long(&out);
    wait_until_writing(&out, second.id());
    std::thread::sleep(Duration::from_millis(300));
    // While it runs, the first run's results are all there, untouched.
    assert_eq!(read(&out.join("telemetry.csv")), telemetry);
    second.kill().unwrap(); // SIGKILL: no chance to clean up
    second.wait().unwrap();
    assert_eq!(read(&out.join("telemetry.csv")), telemetry);
    assert_eq!(read(&out.join("summary.json")), summary_bytes);
    assert!(out.join(STAGING).is_dir(), "the killed run's leftovers");
    // Its lock file is left behind but blocks no one; the next run removes the leftovers
    // and replaces the results.
    let o = run(&out, &["sim.duration_s=0.6"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert_eq!(names(&out), files);
    assert_eq!(summary(&out)["simulated_time_s"].as_f64(), Some(0.6));
    assert_ne!(read(&out.join("telemetry.csv")), telemetry);
}

#[test]
fn a_lock_file_without_its_process_blocks_no_one() {
    let out = empty_dir("stale-lock");
    std::fs::write(
        out.join(LOCK),
        "pid 999999\ncommand homography-servo run gone\n",
    )
    .unwrap();
    let o = run(&out, &["sim.duration_s=0.5"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert_eq!(summary(&out)["simulated_time_s"].as_f64(), Some(0.5));
    assert!(!out.join(LOCK).exists());
}

#[test]
fn folders_of_another_kind_are_refused_and_left_as_they_are() {
    let dir = empty_dir("kinds");
    let run_dir = dir.join("run");
    assert_eq!(
        run(&run_dir, &["sim.duration_s=0.5"]).status.code(),
        Some(3)
    );
    let manifest = std::fs::read_to_string(run_dir.join(".homography-servo-files")).unwrap();
    assert!(manifest.contains("# kind = run\n"), "{manifest}");
    let run_files = names(&run_dir);
    let file = sweep_file(&dir, "s.toml", 2, 0.5);
    let sweep_dir = dir.join("sweep");
    let o = sweep(&file, &sweep_dir, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let manifest = std::fs::read_to_string(sweep_dir.join(".homography-servo-files")).unwrap();
    assert!(manifest.contains("# kind = sweep\n"), "{manifest}");
    let sweep_runs = read(&sweep_dir.join("runs.csv"));

    let refused = |o: Output, folder: &Path, holds: &str, writer: &str| {
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        let expect = format!(
            "the folder {} holds {holds} (written by `{writer}`)",
            folder.display()
        );
        assert!(err.contains(&expect), "expected `{expect}` in: {err}");
    };
    // `run` into a sweep's folder, `sweep` and `compare` into a run's.
    refused(
        run(&sweep_dir, &[]),
        &sweep_dir,
        "a sweep's results",
        "sweep",
    );
    refused(
        sweep(&file, &run_dir, &[]),
        &run_dir,
        "a run's results",
        "run",
    );
    let reg = regulation_path();
    let reg = reg.to_str().unwrap();
    let compare = |out: &Path| {
        cli(&[
            "compare",
            reg,
            "--projected",
            "--laws",
            "paper,ibvs",
            "--set",
            "sim.duration_s=0.5",
            "--out",
            out.to_str().unwrap(),
        ])
    };
    refused(compare(&run_dir), &run_dir, "a run's results", "run");
    // A comparison's folder is its own kind.
    let cmp_dir = dir.join("compare");
    let o = compare(&cmp_dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    refused(
        run(&cmp_dir, &[]),
        &cmp_dir,
        "a comparison of control laws",
        "compare",
    );
    refused(
        sweep(&file, &cmp_dir, &[]),
        &cmp_dir,
        "a comparison of control laws",
        "compare",
    );
    let o = compare(&cmp_dir);
    assert_eq!(
        o.status.code(),
        Some(0),
        "a comparison reruns into its folder"
    );
    // `render` writes a folder of its own kind, and not into a run's.
    common::setup_env();
    let render = |out: &Path| cli(&["render", reg, "--out", out.to_str().unwrap()]);
    refused(render(&run_dir), &run_dir, "a run's results", "run");
    let render_dir = dir.join("render");
    let o = render(&render_dir);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let manifest = std::fs::read_to_string(render_dir.join(".homography-servo-files")).unwrap();
    assert!(
        manifest.contains("# kind = render\ncamera_0000.png\noutside_0000.png\n"),
        "{manifest}"
    );
    refused(
        run(&render_dir, &[]),
        &render_dir,
        "a scenario's first camera frame and outside view",
        "render",
    );
    let o = render(&render_dir);
    assert_eq!(o.status.code(), Some(0), "a render redraws into its folder");
    // `merge` into a run's folder, and into a folder holding another sweep.
    let merge = |out: &Path| cli(&["merge", out.to_str().unwrap(), sweep_dir.to_str().unwrap()]);
    refused(merge(&run_dir), &run_dir, "a run's results", "run");
    let other_file = sweep_file(&dir, "other.toml", 3, 0.5);
    let other_dir = dir.join("other");
    assert_eq!(sweep(&other_file, &other_dir, &[]).status.code(), Some(0));
    let other_runs = read(&other_dir.join("runs.csv"));
    let o = merge(&other_dir);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains(&format!("{} holds another sweep", other_dir.display())),
        "{err}"
    );
    assert_eq!(
        read(&other_dir.join("runs.csv")),
        other_runs,
        "not replaced"
    );
    // A merge into a new folder is of kind merge; a sweep completes it.
    let merged = dir.join("merged");
    let o = merge(&merged);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let manifest = std::fs::read_to_string(merged.join(".homography-servo-files")).unwrap();
    assert!(manifest.contains("# kind = merge\n"), "{manifest}");
    let o = sweep(&file, &merged, &[]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // Nothing refused was touched.
    assert_eq!(names(&run_dir), run_files);
    assert_eq!(read(&sweep_dir.join("runs.csv")), sweep_runs);
}

#[test]
fn an_out_that_is_a_file_is_named_as_a_file() {
    let dir = empty_dir("out-file");
    let file = dir.join("results.txt");
    std::fs::write(&file, "mine").unwrap();
    let sweep_toml = sweep_file(&dir, "s.toml", 2, 0.5);
    let reg = regulation_path();
    let reg = reg.to_str().unwrap();
    let f = file.to_str().unwrap();
    let below = file.join("x");
    let below = below.to_str().unwrap();
    for args in [
        vec!["run", reg, "--projected", "--out", f],
        vec![
            "sweep",
            sweep_toml.to_str().unwrap(),
            "--projected",
            "--out",
            f,
        ],
        vec!["compare", reg, "--projected", "--out", f],
        vec!["render", reg, "--out", f],
        vec!["merge", f, dir.to_str().unwrap()],
    ] {
        let o = cli(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains(&format!("the output folder {f} is a file, not a folder")),
            "{args:?}: {err}"
        );
        assert!(!err.contains("os error"), "{args:?}: {err}");
    }
    let o = cli(&["run", reg, "--projected", "--out", below]);
    let err = stderr(&o);
    assert!(
        err.contains(&format!(
            "the output folder {below} cannot be made: {f} is a file, not a folder"
        )),
        "{err}"
    );
    assert_eq!(read(&file), b"mine");
}

#[test]
fn every_usage_error_exits_2() {
    let dir = empty_dir("usage");
    let file = sweep_file(&dir, "s.toml", 2, 0.5);
    let file = file.to_str().unwrap();
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let reg = regulation_path();
    let reg = reg.to_str().unwrap();
    let cases: [(Vec<&str>, &str); 7] = [
        (
            vec!["sweep", file, "--out", out, "--jobs", "0"],
            "need at least one worker",
        ),
        (
            vec!["sweep", file, "--out", out, "--shard", "0/2"],
            "need 1 ≤ K ≤ N",
        ),
        (
            vec!["compare", reg, "--laws", "foo", "--out", out],
            "unknown law `foo`",
        ),
        (
            vec!["compare", reg, "--laws", "paper,paper", "--out", out],
            "listed twice",
        ),
        (
            vec!["run", reg, "--projected", "--set", "no_such.key=1"],
            "no_such",
        ),
        (
            vec!["check", reg, "--set", "sim.duration_s"],
            "sim.duration_s",
        ),
        (
            vec!["render", reg, "--set", "camera.width=wide"],
            "camera.width",
        ),
    ];
    for (args, expect) in cases {
        let o = cli(&args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(expect), "{args:?}: {err}");
    }
    assert!(!Path::new(out).exists(), "no folder made for a usage error");
}

#[test]
fn an_interrupted_sweep_exits_4_and_resumes() {
    let dir = empty_dir("sweep-int");
    let file = sweep_file(&dir, "s.toml", 60, 1.0);
    let out = dir.join("out");
    let child = Command::new(EXE)
        .arg("sweep")
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--projected", "--jobs", "1"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let runs = out.join("runs.csv");
    let lines = || std::fs::read_to_string(&runs).map_or(0, |t| t.lines().count());
    assert!(wait_for(|| lines() >= 3), "no run recorded");
    // A second sweep into the folder while it runs: refused, naming the first.
    let o = sweep(&file, &out, &["--jobs", "1"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(
        stderr(&o).contains(&format!("in use: process {}", child.id())),
        "{}",
        stderr(&o)
    );
    assert!(send_signal(&child, "INT"));
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(
        err.contains(&format!("sweep {} interrupted", file.display())),
        "{err}"
    );
    assert!(err.contains("of 60 runs of the shard recorded"), "{err}");
    assert!(err.contains("rerun the same command to resume"), "{err}");
    let recorded = lines() - 1;
    assert!((2..60).contains(&recorded), "{recorded} runs recorded");
    let o = sweep(&file, &out, &["--jobs", "2"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        common::stdout(&o).contains(&format!("{recorded} skipped as recorded")),
        "{}",
        common::stdout(&o)
    );
    assert_eq!(lines(), 61);
}

#[test]
fn an_interrupted_comparison_exits_4() {
    let out = fresh_dir("compare-int");
    let reg = regulation_path();
    let child = Command::new(EXE)
        .arg("compare")
        .arg(&reg)
        .args(["--projected", "--laws", "paper,ibvs"])
        .args(["--set", "sim.duration_s=3000", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let staged = out
        .join("paper")
        .join(STAGING)
        .join(".telemetry.partial.csv");
    assert!(
        wait_for(|| staged.is_file()),
        "the comparison never started"
    );
    std::thread::sleep(Duration::from_millis(300));
    assert!(send_signal(&child, "INT"));
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(
        err.contains(&format!(
            "comparison interrupted: the runs so far are written in {}",
            out.display()
        )),
        "{err}"
    );
    for law in ["paper", "ibvs"] {
        assert_eq!(
            summary(&out.join(law))["stop_reason"],
            "interrupted",
            "{law}"
        );
    }
    let csv = std::fs::read_to_string(out.join("comparison.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
}
