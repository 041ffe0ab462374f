//! One pyramid level of the direct trackers: Gauss–Newton iterations on the robustly
//! weighted photometric error r(p*) = α I(w(G, p*)) + β − T(p*) over the template pixels
//! inside the current image.
//!
//! Unknowns: the 8 warp parameters x (G ← G K⁻¹ exp(x·A) K), the gain α and the bias β.
//! The linearisation r + J δ with J = [J_x, I_w, 1] differs between the methods in J_x only:
//! - ESM: J_x = ½ (α ∇(I∘w) + ∇T) ∂w/∂x, the mean of the current image's and the
//!   template's Jacobians (at the solution α ∇(I∘w) = ∇T, so the step is second order);
//! - inverse compositional: J_x = ∇T ∂w/∂x, precomputed; its update composes the inverse
//!   of the template-side increment, exp(−x'·A) with x' = −x, i.e. the same G K⁻¹ exp(x·A) K.
//!
//! Weights w = ρ'(r)/r (Tukey or Huber) on the scale σ = max(1.4826 · MAD(r), σ_min);
//! δ solves (Jᵀ W J) δ = −Jᵀ W r.

use super::sl3::{apply, Normalisation, DOF};
use super::template::LevelTemplate;
use super::{DirectConfig, Method, Robust};
use crate::features::raster::Gray;
use crate::na::{Matrix3, Point2, SMatrix, SVector};

/// Unknowns per iteration: 8 warp parameters, gain, bias.
const N: usize = DOF + 2;

/// The estimate a level refines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// G, level-0 pixels, det G = 1.
    pub g: Matrix3<f64>,
    /// Gain α.
    pub gain: f64,
    /// Bias β, grey levels.
    pub bias: f64,
}

/// What a level's iterations ended with.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LevelStats {
    /// Iterations run.
    pub iterations: usize,
    /// Template pixels inside the current image at the last iteration.
    pub inside: usize,
    /// Of those, weighted as inliers.
    pub inliers: usize,
    /// Weighted photometric RMS, grey levels.
    pub rms: f64,
    /// Whether the increment fell under the tolerance.
    pub converged: bool,
    /// Whether the normal equations could not be solved.
    pub singular: bool,
}

/// Buffers reused from iteration to iteration and frame to frame.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    r: Vec<f32>,
    j: Vec<[f32; N]>,
    abs: Vec<f32>,
}

/// Level pixel ↔ level-0 pixel: S_l p = (p + ½)/2^l − ½.
fn level_matrix(level: usize) -> (Matrix3<f64>, Matrix3<f64>) {
    let k = (1u64 << level) as f64;
    let s = Matrix3::new(
        1.0 / k,
        0.0,
        0.5 / k - 0.5,
        0.0,
        1.0 / k,
        0.5 / k - 0.5,
        0.0,
        0.0,
        1.0,
    );
    let s_inv = Matrix3::new(k, 0.0, 0.5 * k - 0.5, 0.0, k, 0.5 * k - 0.5, 0.0, 0.0, 1.0);
    (s, s_inv)
}

/// One level's problem: the method, the level's template and current image, the
/// normalisation and the settings.
#[derive(Debug, Clone, Copy)]
pub struct Level<'a> {
    /// ESM or inverse compositional.
    pub method: Method,
    /// The template on this level.
    pub tpl: &'a LevelTemplate,
    /// This level of the current image's pyramid.
    pub image: &'a Gray,
    /// The increments' normalisation.
    pub norm: &'a Normalisation,
    /// The settings.
    pub config: &'a DirectConfig,
    /// Stop when an increment moves the corners by less than this, level pixels.
    pub tolerance_px: f64,
}

/// Run the iterations of one level, refining `est`.
pub fn track_level(lv: &Level, est: &mut Estimate, scratch: &mut Scratch) -> LevelStats {
    let Level {
        method,
        tpl,
        image,
        norm,
        config,
        tolerance_px,
    } = *lv;
    let (s, s_inv) = level_matrix(tpl.level);
    let mut stats = LevelStats::default();
    let corners = template_corners(norm);
    for _ in 0..config.max_iterations {
        let g_level = s * est.g * s_inv;
        let inside = linearise(method, tpl, image, &g_level, est, scratch);
        stats.iterations += 1;
        stats.inside = inside;
        if inside < super::template::MIN_LEVEL_PIXELS {
            return stats;
        }
        let (h, b, inliers, rms) = normal_equations(scratch, config);
        stats.inliers = inliers;
        stats.rms = rms;
        let Some(delta) = solve(&h, &b, config.gain_bias) else {
            stats.singular = true;
            return stats;
        };
        let x: [f64; DOF] = std::array::from_fn(|i| delta[i]);
        let Some(inc) = norm.increment(&x) else {
            stats.singular = true;
            return stats;
        };
        est.g *= inc;
        if config.gain_bias {
            est.gain += delta[DOF];
            est.bias += delta[DOF + 1];
        }
        if displacement(&inc, &corners) * ((1u64 << tpl.level) as f64).recip() < tolerance_px {
            stats.converged = true;
            break;
        }
    }
    stats
}

/// The corners of the normalised square [−1, 1]², in level-0 pixels.
fn template_corners(norm: &Normalisation) -> [Point2<f64>; 4] {
    let (c, s) = (norm.centre, norm.half_size);
    [
        Point2::new(c.x - s, c.y - s),
        Point2::new(c.x + s, c.y - s),
        Point2::new(c.x + s, c.y + s),
        Point2::new(c.x - s, c.y + s),
    ]
}

/// Largest move of the corners under `inc`, level-0 pixels (infinite when one cannot map).
fn displacement(inc: &Matrix3<f64>, corners: &[Point2<f64>; 4]) -> f64 {
    corners
        .iter()
        .map(|c| apply(inc, c).map_or(f64::INFINITY, |q| (q - c).norm()))
        .fold(0.0, f64::max)
}

/// Residuals and Jacobian rows of the template pixels inside `image`; returns their count.
fn linearise(
    method: Method,
    tpl: &LevelTemplate,
    image: &Gray,
    g: &Matrix3<f64>,
    est: &Estimate,
    scratch: &mut Scratch,
) -> usize {
    scratch.r.clear();
    scratch.j.clear();
    let gm: [f64; 9] = std::array::from_fn(|k| g[(k / 3, k % 3)]);
    let (alpha, beta) = (est.gain as f32, est.bias as f32);
    for k in 0..tpl.len() {
        let (x, y) = (tpl.px[k] as f64, tpl.py[k] as f64);
        let qz = gm[6] * x + gm[7] * y + gm[8];
        if qz <= 0.0 {
            continue;
        }
        let (wx, wy) = (
            (gm[0] * x + gm[1] * y + gm[2]) / qz,
            (gm[3] * x + gm[4] * y + gm[5]) / qz,
        );
        let Some((iw, ix, iy)) = image.sample_with_gradient(wx, wy) else {
            continue;
        };
        let jx = match method {
            Method::InverseCompositional => tpl.gtj[k],
            Method::Esm => {
                // ∇(I∘w) in reference pixels: ∇I · ∂w/∂p*.
                let gx = ((ix as f64 * (gm[0] - wx * gm[6]) + iy as f64 * (gm[3] - wy * gm[6]))
                    / qz) as f32;
                let gy = ((ix as f64 * (gm[1] - wx * gm[7]) + iy as f64 * (gm[4] - wy * gm[7]))
                    / qz) as f32;
                let cur = super::sl3::gradient_times_jacobian(gx, gy, tpl.u[k], tpl.v[k]);
                let half = 0.5 * alpha * tpl.scale;
                std::array::from_fn(|i| half * cur[i] + 0.5 * tpl.gtj[k][i])
            }
        };
        let mut row = [0.0f32; N];
        row[..DOF].copy_from_slice(&jx);
        row[DOF] = iw;
        row[DOF + 1] = 1.0;
        scratch.j.push(row);
        scratch.r.push(alpha * iw + beta - tpl.t[k]);
    }
    scratch.r.len()
}

/// The robust scale σ = max(1.4826 · median |r|, σ_min).
fn robust_scale(scratch: &mut Scratch, min_scale: f64) -> f64 {
    scratch.abs.clear();
    scratch.abs.extend(scratch.r.iter().map(|r| r.abs()));
    let mid = scratch.abs.len() / 2;
    let (_, m, _) = scratch.abs.select_nth_unstable_by(mid, f32::total_cmp);
    (1.4826 * *m as f64).max(min_scale)
}

/// The weight of a residual and whether it counts as an inlier.
#[inline]
fn weight(robust: Robust, r: f64, sigma: f64) -> (f64, bool) {
    match robust {
        Robust::None => (1.0, true),
        Robust::Huber => {
            let c = 1.345 * sigma;
            if r.abs() <= c {
                (1.0, true)
            } else {
                (c / r.abs(), false)
            }
        }
        Robust::Tukey => {
            let c = 4.685 * sigma;
            let z = r / c;
            if z.abs() < 1.0 {
                let a = 1.0 - z * z;
                (a * a, true)
            } else {
                (0.0, false)
            }
        }
    }
}

/// Jᵀ W J (upper triangle filled, then mirrored), Jᵀ W r, the inlier count and the
/// weighted RMS.
fn normal_equations(
    scratch: &mut Scratch,
    config: &DirectConfig,
) -> (SMatrix<f64, N, N>, SVector<f64, N>, usize, f64) {
    let sigma = robust_scale(scratch, config.min_scale);
    let mut h = [[0.0f64; N]; N];
    let mut b = [0.0f64; N];
    let (mut inliers, mut wsum, mut wr2) = (0usize, 0.0f64, 0.0f64);
    for (row, &r) in scratch.j.iter().zip(&scratch.r) {
        let (w, inlier) = weight(config.robust, r as f64, sigma);
        inliers += inlier as usize;
        if w == 0.0 {
            continue;
        }
        wsum += w;
        wr2 += w * (r as f64) * (r as f64);
        let wf = w as f32;
        for i in 0..N {
            let wi = (wf * row[i]) as f64;
            b[i] += wi * r as f64;
            for k in i..N {
                h[i][k] += wi * row[k] as f64;
            }
        }
    }
    let hm = SMatrix::<f64, N, N>::from_fn(|i, k| if i <= k { h[i][k] } else { h[k][i] });
    let rms = if wsum > 0.0 {
        (wr2 / wsum).sqrt()
    } else {
        f64::INFINITY
    };
    (hm, SVector::<f64, N>::from(b), inliers, rms)
}

/// δ = −H⁻¹ b (Cholesky), over the warp parameters alone when gain and bias are fixed;
/// `None` when H is singular or the result not finite.
fn solve(h: &SMatrix<f64, N, N>, b: &SVector<f64, N>, gain_bias: bool) -> Option<SVector<f64, N>> {
    let delta = if gain_bias {
        h.cholesky()?.solve(&(-b))
    } else {
        let hx = h.fixed_slice::<DOF, DOF>(0, 0).into_owned();
        let bx = b.fixed_rows::<DOF>(0).into_owned();
        let dx = hx.cholesky()?.solve(&(-bx));
        SVector::<f64, N>::from_fn(|i, _| if i < DOF { dx[i] } else { 0.0 })
    };
    delta.iter().all(|v| v.is_finite()).then_some(delta)
}
