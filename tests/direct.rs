//! Direct trackers (ESM and inverse compositional) on a 100-frame synthetic approach to the
//! reference view: 640 × 480, f = 800 px, a 0.3 m procedural picture seen at 0.5 m in the
//! reference, the sequence starting 0.15 m farther back and turned 25° about an in-plane
//! axis through the picture's centre. Error: the worst of the picture's 4 corners mapped by
//! the estimated G against the true G, pixels of the current image; median over frames.
//! Through a lens the same approach is seen distorted, and the corners are mapped by each
//! tracker's whole warp (D(G U(x\*)) through the believed lens, G x\* ignoring it) against
//! the true D(G U(x\*)).

use homography_servo::camera::{Distortion, Intrinsics};
use homography_servo::features::direct::lens::{Lens, PixelMap};
use homography_servo::features::direct::synthetic::{picture, with_noise, Scene};
use homography_servo::features::direct::{sl3, DirectConfig, DirectTracker, Method};
use homography_servo::features::front_end::FrontEnd;
use homography_servo::na::{Matrix3, Point2};

const FRAMES: usize = 100;

/// P of frame k (λ = 1 at the start, 0 at the reference).
fn view(scene: &Scene, k: usize) -> Matrix3<f64> {
    let lambda = 1.0 - k as f64 / (FRAMES - 1) as f64;
    scene.orbit_view(0.5 + 0.15 * lambda, 25f64.to_radians() * lambda, 0.5, 0.0)
}

/// Median corner error over the sequence, and the largest.
fn sequence_error(method: Method, noise_sigma: f64) -> (f64, f64) {
    let scene = Scene::standard(picture(11, 512, true));
    let p_ref = view(&scene, FRAMES - 1);
    let reference = scene.render(&p_ref, 2);
    let corners: Vec<Point2<f64>> = scene.corners(&p_ref);
    let mut tracker =
        DirectTracker::new(method, &reference, &corners, DirectConfig::default()).unwrap();
    let p_ref_inv = p_ref.try_inverse().unwrap();
    let mut errors = Vec::with_capacity(FRAMES);
    for k in 0..FRAMES {
        let p = view(&scene, k);
        let truth = p * p_ref_inv;
        let mut image = scene.render(&p, 2);
        if noise_sigma > 0.0 {
            image = with_noise(&image, noise_sigma, 1000 + k as u64);
        }
        // The first frame starts from a guess 3 px and 1 % off the truth; then the tracker
        // predicts by itself.
        let guess =
            (k == 0).then(|| Matrix3::new(1.01, 0.0, 3.0, 0.0, 1.01, -3.0, 0.0, 0.0, 1.0) * truth);
        let m = tracker
            .track(&image, guess.as_ref())
            .unwrap_or_else(|e| panic!("{method:?}, frame {k}: {e}"));
        let g = m.homography.unwrap();
        let err = corners
            .iter()
            .map(|c| (sl3::apply(&g, c).unwrap() - sl3::apply(&truth, c).unwrap()).norm())
            .fold(0.0, f64::max);
        errors.push(err);
    }
    let worst = errors.iter().cloned().fold(0.0, f64::max);
    errors.sort_by(f64::total_cmp);
    (errors[FRAMES / 2], worst)
}

#[test]
fn esm_transfer_error_on_a_clean_approach() {
    let (median, worst) = sequence_error(Method::Esm, 0.0);
    println!("ESM clean: median {median:.4} px, worst {worst:.4} px");
    assert!(median <= 0.02, "median {median} px");
}

#[test]
fn esm_transfer_error_with_two_percent_noise() {
    let (median, worst) = sequence_error(Method::Esm, 0.02 * 255.0);
    println!("ESM 2 % noise: median {median:.4} px, worst {worst:.4} px");
    assert!(median <= 0.05, "median {median} px");
}

#[test]
fn inverse_compositional_transfer_error_on_a_clean_approach() {
    let (median, worst) = sequence_error(Method::InverseCompositional, 0.0);
    println!("IC clean: median {median:.4} px, worst {worst:.4} px");
    assert!(median <= 0.02, "median {median} px");
}

#[test]
fn inverse_compositional_transfer_error_with_two_percent_noise() {
    let (median, worst) = sequence_error(Method::InverseCompositional, 0.02 * 255.0);
    println!("IC 2 % noise: median {median:.4} px, worst {worst:.4} px");
    assert!(median <= 0.05, "median {median} px");
}

/// Barrel distortion of a wide lens: the image's corners move by about 9 px.
fn wide_lens() -> Lens {
    Lens {
        intrinsics: Intrinsics::centered(800.0, 640, 480),
        distortion: Distortion {
            k1: -0.15,
            k2: 0.05,
            p1: 5e-4,
            p2: -5e-4,
        },
    }
}

/// A warp of distorted reference pixels to distorted current ones.
fn through(lens: &Lens, g: &Matrix3<f64>, x: &Point2<f64>) -> Option<Point2<f64>> {
    let p = sl3::apply(g, &lens.backward(x)?)?;
    lens.forward([p.x, p.y])
        .map(|(q, _)| Point2::new(q[0], q[1]))
}

/// The approach of [`sequence_error`] seen through [`wide_lens`], 50 frames, tracked by ESM
/// with the believed lens (`use_lens`) or ignoring it: the median over frames of the worst
/// corner's transfer error (a frame the tracker refuses counts as infinitely wrong), and the
/// number refused.
fn distorted_sequence_error(use_lens: bool) -> (f64, usize) {
    const N: usize = 50;
    let lens = wide_lens();
    let scene = Scene::standard(picture(11, 512, true));
    let view = |k: usize| {
        let lambda = 1.0 - k as f64 / (N - 1) as f64;
        scene.orbit_view(0.5 + 0.15 * lambda, 25f64.to_radians() * lambda, 0.5, 0.0)
    };
    let samples = scene.lens_samples(&lens, 2);
    let p_ref = view(N - 1);
    let reference = scene.render_through(&p_ref, &samples);
    // The picture's corners as the distorted reference image sees them, D(p*).
    let corners: Vec<Point2<f64>> = scene
        .corners(&p_ref)
        .iter()
        .map(|c| {
            let (q, _) = lens.forward([c.x, c.y]).unwrap();
            Point2::new(q[0], q[1])
        })
        .collect();
    let config = DirectConfig::default();
    let mut tracker = if use_lens {
        let (a, d) = (lens.intrinsics, lens.distortion);
        DirectTracker::through_lens(Method::Esm, &reference, &corners, config, a, d)
    } else {
        DirectTracker::new(Method::Esm, &reference, &corners, config)
    }
    .unwrap();
    let p_ref_inv = p_ref.try_inverse().unwrap();
    let (mut errors, mut refused) = (Vec::with_capacity(N), 0);
    for k in 0..N {
        let truth = view(k) * p_ref_inv;
        let image = scene.render_through(&view(k), &samples);
        let guess = (k == 0).then_some(truth);
        let Ok(m) = tracker.track(&image, guess.as_ref()) else {
            refused += 1;
            errors.push(f64::INFINITY);
            continue;
        };
        let g = m.homography.unwrap();
        let err = corners
            .iter()
            .map(|c| {
                let want = through(&lens, &truth, c).unwrap();
                let got = if use_lens {
                    through(&lens, &g, c).unwrap()
                } else {
                    sl3::apply(&g, c).unwrap()
                };
                (got - want).norm()
            })
            .fold(0.0, f64::max);
        errors.push(err);
    }
    errors.sort_by(f64::total_cmp);
    (errors[N / 2], refused)
}

#[test]
fn esm_through_the_believed_lens_keeps_the_transfer_error_and_ignoring_it_does_not() {
    let (with_lens, refused) = distorted_sequence_error(true);
    let (without, refused_without) = distorted_sequence_error(false);
    println!(
        "ESM through a lens: median {with_lens:.4} px ({refused} refused); ignoring the lens \
         {without:.4} px ({refused_without} refused)"
    );
    assert_eq!(refused, 0);
    assert!(with_lens <= 0.02, "median {with_lens} px");
    assert!(without > 5.0 * with_lens, "{without} vs {with_lens} px");
}

/// A similarity about the image centre: rotation `deg`, scale `s`, shift (tx, ty).
fn similarity(deg: f64, s: f64, tx: f64, ty: f64) -> Matrix3<f64> {
    let (c, n) = (deg.to_radians().cos() * s, deg.to_radians().sin() * s);
    let centre = Matrix3::new(1.0, 0.0, 319.5, 0.0, 1.0, 239.5, 0.0, 0.0, 1.0);
    let back = Matrix3::new(1.0, 0.0, -319.5, 0.0, 1.0, -239.5, 0.0, 0.0, 1.0);
    centre * Matrix3::new(c, -n, tx, n, c, ty, 0.0, 0.0, 1.0) * back
}

/// A picture of a few broad waves (no corners), turning, growing and sliding in the image
/// over 20 frames (to 10°, +10 %, 40 px): the point tracker finds too few corners to start
/// or loses them, ESM keeps every frame's corners within 0.2 px (0.13 measured).
#[test]
fn esm_tracks_a_low_texture_picture_where_the_points_front_end_gives_up() {
    use homography_servo::features::points::{PointTracker, PointsConfig};
    let scene = Scene::standard(picture(5, 512, false));
    let p_ref = scene.orbit_view(0.5, 0.0, 0.0, 0.0);
    let reference = scene.render(&p_ref, 2);
    let corners = scene.corners(&p_ref);
    let mut esm =
        DirectTracker::new(Method::Esm, &reference, &corners, DirectConfig::default()).unwrap();
    let points = PointTracker::new(&reference, &corners, PointsConfig::default());
    let mut points_failed = points.is_err();
    let mut points = points.ok();
    let mut worst = 0.0f64;
    for k in 1..=20 {
        let f = k as f64 / 20.0;
        let truth = similarity(10.0 * f, 1.0 + 0.1 * f, 32.0 * f, -24.0 * f);
        let image = scene.render(&(truth * p_ref), 2);
        if let Some(p) = points.as_mut() {
            points_failed |= p.track(&image, None).is_err();
        }
        let g = esm.track(&image, None).unwrap().homography.unwrap();
        for c in &corners {
            worst = worst.max((sl3::apply(&g, c).unwrap() - sl3::apply(&truth, c).unwrap()).norm());
        }
    }
    println!("low texture: ESM worst corner {worst:.4} px; points gave up: {points_failed}");
    assert!(
        points_failed,
        "the point tracker tracked the low-texture picture"
    );
    assert!(worst < 0.2, "ESM worst corner error {worst} px");
}
