//! Homography estimation and decomposition against ground truth: exact round trips, the
//! peers' trap geometries, degenerate inputs, a seeded noise study, and the weighted fit
//! against the unweighted one under unequal noise.

use homography_servo::camera::Intrinsics;
use homography_servo::geometry::{exp_so3, rotation_angle_between};
use homography_servo::homography::{
    decompose, estimate_projective, estimate_projective_weighted, measure, positive_depth,
    EstimateOptions, EuclideanHomography, HomographyError, NormalTracker, NormalTrackerConfig,
    RansacOptions,
};
use homography_servo::na::Matrix3;
use homography_servo::na::{Point2, Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A synthetic view pair of a plane: points in F*, the motion (R, x_f) and the pixels.
struct Scene {
    r: Rotation3<f64>,
    x_f: Vector3<f64>,
    n_star: Vector3<f64>,
    d_star: f64,
    m_bar_star: Vec<Vector3<f64>>,
    p_star: Vec<Point2<f64>>,
    p: Vec<Point2<f64>>,
    alphas: Vec<f64>,
}

fn cam() -> Intrinsics {
    Intrinsics::centered(800.0, 640, 480)
}

fn random_unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        let n = v.norm();
        if n > 0.2 && n <= 1.0 {
            return v / n;
        }
    }
}

/// A plane at depth `depth` in front of F*, tilted up to `tilt`, with a `grid`×`grid`
/// layout of side `side`, seen after a motion with rotation ≤ `max_rot` and translation
/// ≤ `max_t`. Returns None when a point leaves the image.
fn scene_with(
    rng: &mut ChaCha8Rng,
    grid: usize,
    side: f64,
    depth: f64,
    tilt: f64,
    r: Rotation3<f64>,
    x_f: Vector3<f64>,
) -> Option<Scene> {
    let c = cam();
    let tilt_axis = Vector3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), 0.0);
    let tilt_r = exp_so3(&(tilt_axis.normalize() * tilt));
    let centre = Vector3::new(0.0, 0.0, depth);
    let ex = tilt_r * Vector3::x();
    let ey = tilt_r * Vector3::y();
    let n_star = tilt_r * Vector3::z(); // points away from the camera: d* > 0
    let d_star = n_star.dot(&centre);
    let mut m_bar_star = Vec::new();
    for i in 0..grid {
        for j in 0..grid {
            let a = side * (i as f64 / (grid - 1) as f64 - 0.5);
            let b = side * (j as f64 / (grid - 1) as f64 - 0.5);
            m_bar_star.push(centre + ex * a + ey * b);
        }
    }
    let mut p_star = Vec::new();
    let mut p = Vec::new();
    let mut alphas = Vec::new();
    for m in &m_bar_star {
        let m_cur = x_f + r * m;
        let ps = c.project(&(*m).into())?;
        let pc = c.project(&m_cur.into())?;
        if !c.contains(&ps, 0.0) || !c.contains(&pc, 0.0) {
            return None;
        }
        p_star.push(ps);
        p.push(pc);
        alphas.push(m.z / m_cur.z);
    }
    Some(Scene {
        r,
        x_f,
        n_star,
        d_star,
        m_bar_star,
        p_star,
        p,
        alphas,
    })
}

fn random_scene(rng: &mut ChaCha8Rng, grid: usize, max_rot: f64, max_t: f64) -> Scene {
    loop {
        let r = exp_so3(&(random_unit(rng) * rng.gen_range(0.0..max_rot)));
        let x_f = random_unit(rng) * rng.gen_range(0.0..max_t);
        let tilt = rng.gen_range(0.0..40f64.to_radians());
        if let Some(s) = scene_with(rng, grid, 0.1, 0.5, tilt, r, x_f) {
            return s;
        }
    }
}

fn rot_err_deg(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    rotation_angle_between(a, b).to_degrees()
}

fn truth_solution_index(
    s: &Scene,
    sols: &[homography_servo::homography::HomographySolution],
) -> usize {
    let mut best = 0;
    let mut err = f64::INFINITY;
    for (i, sol) in sols.iter().enumerate() {
        let e =
            rot_err_deg(&sol.rotation, &s.r) + sol.normal.map_or(10.0, |n| (n - s.n_star).norm());
        if e < err {
            err = e;
            best = i;
        }
    }
    best
}

#[test]
fn exact_round_trip_over_random_poses() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let c = cam();
    let (mut worst_r, mut worst_t, mut worst_n, mut worst_a) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    for trial in 0..1200 {
        let grid = if trial % 2 == 0 { 2 } else { 4 };
        let s = random_scene(&mut rng, grid, 40f64.to_radians(), 0.2);
        let g = estimate_projective(&s.p_star, &s.p, &EstimateOptions::default()).unwrap();
        let eh = EuclideanHomography::from_projective(&g.g, &c, &s.p_star).unwrap();
        for (a, b) in eh.alphas.iter().zip(&s.alphas) {
            worst_a = worst_a.max((a - b).abs() / b);
        }
        let m_star: Vec<_> = s.p_star.iter().map(|p| c.normalized_of_pixel(p)).collect();
        let all = decompose(&eh).unwrap();
        assert_eq!(all.len(), 4);
        for sol in &all {
            let r = sol.rotation.matrix();
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            assert!((r.transpose() * r - homography_servo::na::Matrix3::identity()).norm() < 1e-12);
        }
        let feasible = positive_depth(&all, &m_star);
        assert!(
            !feasible.is_empty() && feasible.len() <= 2,
            "{}",
            feasible.len()
        );
        let sol = feasible[truth_solution_index(&s, &feasible)];
        worst_r = worst_r.max(rot_err_deg(&sol.rotation, &s.r));
        let t_true = s.x_f / s.d_star;
        worst_t = worst_t.max((sol.t_over_d - t_true).norm() / t_true.norm());
        worst_n = worst_n.max((sol.normal.unwrap() - s.n_star).norm());
        assert!((s.n_star.dot(&s.m_bar_star[0]) - s.d_star).abs() < 1e-12);
    }
    println!("worst: rot {worst_r:e} deg, t/d {worst_t:e}, n {worst_n:e}, alpha {worst_a:e}");
    assert!(worst_r < 1e-9, "rotation {worst_r}");
    assert!(worst_t < 1e-9, "x_f/d* {worst_t}");
    assert!(worst_n < 1e-9, "normal {worst_n}");
    assert!(worst_a < 1e-12, "alpha {worst_a}");
}

#[test]
fn pure_rotation_and_tiny_translations() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let c = cam();
    let r = exp_so3(&Vector3::new(0.05, -0.2, 0.1));
    // Exactly zero translation: R exact, t = 0, normal undetermined (not a guess).
    let s = scene_with(&mut rng, 2, 0.1, 0.5, 0.3, r, Vector3::zeros()).unwrap();
    let g = estimate_projective(&s.p_star, &s.p, &EstimateOptions::default()).unwrap();
    let eh = EuclideanHomography::from_projective(&g.g, &c, &s.p_star).unwrap();
    let sols = decompose(&eh).unwrap();
    assert!(sols.iter().all(|x| rot_err_deg(&x.rotation, &r) < 1e-9));
    assert!(sols.iter().all(|x| x.t_over_d.norm() < 1e-9));
    // Translations far below any scene-scale threshold still come out, with R exact.
    for t in [1e-3, 1e-5, 1e-7] {
        let x_f = Vector3::new(0.3, -0.5, 0.8).normalize() * t;
        let s = scene_with(&mut rng, 2, 0.1, 0.5, 0.3, r, x_f).unwrap();
        let g = estimate_projective(&s.p_star, &s.p, &EstimateOptions::default()).unwrap();
        let eh = EuclideanHomography::from_projective(&g.g, &c, &s.p_star).unwrap();
        let sols = decompose(&eh).unwrap();
        assert!(sols
            .iter()
            .all(|x| x.t_over_d.iter().all(|v| v.is_finite())));
        // The true branch keeps R exact; the false branch differs from it by O(t).
        let best_r = sols
            .iter()
            .map(|x| rot_err_deg(&x.rotation, &r))
            .fold(f64::INFINITY, f64::min);
        assert!(best_r < 1e-7, "t = {t}: rotation error {best_r} deg");
        let best = sols
            .iter()
            .map(|x| (x.t_over_d - x_f / s.d_star).norm() / (t / s.d_star))
            .fold(f64::INFINITY, f64::min);
        assert!(
            best < 1e-3 * (1e-3 / t).max(1.0),
            "t = {t}: relative t error {best}"
        );
    }
}

#[test]
fn translation_parallel_to_the_normal() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let c = cam();
    for tilt in [0.0, 0.2] {
        for k in [-0.1, 0.05, 0.15] {
            // Pure motion along the normal, with and without rotation.
            for rot in [Vector3::zeros(), Vector3::new(0.0, 0.0, 0.3)] {
                let r = exp_so3(&rot);
                let mut same = rng.clone(); // same plane for both calls
                let s0 = scene_with(&mut rng, 2, 0.1, 0.5, tilt, r, Vector3::zeros()).unwrap();
                // x_f ∥ R n*: the camera moves along the plane normal.
                let x_f = (r * s0.n_star) * k;
                let s = scene_with(&mut same, 2, 0.1, 0.5, tilt, r, x_f);
                let Some(s) = s else { continue };
                let g = estimate_projective(&s.p_star, &s.p, &EstimateOptions::default()).unwrap();
                let eh = EuclideanHomography::from_projective(&g.g, &c, &s.p_star).unwrap();
                let sols = decompose(&eh).unwrap();
                for x in &sols {
                    assert!(x.rotation.matrix().iter().all(|v| v.is_finite()));
                    assert!(x.t_over_d.iter().all(|v| v.is_finite()));
                }
                let m_star: Vec<_> = s.p_star.iter().map(|p| c.normalized_of_pixel(p)).collect();
                let f = positive_depth(&sols, &m_star);
                let i = truth_solution_index(&s, &f);
                assert!(rot_err_deg(&f[i].rotation, &s.r) < 1e-7);
                assert!((f[i].normal.unwrap() - s.n_star).norm() < 1e-6);
                assert!((f[i].t_over_d - s.x_f / s.d_star).norm() < 1e-6);
            }
        }
    }
}

#[test]
fn degenerate_inputs_give_their_errors() {
    let sq = [
        Point2::new(100.0, 100.0),
        Point2::new(300.0, 100.0),
        Point2::new(300.0, 300.0),
        Point2::new(100.0, 300.0),
    ];
    let o = EstimateOptions::default();
    assert_eq!(
        estimate_projective(&sq[..3], &sq[..3], &o).unwrap_err(),
        HomographyError::TooFewPoints(3)
    );
    assert!(matches!(
        estimate_projective(&sq, &sq[..3], &o).unwrap_err(),
        HomographyError::LengthMismatch { .. }
    ));
    let mut nan = sq;
    nan[2].x = f64::NAN;
    assert_eq!(
        estimate_projective(&sq, &nan, &o).unwrap_err(),
        HomographyError::NonFinite {
            image: "current",
            index: 2
        }
    );
    let mut rep = sq;
    rep[3] = rep[1];
    assert!(matches!(
        estimate_projective(&rep, &sq, &o).unwrap_err(),
        HomographyError::RepeatedPoints {
            image: "reference",
            i: 1,
            j: 3
        }
    ));
    let line: Vec<_> = (0..6)
        .map(|i| Point2::new(10.0 * i as f64, 5.0 * i as f64))
        .collect();
    assert!(matches!(
        estimate_projective(&line, &line, &o).unwrap_err(),
        HomographyError::Collinear { .. }
    ));
    let mut tri = sq;
    tri[3] = Point2::new(200.0, 100.0); // on the line through 0 and 1
    let e = estimate_projective(&tri, &sq, &o).unwrap_err();
    assert!(matches!(e, HomographyError::Collinear { .. }), "{e}");
    assert!(e.to_string().contains("reference"));
    // Singular / bad intrinsics and a singular homography.
    let mut bad = cam();
    bad.fy = 0.0;
    assert!(matches!(
        EuclideanHomography::from_projective(&homography_servo::na::Matrix3::identity(), &bad, &sq),
        Err(HomographyError::InvalidIntrinsics(_))
    ));
    let mut sing = homography_servo::na::Matrix3::identity();
    sing[(2, 2)] = 0.0;
    sing[(2, 0)] = 0.0;
    assert!(matches!(
        EuclideanHomography::from_projective(&sing, &cam(), &sq),
        Err(HomographyError::Degenerate(_))
    ));
    let nan_h = homography_servo::na::Matrix3::from_element(f64::NAN);
    assert!(EuclideanHomography::from_projective(&nan_h, &cam(), &sq).is_err());
}

#[test]
fn ransac_rejects_outliers_deterministically() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let s = random_scene(&mut rng, 4, 0.5, 0.1);
    let mut p = s.p.clone();
    p[3].x += 40.0;
    p[10].y -= 25.0;
    let o = EstimateOptions {
        ransac: Some(RansacOptions::default()),
        ..Default::default()
    };
    let a = estimate_projective(&s.p_star, &p, &o).unwrap();
    let b = estimate_projective(&s.p_star, &p, &o).unwrap();
    assert_eq!(a, b, "same seed, same result");
    assert!(!a.inliers[3] && !a.inliers[10]);
    assert_eq!(a.inliers.iter().filter(|x| **x).count(), 14);
    assert!(a.rms_transfer_px < 1e-8);
    // Without RANSAC the fit is visibly off.
    let plain = estimate_projective(&s.p_star, &p, &EstimateOptions::default()).unwrap();
    assert!(plain.rms_transfer_px > 1.0);
}

#[test]
fn normal_tracker_follows_the_consistent_branch() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let c = cam();
    let mut wrong_with_bad_prior = 0;
    let trials = 100;
    for _ in 0..trials {
        // A sequence of views of one plane from one reference; prior 35° off the truth.
        let first = random_scene(&mut rng, 2, 0.6, 0.15);
        let n_true = first.n_star;
        let axis = n_true.cross(&random_unit(&mut rng)).normalize();
        let prior = exp_so3(&(axis * 35f64.to_radians())) * n_true;
        let mut tr = NormalTracker::new(NormalTrackerConfig {
            prior,
            ..Default::default()
        });
        let mut last_ok = false;
        let mut accepted = 0;
        for _ in 0..8 {
            let r = exp_so3(&(random_unit(&mut rng) * rng.gen_range(0.0..0.6)));
            let x_f = random_unit(&mut rng) * rng.gen_range(0.03..0.15);
            // Same plane: rebuild from the first scene's points.
            let (mut ps, mut pc) = (Vec::new(), Vec::new());
            let mut ok = true;
            for m in &first.m_bar_star {
                match (c.project(&(*m).into()), c.project(&(x_f + r * m).into())) {
                    (Some(a), Some(b)) if c.contains(&b, 0.0) => {
                        ps.push(a);
                        pc.push(b);
                    }
                    _ => ok = false,
                }
            }
            if !ok {
                continue;
            }
            let meas = measure(&ps, &pc, &c, &EstimateOptions::default(), &mut tr).unwrap();
            accepted += 1;
            last_ok = (meas.solution.normal.unwrap() - n_true).norm() < 1e-6;
        }
        if accepted >= 2 && !last_ok {
            wrong_with_bad_prior += 1;
        }
    }
    println!("normal tracker: {wrong_with_bad_prior}/{trials} wrong with a 35° prior");
    assert!(wrong_with_bad_prior <= 5, "{wrong_with_bad_prior} wrong");
}

fn percentile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// The noise study of the homography core: N = 4 and 16, σ = 0.1, 0.5, 1 px on both images, rotations
/// up to 40°, translations up to 0.2 m at 0.5 m depth. Prints the table; asserts loose
/// sanity bounds so a broken estimator fails.
#[test]
fn seeded_noise_study() {
    let c = cam();
    println!(
        "| N | σ px | rot med/p95 (deg) | x_f/d* rel med/p95 | normal med/p95 (deg) | α₁ rel med/p95 | wrong branch (prior only) | wrong branch (after 3 views) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for grid in [2usize, 4] {
        for sigma in [0.1, 0.5, 1.0] {
            let mut rng =
                ChaCha8Rng::seed_from_u64(1000 + grid as u64 * 10 + (sigma * 10.0) as u64);
            let noise = Normal::new(0.0, sigma).unwrap();
            let (mut er, mut et, mut en, mut ea) = (vec![], vec![], vec![], vec![]);
            let mut wrong = 0;
            let mut wrong_seq = 0;
            let trials = 1000;
            for _ in 0..trials {
                let s = random_scene(&mut rng, grid, 40f64.to_radians(), 0.2);
                let jitter = |p: &Point2<f64>, rng: &mut ChaCha8Rng| {
                    Point2::new(p.x + noise.sample(rng), p.y + noise.sample(rng))
                };
                let ps: Vec<_> = s.p_star.iter().map(|p| jitter(p, &mut rng)).collect();
                let pc: Vec<_> = s.p.iter().map(|p| jitter(p, &mut rng)).collect();
                // Tracker: a prior 20° off the truth plus one earlier view of the same plane.
                let axis = s.n_star.cross(&random_unit(&mut rng)).normalize();
                let mut tr = NormalTracker::new(NormalTrackerConfig {
                    prior: exp_so3(&(axis * 20f64.to_radians())) * s.n_star,
                    ..Default::default()
                });
                let Ok(m) = measure(&ps, &pc, &c, &EstimateOptions::default(), &mut tr) else {
                    wrong += 1;
                    continue;
                };
                let sol = m.solution;
                let n = sol.normal.unwrap_or(Vector3::z());
                let truth_i = truth_solution_index(&s, &m.feasible);
                if m.feasible[truth_i] != sol {
                    wrong += 1;
                }
                // The same prior, after three earlier (noisy) views of the same plane from
                // the same reference: the tracker's consistency test at work.
                let mut tr_seq = NormalTracker::new(NormalTrackerConfig {
                    prior: exp_so3(&(axis * 20f64.to_radians())) * s.n_star,
                    ..Default::default()
                });
                let mut views = 0;
                while views < 3 {
                    let r =
                        exp_so3(&(random_unit(&mut rng) * rng.gen_range(0.0..40f64.to_radians())));
                    let x_f = random_unit(&mut rng) * rng.gen_range(0.02..0.2);
                    let px: Option<Vec<_>> = s
                        .m_bar_star
                        .iter()
                        .map(|m| {
                            c.project(&(x_f + r * m).into())
                                .filter(|p| c.contains(p, 0.0))
                        })
                        .collect();
                    let Some(px) = px else { continue };
                    let px: Vec<_> = px.iter().map(|p| jitter(p, &mut rng)).collect();
                    let _ = measure(&ps, &px, &c, &EstimateOptions::default(), &mut tr_seq);
                    views += 1;
                }
                match measure(&ps, &pc, &c, &EstimateOptions::default(), &mut tr_seq) {
                    Ok(ms)
                        if ms.feasible[truth_solution_index(&s, &ms.feasible)] == ms.solution => {}
                    _ => wrong_seq += 1,
                }
                let best = m.feasible[truth_i];
                er.push(rot_err_deg(&best.rotation, &s.r));
                let t_true = s.x_f / s.d_star;
                et.push((best.t_over_d - t_true).norm() / t_true.norm().max(1e-9));
                en.push(best.normal.unwrap_or(n).angle(&s.n_star).to_degrees());
                ea.push((m.euclidean.alphas[0] - s.alphas[0]).abs() / s.alphas[0]);
            }
            let row = |v: &mut Vec<f64>| {
                format!("{:.3e} / {:.3e}", percentile(v, 0.5), percentile(v, 0.95))
            };
            println!(
                "| {} | {sigma} | {} | {} | {} | {} | {:.1} % | {:.1} % |",
                grid * grid,
                row(&mut er),
                row(&mut et),
                row(&mut en),
                row(&mut ea),
                100.0 * wrong as f64 / trials as f64,
                100.0 * wrong_seq as f64 / trials as f64
            );
            if sigma <= 0.1 {
                // With normals good to a few degrees, consistency across views decides.
                assert!(2 * wrong_seq < wrong, "{wrong_seq} vs {wrong}");
            }
            // Sanity: errors scale with noise and stay far below failure levels.
            assert!(percentile(&mut er, 0.5) < 8.0 * sigma, "rotation median");
            assert!(percentile(&mut ea, 0.5) < 0.05 * sigma, "alpha median");
        }
    }
}

/// The worst of four image corners moved by `g` against `truth`, pixels.
fn corner_transfer(g: &Matrix3<f64>, truth: &Matrix3<f64>) -> f64 {
    let map = |h: &Matrix3<f64>, x: f64, y: f64| {
        let v = h * Vector3::new(x, y, 1.0);
        Point2::new(v.x / v.z, v.y / v.z)
    };
    [(0.0, 0.0), (639.0, 0.0), (639.0, 479.0), (0.0, 479.0)]
        .iter()
        .map(|&(x, y)| (map(g, x, y) - map(truth, x, y)).norm())
        .fold(0.0, f64::max)
}

/// Correspondences with the true G and the weights of the maximum-likelihood fit.
struct Draw {
    truth: Matrix3<f64>,
    reference: Vec<Point2<f64>>,
    current: Vec<Point2<f64>>,
    weights: Vec<f64>,
}

/// 150 correspondences of a plane, each with its own pixel noise σ_i between 0.02 and 0.6 px
/// (seeded), and the weights 1/σ_i² of the maximum-likelihood fit.
fn unequal_noise(rng: &mut ChaCha8Rng) -> Draw {
    let truth = Matrix3::new(0.93, 0.06, 21.0, -0.04, 1.05, -13.0, 6e-5, -9e-5, 1.0);
    let (mut reference, mut current, mut weights) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..150 {
        let p = Point2::new(rng.gen_range(20.0..620.0), rng.gen_range(20.0..460.0));
        let v = truth * Vector3::new(p.x, p.y, 1.0);
        let sigma: f64 = 0.02 * 30f64.powf(rng.gen::<f64>());
        let n = Normal::new(0.0, sigma).unwrap();
        current.push(Point2::new(
            v.x / v.z + n.sample(rng),
            v.y / v.z + n.sample(rng),
        ));
        reference.push(p);
        weights.push(1.0 / (sigma * sigma));
    }
    Draw {
        truth,
        reference,
        current,
        weights,
    }
}

/// Weights 1/σ² under unequal noise put G nearer the truth than the unweighted fit, over
/// 20 seeded draws (the median corner error at least halved); equal weights change nothing.
#[test]
fn weighting_by_inverse_variance_beats_the_unweighted_fit_under_unequal_noise() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    let opts = EstimateOptions::default();
    let (mut plain, mut weighted) = (Vec::new(), Vec::new());
    for _ in 0..20 {
        let Draw {
            truth,
            reference,
            current,
            weights,
        } = unequal_noise(&mut rng);
        let g0 = estimate_projective(&reference, &current, &opts).unwrap().g;
        let g1 = estimate_projective_weighted(&reference, &current, &weights, &opts)
            .unwrap()
            .g;
        let same = vec![2.5; weights.len()];
        let g2 = estimate_projective_weighted(&reference, &current, &same, &opts)
            .unwrap()
            .g;
        assert!(
            corner_transfer(&g2, &g0) < 1e-6,
            "{}",
            corner_transfer(&g2, &g0)
        );
        plain.push(corner_transfer(&g0, &truth));
        weighted.push(corner_transfer(&g1, &truth));
    }
    let (p, w) = (percentile(&mut plain, 0.5), percentile(&mut weighted, 0.5));
    println!("median corner error: unweighted {p:.4} px, weighted {w:.4} px");
    assert!(w < 0.5 * p, "weighted {w} px against unweighted {p} px");
}

/// Weights that are missing, zero, negative or not finite are refused, never used.
#[test]
fn bad_weights_are_refused() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let Draw {
        reference,
        current,
        weights,
        ..
    } = unequal_noise(&mut rng);
    let opts = EstimateOptions::default();
    let mut bad = vec![weights[..10].to_vec()];
    for v in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let mut w = weights.clone();
        w[7] = v;
        bad.push(w);
    }
    for w in bad {
        let e = estimate_projective_weighted(&reference, &current, &w, &opts).unwrap_err();
        assert!(matches!(e, HomographyError::Degenerate(_)), "{e}");
        assert!(e.to_string().contains("weights"), "{e}");
    }
}
