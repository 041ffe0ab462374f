//! Imperfect cameras: lens distortion in the renderer, miscalibration, pixel noise with
//! averaged teaching captures, dropped frames and degraded images. Each test prints what it
//! measures and asserts a floor. Runs use the projected source (no renderer) except where
//! the renderer is what is tested, and short durations.

use homography_servo::camera::{Distortion, Intrinsics};
use homography_servo::features::{FeatureConfig, FeatureDetector};
use homography_servo::na::Isometry3;
use homography_servo::pattern::{PatternKind, Target};
use homography_servo::render::{PixelRect, RenderConfig, Renderer};
use homography_servo::report::TelemetryRow;
use homography_servo::sensor::Degradation;
use homography_servo::sim::runner::{FeatureMode, RunOutput};
use rand::{Rng, SeedableRng};

mod common;
use common::{max, median};

/// The lens of the distortion tests: strong barrel distortion (about 14 px at the image
/// corners of a 640 × 480, f = 800 px camera).
const LENS: Distortion = Distortion {
    k1: -0.25,
    k2: 0.1,
    p1: 0.0,
    p2: 0.0,
};

/// A default renderer showing `target`.
fn renderer(target: &Target) -> Renderer {
    let mut r = common::renderer(&RenderConfig::default());
    r.set_target(target).unwrap();
    r
}

/// A world pose for the four-dot target that is not the identity, on the ground.
fn target_on_ground() -> Target {
    common::target_on_ground(PatternKind::FourDots)
}

/// Random camera looking at the target, aimed up to 0.15 m off the target centre so that
/// dots reach the image's distorted edges.
fn random_view(rng: &mut impl Rng, intr: &Intrinsics, target: &Target) -> Isometry3<f64> {
    common::random_view(rng, intr, target, (0.15, 0.1))
}

/// Detected centres against where the camera model puts the dot centres (A distort(m)),
/// one entry per dot over `poses` random views, and how far the lens moved them
/// (|A distort(m) − A m|). `degrade` is applied to every picture before detection.
fn detection_errors(
    lens: Distortion,
    mut degrade: Degradation,
    poses: usize,
    seed: u64,
) -> (Vec<f64>, Vec<f64>) {
    let intr = Intrinsics::centered(800.0, 640, 480);
    let target = target_on_ground();
    let mut r = renderer(&target);
    r.set_distortion(lens).unwrap();
    let mut det = FeatureDetector::new(FeatureConfig {
        use_roi: false,
        ..FeatureConfig::default()
    })
    .unwrap();
    det.set_lens(intr, lens);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (mut err, mut moved) = (Vec::new(), Vec::new());
    for _ in 0..poses {
        let t_wc = random_view(&mut rng, &intr, &target);
        let mut img = r.render_camera(&intr, &t_wc).unwrap();
        degrade.apply(&mut img);
        let f = det.detect(&img, &target).unwrap();
        for (i, w) in target.dot_centers_world().iter().enumerate() {
            let c = t_wc.inverse_transform_point(w);
            let m = c.coords / c.z;
            let want = intr.distorted_pixel_of_normalized(&m, &lens);
            err.push((f.pixels[i] - want).norm());
            moved.push((want - intr.pixel_of_normalized(&m)).norm());
        }
    }
    (err, moved)
}

#[test]
fn rendered_distorted_dots_land_on_the_distorted_projection() {
    let (mut err, mut moved) = detection_errors(LENS, Degradation::none(), 100, 11);
    let (e_max, m_max) = (max(&err), max(&moved));
    let (e_med, m_med) = (median(&mut err), median(&mut moved));
    eprintln!(
        "k1 = -0.25, k2 = 0.1, 100 poses: |detected - A distort(m)| median {e_med:.4} max \
         {e_max:.4} px; the lens moved the centres by median {m_med:.2} max {m_max:.2} px"
    );
    assert!(m_med > 1.0, "the poses must see the distortion: {m_med} px");
    assert!(e_med <= 0.01, "median {e_med} px");
    assert!(e_max <= 0.01, "max {e_max} px");
}

#[test]
fn distorted_regions_are_the_whole_frame_pixels() {
    let intr = Intrinsics::centered(800.0, 640, 480);
    let target = target_on_ground();
    let mut r = renderer(&target);
    r.set_distortion(LENS).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let t_wc = random_view(&mut rng, &intr, &target);
    let whole = r.render_camera(&intr, &t_wc).unwrap();
    let rects = [
        PixelRect::from_corners(10, 20, 200, 180),
        PixelRect::from_corners(300, 250, 500, 400),
    ];
    let mut part = image::RgbaImage::new(640, 480);
    assert!(r
        .render_camera_into(&intr, &t_wc, Some(&rects), &mut part)
        .unwrap());
    for rect in &rects {
        for y in rect.y..rect.y + rect.height {
            for x in rect.x..rect.x + rect.width {
                assert_eq!(whole.get_pixel(x, y), part.get_pixel(x, y), "pixel {x},{y}");
            }
        }
    }
    // And the lens changes the picture (the dots moved), while zero is the pinhole again.
    r.set_distortion(Distortion::default()).unwrap();
    let pinhole = r.render_camera(&intr, &t_wc).unwrap();
    assert_ne!(pinhole, whole);
    assert!(r
        .set_distortion(Distortion {
            k1: f64::NAN,
            ..LENS
        })
        .unwrap_err()
        .to_string()
        .contains("distortion"));
}

#[test]
fn blurred_noisy_pictures_keep_centres_within_five_hundredths() {
    let (mut err, _) = detection_errors(
        Distortion::default(),
        Degradation::new(1.0, 0.02, 3),
        100,
        12,
    );
    let e_max = max(&err);
    let e_med = median(&mut err);
    eprintln!(
        "blur 1 px, intensity noise 2 %, 100 poses: |detected - A m| median {e_med:.4} max \
         {e_max:.4} px"
    );
    assert!(e_med <= 0.05, "median {e_med} px");
}

fn run(label: &str, set: &[String], features: FeatureMode) -> RunOutput {
    let set: Vec<&str> = set.iter().map(String::as_str).collect();
    let out = common::run_with(&common::scenario("regulation.toml", &set), features);
    let m = &out.summary;
    eprintln!(
        "{label}: final image error {:.4} px, pose {:.4} mm {:.4}°, depth error {:.2} %, \
         converged {}, frames dropped {}, stop {:?}",
        m.final_image_error_px.unwrap_or(f64::NAN),
        m.final_translation_error_mm.unwrap_or(f64::NAN),
        m.final_rotation_error_deg.unwrap_or(f64::NAN),
        100.0 * m.depth_relative_error.unwrap_or(f64::NAN),
        m.converged,
        m.frames_dropped,
        m.stop_reason,
    );
    out
}

fn sets(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

#[test]
fn distorted_rendered_regulation_converges_with_correct_calibration() {
    let out = run(
        "rendered, k1 = -0.25, k2 = 0.1, calibrated",
        &sets(&["camera.distortion=[-0.25, 0.1, 0.0, 0.0]"]),
        FeatureMode::Rendered,
    );
    let m = &out.summary;
    assert!(m.converged);
    assert!(m.final_translation_error_mm.unwrap() <= 0.05);
    assert!(m.final_rotation_error_deg.unwrap() <= 0.01);
}

#[test]
fn miscalibrated_runs_complete_and_regulate_the_image() {
    let cases: [(&str, &[&str]); 4] = [
        (
            "uncorrected distortion",
            &[
                "camera.distortion=[-0.25, 0.1, 0.0, 0.0]",
                "calibration.distortion=[0.0, 0.0, 0.0, 0.0]",
            ],
        ),
        ("5 % focal-length error", &["calibration.fx=840.0", "calibration.fy=840.0"]),
        ("10 px principal-point error", &["calibration.u0=329.5"]),
        (
            "1 cm / 2° mount error",
            &["calibration.camera_mount_error={ xyz = [0.01, 0.0, 0.0], rpy = [0.0, 0.0, 0.0349066] }"],
        ),
    ];
    for (label, set) in cases {
        let out = run(label, &sets(set), FeatureMode::Projected);
        let m = &out.summary;
        assert!(
            m.final_translation_error_mm.is_some_and(f64::is_finite),
            "{label}: no final pose error"
        );
        let img = m.final_image_error_px.unwrap();
        assert!(img < 0.05, "{label}: image error {img} px");
    }
}

/// Final translation error (mm) of regulation with σ = 0.5 px on the detected centres and
/// `k` captures averaged into each taught image (6 s: the error has settled to its noise
/// floor by then).
fn noisy_final_error(k: u32, seed: u64) -> f64 {
    let out = run(
        &format!("σ = 0.5 px, capture_frames = {k}, seed {seed}"),
        &[
            "camera.pixel_noise_px=0.5".to_string(),
            format!("reference.capture_frames={k}"),
            format!("desired.capture_frames={k}"),
            format!("sim.seed={seed}"),
            "sim.duration_s=6.0".into(),
        ],
        FeatureMode::Projected,
    );
    out.summary.final_translation_error_mm.unwrap()
}

#[test]
fn averaged_captures_shrink_the_pose_error_from_noise() {
    let (mut one, mut thirty) = (0.0, 0.0);
    let seeds = [0, 1, 2, 3];
    for seed in seeds {
        one += noisy_final_error(1, seed);
        thirty += noisy_final_error(30, seed);
    }
    let n = seeds.len() as f64;
    eprintln!(
        "σ = 0.5 px, {n} seeds: mean final translation error {:.2} mm with 1 capture, \
         {:.2} mm with 30 (×{:.1})",
        one / n,
        thirty / n,
        one / thirty
    );
    assert!(one >= 3.0 * thirty, "1 capture {one}, 30 captures {thirty}");
}

/// First time after which the translation error stays under 1 mm.
fn time_to_1mm(rows: &[TelemetryRow]) -> Option<f64> {
    let last_above = rows
        .iter()
        .rposition(|r| r.translation_error_mm.is_nan() || r.translation_error_mm >= 1.0)
        .map_or(0, |i| i + 1);
    rows.get(last_above).map(|r| r.t)
}

#[test]
fn dropped_frames_delay_but_do_not_stop_convergence() {
    let base = sets(&["sim.duration_s=12.0"]);
    let clean = run("no dropout", &base, FeatureMode::Projected);
    let mut set = base.clone();
    set.extend(sets(&[
        "camera.dropout_probability=0.3",
        "stop.on_feature_loss=\"hold\"",
        "stop.feature_loss_grace_frames=10",
    ]));
    let dropped = run("dropout 0.3", &set, FeatureMode::Projected);
    let (t0, t1) = (time_to_1mm(&clean.rows), time_to_1mm(&dropped.rows));
    eprintln!(
        "time to 1 mm: {t0:?} s without dropout, {t1:?} s with 30 % of frames dropped ({} of {})",
        dropped.summary.frames_dropped,
        dropped.rows.len()
    );
    assert!(dropped.summary.converged);
    assert!(dropped.summary.frames_dropped > dropped.rows.len() / 5);
    // The motion of dropped frames is carried into the next interval the estimator sees,
    // so the depth is still identified.
    let depth = dropped.summary.depth_relative_error.unwrap();
    assert!(depth < 0.01, "depth error {depth} with dropped frames");
    assert!(t1.is_some() && t0.is_some());
}
