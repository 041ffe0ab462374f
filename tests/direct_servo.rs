//! The ESM front end in the loop: scenarios/picture.toml rendered (llvmpipe) on the 6-DOF
//! arm and the far start on the arm and on the free-flying bed, the camera's images tracked
//! by the direct tracker against the reference image.
//! Per-frame telemetry carries the tracker's statistics, and a tracker that diverges ends
//! the run as `features-lost` with its reason.

mod common;

use homography_servo::outcome::StopReason;
use homography_servo::sim::runner::{FeatureMode, RunOutput};

/// Print `label`'s final pose error and assert the goal: the run went its whole length and
/// ended within 0.05 mm / 0.01°.
fn assert_regulated(label: &str, out: &RunOutput) {
    let summary = &out.summary;
    let (mm, deg) = (
        summary.final_translation_error_mm.unwrap(),
        summary.final_rotation_error_deg.unwrap(),
    );
    println!(
        "{label}: {:?}, final {mm:.4} mm / {deg:.5}°, 1 mm after {:?} s, {} frames",
        summary.stop_reason,
        summary.time_to_1mm_s,
        out.rows.len()
    );
    assert_eq!(summary.stop_reason, StopReason::DurationElapsed);
    assert!(mm <= 0.05 && deg <= 0.01, "final {mm} mm / {deg}°");
}

/// 10 simulated seconds of the picture regulation with ESM: the final pose error, and every
/// frame's iterations, photometric RMS and outlier fraction recorded.
#[test]
fn esm_regulates_the_picture_scenario_on_the_arm() {
    let s = common::scenario("picture.toml", &["features.front_end=\"esm\""]);
    let out = common::run_with(&s, FeatureMode::Rendered);
    assert_regulated("ESM on the arm", &out);
    let tracked: Vec<_> = out.rows.iter().filter_map(|r| r.tracking).collect();
    assert!(
        tracked.len() + 1 >= out.rows.len(),
        "{} of {}",
        tracked.len(),
        out.rows.len()
    );
    for t in &tracked {
        assert!(t.iterations >= 1, "{t:?}");
        assert!(
            t.photometric_rms.is_finite() && t.photometric_rms >= 0.0,
            "{t:?}"
        );
        assert!((0.0..=1.0).contains(&t.outlier_fraction), "{t:?}");
        assert!(t.inliers > 0 && t.inliers <= t.points, "{t:?}");
    }
}

/// Camera frames a third of a second apart with gains of 4/s: the camera moves too far
/// between two images for the tracker, which refuses the image, and the run ends as
/// features-lost saying why.
#[test]
fn a_diverging_tracker_ends_the_run_as_features_lost_with_its_reason() {
    let s = common::scenario(
        "picture.toml",
        &[
            "features.front_end=\"esm\"",
            "camera.rate_hz=3.0",
            "control.k_v=4.0",
            "control.k_omega=4.0",
            "sim.duration_s=6.0",
            "estimator.window_frames=2",
        ],
    );
    let out = common::run_with(&s, FeatureMode::Rendered);
    let summary = &out.summary;
    println!("{:?}: {}", summary.stop_reason, summary.stop_message);
    assert_eq!(summary.stop_reason, StopReason::FeaturesLost);
    assert!(
        summary.stop_message.contains("esm") && summary.stop_message.contains("diverged"),
        "{}",
        summary.stop_message
    );
}

/// scenarios/esm-far.toml: a 0.6 m picture overflowing the image at the desired 1 m
/// (f = 1100 px), the start 0.2 m farther back and turned 17° about each camera axis.
#[test]
fn esm_converges_from_far_on_a_picture_larger_than_the_image() {
    let s = common::scenario("esm-far.toml", &[]);
    let out = common::run_with(&s, FeatureMode::Rendered);
    assert_regulated("ESM from far", &out);
}

/// scenarios/esm-far-free-flying.toml: the far start of esm-far.toml on the free-flying bed,
/// the picture rendered and tracked by ESM every frame. The first row shows the start is
/// the far one (0.5 m and about 28° from the goal); the run must converge.
#[test]
fn esm_converges_from_far_on_the_free_flying_bed() {
    let s = common::scenario("esm-far-free-flying.toml", &[]);
    let out = common::run_with(&s, FeatureMode::Rendered);
    let summary = &out.summary;
    let first = &out.rows[0];
    assert!(
        (first.translation_error_mm - 500.0).abs() < 10.0
            && (first.rotation_error_deg - 27.8).abs() < 0.5,
        "start {} mm / {}°",
        first.translation_error_mm,
        first.rotation_error_deg
    );
    assert_regulated("ESM from far, free-flying", &out);
    // Every frame was rendered and tracked by ESM, not projected.
    assert!(
        summary.stage_times_s.render > 0.0,
        "{:?}",
        summary.stage_times_s
    );
    let iterated = out.rows.iter().filter_map(|r| r.tracking);
    let tracked = iterated.filter(|t| t.iterations >= 1).count();
    assert!(
        tracked + 1 >= out.rows.len(),
        "{tracked} of {}",
        out.rows.len()
    );
}

/// The free-flying bed with `--projected` projects the picture's grid instead: nothing is
/// drawn, and no frame reports a direct tracker's iterations.
#[test]
fn a_projected_free_flying_picture_run_draws_nothing() {
    let s = common::scenario("esm-far-free-flying.toml", &["sim.duration_s=1.0"]);
    let out = common::run_with(&s, FeatureMode::Projected);
    assert_eq!(out.summary.stage_times_s.render, 0.0);
    let tracked: Vec<_> = out.rows.iter().filter_map(|r| r.tracking).collect();
    assert!(tracked.len() + 1 >= out.rows.len());
    assert!(
        tracked.iter().all(|t| t.iterations == 0),
        "{:?}",
        tracked[0]
    );
}
