//! Homography estimation, Euclidean normalisation, decomposition and normal tracking.
//!
//! Data flow (conventions in docs/conventions.md, "Homography"):
//! 1. [`estimate_projective`]: the projective homography G with `p_i ∝ G p_i*` from N ≥ 4
//!    pixel correspondences — Hartley normalisation, an exact minimal solution for N = 4 or
//!    a linear DLT for N > 4, then Levenberg–Marquardt on the symmetric transfer error;
//!    optionally inside a seeded RANSAC.
//! 2. [`EuclideanHomography::from_projective`]: `H ∝ A⁻¹ G A`, scaled so its middle singular
//!    value is 1 and signed so every point has positive depth; depth ratios `α_i`.
//! 3. [`decompose`]: every algebraic solution `(R, x_f/d*, n*)` of `H = R + (x_f/d*) n*ᵀ`,
//!    [`positive_depth`] filtering, and a [`NormalTracker`] that picks among the feasible
//!    solutions the normal that stays consistent across homographies to the same reference.
//!
//! Pure math: no I/O, no global state; every failure is a [`HomographyError`].

use std::collections::VecDeque;

use crate::camera::Intrinsics;
use crate::geometry::{nearest_rotation, skew};
use crate::na::{Matrix3, Point2, Rotation3, SMatrix, SVector, Vector3};
use rand::seq::index::sample;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Errors of homography estimation and decomposition.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HomographyError {
    /// Fewer than four correspondences.
    #[error("a homography needs at least 4 correspondences, got {0}")]
    TooFewPoints(usize),
    /// The two point lists differ in length.
    #[error("the reference image has {reference} points but the current image has {current}")]
    LengthMismatch {
        /// Number of reference points.
        reference: usize,
        /// Number of current points.
        current: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error("non-finite coordinate in {image} point {index}")]
    NonFinite {
        /// "reference" or "current".
        image: &'static str,
        /// Index of the point.
        index: usize,
    },
    /// Two points of one image coincide.
    #[error("points {i} and {j} of the {image} image coincide")]
    RepeatedPoints {
        /// "reference" or "current".
        image: &'static str,
        /// First index.
        i: usize,
        /// Second index.
        j: usize,
    },
    /// The points (or three of a minimal set of four) lie on one line.
    #[error("the {image} points are collinear ({detail})")]
    Collinear {
        /// "reference" or "current".
        image: &'static str,
        /// Which points.
        detail: String,
    },
    /// The intrinsic matrix is not usable.
    #[error(transparent)]
    InvalidIntrinsics(#[from] crate::camera::CameraError),
    /// The homography is singular or inconsistent with the points.
    #[error("degenerate homography: {0}")]
    Degenerate(String),
    /// No decomposition puts every visible point in front of the reference camera.
    #[error("no decomposition puts every point in front of the reference camera")]
    NoPositiveDepthSolution,
    /// RANSAC found no consensus.
    #[error("RANSAC found only {inliers} inliers of {total} (need 4)")]
    RansacFailed {
        /// Inliers of the best model.
        inliers: usize,
        /// Number of correspondences.
        total: usize,
    },
}

/// Seeded RANSAC settings (deterministic for a given seed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacOptions {
    /// Inlier threshold on the forward transfer error, in pixels.
    pub threshold_px: f64,
    /// Maximum number of minimal samples.
    pub max_iterations: usize,
    /// Desired probability of drawing one outlier-free sample (adaptive stop).
    pub confidence: f64,
    /// Seed of the sampler.
    pub seed: u64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        Self {
            threshold_px: 2.0,
            max_iterations: 500,
            confidence: 0.999,
            seed: 0,
        }
    }
}

/// Options of [`estimate_projective`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimateOptions {
    /// Refine with Levenberg–Marquardt on the symmetric transfer error when N > 4.
    pub refine: bool,
    /// Maximum LM iterations.
    pub max_iterations: usize,
    /// Optional outlier rejection.
    pub ransac: Option<RansacOptions>,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        Self {
            refine: true,
            max_iterations: 10,
            ransac: None,
        }
    }
}

/// A projective homography `G` with `p_i ∝ G p_i*` (reference → current pixels).
#[derive(Debug, Clone, PartialEq)]
pub struct ProjectiveHomography {
    /// G, scaled to unit Frobenius norm.
    pub g: Matrix3<f64>,
    /// Which correspondences were used (all `true` without RANSAC).
    pub inliers: Vec<bool>,
    /// RMS of the symmetric transfer error over the inliers, in pixels.
    pub rms_transfer_px: f64,
}

type Mat9 = SMatrix<f64, 9, 9>;
type Vec9 = SVector<f64, 9>;
type Mat8 = SMatrix<f64, 8, 8>;
type Vec8 = SVector<f64, 8>;

/// Validate the correspondence lists: length, finiteness, repeated and collinear points.
fn check_points(reference: &[Point2<f64>], current: &[Point2<f64>]) -> Result<(), HomographyError> {
    if reference.len() != current.len() {
        return Err(HomographyError::LengthMismatch {
            reference: reference.len(),
            current: current.len(),
        });
    }
    if reference.len() < 4 {
        return Err(HomographyError::TooFewPoints(reference.len()));
    }
    for (image, pts) in [("reference", reference), ("current", current)] {
        if let Some(index) = pts
            .iter()
            .position(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(HomographyError::NonFinite { image, index });
        }
        let (c, scatter) = scatter_of(pts);
        let spread = pts
            .iter()
            .map(|p| (p - c).norm_squared())
            .fold(0.0, f64::max)
            .sqrt();
        let tol2 = (1e-9 * spread.max(1e-300)).powi(2);
        for i in 0..pts.len() {
            for j in i + 1..pts.len() {
                if (pts[i] - pts[j]).norm_squared() <= tol2 {
                    return Err(HomographyError::RepeatedPoints { image, i, j });
                }
            }
        }
        // All points on one line: the scatter matrix has rank 1.
        let eig = scatter.symmetric_eigenvalues();
        let (lo, hi) = (eig.min(), eig.max());
        if !(lo > 1e-14 * hi) {
            return Err(HomographyError::Collinear {
                image,
                detail: "all points on one line".into(),
            });
        }
        if pts.len() == 4 {
            for skip in 0..4 {
                let tri: Vec<_> = (0..4).filter(|&k| k != skip).collect();
                let (a, b, d) = (pts[tri[0]], pts[tri[1]], pts[tri[2]]);
                let area = ((b - a).perp(&(d - a))).abs();
                if area <= 1e-10 * spread * spread {
                    return Err(HomographyError::Collinear {
                        image,
                        detail: format!("points {}, {} and {}", tri[0], tri[1], tri[2]),
                    });
                }
            }
        }
    }
    Ok(())
}

fn scatter_of(pts: &[Point2<f64>]) -> (Point2<f64>, crate::na::Matrix2<f64>) {
    let n = pts.len() as f64;
    let c = pts
        .iter()
        .fold(Vector3::zeros(), |acc, p| acc + Vector3::new(p.x, p.y, 0.0))
        / n;
    let c = Point2::new(c.x, c.y);
    let mut s = crate::na::Matrix2::zeros();
    for p in pts {
        let d = p - c;
        s += d * d.transpose();
    }
    (c, s / n)
}

/// Hartley normalisation: centroid to the origin, mean distance √2. Returns T and the scale.
fn hartley(pts: &[Point2<f64>]) -> (Matrix3<f64>, f64) {
    let (c, _) = scatter_of(pts);
    let mean = pts.iter().map(|p| (p - c).norm()).sum::<f64>() / pts.len() as f64;
    let s = std::f64::consts::SQRT_2 / mean;
    (
        Matrix3::new(s, 0.0, -s * c.x, 0.0, s, -s * c.y, 0.0, 0.0, 1.0),
        s,
    )
}

fn apply(t: &Matrix3<f64>, p: &Point2<f64>) -> Vector3<f64> {
    t * Vector3::new(p.x, p.y, 1.0)
}

/// The map sending the canonical projective basis (e1, e2, e3, (1,1,1)) to four points.
fn basis_map(q: &[Vector3<f64>]) -> Option<Matrix3<f64>> {
    let m = Matrix3::from_columns(&[q[0], q[1], q[2]]);
    let lambda = m.lu().solve(&q[3])?;
    if lambda.iter().any(|l| !(l.abs() > 1e-12)) {
        return None;
    }
    Some(m * Matrix3::from_diagonal(&lambda))
}

/// Exact homography through four normalised correspondences.
fn minimal_solution(q_ref: &[Vector3<f64>], q_cur: &[Vector3<f64>]) -> Option<Matrix3<f64>> {
    let b_ref = basis_map(q_ref)?;
    let b_cur = basis_map(q_cur)?;
    let g = b_cur * b_ref.try_inverse()?;
    let n = g.norm();
    (n.is_finite() && n > 0.0).then(|| g / n)
}

/// Linear DLT on normalised points with ĝ₃₃ = 1 (8 × 8 normal equations), falling back to
/// the homogeneous null vector of the 9 × 9 normal matrix when ĝ₃₃ ≈ 0.
fn linear_dlt(q_ref: &[Vector3<f64>], q_cur: &[Vector3<f64>]) -> Option<Matrix3<f64>> {
    let mut ata = Mat8::zeros();
    let mut atb = Vec8::zeros();
    let mut full = Mat9::zeros();
    for (a, b) in q_ref.iter().zip(q_cur) {
        let (x, y) = (a.x / a.z, a.y / a.z);
        let (u, v) = (b.x / b.z, b.y / b.z);
        let r1 = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let r2 = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for r in [r1, r2] {
            let rv = Vec9::from_row_slice(&r);
            full += rv * rv.transpose();
            let r8 = Vec8::from_row_slice(&r[..8]);
            ata += r8 * r8.transpose();
            atb += r8 * (-r[8]);
        }
    }
    let solved = ata.cholesky().map(|c| c.solve(&atb));
    let h = match solved {
        Some(h) if h.iter().all(|v| v.is_finite()) && h.norm() < 1e8 => {
            Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], 1.0)
        }
        _ => {
            let eig = full.symmetric_eigen();
            let k = eig.eigenvalues.imin();
            let v = eig.eigenvectors.column(k);
            Matrix3::new(v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8])
        }
    };
    let n = h.norm();
    (n.is_finite() && n > 0.0).then(|| h / n)
}

/// Symmetric transfer residuals and (optionally) their Jacobian with respect to the nine
/// entries of Ĝ (row-major), in normalised coordinates weighted back to pixels.
struct Transfer<'a> {
    q_ref: &'a [Vector3<f64>],
    q_cur: &'a [Vector3<f64>],
    /// Pixels per normalised unit: 1/s of each image.
    w_ref: f64,
    w_cur: f64,
    /// Each correspondence's weight in the cost (all 1 when `None`).
    weights: Option<&'a [f64]>,
}

impl Transfer<'_> {
    /// Cost Σ‖r‖² (pixels²); with `normal` it also accumulates JᵀJ and Jᵀr.
    fn eval(&self, g: &Matrix3<f64>, mut normal: Option<(&mut Mat9, &mut Vec9)>) -> Option<f64> {
        let g_inv = g.try_inverse()?;
        let mut cost = 0.0;
        for (i, (qs, q)) in self.q_ref.iter().zip(self.q_cur).enumerate() {
            // 1 exactly without weights: every product below is then what it was unweighted.
            let w = self.weights.map_or(1.0, |w| w[i]);
            // Forward: q ≈ π(Ĝ q*).
            let x = g * qs;
            let y = g_inv * q;
            if !(x.z.abs() > 1e-12 && y.z.abs() > 1e-12) {
                return None;
            }
            let rf = [
                self.w_cur * (q.x / q.z - x.x / x.z),
                self.w_cur * (q.y / q.z - x.y / x.z),
            ];
            let rb = [
                self.w_ref * (qs.x / qs.z - y.x / y.z),
                self.w_ref * (qs.y / qs.z - y.y / y.z),
            ];
            cost += w * (rf[0] * rf[0] + rf[1] * rf[1] + rb[0] * rb[0] + rb[1] * rb[1]);
            if let Some((jtj, jtr)) = normal.as_mut() {
                // dπ/dx rows.
                let dpx = [
                    [1.0 / x.z, 0.0, -x.x / (x.z * x.z)],
                    [0.0, 1.0 / x.z, -x.y / (x.z * x.z)],
                ];
                let dpy = [
                    [1.0 / y.z, 0.0, -y.x / (y.z * y.z)],
                    [0.0, 1.0 / y.z, -y.y / (y.z * y.z)],
                ];
                for k in 0..2 {
                    let mut jf = Vec9::zeros();
                    let mut jb = Vec9::zeros();
                    for a in 0..3 {
                        // Backward: ∂y/∂ĝ_ab = −(Ĝ⁻¹)_{:,a} y_b, r = q* − π(y).
                        let dpy_ginv_a = dpy[k][0] * g_inv[(0, a)]
                            + dpy[k][1] * g_inv[(1, a)]
                            + dpy[k][2] * g_inv[(2, a)];
                        let ys = [y.x, y.y, y.z];
                        let xs = [qs.x, qs.y, qs.z];
                        for b in 0..3 {
                            jf[3 * a + b] = -self.w_cur * dpx[k][a] * xs[b];
                            jb[3 * a + b] = self.w_ref * dpy_ginv_a * ys[b];
                        }
                    }
                    // Rank-one updates of the lower triangle (mirrored in `refine`).
                    jtj.syger(w, &jf, &jf, 1.0);
                    jtj.syger(w, &jb, &jb, 1.0);
                    jtr.axpy(w * rf[k], &jf, 1.0);
                    jtr.axpy(w * rb[k], &jb, 1.0);
                }
            }
        }
        Some(cost)
    }
}

/// Levenberg–Marquardt on the symmetric transfer error, Ĝ kept at unit norm.
fn refine(g0: &Matrix3<f64>, tr: &Transfer<'_>, max_iterations: usize) -> Matrix3<f64> {
    let mut g = *g0;
    let Some(mut cost) = tr.eval(&g, None) else {
        return g;
    };
    let mut lambda = 1e-6;
    for _ in 0..max_iterations {
        if cost < 1e-28 {
            break;
        }
        let mut jtj = Mat9::zeros();
        let mut jtr = Vec9::zeros();
        if tr.eval(&g, Some((&mut jtj, &mut jtr))).is_none() {
            break;
        }
        jtj.fill_upper_triangle_with_lower_triangle();
        // Gauge: the scale of Ĝ is free; penalise steps along Ĝ itself.
        let gv = Vec9::from_row_slice(g.transpose().as_slice());
        let gauge = gv * gv.transpose() * jtj.diagonal().max();
        let mut improved = false;
        for _ in 0..6 {
            let mut a = jtj + gauge;
            for i in 0..9 {
                a[(i, i)] += lambda * jtj[(i, i)].max(1e-12);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            // r = q − π: the Gauss–Newton step is −(JᵀJ)⁻¹ Jᵀ r.
            let step = chol.solve(&(-jtr));
            let cand = g + Matrix3::from_row_slice(step.as_slice());
            let cand = cand / cand.norm();
            match tr.eval(&cand, None) {
                Some(c) if c <= cost => {
                    let rel = (cost - c) / cost.max(1e-300);
                    g = cand;
                    cost = c;
                    lambda = (lambda * 0.1).max(1e-12);
                    improved = rel > 1e-10;
                    break;
                }
                _ => lambda *= 10.0,
            }
        }
        if !improved {
            break;
        }
    }
    g
}

fn fit(
    q_ref: &[Vector3<f64>],
    q_cur: &[Vector3<f64>],
    tr: &Transfer<'_>,
    opts: &EstimateOptions,
) -> Option<Matrix3<f64>> {
    let g = if q_ref.len() == 4 {
        minimal_solution(q_ref, q_cur)?
    } else {
        linear_dlt(q_ref, q_cur)?
    };
    Some(if opts.refine && q_ref.len() > 4 {
        refine(&g, tr, opts.max_iterations)
    } else {
        g
    })
}

/// Normalised points, borrowed when every correspondence is an inlier.
type Points<'a> = std::borrow::Cow<'a, [Vector3<f64>]>;

/// Seeded RANSAC over minimal 4-point samples on normalised points: the inlier mask of the
/// best consensus (forward transfer error below the threshold; ties by total error).
fn ransac_inliers(
    q_ref: &[Vector3<f64>],
    q_cur: &[Vector3<f64>],
    s_cur: f64,
    ro: &RansacOptions,
) -> Result<Vec<bool>, HomographyError> {
    let n = q_ref.len();
    let thr = ro.threshold_px * s_cur; // in normalised current units
    let mut rng = ChaCha8Rng::seed_from_u64(ro.seed);
    let mut best: Option<(usize, f64, Vec<bool>)> = None;
    let mut needed = ro.max_iterations;
    let mut it = 0;
    while it < needed.min(ro.max_iterations) {
        it += 1;
        let idx = sample(&mut rng, n, 4).into_vec();
        let sr: Vec<_> = idx.iter().map(|&i| q_ref[i]).collect();
        let sc: Vec<_> = idx.iter().map(|&i| q_cur[i]).collect();
        let Some(g) = minimal_solution(&sr, &sc) else {
            continue;
        };
        let mut mask = vec![false; n];
        let mut count = 0;
        let mut score = 0.0;
        for i in 0..n {
            let x = g * q_ref[i];
            if x.z.abs() < 1e-12 {
                continue;
            }
            let e = ((q_cur[i].x - x.x / x.z).powi(2) + (q_cur[i].y - x.y / x.z).powi(2)).sqrt();
            if e < thr {
                mask[i] = true;
                count += 1;
                score += e;
            }
        }
        let better = match &best {
            None => count >= 4,
            Some((c, s, _)) => count > *c || (count == *c && score < *s),
        };
        if better {
            let frac = count as f64 / n as f64;
            let p_good = frac.powi(4).clamp(1e-12, 1.0 - 1e-12);
            needed = ((1.0 - ro.confidence).ln() / (1.0 - p_good).ln()).ceil() as usize;
            best = Some((count, score, mask));
        }
    }
    let Some((count, _, mask)) = best else {
        return Err(HomographyError::RansacFailed {
            inliers: 0,
            total: n,
        });
    };
    if count < 4 {
        return Err(HomographyError::RansacFailed {
            inliers: count,
            total: n,
        });
    }
    Ok(mask)
}

/// Estimate G with `p_i ∝ G p_i*` from pixel correspondences `reference[i] ↔ current[i]`.
pub fn estimate_projective(
    reference: &[Point2<f64>],
    current: &[Point2<f64>],
    opts: &EstimateOptions,
) -> Result<ProjectiveHomography, HomographyError> {
    estimate_weighted(reference, current, None, opts)
}

/// [`estimate_projective`] with a weight per correspondence in the refinement: the
/// Levenberg–Marquardt step minimises Σ w_i (‖r_i,fwd‖² + ‖r_i,bwd‖²), so that a
/// correspondence known to be more precise counts more (a weight proportional to the
/// inverse variance of its pixels gives the maximum-likelihood G). RANSAC is unweighted.
/// Weights must be finite, positive and as many as the correspondences.
pub fn estimate_projective_weighted(
    reference: &[Point2<f64>],
    current: &[Point2<f64>],
    weights: &[f64],
    opts: &EstimateOptions,
) -> Result<ProjectiveHomography, HomographyError> {
    if weights.len() != reference.len() || !weights.iter().all(|w| w.is_finite() && *w > 0.0) {
        return Err(HomographyError::Degenerate(format!(
            "{} weights for {} correspondences, each must be finite and positive",
            weights.len(),
            reference.len()
        )));
    }
    estimate_weighted(reference, current, Some(weights), opts)
}

fn estimate_weighted(
    reference: &[Point2<f64>],
    current: &[Point2<f64>],
    weights: Option<&[f64]>,
    opts: &EstimateOptions,
) -> Result<ProjectiveHomography, HomographyError> {
    check_points(reference, current)?;
    let (t_ref, s_ref) = hartley(reference);
    let (t_cur, s_cur) = hartley(current);
    let q_ref: Vec<_> = reference.iter().map(|p| apply(&t_ref, p)).collect();
    let q_cur: Vec<_> = current.iter().map(|p| apply(&t_cur, p)).collect();
    let n = reference.len();
    let degenerate =
        || HomographyError::Degenerate("the correspondences admit no homography".into());
    let inliers = match opts.ransac {
        Some(ro) => ransac_inliers(&q_ref, &q_cur, s_cur, &ro)?,
        None => vec![true; n],
    };
    // Without outliers the normalised points are used as they are (no copy).
    let all = inliers.iter().all(|&k| k);
    let (ir, ic): (Points<'_>, Points<'_>) = if all {
        (q_ref.as_slice().into(), q_cur.as_slice().into())
    } else {
        let pick = |q: &[Vector3<f64>]| -> Vec<Vector3<f64>> {
            (0..n).filter(|&i| inliers[i]).map(|i| q[i]).collect()
        };
        (pick(&q_ref).into(), pick(&q_cur).into())
    };
    let inlier_weights: Option<Vec<f64>> =
        weights.map(|w| (0..n).filter(|&i| inliers[i]).map(|i| w[i]).collect());
    let tr = Transfer {
        q_ref: &ir,
        q_cur: &ic,
        w_ref: 1.0 / s_ref,
        w_cur: 1.0 / s_cur,
        weights: inlier_weights.as_deref(),
    };
    let g_norm = fit(&ir, &ic, &tr, opts).ok_or_else(degenerate)?;
    // The RMS reported is of the unweighted transfer errors.
    let plain = Transfer {
        weights: None,
        ..tr
    };
    let cost = plain.eval(&g_norm, None).ok_or_else(degenerate)?;
    let g = t_cur.try_inverse().ok_or_else(degenerate)? * g_norm * t_ref;
    let gn = g.norm();
    if !(gn.is_finite() && gn > 0.0) {
        return Err(degenerate());
    }
    Ok(ProjectiveHomography {
        g: g / gn,
        inliers,
        rms_transfer_px: (cost / (2.0 * ir.len() as f64)).sqrt(),
    })
}

/// The Euclidean homography `H = R + (x_f/d*) n*ᵀ` and the depth ratios `α_i = z_i*/z_i`.
#[derive(Debug, Clone, PartialEq)]
pub struct EuclideanHomography {
    /// H, scaled so its middle singular value is 1 and signed for positive depth.
    pub h: Matrix3<f64>,
    /// Depth ratios α_i = 1/(H m_i*)₃, one per reference point.
    pub alphas: Vec<f64>,
    /// Singular values of H, descending (σ₂ = 1).
    pub singular_values: [f64; 3],
}

impl EuclideanHomography {
    /// `H ∝ A⁻¹ G A`, normalised, from a projective homography and the reference pixels.
    pub fn from_projective(
        g: &Matrix3<f64>,
        intrinsics: &Intrinsics,
        reference_pixels: &[Point2<f64>],
    ) -> Result<Self, HomographyError> {
        intrinsics.validate()?;
        let a = intrinsics.matrix();
        let a_inv = intrinsics.inverse_matrix();
        let m_star: Vec<_> = reference_pixels
            .iter()
            .map(|p| intrinsics.normalized_of_pixel(p))
            .collect();
        Self::from_euclidean_up_to_scale(&(a_inv * g * a), &m_star)
    }

    /// Normalise an `H` known up to scale, given the normalised reference coordinates m_i*.
    pub fn from_euclidean_up_to_scale(
        h_raw: &Matrix3<f64>,
        m_star: &[Vector3<f64>],
    ) -> Result<Self, HomographyError> {
        if !h_raw.iter().all(|v| v.is_finite()) {
            return Err(HomographyError::Degenerate("non-finite homography".into()));
        }
        if m_star.is_empty() || !m_star.iter().all(|m| m.iter().all(|v| v.is_finite())) {
            return Err(HomographyError::Degenerate(
                "no finite reference points to fix the sign".into(),
            ));
        }
        let sv = sorted_singular_values(h_raw)
            .ok_or_else(|| HomographyError::Degenerate("SVD failed".into()))?;
        if !(sv[1] > 1e-12 * sv[0]) || !(sv[2] > 1e-12 * sv[0]) {
            return Err(HomographyError::Degenerate(format!(
                "singular homography (singular values {sv:?})"
            )));
        }
        let mut h = h_raw / sv[1];
        let z: Vec<f64> = m_star.iter().map(|m| (h * m).z).collect();
        let positive = z.iter().filter(|&&v| v > 0.0).count();
        if positive == 0 {
            h = -h;
        } else if positive != z.len() {
            return Err(HomographyError::Degenerate(
                "the points lie on both sides of the camera".into(),
            ));
        }
        let alphas: Vec<f64> = m_star.iter().map(|m| 1.0 / (h * m).z).collect();
        if !alphas.iter().all(|a| a.is_finite() && *a > 0.0) {
            return Err(HomographyError::Degenerate(
                "a point maps to infinity".into(),
            ));
        }
        Ok(Self {
            h,
            alphas,
            singular_values: [sv[0] / sv[1], 1.0, sv[2] / sv[1]],
        })
    }

    /// How far H is from a pure rotation: σ₁ − σ₃ (0 when x_f = 0; the normal is then
    /// undetermined).
    pub fn translation_strength(&self) -> f64 {
        self.singular_values[0] - self.singular_values[2]
    }
}

fn sorted_singular_values(h: &Matrix3<f64>) -> Option<[f64; 3]> {
    let svd = h.svd(false, false);
    let mut s = [
        svd.singular_values[0],
        svd.singular_values[1],
        svd.singular_values[2],
    ];
    if !s.iter().all(|v| v.is_finite()) {
        return None;
    }
    s.sort_by(|a, b| b.total_cmp(a));
    Some(s)
}

/// One algebraic solution of `H = R + (x_f/d*) n*ᵀ`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HomographySolution {
    /// R: maps F* coordinates into F (det +1).
    pub rotation: Rotation3<f64>,
    /// x_f / d*: the origin of F* seen from F, over the plane distance d*.
    pub t_over_d: Vector3<f64>,
    /// n*: unit plane normal in F*; `None` when H is a pure rotation (x_f = 0).
    pub normal: Option<Vector3<f64>>,
}

/// Below this σ₁ − σ₃ the homography is treated as a pure rotation (t = 0 exactly).
/// H is scale-normalised (σ₂ = 1), so this is a relative bound at rounding level, not a
/// scene-scale threshold: for any larger translation the four solutions are returned.
pub const PURE_ROTATION_GAP: f64 = 1e-13;

/// Below this σ₁² − σ₂² (or σ₂² − σ₃²) the two solutions are taken as merged.
const MERGE_GAP: f64 = 1e-14;

/// Every algebraic decomposition of a normalised H (σ₂ = 1): four solutions
/// (two rotations, each with ±(t, n)), or one when H is a pure rotation.
///
/// Follows the singular-vector construction of Ma, Soatto, Košecká and Sastry (An
/// Invitation to 3-D Vision, §5.3.3), which needs no division by differences of singular
/// values other than σ₁² − σ₃² and is continuous when the translation is parallel to the
/// normal (σ₁ = σ₂ or σ₂ = σ₃), where the solutions merge in pairs.
pub fn decompose(eh: &EuclideanHomography) -> Result<Vec<HomographySolution>, HomographyError> {
    let h = eh.h;
    let hth = h.transpose() * h;
    let eig = hth.symmetric_eigen();
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let s1 = eig.eigenvalues[order[0]];
    let s3 = eig.eigenvalues[order[2]];
    let v1: Vector3<f64> = eig.eigenvectors.column(order[0]).into_owned();
    let v2: Vector3<f64> = eig.eigenvectors.column(order[1]).into_owned();
    let v3: Vector3<f64> = eig.eigenvectors.column(order[2]).into_owned();
    if !(s1.is_finite() && s3.is_finite()) {
        return Err(HomographyError::Degenerate(
            "eigen-decomposition failed".into(),
        ));
    }
    let gap = eh.translation_strength();
    if gap < PURE_ROTATION_GAP {
        return Ok(vec![HomographySolution {
            rotation: nearest_rotation(&h),
            t_over_d: Vector3::zeros(),
            normal: None,
        }]);
    }
    // σ² values: s1 = σ₁², s3 = σ₃², σ₂² = 1.
    // At rounding level, σ₁ = σ₂ (or σ₂ = σ₃) exactly: translation parallel to the normal,
    // where the two solutions merge. Snap, since the merge point is a square-root
    // singularity that would turn 1e-16 of rounding into 1e-8 of error.
    let snap = |x: f64| if x < MERGE_GAP { 0.0 } else { x };
    let a = snap(1.0 - s3).sqrt();
    let b = snap(s1 - 1.0).sqrt();
    let c = (s1 - s3).max(1e-300).sqrt();
    let u1 = (v1 * a + v3 * b) / c;
    let u2 = (v1 * a - v3 * b) / c;
    let hv2 = h * v2;
    let mut out = Vec::with_capacity(4);
    for u in [u1, u2] {
        let uu = Matrix3::from_columns(&[v2, u, skew(&v2) * u]);
        let hu = h * u;
        let ww = Matrix3::from_columns(&[hv2, hu, skew(&hv2) * hu]);
        let r = nearest_rotation(&(ww * uu.transpose()));
        let mut n = skew(&v2) * u;
        let nn = n.norm();
        if !(nn > 0.0) {
            return Err(HomographyError::Degenerate("normal of zero length".into()));
        }
        n /= nn;
        let t = (h - r.matrix()) * n;
        let (r, t, n) = polish(&h, r, t, n);
        out.push(HomographySolution {
            rotation: r,
            t_over_d: t,
            normal: Some(n),
        });
        out.push(HomographySolution {
            rotation: r,
            t_over_d: -t,
            normal: Some(-n),
        });
    }
    Ok(out)
}

/// Gauss–Newton polish of one decomposition on ‖H − R − t nᵀ‖²_F (R on SO(3), n on the
/// unit sphere): brings the closed-form solution to rounding level where the singular
/// vectors of H are ill-conditioned (close singular values).
fn polish(
    h: &Matrix3<f64>,
    mut r: Rotation3<f64>,
    mut t: Vector3<f64>,
    mut n: Vector3<f64>,
) -> (Rotation3<f64>, Vector3<f64>, Vector3<f64>) {
    let residual =
        |r: &Rotation3<f64>, t: &Vector3<f64>, n: &Vector3<f64>| h - r.matrix() - t * n.transpose();
    let mut e = residual(&r, &t, &n);
    let mut cost = e.norm_squared();
    for _ in 0..3 {
        if cost < 1e-26 {
            break;
        }
        // Tangent basis of the sphere at n.
        let helper = if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let b1 = n.cross(&helper).normalize();
        let b2 = n.cross(&b1);
        let mut cols: [Matrix3<f64>; 8] = [Matrix3::zeros(); 8];
        for k in 0..3 {
            cols[k] = -(r.matrix() * skew(&Vector3::ith(k, 1.0)));
            cols[3 + k] = -(Vector3::ith(k, 1.0) * n.transpose());
        }
        cols[6] = -(t * b1.transpose());
        cols[7] = -(t * b2.transpose());
        let mut jtj = Mat8::zeros();
        let mut jte = Vec8::zeros();
        for i in 0..8 {
            jte[i] = cols[i].dot(&e);
            for j in 0..8 {
                jtj[(i, j)] = cols[i].dot(&cols[j]);
            }
        }
        let Some(chol) = jtj.cholesky() else {
            break;
        };
        let d = chol.solve(&(-jte));
        if !d.iter().all(|v| v.is_finite()) {
            break;
        }
        let r2 = Rotation3::from_matrix_unchecked(
            r.matrix() * crate::geometry::exp_so3(&Vector3::new(d[0], d[1], d[2])).matrix(),
        );
        let t2 = t + Vector3::new(d[3], d[4], d[5]);
        let n2 = (n + b1 * d[6] + b2 * d[7]).normalize();
        let e2 = residual(&r2, &t2, &n2);
        let c2 = e2.norm_squared();
        if !(c2 < cost) {
            break;
        }
        r = nearest_rotation(r2.matrix());
        t = t2;
        n = n2;
        e = residual(&r, &t, &n);
        cost = e.norm_squared();
    }
    (r, t, n)
}

/// Keep the solutions whose plane is in front of the reference camera for every visible
/// point: n*ᵀ m_i* > 0 (solutions without a determined normal are kept).
pub fn positive_depth(
    solutions: &[HomographySolution],
    m_star: &[Vector3<f64>],
) -> Vec<HomographySolution> {
    solutions
        .iter()
        .filter(|s| match s.normal {
            None => true,
            Some(n) => m_star.iter().all(|m| n.dot(m) > 0.0),
        })
        .copied()
        .collect()
}

/// Settings of the [`NormalTracker`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormalTrackerConfig {
    /// Normal assumed while no evidence exists (unit vector in F*).
    pub prior: Vector3<f64>,
    /// Two normals agree when their angle is below this (rad).
    pub match_angle: f64,
    /// A homography is evidence only when σ₁ − σ₃ exceeds this.
    pub min_strength: f64,
    /// Number of evidence homographies kept.
    pub capacity: usize,
}

impl Default for NormalTrackerConfig {
    fn default() -> Self {
        Self {
            prior: Vector3::z(),
            match_angle: 3f64.to_radians(),
            min_strength: 5e-3,
            capacity: 16,
        }
    }
}

/// Picks, among the feasible solutions of a sequence of homographies to one reference, the
/// normal that stays consistent across them (the true n* is constant; the false branch
/// moves with the camera), falling back to the configured prior while no such evidence
/// exists. Frames near H = I (undetermined normal) never change its belief.
#[derive(Debug, Clone)]
pub struct NormalTracker {
    config: NormalTrackerConfig,
    /// Candidate normal pairs of informative homographies.
    evidence: VecDeque<[Vector3<f64>; 2]>,
    belief: Vector3<f64>,
}

impl NormalTracker {
    /// A tracker starting from `config.prior`.
    pub fn new(config: NormalTrackerConfig) -> Self {
        let p = config.prior;
        let belief = if p.norm() > 0.0 && p.iter().all(|v| v.is_finite()) {
            p.normalize()
        } else {
            Vector3::z()
        };
        Self {
            config,
            evidence: VecDeque::new(),
            belief,
        }
    }

    /// The current best estimate of n*.
    pub fn normal(&self) -> Vector3<f64> {
        self.belief
    }

    /// Number of informative homographies seen (kept).
    pub fn evidence_len(&self) -> usize {
        self.evidence.len()
    }

    fn support(&self, n: &Vector3<f64>) -> usize {
        let c = self.config.match_angle.cos();
        self.evidence
            .iter()
            .filter(|pair| pair.iter().any(|e| e.dot(n) >= c))
            .count()
    }

    /// Choose among feasible `solutions` (after [`positive_depth`]) of a homography with
    /// σ₁ − σ₃ = `strength`; returns the index of the chosen solution, `None` if empty.
    pub fn select(&mut self, solutions: &[HomographySolution], strength: f64) -> Option<usize> {
        if solutions.is_empty() {
            return None;
        }
        let normals: Vec<Option<Vector3<f64>>> = solutions.iter().map(|s| s.normal).collect();
        let score = |i: usize| -> (usize, f64) {
            match normals[i] {
                None => (0, -2.0),
                Some(n) => (self.support(&n), n.dot(&self.belief)),
            }
        };
        let mut best = 0;
        for i in 1..solutions.len() {
            let (a, b) = (score(i), score(best));
            if a.0 > b.0 || (a.0 == b.0 && a.1 > b.1) {
                best = i;
            }
        }
        if strength >= self.config.min_strength {
            let ns: Vec<Vector3<f64>> = normals.iter().flatten().copied().collect();
            if ns.len() == 2 {
                if self.evidence.len() >= self.config.capacity.max(1) {
                    self.evidence.pop_front();
                }
                self.evidence.push_back([ns[0], ns[1]]);
            }
            if let Some(n) = normals[best] {
                self.belief = n;
            }
        }
        Some(best)
    }
}

/// Everything the controller needs from one image pair.
#[derive(Debug, Clone, PartialEq)]
pub struct HomographyMeasurement {
    /// Projective homography and its fit.
    pub projective: ProjectiveHomography,
    /// Normalised Euclidean homography and depth ratios.
    pub euclidean: EuclideanHomography,
    /// The chosen decomposition.
    pub solution: HomographySolution,
    /// Every feasible (positive-depth) decomposition.
    pub feasible: Vec<HomographySolution>,
}

/// Estimate, normalise, decompose and select (with `tracker`) in one call.
pub fn measure(
    reference: &[Point2<f64>],
    current: &[Point2<f64>],
    intrinsics: &Intrinsics,
    opts: &EstimateOptions,
    tracker: &mut NormalTracker,
) -> Result<HomographyMeasurement, HomographyError> {
    let projective = estimate_projective(reference, current, opts)?;
    let euclidean = EuclideanHomography::from_projective(&projective.g, intrinsics, reference)?;
    let m_star: Vec<_> = reference
        .iter()
        .zip(&projective.inliers)
        .filter(|(_, &ok)| ok)
        .map(|(p, _)| intrinsics.normalized_of_pixel(p))
        .collect();
    select_solution(projective, euclidean, &m_star, tracker, false)
}

/// Normalise, decompose and select (with `tracker`) a projective homography that was
/// estimated elsewhere (a direct tracker's G, or RANSAC over tracked corners). `points` are
/// reference pixels of the plane (the virtual feature points): they fix the sign of H, give
/// the depth ratios `α_i` of the result in their order, and must all lie in front of the
/// reference camera for a decomposition to be feasible.
///
/// Near H = I (σ₁ − σ₃ under the tracker's `min_strength`, so that image noise decides the
/// normals) every decomposition may put a point behind the reference camera; the
/// homography then counts as a pure rotation, R = the rotation nearest H, t/d = 0 (what the
/// camera at the reference pose sees, up to noise), instead of failing.
pub fn measure_projective(
    projective: ProjectiveHomography,
    points: &[Point2<f64>],
    intrinsics: &Intrinsics,
    tracker: &mut NormalTracker,
) -> Result<HomographyMeasurement, HomographyError> {
    let euclidean = EuclideanHomography::from_projective(&projective.g, intrinsics, points)?;
    let m_star: Vec<_> = points
        .iter()
        .map(|p| intrinsics.normalized_of_pixel(p))
        .collect();
    select_solution(projective, euclidean, &m_star, tracker, true)
}

/// Decompose `euclidean`, keep the decompositions that put every reference point `m_star`
/// (normalised) in front of the camera, and let `tracker` choose one. With
/// `near_identity_is_rotation`, an H near the identity (translation strength under the
/// tracker's `min_strength`) with no feasible decomposition counts as the pure rotation
/// nearest H instead of failing.
fn select_solution(
    projective: ProjectiveHomography,
    euclidean: EuclideanHomography,
    m_star: &[Vector3<f64>],
    tracker: &mut NormalTracker,
    near_identity_is_rotation: bool,
) -> Result<HomographyMeasurement, HomographyError> {
    let all = decompose(&euclidean)?;
    let mut feasible = positive_depth(&all, m_star);
    let strength = euclidean.translation_strength();
    if near_identity_is_rotation && feasible.is_empty() && strength < tracker.config.min_strength {
        feasible.push(HomographySolution {
            rotation: nearest_rotation(&euclidean.h),
            t_over_d: Vector3::zeros(),
            normal: None,
        });
    }
    let idx = tracker
        .select(&feasible, strength)
        .ok_or(HomographyError::NoPositiveDepthSolution)?;
    Ok(HomographyMeasurement {
        projective,
        euclidean,
        solution: feasible[idx],
        feasible,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A near-identity G whose noise-sized translation has an in-plane normal: no
    /// decomposition keeps the picture's corners in front, so it counts as a rotation;
    /// the same G with a strong translation is refused.
    #[test]
    fn a_near_identity_homography_without_a_feasible_normal_is_a_rotation() {
        let a = Intrinsics::centered(800.0, 640, 480);
        let points = [
            Point2::new(319.5, 239.5),
            Point2::new(80.0, 60.0),
            Point2::new(560.0, 60.0),
            Point2::new(560.0, 420.0),
            Point2::new(80.0, 420.0),
        ];
        let rot = Rotation3::from_euler_angles(1e-4, -2e-4, 3e-4);
        for (eps, feasible) in [(2e-4, true), (0.05, false)] {
            let h = rot.matrix() + Vector3::new(0.3, -0.2, 0.05) * eps * Vector3::x().transpose();
            let g = a.matrix() * h * a.inverse_matrix();
            let projective = ProjectiveHomography {
                g: g / g.norm(),
                inliers: vec![true; points.len()],
                rms_transfer_px: 0.0,
            };
            let mut tracker = NormalTracker::new(NormalTrackerConfig::default());
            let m = measure_projective(projective, &points, &a, &mut tracker);
            if feasible {
                let m = m.unwrap();
                assert!(m.solution.normal.is_none() && m.solution.t_over_d.norm() == 0.0);
                let angle = (m.solution.rotation.inverse() * rot).angle();
                assert!(angle < 1e-3, "rotation off by {angle} rad");
            } else {
                assert!(matches!(m, Err(HomographyError::NoPositiveDepthSolution)));
            }
        }
    }

    #[test]
    fn minimal_solution_is_exact() {
        let g = Matrix3::new(1.1, 0.05, 3.0, -0.02, 0.95, -4.0, 1e-4, -2e-4, 1.0);
        let r = [
            Point2::new(100.0, 100.0),
            Point2::new(400.0, 120.0),
            Point2::new(380.0, 390.0),
            Point2::new(90.0, 370.0),
        ];
        let c: Vec<_> = r
            .iter()
            .map(|p| {
                let x = g * Vector3::new(p.x, p.y, 1.0);
                Point2::new(x.x / x.z, x.y / x.z)
            })
            .collect();
        let est = estimate_projective(&r, &c, &EstimateOptions::default()).unwrap();
        let gn = g / g.norm();
        let s = if est.g[(2, 2)] * gn[(2, 2)] < 0.0 {
            -1.0
        } else {
            1.0
        };
        assert!(
            (est.g * s - gn).norm() < 1e-12,
            "{}",
            (est.g * s - gn).norm()
        );
        assert!(est.rms_transfer_px < 1e-9);
    }

    #[test]
    fn decomposition_of_pure_rotation() {
        let r = crate::geometry::exp_so3(&Vector3::new(0.1, -0.3, 0.2));
        let eh = EuclideanHomography::from_euclidean_up_to_scale(
            &(r.matrix() * 2.5),
            &[Vector3::new(0.0, 0.0, 1.0)],
        )
        .unwrap();
        let sols = decompose(&eh).unwrap();
        assert_eq!(sols.len(), 1);
        assert!((sols[0].rotation.matrix() - r.matrix()).norm() < 1e-12);
        assert_eq!(sols[0].t_over_d, Vector3::zeros());
        assert!(sols[0].normal.is_none());
    }
}
