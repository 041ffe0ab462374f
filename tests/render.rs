//! Renderer + feature extractor against the pinhole model, on whatever adapter wgpu finds
//! (llvmpipe / lavapipe on a machine without a GPU).

use homography_servo::camera::Intrinsics;
use homography_servo::features::{persp, FeatureConfig, FeatureDetector, FeatureError};
use homography_servo::mesh::TriMesh;
use homography_servo::na::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};
use homography_servo::pattern::{PatternKind, Target};
use homography_servo::render::{load_png, look_at, save_png, MeshDraw, RenderConfig, Renderer};
use image::RgbaImage;
use rand::SeedableRng;
use std::f64::consts::PI;
use std::sync::Arc;

mod common;
use common::{median, plane_homography, target_on_ground};

fn camera() -> Intrinsics {
    Intrinsics::centered(800.0, 640, 480)
}

/// The rendered dots land where `A m` puts their centres. The raw intensity centroid is the
/// centroid of the imaged disc, which under perspective is the centre of the imaged ellipse,
/// not the image of the centre: the detector removes that bias in closed form (conic centre
/// through the fitted homography, see `features::persp`). Checked both ways: raw centroids
/// against the true ellipse centres (renderer accuracy) and corrected pixels against `A m`
/// (what the controller gets).
/// Errors over `poses` random views: (|pixel − A m|, |raw centroid − ellipse centre|,
/// |ellipse centre − A m| = the perspective bias), one entry per dot.
fn centroid_errors(config: RenderConfig, poses: usize, seed: u64) -> [Vec<f64>; 3] {
    let intr = camera();
    let target = target_on_ground(PatternKind::FourDots);
    let mut r = common::renderer(&config);
    r.set_target(&target).unwrap();
    let mut det = FeatureDetector::new(FeatureConfig {
        use_roi: false,
        ..FeatureConfig::default()
    })
    .unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out = [Vec::new(), Vec::new(), Vec::new()];
    for _ in 0..poses {
        let t_wc = common::random_view(&mut rng, &intr, &target, (0.02, 0.02));
        let img = r.render_camera(&intr, &t_wc).unwrap();
        let f = det.detect(&img, &target).unwrap();
        let h = plane_homography(&intr, &t_wc, &target);
        for (i, (d, w)) in target
            .dots()
            .iter()
            .zip(target.dot_centers_world())
            .enumerate()
        {
            let am = intr.project_world(&t_wc, &w).unwrap();
            let ell = persp::imaged_disc_centroid(&h, &d.center_target, d.radius).unwrap();
            out[0].push((f.pixels[i] - am).norm());
            out[1].push((f.raw_centroids[i] - ell).norm());
            out[2].push((ell - am).norm());
        }
    }
    out
}

fn check_centroids(label: &str, config: RenderConfig, poses: usize, seed: u64) {
    let [mut am, mut ell, mut bias] = centroid_errors(config, poses, seed);
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max);
    let (ma, me, mb) = (max(&am), max(&ell), max(&bias));
    let (da, de, db) = (median(&mut am), median(&mut ell), median(&mut bias));
    eprintln!(
        "{label}, {poses} poses: |pixel - A m| median {da:.4} max {ma:.4} px; \
         |raw - ellipse centre| median {de:.4} max {me:.4} px; \
         perspective bias median {db:.4} max {mb:.4} px"
    );
    assert!(
        da < 0.05 && ma < 0.2,
        "{label}: corrected pixels vs A m: median {da}, max {ma}"
    );
    assert!(
        de < 0.05 && me < 0.2,
        "{label}: raw centroids vs ellipse centres: median {de}, max {me}"
    );
}

/// The rendered dots land where `A m` puts their centres. The raw intensity centroid is the
/// centroid of the imaged disc, which under perspective is the centre of the imaged ellipse,
/// not the image of the centre: the detector removes that bias in closed form (conic centre
/// through the fitted homography, see `features::persp`). Checked both ways: raw centroids
/// against the true ellipse centres (renderer accuracy) and corrected pixels against `A m`
/// (what the controller gets). 100 poses with the default renderer (analytic dots, no MSAA).
#[test]
fn rendered_dot_centres_match_the_pinhole_model() {
    check_centroids("analytic dots", RenderConfig::default(), 100, 7);
}

/// The same on the other render paths (fewer poses): the mip-mapped texture, and the texture
/// with MSAA and the ground plane.
#[test]
fn other_render_paths_are_as_accurate() {
    let texture = RenderConfig {
        analytic_dots: false,
        ..RenderConfig::default()
    };
    check_centroids("texture", texture, 25, 11);
    let msaa = RenderConfig {
        samples: 4,
        ground_in_camera: true,
        analytic_dots: false,
        ..RenderConfig::default()
    };
    check_centroids("texture + MSAA 4 + ground", msaa, 25, 13);
}

/// Identity survives in-plane rotations over the full circle, for both patterns (the four dots
/// through the analytic dot shader, the 3×3 grid through the texture).
#[test]
fn identity_survives_in_plane_rotation() {
    let intr = camera();
    let mut analytic = common::renderer_sized(640, 480);
    let mut textured = common::renderer(&RenderConfig {
        analytic_dots: false,
        ..RenderConfig::default()
    });
    let mut det = FeatureDetector::new(FeatureConfig {
        use_roi: false,
        ..FeatureConfig::default()
    })
    .unwrap();
    for (pattern, step_deg) in [(PatternKind::FourDots, 15), (PatternKind::Grid3x3, 30)] {
        let r = match pattern {
            PatternKind::FourDots => &mut analytic,
            _ => &mut textured,
        };
        let base = target_on_ground(pattern);
        // A fixed camera, 30° off the normal, 0.5 m away.
        let eye_t = Point3::new(0.0, -0.25, 0.433);
        let t_wc = base.pose * look_at(eye_t, Point3::origin(), Vector3::y()).unwrap();
        for k in 0..360 / step_deg {
            let a = (k * step_deg) as f64 * PI / 180.0;
            let mut t = base.clone();
            t.pose = base.pose * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), a);
            r.set_target(&t).unwrap();
            let img = r.render_camera(&intr, &t_wc).unwrap();
            let f = det
                .detect(&img, &t)
                .unwrap_or_else(|e| panic!("{pattern:?} at {} deg: {e}", k * step_deg));
            for (i, w) in t.dot_centers_world().iter().enumerate() {
                let am = intr.project_world(&t_wc, w).unwrap();
                let e = (f.pixels[i] - am).norm();
                assert!(
                    e < 0.2,
                    "{pattern:?} at {} deg: dot {i} off by {e} px",
                    k * step_deg
                );
            }
        }
    }
}

/// A camera looking straight down at a target (rotated 20° in the world) from 0.5 m, its
/// optical centre above world (cx, 0).
fn overhead(cx: f64) -> Isometry3<f64> {
    let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), PI);
    Isometry3::from_parts(Translation3::new(cx, 0.0, 0.5), rot)
}

#[test]
fn partly_visible_lost_and_merged_are_errors() {
    let intr = camera();
    let target = Target::new(
        Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 20f64.to_radians()),
        ),
        PatternKind::FourDots,
    );
    let mut r = common::renderer_sized(640, 480);
    r.set_target(&target).unwrap();
    let mut det = FeatureDetector::default();
    let px = |t_wc: &Isometry3<f64>| -> Vec<Point2<f64>> {
        target
            .dot_centers_world()
            .iter()
            .map(|w| intr.project_world(t_wc, w).unwrap())
            .collect()
    };
    let rad = 800.0 * target.dot_radius_m / 0.5;

    // Dot 3 (leftmost) cut in half by the left border.
    let cx = -(0.05 * 20f64.to_radians().cos() + 0.05 * 20f64.to_radians().sin()) + 319.5 / 1600.0;
    let t_wc = overhead(cx);
    let p = px(&t_wc);
    assert!(
        p[3].x.abs() < 1.0,
        "premise: dot 3 centre on the border, {}",
        p[3]
    );
    assert!(
        (0..3).all(|i| intr.contains(&p[i], rad + 5.0)),
        "premise: others inside"
    );
    let img = r.render_camera(&intr, &t_wc).unwrap();
    assert_eq!(
        det.detect(&img, &target),
        Err(FeatureError::PartlyVisible { id: 3 })
    );

    // Dot 3 entirely out of view.
    let t_wc = overhead(cx + 25.0 / 1600.0);
    let p = px(&t_wc);
    assert!(p[3].x < -rad - 2.0 && (0..3).all(|i| intr.contains(&p[i], rad + 5.0)));
    let img = r.render_camera(&intr, &t_wc).unwrap();
    assert_eq!(
        det.detect(&img, &target),
        Err(FeatureError::Lost { ids: vec![3] })
    );

    // A frontal view, then two dots joined by a painted dark bar: merged.
    let t_wc = overhead(0.0);
    let mut img = r.render_camera(&intr, &t_wc).unwrap();
    let ok = det.detect(&img, &target).unwrap();
    let (a, b) = (ok.pixels[0], ok.pixels[1]);
    let red = target.dots()[0].color;
    for s in 0..=400 {
        let q = a + (b - a) * (s as f64 / 400.0);
        for dy in -3i32..=3 {
            for dx in -3i32..=3 {
                let (x, y) = (q.x.round() as i32 + dx, q.y.round() as i32 + dy);
                img.put_pixel(
                    x as u32,
                    y as u32,
                    image::Rgba([red[0], red[1], red[2], 255]),
                );
            }
        }
    }
    match det.detect(&img, &target) {
        Err(FeatureError::Merged { ids, area_px }) => {
            assert_eq!(ids, vec![0, 1]);
            assert!(area_px > 2.0 * std::f64::consts::PI * rad * rad * 0.9);
        }
        other => panic!("expected Merged, got {other:?}"),
    }

    // Seen from behind, the target is blank: every dot lost (no mirrored assignment).
    let behind = look_at(
        Point3::new(0.02, 0.01, -0.5),
        Point3::origin(),
        Vector3::y(),
    )
    .unwrap();
    let img = r.render_camera(&intr, &behind).unwrap();
    assert_eq!(
        det.detect(&img, &target),
        Err(FeatureError::Lost {
            ids: vec![0, 1, 2, 3]
        })
    );
}

/// ROI tracking over a short, slow camera motion gives the full-image answer.
#[test]
fn roi_tracking_agrees_with_full_search() {
    let intr = camera();
    let target = target_on_ground(PatternKind::FourDots);
    let mut r = common::renderer_sized(640, 480);
    r.set_target(&target).unwrap();
    let mut roi = FeatureDetector::default();
    let mut full = FeatureDetector::new(FeatureConfig {
        use_roi: false,
        ..FeatureConfig::default()
    })
    .unwrap();
    let mut used = 0;
    for k in 0..6 {
        let s = k as f64 * 0.004;
        let eye = Point3::new(0.05 + s, -0.2 + s, 0.45);
        let t_wc = target.pose * look_at(eye, Point3::new(s, 0.0, 0.0), Vector3::y()).unwrap();
        let img = r.render_camera(&intr, &t_wc).unwrap();
        let a = roi.detect(&img, &target).unwrap();
        let b = full.detect(&img, &target).unwrap();
        assert!(!b.used_roi);
        used += a.used_roi as usize;
        for (p, q) in a.pixels.iter().zip(&b.pixels) {
            assert!((p - q).norm() < 1e-3, "frame {k}: roi {p} vs full {q}");
        }
    }
    assert_eq!(
        used, 5,
        "every frame after the first is tracked in ROI mode"
    );

    // A jump larger than the ROI margin: the tracker falls back to the full image.
    let eye = Point3::new(-0.1, 0.1, 0.5);
    let t_wc = target.pose * look_at(eye, Point3::new(0.0, 0.0, 0.0), Vector3::y()).unwrap();
    let img = r.render_camera(&intr, &t_wc).unwrap();
    let a = roi.detect(&img, &target).unwrap();
    assert!(!a.used_roi, "the jump is caught by the full search");
    for (i, w) in target.dot_centers_world().iter().enumerate() {
        let am = intr.project_world(&t_wc, w).unwrap();
        assert!((a.pixels[i] - am).norm() < 0.2);
    }
}

#[test]
fn renderer_and_detector_can_move_between_threads() {
    fn send<T: Send>() {}
    send::<Renderer>();
    send::<FeatureDetector>();
}

/// An axis-aligned unit cube centred on its origin, 4 vertices and 2 triangles per face.
fn unit_box() -> TriMesh {
    let mut m = TriMesh::default();
    let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
        ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]),
        ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]),
        ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]),
    ];
    for (n, u, v) in faces {
        let base = m.positions.len() as u32;
        for (su, sv) in [(-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)] {
            m.positions.push([
                0.5 * n[0] + su * u[0] + sv * v[0],
                0.5 * n[1] + su * u[1] + sv * v[1],
                0.5 * n[2] + su * u[2] + sv * v[2],
            ]);
            m.normals.push(n);
        }
        m.indices
            .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    m
}

#[test]
fn outside_view_shows_the_mesh_and_png_round_trips() {
    let intr = camera();
    let target = Target::default();
    let mut r = common::renderer_sized(640, 480);
    r.set_target(&target).unwrap();
    let cube = Arc::new(unit_box());
    let centre = Point3::new(0.0, 0.25, 0.1);
    let draw = MeshDraw {
        mesh: &cube,
        world_pose: Isometry3::from_parts(
            Translation3::from(centre.coords),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.4),
        ),
        scale: [0.1, 0.1, 0.2],
        color: [1.0, 0.5, 0.0, 1.0],
    };
    let eye = look_at(
        Point3::new(0.8, -0.6, 0.7),
        Point3::new(0.0, 0.1, 0.05),
        Vector3::z(),
    )
    .unwrap();
    let without = r.render_outside(&intr, &eye, &[]).unwrap();
    let with = r
        .render_outside(&intr, &eye, std::slice::from_ref(&draw))
        .unwrap();
    let again = r.render_outside(&intr, &eye, &[draw]).unwrap();
    assert_eq!(with, again, "cached mesh renders the same");
    let c = intr.project_world(&eye, &centre).unwrap();
    let p = with.get_pixel(c.x.round() as u32, c.y.round() as u32).0;
    assert!(
        p[0] > 60 && p[0] as f64 > 1.6 * p[1] as f64 && p[2] < 10,
        "the orange box is at its projected centre, found {p:?}"
    );
    assert_ne!(
        p,
        without.get_pixel(c.x.round() as u32, c.y.round() as u32).0
    );
    let differing = with
        .pixels()
        .zip(without.pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert!(
        differing > 1000,
        "the box covers a visible area ({differing} px)"
    );

    // PNG written, read back, equal.
    let dir = std::env::temp_dir().join(format!("hs-render-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("outside.png");
    save_png(&with, &path).unwrap();
    let back: RgbaImage = load_png(&path).unwrap();
    assert_eq!(back, with);
    let cam = r
        .render_camera(
            &intr,
            &look_at(Point3::new(0.0, 0.0, 0.5), Point3::origin(), Vector3::y()).unwrap(),
        )
        .unwrap();
    let path2 = dir.join("camera.png");
    save_png(&cam, &path2).unwrap();
    assert_eq!(load_png(&path2).unwrap(), cam);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn render_errors_are_typed() {
    let mut r = common::renderer_sized(64, 48);
    let intr = Intrinsics::centered(60.0, 64, 48);
    let pose = Isometry3::translation(0.0, 0.0, 0.5);
    assert!(matches!(
        r.render_camera(&intr, &pose),
        Err(homography_servo::render::RenderError::NoTarget)
    ));
    r.set_target(&Target::default()).unwrap();
    let mut bad = intr;
    bad.fx = f64::NAN;
    assert!(r.render_camera(&bad, &pose).is_err());
    let nan_pose = Isometry3::translation(f64::NAN, 0.0, 0.5);
    assert!(r.render_camera(&intr, &nan_pose).is_err());
    let broken = Arc::new(TriMesh {
        positions: vec![[0.0; 3]],
        normals: vec![[0.0, 0.0, 1.0]],
        indices: vec![0, 1, 2],
    });
    let d = MeshDraw {
        mesh: &broken,
        world_pose: Isometry3::identity(),
        scale: [1.0; 3],
        color: [1.0; 4],
    };
    assert!(matches!(
        r.render_outside(&intr, &pose, &[d]),
        Err(homography_servo::render::RenderError::InvalidMesh(_))
    ));
    // A different image size resizes the targets.
    let big = Intrinsics::centered(100.0, 96, 72);
    let img = r.render_camera(&big, &pose).unwrap();
    assert_eq!(img.dimensions(), (96, 72));
}

/// A target printed from an image file: the generated texture saved as PNG and loaded back
/// through `texture_path` renders and detects like the generated one; a missing file is an
/// error naming it.
#[test]
fn custom_texture_file_is_used() {
    let intr = camera();
    let dir = std::env::temp_dir().join(format!("hs-render-tex-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("target.png");
    let mut target = target_on_ground(PatternKind::FourDots);
    save_png(&target.texture(6000.0), &path).unwrap();
    target.texture_path = Some(path.clone());
    let mut r = common::renderer_sized(640, 480);
    r.set_target(&target).unwrap();
    let t_wc = target.pose
        * look_at(
            Point3::new(0.1, -0.15, 0.4),
            Point3::origin(),
            Vector3::new(0.3, 1.0, 0.0),
        )
        .unwrap();
    let img = r.render_camera(&intr, &t_wc).unwrap();
    let f = FeatureDetector::default().detect(&img, &target).unwrap();
    for (i, w) in target.dot_centers_world().iter().enumerate() {
        let am = intr.project_world(&t_wc, w).unwrap();
        assert!(
            (f.pixels[i] - am).norm() < 0.05,
            "dot {i}: {} vs {am}",
            f.pixels[i]
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    let mut missing = target.clone();
    missing.texture_path = Some(dir.join("nope.png"));
    let e = r.set_target(&missing).unwrap_err();
    assert!(e.to_string().contains("nope.png"), "{e}");
}

/// The outside view of a real arm (robots/arm6.urdf): pixels where its links project are
/// shaded, not background, and a view turned away from the arm shows none of it.
#[test]
fn outside_view_of_the_arm_is_not_empty_where_the_arm_is() {
    use homography_servo::robot::{Arm, PhysicsConfig};
    let urdf = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/arm6.urdf");
    let mut arm = Arm::load(&urdf, "camera_optical_frame", &PhysicsConfig::default()).unwrap();
    arm.set_configuration(&[0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
        .unwrap();
    let visuals = arm.visuals();
    let draws: Vec<MeshDraw<'_>> = visuals.iter().map(MeshDraw::from).collect();
    let intr = camera();
    let mut r = common::renderer_sized(intr.width, intr.height);
    r.set_target(&target_on_ground(PatternKind::FourDots))
        .unwrap();
    let view = look_at(
        Point3::new(1.2, -1.6, 0.9),
        Point3::new(0.2, 0.0, 0.3),
        Vector3::z(),
    )
    .unwrap();
    let img = r.render_outside(&intr, &view, &draws).unwrap();
    let empty = r.render_outside(&intr, &view, &[]).unwrap();
    // Every link origin that projects into the image lands on arm pixels: the image there
    // differs from the same view rendered without the arm.
    let mut checked = 0;
    for (name, pose) in arm.link_poses() {
        let Some(px) = intr.project_world(&view, &Point3::from(pose.translation.vector)) else {
            continue;
        };
        if !intr.contains(&px, 3.0) {
            continue;
        }
        let (u, v) = (px.x.round() as u32, px.y.round() as u32);
        let differs = (0..9).any(|k| {
            let (du, dv) = (k % 3, k / 3);
            img.get_pixel(u + du - 1, v + dv - 1) != empty.get_pixel(u + du - 1, v + dv - 1)
        });
        assert!(differs, "link {name} at {px:?} is not drawn");
        checked += 1;
    }
    assert!(checked >= 4, "only {checked} links in view");
    let changed = img
        .pixels()
        .zip(empty.pixels())
        .filter(|(a, b)| a != b)
        .count();
    assert!(changed > 5_000, "{changed} arm pixels");
    // Looking away from the arm: nothing of it.
    let away = look_at(
        Point3::new(0.0, 0.0, 0.5),
        Point3::new(0.0, 3.0, 0.5),
        Vector3::z(),
    )
    .unwrap();
    let a = r.render_outside(&intr, &away, &draws).unwrap();
    let b = r.render_outside(&intr, &away, &[]).unwrap();
    assert_eq!(a, b);
}
