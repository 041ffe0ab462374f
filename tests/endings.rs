//! Every way a run ends keeps its results: the CLI's exit statuses, the files each ending
//! leaves, interrupts, the output folder's hygiene, and the bounds `check` enforces before
//! a run starts. Runs here use `--projected` (no renderer) and short durations.

use std::path::Path;
use std::process::{Command, Output};

use homography_servo::control::Observation;
use homography_servo::outcome::{Stage, StopReason};
use homography_servo::report::read_telemetry_csv;
use homography_servo::scenario::Scenario;
use homography_servo::sim::arm::{run_arm, FeatureLoss, FeatureSource, View};
use homography_servo::sim::runner::{arm_loop_config, load_arm};
use homography_servo::sim::NoObserver;

mod common;
use common::{cli, fresh_dir, regulation_path, stderr, EXE};

/// `run` on the default scenario with `--projected` and these overrides into `out`.
fn run_projected(out: &Path, set: &[&str]) -> Output {
    let mut cmd = Command::new(EXE);
    cmd.arg("run").arg(regulation_path()).arg("--projected");
    for s in set {
        cmd.args(["--set", s]);
    }
    cmd.arg("--out").arg(out);
    cmd.output().expect("the binary runs")
}

fn summary(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

/// The results every ending leaves: summary, telemetry with one row per frame, plots, the
/// page, and no partial file.
fn assert_complete_results(out: &Path) -> serde_json::Value {
    let s = summary(out);
    let telemetry = read_telemetry_csv(out.join("telemetry.csv")).expect("telemetry.csv");
    assert_eq!(
        telemetry.rows.len() as u64,
        s["frames"].as_u64().unwrap(),
        "one telemetry row per frame"
    );
    for plot in ["errors.png", "depth.png", "features.png", "camera_path.png"] {
        assert!(out.join(plot).is_file(), "{plot} missing");
    }
    // The page says how the run ended.
    let page = std::fs::read_to_string(out.join("report.html")).expect("report.html");
    let reason = s["stop_reason"].as_str().unwrap();
    assert!(
        page.contains(&format!("<td>{reason}</td>")),
        "report.html lacks {reason}"
    );
    let partial: Vec<_> = std::fs::read_dir(out)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains(".partial"))
        .collect();
    assert!(partial.is_empty(), "partial files left: {partial:?}");
    s
}

#[test]
fn latency_warm_up_frames_are_rows_without_features() {
    let out = fresh_dir("latency");
    let o = run_projected(&out, &["sim.duration_s=0.5", "camera.latency_frames=1"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let s = assert_complete_results(&out);
    assert_eq!(s["stop_reason"], "duration-elapsed");
    assert_eq!(s["frames"], 16);
    assert_eq!(
        s["frames_with_features"], 15,
        "the first frame waits for its image"
    );
    let t = read_telemetry_csv(out.join("telemetry.csv")).unwrap();
    assert!(!t.rows[0].features_valid);
    assert!(t.rows[0].features.iter().all(|f| f.is_none()));
    assert!(t.rows[1].features_valid && t.rows[1].features.iter().all(|f| f.is_some()));
    let stdout = common::stdout(&o);
    assert!(
        stdout.contains("\"stop_reason\": \"duration-elapsed\""),
        "{stdout}"
    );
}

#[test]
fn feature_loss_keeps_its_results() {
    let out = fresh_dir("loss");
    let o = run_projected(&out, &["sim.duration_s=2", "control.k_v=1e12"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let s = assert_complete_results(&out);
    assert_eq!(s["stop_reason"], "features-lost");
    assert!(
        s["stop_message"].as_str().unwrap().contains("out of view"),
        "{}",
        s["stop_message"]
    );
    let t = read_telemetry_csv(out.join("telemetry.csv")).unwrap();
    assert!(!t.rows.last().unwrap().features_valid);
}

#[test]
fn divergence_keeps_its_results() {
    let out = fresh_dir("diverged");
    // The start is 25.4° off: a 20° limit stops the run at its first frame.
    let o = run_projected(
        &out,
        &["sim.duration_s=1", "stop.max_rotation_error_deg=20"],
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let s = assert_complete_results(&out);
    assert_eq!(s["stop_reason"], "diverged");
    assert_eq!(s["frames"], 1);
    assert_eq!(s["converged"], false);
}

#[test]
fn sigint_stops_the_run_and_writes_what_it_has() {
    let out = fresh_dir("sigint");
    let child = common::spawn_long_run(&out);
    // Wait until the run is under way (its telemetry is being streamed), then interrupt.
    common::wait_until_running(&out);
    std::thread::sleep(std::time::Duration::from_millis(1000));
    assert!(common::send_signal(&child, "INT"));
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let s = assert_complete_results(&out);
    assert_eq!(s["stop_reason"], "interrupted");
    let sim = s["simulated_time_s"].as_f64().unwrap();
    assert!(sim > 0.0 && sim < 3000.0, "interrupted at {sim} s");
}

#[test]
fn sigterm_is_an_interrupt_too() {
    let out = fresh_dir("sigterm");
    let child = common::spawn_long_run(&out);
    common::wait_until_running(&out);
    common::send_signal(&child, "TERM");
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert_eq!(summary(&out)["stop_reason"], "interrupted");
}

#[test]
fn a_second_run_leaves_only_its_own_files() {
    let out = fresh_dir("second");
    let o = run_projected(&out, &["sim.duration_s=0.5"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(out.join("errors.png").is_file());
    std::fs::write(out.join("my-notes.txt"), "not the tool's").unwrap();
    let o = run_projected(&out, &["sim.duration_s=0.5", "output.plots=false"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            ".homography-servo-files",
            "my-notes.txt",
            "report.html",
            "summary.json",
            "telemetry.csv"
        ]
    );
    let stdout = common::stdout(&o);
    assert!(
        stdout.contains("1 files in") && stdout.contains("left in place"),
        "{stdout}"
    );
}

#[test]
fn an_unusable_out_dir_fails_before_simulating() {
    let dir = fresh_dir("notadir");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, "x").unwrap();
    let o = run_projected(&file.join("out"), &["sim.duration_s=600"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("a-file/out"), "{err}");
    assert!(o.stdout.is_empty(), "nothing was simulated");
}

#[test]
fn exit_statuses_are_distinct() {
    // Usage errors: clap's own, and options that would silently do nothing.
    assert_eq!(cli(&["run"]).status.code(), Some(2));
    assert_eq!(cli(&["frobnicate"]).status.code(), Some(2));
    let reg = regulation_path();
    let reg = reg.to_str().unwrap();
    for (args, why) in [
        (
            vec!["run", reg, "--frames", "--projected"],
            "--frames needs --out",
        ),
        (
            vec!["run", reg, "--frames", "--projected", "--out", "/tmp/hs-x"],
            "--frames needs rendered features",
        ),
    ] {
        let o = cli(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(stderr(&o).contains(why), "{}", stderr(&o));
    }
    // An error: a scenario that does not exist.
    assert_eq!(
        cli(&["check", "/no/such/scenario.toml"]).status.code(),
        Some(1)
    );
    // Converged: the default scenario with the ideal projection.
    let o = cli(&["run", reg, "--projected"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[test]
fn check_rejects_what_run_cannot_do_and_names_the_key() {
    let cases: [(&[&str], &str); 10] = [
        (&["estimator.stack_size=4000000000"], "estimator.stack_size"),
        (&["sim.duration_s=1e9"], "sim.duration_s"),
        (&["sim.physics_rate_hz=3e9"], "sim.physics_rate_hz"),
        (&["camera.width=100000"], "camera.width"),
        (&["camera.pixel_noise_px=1e12"], "camera.pixel_noise_px"),
        (&["desired.standoff_m=100"], "too small to detect"),
        (&["target.dot_radius_m=0.0001"], "too small to detect"),
        (&["estimator.window_frames=400"], "estimator.window_frames"),
        (
            &["stop.max_translation_error_mm=100"],
            "stop.max_translation_error_mm",
        ),
        (
            &[
                "camera.fx=2000",
                "camera.fy=2000",
                "target.dot_radius_m=0.049",
            ],
            "too large for the detector",
        ),
    ];
    for (set, expect) in cases {
        let mut args = vec!["check".to_string(), regulation_path().display().to_string()];
        for kv in set {
            args.extend(["--set".to_string(), kv.to_string()]);
        }
        let o = Command::new(EXE).args(&args).output().unwrap();
        assert_eq!(o.status.code(), Some(1), "{set:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(expect), "{set:?}: {}", stderr(&o));
    }
}

#[test]
fn small_inputs_get_clear_messages() {
    let reg = regulation_path();
    let reg = reg.to_str().unwrap();
    // The largest u64 seed is a seed.
    let o = cli(&["check", reg, "--set", "sim.seed=18446744073709551615"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // A folder as URDF or texture.
    let dir = fresh_dir("folder");
    std::fs::create_dir_all(&dir).unwrap();
    let set = format!("robot.urdf={}", dir.display());
    let o = cli(&["check", reg, "--set", &set]);
    assert!(
        stderr(&o).contains("is a directory, not a file"),
        "{}",
        stderr(&o)
    );
    // A text file named .png.
    let fake = dir.join("fake.png");
    std::fs::write(&fake, "not a picture").unwrap();
    let set = format!("target.texture={}", fake.display());
    let o = cli(&["check", reg, "--set", &set]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("does not decode"), "{}", stderr(&o));
    // Errors are not printed twice.
    let o = cli(&["check", reg, "--set", "robot.camera_link=nope"]);
    let err = stderr(&o);
    assert_eq!(err.matches("no link named").count(), 1, "{err}");
}

/// A source whose every point is the same pixel: the homography cannot be estimated.
struct Degenerate {
    calls: usize,
    inner: homography_servo::sim::arm::ProjectedFeatures,
}

impl FeatureSource for Degenerate {
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
        self.calls += 1;
        let Observation::Dots(px) = self.inner.observe(view)? else {
            return Err(FeatureLoss::Source("dots expected".into()));
        };
        if self.calls <= 3 {
            return Ok(Observation::Dots(px)); // reference, initial and desired images
        }
        Ok(Observation::Dots(vec![px[0]; px.len()]))
    }
}

#[test]
fn a_failing_stage_is_named_and_the_arm_stops() {
    let path = regulation_path();
    let s = Scenario::from_file(&path).unwrap();
    let base = s.default_base_dir();
    let mut arm = load_arm(&s, &base).unwrap();
    let cfg = arm_loop_config(&s, &base, &mut arm).unwrap();
    let mut src = Degenerate {
        calls: 0,
        inner: homography_servo::sim::arm::ProjectedFeatures::new(
            cfg.servo.intrinsics,
            cfg.points_world.clone(),
            0.0,
            0,
        ),
    };
    let run = run_arm(&mut arm, &mut src, &cfg, &mut NoObserver).unwrap();
    assert_eq!(run.stop.reason, StopReason::PipelineFailed);
    assert_eq!(run.stop.stage, Some(Stage::Homography));
    assert!(
        run.stop.message.contains("coincide"),
        "{}",
        run.stop.message
    );
    assert_eq!(run.rows.len(), 1);
    let (_, qd) = arm.joint_state();
    assert!(qd.iter().all(|v| v.abs() < 1e-3), "{qd:?}");
}

#[test]
fn a_run_without_xdg_runtime_dir_prints_no_error() {
    let out = fresh_dir("xdg");
    let o = Command::new(EXE)
        .args(["render"])
        .arg(regulation_path())
        .arg("--out")
        .arg(&out)
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
    assert!(!err.contains("error"), "{err}");
}

#[test]
fn results_that_cannot_be_written_still_reach_stdout() {
    let out = fresh_dir("unwritable");
    let child = common::spawn_long_run(&out);
    common::wait_until_running(&out);
    // The folder disappears under the running simulation: nothing can be put in place.
    std::fs::remove_dir_all(&out).unwrap();
    common::send_signal(&child, "INT");
    let o = child.wait_with_output().unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let stdout = common::stdout(&o);
    assert!(
        stdout.contains("\"stop_reason\": \"write-failed\""),
        "{stdout}"
    );
    assert!(stdout.contains("\"failed_stage\": \"output\""), "{stdout}");
    assert!(stderr(&o).contains("telemetry.csv"), "{}", stderr(&o));
}

/// `summary.json` names the adapter and backend that drew a run (none for `--projected`),
/// and a fallback from the first choice (Vulkan made unavailable here) is warned of with
/// the reason, not taken in silence.
#[test]
fn the_renderer_is_named_and_a_fallback_warned_of() {
    let short = [
        "--set",
        "sim.duration_s=0.3",
        "--set",
        "estimator.window_frames=3",
    ];
    let run = |out: &Path, extra: &[&str], vulkan: bool| -> Output {
        let mut c = Command::new(EXE);
        c.arg("run").arg(regulation_path()).arg("--out").arg(out);
        c.args(short).args(extra);
        if !vulkan {
            c.env("VK_ICD_FILENAMES", "/nonexistent/icd.json");
        }
        c.output().unwrap()
    };
    let out = fresh_dir("renderer-named");
    run(&out, &[], true);
    let renderer = summary(&out)["renderer"]
        .as_str()
        .unwrap_or_default()
        .to_string();
    assert!(renderer.contains("driver"), "{renderer}");
    let projected = fresh_dir("renderer-projected");
    run(&projected, &["--projected"], true);
    assert!(summary(&projected).get("renderer").is_none());
    let fallback = fresh_dir("renderer-fallback");
    let o = run(&fallback, &[], false);
    let err = stderr(&o);
    assert!(
        err.contains("no adapter for vulkan") && err.contains("instead"),
        "{err}"
    );
    let renderer = summary(&fallback)["renderer"]
        .as_str()
        .unwrap_or_default()
        .to_string();
    assert!(renderer.contains("(gl,"), "{renderer}");
}
