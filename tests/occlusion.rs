//! The arm in its own camera's view: links drawn depth-tested in the camera image, a link
//! that comes between the lens and the target ends the run as features-occluded (naming the
//! link and the dots, in both feature modes), and `check` finds a start or desired posture
//! whose links hide the target before anything is simulated.
//!
//! The test arm is the shipped `arm6.urdf` with a thin red pole standing on its base
//! (across the shoulder joint from the camera): a link that the arm's motion moves through
//! the camera's view; the same pole on a prismatic joint is a link that `robot.fixed_joints`
//! moves in front of the lens.

use homography_servo::camera::Intrinsics;
use homography_servo::na::{Isometry3, Point3};
use homography_servo::outcome::StopReason;
use homography_servo::render::MeshDraw;
use homography_servo::robot::primitives::box_mesh;
use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{
    check_scenario, intrinsics_of, run_scenario, target_of, FeatureMode, RunError, RunOptions,
};
use std::path::{Path, PathBuf};
use std::sync::Arc;

mod common;
use common::{fresh_dir, repo, run_with, setup_env};

/// `arm6.urdf` with the pole of [`common::arm_with_pole`] at `(x, y)`, in a folder named
/// after `name`.
fn arm_with_pole(name: &str, x: f64, y: f64) -> PathBuf {
    common::arm_with_pole(&format!("occlusion-{name}"), x, y)
}

/// `arm6.urdf` with the pole on a prismatic joint `pole_slide` along the world y axis at
/// x = 0.5 (range ±0.6 m): a link that `robot.fixed_joints` moves.
fn arm_with_sliding_pole() -> PathBuf {
    let fixed = arm_with_pole("slide", 0.5, 0.0);
    let urdf = std::fs::read_to_string(&fixed).unwrap().replace(
        r#"<joint name="pole_mount" type="fixed">"#,
        r#"<joint name="pole_slide" type="prismatic">
    <axis xyz="0 1 0"/>
    <limit lower="-0.6" upper="0.6" velocity="1.0" effort="100"/>"#,
    );
    // A moving link needs mass in the physics.
    let urdf = urdf.replace(
        r#"<link name="pole">"#,
        r#"<link name="pole">
    <inertial>
      <mass value="0.1"/>
      <inertia ixx="0.005" iyy="0.005" izz="0.00001" ixy="0" ixz="0" iyz="0"/>
    </inertial>"#,
    );
    std::fs::write(&fixed, urdf).unwrap();
    fixed
}

/// The shipped regulation scenario on `urdf`.
fn regulation_on(urdf: &Path) -> Scenario {
    let mut s = Scenario::from_file(repo().join("scenarios/regulation.toml")).unwrap();
    s.robot.as_mut().unwrap().urdf = urdf.to_path_buf();
    s.sim.duration_s = 4.0;
    s
}

/// Between the start's lines of sight (camera at y = 0.11 looking at the target at
/// x = 0.9) and the desired ones (camera at y = 0): at x = 0.5 the sight lines to the dots
/// sweep from y ≥ 0.066 down to y ≤ 0.01 as the camera moves, so they must cross y = 0.04.
const POLE_ON_THE_PATH: (f64, f64) = (0.5, 0.04);

#[test]
fn a_link_crossing_the_line_of_sight_ends_the_projected_run_as_occluded() {
    let urdf = arm_with_pole("path-projected", POLE_ON_THE_PATH.0, POLE_ON_THE_PATH.1);
    let s = regulation_on(&urdf);
    let base = s.default_base_dir();
    // Clear at the start and at the desired pose: `check` accepts it.
    let notes = check_scenario(&s, &base).unwrap();
    assert!(
        notes.iter().any(|n| n.contains("no link of the arm hides")),
        "{notes:?}"
    );
    let out = run_with(&s, FeatureMode::Projected);
    assert_eq!(out.summary.stop_reason, StopReason::FeaturesOccluded);
    assert!(
        out.stop_message.contains("hidden behind link `pole`"),
        "{}",
        out.stop_message
    );
    assert!(out.stop_message.starts_with("features occluded at t = "));
    // It saw the target before the pole came in the way, and converged without the pole.
    let valid = out.rows.iter().filter(|r| r.features_valid).count();
    assert!(valid > 5, "{valid} frames with features");
    let mut clear = regulation_on(&arm_with_pole("away-projected", 0.5, -0.5));
    clear.sim.duration_s = 10.0;
    let out = run_with(&clear, FeatureMode::Projected);
    assert_eq!(out.summary.stop_reason, StopReason::DurationElapsed);
    assert!(out.summary.converged, "{}", out.stop_message);
}

#[test]
fn the_rendered_camera_sees_the_link_and_the_detector_run_ends_as_occluded() {
    setup_env();
    let urdf = arm_with_pole("path-rendered", POLE_ON_THE_PATH.0, POLE_ON_THE_PATH.1);
    let mut s = regulation_on(&urdf);
    s.output.frames_every = 1;
    let base = s.default_base_dir();
    let dir = fresh_dir("occlusion-frames");
    let opts = RunOptions {
        out_dir: Some(dir.clone()),
        frames: true,
        ..RunOptions::default()
    };
    let out = run_scenario(&s, &base, &opts).unwrap();
    assert_eq!(out.summary.stop_reason, StopReason::FeaturesOccluded);
    assert!(
        out.stop_message.contains("hidden behind link `pole`"),
        "{}",
        out.stop_message
    );
    // The dumped camera frames (the images the loop saw) show the pole, bright red under
    // the head light and unlike the dark red dot: from the first frame on, beside the dots
    // (the detector still finds them all), until it reaches them.
    let frame = |k: usize| {
        image::open(dir.join(format!("frames/camera_{k:05}.png")))
            .unwrap()
            .to_rgba8()
    };
    let pole_pixels = |img: &image::RgbaImage| {
        img.pixels()
            .filter(|p| p[0] > 170 && p[1] < 60 && p[2] < 60)
            .count()
    };
    let (first, last) = (frame(0), frame(out.rows.len() - 1));
    assert!(pole_pixels(&first) > 5000, "{}", pole_pixels(&first));
    assert!(pole_pixels(&last) > 5000, "{}", pole_pixels(&last));
    let valid = out.rows.iter().filter(|r| r.features_valid).count();
    assert_eq!(
        valid,
        out.rows.len() - 1,
        "every frame but the last had features"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn check_names_the_link_that_hides_the_target_at_the_start() {
    // On the start's line of sight to the dots at y = −0.05 (at x = 0.5 it passes
    // y = 0.11 − 0.273 · (0.11 + 0.05) = 0.066).
    let s = regulation_on(&arm_with_pole("start", 0.5, 0.066));
    let e = check_scenario(&s, &s.default_base_dir()).unwrap_err();
    match &e {
        RunError::Occluded { which, loss } => {
            assert_eq!(which, "initial");
            assert!(loss.to_string().contains("behind link `pole`"), "{loss}");
        }
        other => panic!("expected an occlusion, got {other}"),
    }
    // On the desired pose's line of sight to the dots at y = 0.05 (y = 0.01 at x = 0.5).
    let s = regulation_on(&arm_with_pole("desired", 0.5, 0.01));
    let e = check_scenario(&s, &s.default_base_dir()).unwrap_err();
    assert!(
        matches!(&e, RunError::Occluded { which, .. } if which.starts_with("desired")),
        "{e}"
    );
}

/// A box 8 cm in front of the camera: in the camera image it covers what lies behind it
/// (the target), and without meshes the image is the plain camera view.
#[test]
fn meshes_in_the_camera_view_are_depth_tested_against_the_target() {
    setup_env();
    let s = Scenario::from_file(repo().join("scenarios/regulation.toml")).unwrap();
    let base = s.default_base_dir();
    let target = target_of(&s, &base);
    let intr: Intrinsics = intrinsics_of(&s);
    let mut r = common::renderer(&Default::default());
    r.set_target(&target).unwrap();
    // Looking at the target centre from 0.5 m in front of it.
    let centre = target.pose.translation.vector;
    let eye = Point3::from(centre + target.normal_world() * 0.5);
    let t_wc = homography_servo::render::look_at(
        eye,
        Point3::from(centre),
        homography_servo::na::Vector3::z(),
    )
    .unwrap();
    let mut plain = image::RgbaImage::new(0, 0);
    r.render_camera_into(&intr, &t_wc, None, &mut plain)
        .unwrap();
    let mut among = image::RgbaImage::new(0, 0);
    r.render_camera_among(&intr, &t_wc, &[], &mut among)
        .unwrap();
    assert_eq!(plain, among);
    // A 1 cm cube 8 cm ahead, on the line of sight to the image centre.
    let cube = Arc::new(box_mesh([0.01; 3]));
    let at = t_wc * Isometry3::translation(0.0, 0.0, 0.08);
    let green = [0.1, 0.8, 0.1, 1.0];
    let draw = MeshDraw {
        mesh: &cube,
        world_pose: at,
        scale: [1.0; 3],
        color: green,
    };
    r.render_camera_among(&intr, &t_wc, std::slice::from_ref(&draw), &mut among)
        .unwrap();
    let (u0, v0) = (intr.u0.round() as u32, intr.v0.round() as u32);
    let p = among.get_pixel(u0, v0);
    assert!(p[1] > p[0] + 60 && p[1] > p[2] + 60, "centre pixel {p:?}");
    assert_ne!(plain.get_pixel(u0, v0), p);
    // Far from the cube's image (half side 800 · 0.005 / 0.08 = 50 px), the target view
    // is unchanged.
    let near = |a: &image::Rgba<u8>, b: &image::Rgba<u8>| {
        a.0.iter()
            .zip(b.0)
            .all(|(x, y)| (*x as i32 - y as i32).abs() <= 2)
    };
    let corner = (u0 - 200, v0 - 150);
    assert!(near(
        plain.get_pixel(corner.0, corner.1),
        among.get_pixel(corner.0, corner.1)
    ));
    // Behind the target plane, the cube is hidden by it.
    let behind = MeshDraw {
        world_pose: t_wc * Isometry3::translation(0.0, 0.0, 0.6),
        ..draw
    };
    r.render_camera_among(&intr, &t_wc, &[behind], &mut among)
        .unwrap();
    assert!(near(plain.get_pixel(u0, v0), among.get_pixel(u0, v0)));
}

#[test]
fn the_camera_thread_sees_the_links_too() {
    let urdf = arm_with_pole("path-overlap", POLE_ON_THE_PATH.0, POLE_ON_THE_PATH.1);
    let mut s = regulation_on(&urdf);
    s.camera.latency_frames = 1;
    s.sim.overlap_camera = false;
    let inline = run_with(&s, FeatureMode::Projected);
    s.sim.overlap_camera = true;
    let overlapped = run_with(&s, FeatureMode::Projected);
    assert_eq!(inline.summary.stop_reason, StopReason::FeaturesOccluded);
    assert_eq!(inline.stop_message, overlapped.stop_message);
    // Rows hold NaN (no features on the last frame): compared as written.
    let text = |rows: &[homography_servo::report::TelemetryRow]| format!("{rows:?}");
    assert!(text(&inline.rows) == text(&overlapped.rows));
}

#[test]
fn a_link_moved_by_its_joint_in_front_of_the_lens_is_found_and_ends_the_run() {
    let urdf = arm_with_sliding_pole();
    let mut s = regulation_on(&urdf);
    let base = s.default_base_dir();
    let slide = |s: &mut Scenario, y: f64| {
        let fixed = &mut s.robot.as_mut().unwrap().fixed_joints;
        fixed.insert("pole_slide".into(), y);
    };
    // Slid away: clear.
    slide(&mut s, -0.5);
    check_scenario(&s, &base).unwrap();
    // Slid onto the start's line of sight: `check` refuses it.
    slide(&mut s, 0.066);
    let e = check_scenario(&s, &base).unwrap_err();
    assert!(
        matches!(&e, RunError::Occluded { which, .. } if which == "initial"),
        "{e}"
    );
    // Slid onto the path: the run meets it.
    slide(&mut s, POLE_ON_THE_PATH.1);
    let out = run_with(&s, FeatureMode::Projected);
    assert_eq!(out.summary.stop_reason, StopReason::FeaturesOccluded);
    assert!(
        out.stop_message.contains("behind link `pole`"),
        "{}",
        out.stop_message
    );
}
