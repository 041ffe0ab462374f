//! Per-frame cost of the vision I/O: render + read-back at two sizes and of the tracked
//! windows alone (what a tracked frame of a run draws), and dot extraction on the full image
//! and in ROI-tracking mode. Run with `cargo bench --bench vision_io`.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use homography_servo::camera::Intrinsics;
use homography_servo::features::{FeatureConfig, FeatureDetector};
use homography_servo::na::{Point3, Vector3};
use homography_servo::pattern::Target;
use homography_servo::render::{look_at, PixelRect, RenderConfig, Renderer};

fn ensure_xdg() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        use std::os::unix::fs::PermissionsExt;
        let d = std::env::temp_dir().join(format!("hs-xdg-bench-{}", std::process::id()));
        if std::fs::create_dir_all(&d).is_ok()
            && std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700)).is_ok()
        {
            std::env::set_var("XDG_RUNTIME_DIR", &d);
        }
    }
}

fn bench(c: &mut Criterion) {
    ensure_xdg();
    let target = Target::default();
    let pose = look_at(
        Point3::new(0.08, -0.2, 0.45),
        Point3::new(0.0, 0.0, 0.0),
        Vector3::y(),
    )
    .expect("view");
    let mut r = Renderer::new(&RenderConfig::default()).expect("wgpu adapter");
    eprintln!("adapter: {}", r.adapter_info());
    r.set_target(&target).expect("target");
    let mut g = c.benchmark_group("render_readback");
    for (w, h, f) in [(640u32, 480u32, 800.0), (1280, 960, 1600.0)] {
        let intr = Intrinsics::centered(f, w, h);
        r.render_camera(&intr, &pose).expect("render");
        g.bench_function(format!("{w}x{h}"), |b| {
            b.iter(|| black_box(r.render_camera(&intr, &pose).expect("render")))
        });
    }
    // A tracked frame: only the windows the detector will look in are drawn and read back.
    let intr = Intrinsics::centered(800.0, 640, 480);
    let mut frame = r.render_camera(&intr, &pose).expect("render");
    let mut det = FeatureDetector::default();
    det.detect(&frame, &target).expect("dots");
    let rects: Vec<PixelRect> = det
        .tracked_windows(&target, 640, 480)
        .expect("tracked")
        .iter()
        .map(|b| PixelRect::from_corners(b[0], b[1], b[2], b[3]))
        .collect();
    g.bench_function("640x480_tracked_windows", |b| {
        b.iter(|| {
            let drawn = r.render_camera_into(&intr, &pose, Some(&rects), &mut frame);
            black_box(drawn.expect("render"))
        })
    });
    // The other render paths at 640×480, for information.
    let intr = Intrinsics::centered(800.0, 640, 480);
    for (name, cfg) in [
        (
            "640x480_texture",
            RenderConfig {
                analytic_dots: false,
                ..RenderConfig::default()
            },
        ),
        (
            "640x480_msaa4",
            RenderConfig {
                samples: 4,
                ..RenderConfig::default()
            },
        ),
    ] {
        let mut r = Renderer::new(&cfg).expect("wgpu adapter");
        r.set_target(&target).expect("target");
        g.bench_function(name, |b| {
            b.iter(|| black_box(r.render_camera(&intr, &pose).expect("render")))
        });
    }
    g.finish();

    let img = r.render_camera(&intr, &pose).expect("render");
    let mut g = c.benchmark_group("extract_640x480");
    let mut full = FeatureDetector::new(FeatureConfig {
        use_roi: false,
        ..FeatureConfig::default()
    })
    .expect("config");
    g.bench_function("full", |b| {
        b.iter(|| black_box(full.detect(&img, &target).expect("dots")))
    });
    let mut roi = FeatureDetector::default();
    roi.detect(&img, &target).expect("dots");
    assert!(roi.detect(&img, &target).expect("dots").used_roi);
    g.bench_function("roi", |b| {
        b.iter(|| black_box(roi.detect(&img, &target).expect("dots")))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
