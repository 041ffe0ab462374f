//! The paper's controller on a picture target: the virtual feature point, correspondences
//! from the projected picture source (a perfect point tracker), partial views, the tracked
//! points' reconstruction, and the start refused when too little of the picture is seen.
//! Free-flying at 30 Hz, a few seconds: the law and the pipeline, not a front end.

use homography_servo::control::PictureConfig;
use homography_servo::homography::RansacOptions;
use homography_servo::na::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use homography_servo::outcome::StopReason;
use homography_servo::sim::{run_free_flying, FreeFlyingConfig, PictureSetup, RunOutcome};

/// A 0.24 × 0.18 m picture on the plane z = 0.5 of the desired camera's frame.
const HALF_W: f64 = 0.12;
const HALF_H: f64 = 0.09;

fn on_picture(u: f64, v: f64) -> Point3<f64> {
    Point3::new((u - 0.5) * 2.0 * HALF_W, (v - 0.5) * 2.0 * HALF_H, 0.5)
}

fn picture(min_points: usize) -> PictureSetup {
    let virtual_world = vec![
        on_picture(0.5, 0.5),
        on_picture(0.0, 0.0),
        on_picture(1.0, 0.0),
        on_picture(1.0, 1.0),
        on_picture(0.0, 1.0),
    ];
    let (nu, nv) = (16, 12);
    let grid_world = (0..nv)
        .flat_map(|j| (0..nu).map(move |i| (i, j)))
        .map(|(i, j)| on_picture((i as f64 + 0.5) / nu as f64, (j as f64 + 0.5) / nv as f64))
        .collect();
    PictureSetup {
        virtual_world,
        grid_world,
        config: PictureConfig {
            ransac: RansacOptions {
                threshold_px: 1.0,
                ..Default::default()
            },
            min_points,
            min_area_px: 0.05 * 640.0 * 480.0,
        },
    }
}

/// The reference set-up at 30 Hz (γ₂ = 5, as the arm scenarios) on the picture.
fn setup(noise_px: f64, duration_s: f64) -> FreeFlyingConfig {
    let mut cfg = FreeFlyingConfig::reference_setup();
    let p = picture(12);
    cfg.points_world = p.virtual_world.clone();
    let z_true = cfg
        .initial_pose
        .inverse_transform_point(&cfg.points_world[0])
        .z;
    cfg.servo.estimator.z_hat0 = Some(0.5 * z_true);
    cfg.servo.estimator.gamma2 = 5.0;
    cfg.picture = Some(p);
    cfg.camera_rate_hz = 30.0;
    cfg.duration_s = duration_s;
    cfg.pixel_noise_px = noise_px;
    cfg
}

/// Looking at `look_at` on the plane from `eye`, rolled by `roll` degrees.
fn pose(eye: Vector3<f64>, look_at: Vector3<f64>, roll: f64) -> Isometry3<f64> {
    let look = UnitQuaternion::rotation_between(&Vector3::z(), &(look_at - eye))
        .unwrap_or_else(UnitQuaternion::identity);
    let roll = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll.to_radians());
    Isometry3::from_parts(Translation3::from(eye), look * roll)
}

fn report(name: &str, run: &RunOutcome) {
    let l = run.last().unwrap();
    let p = run.picture.as_ref().unwrap();
    println!(
        "{name}: final {:.2e} mm {:.2e}°, ẑ/z {:.4}, {} points reconstructed (RMS {:.3} mm), tracked min {:?} final {:?}, {}",
        l.translation_error_mm,
        l.rotation_error_deg,
        l.z_hat / run.depth_true,
        p.scene.len(),
        run.reconstruction_rms_m.unwrap_or(f64::NAN) * 1e3,
        p.tracked_points_min,
        p.tracked_points_final,
        run.stop.message
    );
}

#[test]
fn a_picture_converges_and_its_points_are_reconstructed() {
    let run = run_free_flying(&setup(0.0, 8.0)).unwrap();
    report("picture", &run);
    assert_eq!(run.stop.reason, StopReason::DurationElapsed);
    let l = run.last().unwrap();
    assert!(
        l.translation_error_mm < 0.05,
        "{} mm",
        l.translation_error_mm
    );
    assert!(l.rotation_error_deg < 0.01, "{}°", l.rotation_error_deg);
    assert!((l.z_hat / run.depth_true - 1.0).abs() < 0.01);
    let p = run.picture.as_ref().unwrap();
    assert!(p.scene.len() >= 100, "{} points", p.scene.len());
    // The tracked points' reconstruction against the plane's truth.
    assert!(run.reconstruction_rms_m.unwrap() < 0.5e-3);
    // Every frame was measured and reports its tracking.
    assert!(run.rows.iter().skip(1).all(|r| r.tracking.is_some()));
    // The virtual feature point is the picture's centre: its true depth in F*.
    let centre_depth = run
        .camera_poses
        .first()
        .unwrap()
        .inverse_transform_point(&on_picture(0.5, 0.5))
        .z;
    assert!((run.depth_true - centre_depth).abs() < 1e-12);
}

#[test]
fn a_start_with_part_of_the_picture_out_of_view_converges() {
    let mut cfg = setup(0.05, 14.0);
    // Close and off to one side: the left third of the picture is outside the image.
    cfg.initial_pose = pose(
        Vector3::new(0.15, -0.05, 0.12),
        Vector3::new(0.12, -0.04, 0.5),
        15.0,
    );
    let z_true = cfg
        .initial_pose
        .inverse_transform_point(&cfg.points_world[0])
        .z;
    cfg.servo.estimator.z_hat0 = Some(0.5 * z_true);
    let run = run_free_flying(&cfg).unwrap();
    report("partial start", &run);
    let p = run.picture.as_ref().unwrap();
    let grid = cfg.picture.as_ref().unwrap().grid_world.len();
    let first = run.rows[1].tracking.unwrap();
    assert!(
        first.points < grid * 3 / 4,
        "the start sees {} of {grid} points",
        first.points
    );
    assert_eq!(run.stop.reason, StopReason::DurationElapsed);
    let l = run.last().unwrap();
    assert!(
        l.translation_error_mm < 0.5,
        "{} mm",
        l.translation_error_mm
    );
    assert!(l.rotation_error_deg < 0.05, "{}°", l.rotation_error_deg);
    assert!(p.tracked_points_min.unwrap() < p.tracked_points_final.unwrap());
}

#[test]
fn a_start_that_sees_too_little_is_refused_with_the_count_and_area() {
    let mut cfg = setup(0.0, 1.0);
    // Looking past the picture's corner: a handful of grid points in view.
    cfg.initial_pose = pose(
        Vector3::new(0.3, 0.25, 0.1),
        Vector3::new(0.42, 0.32, 0.5),
        0.0,
    );
    cfg.reference_pose = Some(Isometry3::translation(0.0, 0.0, -0.1));
    let err = run_free_flying(&cfg).unwrap_err().to_string();
    assert!(err.contains("initial"), "{err}");
    assert!(err.contains("points tracked"), "{err}");
    assert!(err.contains("need at least 12 spanning 15360 px²"), "{err}");
}
