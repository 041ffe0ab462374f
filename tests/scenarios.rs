//! The shipped scenarios run through the library, end to end (rendered camera, dot
//! detection, homography, controller, concurrent learning, arm with dynamics), asserted
//! from ground truth. Thresholds are floors; each test prints what it reaches.

use std::path::PathBuf;

use homography_servo::control::Observation;
use homography_servo::outcome::StopReason;
use homography_servo::scenario::Scenario;
use homography_servo::sim::arm::{run_arm, FeatureLoss, FeatureSource, ProjectedFeatures, View};
use homography_servo::sim::runner::{
    check_scenario, run_scenario, FeatureMode, RunError, RunOptions, RunOutput,
};
use homography_servo::sim::NoObserver;

mod common;

/// A shipped scenario with overrides and the folder its relative paths start from.
fn scenario(name: &str, set: &[&str]) -> (Scenario, PathBuf) {
    let s = common::scenario(name, set);
    let base = s.default_base_dir();
    (s, base)
}

fn run(name: &str, set: &[&str], features: FeatureMode) -> RunOutput {
    let out = common::run_with(&common::scenario(name, set), features);
    let m = &out.summary;
    println!(
        "{name}: final {:.4} mm {:.5}°, ẑ error {:.3} %, depth 1 % at {:?} s, reconstruction rms {:?} mm, limit violation {:?}, stop {:?} ({}), realtime ×{:.1}",
        m.final_translation_error_mm.unwrap(),
        m.final_rotation_error_deg.unwrap(),
        100.0 * m.depth_relative_error.unwrap(),
        m.time_to_depth_1pct_s,
        m.reconstruction_rms_error_mm,
        m.max_joint_limit_violation_rad,
        m.stop_reason,
        out.stop_message,
        m.realtime_factor.unwrap_or(0.0)
    );
    out
}

#[test]
fn regulation_on_the_6dof_arm() {
    let out = run("regulation.toml", &[], FeatureMode::Rendered);
    let m = &out.summary;
    assert!(m.converged);
    assert!(m.final_translation_error_mm.unwrap() < 0.5);
    assert!(m.final_rotation_error_deg.unwrap() < 0.05);
    assert!(m.depth_relative_error.unwrap() < 0.02);
    assert!(m.reconstruction_rms_error_mm.unwrap() < 2.0);
    assert!(m.max_joint_limit_violation_rad.unwrap() <= 1e-6);
    assert!(m.excitation_time_s.is_some());
}

#[test]
fn gradient_only_converges_in_pose_but_not_in_depth() {
    let out = run("gradient-only.toml", &[], FeatureMode::Rendered);
    let m = &out.summary;
    assert!(m.final_translation_error_mm.unwrap() < 0.5);
    assert!(m.final_rotation_error_deg.unwrap() < 0.05);
    assert!(m.depth_relative_error.unwrap() > 0.2);
}

#[test]
fn tracking_stays_close_over_the_last_two_seconds() {
    let out = run("tracking.toml", &[], FeatureMode::Rendered);
    let t_end = out.rows.last().unwrap().t;
    let worst = out
        .rows
        .iter()
        .filter(|r| r.t >= t_end - 2.0)
        .map(|r| r.translation_error_mm)
        .fold(0.0, f64::max);
    println!("tracking: max error over the last 2 s {worst:.4} mm");
    assert!(worst < 2.0);
    // Feed-forward at the middle of the hold interval: without it the zero-order hold
    // leaves ~0.4 mm and ~0.1° of lag on this circle.
    assert!(worst < 0.3, "{worst} mm");
    let worst_deg = out
        .rows
        .iter()
        .filter(|r| r.t >= t_end - 2.0)
        .map(|r| r.rotation_error_deg)
        .fold(0.0, f64::max);
    assert!(worst_deg < 0.02, "{worst_deg}°");
    assert!(out.summary.depth_relative_error.unwrap() < 0.02);
}

#[test]
fn the_7dof_arm_converges() {
    let out = run("arm7.toml", &[], FeatureMode::Rendered);
    let m = &out.summary;
    assert!(m.converged);
    // The null-space barrier keeps every joint off its limit margin.
    assert!(
        m.position_limited_fraction.unwrap() < 0.05,
        "{:?}",
        m.position_limited_fraction
    );
    assert!(m.final_translation_error_mm.unwrap() < 0.5);
    assert!(m.final_rotation_error_deg.unwrap() < 0.05);
    assert!(m.max_joint_limit_violation_rad.unwrap() <= 1e-6);
}

#[test]
fn one_scenario_and_seed_give_identical_telemetry() {
    let set = ["sim.duration_s=2.0", "camera.pixel_noise_px=0.3"];
    let a = run("regulation.toml", &set, FeatureMode::Rendered);
    let b = run("regulation.toml", &set, FeatureMode::Rendered);
    assert_eq!(format!("{:?}", a.rows), format!("{:?}", b.rows));
    let c = run(
        "regulation.toml",
        &[
            "sim.duration_s=2.0",
            "camera.pixel_noise_px=0.3",
            "sim.seed=7",
        ],
        FeatureMode::Rendered,
    );
    assert_ne!(
        format!("{:?}", a.rows),
        format!("{:?}", c.rows),
        "another seed draws other noise"
    );
}

#[test]
fn rendered_features_agree_with_the_ideal_projection() {
    let r = run(
        "regulation.toml",
        &["sim.duration_s=1.0"],
        FeatureMode::Rendered,
    );
    let p = run(
        "regulation.toml",
        &["sim.duration_s=1.0"],
        FeatureMode::Projected,
    );
    let mut worst = 0.0f64;
    for (a, b) in r.rows.iter().zip(&p.rows) {
        for (fa, fb) in a.features.iter().zip(&b.features) {
            let (fa, fb) = (fa.unwrap(), fb.unwrap());
            worst = worst.max(((fa[0] - fb[0]).powi(2) + (fa[1] - fb[1]).powi(2)).sqrt());
        }
    }
    println!("rendered vs projected features over 1 s of closed loop: max {worst:.4} px");
    assert!(worst < 0.3, "{worst} px");
}

#[test]
fn bad_scenarios_give_clear_errors() {
    let unknown = Scenario::from_str("[camera]\nrate_hx = 30\n", "bad.toml").unwrap_err();
    let msg = unknown.to_string();
    assert!(msg.contains("bad.toml") && msg.contains("rate_hx"), "{msg}");

    let (mut s, base) = scenario("regulation.toml", &[]);
    s.robot.as_mut().unwrap().urdf = PathBuf::from("../robots/nope.urdf");
    let e = check_scenario(&s, &base).unwrap_err().to_string();
    assert!(e.contains("nope.urdf"), "{e}");

    // Camera turned away from the target at the start.
    let (s, base) = scenario(
        "regulation.toml",
        &["initial.camera_pose.rpy=[-1.57, 0.0, 1.57]"],
    );
    let e = check_scenario(&s, &base).unwrap_err().to_string();
    assert!(
        e.contains("initial.camera_pose") && (e.contains("view") || e.contains("behind")),
        "{e}"
    );
    // Target turned away only slightly: in front of the camera but outside the image.
    let (s, base) = scenario("regulation.toml", &["target.pose.xyz=[0.9, 0.5, 0.4]"]);
    let e = check_scenario(&s, &base).unwrap_err().to_string();
    assert!(e.contains("view") || e.contains("image"), "{e}");

    // Out of reach.
    let (s, base) = scenario("regulation.toml", &["robot.base.xyz=[-1.5, 0.0, 0.0]"]);
    let e = check_scenario(&s, &base).unwrap_err();
    assert!(matches!(e, RunError::Unreachable { .. }), "{e}");
    assert!(e.to_string().contains("[initial]"), "{e}");
    let cause = std::error::Error::source(&e)
        .map(|c| c.to_string())
        .unwrap_or_default();
    assert!(cause.contains("IK did not converge"), "{cause}");
}

/// A feature source that loses the target after `after` frames.
struct LosesFeatures {
    inner: ProjectedFeatures,
    calls: usize,
    after: usize,
}

impl FeatureSource for LosesFeatures {
    fn observe(&mut self, view: &View<'_>) -> Result<Observation, FeatureLoss> {
        self.calls += 1;
        if self.calls > self.after {
            return Err(FeatureLoss::Source("dot 2 merged with dot 3".into()));
        }
        self.inner.observe(view)
    }
}

#[test]
fn lost_features_mid_run_stop_safely() {
    use homography_servo::sim::runner::{arm_loop_config, load_arm};
    let (s, base) = scenario("regulation.toml", &[]);
    let mut arm = load_arm(&s, &base).unwrap();
    let cfg = arm_loop_config(&s, &base, &mut arm).unwrap();
    let mut src = LosesFeatures {
        inner: ProjectedFeatures::new(cfg.servo.intrinsics, cfg.points_world.clone(), 0.0, 0),
        calls: 0,
        after: 40,
    };
    let run = run_arm(&mut arm, &mut src, &cfg, &mut NoObserver).unwrap();
    assert_eq!(run.stop.reason, StopReason::FeaturesLost);
    assert!(run.stop.message.contains("merged"), "{}", run.stop.message);
    assert!(run.rows.len() < 60);
    // Stopped safely: joints at rest after the stop, nothing non-finite.
    let (_, qd) = arm.joint_state();
    let speed = qd.iter().map(|v| v.abs()).fold(0.0, f64::max);
    println!("joint speed after the safe stop: {speed:.2e} rad/s");
    assert!(speed < 1e-3);
    assert!(run.rows.iter().all(|r| r.q.iter().all(|v| v.is_finite())));
}

#[test]
fn outputs_frames_and_the_render_command() {
    common::setup_env();
    let (s, base) = scenario(
        "regulation.toml",
        &[
            "sim.duration_s=0.5",
            "output.frames_every=5",
            "output.write_outside_view=true",
        ],
    );
    let dir = common::fresh_dir("frames");
    let out = run_scenario(
        &s,
        &base,
        &RunOptions {
            out_dir: Some(dir.clone()),
            frames: true,
            animation: false,
            features: FeatureMode::Rendered,
            interrupt: None,
        },
    )
    .unwrap();
    for f in [
        "telemetry.csv",
        "summary.json",
        "errors.png",
        "depth.png",
        "features.png",
        "joints.png",
        "camera_path.png",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    // 16 frames (0..=15), every 5th: 0, 5, 10, 15.
    let cams: Vec<_> = (0..16)
        .filter(|k| k % 5 == 0)
        .map(|k| dir.join(format!("frames/camera_{k:05}.png")))
        .collect();
    for c in &cams {
        let img = image::open(c).unwrap().to_rgba8();
        assert_eq!(img.dimensions(), (640, 480));
        // The dark dots are there.
        assert!(img.pixels().filter(|p| p.0[0] < 80 && p.0[1] < 80).count() > 200);
    }
    assert!(dir.join("frames/outside_00005.png").is_file());
    assert_eq!(out.rows.len(), 16);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for k in [
        "converged",
        "stop_reason",
        "final_translation_error_mm",
        "depth_estimate_m",
        "realtime_factor",
    ] {
        assert!(json.get(k).is_some(), "{k}");
    }

    let rdir = common::fresh_dir("render");
    let rendered = homography_servo::sim::runner::render_scenario(&s, &base, &rdir).unwrap();
    let files = rendered.files;
    assert_eq!(files.len(), 2);
    let note = rendered.first_frame.unwrap();
    assert!(note.starts_with("first frame:"), "{note}");
    let outside = image::open(&files[1]).unwrap().to_rgba8();
    let first = *outside.get_pixel(0, 0);
    assert!(
        outside.pixels().filter(|p| **p != first).count() > 10_000,
        "outside view is empty"
    );
}

#[test]
fn cli_run_exits_non_zero_when_not_converged() {
    common::setup_env();
    let path = common::regulation_path();
    let path = path.to_str().unwrap();
    let out = common::cli(&["run", path, "--projected", "--set", "sim.duration_s=0.5"]);
    assert_eq!(out.status.code(), Some(3), "{}", common::stderr(&out));
    let stdout = common::stdout(&out);
    assert!(stdout.contains("\"converged\": false"), "{stdout}");
    let ok = common::cli(&["run", path, "--projected"]);
    assert_eq!(ok.status.code(), Some(0), "{}", common::stderr(&ok));
    let missing = common::scenario_path("missing.toml");
    let bad = common::cli(&["run", missing.to_str().unwrap()]);
    assert_eq!(bad.status.code(), Some(1));
    assert!(common::stderr(&bad).contains("missing.toml"));
}

#[test]
fn divergence_stops_the_run_safely_and_says_why() {
    // A divergence limit below the initial rotation error (25.4°): the run must stop at
    // once. (A translation limit below the start's distance is rejected by `check`.)
    let out = run(
        "regulation.toml",
        &["stop.max_rotation_error_deg=20.0"],
        FeatureMode::Projected,
    );
    assert_eq!(out.summary.stop_reason, StopReason::Diverged);
    assert!(!out.summary.converged);
    assert!(
        out.stop_message.contains("divergence limit"),
        "{}",
        out.stop_message
    );
    assert_eq!(out.rows.len(), 1);
}
