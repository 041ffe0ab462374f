//! Renderer and detector across the sizes a scenario may ask for: dot radii from 0.05 to
//! 0.49 of the dot spacing render as the exact discs (every pixel against the analytic
//! coverage, the plane's edges included) and detect within 0.01 px of `A m`; a 5120×3840
//! camera detects; dots too small are a typed error; region renders are the whole frame's
//! pixels; the renderer's environment and texture checks name what is wrong.

use homography_servo::camera::Intrinsics;
use homography_servo::features::{FeatureConfig, FeatureDetector, FeatureError};
use homography_servo::na::{Isometry3, Matrix3, Point2, Point3, Vector3};
use homography_servo::pattern::{Target, PLANE_COLOR};
use homography_servo::render::{
    check_texture, look_at, parse_backends, save_png, ImageSizeLimit, PixelRect, RenderError,
};
use image::RgbaImage;

mod common;
use common::plane_homography;

fn apply(h: &Matrix3<f64>, x: f64, y: f64) -> Point2<f64> {
    let q = h * Vector3::new(x, y, 1.0);
    Point2::new(q.x / q.z, q.y / q.z)
}

/// The analytic image: for the pixel (u, v) of the crate's convention, the exact linear
/// RGB of plane and dots over its footprint (16 × 16 samples near an edge), or `None` when
/// the footprint touches the plane's border (the plane's edge is not anti-aliased).
fn expected_pixel(hinv: &Matrix3<f64>, target: &Target, u: f64, v: f64) -> Option<[f64; 3]> {
    let half = target.plane_side_m() / 2.0;
    let c = apply(hinv, u, v);
    // Plane metres per pixel here (the larger footprint axis).
    let du = apply(hinv, u + 1.0, v) - c;
    let dv = apply(hinv, u, v + 1.0) - c;
    let px = du.norm().max(dv.norm());
    let edge = half - c.x.abs().max(c.y.abs());
    let bg = [153.0; 3];
    if edge < -1.5 * px {
        return Some(bg);
    }
    if edge < 1.5 * px {
        return None;
    }
    let plane = PLANE_COLOR.map(|v| v as f64);
    let mut rgb = plane;
    for d in target.dots() {
        let dist = (c - d.center_target).norm();
        let cov = if dist < d.radius - 1.5 * px {
            1.0
        } else if dist > d.radius + 1.5 * px {
            0.0
        } else {
            let n = 16;
            let mut inside = 0;
            for i in 0..n {
                for j in 0..n {
                    let s = apply(
                        hinv,
                        u - 0.5 + (i as f64 + 0.5) / n as f64,
                        v - 0.5 + (j as f64 + 0.5) / n as f64,
                    );
                    if (s - d.center_target).norm() <= d.radius {
                        inside += 1;
                    }
                }
            }
            inside as f64 / (n * n) as f64
        };
        for k in 0..3 {
            rgb[k] += cov * (d.color[k] as f64 - plane[k]);
        }
    }
    Some(rgb)
}

/// Largest |rendered − analytic| over the image (8-bit levels) and the pixels compared.
fn worst_pixel_error(img: &RgbaImage, h: &Matrix3<f64>, target: &Target) -> (f64, usize) {
    let hinv = h.try_inverse().unwrap();
    let (mut worst, mut n) = (0.0f64, 0usize);
    for (x, y, p) in img.enumerate_pixels() {
        if let Some(e) = expected_pixel(&hinv, target, x as f64, y as f64) {
            n += 1;
            for (got, want) in p.0.iter().zip(&e) {
                worst = worst.max((*got as f64 - want).abs());
            }
        }
    }
    (worst, n)
}

/// A target of four dots of radius `ratio` × spacing (0.1 m), with room for them on the plane.
fn target_with(ratio: f64) -> Target {
    let r = ratio * 0.1;
    Target {
        dot_radius_m: r,
        margin_m: r.max(0.03) + 0.01,
        ..Target::default()
    }
}

/// Camera views of the default-pose target: frontal-ish and tilted, from 0.45 m.
fn views() -> Vec<Isometry3<f64>> {
    [
        (Point3::new(0.01, -0.02, 0.45), Vector3::y()),
        (Point3::new(0.2, -0.1, 0.4), Vector3::new(0.3, 1.0, 0.0)),
        (Point3::new(-0.15, 0.25, 0.35), Vector3::new(-1.0, 0.2, 0.0)),
    ]
    .iter()
    .map(|(eye, up)| look_at(*eye, Point3::origin(), *up).unwrap())
    .collect()
}

#[test]
fn every_dot_radius_renders_the_exact_discs_and_detects_at_a_m() {
    let intr = Intrinsics::centered(800.0, 640, 480);
    let mut r = common::renderer_sized(640, 480);
    for ratio in [0.05, 0.1, 0.2, 0.3, 0.35, 0.4, 0.45, 0.49] {
        let target = target_with(ratio);
        r.set_target(&target).unwrap();
        let mut det = FeatureDetector::new(FeatureConfig {
            use_roi: false,
            ..FeatureConfig::default()
        })
        .unwrap();
        let (mut worst_px, mut worst_am) = (0.0f64, 0.0f64);
        for t_wc in views() {
            let img = r.render_camera(&intr, &t_wc).unwrap();
            let h = plane_homography(&intr, &t_wc, &target);
            let (e, n) = worst_pixel_error(&img, &h, &target);
            assert!(n > 100_000, "ratio {ratio}: only {n} pixels compared");
            // The shader's straight-edge coverage and 8-bit rounding: a few levels of the
            // 215 between plane and dot; a cut or striped disc is off by ~200.
            assert!(
                e <= 8.0,
                "ratio {ratio}: a pixel is {e} levels off the analytic disc"
            );
            worst_px = worst_px.max(e);
            let f = det
                .detect(&img, &target)
                .unwrap_or_else(|e| panic!("ratio {ratio}: {e}"));
            for (i, w) in target.dot_centers_world().iter().enumerate() {
                let am = intr.project_world(&t_wc, w).unwrap();
                worst_am = worst_am.max((f.pixels[i] - am).norm());
            }
        }
        eprintln!(
            "radius {ratio} x spacing: worst pixel {worst_px:.1} levels, worst |pixel - A m| \
             {worst_am:.4} px"
        );
        assert!(
            worst_am < 0.01,
            "ratio {ratio}: centre {worst_am} px from A m"
        );
    }
}

#[test]
fn region_renders_are_the_whole_frames_pixels() {
    let intr = Intrinsics::centered(800.0, 640, 480);
    let mut r = common::renderer_sized(640, 480);
    let target = Target::default();
    r.set_target(&target).unwrap();
    let t_wc = views()[1];
    let whole = r.render_camera(&intr, &t_wc).unwrap();
    let rects = [
        PixelRect::from_corners(100, 80, 180, 170),
        PixelRect::from_corners(300, 200, 420, 260),
        PixelRect::from_corners(600, 440, 700, 500),
    ];
    // Start from another frame, so that what is not redrawn is visibly different.
    let mut img = r.render_camera(&intr, &views()[2]).unwrap();
    let partial = r
        .render_camera_into(&intr, &t_wc, Some(&rects), &mut img)
        .unwrap();
    assert!(partial, "small regions are drawn alone");
    let inside = |x: u32, y: u32| {
        rects
            .iter()
            .any(|q| x >= q.x && y >= q.y && x < q.x + q.width && y < q.y + q.height)
    };
    let (mut same, mut kept) = (0, 0);
    for (x, y, p) in img.enumerate_pixels() {
        if inside(x, y) {
            assert_eq!(p, whole.get_pixel(x, y), "pixel ({x}, {y})");
            same += 1;
        } else if p != whole.get_pixel(x, y) {
            kept += 1;
        }
    }
    assert!(same > 15_000 && kept > 1000, "{same} redrawn, {kept} kept");
    // Regions covering most of the image: the whole frame is drawn.
    let all = [PixelRect::from_corners(0, 0, 639, 479)];
    assert!(!r
        .render_camera_into(&intr, &t_wc, Some(&all), &mut img)
        .unwrap());
    assert_eq!(img, whole);
}

#[test]
fn a_5120x3840_camera_detects_its_large_dots() {
    let intr = Intrinsics::centered(6400.0, 5120, 3840);
    let mut r = common::renderer_sized(640, 480);
    let target = Target::default();
    r.set_target(&target).unwrap();
    let t_wc = look_at(
        Point3::new(0.05, -0.08, 0.5),
        Point3::origin(),
        Vector3::y(),
    )
    .unwrap();
    let img = r.render_camera(&intr, &t_wc).unwrap();
    let mut det = FeatureDetector::default();
    let f = det.detect(&img, &target).unwrap();
    let mut worst = 0.0f64;
    for (i, w) in target.dot_centers_world().iter().enumerate() {
        let am = intr.project_world(&t_wc, w).unwrap();
        worst = worst.max((f.pixels[i] - am).norm());
    }
    eprintln!("5120x3840, dots of ~128 px radius: worst |pixel - A m| {worst:.4} px");
    assert!(worst < 0.01, "{worst} px");
    assert!(f.areas.iter().all(|a| *a > 40_000.0), "areas {:?}", f.areas);
    // The next frame is tracked in windows.
    assert!(det.detect(&img, &target).unwrap().used_roi);
}

#[test]
fn dots_below_a_detectable_size_are_a_typed_error() {
    let target = Target::default();
    let det = FeatureDetector::default();
    let (lo, hi) = det.dot_radius_range_px(&target, 640, 480);
    assert!(lo >= 1.0 && hi > 50.0 && hi < 200.0, "{lo} .. {hi}");
    // Sub-pixel dots: the camera 6 m away through f = 200 (radius 0.33 px)...
    let intr = Intrinsics::centered(200.0, 640, 480);
    let mut r = common::renderer_sized(640, 480);
    r.set_target(&target).unwrap();
    for z in [6.0, 2.0] {
        let t_wc = look_at(Point3::new(0.0, 0.0, z), Point3::origin(), Vector3::y()).unwrap();
        let img = r.render_camera(&intr, &t_wc).unwrap();
        let (rho, _) = homography_servo::features::expected_dot_radius_px(&intr, &target, z);
        assert!(rho < lo, "premise: {rho} px below {lo}");
        match FeatureDetector::default().detect(&img, &target) {
            Err(e @ FeatureError::TooSmall { .. }) => {
                let msg = e.to_string();
                assert!(msg.contains("too small"), "{msg}");
                let FeatureError::TooSmall { ids, .. } = e else {
                    unreachable!()
                };
                assert_eq!(ids, vec![0, 1, 2, 3]);
            }
            other => panic!("radius {rho} px: expected TooSmall, got {other:?}"),
        }
    }
    // ... while a blank view (no target at all) is still "lost".
    let away = look_at(
        Point3::new(0.0, 0.0, 0.5),
        Point3::new(5.0, 0.0, 0.5),
        Vector3::z(),
    )
    .unwrap();
    let img = r.render_camera(&intr, &away).unwrap();
    assert!(matches!(
        FeatureDetector::default().detect(&img, &target),
        Err(FeatureError::Lost { .. })
    ));
}

#[test]
fn image_size_limits_come_from_the_device_or_wgpu_defaults() {
    let d = ImageSizeLimit::wgpu_default();
    assert_eq!(d.max_side, 8192);
    assert!(d.check(640, 480).is_ok());
    assert!(d.check(8192, 8192).is_ok());
    let e = d.check(100_000, 480).unwrap_err();
    assert!(matches!(e, RenderError::ImageSize { width: 100_000, .. }));
    assert!(e.to_string().contains("100000x480"), "{e}");
    assert!(d.check(0, 480).is_err());
    let r = common::renderer_sized(64, 48);
    let dev = r.image_size_limit();
    assert!(dev.max_side >= d.max_side && dev.max_buffer_bytes >= d.max_buffer_bytes);
    let mut r = r;
    r.set_target(&Target::default()).unwrap();
    let huge = Intrinsics::centered(1000.0, dev.max_side + 1, 48);
    assert!(matches!(
        r.render_camera(&huge, &views()[0]),
        Err(RenderError::ImageSize { .. })
    ));
}

#[test]
fn a_wgpu_backend_that_does_not_exist_is_named() {
    assert_eq!(parse_backends("vulkan").unwrap(), wgpu::Backends::VULKAN);
    assert_eq!(
        parse_backends(" GL , vk").unwrap(),
        wgpu::Backends::GL | wgpu::Backends::VULKAN
    );
    let e = parse_backends("nonexistent").unwrap_err().to_string();
    for want in [
        "WGPU_BACKEND",
        "nonexistent",
        "vulkan",
        "gl",
        "metal",
        "dx12",
    ] {
        assert!(e.contains(want), "{e} lacks {want}");
    }
    assert!(!e.contains("apt-get"), "not a driver problem: {e}");
    assert!(parse_backends("vulkan,").is_err());
    // Through the command line: the run stops at once with that message.
    let out = std::process::Command::new(common::EXE)
        .args(["render", "scenarios/regulation.toml", "--out"])
        .arg(std::env::temp_dir().join(format!("hs-backend-{}", std::process::id())))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("WGPU_BACKEND", "nonexistent")
        .output()
        .unwrap();
    let stderr = common::failed(&out);
    assert!(
        stderr.contains("WGPU_BACKEND") && stderr.contains("nonexistent"),
        "{stderr}"
    );
}

#[test]
fn a_texture_that_is_not_a_png_is_caught_before_rendering() {
    let dir = std::env::temp_dir().join(format!("hs-tex-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let good = dir.join("good.png");
    save_png(&Target::default().texture(500.0), &good).unwrap();
    assert_eq!(check_texture(&good).unwrap(), (100, 100));
    let text = dir.join("notes.png");
    std::fs::write(&text, "this is text, not an image\n").unwrap();
    let e = check_texture(&text).unwrap_err().to_string();
    assert!(e.contains("notes.png") && e.contains("not a PNG"), "{e}");
    // A PNG cut short: the header is fine, the data is not.
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.join("cut.png");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = check_texture(&cut).unwrap_err().to_string();
    assert!(e.contains("cut.png") && e.contains("decode"), "{e}");
    let e = check_texture(&dir).unwrap_err().to_string();
    assert!(e.contains("directory"), "{e}");
    let e = check_texture(dir.join("missing.png"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.png"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The regulation scenario through a 5120×3840 camera with fx = 6400 (the default field of
/// view at eight times the resolution), rendered, for a few frames: every frame detects its
/// dots and the error decreases.
#[test]
fn a_5120x3840_rendered_regulation_detects_every_frame() {
    use homography_servo::scenario::Scenario;
    use homography_servo::sim::runner::{run_scenario, FeatureMode, RunOptions};
    let _ = common::renderer_sized(64, 48);
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/regulation.toml");
    let mut s = Scenario::from_file(&path).unwrap();
    s.apply_overrides(&[
        "camera.width=5120",
        "camera.height=3840",
        "camera.fx=6400",
        "camera.fy=6400",
        "camera.u0=2559.5",
        "camera.v0=1919.5",
        "sim.duration_s=0.3",
        "estimator.window_frames=5",
    ])
    .unwrap();
    let base = s.default_base_dir();
    let out = run_scenario(
        &s,
        &base,
        &RunOptions {
            features: FeatureMode::Rendered,
            ..Default::default()
        },
    )
    .unwrap();
    assert!(out.rows.len() >= 9, "{} frames", out.rows.len());
    for row in &out.rows {
        assert!(
            row.features.len() == 4 && row.features.iter().all(|f| f.is_some()),
            "t = {}: features {:?}",
            row.t,
            row.features
        );
    }
    let (first, last) = (&out.rows[0], out.rows.last().unwrap());
    eprintln!(
        "5120x3840 rendered: {} frames, error {:.2} -> {:.2} mm, stop {:?}",
        out.rows.len(),
        first.translation_error_mm,
        last.translation_error_mm,
        out.summary.stop_reason
    );
    assert!(last.translation_error_mm < first.translation_error_mm);
}
