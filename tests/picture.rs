//! Picture targets: loading (formats, limits, refusals), their geometry on the plane, and how
//! the renderer samples them, checked against a CPU reference warp that area-averages the
//! picture over each pixel's footprint in linear light.

mod common;

use common::{plane_homography, renderer, repo, setup_env};
use homography_servo::camera::{Distortion, Intrinsics};
use homography_servo::na::{
    Isometry3, Matrix3, Point2, Point3, Translation3, UnitQuaternion, Vector3,
};
use homography_servo::pattern::{
    linear_to_srgb, sample_linear, srgb_to_linear, PatternKind, Picture, Target, TargetError,
    MAX_PICTURE_PIXELS, MAX_PICTURE_SIDE,
};
use homography_servo::render::{look_at, RenderConfig, Renderer};
use homography_servo::scenario::Scenario;
use image::{Rgba, RgbaImage};
use std::path::PathBuf;

fn texture(name: &str) -> PathBuf {
    repo().join("textures").join(name)
}

fn astronaut() -> Picture {
    Picture::load(texture("astronaut.jpg")).unwrap()
}

/// A picture target on a tilted, shifted plane (not the identity pose).
fn picture_target(picture: Picture, width_m: f64) -> Target {
    Target::with_picture(
        Isometry3::from_parts(
            Translation3::new(0.4, 0.1, 0.05),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
        ),
        picture,
        width_m,
    )
}

/// The camera `dist` metres along the target normal from the plane point `aim` (target
/// frame), turned by `tilt` about target x then `az` about the normal, image x along target
/// x when untilted (image up = target +y).
fn view(target: &Target, aim: (f64, f64), dist: f64, tilt_deg: f64, az_deg: f64) -> Isometry3<f64> {
    let (t, a) = (tilt_deg.to_radians(), az_deg.to_radians());
    let dir = Vector3::new(t.sin() * a.sin(), -t.sin() * a.cos(), t.cos());
    let look = Point3::new(aim.0, aim.1, 0.0);
    target.pose * look_at(look + dist * dir, look, Vector3::y()).unwrap()
}

fn rgb_of(img: &RgbaImage, x: u32, y: u32) -> [u8; 3] {
    let p = img.get_pixel(x, y).0;
    [p[0], p[1], p[2]]
}

#[test]
fn geometry_of_a_picture_on_the_plane() {
    // chelsea.png is 451 × 300: not square, odd width.
    let pic = Picture::load(texture("chelsea.png")).unwrap();
    assert_eq!(pic.file_size(), (451, 300));
    let t = picture_target(pic.clone(), 0.451);
    assert_eq!(t.pattern, PatternKind::Picture);
    assert!(t.validate().is_ok());
    assert!(t.dots().is_empty());
    let (w, h) = t.plane_extent_m();
    assert!((w - 0.451).abs() < 1e-15 && (h - 0.3).abs() < 1e-12);
    // Corners in texture order, on the plane, at the extent's corners.
    let corners = t.outline_world();
    let expect = [
        (-w / 2.0, h / 2.0),
        (w / 2.0, h / 2.0),
        (w / 2.0, -h / 2.0),
        (-w / 2.0, -h / 2.0),
    ];
    for (c, (x, y)) in corners.iter().zip(expect) {
        let q = t.pose.inverse_transform_point(c);
        assert!((q - Point3::new(x, y, 0.0)).norm() < 1e-12, "{q:?}");
    }
    assert!((t.center_world() - t.world_of_uv(&Point2::new(0.5, 0.5))).norm() < 1e-12);
    // uv → world → uv, and a point off the plane projects along the normal.
    for uv in [(0.0, 0.0), (0.3, 0.9), (1.0, 0.25)] {
        let uv = Point2::new(uv.0, uv.1);
        let p = t.world_of_uv(&uv);
        let (back, height) = t.uv_of_world(&p);
        assert!((back - uv).norm() < 1e-12 && height.abs() < 1e-12);
        let (lifted, height) = t.uv_of_world(&(p + 0.02 * t.normal_world()));
        assert!((lifted - uv).norm() < 1e-12 && (height - 0.02).abs() < 1e-12);
    }
    // The colour at a file pixel's centre is that pixel; off the picture there is none.
    for (c, r) in [(0u32, 0u32), (450, 299), (200, 123)] {
        let uv = pic.uv_of_pixel(c as f64, r as f64);
        let xy = t.target_of_uv(&Point2::new(uv[0], uv[1]));
        assert_eq!(t.color_at(&xy), Some(rgb_of(pic.pixels(), c, r)));
        let world = t.world_of_uv(&Point2::new(uv[0], uv[1]));
        assert_eq!(t.color_at_world(&world), Some(rgb_of(pic.pixels(), c, r)));
        assert_eq!(pic.pixel_of_uv(uv[0], uv[1]), [c as f64, r as f64]);
    }
    assert_eq!(t.color_at(&Point2::new(w, 0.0)), None);
    // Top-left file pixel seen from a fronto-parallel camera is at the image's top-left of
    // the picture: texture v grows down the image.
    let a = Intrinsics::centered(800.0, 640, 480);
    let cam = view(&t, (0.0, 0.0), 0.6, 0.0, 0.0);
    let tl = a.project_world(&cam, &corners[0]).unwrap();
    let br = a.project_world(&cam, &corners[2]).unwrap();
    assert!(tl.x < br.x && tl.y < br.y, "{tl:?} {br:?}");
    // The centre is the virtual feature point check_in_view asks for.
    assert_eq!(t.check_in_view(&a, &cam), Ok(()));
}

#[test]
fn dot_patterns_answer_the_same_questions() {
    let t = common::target_on_ground(PatternKind::FourDots);
    let side = t.plane_side_m();
    assert_eq!(t.plane_extent_m(), (side, side));
    let d = t.dots()[0];
    assert_eq!(t.color_at(&d.center_target), Some(d.color));
    assert_eq!(
        t.color_at(&Point2::new(0.0, 0.0)),
        Some(homography_servo::pattern::PLANE_COLOR)
    );
    let uv = t.uv_of_target(&d.center_target);
    assert!((t.target_of_uv(&uv) - d.center_target).norm() < 1e-15);
    assert!(t.picture().is_none());
}

#[test]
fn pictures_load_as_png_and_jpeg_and_bad_files_are_refused_by_name() {
    let jpg = astronaut();
    assert_eq!(jpg.file_size(), (512, 512));
    let png = Picture::load(texture("brick.png")).unwrap();
    assert_eq!(png.file_size(), (512, 512));
    let dir = common::fresh_dir("picture-load");
    std::fs::create_dir_all(&dir).unwrap();
    // Cut short: a PNG of which only the first half is there.
    let bytes = std::fs::read(texture("chelsea.png")).unwrap();
    let cut = dir.join("cut.png");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let e = Picture::load(&cut).unwrap_err();
    assert!(matches!(e, TargetError::PictureDecode { .. }), "{e:?}");
    assert!(e.to_string().contains("cut.png"), "{e}");
    assert!(std::error::Error::source(&e).is_some());
    // Not an image at all.
    let text = dir.join("notes.jpg");
    std::fs::write(&text, "not a picture").unwrap();
    let e = Picture::load(&text).unwrap_err();
    assert!(e.to_string().contains("notes.jpg"), "{e}");
    // Missing.
    let e = Picture::load(dir.join("nope.png")).unwrap_err();
    assert!(matches!(e, TargetError::PictureRead { .. }) && e.to_string().contains("nope.png"));
    // Too small to be useful.
    let tiny = dir.join("tiny.png");
    RgbaImage::from_pixel(20, 64, Rgba([9, 9, 9, 255]))
        .save(&tiny)
        .unwrap();
    let e = Picture::load(&tiny).unwrap_err();
    let msg = e.to_string();
    assert!(
        msg.contains("tiny.png") && msg.contains("20x64") && msg.contains("32"),
        "{msg}"
    );
}

/// A PNG declaring `width × height` whose image data is a few bytes of an empty zlib
/// stream: what a huge file looks like to the header check, which reads up to the first
/// data chunk and must refuse it there, before decoding any pixel.
fn png_header_only(width: u32, height: u32) -> Vec<u8> {
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend(width.to_be_bytes());
    ihdr.extend(height.to_be_bytes());
    ihdr.extend([8, 6, 0, 0, 0]);
    let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
    for (kind, data) in [
        (&b"IHDR"[..], &ihdr[4..]),
        (
            &b"IDAT"[..],
            &[0x78, 0x9c, 0x03, 0x00, 0x00, 0x00, 0x00, 0x01][..],
        ),
        (&b"IEND"[..], &[][..]),
    ] {
        let mut chunk = kind.to_vec();
        chunk.extend(data);
        out.extend((data.len() as u32).to_be_bytes());
        out.extend(&chunk);
        out.extend(crc32(&chunk).to_be_bytes());
    }
    out
}

fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

#[test]
fn a_huge_picture_is_refused_from_its_header_and_a_long_one_is_downsampled() {
    let dir = common::fresh_dir("picture-huge");
    std::fs::create_dir_all(&dir).unwrap();
    let huge = dir.join("huge.png");
    std::fs::write(&huge, png_header_only(20000, 20000)).unwrap();
    // Refused before any pixel is decoded (the file has none).
    let e = Picture::load(&huge).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, TargetError::PictureTooLarge { .. }), "{e:?}");
    assert!(
        msg.contains("huge.png")
            && msg.contains("20000x20000")
            && msg.contains(&MAX_PICTURE_PIXELS.to_string()),
        "{msg}"
    );
    // Longer than the texture limit: kept at MAX_PICTURE_SIDE, aspect from the file, the
    // mean light unchanged.
    let long = dir.join("long.png");
    let w = MAX_PICTURE_SIDE + 808; // 9000 × 40 → 8192 × 36
    RgbaImage::from_fn(w, 40, |x, _| {
        let v = if x % 2 == 0 { 255 } else { 0 };
        Rgba([v, v, v, 255])
    })
    .save(&long)
    .unwrap();
    let p = Picture::load(&long).unwrap();
    assert_eq!(p.file_size(), (w, 40));
    assert_eq!(p.pixels().dimensions(), (MAX_PICTURE_SIDE, 36));
    let row: f32 = (0..MAX_PICTURE_SIDE)
        .map(|x| srgb_to_linear(p.pixels().get_pixel(x, 18).0[0]))
        .sum::<f32>()
        / MAX_PICTURE_SIDE as f32;
    assert!((row - 0.5).abs() < 0.01, "{row}");
}

/// The camera looking straight at the picture from `dist` metres, image x along target x.
fn fronto(target: &Target, dist: f64) -> Isometry3<f64> {
    view(target, (0.0, 0.0), dist, 0.0, 0.0)
}

#[test]
fn a_fronto_parallel_view_at_one_texel_per_pixel_writes_the_pictures_own_values() {
    setup_env();
    let pic = astronaut();
    // f = 800 px at 0.5 m: 1 px = 0.625 mm, so a 512-texel picture 0.32 m wide is one texel
    // per pixel; with the principal point at (319.5, 239.5) texel centres land on pixel
    // centres: texel (c, r) at pixel (c + 64, r − 16).
    let a = Intrinsics::centered(800.0, 640, 480);
    let t = picture_target(pic.clone(), 0.32);
    let mut r = renderer(&RenderConfig::default());
    r.set_target(&t).unwrap();
    let img = r.render_camera(&a, &fronto(&t, 0.5)).unwrap();
    let (mut same, mut total, mut worst) = (0, 0, 0i32);
    for y in 0..480u32 {
        let row = y as i64 + 16;
        if !(1..511).contains(&row) {
            continue;
        }
        for x in 65..575u32 {
            let want = rgb_of(pic.pixels(), x - 64, row as u32);
            let got = rgb_of(&img, x, y);
            for (w, g) in want.iter().zip(&got) {
                let d = (*w as i32 - *g as i32).abs();
                worst = worst.max(d);
                same += (d == 0) as usize;
                total += 1;
            }
        }
    }
    eprintln!("1:1 view: {same} of {total} values identical, worst {worst}");
    assert!(worst <= 1, "worst difference {worst}");
    assert!(
        same as f64 >= 0.99 * total as f64,
        "{same} of {total} identical"
    );
}

/// The expected camera image of a picture: each pixel the mean light over its footprint
/// (n × n supersamples through the inverse plane homography, bilinear in linear light),
/// sRGB-encoded; `None` where the footprint is not wholly `margin` (texture units) inside
/// the picture. `shift` moves every sample (pixels), `srgb_space` averages the sRGB values
/// instead of the light, `n = 1` is point sampling: the wrong references the test must
/// tell apart.
struct Reference {
    n: usize,
    shift: f64,
    srgb_space: bool,
}

impl Reference {
    const AREA: Reference = Reference {
        n: 8,
        shift: 0.0,
        srgb_space: false,
    };

    fn pixel(
        &self,
        pic: &RgbaImage,
        uv_of: &dyn Fn(f64, f64) -> Point2<f64>,
        x: u32,
        y: u32,
        margin: f64,
    ) -> Option<[u8; 3]> {
        for (dx, dy) in [(-0.5, -0.5), (0.5, -0.5), (-0.5, 0.5), (0.5, 0.5)] {
            let c = uv_of(x as f64 + dx, y as f64 + dy);
            if !(c.x > margin && c.y > margin && c.x < 1.0 - margin && c.y < 1.0 - margin) {
                return None;
            }
        }
        let mut acc = [0f64; 3];
        for i in 0..self.n {
            for j in 0..self.n {
                let sx = x as f64 - 0.5 + (i as f64 + 0.5) / self.n as f64 + self.shift;
                let sy = y as f64 - 0.5 + (j as f64 + 0.5) / self.n as f64 + self.shift;
                let uv = uv_of(sx, sy);
                let s = sample_linear(pic, uv.x, uv.y);
                for (a, v) in acc.iter_mut().zip(s) {
                    *a += if self.srgb_space {
                        linear_to_srgb(v) as f64
                    } else {
                        v as f64
                    };
                }
            }
        }
        let m = (self.n * self.n) as f64;
        Some([0, 1, 2].map(|k| {
            if self.srgb_space {
                (acc[k] / m).round() as u8
            } else {
                linear_to_srgb((acc[k] / m) as f32)
            }
        }))
    }
}

/// Per-channel absolute differences between a rendered frame and a reference over the
/// pixels the reference covers (every `step`-th pixel each way).
fn differences(
    img: &RgbaImage,
    pic: &RgbaImage,
    uv_of: &dyn Fn(f64, f64) -> Point2<f64>,
    reference: &Reference,
    step: u32,
) -> Vec<f64> {
    let mut out = Vec::new();
    for y in (0..img.height()).step_by(step as usize) {
        for x in (0..img.width()).step_by(step as usize) {
            if let Some(want) = reference.pixel(pic, uv_of, x, y, 0.01) {
                let got = rgb_of(img, x, y);
                out.extend((0..3).map(|k| (want[k] as f64 - got[k] as f64).abs()));
            }
        }
    }
    out
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The pixel → texture-coordinate map of a pinhole view: the inverse plane homography.
fn uv_map(a: &Intrinsics, t_wc: &Isometry3<f64>, t: &Target) -> impl Fn(f64, f64) -> Point2<f64> {
    let g_inv: Matrix3<f64> = plane_homography(a, t_wc, t).try_inverse().unwrap();
    let t = t.clone();
    move |x, y| {
        let q = g_inv * Vector3::new(x, y, 1.0);
        t.uv_of_target(&Point2::new(q.x / q.z, q.y / q.z))
    }
}

#[test]
fn rendered_pictures_match_a_cpu_reference_warp_of_the_picture() {
    setup_env();
    let pic = astronaut();
    let t = picture_target(pic.clone(), 0.3);
    let a = Intrinsics::centered(800.0, 640, 480);
    let mut r = renderer(&RenderConfig::default());
    r.set_target(&t).unwrap();
    // Near and far (minified up to ~4×), tilted up to 40° about different axes.
    let views = [
        ("fronto 0.5 m", view(&t, (0.0, 0.0), 0.5, 0.0, 0.0)),
        ("tilt 20° 0.45 m", view(&t, (0.02, -0.01), 0.45, 20.0, 30.0)),
        ("tilt 40° 0.5 m", view(&t, (0.0, 0.02), 0.5, 40.0, 100.0)),
        ("far 1.6 m", view(&t, (0.0, 0.0), 1.6, 10.0, 200.0)),
        (
            "far tilt 40° 1.2 m",
            view(&t, (-0.02, 0.0), 1.2, 40.0, 250.0),
        ),
    ];
    let wrong = [
        (
            "half-pixel shift",
            Reference {
                shift: 0.5,
                ..Reference::AREA
            },
        ),
        (
            "sRGB-space average",
            Reference {
                srgb_space: true,
                ..Reference::AREA
            },
        ),
        (
            "point sampling",
            Reference {
                n: 1,
                ..Reference::AREA
            },
        ),
    ];
    let (mut all, mut worst_median) = (Vec::new(), 0f64);
    for (name, cam) in &views {
        let img = r.render_camera(&a, cam).unwrap();
        let uv_of = uv_map(&a, cam, &t);
        let mut d = differences(&img, pic.pixels(), &uv_of, &Reference::AREA, 2);
        assert!(d.len() > 3000, "{name}: only {} values compared", d.len());
        let med = percentile(&mut d, 0.5);
        let p99 = percentile(&mut d, 0.99);
        eprintln!("{name}: {} values, median {med}, p99 {p99}", d.len());
        worst_median = worst_median.max(med);
        all.extend(d);
        for (what, reference) in &wrong {
            let mut e = differences(&img, pic.pixels(), &uv_of, reference, 2);
            let (em, e99) = (percentile(&mut e, 0.5), percentile(&mut e, 0.99));
            eprintln!("  against the {what} reference: median {em}, p99 {e99}");
        }
    }
    let med = percentile(&mut all, 0.5);
    let p99 = percentile(&mut all, 0.99);
    eprintln!("all views: median {med}, p99 {p99}");
    assert!(
        med <= 2.0 && worst_median <= 3.0,
        "median {med}, worst view's {worst_median}"
    );
    assert!(p99 <= 12.0, "p99 {p99}");
}

#[test]
fn a_lens_keeps_the_picture_where_the_lens_puts_it() {
    setup_env();
    let pic = astronaut();
    let t = picture_target(pic.clone(), 0.3);
    let a = Intrinsics::centered(800.0, 640, 480);
    let lens = Distortion {
        k1: -0.2,
        k2: 0.05,
        p1: 0.001,
        p2: -0.0005,
    };
    let mut r = renderer(&RenderConfig::default());
    r.set_target(&t).unwrap();
    r.set_distortion(lens).unwrap();
    let cam = view(&t, (0.01, 0.0), 0.5, 15.0, 60.0);
    let img = r.render_camera(&a, &cam).unwrap();
    // The reference through the lens: each supersample's pixel undistorted, then the
    // pinhole inverse homography.
    let pinhole = uv_map(&a, &cam, &t);
    let through = |x: f64, y: f64| match a.undistort_pixel(&Point2::new(x, y), &lens) {
        Some(p) => pinhole(p.x, p.y),
        None => Point2::new(-1.0, -1.0),
    };
    let reference = Reference {
        n: 4,
        ..Reference::AREA
    };
    let mut d = differences(&img, pic.pixels(), &through, &reference, 2);
    assert!(d.len() > 3000, "only {} values compared", d.len());
    let (med, p99) = (percentile(&mut d, 0.5), percentile(&mut d, 0.99));
    // Without the lens in the reference the picture is off by several pixels near the
    // edges of the image: the worst pixels (where the lens moves the picture most) differ
    // by many grey levels more.
    let mut off = differences(&img, pic.pixels(), &pinhole, &reference, 2);
    let (off_med, off_p99) = (percentile(&mut off, 0.5), percentile(&mut off, 0.99));
    eprintln!("through the lens: median {med}, p99 {p99}; ignoring the lens: {off_med}, {off_p99}");
    assert!(med <= 2.0 && p99 <= 12.0, "median {med}, p99 {p99}");
    assert!(off_p99 > 4.0 * p99.max(4.0), "p99 {off_p99} vs {p99}");
}

#[test]
fn msaa_and_a_depth_tested_scene_draw_the_picture_too() {
    setup_env();
    let pic = astronaut();
    let t = picture_target(pic.clone(), 0.32);
    let a = Intrinsics::centered(800.0, 640, 480);
    let mut r = renderer(&RenderConfig {
        samples: 4,
        ..RenderConfig::default()
    });
    r.set_target(&t).unwrap();
    let img = r.render_camera(&a, &fronto(&t, 0.5)).unwrap();
    let mut worst = 0;
    for (x, y) in [(100u32, 100u32), (320, 240), (500, 400), (65, 1)] {
        let want = rgb_of(pic.pixels(), x - 64, y + 16);
        let got = rgb_of(&img, x, y);
        for (w, g) in want.iter().zip(&got) {
            worst = worst.max((*w as i32 - *g as i32).abs());
        }
    }
    assert!(worst <= 1, "worst {worst}");
}

#[test]
fn the_picture_scenario_loads_checks_and_describes_its_picture() {
    let s = common::scenario("picture.toml", &[]);
    let base = s.default_base_dir();
    s.validate(&base).unwrap();
    let t = s.target.load_target(&base).unwrap();
    assert_eq!(t.pattern, PatternKind::Picture);
    let pic = t.picture().unwrap();
    assert_eq!(pic.file_size(), (512, 512));
    assert!(pic.source().ends_with("textures/astronaut.jpg"));
    assert_eq!(t.plane_extent_m(), (0.3, 0.3));
    assert_eq!(s.target.to_target(&base), t);
    let line = s.describe();
    assert!(
        line.contains("astronaut.jpg")
            && line.contains("512x512 px")
            && line.contains("0.300 m x 0.300 m"),
        "{line}"
    );
    // The desired view, 0.5 m in front: the picture is 480 px wide, its centre in view.
    let a = s.camera.intrinsics();
    let desired = view(&t, (0.0, 0.0), 0.5, 0.0, 0.0);
    assert_eq!(t.check_in_view(&a, &desired), Ok(()));
    let corners: Vec<_> = t
        .outline_world()
        .iter()
        .map(|c| a.project_world(&desired, c).unwrap())
        .collect();
    assert!(((corners[1].x - corners[0].x) - 480.0).abs() < 1e-6);
}

#[test]
fn scenarios_with_a_bad_picture_are_refused_naming_the_file() {
    let dir = common::fresh_dir("picture-scenario");
    std::fs::create_dir_all(&dir).unwrap();
    let bytes = std::fs::read(texture("chelsea.png")).unwrap();
    std::fs::write(dir.join("cut.png"), &bytes[..bytes.len() / 3]).unwrap();
    // A JPEG cut to a third decodes without an error, its missing rows filled in.
    let jpeg = std::fs::read(texture("astronaut.jpg")).unwrap();
    std::fs::write(dir.join("cut.jpg"), &jpeg[..jpeg.len() / 3]).unwrap();
    RgbaImage::from_pixel(16, 16, Rgba([0, 0, 0, 255]))
        .save(dir.join("small.png"))
        .unwrap();
    let text = std::fs::read_to_string(common::scenario_path("picture.toml")).unwrap();
    let urdf = repo().join("robots/arm6.urdf");
    for (file, expect) in [
        ("cut.png", "does not decode"),
        ("cut.jpg", "cut short"),
        ("small.png", "16x16"),
        ("missing.jpg", "does not exist"),
    ] {
        let t = text
            .replace("../textures/astronaut.jpg", file)
            .replace("../robots/arm6.urdf", &urdf.display().to_string());
        let s = Scenario::from_str(&t, "bad-picture.toml").unwrap();
        let e = s.validate(&dir).unwrap_err().to_string();
        assert!(e.contains(file) && e.contains(expect), "{file}: {e}");
        assert!(s.target.load_target(&dir).is_err());
        assert!(s.target.to_target(&dir).validate().is_err());
    }
    let no_file = text.replace("texture = \"../textures/astronaut.jpg\"", "");
    let s = Scenario::from_str(&no_file, "no-picture.toml").unwrap();
    let e = s
        .validate(&common::repo().join("scenarios"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("target.texture"), "{e}");
}

#[test]
fn any_generated_picture_renders_as_the_reference_warp_says() {
    // A picture made here and never shipped: smooth blobs on a ramp, 300 × 200.
    setup_env();
    let img = RgbaImage::from_fn(300, 200, |x, y| {
        let (fx, fy) = (x as f64 / 300.0, y as f64 / 200.0);
        let v = 0.5 + 0.25 * (fx * 19.0).sin() * (fy * 13.0).cos() + 0.2 * (fx - fy);
        let c = (v.clamp(0.0, 1.0) * 255.0) as u8;
        Rgba([c, 255 - c, (fx * 200.0) as u8, 255])
    });
    let pic = Picture::from_image("generated", img).unwrap();
    let t = picture_target(pic.clone(), 0.25);
    assert!((t.plane_extent_m().1 - 0.25 * 200.0 / 300.0).abs() < 1e-12);
    let a = Intrinsics::centered(800.0, 640, 480);
    let mut r = Renderer::new(&RenderConfig::default()).unwrap();
    r.set_target(&t).unwrap();
    let cam = view(&t, (0.0, 0.0), 0.7, 30.0, 45.0);
    let frame = r.render_camera(&a, &cam).unwrap();
    let mut d = differences(
        &frame,
        pic.pixels(),
        &uv_map(&a, &cam, &t),
        &Reference::AREA,
        2,
    );
    let (med, p99) = (percentile(&mut d, 0.5), percentile(&mut d, 0.99));
    eprintln!("generated picture: median {med}, p99 {p99}");
    assert!(med <= 2.0 && p99 <= 8.0, "median {med}, p99 {p99}");
}
