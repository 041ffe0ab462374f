//! The natural-feature point tracker on synthetic camera sequences: a procedural picture
//! (value noise, generated here, never shipped) on a plane, imaged by area-averaged
//! (supersampled) projection through known homographies. The set-up is the reference one
//! of the crate: f = 800 px, 640×480, a 0.3 m picture, the reference camera 0.5 m in front
//! of it; sequences approach the reference from 0.15 m / 25° away.

use homography_servo::features::front_end::{FrontEnd, Measurement, TrackError};
use homography_servo::features::points::{PointTracker, PointsConfig, PointsError};
use homography_servo::features::raster::Gray;
use homography_servo::geometry::exp_so3;
use homography_servo::na::{Matrix3, Point2, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const W: usize = 640;
const H: usize = 480;
const HALF_SIZE_M: f64 = 0.15;
const TEXELS: usize = 1024;
const BACKGROUND: f32 = 60.0;

/// The picture: value noise of several octaves, grey levels about 128 ± 40.
fn picture(seed: u64) -> Gray {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut acc = vec![0f32; TEXELS * TEXELS];
    for (spacing, amplitude) in [(8usize, 1.0f32), (16, 1.0), (32, 0.8), (64, 0.6)] {
        let n = TEXELS / spacing + 2;
        let lattice: Vec<f32> = (0..n * n).map(|_| rng.gen_range(-1.0..1.0)).collect();
        for y in 0..TEXELS {
            let (fy, iy) = ((y % spacing) as f32 / spacing as f32, y / spacing);
            let wy = fy * fy * (3.0 - 2.0 * fy);
            for x in 0..TEXELS {
                let (fx, ix) = ((x % spacing) as f32 / spacing as f32, x / spacing);
                let wx = fx * fx * (3.0 - 2.0 * fx);
                let at = |i: usize, j: usize| lattice[j * n + i];
                let top = at(ix, iy) * (1.0 - wx) + at(ix + 1, iy) * wx;
                let bottom = at(ix, iy + 1) * (1.0 - wx) + at(ix + 1, iy + 1) * wx;
                acc[y * TEXELS + x] += amplitude * (top * (1.0 - wy) + bottom * wy);
            }
        }
    }
    let mean = acc.iter().sum::<f32>() / acc.len() as f32;
    let var = acc.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / acc.len() as f32;
    let k = 40.0 / var.sqrt();
    let data = acc
        .iter()
        .map(|v| (128.0 + k * (v - mean)).clamp(5.0, 250.0))
        .collect();
    Gray::from_vec(TEXELS, TEXELS, data).unwrap()
}

/// A camera pose: its centre C in the picture's frame (picture in z = 0, camera in front at
/// z < 0) and its axes R_c (columns), so that X_c = R_cᵀ (X − C).
#[derive(Clone, Copy)]
struct Pose {
    center: Vector3<f64>,
    axes: Rotation3<f64>,
}

fn intrinsics() -> Matrix3<f64> {
    Matrix3::new(800.0, 0.0, 319.5, 0.0, 800.0, 239.5, 0.0, 0.0, 1.0)
}

/// The plane-to-pixel homography K R_cᵀ [e₁ e₂ −C] (plane coordinates in metres).
fn plane_to_image(pose: &Pose) -> Matrix3<f64> {
    let c = -pose.center;
    let m = Matrix3::new(1.0, 0.0, c.x, 0.0, 1.0, c.y, 0.0, 0.0, c.z);
    intrinsics() * pose.axes.matrix().transpose() * m
}

fn reference_pose() -> Pose {
    Pose {
        center: Vector3::new(0.0, 0.0, -0.5),
        axes: Rotation3::identity(),
    }
}

/// The start of the approach: 0.15 m and 25° from the reference.
fn start_pose() -> Pose {
    let offset = Vector3::new(0.08, -0.05, -0.12);
    let axis = Vector3::new(-0.15, 0.2, 0.97).normalize();
    Pose {
        center: reference_pose().center + offset * (0.15 / offset.norm()),
        axes: exp_so3(&(axis * 25f64.to_radians())),
    }
}

/// Frame k of n on the straight approach from the start to the reference.
fn approach(k: usize, n: usize) -> Pose {
    let s = k as f64 / (n - 1) as f64;
    let (a, b) = (start_pose(), reference_pose());
    Pose {
        center: a.center * (1.0 - s) + b.center * s,
        axes: a.axes.powf(1.0 - s),
    }
}

fn map(g: &Matrix3<f64>, p: &Point2<f64>) -> Point2<f64> {
    let x = g * Vector3::new(p.x, p.y, 1.0);
    Point2::new(x.x / x.z, x.y / x.z)
}

/// The picture seen through `h` (plane → pixels), each pixel the mean of 3 × 3 samples.
fn render(tex: &Gray, h: &Matrix3<f64>) -> Gray {
    let h_inv = h.try_inverse().unwrap();
    let per_m = TEXELS as f64 / (2.0 * HALF_SIZE_M);
    let mut data = Vec::with_capacity(W * H);
    for v in 0..H {
        for u in 0..W {
            let mut sum = 0.0f32;
            for sy in 0..3 {
                for sx in 0..3 {
                    let p = Point2::new(
                        u as f64 + (sx as f64 - 1.0) / 3.0,
                        v as f64 + (sy as f64 - 1.0) / 3.0,
                    );
                    let x = map(&h_inv, &p);
                    let t = tex.sample(
                        (x.x + HALF_SIZE_M) * per_m - 0.5,
                        (x.y + HALF_SIZE_M) * per_m - 0.5,
                    );
                    sum += t.unwrap_or(BACKGROUND);
                }
            }
            data.push(sum / 9.0);
        }
    }
    Gray::from_vec(W, H, data).unwrap()
}

/// The picture's corners in the reference image: the tracker's region.
fn region() -> Vec<Point2<f64>> {
    let h = plane_to_image(&reference_pose());
    [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
        .iter()
        .map(|&(x, y)| map(&h, &Point2::new(x * HALF_SIZE_M, y * HALF_SIZE_M)))
        .collect()
}

/// G = H_cur H_ref⁻¹: reference pixels to current pixels.
fn true_g(pose: &Pose) -> Matrix3<f64> {
    plane_to_image(pose) * plane_to_image(&reference_pose()).try_inverse().unwrap()
}

/// The worst of the region's corners mapped by `g` against the truth, pixels.
fn transfer_error(g: &Matrix3<f64>, truth: &Matrix3<f64>) -> f64 {
    region()
        .iter()
        .map(|p| (map(g, p) - map(truth, p)).norm())
        .fold(0.0, f64::max)
}

/// Per tracked point, its distance to the true image of its reference pixel.
fn point_errors(m: &Measurement, truth: &Matrix3<f64>) -> Vec<f64> {
    m.reference
        .iter()
        .zip(&m.current)
        .map(|(r, c)| (map(truth, r) - c).norm())
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn tracker(tex: &Gray) -> PointTracker {
    let reference = render(tex, &plane_to_image(&reference_pose()));
    PointTracker::new(&reference, &region(), PointsConfig::default()).unwrap()
}

/// A prediction 2 px and 0.3° off the truth, for the first image of a sequence.
fn rough(truth: &Matrix3<f64>) -> Matrix3<f64> {
    let c = Point2::new(319.5, 239.5);
    let r = Rotation3::from_axis_angle(&Vector3::z_axis(), 0.3f64.to_radians());
    let about = |x: f64, y: f64| Matrix3::new(1.0, 0.0, x, 0.0, 1.0, y, 0.0, 0.0, 1.0);
    about(c.x + 2.0, c.y - 1.0) * r.matrix() * about(-c.x, -c.y) * truth
}

/// The points agree with the true image motion to a few hundredths of a pixel.
#[test]
fn klt_follows_the_true_image_motion() {
    let tex = picture(7);
    let mut t = tracker(&tex);
    let n = 100;
    let mut errors = Vec::new();
    for k in 0..12 {
        let pose = approach(k, n);
        let truth = true_g(&pose);
        let prediction = (k == 0).then(|| rough(&truth));
        let m = t
            .track(&render(&tex, &plane_to_image(&pose)), prediction.as_ref())
            .unwrap();
        assert!(m.quality.inliers >= 100, "frame {k}: {:?}", m.quality);
        errors.extend(point_errors(&m, &truth));
    }
    let med = median(&mut errors);
    let p90 = errors[errors.len() * 9 / 10];
    eprintln!(
        "KLT against the truth: median {med:.4} px, 90 % {p90:.4} px over {} points",
        errors.len()
    );
    assert!(med <= 0.05, "median {med} px");
}

/// Over a 100-frame approach the homography's transfer error stays small and does not grow.
#[test]
fn homography_does_not_drift_over_an_approach() {
    let tex = picture(11);
    let mut t = tracker(&tex);
    let n = 100;
    let mut errors = Vec::new();
    for k in 0..n {
        let pose = approach(k, n);
        let truth = true_g(&pose);
        let prediction = (k == 0).then(|| rough(&truth));
        let m = t
            .track(&render(&tex, &plane_to_image(&pose)), prediction.as_ref())
            .unwrap_or_else(|e| panic!("frame {k}: {e}"));
        assert!(m.quality.inliers >= 50, "frame {k}: {:?}", m.quality);
        errors.push(transfer_error(&m.homography.unwrap(), &truth));
    }
    let first: f64 = errors[..20].iter().sum::<f64>() / 20.0;
    let last: f64 = errors[n - 20..].iter().sum::<f64>() / 20.0;
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    let med = median(&mut errors.clone());
    eprintln!("transfer error over {n} frames: median {med:.4} px, worst {worst:.4} px, first 20 {first:.4}, last 20 {last:.4}");
    assert!(med <= 0.03, "median {med} px");
    assert!(worst <= 0.1, "worst {worst} px");
    assert!(
        last <= first + 0.02,
        "drift: first 20 frames {first} px, last 20 {last} px"
    );
}

/// Two trackers reaching one view by different paths (one from the far start, one from the
/// reference pose itself) measure it on the same points, so their homographies agree far
/// better than either's own error: the points used depend on the view, not on the path.
#[test]
fn the_points_of_a_view_do_not_depend_on_the_path_to_it() {
    let tex = picture(13);
    let n = 40;
    let view = 30;
    let measure_along = |frames: Vec<usize>| {
        let mut t = tracker(&tex);
        let mut last = None;
        for (i, k) in frames.into_iter().enumerate() {
            let pose = approach(k, n);
            let prediction = (i == 0 && k == 0).then(|| rough(&true_g(&pose)));
            let image = render(&tex, &plane_to_image(&pose));
            last = Some(t.track(&image, prediction.as_ref()).unwrap());
        }
        last.unwrap()
    };
    let from_start = measure_along((0..=view).collect());
    let from_reference = measure_along((view..n).rev().collect());
    let shared = from_start
        .reference
        .iter()
        .filter(|p| from_reference.reference.contains(p))
        .count();
    let truth = true_g(&approach(view, n));
    let (ga, gb) = (
        from_start.homography.unwrap(),
        from_reference.homography.unwrap(),
    );
    let apart = transfer_error(&ga, &gb);
    eprintln!(
        "same view by two paths: {shared} of {} / {} points shared, homographies {apart:.5} px \
         apart, {:.4} / {:.4} px from the truth",
        from_start.reference.len(),
        from_reference.reference.len(),
        transfer_error(&ga, &truth),
        transfer_error(&gb, &truth)
    );
    let most = from_start
        .reference
        .len()
        .max(from_reference.reference.len());
    assert!(
        shared * 100 >= most * 98,
        "{shared} of {most} points shared"
    );
    assert!(
        apart <= 0.0005,
        "the two paths' homographies are {apart} px apart"
    );
}

/// `image` with white Gaussian noise of `sigma` grey levels added (Box–Muller, seeded).
fn noisy(image: &Gray, sigma: f32, seed: u64) -> Gray {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = image.clone();
    for v in out.data_mut() {
        let (u1, u2): (f32, f32) = (rng.gen_range(1e-7..1.0), rng.gen_range(0.0..1.0));
        *v += sigma * (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos();
    }
    out
}

/// With 2 % intensity noise (σ = 5.1 grey levels) on the reference and on every image, the
/// homography stays within 0.06 px (OpenCV's KLT re-tracked from the reference
/// reaches 0.06–0.08 px on such sequences).
#[test]
fn noise_of_two_percent_keeps_the_homography_within_six_hundredths_of_a_pixel() {
    let tex = picture(13);
    let sigma = 0.02 * 255.0;
    let reference = noisy(&render(&tex, &plane_to_image(&reference_pose())), sigma, 1);
    let mut t = PointTracker::new(&reference, &region(), PointsConfig::default()).unwrap();
    let n = 100;
    let mut errors = Vec::new();
    for k in (n - 30)..n {
        let pose = approach(k, n);
        let truth = true_g(&pose);
        let img = noisy(&render(&tex, &plane_to_image(&pose)), sigma, 100 + k as u64);
        let prediction = (k == n - 30).then(|| rough(&truth));
        let m = t
            .track(&img, prediction.as_ref())
            .unwrap_or_else(|e| panic!("frame {k}: {e}"));
        assert!(m.quality.inliers >= 100, "frame {k}: {:?}", m.quality);
        errors.push(transfer_error(&m.homography.unwrap(), &truth));
    }
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    let med = median(&mut errors);
    eprintln!("2 % noise: transfer error median {med:.4} px, worst {worst:.4} px");
    assert!(med <= 0.06, "median {med} px");
}

/// Moving until a third of the picture has left the image, the tracker keeps the rest
/// (refilling where points are missing) and the homography stays right.
#[test]
fn part_of_the_picture_leaving_the_image_is_still_tracked() {
    let tex = picture(3);
    let mut t = tracker(&tex);
    let aside = Pose {
        center: Vector3::new(-0.1, 0.02, -0.5),
        axes: exp_so3(&Vector3::new(0.0, 0.0, 0.05)),
    };
    let n = 40;
    let mut last = None;
    for k in 1..=n {
        let s = k as f64 / n as f64;
        let r = reference_pose();
        let pose = Pose {
            center: r.center * (1.0 - s) + aside.center * s,
            axes: aside.axes.powf(s),
        };
        let truth = true_g(&pose);
        let m = t
            .track(&render(&tex, &plane_to_image(&pose)), None)
            .unwrap_or_else(|e| panic!("frame {k}: {e}"));
        last = Some((m, truth));
    }
    let (m, truth) = last.unwrap();
    let err = transfer_error(&m.homography.unwrap(), &truth);
    let out_right: Vec<f64> = region()
        .iter()
        .map(|p| map(&truth, p).x - W as f64)
        .collect();
    eprintln!("partial view: corners beyond the right edge by {out_right:.0?} px, {:?}, transfer error {err:.4} px", m.quality);
    let out = out_right.iter().filter(|&&d| d > 60.0).count();
    assert_eq!(
        out, 2,
        "the set-up should push the right side of the picture out"
    );
    assert!(m.quality.inliers >= 60, "{:?}", m.quality);
    assert!(err <= 0.05, "transfer error {err} px");
}

/// A textured bar (an arm link) across the picture: its points are rejected and the rest
/// still give the right homography.
#[test]
fn a_band_covering_the_picture_is_rejected() {
    let tex = picture(5);
    let mut t = tracker(&tex);
    let n = 100;
    let (x0, x1) = (260usize, 340usize);
    let mut result = None;
    for k in 0..8 {
        let pose = approach(n - 8 + k, n);
        let truth = true_g(&pose);
        let mut img = render(&tex, &plane_to_image(&pose));
        if k >= 4 {
            for y in 0..H {
                for x in x0..x1 {
                    let v = 90.0 + 60.0 * ((x as f32) * 0.7).sin() * ((y as f32) * 0.45).cos();
                    img.data_mut()[y * W + x] = v;
                }
            }
        }
        let m = t
            .track(&img, (k == 0).then(|| rough(&truth)).as_ref())
            .unwrap_or_else(|e| panic!("frame {k}: {e}"));
        result = Some((m, truth));
    }
    let (m, truth) = result.unwrap();
    let in_band = m
        .current
        .iter()
        .filter(|p| p.x > x0 as f64 && p.x < x1 as f64)
        .count();
    let err = transfer_error(&m.homography.unwrap(), &truth);
    eprintln!(
        "band: {in_band} inliers inside, {:?}, transfer error {err:.4} px",
        m.quality
    );
    assert_eq!(in_band, 0);
    assert!(m.quality.inliers >= 60, "{:?}", m.quality);
    assert!(err <= 0.05, "transfer error {err} px");
}

/// A reference with a few corners only is refused with the count found and needed.
#[test]
fn too_few_corners_are_refused_with_the_count() {
    let squares = Gray::from_fn(W, H, |x, y| {
        let inside =
            |x0: usize, y0: usize| (x0..x0 + 60).contains(&x) && (y0..y0 + 60).contains(&y);
        if inside(200, 150) || inside(380, 260) {
            200.0
        } else {
            50.0
        }
    })
    .blurred(1.0);
    let err = PointTracker::new(&squares, &region(), PointsConfig::default()).unwrap_err();
    let PointsError::Track(TrackError::Reference { reason }) = &err else {
        panic!("{err:?}");
    };
    let found: usize = reason.split_whitespace().next().unwrap().parse().unwrap();
    assert!((1..12).contains(&found), "{reason}");
    assert!(reason.contains("need at least 12"), "{reason}");
    let blank = Gray::filled(W, H, 128.0);
    let err = PointTracker::new(&blank, &region(), PointsConfig::default()).unwrap_err();
    assert!(err.to_string().contains("0 trackable corners"), "{err}");
}

/// A blank image is TooFewPoints with finite numbers; a wrong size is named.
#[test]
fn a_blank_image_is_too_few_points_and_a_wrong_size_is_refused() {
    let tex = picture(7);
    let mut t = tracker(&tex);
    match t.track(&Gray::filled(W, H, 128.0), None) {
        Err(TrackError::TooFewPoints {
            inliers,
            area_px,
            min_points,
            min_area_px,
            ..
        }) => {
            assert!(inliers < min_points || area_px < min_area_px);
            assert!(area_px.is_finite() && min_area_px.is_finite());
        }
        other => panic!("{other:?}"),
    }
    let small = Gray::filled(320, 240, 128.0);
    assert!(matches!(
        t.track(&small, None),
        Err(TrackError::ImageSize {
            got_w: 320,
            want_w: 640,
            ..
        })
    ));
    // The tracker recovers once the picture is back.
    let pose = approach(99, 100);
    let m = t
        .track(&render(&tex, &plane_to_image(&pose)), None)
        .unwrap();
    assert!(transfer_error(&m.homography.unwrap(), &true_g(&pose)) < 0.2);
}

/// The same images give the same measurements.
#[test]
fn tracking_is_deterministic() {
    let tex = picture(9);
    let frames: Vec<(Gray, Matrix3<f64>)> = (0..4)
        .map(|k| {
            let pose = approach(90 + k, 100);
            (render(&tex, &plane_to_image(&pose)), true_g(&pose))
        })
        .collect();
    let run = || {
        let mut t = tracker(&tex);
        frames
            .iter()
            .enumerate()
            .map(|(k, (img, truth))| {
                t.track(img, (k == 0).then(|| rough(truth)).as_ref())
                    .unwrap()
            })
            .collect::<Vec<_>>()
    };
    assert_eq!(run(), run());
}

/// The configuration: every default from an empty table, unknown keys and bad values named.
#[test]
fn configuration_defaults_unknown_keys_and_ranges() {
    let c: PointsConfig = toml::from_str("").unwrap();
    assert_eq!(c, PointsConfig::default());
    assert!(c.validate().is_ok());
    let e = toml::from_str::<PointsConfig>("window = 3").unwrap_err();
    assert!(e.to_string().contains("window"), "{e}");
    let even: PointsConfig = toml::from_str("window_px = 14").unwrap();
    let e = even.validate().unwrap_err();
    assert_eq!(e.key, "window_px");
    assert!(
        e.to_string().contains("features.points.window_px = 14"),
        "{e}"
    );
    let nan = PointsConfig {
        fb_threshold_px: f64::NAN,
        ..PointsConfig::default()
    };
    assert_eq!(nan.validate().unwrap_err().key, "fb_threshold_px");
    let tex = picture(1);
    let reference = render(&tex, &plane_to_image(&reference_pose()));
    let bad_region = [Point2::new(0.0, 0.0), Point2::new(1.0, 1.0)];
    assert!(matches!(
        PointTracker::new(&reference, &bad_region, PointsConfig::default()),
        Err(PointsError::Region(_))
    ));
}
