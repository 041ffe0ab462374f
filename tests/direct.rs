//! Direct trackers (ESM and inverse compositional) on a 100-frame synthetic approach to the
//! reference view: 640 × 480, f = 800 px, a 0.3 m procedural picture seen at 0.5 m in the
//! reference, the sequence starting 0.15 m farther back and turned 25° about an in-plane
//! axis through the picture's centre. Error: the worst of the picture's 4 corners mapped by
//! the estimated G against the true G, pixels of the current image; median over frames.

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
