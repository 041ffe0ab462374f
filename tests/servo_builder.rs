//! A servo built without a scenario ([`ServoBuilder`]): from plain code (the intrinsics,
//! F* with the picture's region, the desired image shown through intermediate images) it
//! closes the loop on a kinematic camera and converges to the desired pose; fed the images
//! a scenario's set-up reads, it gives `servo_of_scenario`'s first command; bad input is
//! refused naming the value.

mod common;

use common::{repo, scenario, setup_env};
use homography_servo::camera::Intrinsics;
use homography_servo::control::EstimatorConfig;
use homography_servo::geometry::se3_exp_body;
use homography_servo::na::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use homography_servo::pattern::{PatternKind, Picture, Target};
use homography_servo::render::look_at;
use homography_servo::scenario::{FeaturesConfig, FrontEndKind, Scenario};
use homography_servo::servo::{BuildError, DesiredImages, Servo, ServoBuilder, TargetInReference};
use homography_servo::sim::runner::{
    arm_loop_config, intrinsics_of, load_arm, servo_of_scenario, target_of, RenderedFeatures,
};
use homography_servo::sim::{teaching_path, View};
use image::RgbaImage;

/// The camera of picture.toml: 800 px focal length, 640 × 480.
fn camera() -> Intrinsics {
    Intrinsics::centered(800.0, 640, 480)
}

/// picture.toml's target at the world origin: astronaut.jpg printed 0.3 m wide, its face
/// towards +z.
fn astronaut_target() -> Target {
    let picture = Picture::load(repo().join("textures").join("astronaut.jpg")).unwrap();
    Target::with_picture(Isometry3::identity(), picture, 0.3)
}

fn renderer(target: &Target, intrinsics: Intrinsics) -> RenderedFeatures {
    setup_env();
    RenderedFeatures::new(target.clone(), intrinsics, 1).unwrap()
}

fn shot(r: &mut RenderedFeatures, pose: &Isometry3<f64>) -> RgbaImage {
    r.camera_image(&View::target_only(*pose)).unwrap()
}

/// The picture's corners in the image of a camera at `pose` (the region a user selects).
fn region(target: &Target, a: &Intrinsics, pose: &Isometry3<f64>) -> Vec<Point2<f64>> {
    target
        .outline_world()
        .iter()
        .map(|p| a.project_world(pose, p).unwrap())
        .collect()
}

/// The camera `dist` m in front of the target's centre offset by `(x, y)` m, looking at
/// the centre, turned by `roll_deg` about its optical axis.
fn camera_at(x: f64, y: f64, dist: f64, roll_deg: f64) -> Isometry3<f64> {
    let eye = Point3::new(x, y, dist);
    let look = look_at(eye, Point3::origin(), Vector3::y()).unwrap();
    look * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll_deg.to_radians())
}

/// Translation (mm) and rotation (degrees) between two camera poses.
fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let d = a.inverse() * b;
    (
        d.translation.vector.norm() * 1e3,
        d.rotation.angle().to_degrees(),
    )
}

/// The desired image at `desired`, shown from `reference` along the simulator's teaching
/// path (steps of at most 5 mm and 1°).
fn taught(
    r: &mut RenderedFeatures,
    reference: &Isometry3<f64>,
    desired: &Isometry3<f64>,
) -> DesiredImages {
    let path = teaching_path(reference, desired);
    let (last, before) = path.split_last().unwrap();
    let shown = before.iter().map(|p| shot(r, p)).collect();
    DesiredImages::regulation(shot(r, last)).shown_after(shown)
}

/// Run `servo` on a kinematic camera from `start` for `seconds`: each command held over
/// the frame period (the SE(3) exponential of the body twist), the next view rendered.
/// Returns the final pose and the last ẑ₁*.
fn close_the_loop(
    servo: &mut Servo,
    r: &mut RenderedFeatures,
    start: Isometry3<f64>,
    seconds: f64,
) -> (Isometry3<f64>, f64) {
    let dt = servo.frame_dt();
    let mut pose = start;
    let frames = (seconds / dt).round() as usize;
    for k in 0..frames {
        let image = shot(r, &pose);
        let cmd = servo
            .update(&image, k as f64 * dt, None)
            .unwrap_or_else(|e| panic!("frame {k}: {e}"));
        let (rot, t) = se3_exp_body(&cmd.twist(), dt);
        pose *= Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from(rot));
    }
    (pose, servo.depth_estimate())
}

fn picture_builder(reference: RgbaImage, corners: Vec<Point2<f64>>) -> ServoBuilder {
    ServoBuilder::new(camera())
        .reference(reference, TargetInReference::Picture(corners))
        .estimator(EstimatorConfig {
            gamma2: 5.0,
            z_hat0: Some(0.3),
            ..EstimatorConfig::default()
        })
}

/// picture.toml's geometry on a kinematic camera, every value from plain code: F* the
/// start, 0.15 m and 25° from the desired camera 0.5 m in front of the picture.
#[test]
fn a_built_picture_servo_converges_on_a_kinematic_camera() {
    let target = astronaut_target();
    let mut r = renderer(&target, camera());
    let start = camera_at(0.12, -0.06, 0.57, 12.0);
    let desired = camera_at(0.0, 0.0, 0.5, 0.0);
    let (mm, deg) = pose_error(&start, &desired);
    println!("start {mm:.1} mm, {deg:.1}° from the desired pose");
    assert!(mm > 100.0 && deg > 15.0);
    let reference = shot(&mut r, &start);
    let corners = region(&target, &camera(), &start);
    let mut servo = picture_builder(reference, corners)
        .desired(taught(&mut r, &start, &desired))
        .build()
        .unwrap();
    assert_eq!(servo.front_end_name(), "points");
    let (end, z_hat) = close_the_loop(&mut servo, &mut r, start, 10.0);
    let (mm, deg) = pose_error(&end, &desired);
    let z_true = start.inverse_transform_point(&target.center_world()).z;
    println!(
        "built picture servo after 10 s: {mm:.4} mm, {deg:.5}°, ẑ₁*/z₁* = {:.4}",
        z_hat / z_true
    );
    assert!(mm < 0.05, "{mm} mm from the desired pose");
    assert!(deg < 0.01, "{deg}° from the desired pose");
    assert!(
        (z_hat / z_true - 1.0).abs() < 0.05,
        "ẑ₁* = {z_hat}, z₁* = {z_true}"
    );
}

/// The four dots, regulated from a view 4 cm and 8° off.
#[test]
fn a_built_dots_servo_converges_on_a_kinematic_camera() {
    let target = Target::new(Isometry3::identity(), PatternKind::FourDots);
    let mut r = renderer(&target, camera());
    let start = camera_at(0.03, 0.02, 0.52, 8.0);
    let desired = camera_at(0.0, 0.0, 0.5, 0.0);
    let reference = shot(&mut r, &start);
    let desired_image = shot(&mut r, &desired);
    let mut servo = ServoBuilder::new(camera())
        .reference(reference, TargetInReference::Dots(target.clone()))
        .desired(DesiredImages::regulation(desired_image))
        .estimator(EstimatorConfig {
            z_hat0: Some(0.25),
            ..EstimatorConfig::default()
        })
        .build()
        .unwrap();
    assert_eq!(servo.front_end_name(), "dots");
    let (end, _) = close_the_loop(&mut servo, &mut r, start, 8.0);
    let (mm, deg) = pose_error(&end, &desired);
    println!("built dots servo after 8 s: {mm:.4} mm, {deg:.5}°");
    assert!(mm < 0.05 && deg < 0.01, "{mm} mm, {deg}°");
}

/// The scenario's own images handed to the builder: F* at the arm's initial camera, the
/// desired image along the run's teaching path, the run's front end carried as the run
/// carries it (its path from F* to the start, which is F* here, then the start itself).
fn builder_of_scenario(s: &Scenario, z_hat0: f64) -> (ServoBuilder, RgbaImage) {
    let base = s.default_base_dir();
    let mut arm = load_arm(s, &base).unwrap();
    let cfg = arm_loop_config(s, &base, &mut arm).unwrap();
    let initial = arm.state().camera_pose;
    let desired = cfg.configuration.desired_view(&cfg.desired).pose_at(0.0);
    let target = cfg.configuration.scene_target(&target_of(s, &base));
    let a = intrinsics_of(s);
    let mut r = RenderedFeatures::new(target.clone(), a, s.camera.samples).unwrap();
    let start = shot(&mut r, &initial);
    let builder = ServoBuilder::new(a)
        .reference(
            start.clone(),
            TargetInReference::Picture(region(&target, &a, &initial)),
        )
        .desired(taught(&mut r, &initial, &desired))
        .approach(vec![start.clone(), start.clone()])
        .features(s.features.clone())
        .control(s.control.clone())
        .estimator(EstimatorConfig {
            z_hat0: Some(z_hat0),
            z_hat0_ratio: None,
            ..s.estimator
        })
        .seed(s.sim.seed)
        .rate_hz(s.camera.rate_hz)
        .smoother_window_frames(s.desired.smoother_window_frames);
    (builder, start)
}

/// The same images give the scenario's servo's first command. Not to the bit: the builder
/// finds p₁* where the region's diagonals cross, the scenario projects the picture's
/// centre, and the two differ by rounding (≈1e-13 px); the homography's iterative
/// refinement, which stops at a tolerance, carries that into the command at ≈1e-7 of its
/// size. The reference pixels, the tracked points and ẑ₁* are the scenario's.
#[test]
fn fed_a_scenarios_images_the_builder_gives_its_first_command() {
    setup_env();
    let s = scenario("picture.toml", &[]);
    let mut from_scenario = servo_of_scenario(&s, &s.default_base_dir()).unwrap();
    let (builder, start) = builder_of_scenario(&s, from_scenario.depth_estimate());
    let mut built = builder.build().unwrap();
    let (pa, pb) = (
        from_scenario.pipeline().reference_pixels().to_vec(),
        built.pipeline().reference_pixels().to_vec(),
    );
    let worst_px = pa
        .iter()
        .zip(&pb)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, f64::max);
    println!("virtual points in F*: largest difference {worst_px:.3e} px");
    assert_eq!(pa.len(), pb.len());
    assert!(worst_px < 1e-9, "{pa:?} vs {pb:?}");
    let a = from_scenario.update(&start, 0.0, None).unwrap();
    let b = built.update(&start, 0.0, None).unwrap();
    let (ta, tb) = (a.twist().to_array(), b.twist().to_array());
    println!("scenario's first command {ta:?}\nbuilder's first command  {tb:?}");
    assert_eq!(a.quality.points, b.quality.points);
    let scale = ta.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    let worst = ta
        .iter()
        .zip(&tb)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    println!(
        "largest difference {:.2e} of the command's size",
        worst / scale
    );
    assert!(scale > 1e-3, "the first command is not at rest: {ta:?}");
    assert!(worst <= 1e-6 * scale, "{ta:?} vs {tb:?}");
    let de_v = (a.e_v() - b.e_v()).amax();
    println!(
        "e_v {:?} vs {:?}: largest difference {de_v:.2e}",
        a.e_v(),
        b.e_v()
    );
    assert!(de_v < 1e-4, "e_v {} vs {}", a.e_v(), b.e_v());
    assert_eq!(a.depth_estimate(), b.depth_estimate());
}

/// A blank picture, a far-off desired image, and the common set-up of the refusals.
fn blank(w: u32, h: u32) -> RgbaImage {
    RgbaImage::from_pixel(w, h, image::Rgba([128, 128, 128, 255]))
}

fn square() -> Vec<Point2<f64>> {
    vec![
        Point2::new(160.0, 120.0),
        Point2::new(480.0, 120.0),
        Point2::new(480.0, 360.0),
        Point2::new(160.0, 360.0),
    ]
}

fn refusal(b: ServoBuilder) -> String {
    let e: BuildError = b.build().expect_err("the builder should refuse");
    common::error_chain(&e)
}

#[test]
fn bad_input_is_refused_naming_the_value() {
    let target = astronaut_target();
    let mut r = renderer(&target, camera());
    let pose = camera_at(0.0, 0.0, 0.55, 0.0);
    let (image, corners) = (shot(&mut r, &pose), region(&target, &camera(), &pose));
    let ok = || {
        picture_builder(image.clone(), corners.clone())
            .desired(DesiredImages::regulation(image.clone()))
    };
    if let Err(e) = ok().build() {
        panic!("{}", common::error_chain(&e));
    }
    let e = refusal(
        picture_builder(blank(320, 240), corners.clone())
            .desired(DesiredImages::regulation(image.clone())),
    );
    assert!(
        e.contains("the reference image") && e.contains("320×240") && e.contains("640×480"),
        "{e}"
    );
    let e = refusal(
        picture_builder(RgbaImage::new(0, 0), corners.clone())
            .desired(DesiredImages::regulation(image.clone())),
    );
    assert!(e.contains("empty (0×0 px)"), "{e}");
    let e = refusal(ok().desired(DesiredImages::regulation(blank(64, 48))));
    assert!(e.contains("desired image 0") && e.contains("64×48"), "{e}");
    let e = refusal(
        picture_builder(image.clone(), corners[..3].to_vec())
            .desired(DesiredImages::regulation(image.clone())),
    );
    assert!(e.contains("3 corners given"), "{e}");
    let outside: Vec<_> = corners
        .iter()
        .map(|p| Point2::new(p.x + 2000.0, p.y))
        .collect();
    let e = refusal(
        picture_builder(image.clone(), outside).desired(DesiredImages::regulation(image.clone())),
    );
    assert!(e.contains("lies outside the 640×480 image"), "{e}");
    // A texture-less reference: the point tracker finds too few corners, and says how many.
    let e = refusal(
        picture_builder(blank(640, 480), square())
            .desired(DesiredImages::regulation(image.clone())),
    );
    assert!(
        e.contains("the reference image, points front end") && e.contains("0 "),
        "{e}"
    );
    let mut nan = camera();
    nan.fy = f64::NAN;
    let e = refusal(ServoBuilder::new(nan));
    assert!(
        e.contains("believed intrinsics") && e.contains("NaN"),
        "{e}"
    );
    let e = refusal(ok().rate_hz(-30.0));
    assert!(e.contains("camera.rate_hz = -30"), "{e}");
    let e = refusal(ok().rate_hz(f64::INFINITY));
    assert!(e.contains("camera.rate_hz = inf"), "{e}");
}

#[test]
fn missing_and_mismatched_settings_are_refused_by_key() {
    let a = camera();
    let e = refusal(ServoBuilder::new(a));
    assert!(e.contains("no reference image"), "{e}");
    let e = refusal(
        ServoBuilder::new(a).reference(blank(640, 480), TargetInReference::Picture(square())),
    );
    assert!(e.contains("no desired image"), "{e}");
    let dots = ServoBuilder::new(a)
        .reference(blank(640, 480), TargetInReference::Dots(Target::default()))
        .desired(DesiredImages::regulation(blank(640, 480)))
        .estimator(EstimatorConfig {
            z_hat0: Some(0.5),
            ..EstimatorConfig::default()
        });
    let e = refusal(dots.clone().features(FeaturesConfig {
        front_end: Some(FrontEndKind::Esm),
        ..FeaturesConfig::default()
    }));
    assert!(e.contains("features.front_end") && e.contains("esm"), "{e}");
    let e = refusal(dots);
    assert!(
        e.contains("the reference image, dots front end") && e.contains("not all found"),
        "{e}"
    );
    let no_depth = ServoBuilder::new(a)
        .reference(blank(640, 480), TargetInReference::Picture(square()))
        .desired(DesiredImages::regulation(blank(640, 480)));
    let e = refusal(no_depth.clone());
    assert!(e.contains("estimator.z_hat0"), "{e}");
    let uneven = DesiredImages::tracking(vec![
        (0.0, blank(640, 480)),
        (0.1, blank(640, 480)),
        (0.3, blank(640, 480)),
    ]);
    let e = refusal(no_depth.desired(uneven));
    assert!(
        e.contains("desired images' times") && e.contains("[0.0, 0.1, 0.3]"),
        "{e}"
    );
}
