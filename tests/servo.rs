//! The paper's controller and concurrent-learning depth identification on the ideal
//! free-flying camera bed, with the full homography front end in the loop.
//! Thresholds are floors; every test prints what it reaches.

use homography_servo::control::{EstimatorConfig, EstimatorForm, Gains};
use homography_servo::na::{Isometry3, Translation3, UnitQuaternion, Vector3};
use homography_servo::outcome::StopReason;
use homography_servo::report::TelemetryRow;
use homography_servo::sim::{run_free_flying, DesiredMotion, FreeFlyingConfig, RunOutcome};

fn depth_error(run: &RunOutcome, f: &TelemetryRow) -> f64 {
    (f.z_hat - run.depth_true).abs() / run.depth_true
}

/// First time after which the relative depth error stays below `tol`.
fn time_depth_within(run: &RunOutcome, tol: f64) -> Option<f64> {
    let mut t = None;
    for f in &run.rows {
        if depth_error(run, f) < tol {
            t.get_or_insert(f.t);
        } else {
            t = None;
        }
    }
    t
}

fn summary(name: &str, run: &RunOutcome) {
    let l = run.last().unwrap();
    println!(
        "{name}: final {:.3e} mm, {:.3e} deg, ẑ/z = {:.5}, depth within 1 % from {:?} s, T = {:?}, reconstruction max {:.3e} mm, stop {:?}",
        l.translation_error_mm,
        l.rotation_error_deg,
        l.z_hat / run.depth_true,
        time_depth_within(run, 0.01),
        run.excitation_time,
        run.reconstruction_max_m.unwrap_or(f64::NAN) * 1e3,
        run.stop.message
    );
}

#[test]
fn regulation_identifies_depth_and_reconstructs() {
    let cfg = FreeFlyingConfig::reference_setup();
    let run = run_free_flying(&cfg).unwrap();
    summary("regulation γ2=1", &run);
    assert_eq!(run.stop.reason, StopReason::DurationElapsed);
    let l = run.last().unwrap();
    assert!((l.t - 10.0).abs() < 1e-9);
    assert!(
        (l.translation_error_mm * 1e-3) < 1e-5,
        "{} m",
        (l.translation_error_mm * 1e-3)
    );
    assert!(l.rotation_error_deg < 1e-3);
    let t1 = time_depth_within(&run, 0.01).expect("depth never within 1 %");
    assert!(t1 < 3.0, "depth within 1 % only from {t1} s");
    let worst = run.reconstruction_max_m.expect("reconstruction at the end");
    assert!(worst < 1e-4, "reconstruction error {worst} m");
    assert!(run.excitation_time.unwrap() < 0.1);
}

#[test]
fn gradient_only_converges_in_pose_but_not_in_depth() {
    let mut cfg = FreeFlyingConfig::reference_setup();
    cfg.servo.estimator.gamma2 = 0.0;
    let run = run_free_flying(&cfg).unwrap();
    summary("regulation γ2=0", &run);
    let l = run.last().unwrap();
    assert!((l.translation_error_mm * 1e-3) < 1e-5 && l.rotation_error_deg < 1e-3);
    let e = depth_error(&run, l);
    assert!(e > 0.2, "gradient-only depth error only {e}");
    // And the concurrent-learning run, same set-up, identifies it (both sides asserted).
    let cl = run_free_flying(&FreeFlyingConfig::reference_setup()).unwrap();
    assert!(depth_error(&cl, cl.last().unwrap()) < 0.01);
}

fn tracking_setup() -> FreeFlyingConfig {
    let mut cfg = FreeFlyingConfig::reference_setup();
    cfg.desired = DesiredMotion::Circle {
        centre: Isometry3::identity(),
        radius_m: 0.05,
        frequency_hz: 0.1,
        yaw_amplitude_rad: 0.3,
    };
    cfg
}

fn max_error_last(run: &RunOutcome, seconds: f64) -> f64 {
    let t_end = run.last().unwrap().t;
    run.rows
        .iter()
        .filter(|f| f.t >= t_end - seconds)
        .map(|f| f.translation_error_mm * 1e-3)
        .fold(0.0, f64::max)
}

#[test]
fn tracking_from_desired_images() {
    let run = run_free_flying(&tracking_setup()).unwrap();
    summary("tracking γ2=1", &run);
    let e = max_error_last(&run, 2.0);
    println!(
        "tracking γ2=1: max error over the last 2 s {:.4} mm",
        e * 1e3
    );
    assert!(e < 1e-4, "{e}");
    let mut g0 = tracking_setup();
    g0.servo.estimator.gamma2 = 0.0;
    let run0 = run_free_flying(&g0).unwrap();
    let e0 = max_error_last(&run0, 2.0);
    println!(
        "tracking γ2=0: max error over the last 2 s {:.4} mm",
        e0 * 1e3
    );
    assert!(e0 > 1e-3, "{e0}");
}

/// Theorem 2: after T, ‖η‖ decays exponentially; fitted rate ≥ half of
/// min(λ_min(K_ω), λ_min(K_v), γ_2 λ_z).
#[test]
fn exponential_convergence_rate() {
    let cfg = FreeFlyingConfig::reference_setup();
    let run = run_free_flying(&cfg).unwrap();
    let t0 = run.excitation_time.unwrap();
    let lambda_z = run.last().unwrap().lambda_z;
    let bound = 0.5
        * cfg
            .servo
            .gains
            .k_omega
            .iter()
            .chain(&cfg.servo.gains.k_v)
            .fold(f64::INFINITY, |a, &b| a.min(b))
            .min(cfg.servo.estimator.gamma2 * lambda_z);
    // Least-squares slope of log‖η‖ over [T + 0.5, 6] s (before rounding floors).
    let pts: Vec<(f64, f64)> = run
        .rows
        .iter()
        .filter(|f| f.t >= t0 + 0.5 && f.t <= 6.0)
        .map(|f| {
            let z = f.z_hat - run.depth_true;
            let sq = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>();
            let eta = (sq(&f.e_omega) + sq(&f.e_v) + z * z).sqrt();
            (f.t, eta.ln())
        })
        .collect();
    let n = pts.len() as f64;
    let (mx, my) = pts
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0 / n, a.1 + p.1 / n));
    let slope = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
        / pts.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    println!(
        "fitted decay rate {:.3} /s, bound {bound:.3} /s, T = {t0} s",
        -slope
    );
    assert!(-slope >= bound, "rate {} < {bound}", -slope);
}

/// With Θ_d = 0, K_ω = 1, 30 Hz and exponential-map integration, a 35° rotation error
/// falls below 0.1° after exactly 173 steps: (1 − KΔt)^k.
#[test]
fn rotation_decay_is_exactly_geometric() {
    let mut cfg = FreeFlyingConfig::reference_setup();
    cfg.camera_rate_hz = 30.0;
    cfg.duration_s = 7.0;
    cfg.reference_pose = Some(Isometry3::identity()); // reference at the desired pose
                                                      // The camera starts at the goal position and moves ~10 mm while it turns: no growth
                                                      // limit for this check of the rotation law alone.
    cfg.stop.max_error_growth = f64::INFINITY;
    cfg.initial_pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.0),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.0, 1.0) * 35f64.to_radians()),
    );
    let run = run_free_flying(&cfg).unwrap();
    assert_eq!(
        run.stop.reason,
        StopReason::DurationElapsed,
        "{}",
        run.stop.message
    );
    let k = run
        .rows
        .iter()
        .position(|f| f.rotation_error_deg < 0.1)
        .unwrap();
    println!("rotation below 0.1° after {k} steps");
    assert_eq!(k, 173);
    let predicted = 35.0 * (1.0 - 1.0 / 30.0f64).powi(100);
    assert!((run.rows[100].rotation_error_deg - predicted).abs() < 1e-9);
}

/// The reference set-up at 30 Hz with the estimator's `form` over `window_frames`.
fn thirty_hz(noise: f64, (form, window_frames): (EstimatorForm, u32)) -> FreeFlyingConfig {
    let mut cfg = FreeFlyingConfig::reference_setup();
    cfg.camera_rate_hz = 30.0;
    cfg.pixel_noise_px = noise;
    cfg.servo.estimator = EstimatorConfig {
        form,
        window_frames,
        gamma2: match form {
            EstimatorForm::Integral => (30.0 / window_frames as f64).powi(2),
            EstimatorForm::SavitzkyGolay => 1.0,
        },
        ..cfg.servo.estimator
    };
    cfg.servo.gains = Gains::default();
    cfg
}

#[test]
fn thirty_hz_camera_identifies_depth() {
    for (noise, tol) in [(0.0, 0.02), (0.5, 0.05)] {
        for form in [
            (EstimatorForm::Integral, 10),
            // Half window 4.
            (EstimatorForm::SavitzkyGolay, 9),
        ] {
            let run = run_free_flying(&thirty_hz(noise, form)).unwrap();
            let l = run.last().unwrap();
            let e = depth_error(&run, l);
            println!(
                "30 Hz σ = {noise} px {form:?}: ẑ/z = {:.5} (error {:.3} %), pose {:.3} mm {:.4}°",
                l.z_hat / run.depth_true,
                100.0 * e,
                l.translation_error_mm,
                l.rotation_error_deg
            );
            assert!(e < tol, "σ = {noise}, {form:?}: depth error {e}");
        }
    }
}

#[test]
fn runs_are_deterministic_and_latency_is_tolerated() {
    let mut cfg = thirty_hz(0.5, (EstimatorForm::Integral, 10));
    cfg.latency_frames = 1;
    let a = run_free_flying(&cfg).unwrap();
    let b = run_free_flying(&cfg).unwrap();
    assert_eq!(
        format!("{:?}", a.rows),
        format!("{:?}", b.rows),
        "same scenario and seed, same log"
    );
    cfg.seed += 1;
    let c = run_free_flying(&cfg).unwrap();
    assert_ne!(
        format!("{:?}", a.rows),
        format!("{:?}", c.rows),
        "another seed, other noise"
    );
    // Noise-free with one frame of latency: still converges.
    let mut clean = thirty_hz(0.0, (EstimatorForm::Integral, 10));
    clean.latency_frames = 1;
    let run = run_free_flying(&clean).unwrap();
    let l = run.last().unwrap();
    println!(
        "30 Hz, 1 frame latency: {:.4} mm, {:.5}°, ẑ/z = {:.4}",
        l.translation_error_mm,
        l.rotation_error_deg,
        l.z_hat / run.depth_true
    );
    assert!(
        (l.translation_error_mm * 1e-3) < 1e-4 && (l.z_hat / run.depth_true - 1.0).abs() < 0.02
    );
}

#[test]
fn target_out_of_view_is_a_clear_error() {
    let mut cfg = FreeFlyingConfig::reference_setup();
    cfg.initial_pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.0),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 1.2, 0.0)),
    );
    let e = run_free_flying(&cfg).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("does not see the whole target"), "{msg}");
    assert!(msg.contains("feature 0 is out of view"), "{msg}");
}
