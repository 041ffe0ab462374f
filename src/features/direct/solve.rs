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

use super::lens::PixelMap;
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

/// Columns of J stored per pixel (structure of arrays): the 8 warp parameters and the gain;
/// the bias column is all ones and is not stored.
const STORED: usize = DOF + 1;

/// Buffers reused from iteration to iteration and frame to frame.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    /// Residuals r, one per template pixel inside the image.
    r: Vec<f32>,
    /// The stored columns of J, each aligned with `r`.
    cols: [Vec<f32>; STORED],
    /// Robust weights w.
    w: Vec<f32>,
    /// The columns times the weights, w J_i.
    wcols: [Vec<f32>; STORED],
    /// |r| of the pixels the robust scale is taken from.
    abs: Vec<f32>,
}

/// One level's problem: the method, the level's template and current image, the lens,
/// the normalisation and the settings.
#[derive(Debug, Clone, Copy)]
pub struct Level<'a, M> {
    /// ESM or inverse compositional.
    pub method: Method,
    /// The template on this level.
    pub tpl: &'a LevelTemplate,
    /// This level of the current image's pyramid.
    pub image: &'a Gray,
    /// Ideal level-0 pixels → level-0 image pixels (the believed lens, or the identity).
    pub map: &'a M,
    /// The increments' normalisation.
    pub norm: &'a Normalisation,
    /// The settings.
    pub config: &'a DirectConfig,
    /// Stop when an increment moves the corners by less than this, level pixels.
    pub tolerance_px: f64,
}

/// Run the iterations of one level, refining `est`.
pub fn track_level<M: PixelMap>(
    lv: &Level<M>,
    est: &mut Estimate,
    scratch: &mut Scratch,
) -> LevelStats {
    let Level {
        tpl,
        norm,
        config,
        tolerance_px,
        ..
    } = *lv;
    let mut stats = LevelStats::default();
    let corners = template_corners(norm);
    let level_px = ((1u64 << tpl.level) as f64).recip();
    for _ in 0..config.max_iterations {
        let inside = linearise(lv, est, scratch);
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
        if displacement(&inc, &corners) * level_px < tolerance_px {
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

/// Residuals and Jacobian rows of the template pixels whose warp w(x\*) = D(G p\*) falls
/// inside the level's image; returns their count. The level-l image is sampled at
/// (D(G p\*) + ½)/2^l − ½, and ESM's current gradient with respect to p\* is
/// ∇I · ∂D/∂p · ∂(G p\*)/∂p\* (in grey levels per level pixel, as the template's).
fn linearise<M: PixelMap>(lv: &Level<M>, est: &Estimate, scratch: &mut Scratch) -> usize {
    match lv.method {
        Method::Esm => linearise_with::<M, true>(lv, est, scratch),
        Method::InverseCompositional => linearise_with::<M, false>(lv, est, scratch),
    }
}

/// [`linearise`] for ESM (`ESM` true) or inverse compositional.
fn linearise_with<M: PixelMap, const ESM: bool>(
    lv: &Level<M>,
    est: &Estimate,
    scratch: &mut Scratch,
) -> usize {
    let Level {
        tpl, image, map, ..
    } = *lv;
    let n = tpl.len();
    scratch.r.resize(n, 0.0);
    scratch.cols.iter_mut().for_each(|c| c.resize(n, 0.0));
    let [c0, c1, c2, c3, c4, c5, c6, c7, c8] = scratch.cols.each_mut().map(Vec::as_mut_slice);
    let cols = [c0, c1, c2, c3, c4, c5, c6, c7];
    let (res, gain_col) = (scratch.r.as_mut_slice(), c8);
    let gm: [f64; 9] = std::array::from_fn(|k| est.g[(k / 3, k % 3)]);
    let inv = ((1u64 << tpl.level) as f64).recip();
    let off = 0.5 * inv - 0.5;
    let (alpha, beta) = (est.gain as f32, est.bias as f32);
    let half = 0.5 * alpha * tpl.scale;
    let mut m = 0;
    for k in 0..n {
        let (x, y) = (tpl.px[k] as f64, tpl.py[k] as f64);
        let qz = gm[6] * x + gm[7] * y + gm[8];
        if !(qz > 0.0) {
            continue;
        }
        let iqz = qz.recip();
        let (wx, wy) = (
            (gm[0] * x + gm[1] * y + gm[2]) * iqz,
            (gm[3] * x + gm[4] * y + gm[5]) * iqz,
        );
        let Some((xd, local)) = map.forward([wx, wy]) else {
            continue;
        };
        let Some((iw, ix, iy)) = image.sample_with_gradient(xd[0] * inv + off, xd[1] * inv + off)
        else {
            continue;
        };
        let gtj = &tpl.gtj[k];
        if ESM {
            let [dx, dy] = map.pull(&local, [ix as f64, iy as f64]);
            // ∇(I∘w) with respect to p\*: the pulled gradient times ∂(G p\*)/∂p\*.
            let gx = ((dx * (gm[0] - wx * gm[6]) + dy * (gm[3] - wy * gm[6])) * iqz) as f32;
            let gy = ((dx * (gm[1] - wx * gm[7]) + dy * (gm[4] - wy * gm[7])) * iqz) as f32;
            let cur = super::sl3::gradient_times_jacobian(gx, gy, tpl.u[k], tpl.v[k]);
            for i in 0..DOF {
                cols[i][m] = half * cur[i] + 0.5 * gtj[i];
            }
        } else {
            for i in 0..DOF {
                cols[i][m] = gtj[i];
            }
        }
        gain_col[m] = iw;
        res[m] = alpha * iw + beta - tpl.t[k];
        m += 1;
    }
    scratch.r.truncate(m);
    scratch.cols.iter_mut().for_each(|c| c.truncate(m));
    m
}

/// Residuals the robust scale is taken from, at most: every k-th pixel beyond it (the
/// median of a thousand residuals is within a few per cent of the whole set's).
const SCALE_SAMPLES: usize = 1024;

/// The robust scale σ = max(1.4826 · median |r|, σ_min), the median over every k-th
/// residual, k = ⌈n / 1024⌉.
fn robust_scale(scratch: &mut Scratch, min_scale: f64) -> f64 {
    let step = scratch.r.len().div_ceil(SCALE_SAMPLES).max(1);
    scratch.abs.clear();
    scratch
        .abs
        .extend(scratch.r.iter().step_by(step).map(|r| r.abs()));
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

/// Products summed in `f32` lanes over a block before the block's sum joins an `f64`
/// total.
const BLOCK: usize = 256;

/// Σ aᵢ bᵢ: eight `f32` lanes per block of [`BLOCK`], blocks summed in `f64`.
#[inline]
fn dot(a: &[f32], b: &[f32]) -> f64 {
    let mut total = 0.0f64;
    for (ab, bb) in a.chunks(BLOCK).zip(b.chunks(BLOCK)) {
        let mut lanes = [0.0f32; 8];
        let (ac, bc) = (ab.chunks_exact(8), bb.chunks_exact(8));
        let tail: f32 = ac
            .remainder()
            .iter()
            .zip(bc.remainder())
            .map(|(x, y)| x * y)
            .sum();
        for (x, y) in ac.zip(bc) {
            for l in 0..8 {
                lanes[l] += x[l] * y[l];
            }
        }
        total += lanes.iter().map(|&v| v as f64).sum::<f64>() + tail as f64;
    }
    total
}

/// Σ aᵢ, as [`dot`] sums.
#[inline]
fn sum(a: &[f32]) -> f64 {
    let mut total = 0.0f64;
    for block in a.chunks(BLOCK) {
        let mut lanes = [0.0f32; 8];
        let chunks = block.chunks_exact(8);
        let tail: f32 = chunks.remainder().iter().sum();
        for x in chunks {
            for l in 0..8 {
                lanes[l] += x[l];
            }
        }
        total += lanes.iter().map(|&v| v as f64).sum::<f64>() + tail as f64;
    }
    total
}

/// Jᵀ W J, Jᵀ W r, the inlier count and the weighted RMS, J = [J_x, I_w, 1].
fn normal_equations(
    scratch: &mut Scratch,
    config: &DirectConfig,
) -> (SMatrix<f64, N, N>, SVector<f64, N>, usize, f64) {
    let sigma = robust_scale(scratch, config.min_scale);
    let (mut inliers, mut wsum, mut wr2, mut wr) = (0usize, 0.0f64, 0.0f64, 0.0f64);
    scratch.w.clear();
    for &r in &scratch.r {
        let (w, inlier) = weight(config.robust, r as f64, sigma);
        inliers += inlier as usize;
        wsum += w;
        wr += w * r as f64;
        wr2 += w * (r as f64) * (r as f64);
        scratch.w.push(w as f32);
    }
    for (wc, col) in scratch.wcols.iter_mut().zip(&scratch.cols) {
        wc.clear();
        wc.extend(scratch.w.iter().zip(col).map(|(w, c)| w * c));
    }
    let mut h = SMatrix::<f64, N, N>::zeros();
    let mut b = SVector::<f64, N>::zeros();
    for i in 0..STORED {
        let wc = &scratch.wcols[i];
        for k in i..STORED {
            h[(i, k)] = dot(wc, &scratch.cols[k]);
        }
        h[(i, N - 1)] = sum(wc);
        b[i] = dot(wc, &scratch.r);
    }
    h[(N - 1, N - 1)] = wsum;
    b[N - 1] = wr;
    let h = SMatrix::<f64, N, N>::from_fn(|i, k| if i <= k { h[(i, k)] } else { h[(k, i)] });
    let rms = if wsum > 0.0 {
        (wr2 / wsum).sqrt()
    } else {
        f64::INFINITY
    };
    (h, b, inliers, rms)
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

#[cfg(test)]
mod tests {
    use super::super::lens::Lens;
    use super::super::template::{build_levels, Region};
    use super::*;
    use crate::camera::{Distortion, Intrinsics};

    const A: f64 = 1.3;
    const B: f64 = -0.7;

    /// A grey ramp I(x, y) = A x + B y + 100 in level-0 pixels: bilinear sampling, central
    /// differences and every pyramid level reproduce it exactly (inside the image).
    fn ramp(p: [f64; 2]) -> f64 {
        A * p[0] + B * p[1] + 100.0
    }

    fn lens() -> Lens {
        Lens {
            intrinsics: Intrinsics {
                fx: 800.0,
                fy: 790.0,
                u0: 321.0,
                v0: 238.0,
                skew: 0.5,
                width: 640,
                height: 480,
            },
            distortion: Distortion {
                k1: -0.2,
                k2: 0.06,
                p1: 8e-4,
                p2: -5e-4,
            },
        }
    }

    fn norm() -> Normalisation {
        Normalisation {
            centre: Point2::new(318.0, 242.0),
            half_size: 210.0,
        }
    }

    /// ∂f(G K⁻¹ exp(x·A) K p)/∂xᵢ by central differences.
    fn numeric(g: &Matrix3<f64>, p: [f64; 2], f: impl Fn([f64; 2]) -> f64) -> [f64; DOF] {
        std::array::from_fn(|i| {
            let h = 1e-6;
            let at = |s: f64| {
                let mut x = [0.0; DOF];
                x[i] = s;
                let q = apply(
                    &(g * norm().increment(&x).unwrap()),
                    &Point2::new(p[0], p[1]),
                );
                let q = q.unwrap();
                f([q.x, q.y])
            };
            (at(h) - at(-h)) / (2.0 * h)
        })
    }

    /// ESM's current-image half of the Jacobian through the lens, on levels 0 and 1:
    /// ∂(α I(D(G K⁻¹ exp(x·A) K p\*)) + β)/∂x against central differences.
    #[test]
    fn the_warp_jacobian_through_the_lens_matches_finite_differences() {
        let l = lens();
        let image = Gray::from_fn(640, 480, |x, y| ramp([x as f64, y as f64]) as f32);
        let pyramid = image.pyramid(2);
        let g = Matrix3::new(1.04, 0.02, 9.0, -0.03, 0.98, -6.0, 3e-5, -2e-5, 1.0);
        let points = [
            [300.0f32, 220.0],
            [90.0, 60.0],
            [560.0, 410.0],
            [120.0, 380.0],
        ];
        for (level, img) in pyramid.iter().enumerate() {
            let scale = (norm().half_size / (1u64 << level) as f64) as f32;
            let tpl = LevelTemplate {
                level,
                px: points.iter().map(|p| p[0]).collect(),
                py: points.iter().map(|p| p[1]).collect(),
                u: points.iter().map(|p| (p[0] - 318.0) / 210.0).collect(),
                v: points.iter().map(|p| (p[1] - 242.0) / 210.0).collect(),
                t: vec![0.0; points.len()],
                gtj: vec![[0.0; DOF]; points.len()],
                scale,
                t_std: 1.0,
            };
            let config = DirectConfig::default();
            let lv = Level {
                method: Method::Esm,
                tpl: &tpl,
                image: img,
                map: &l,
                norm: &norm(),
                config: &config,
                tolerance_px: 0.01,
            };
            let est = Estimate {
                g,
                gain: 1.3,
                bias: 2.0,
            };
            let mut scratch = Scratch::default();
            assert_eq!(linearise(&lv, &est, &mut scratch), points.len());
            for (k, p) in points.iter().enumerate() {
                let p = [p[0] as f64, p[1] as f64];
                let f = |q: [f64; 2]| 1.3 * ramp(l.forward(q).unwrap().0) + 2.0;
                let q = apply(&g, &Point2::new(p[0], p[1])).unwrap();
                let r = scratch.r[k] as f64;
                assert!((r - f([q.x, q.y])).abs() < 2e-3, "level {level}: r {r}");
                let fd = numeric(&g, p, f);
                for (i, want) in fd.iter().enumerate() {
                    // The template's half is zero here: the row is half the image's.
                    let got = 2.0 * scratch.cols[i][k] as f64;
                    assert!(
                        (got - want).abs() < 1e-3 * (1.0 + want.abs()),
                        "level {level}, pixel {k}, parameter {i}: {got} vs {want}"
                    );
                }
            }
        }
    }

    /// The template's (inverse-compositional) Jacobian through the lens: ∇T · ∂D/∂p at
    /// p\* = U(x\*) times s J(u, v) against ∂T(D(K⁻¹ exp(x·A) K p\*))/∂x, levels 0 and 1.
    #[test]
    fn the_template_jacobian_through_the_lens_matches_finite_differences() {
        let l = lens();
        let reference = Gray::from_fn(640, 480, |x, y| ramp([x as f64, y as f64]) as f32);
        let region = Region {
            vertices: vec![
                Point2::new(60.0, 50.0),
                Point2::new(580.0, 50.0),
                Point2::new(580.0, 430.0),
                Point2::new(60.0, 430.0),
            ],
        };
        let config = DirectConfig {
            levels: 2,
            ..DirectConfig::default()
        };
        let levels = build_levels(&reference, &region, &norm(), &config, &l).unwrap();
        assert_eq!(levels.len(), 2);
        for tpl in &levels {
            for k in (0..tpl.len()).step_by(tpl.len() / 7) {
                let p = [tpl.px[k] as f64, tpl.py[k] as f64];
                // T at the template pixel is the ramp at x* = D(p*).
                let x = l.forward(p).unwrap().0;
                assert!((tpl.t[k] as f64 - ramp(x)).abs() < 1e-3 * (1u64 << tpl.level) as f64);
                let fd = numeric(&Matrix3::identity(), p, |q| ramp(l.forward(q).unwrap().0));
                for (i, want) in fd.iter().enumerate() {
                    let got = tpl.gtj[k][i] as f64;
                    assert!(
                        (got - want).abs() < 1e-3 * (1.0 + want.abs()),
                        "level {}, pixel {k}, parameter {i}: {got} vs {want}",
                        tpl.level
                    );
                }
            }
        }
    }
}
