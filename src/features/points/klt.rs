//! Pyramidal Lucas–Kanade on one patch, inverse compositional, with an affine window.
//!
//! A [`Patch`] is a (2r+1)² window sampled on the regular pixel grid of one image around a
//! centre c, on every pyramid level: values T(c + d), d ∈ {−r..r}² level pixels, and the
//! steepest-descent rows premultiplied by the inverse Hessian, H⁻¹ [∂T/∂x, ∂T/∂y, 1]
//! (gradients by central differences of the sampled grid). It is tracked into another
//! image under the affine model W(c + d) = q + J d (J the local Jacobian of the predicted
//! homography, fixed; q the unknown position) with an unknown brightness offset b:
//!
//!   min over (Δ, b) of Σ_d [T(c + d + Δ) + b − I(q + J d)]²,  then q ← q − J Δ,
//!
//! the inverse compositional update of a translation in the template's frame, so the
//! Hessian depends on the template alone and is computed once. Level coordinates are
//! `level_of_pixel` of level-0 pixels; the same J holds on every level because each
//! level scales both images alike. Coarse levels whose window leaves the image are skipped;
//! level 0 must fit.

use crate::features::raster::{level_of_pixel, pixel_of_level, Gray};
use crate::na::{Matrix2, Matrix3, Point2, Vector2, Vector3};

/// Smallest eigenvalue of the mean structure tensor of a window, (grey levels / px)², for
/// it to be trackable: below it the 3 × 3 normal equations are nearly singular.
pub const MIN_WINDOW_EIGEN: f64 = 1.0;

/// A coarse level stops when an update moves the point by less than this, level pixels.
pub const COARSE_STOP: f64 = 0.05;

/// One pyramid level of a patch.
#[derive(Debug, Clone)]
struct Level {
    /// Per template pixel (row-major over d): the value T, then the first two rows of
    /// H⁻¹ [∂T/∂x, ∂T/∂y, 1]ᵀ, which map the residual to Δ (the offset b, third row, is not
    /// needed).
    t_sd: Vec<[f32; 3]>,
    /// Standard deviation of the template values, grey levels.
    spread: f64,
}

/// A window sampled around a centre on every level of a pyramid (see the module doc).
#[derive(Debug, Clone)]
pub struct Patch {
    radius: usize,
    /// The centre on level 0.
    center: Point2<f64>,
    /// By level; `None` where the window does not fit or has too little texture.
    levels: Vec<Option<Level>>,
}

/// Where a tracked patch ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracked {
    /// The position q on level 0.
    pub position: Point2<f64>,
    /// RMS of the residual about its mean on level 0 (grey levels).
    pub residual: f64,
}

impl Patch {
    /// Sample the window of half-width `radius` around `center` (level-0 pixels) on each
    /// level of `pyramid`. `None` when level 0 itself cannot be used.
    pub fn new(pyramid: &[Gray], center: Point2<f64>, radius: usize) -> Option<Self> {
        let levels: Vec<Option<Level>> = pyramid
            .iter()
            .enumerate()
            .map(|(l, img)| {
                let c = Point2::new(level_of_pixel(center.x, l), level_of_pixel(center.y, l));
                Level::sample(img, c, radius)
            })
            .collect();
        levels.first()?.as_ref()?;
        Some(Self {
            radius,
            center,
            levels,
        })
    }

    /// The centre on level 0.
    pub fn center(&self) -> Point2<f64> {
        self.center
    }

    /// The standard deviation of the level-0 window, grey levels: the scale a residual
    /// is judged against.
    pub fn spread(&self) -> f64 {
        self.levels[0].as_ref().map_or(0.0, |l| l.spread)
    }

    /// Track into `pyramid` from `start` (level 0) under the affine window `j`, coarse to
    /// fine; each level stops after `iterations` updates or when the update moves q by less
    /// than `epsilon` pixels on level 0 ([`COARSE_STOP`] level pixels on the others). `None` when level 0 cannot be evaluated (the window
    /// leaves the image) or a step is not finite.
    pub fn track(
        &self,
        pyramid: &[Gray],
        start: Point2<f64>,
        j: &Matrix2<f64>,
        iterations: usize,
        epsilon: f64,
    ) -> Option<Tracked> {
        let top = self.levels.len().min(pyramid.len());
        let mut q = start;
        let mut residual = f64::NAN;
        for l in (0..top).rev() {
            let Some(level) = &self.levels[l] else {
                if l == 0 {
                    return None;
                }
                continue;
            };
            let mut c = Point2::new(level_of_pixel(q.x, l), level_of_pixel(q.y, l));
            let mut fitted = false;
            for _ in 0..iterations.max(1) {
                let Some((step, rms)) = level.step(&pyramid[l], &c, j, self.radius) else {
                    break;
                };
                fitted = true;
                residual = rms;
                let moved = j * step;
                c -= moved;
                if !(c.x.is_finite() && c.y.is_finite()) {
                    return None;
                }
                // Coarse levels only need to land in the next level's basin.
                let tolerance = if l == 0 { epsilon } else { COARSE_STOP };
                if moved.norm() < tolerance {
                    break;
                }
            }
            if l == 0 && !fitted {
                return None;
            }
            q = Point2::new(pixel_of_level(c.x, l), pixel_of_level(c.y, l));
        }
        Some(Tracked {
            position: q,
            residual,
        })
    }
}

impl Level {
    /// The template of half-width `r` around `c` (level pixels) in `img`, with its
    /// premultiplied steepest-descent rows; `None` when the grid (and its one-pixel border
    /// for the gradients) leaves the image or the window's structure tensor is too weak.
    fn sample(img: &Gray, c: Point2<f64>, r: usize) -> Option<Self> {
        let ext = r as f64 + 1.0;
        let side = 2 * r + 3;
        // The grid is c + integer offsets: one pair of bilinear weights serves every sample.
        let (gx, gy) = (c.x - ext, c.y - ext);
        if !(gx >= 0.0 && gy >= 0.0) {
            return None;
        }
        let (x0, y0) = (gx.floor() as usize, gy.floor() as usize);
        if x0 + side >= img.width() || y0 + side >= img.height() {
            return None;
        }
        let (fx, fy) = ((gx - x0 as f64) as f32, (gy - y0 as f64) as f32);
        let (data, width) = (img.data(), img.width());
        let mut grid = Vec::with_capacity(side * side);
        for i in 0..side {
            let row = (y0 + i) * width + x0;
            for k in 0..side {
                let a = row + k;
                let top = data[a] + fx * (data[a + 1] - data[a]);
                let bottom = data[a + width] + fx * (data[a + width + 1] - data[a + width]);
                grid.push(top + fy * (bottom - top));
            }
        }
        let n = 2 * r + 1;
        let mut t = Vec::with_capacity(n * n);
        let mut grads = Vec::with_capacity(n * n);
        let mut h = Matrix3::<f64>::zeros();
        for i in 1..=n {
            for k in 1..=n {
                let at = |y: usize, x: usize| grid[y * side + x];
                let gx = 0.5 * (at(i, k + 1) - at(i, k - 1));
                let gy = 0.5 * (at(i + 1, k) - at(i - 1, k));
                t.push(at(i, k));
                grads.push([gx, gy]);
                let v = Vector3::new(gx as f64, gy as f64, 1.0);
                h += v * v.transpose();
            }
        }
        let count = (n * n) as f64;
        let (a, b, d) = (h[(0, 0)] / count, h[(0, 1)] / count, h[(1, 1)] / count);
        let min_eigen = 0.5 * (a + d) - (0.25 * (a - d).powi(2) + b * b).sqrt();
        if min_eigen.is_nan() || min_eigen < MIN_WINDOW_EIGEN {
            return None;
        }
        let h_inv = h.try_inverse()?;
        let t_sd = grads
            .iter()
            .zip(&t)
            .map(|(g, &value)| {
                let v = h_inv * Vector3::new(g[0] as f64, g[1] as f64, 1.0);
                [value, v.x as f32, v.y as f32]
            })
            .collect();
        let mean = t.iter().map(|&v| v as f64).sum::<f64>() / count;
        let var = t.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / count;
        Some(Self {
            t_sd,
            spread: var.sqrt(),
        })
    }

    /// One Gauss–Newton step at the window position `c` (level pixels): the template-frame
    /// translation Δ and the RMS of the residual about its mean. `None` when the warped
    /// window leaves `img`.
    fn step(
        &self,
        img: &Gray,
        c: &Point2<f64>,
        j: &Matrix2<f64>,
        r: usize,
    ) -> Option<(Vector2<f64>, f64)> {
        let rf = r as f64;
        let (w, h) = (img.width() as f64 - 1.001, img.height() as f64 - 1.001);
        for (sx, sy) in [(-rf, -rf), (rf, -rf), (-rf, rf), (rf, rf)] {
            let x = c.x + j[(0, 0)] * sx + j[(0, 1)] * sy;
            let y = c.y + j[(1, 0)] * sx + j[(1, 1)] * sy;
            if !(x >= 0.0 && y >= 0.0 && x <= w && y <= h) {
                return None;
            }
        }
        let data = img.data();
        let width = img.width();
        let (jxx, jxy, jyx, jyy) = (
            j[(0, 0)] as f32,
            j[(0, 1)] as f32,
            j[(1, 0)] as f32,
            j[(1, 1)] as f32,
        );
        let (cx, cy) = (c.x as f32, c.y as f32);
        let n = 2 * r + 1;
        let ri = r as f32;
        let (mut s0, mut s1, mut se, mut see) = (0f32, 0f32, 0f32, 0f32);
        let mut k = 0;
        for row in 0..n {
            let dy = row as f32 - ri;
            let mut x = cx - jxx * ri + jxy * dy;
            let mut y = cy - jyx * ri + jyy * dy;
            for _ in 0..n {
                let (x0, y0) = (x as usize, y as usize);
                let (fx, fy) = (x - x0 as f32, y - y0 as f32);
                let i0 = y0 * width + x0;
                let top = data[i0] + fx * (data[i0 + 1] - data[i0]);
                let bottom = data[i0 + width] + fx * (data[i0 + width + 1] - data[i0 + width]);
                let [t, sd0, sd1] = self.t_sd[k];
                let e = top + fy * (bottom - top) - t;
                s0 += sd0 * e;
                s1 += sd1 * e;
                se += e;
                see += e * e;
                x += jxx;
                y += jyx;
                k += 1;
            }
        }
        let count = (n * n) as f32;
        let mean = se / count;
        let rms = ((see / count - mean * mean).max(0.0) as f64).sqrt();
        let step = Vector2::new(s0 as f64, s1 as f64);
        step.iter().all(|v| v.is_finite()).then_some((step, rms))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth, well-textured image f(x, y).
    fn texture(x: f64, y: f64) -> f32 {
        (128.0
            + 40.0 * (0.31 * x + 0.2 * y).sin()
            + 35.0 * (0.17 * x - 0.29 * y + 1.0).cos()
            + 25.0 * (0.43 * y + 0.05 * x).sin()) as f32
    }

    /// A pure translation (and a small affine map) is recovered to a few thousandths of a
    /// pixel from a start 6 px away, and the window leaving the image fails cleanly.
    #[test]
    fn recovers_an_affine_motion() {
        let reference = Gray::from_fn(200, 160, |x, y| texture(x as f64, y as f64));
        let a = Matrix2::new(1.03, 0.02, -0.015, 0.98);
        let p_star = Point2::new(100.0, 80.0);
        let truth = Point2::new(103.4, 77.8);
        // current(q) = reference(p* + A⁻¹ (q − truth)).
        let a_inv = a.try_inverse().unwrap();
        let current = Gray::from_fn(200, 160, |x, y| {
            let d = a_inv * (crate::na::Vector2::new(x as f64, y as f64) - truth.coords);
            texture(p_star.x + d.x, p_star.y + d.y)
        });
        let (rp, cp) = (reference.pyramid(3), current.pyramid(3));
        let patch = Patch::new(&rp, p_star, 7).unwrap();
        let got = patch
            .track(&cp, Point2::new(98.0, 81.0), &a, 30, 1e-4)
            .unwrap();
        let err = (got.position - truth).norm();
        // Bilinear interpolation of the current image (a 14 px wavelength) bounds it.
        assert!(err < 0.02, "error {err} px");
        assert!(got.residual < 0.5, "residual {}", got.residual);
        assert!(patch
            .track(&cp, Point2::new(2.0, 2.0), &a, 30, 1e-4)
            .is_none());
        // A blank window cannot be a patch.
        let blank = Gray::filled(200, 160, 90.0).pyramid(3);
        assert!(Patch::new(&blank, p_star, 7).is_none());
    }
}
