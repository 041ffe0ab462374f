//! What a bad-input probe found, each as a test: allocations and set-up work bounded before
//! the run, a set-up that honours interrupts, `check` that dry-runs the first frame and
//! names the setting to blame, `run` refusing what `check` refuses, a lens fold found
//! anywhere in the image, messages that print values as the scenario file writes them, a
//! malformed URDF located, and dropped frames that do not end a run.

use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use homography_servo::outcome::StopReason;
use homography_servo::scenario::Scenario;
use homography_servo::sim::arm::{run_arm, ProjectedFeatures};
use homography_servo::sim::runner::{
    arm_loop_config, check_scenario, load_arm, render_scenario, run_scenario, FeatureMode,
    RunError, RunOptions,
};
use homography_servo::sim::{NoObserver, SimError};

mod common;
use common::{
    empty_dir, error_chain, fresh_dir, regulation_path, scenario, send_signal, setup_env, EXE,
};

/// The error of `check` on the default scenario with `set`, in words (its whole chain).
fn check_error(name: &str, set: &[&str]) -> (RunError, String) {
    setup_env();
    let s = scenario(name, set);
    let e = check_scenario(&s, &s.default_base_dir()).expect_err("check refuses it");
    let text = error_chain(&e);
    (e, text)
}

#[test]
fn a_latency_as_long_as_the_run_is_refused_before_anything_is_allocated() {
    // 10 s at 30 Hz: 300 frames. A latency of 1e9 frames used to abort on a 176 GB
    // allocation; one of 300 frames kept every image from the controller.
    for latency in ["1000000000", "300"] {
        let (e, text) = check_error(
            "regulation.toml",
            &[&format!("camera.latency_frames={latency}")],
        );
        assert!(matches!(e, RunError::Scenario(_)), "{text}");
        assert!(
            text.contains("camera.latency_frames") && text.contains("no image would reach"),
            "{text}"
        );
    }
    let s = scenario("regulation.toml", &["camera.latency_frames=299"]);
    s.validate(&s.default_base_dir())
        .expect("a latency inside the run is accepted");

    // The library's own guard, for a caller that builds the loop without a scenario.
    let s = scenario("regulation.toml", &[]);
    let base = s.default_base_dir();
    let mut arm = load_arm(&s, &base).unwrap();
    let mut cfg = arm_loop_config(&s, &base, &mut arm).unwrap();
    cfg.latency_frames = 1_000_000_000;
    let mut src = ProjectedFeatures::new(cfg.servo.intrinsics, cfg.points_world.clone(), 0.0, 0);
    let e = run_arm(&mut arm, &mut src, &cfg, &mut NoObserver).unwrap_err();
    assert!(
        matches!(
            e,
            SimError::InvalidConfig {
                field: "latency_frames",
                ..
            }
        ),
        "{e}"
    );
}

#[test]
fn the_set_up_images_are_bounded_before_the_run() {
    // Tracking: 601 desired images × 10000 captures used to run for hours, silently.
    let (_, text) = check_error("tracking.toml", &["desired.capture_frames=10000"]);
    assert!(
        text.contains("desired.capture_frames") && text.contains("6010001 images"),
        "{text}"
    );
    // A long but bounded set-up is accepted.
    let s = scenario("regulation.toml", &["reference.capture_frames=10000"]);
    s.validate(&s.default_base_dir()).unwrap();
}

/// The default scenario with 10000 reference captures (rendered: seconds of set-up).
fn long_set_up() -> Scenario {
    scenario("regulation.toml", &["reference.capture_frames=10000"])
}

#[test]
fn an_interrupt_during_the_set_up_ends_the_run_with_its_results() {
    setup_env();
    let s = long_set_up();
    let out = fresh_dir("bad-input-setup-interrupt");
    let flag = Arc::new(AtomicBool::new(false));
    let raiser = {
        let flag = flag.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(1500));
            flag.store(true, Ordering::SeqCst);
        })
    };
    let output = run_scenario(
        &s,
        &s.default_base_dir(),
        &RunOptions {
            out_dir: Some(out.clone()),
            interrupt: Some(flag),
            ..Default::default()
        },
    )
    .expect("an interrupted set-up is an ending, not an error");
    raiser.join().unwrap();
    assert_eq!(output.summary.stop_reason, StopReason::Interrupted);
    assert!(output.rows.is_empty());
    let message = &output.stop_message;
    assert!(
        message.contains("during the set-up (reference captures, "),
        "{message}"
    );
    let taken: usize = message
        .split("reference captures, ")
        .nth(1)
        .and_then(|m| m.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no capture count in {message}"));
    assert!(taken < 10_000, "{message}");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(
        summary.contains("\"stop_reason\": \"interrupted\""),
        "{summary}"
    );
    assert!(out.join("telemetry.csv").is_file());
}

#[test]
fn sigint_during_the_set_up_exits_4_with_the_results() {
    setup_env();
    let out = fresh_dir("bad-input-setup-sigint");
    let mut child = Command::new(EXE)
        .arg("run")
        .arg(regulation_path())
        .args(["--set", "reference.capture_frames=10000", "--out"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(2000));
    assert!(send_signal(&child, "INT"));
    let t0 = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break status;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the set-up ignored SIGINT"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    let mut stderr = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut stderr)
        .unwrap();
    assert_eq!(status.code(), Some(4), "{stderr}");
    assert!(stderr.contains("during the set-up"), "{stderr}");
    let summary = std::fs::read_to_string(out.join("summary.json")).unwrap();
    assert!(
        summary.contains("\"stop_reason\": \"interrupted\""),
        "{summary}"
    );
}

#[test]
fn check_dry_runs_the_first_frame_and_names_the_setting_to_blame() {
    for (set, key) in [
        ("calibration.fx=1e-6", "calibration.fx"),
        ("camera.blur_px=20", "camera.blur_px"),
        ("camera.image_noise=1", "camera.image_noise"),
    ] {
        let (e, text) = check_error("regulation.toml", &[set]);
        match &e {
            RunError::FirstFrame {
                culprit: Some(c), ..
            } => assert_eq!(c.key, key, "{text}"),
            other => panic!("{set}: not a first-frame refusal: {other}"),
        }
        assert!(text.contains(key) && text.contains("first frame"), "{text}");
    }
    // `run` blames its failing set-up the same way.
    let s = scenario("regulation.toml", &["camera.blur_px=20"]);
    let e = run_scenario(&s, &s.default_base_dir(), &RunOptions::default()).unwrap_err();
    assert!(
        matches!(&e, RunError::FirstFrame { culprit: Some(c), .. } if c.key == "camera.blur_px"),
        "{e}"
    );
    // The scenario without them passes, and says so.
    setup_env();
    let s = scenario("regulation.toml", &[]);
    let notes = check_scenario(&s, &s.default_base_dir()).unwrap();
    assert!(
        notes.iter().any(|n| n.starts_with("first frame:")),
        "{notes:?}"
    );
}

#[test]
fn a_lens_that_folds_inside_the_image_is_refused_by_check_and_render() {
    // Newton inverts every corner of k1 = -50 (onto the wrong branch): the corner test
    // passed it, and `render` drew a picture with no dots in it.
    let (_, text) = check_error("regulation.toml", &["camera.distortion=[-50.0, 0, 0, 0]"]);
    assert!(
        text.contains("camera.distortion") && text.contains("fold the image at pixel"),
        "{text}"
    );
    let s = scenario("regulation.toml", &["camera.distortion=[-50.0, 0, 0, 0]"]);
    let out = fresh_dir("bad-input-fold-render");
    let e = render_scenario(&s, &s.default_base_dir(), &out).unwrap_err();
    assert!(error_chain(&e).contains("camera.distortion"), "{e}");
    assert!(!out.join("camera_0000.png").exists());
    // The shipped imperfect camera's lens is one to one.
    let s = scenario("imperfect-camera.toml", &[]);
    s.validate(&s.default_base_dir()).unwrap();
}

/// A plain grey PNG of `w` × `h` in a fresh folder.
fn grey_png(tag: &str, w: u32, h: u32) -> PathBuf {
    let path = empty_dir(tag).join("texture.png");
    image::RgbImage::from_pixel(w, h, image::Rgb([200, 200, 200]))
        .save(&path)
        .unwrap();
    path
}

#[test]
fn a_texture_over_the_renderers_limit_is_refused_by_check() {
    let big = grey_png("bad-input-texture", 20_000, 40);
    let set = format!("target.texture=\"{}\"", big.display());
    let (e, text) = check_error("regulation.toml", &[&set]);
    assert!(matches!(e, RunError::Scenario(_)), "{text}");
    assert!(
        text.contains("target.texture") && text.contains("20000 × 40 px"),
        "{text}"
    );
    let fits = grey_png("bad-input-texture-fits", 512, 512);
    let s = scenario(
        "regulation.toml",
        &[&format!("target.texture=\"{}\"", fits.display())],
    );
    s.validate(&s.default_base_dir()).unwrap();
}

#[test]
fn run_refuses_the_unreachable_desired_pose_that_check_refuses() {
    // wrist_2 limited to [-1.9, -1.5]: the desired pose needs -1.20. The run used to
    // start and stall 82 mm short, reported only as "duration elapsed".
    let set = ["robot.joint_overrides.wrist_2_joint={lower=-1.9, upper=-1.5}"];
    let (_, checked) = check_error("regulation.toml", &set);
    let s = scenario("regulation.toml", &set);
    let e = run_scenario(
        &s,
        &s.default_base_dir(),
        &RunOptions {
            features: FeatureMode::Projected,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(matches!(e, RunError::Unreachable { .. }), "{e}");
    assert_eq!(error_chain(&e), checked);
    assert!(checked.contains("wrist_2_joint"), "{checked}");
}

#[test]
fn messages_print_values_as_the_scenario_file_writes_them() {
    let cases: [(&[&str], &str, &str); 5] = [
        (&["control.k_v=0.0"], "`control.k_v` = 0.0", "Scalar("),
        (&["calibration.fx=0.0"], "`calibration.fx` = 0.0", "Some("),
        (
            &["initial.camera_pose={xyz=[0.0, 0.0, 1e9], rpy=[0.0, 0.0, 0.0]}"],
            "{ rpy = [0.0, 0.0, 0.0], xyz = [0.0, 0.0, 1000000000.0] }",
            "PoseConfig",
        ),
        (
            &["estimator.z_hat0=0.2"],
            "`estimator.z_hat0` = 0.2",
            "(0.2, 0.5)",
        ),
        (
            &["estimator.window_frames=1001"],
            "lengthen sim.duration_s or shorten estimator.window_frames",
            "Some(",
        ),
    ];
    for (set, shown, never) in cases {
        let (_, text) = check_error("regulation.toml", set);
        assert!(text.contains(shown), "{set:?}: {text}");
        assert!(!text.contains(never), "{set:?}: {text}");
        for debug in ["Some(", "Scalar(", "Config {", "PerAxis("] {
            assert!(!text.contains(debug), "{set:?}: {text}");
        }
    }
}

#[test]
fn a_truncated_urdf_is_located_by_line_and_column() {
    let dir = empty_dir("bad-input-urdf");
    let full = std::fs::read_to_string(common::repo().join("robots/arm6.urdf")).unwrap();
    let cut: String = full.chars().take(3000).collect();
    let urdf = dir.join("arm6.urdf");
    std::fs::write(&urdf, &cut).unwrap();
    let line = cut.matches('\n').count() + 1;
    let column = cut.rsplit('\n').next().unwrap().chars().count() + 1;
    let set = format!("robot.urdf=\"{}\"", urdf.display());
    let s = scenario("regulation.toml", &[&set]);
    let e = s.validate(&s.default_base_dir()).unwrap_err().to_string();
    assert!(
        e.contains(&format!(
            "not well-formed XML at line {line}, column {column}"
        )),
        "{e}"
    );
    assert!(!e.contains("No elements found"), "{e}");
}

/// `run --projected` of the default scenario with `set`, through the library.
fn run_projected(set: &[&str]) -> homography_servo::sim::runner::RunOutput {
    let s = scenario("regulation.toml", set);
    run_scenario(
        &s,
        &s.default_base_dir(),
        &RunOptions {
            features: FeatureMode::Projected,
            ..Default::default()
        },
    )
    .unwrap()
}

#[test]
fn dropped_frames_keep_the_command_and_do_not_end_the_run() {
    // 30 % of the frames dropped, nothing else set: the run rides through them.
    let out = run_projected(&["camera.dropout_probability=0.3"]);
    assert!(
        out.summary.frames_dropped > 50,
        "{}",
        out.summary.frames_dropped
    );
    assert!(out.summary.converged, "{}", out.stop_message);
    assert!(out
        .summary
        .final_translation_error_mm
        .is_some_and(|e| e < 1.0));
    // A dropped frame repeats the previous command.
    let rows = &out.rows;
    let repeated = rows
        .windows(2)
        .filter(|w| !w[1].features_valid && w[0].features_valid)
        .filter(|w| w[1].twist_cmd == w[0].twist_cmd && w[0].twist_cmd != [0.0; 6])
        .count();
    assert!(repeated > 20, "{repeated} dropped frames kept the command");
    // The old behaviour on request: a dropped frame is a feature loss.
    let out = run_projected(&[
        "camera.dropout_probability=0.3",
        "stop.on_dropped_frame=\"feature-loss\"",
    ]);
    assert_eq!(out.summary.stop_reason, StopReason::FeaturesLost);
    assert_eq!(out.summary.frames_dropped, 1);
}

/// Every shipped scenario file still passes the bounds and the lens test.
#[test]
fn the_shipped_scenarios_pass_the_new_bounds() {
    let dir = common::repo().join("scenarios");
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::from_file(&path).unwrap();
            s.validate(&s.default_base_dir())
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        }
    }
}

#[test]
fn a_link_beside_a_dot_in_a_rendered_run_is_named_like_in_a_projected_run() {
    // A pole at y = 0.045 reaches the dots' image before any line of sight to their
    // centres or rims crosses it: the detector fails two frames before the projection is
    // occluded. That ended as features-lost with no link named.
    setup_env();
    let urdf = common::arm_with_pole("bad-input-pole", 0.5, 0.045);
    let mut s = scenario("regulation.toml", &["sim.duration_s=2.0"]);
    s.robot.as_mut().unwrap().urdf = urdf;
    for features in [FeatureMode::Rendered, FeatureMode::Projected] {
        let out = run_scenario(
            &s,
            &s.default_base_dir(),
            &RunOptions {
                features,
                ..Default::default()
            },
        )
        .unwrap();
        assert_eq!(
            out.summary.stop_reason,
            StopReason::FeaturesOccluded,
            "{features:?}: {}",
            out.stop_message
        );
        assert!(
            out.stop_message.contains("behind link `pole`"),
            "{features:?}: {}",
            out.stop_message
        );
    }
}

#[test]
fn urdf_faults_are_named_as_the_urdf_writes_them() {
    let full = std::fs::read_to_string(common::repo().join("robots/arm6.urdf")).unwrap();
    let first_axis = full.find("<axis xyz=\"").unwrap();
    let end = first_axis + full[first_axis..].find("/>").unwrap() + 2;
    let cases = [
        (
            format!(
                "{}<axis xyz=\"0 0 0\"/>{}",
                &full[..first_axis],
                &full[end..]
            ),
            "<axis xyz=\"0 0 0\"> is not a direction",
        ),
        (
            full.replacen("type=\"revolute\"", "type=\"wobbly\"", 1),
            "unknown variant `wobbly`",
        ),
    ];
    for (k, (urdf, shown)) in cases.into_iter().enumerate() {
        let path = empty_dir(&format!("bad-input-urdf-fault-{k}")).join("arm6.urdf");
        std::fs::write(&path, urdf).unwrap();
        let s = scenario(
            "regulation.toml",
            &[&format!("robot.urdf=\"{}\"", path.display())],
        );
        setup_env();
        let e = match s.validate(&s.default_base_dir()) {
            Err(e) => e.to_string(),
            Ok(()) => error_chain(&check_scenario(&s, &s.default_base_dir()).unwrap_err()),
        };
        assert!(e.contains(shown), "{e}");
        assert!(!e.contains("[["), "{e}");
        assert_eq!(e.matches(shown).count(), 1, "said once: {e}");
    }
}
