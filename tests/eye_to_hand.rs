//! Eye-to-hand: the camera fixed in the world, the target on the arm's flange
//! (`scenarios/eye-to-hand.toml`). The twist mapping against finite differences of the
//! relative pose along the joint motion it commands, the closed loop (regulation and
//! tracking, projected), the sign of the law's twist (the opposite sign diverges), the arm
//! hiding the target (features-occluded), the rendered scene against the fixed camera's
//! view of the world, a hand–eye error, and the configuration's keys.

use homography_servo::control::{RealisedMotion, VisualServo};
use homography_servo::geometry::{log_so3, se3_exp_body, Twist};
use homography_servo::na::{Isometry3, Point2, Translation3, UnitQuaternion, Vector3};
use homography_servo::outcome::StopReason;
use homography_servo::robot::{MappingConfig, TwistMapper};
use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{
    arm_loop_config, check_scenario, intrinsics_of, load_arm, target_of, FeatureMode,
    RenderedFeatures, RunError,
};
use homography_servo::sim::{Configuration, EyeToHand, View};
use std::path::PathBuf;

mod common;
use common::{repo, run_with, scenario};

fn eye_to_hand(set: &[&str]) -> Scenario {
    scenario("eye-to-hand.toml", set)
}

/// The arm placed at the scenario's start and its eye-to-hand configuration.
fn placed(s: &Scenario) -> (homography_servo::robot::Arm, EyeToHand, Vec<f64>) {
    let mut arm = load_arm(s, &s.default_base_dir()).unwrap();
    let cfg = arm_loop_config(s, &s.default_base_dir(), &mut arm).unwrap();
    let Configuration::EyeToHand(e) = cfg.configuration else {
        panic!("the scenario is eye-to-hand");
    };
    let q = arm.joint_state().0;
    (arm, e, q)
}

/// The body twist carrying `a` to `b` in `dt` seconds (first order).
fn body_twist(a: &Isometry3<f64>, b: &Isometry3<f64>, dt: f64) -> Twist {
    let d = a.inverse() * b;
    Twist::new(
        d.translation.vector / dt,
        log_so3(&d.rotation.to_rotation_matrix()) / dt,
    )
}

#[test]
fn the_mapped_joint_motion_moves_the_camera_relative_to_the_target_with_the_laws_twist() {
    let s = eye_to_hand(&[]);
    let (mut arm, e, q0) = placed(&s);
    let mapper = TwistMapper::new(MappingConfig::default()).unwrap();
    let law = Twist::new(
        Vector3::new(0.02, -0.015, 0.03),
        Vector3::new(0.05, -0.08, 0.1),
    );
    let tool = arm.state().camera_pose;
    let cmd = mapper
        .try_map(
            &arm,
            &q0,
            &Configuration::EyeToHand(e).tool_twist(&tool, &law),
        )
        .unwrap();
    assert!(!cmd.twist_changed, "the mapping met the twist exactly");
    // Differentiate V = P T_wt(q)⁻¹ T_wc along q̇ (central differences, kinematics only).
    let eps = 1e-5;
    let mut view_at = |h: f64| {
        let q: Vec<f64> = q0.iter().zip(&cmd.qdot).map(|(q, v)| q + h * v).collect();
        arm.set_configuration(&q).unwrap();
        e.view(&arm.state().camera_pose)
    };
    let (before, after) = (view_at(-eps), view_at(eps));
    let seen = body_twist(&before, &after, 2.0 * eps);
    assert!(
        (seen.v - law.v).norm() < 1e-6 * law.v.norm().max(1.0),
        "v: {:?} vs {:?}",
        seen.v,
        law.v
    );
    assert!(
        (seen.w - law.w).norm() < 1e-6,
        "ω: {:?} vs {:?}",
        seen.w,
        law.w
    );
    // The relative twist of the realised tool twist is the law's again (the estimator's
    // input), and the target itself moves the other way round.
    let back = e.relative_twist(&tool, &cmd.achieved_twist);
    assert!((back.v - law.v).norm() < 1e-9 && (back.w - law.w).norm() < 1e-9);
}

/// The pixels of the scene's dots seen from `view` (`None` once one leaves the image).
fn pixels(
    cfg: &homography_servo::sim::arm::ArmLoopConfig,
    view: &Isometry3<f64>,
) -> Option<Vec<Point2<f64>>> {
    let a = cfg.camera.intrinsics;
    cfg.points_world
        .iter()
        .map(|p| a.project_world(view, p).filter(|px| a.contains(px, 0.0)))
        .collect()
}

/// A kinematic eye-to-hand loop (the target moves with exactly the tool twist, no arm):
/// the paper's law on the projected dots, its twist mapped to the target with `sign`
/// times the derived map. Returns the target's translation error after each second, mm
/// (stopping early once the dots leave the image or the pipeline fails).
fn kinematic_loop(sign: f64, seconds: usize) -> Vec<f64> {
    let s = eye_to_hand(&[]);
    let mut arm = load_arm(&s, &s.default_base_dir()).unwrap();
    let cfg = arm_loop_config(&s, &s.default_base_dir(), &mut arm).unwrap();
    let Configuration::EyeToHand(e) = cfg.configuration else {
        panic!("eye-to-hand");
    };
    let desired = cfg.desired.pose_at(0.0);
    let mut servo =
        VisualServo::new(cfg.servo, pixels(&cfg, &e.view(&e.scene_target)).unwrap()).unwrap();
    let goal = pixels(&cfg, &e.view(&desired)).unwrap();
    let dt = 1.0 / s.camera.rate_hz;
    servo.set_desired_images(0.0, dt, &[goal], 1).unwrap();
    let (mut tool, mut realised) = (e.scene_target, Twist::zero());
    let mut errors = Vec::new();
    for k in 0..(seconds as f64 / dt).round() as usize {
        let Some(px) = pixels(&cfg, &e.view(&tool)) else {
            break;
        };
        let motion = RealisedMotion {
            twist: realised,
            twist_integral: Twist::new(realised.v * dt, realised.w * dt),
        };
        let Ok(out) = servo.step(k as f64 * dt, &px, &motion, dt) else {
            break;
        };
        let xi = e.tool_twist(&tool, &out.command);
        let xi = Twist::new(xi.v * sign, xi.w * sign);
        realised = e.relative_twist(&tool, &xi);
        let (r, t) = se3_exp_body(&xi, dt);
        tool *= Isometry3::from_parts(
            Translation3::from(t),
            UnitQuaternion::from_rotation_matrix(&r),
        );
        if (k + 1) % s.camera.rate_hz as usize == 0 {
            errors.push((tool.translation.vector - desired.translation.vector).norm() * 1e3);
        }
    }
    errors
}

#[test]
fn the_laws_twist_is_the_cameras_motion_relative_to_the_target_and_the_opposite_sign_diverges() {
    let start = {
        let s = eye_to_hand(&[]);
        let p = s.initial.target_pose.unwrap().to_isometry();
        let d = s.desired.target_pose.unwrap().to_isometry();
        (p.translation.vector - d.translation.vector).norm() * 1e3
    };
    let right = kinematic_loop(1.0, 10);
    assert_eq!(right.len(), 10, "the loop ran its 10 s: {right:?}");
    assert!(right[9] < 0.05, "converges: {right:?} mm");
    assert!(right.windows(2).all(|w| w[1] <= w[0] + 1e-9), "{right:?}");
    // The opposite sign (the law's twist taken as the target's motion relative to the
    // camera) drives the target away until the dots leave the image.
    let wrong = kinematic_loop(-1.0, 10);
    assert!(wrong.len() < 10, "the wrong sign lost the dots: {wrong:?}");
    assert!(wrong.iter().all(|&e| e > start), "{wrong:?} vs {start} mm");
}

#[test]
fn regulation_on_the_arm_converges_the_target_to_its_desired_pose() {
    let out = run_with(&eye_to_hand(&[]), FeatureMode::Projected);
    let m = &out.summary;
    assert!(m.converged, "{}", out.stop_message);
    assert!(m.final_translation_error_mm.unwrap() <= 0.05, "{m:?}");
    assert!(m.final_rotation_error_deg.unwrap() <= 0.01, "{m:?}");
    assert!(m.time_to_depth_1pct_s.unwrap() <= 3.0, "{m:?}");
    assert!(m.reconstruction_rms_error_mm.unwrap() <= 0.5, "{m:?}");
    assert_eq!(m.max_joint_limit_violation_rad, Some(0.0));
    // The errors are the target's: the last row's target position is the desired one.
    let last = out.camera_positions.last().unwrap();
    let d = out.desired_positions.last().unwrap();
    let gap: f64 = (0..3).map(|i| (last[i] - d[i]).powi(2)).sum::<f64>().sqrt();
    assert!((gap * 1e3 - m.final_translation_error_mm.unwrap()).abs() < 1e-9);
    assert!((d[0] - 0.5).abs() < 1e-12 && d[2] == 0.4, "{d:?}");
}

#[test]
fn regulation_rendered_on_the_arm_meets_the_goals() {
    let m = run_with(&eye_to_hand(&[]), FeatureMode::Rendered).summary;
    assert!(m.converged, "{m:?}");
    assert!(m.final_translation_error_mm.unwrap() <= 0.05, "{m:?}");
    assert!(m.final_rotation_error_deg.unwrap() <= 0.01, "{m:?}");
    assert!(m.time_to_depth_1pct_s.unwrap() <= 3.0, "{m:?}");
    assert!(m.reconstruction_rms_error_mm.unwrap() <= 0.5, "{m:?}");
    assert_eq!(m.max_joint_limit_violation_rad, Some(0.0));
    assert_eq!(m.frames_with_features, m.frames, "{m:?}");
}

#[test]
fn tracking_a_circle_of_target_poses_stays_within_a_fifth_of_a_millimetre() {
    let s = scenario("eye-to-hand-tracking.toml", &["sim.duration_s=12"]);
    let out = run_with(&s, FeatureMode::Projected);
    assert_eq!(
        out.summary.stop_reason,
        StopReason::DurationElapsed,
        "{}",
        out.stop_message
    );
    let p95 = out.summary.steady_translation_error_mm_p95.unwrap();
    assert!(p95 <= 0.2, "p95 over the last second {p95} mm");
    // The target really went round: the desired positions span the circle's diameter.
    let ys: Vec<f64> = out.desired_positions.iter().map(|p| p[1]).collect();
    let span =
        ys.iter().cloned().fold(f64::MIN, f64::max) - ys.iter().cloned().fold(f64::MAX, f64::min);
    assert!(span > 0.09, "{span}");
}

/// `arm6.urdf` with a thin pole standing on the base at (0.75, 0), between the fixed
/// camera (x = 1) and the target's path: clear of the sight lines at the start and at
/// the desired pose, crossed by the lower dots' sight lines on the way.
fn arm_with_pole() -> PathBuf {
    common::arm_with_pole("eye-to-hand-pole", 0.75, 0.0)
}

#[test]
fn a_link_between_the_fixed_camera_and_the_moving_target_ends_the_run_as_occluded() {
    let mut s = eye_to_hand(&["sim.duration_s=6"]);
    s.robot.as_mut().unwrap().urdf = arm_with_pole();
    let notes = check_scenario(&s, &s.default_base_dir()).unwrap();
    assert!(
        notes.iter().any(|n| n.contains("no link of the arm hides")),
        "{notes:?}"
    );
    // Projected and rendered (the pole drawn in the fixed camera's view) alike.
    for mode in [FeatureMode::Projected, FeatureMode::Rendered] {
        let out = run_with(&s, mode);
        assert_eq!(
            out.summary.stop_reason,
            StopReason::FeaturesOccluded,
            "{mode:?}: {}",
            out.stop_message
        );
        assert!(
            out.stop_message.contains("hidden behind link `pole`"),
            "{mode:?}: {}",
            out.stop_message
        );
    }
    // Without the pole the target's own links (flange, wrist behind it) never hide it.
    let out = run_with(&eye_to_hand(&["sim.duration_s=6"]), FeatureMode::Projected);
    assert_ne!(out.summary.stop_reason, StopReason::FeaturesOccluded);
    assert!(out.rows.iter().all(|r| r.features_valid));
}

#[test]
fn check_reaches_the_start_and_desired_target_poses_and_sees_the_target() {
    let s = eye_to_hand(&[]);
    let notes = check_scenario(&s, &s.default_base_dir()).unwrap();
    assert!(
        notes.iter().any(|n| n.starts_with("desired joints")),
        "{notes:?}"
    );
    assert!(
        notes.iter().any(|n| n.contains("target in view")),
        "{notes:?}"
    );
    // A desired target pose turned away from the camera is out of view.
    let away = eye_to_hand(&[
        "desired.target_pose={ xyz = [0.5, 0.0, 0.4], rpy = [1.5707963267948966, 0.0, -1.5707963267948966] }",
    ]);
    let e = away
        .validate(&away.default_base_dir())
        .unwrap_err()
        .to_string();
    assert!(e.contains("desired") && e.contains("fixed camera"), "{e}");
    // Target poses the arm cannot reach (2 m away) are refused by check.
    let far = eye_to_hand(&[
        "camera.pose={ xyz = [2.5, 0.0, 0.4], rpy = [-1.5707963267948966, 0.0, 1.5707963267948966] }",
        "desired.target_pose={ xyz = [2.0, 0.0, 0.4], rpy = [1.5707963267948966, 0.0, 1.5707963267948966] }",
        "initial.target_pose={ xyz = [1.92, 0.09, 0.47], rpy = [1.7707963267948966, 0.15, 1.3207963267948966] }",
    ]);
    assert!(matches!(
        check_scenario(&far, &far.default_base_dir()),
        Err(RunError::Unreachable { .. })
    ));
}

#[test]
fn each_configuration_refuses_the_others_keys() {
    let mut s = eye_to_hand(&[]);
    s.camera.pose = None;
    s.calibration.camera_mount_error = Some(Default::default());
    let e = s.validate(&s.default_base_dir()).unwrap_err().to_string();
    assert!(
        e.contains("camera.pose") && e.contains("calibration.camera_mount_error"),
        "{e}"
    );
    let mut s = scenario("regulation.toml", &[]);
    s.desired.target_pose = Some(Default::default());
    s.calibration.camera_pose_error = Some(Default::default());
    let e = s.validate(&s.default_base_dir()).unwrap_err().to_string();
    assert!(
        e.contains("desired.target_pose") && e.contains("camera_pose_error"),
        "{e}"
    );
    assert!(
        scenario("regulation.toml", &["sim.configuration=eye-to-hand"])
            .validate(&repo().join("scenarios"))
            .is_err()
    );
}

/// Pixels of `a` and `b` whose channels differ by more than `tol` grey levels.
fn differing_pixels(a: &image::RgbaImage, b: &image::RgbaImage, tol: u8) -> usize {
    a.pixels()
        .zip(b.pixels())
        .filter(|(p, q)| p.0.iter().zip(&q.0).any(|(x, y)| x.abs_diff(*y) > tol))
        .count()
}

#[test]
fn the_loops_scene_renders_what_the_fixed_camera_sees_arm_included() {
    common::setup_env();
    let s = eye_to_hand(&[]);
    let (mut arm, e, q0) = placed(&s);
    // Away from the start (where scene and world coincide): the target turned and moved.
    let q: Vec<f64> = q0
        .iter()
        .zip([0.06, -0.05, 0.04, 0.1, -0.08, 0.12])
        .map(|(q, d)| q + d)
        .collect();
    arm.set_configuration(&q).unwrap();
    let tool = arm.state().camera_pose;
    let target = target_of(&s, &s.default_base_dir());
    let intr = intrinsics_of(&s);
    let conf = Configuration::EyeToHand(e);
    let (camera, on_arm) = conf.world_at(&tool, &target);
    let mut world = RenderedFeatures::new(on_arm, intr, s.camera.samples).unwrap();
    let visuals = arm.visuals();
    let seen = world
        .camera_image(&View {
            t_wc: camera,
            visuals: &visuals,
        })
        .unwrap();
    let mut scene =
        RenderedFeatures::new(conf.scene_target(&target), intr, s.camera.samples).unwrap();
    let scene_visuals = conf.scene_visuals(&tool, arm.visuals());
    let rendered = scene
        .camera_image(&View {
            t_wc: conf.view(&tool),
            visuals: &scene_visuals,
        })
        .unwrap();
    let n = (seen.width() * seen.height()) as usize;
    let off = differing_pixels(&seen, &rendered, 8);
    assert!(off * 1000 < n, "{off} of {n} pixels differ");
    // The arm is in the picture: without its links the image changes.
    let bare = world.camera_image(&View::target_only(camera)).unwrap();
    assert!(differing_pixels(&seen, &bare, 8) * 20 > n);
}

#[test]
fn a_hand_eye_error_still_converges_the_image_and_the_mapping_uses_the_believed_camera() {
    let err =
        "calibration.camera_pose_error={ xyz = [0.01, 0.0, 0.0], rpy = [0.0, 0.0, 0.0349066] }";
    let s = eye_to_hand(&[err]);
    let (_, e, _) = placed(&s);
    let gap = e.camera.inverse() * e.believed_camera;
    assert!((gap.translation.vector.norm() - 0.01).abs() < 1e-12);
    assert!((gap.rotation.angle() - 0.0349066).abs() < 1e-9);
    let m = run_with(&s, FeatureMode::Projected).summary;
    assert!(m.converged, "{m:?}");
    // Taught by showing: the image error goes to zero whatever the mapping believes, and
    // so does the target's pose error; the depth estimate is what the error biases.
    assert!(m.final_image_error_px.unwrap() < 0.01, "{m:?}");
    assert!(m.final_translation_error_mm.unwrap() < 0.05, "{m:?}");
    let depth = m.depth_relative_error.unwrap();
    assert!(depth > 1e-3 && depth < 0.03, "{m:?}");
}

/// A target mounted on a link the arm cannot move (the root, or the base fixed to it) is
/// refused naming `target.mount.parent`, not blamed on the URDF.
#[test]
fn a_mount_on_an_unmoved_link_names_the_key() {
    for parent in ["world", "base_link"] {
        let mut s = eye_to_hand(&[]);
        if let Some(m) = s.target.mount.as_mut() {
            m.parent = parent.into();
        }
        let e = s.validate(&s.default_base_dir()).unwrap_err().to_string();
        assert!(
            e.contains("target.mount.parent") && e.contains(parent) && e.contains("no movable"),
            "{e}"
        );
        assert!(!e.contains("invalid URDF") && !e.contains("camera_mount_optical_frame"));
    }
}
