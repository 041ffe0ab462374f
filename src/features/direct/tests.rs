//! Unit tests of the direct trackers on synthetic views of a procedural picture.

use super::synthetic::{picture, with_noise, Scene};
use super::*;
use crate::na::Matrix3;

/// The reference set-up: the picture frontal at 0.5 m.
fn reference(rich: bool) -> (Scene, Matrix3<f64>, Gray) {
    let scene = Scene::standard(picture(7, 512, rich));
    let p_ref = scene.orbit_view(0.5, 0.0, 0.0, 0.0);
    let img = scene.render(&p_ref, 2);
    (scene, p_ref, img)
}

fn tracker(method: Method, scene: &Scene, p_ref: &Matrix3<f64>, img: &Gray) -> DirectTracker {
    DirectTracker::new(method, img, &scene.corners(p_ref), DirectConfig::default()).unwrap()
}

/// The worst distance of the region's corners mapped by `g` and by the truth, pixels.
fn corner_error(g: &Matrix3<f64>, truth: &Matrix3<f64>, corners: &[Point2<f64>]) -> f64 {
    corners
        .iter()
        .map(|c| (sl3::apply(g, c).unwrap() - sl3::apply(truth, c).unwrap()).norm())
        .fold(0.0, f64::max)
}

/// G = A-space similarity about the image centre: rotation `deg`, scale `s`, shift `t`.
fn similarity(deg: f64, s: f64, tx: f64, ty: f64) -> Matrix3<f64> {
    let (c, n) = (deg.to_radians().cos() * s, deg.to_radians().sin() * s);
    let centre = Matrix3::new(1.0, 0.0, 319.5, 0.0, 1.0, 239.5, 0.0, 0.0, 1.0);
    let back = Matrix3::new(1.0, 0.0, -319.5, 0.0, 1.0, -239.5, 0.0, 0.0, 1.0);
    let m = Matrix3::new(c, -n, tx, n, c, ty, 0.0, 0.0, 1.0);
    centre * m * back
}

#[test]
fn both_methods_converge_from_known_perturbations() {
    let (scene, p_ref, img) = reference(true);
    let corners = scene.corners(&p_ref);
    let tilted = scene.orbit_view(0.5, 8f64.to_radians(), 0.6, 0.0) * p_ref.try_inverse().unwrap();
    let cases = [
        ("translation", similarity(0.0, 1.0, 9.0, -6.0)),
        ("rotation", similarity(6.0, 1.0, 0.0, 0.0)),
        ("scale", similarity(0.0, 1.07, 0.0, 0.0)),
        ("perspective", tilted),
    ];
    for method in [Method::Esm, Method::InverseCompositional] {
        for (name, truth) in &cases {
            let current = scene.render(&(truth * p_ref), 2);
            let mut t = tracker(method, &scene, &p_ref, &img);
            let m = t.track(&current, None).unwrap();
            let err = corner_error(&m.homography.unwrap(), truth, &corners);
            assert!(err < 0.05, "{method:?} {name}: corner error {err} px");
            assert!(
                m.quality.outlier_fraction.unwrap() < 0.05,
                "{method:?} {name}"
            );
            assert!(m.reference.len() >= 80 && m.reference.len() == m.current.len());
            for (p, q) in m.reference.iter().zip(&m.current) {
                assert!((sl3::apply(truth, p).unwrap() - q).norm() < 0.05);
            }
        }
    }
}

#[test]
fn gain_and_bias_are_estimated_with_the_warp() {
    let (scene, p_ref, img) = reference(true);
    let truth = similarity(2.0, 1.02, 4.0, 3.0);
    let mut current = scene.render(&(truth * p_ref), 2);
    current
        .data_mut()
        .iter_mut()
        .for_each(|v| *v = 0.7 * *v + 20.0);
    let mut t = tracker(Method::Esm, &scene, &p_ref, &img);
    let m = t.track(&current, None).unwrap();
    let err = corner_error(&m.homography.unwrap(), &truth, &scene.corners(&p_ref));
    assert!(err < 0.05, "corner error {err} px");
    // α I + β = T with I = 0.7 T + 20: α = 1/0.7, β = −20/0.7.
    assert!(
        (t.last.gain - 1.0 / 0.7).abs() < 0.01,
        "gain {}",
        t.last.gain
    );
    assert!(
        (t.last.bias + 20.0 / 0.7).abs() < 1.0,
        "bias {}",
        t.last.bias
    );
}

#[test]
fn an_occluding_band_over_a_fifth_of_the_template_is_rejected_as_outliers() {
    let (scene, p_ref, img) = reference(true);
    let truth = similarity(-3.0, 0.98, -5.0, 4.0);
    let mut current = scene.render(&(truth * p_ref), 2);
    // A dark bar across the picture: 96 of its 480 rows.
    let w = current.width();
    for y in 200..296 {
        for x in 0..w {
            current.data_mut()[y * w + x] = 30.0 + 10.0 * ((x / 7) % 2) as f32;
        }
    }
    for method in [Method::Esm, Method::InverseCompositional] {
        let mut t = tracker(method, &scene, &p_ref, &img);
        let m = t.track(&current, None).unwrap();
        let err = corner_error(&m.homography.unwrap(), &truth, &scene.corners(&p_ref));
        assert!(err < 0.05, "{method:?}: corner error {err} px");
        let out = m.quality.outlier_fraction.unwrap();
        assert!(
            (0.1..0.35).contains(&out),
            "{method:?}: outlier fraction {out}"
        );
    }
}

#[test]
fn a_low_texture_picture_is_tracked() {
    let (scene, p_ref, img) = reference(false);
    let truth = similarity(3.0, 1.03, 6.0, -4.0);
    let current = scene.render(&(truth * p_ref), 2);
    let mut t = tracker(Method::Esm, &scene, &p_ref, &img);
    let m = t.track(&current, None).unwrap();
    let err = corner_error(&m.homography.unwrap(), &truth, &scene.corners(&p_ref));
    assert!(err < 0.1, "corner error {err} px");
}

#[test]
fn tracking_a_sequence_uses_the_constant_velocity_prediction() {
    let (scene, p_ref, img) = reference(true);
    let mut t = tracker(Method::Esm, &scene, &p_ref, &img);
    // 4 px and 1° per frame: after two frames the prediction is within rounding of the truth.
    for k in 1..=4 {
        let truth = similarity(k as f64, 1.0, 4.0 * k as f64, 0.0);
        let m = t.track(&scene.render(&(truth * p_ref), 2), None).unwrap();
        let err = corner_error(&m.homography.unwrap(), &truth, &scene.corners(&p_ref));
        assert!(err < 0.05, "frame {k}: {err} px");
        if k >= 3 {
            assert!(
                m.quality.iterations <= 12,
                "frame {k}: {} iterations",
                m.quality.iterations
            );
        }
    }
}

#[test]
fn divergence_is_reported_never_a_nan() {
    let (scene, p_ref, img) = reference(true);
    let other = Scene::standard(picture(99, 512, true)).render(&p_ref, 2);
    for method in [Method::Esm, Method::InverseCompositional] {
        let mut t = tracker(method, &scene, &p_ref, &img);
        match t.track(&other, None) {
            Err(TrackError::Diverged { reason }) => assert!(
                reason.contains("bound") || reason.contains("range"),
                "{reason}"
            ),
            other => panic!("{method:?}: a different picture gave {other:?}"),
        }
        // A prediction pushing the template out of the image.
        let out = similarity(0.0, 1.0, 900.0, 0.0);
        match t.track(&img, Some(&out)) {
            Err(TrackError::Diverged { reason }) => {
                assert!(reason.contains("inside the image"), "{reason}")
            }
            other => panic!("{method:?}: pushed out gave {other:?}"),
        }
        let nan = Matrix3::from_element(f64::NAN);
        assert!(matches!(
            t.track(&img, Some(&nan)),
            Err(TrackError::Diverged { .. })
        ));
        assert!(t.set_homography(&nan).is_err());
        // After failures the tracker still tracks the reference itself.
        let m = t.track(&img, Some(&Matrix3::identity())).unwrap();
        assert!(m.homography.unwrap().iter().all(|v| v.is_finite()));
    }
}

#[test]
fn noise_leaves_the_estimate_accurate() {
    let (scene, p_ref, img) = reference(true);
    let truth = similarity(1.0, 1.01, 2.0, 1.0);
    let current = with_noise(&scene.render(&(truth * p_ref), 2), 0.02 * 255.0, 3);
    let mut t = tracker(Method::Esm, &scene, &p_ref, &img);
    let m = t.track(&current, None).unwrap();
    let err = corner_error(&m.homography.unwrap(), &truth, &scene.corners(&p_ref));
    assert!(err < 0.1, "corner error {err} px");
}

#[test]
fn bad_settings_and_inputs_are_typed_errors() {
    let (scene, p_ref, img) = reference(true);
    let bad = DirectConfig {
        max_rms_ratio: f64::NAN,
        ..DirectConfig::default()
    };
    match DirectTracker::new(Method::Esm, &img, &[], bad) {
        Err(DirectError::Config { key, .. }) => assert_eq!(key, "max_rms_ratio"),
        other => panic!("{other:?}"),
    }
    for (bad, name) in [
        (
            DirectConfig {
                coarse_max_pixels: 10,
                ..DirectConfig::default()
            },
            "coarse_max_pixels",
        ),
        (
            DirectConfig {
                selection_blur_px: -1.0,
                ..DirectConfig::default()
            },
            "selection_blur_px",
        ),
    ] {
        match bad.validate() {
            Err(e @ DirectError::Config { key, .. }) => {
                assert_eq!(key, name);
                assert!(e.to_string().contains(name), "{e}");
            }
            other => panic!("{name}: {other:?}"),
        }
    }
    let lensless = DirectTracker::through_lens(
        Method::Esm,
        &img,
        &[],
        DirectConfig::default(),
        crate::camera::Intrinsics::centered(800.0, 640, 480),
        crate::camera::Distortion::from([f64::NAN, 0.0, 0.0, 0.0]),
    );
    assert!(matches!(lensless, Err(DirectError::Lens(_))));
    let parsed: Result<DirectConfig, _> = toml::from_str("levels = 3\nunknown = 1");
    assert!(parsed.unwrap_err().to_string().contains("unknown"));
    let flat = Gray::filled(640, 480, 100.0);
    assert!(matches!(
        DirectTracker::new(Method::Esm, &flat, &[], DirectConfig::default()),
        Err(DirectError::Reference(TrackError::Reference { .. }))
    ));
    let two = [Point2::new(0.0, 0.0), Point2::new(5.0, 5.0)];
    assert!(DirectTracker::new(Method::Esm, &img, &two, DirectConfig::default()).is_err());
    let mut t = tracker(Method::Esm, &scene, &p_ref, &img);
    assert!(matches!(
        t.track(&Gray::filled(10, 10, 0.0), None),
        Err(TrackError::ImageSize { .. })
    ));
}
