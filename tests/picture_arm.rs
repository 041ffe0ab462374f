//! Picture targets servoed on the arm with the rendered camera and the natural-feature
//! front end ("points"): the shipped picture scenario against its goals, a degraded
//! camera, teaching with averaged captures, a picture generated here and never shipped, a start that sees only part of
//! the picture, a link crossing the view, a picture too plain to track, and `scene.ply`.

mod common;

use common::{empty_dir, fresh_dir, scenario, setup_env};
use homography_servo::outcome::StopReason;
use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{
    check_scenario, render_scenario, run_scenario, RunOptions, RunOutput,
};
use image::{Rgb, RgbImage};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};

/// Run `s` rendered, writing into a fresh folder named `tag`.
fn run_rendered(s: &Scenario, tag: &str) -> (RunOutput, PathBuf) {
    setup_env();
    let dir = fresh_dir(tag);
    let opts = RunOptions {
        out_dir: Some(dir.clone()),
        ..RunOptions::default()
    };
    let out =
        run_scenario(s, &s.default_base_dir(), &opts).unwrap_or_else(|e| panic!("{tag}: {e}"));
    (out, dir)
}

fn report(tag: &str, out: &RunOutput) {
    let m = &out.summary;
    eprintln!(
        "{tag}: {:?} {:.4} mm {:.5} deg, depth 1 % at {:?} s, {} points rec (rms {:?} mm), tracked min {:?}, {}",
        m.stop_reason,
        m.final_translation_error_mm.unwrap_or(f64::NAN),
        m.final_rotation_error_deg.unwrap_or(f64::NAN),
        m.time_to_depth_1pct_s,
        m.reconstruction_points.unwrap_or(0),
        m.reconstruction_rms_error_mm,
        m.tracked_points_min,
        out.stop_message
    );
}

#[test]
fn the_picture_scenario_meets_its_goals_and_writes_its_scene() {
    let s = scenario("picture.toml", &[]);
    let (out, dir) = run_rendered(&s, "picture-arm-goals");
    report("picture.toml", &out);
    let m = &out.summary;
    assert_eq!(
        m.stop_reason,
        StopReason::DurationElapsed,
        "{}",
        out.stop_message
    );
    assert!(m.converged);
    assert!(m.final_translation_error_mm.unwrap() <= 0.05);
    assert!(m.final_rotation_error_deg.unwrap() <= 0.01);
    assert!(m.time_to_depth_1pct_s.unwrap() <= 3.0);
    let points = m.reconstruction_points.unwrap();
    assert!(points >= 100, "{points} points reconstructed");
    assert!(m.reconstruction_rms_error_mm.unwrap() <= 0.5);
    assert!(m.tracked_points_min.unwrap() >= s.features.min_points);
    assert!(m.picture_in_view_initial.unwrap() > 0.9);
    // Every frame tracked, with its counts in the telemetry.
    assert!(out.rows.iter().all(|r| r.features_valid));
    let csv = std::fs::read_to_string(dir.join("telemetry.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    for col in ["points_tracked", "inliers", "area_px"] {
        assert!(header.contains(&col), "no column {col}");
    }
    // scene.ply: the reconstructed points in the picture's colours, then the truth.
    let ply = std::fs::read_to_string(dir.join("scene.ply")).unwrap();
    assert!(ply.starts_with("ply\nformat ascii 1.0\n"));
    assert!(ply.contains(&format!("element vertex {}\n", 2 * points)));
    let body: Vec<&str> = ply.split("end_header\n").nth(1).unwrap().lines().collect();
    assert_eq!(body.len(), 2 * points);
    let xyz = |line: &str| -> Vec<f64> {
        line.split(' ')
            .take(3)
            .map(|v| v.parse().unwrap())
            .collect()
    };
    let mut worst: f64 = 0.0;
    for i in 0..points {
        let (a, b) = (xyz(body[i]), xyz(body[points + i]));
        let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
        worst = worst.max(d);
    }
    let max_mm = m.reconstruction_max_error_mm.unwrap();
    assert!(
        (worst * 1e3 - max_mm).abs() < 1e-6,
        "{} vs {max_mm}",
        worst * 1e3
    );
    // The picture's colours, not the truth's magenta, on the reconstructed points.
    assert!(body[..points].iter().all(|l| !l.ends_with(" 255 0 255")));
}

/// With 2 % intensity noise and 1 px of blur on every image (the reference and the desired
/// images included), three seeds each end within the goal of 0.2 mm. Measured with the
/// release CLI over seeds 0–7: 0.013–0.123 mm (median 0.094 mm).
#[test]
fn noise_and_blur_leave_the_pose_within_two_tenths_of_a_millimetre() {
    for seed in 0..3 {
        let s = scenario(
            "picture.toml",
            &[
                "camera.image_noise=0.02",
                "camera.blur_px=1.0",
                &format!("sim.seed={seed}"),
            ],
        );
        let (out, _) = run_rendered(&s, &format!("picture-arm-noise-{seed}"));
        report(&format!("noise 0.02, blur 1.0, seed {seed}"), &out);
        assert_eq!(out.summary.stop_reason, StopReason::DurationElapsed);
        let (mm, deg) = (
            out.summary.final_translation_error_mm.unwrap(),
            out.summary.final_rotation_error_deg.unwrap(),
        );
        assert!(mm <= 0.2 && deg <= 0.02, "seed {seed}: {mm} mm / {deg}°");
    }
}

/// Teaching with averaged captures averages a picture's images. Clean, eight captures are
/// the same image, so the run is the single capture's to the last bit; under 5 % noise and
/// 1 px blur, the reference and desired images each the mean of 16 captures end the run
/// nearer than single captures, by more than half (measured with the release CLI, seeds
/// 0–2: 0.017–0.065 mm against 0.20–0.78 mm).
#[test]
fn averaged_captures_of_a_picture_average_its_images() {
    let clean = |captures: u32| {
        let (r, d) = (
            format!("reference.capture_frames={captures}"),
            format!("desired.capture_frames={captures}"),
        );
        let s = scenario("picture.toml", &["sim.duration_s=1.0", &r, &d]);
        run_rendered(&s, &format!("picture-arm-captures-clean-{captures}")).0
    };
    let (one, eight) = (clean(1), clean(8));
    assert_eq!(one.rows.len(), eight.rows.len());
    for (a, b) in one.rows.iter().zip(&eight.rows) {
        assert_eq!(a.twist_cmd, b.twist_cmd, "t = {}", a.t);
        assert_eq!(a.features, b.features, "t = {}", a.t);
    }
    let noisy = |captures: u32| {
        let (r, d) = (
            format!("reference.capture_frames={captures}"),
            format!("desired.capture_frames={captures}"),
        );
        let s = scenario(
            "picture.toml",
            &["camera.image_noise=0.05", "camera.blur_px=1.0", &r, &d],
        );
        let (out, _) = run_rendered(&s, &format!("picture-arm-captures-{captures}"));
        report(&format!("noise 0.05, blur 1.0, {captures} captures"), &out);
        assert_eq!(out.summary.stop_reason, StopReason::DurationElapsed);
        out.summary.final_translation_error_mm.unwrap()
    };
    let (single, mean) = (noisy(1), noisy(16));
    assert!(
        mean < 0.5 * single,
        "16 captures {mean} mm, one {single} mm"
    );
}

/// A picture made here: 120 random ellipses of random grey-coloured light on a mid
/// background, 400 × 300 px (4:3), never shipped.
fn generated_picture(dir: &Path) -> PathBuf {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let (w, h) = (400u32, 300u32);
    let mut img = RgbImage::from_pixel(w, h, Rgb([128, 128, 128]));
    for _ in 0..120 {
        let (cx, cy) = (rng.gen_range(0.0..w as f64), rng.gen_range(0.0..h as f64));
        let (rx, ry) = (rng.gen_range(4.0..30.0), rng.gen_range(4.0..30.0));
        let c = Rgb([rng.gen(), rng.gen(), rng.gen()]);
        for y in 0..h {
            for x in 0..w {
                let (dx, dy) = ((x as f64 - cx) / rx, (y as f64 - cy) / ry);
                if dx * dx + dy * dy <= 1.0 {
                    img.put_pixel(x, y, c);
                }
            }
        }
    }
    let path = dir.join("generated.png");
    img.save(&path).unwrap();
    path
}

#[test]
fn a_picture_generated_here_is_servoed_too() {
    let dir = empty_dir("picture-generated");
    let mut s = scenario("picture.toml", &[]);
    s.target.texture = Some(generated_picture(&dir));
    let notes = check_scenario(&s, &s.default_base_dir()).unwrap();
    assert!(
        notes.iter().any(|n| n.starts_with("picture in view:")),
        "{notes:?}"
    );
    let (out, _) = run_rendered(&s, "picture-arm-generated");
    report("generated", &out);
    assert_eq!(out.summary.stop_reason, StopReason::DurationElapsed);
    assert!(out.summary.converged, "{}", out.stop_message);
    // Measured 0.12 mm, 0.013° (the astronaut: 0.02 mm): fewer, weaker corners.
    assert!(out.summary.final_translation_error_mm.unwrap() <= 0.2);
    assert!(out.summary.reconstruction_points.unwrap() >= 100);
}

/// The shipped start moved 0.2 m sideways (world +y): about two thirds of the picture in
/// the first image.
const SIDEWAYS_START: &str =
    "initial.camera_pose={xyz=[0.35,0.31,0.49],rpy=[-1.739922,0.344473,-1.825793]}";

#[test]
fn a_start_with_part_of_the_picture_outside_the_image_converges() {
    let s = scenario("picture.toml", &[SIDEWAYS_START, "sim.duration_s=12.0"]);
    let notes = check_scenario(&s, &s.default_base_dir()).unwrap();
    let view = notes
        .iter()
        .find(|n| n.starts_with("picture in view:"))
        .unwrap();
    assert!(view.contains("initial 65 % of the picture"), "{view}");
    let (out, _) = run_rendered(&s, "picture-arm-partial");
    report("partial start", &out);
    let seen = out.summary.picture_in_view_initial.unwrap();
    assert!((0.5..0.8).contains(&seen), "{seen}");
    assert_eq!(out.summary.stop_reason, StopReason::DurationElapsed);
    assert!(out.summary.converged, "{}", out.stop_message);
}

#[test]
fn a_start_that_sees_too_little_of_the_picture_is_refused_by_check() {
    // The sideways start covers 30 % of the image: refused when 40 % is asked for.
    let s = scenario(
        "picture.toml",
        &[SIDEWAYS_START, "features.min_area_fraction=0.4"],
    );
    let e = check_scenario(&s, &s.default_base_dir())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("the reference camera sees too little of the picture"),
        "{e}"
    );
    assert!(e.contains("65 % of the picture, 30 % of the image"), "{e}");
    assert!(e.contains("features.min_area_fraction = 0.4"), "{e}");
}

/// `arm6.urdf` with a thin vertical pole (8 mm square, 0.8 m tall) on its base at
/// (0.5, 0.04): between the camera and the picture all along the camera's path.
fn arm_with_pole() -> PathBuf {
    common::arm_with_pole("picture-pole", 0.5, 0.04)
}

#[test]
fn a_link_crossing_the_picture_does_not_end_the_run() {
    let mut s = scenario("picture.toml", &["output.frames_every=30"]);
    s.robot.as_mut().unwrap().urdf = arm_with_pole();
    setup_env();
    let dir = fresh_dir("picture-arm-pole");
    let opts = RunOptions {
        out_dir: Some(dir.clone()),
        frames: true,
        ..RunOptions::default()
    };
    let out = run_scenario(&s, &s.default_base_dir(), &opts).unwrap();
    report("pole", &out);
    assert_eq!(
        out.summary.stop_reason,
        StopReason::DurationElapsed,
        "{}",
        out.stop_message
    );
    assert!(out.summary.converged);
    // Measured 0.13 mm, 0.014° (0.02 mm without the pole): the pole hides a stripe of
    // corners throughout, the reference image included.
    assert!(out.summary.final_translation_error_mm.unwrap() <= 0.2);
    // The pole is in the pictures the front end tracked.
    let first = image::open(dir.join("frames/camera_00000.png"))
        .unwrap()
        .to_rgb8();
    let red = first
        .pixels()
        .filter(|p| p[0] > 150 && p[1] < 60 && p[2] < 60)
        .count();
    assert!(red > 2000, "{red} red pixels in the first frame");
}

#[test]
fn a_picture_too_plain_to_track_is_refused_naming_the_file_and_the_count() {
    let dir = empty_dir("picture-plain");
    let path = dir.join("plain.png");
    // A smooth gradient: no corner anywhere.
    RgbImage::from_fn(256, 256, |x, y| Rgb([x as u8, (x / 2 + y / 2) as u8, 128]))
        .save(&path)
        .unwrap();
    let mut s = scenario("picture.toml", &["sim.duration_s=1.0"]);
    s.target.texture = Some(path);
    setup_env();
    let e = run_scenario(&s, &s.default_base_dir(), &RunOptions::default())
        .expect_err("a plain picture was accepted");
    let top = e.to_string();
    assert!(
        top.contains("plain.png") && top.contains("too plain for the points front end"),
        "{top}"
    );
    let cause = std::error::Error::source(&e).unwrap().to_string();
    assert!(
        cause.contains("0 trackable corners") && cause.contains("need at least 12"),
        "{cause}"
    );
    // `render` draws the scene all the same, and says what the front end makes of it.
    let out = empty_dir("picture-plain-render");
    let rendered = render_scenario(&s, &s.default_base_dir(), &out).unwrap();
    assert_eq!(rendered.files.len(), 2);
    assert!(rendered.files.iter().all(|f| f.is_file()));
    let verdict = rendered
        .first_frame
        .expect_err("the plain picture's first frame fails");
    let mut chain = verdict.to_string();
    let mut source = std::error::Error::source(&verdict);
    while let Some(e) = source {
        chain.push_str(&format!(": {e}"));
        source = e.source();
    }
    assert!(
        chain.contains("too plain for the points front end"),
        "{chain}"
    );
}

/// Every cause of `e`, outermost first, joined.
fn chain_of(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(cause) = source {
        text.push_str(&format!(": {cause}"));
        source = cause.source();
    }
    text
}

/// A front-end setting that makes tracking impossible is named as the cause, with its
/// value, and the picture is not called too plain; a tracking failure is not called the
/// camera not seeing the target.
#[test]
fn a_front_end_setting_that_cannot_track_is_named_not_the_picture() {
    setup_env();
    for (set, key) in [
        (
            "features.points.min_distance_px=1e30",
            "features.points.min_distance_px = 1e30",
        ),
        (
            "features.direct.min_gradient=1e30",
            "features.direct.min_gradient = 1e30",
        ),
    ] {
        let mut overrides = vec![set];
        if set.contains("direct") {
            overrides.push("features.front_end=\"esm\"");
        }
        let s = scenario("picture.toml", &overrides);
        let e = check_scenario(&s, &s.default_base_dir()).expect_err(set);
        let text = chain_of(&e);
        assert!(
            text.contains(key) && text.contains("passes without it"),
            "{text}"
        );
        assert!(!text.contains("too plain"), "{text}");
        assert!(!text.contains("does not see the whole target"), "{text}");
        assert!(
            text.contains("the reference image is not tracked"),
            "{text}"
        );
    }
}
