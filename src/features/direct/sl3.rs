//! The SL(3) warp of the direct trackers: the 8 generators of its Lie algebra, the
//! exponential, and the warp's Jacobian.
//!
//! Increments act in normalised reference coordinates q = K p* (the template's centre at
//! the origin, its half-size 1), so that the 8 parameters have comparable scales:
//! G ← G K⁻¹ exp(Σ xᵢ Aᵢ) K. The generators (Benhimane & Malis) are
//! A₁ = e₁₃, A₂ = e₂₃ (translations), A₃ = e₁₂, A₄ = e₂₁ (shears), A₅ = e₁₁ − e₂₂,
//! A₆ = e₂₂ − e₃₃ (scalings), A₇ = e₃₁, A₈ = e₃₂ (perspective). At q = (u, v, 1), the image
//! of q under exp(x·A) moves, to first order, by J(u, v) x with
//! J = [[1, 0, v, 0, u, u, −u², −uv], [0, 1, 0, u, −v, 2v, −uv, −v²]].

use crate::na::{Matrix3, Point2, Vector3};

/// Number of warp parameters (dim sl(3)).
pub const DOF: usize = 8;

/// Σ xᵢ Aᵢ, a traceless 3 × 3 matrix.
pub fn hat(x: &[f64; DOF]) -> Matrix3<f64> {
    Matrix3::new(x[4], x[2], x[0], x[3], x[5] - x[4], x[1], x[6], x[7], -x[5])
}

/// The matrix exponential by scaling and squaring of a degree-10 Taylor series; `None`
/// when `m` is not finite or too large to be a warp increment (‖m‖_F > 2⁴⁰).
pub fn expm(m: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let norm = m.norm();
    if !norm.is_finite() || norm > 2f64.powi(40) {
        return None;
    }
    let squarings = if norm > 0.25 {
        (norm / 0.25).log2().ceil() as i32
    } else {
        0
    };
    let a = m / 2f64.powi(squarings);
    let mut term: Matrix3<f64> = Matrix3::identity();
    let mut sum: Matrix3<f64> = Matrix3::identity();
    for k in 1..=10 {
        term = term * a / k as f64;
        sum += term;
    }
    for _ in 0..squarings {
        sum = sum * sum;
    }
    sum.iter().all(|v| v.is_finite()).then_some(sum)
}

/// The normalisation q = K p of reference pixels: centre `c`, half-size `s` (pixels).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Normalisation {
    /// Centre of the template, level-0 reference pixels.
    pub centre: Point2<f64>,
    /// Half of the template's larger side, level-0 pixels.
    pub half_size: f64,
}

impl Normalisation {
    /// K = [[1/s, 0, −c_x/s], [0, 1/s, −c_y/s], [0, 0, 1]].
    pub fn k(&self) -> Matrix3<f64> {
        let s = self.half_size;
        Matrix3::new(
            1.0 / s,
            0.0,
            -self.centre.x / s,
            0.0,
            1.0 / s,
            -self.centre.y / s,
            0.0,
            0.0,
            1.0,
        )
    }

    /// K⁻¹.
    pub fn k_inv(&self) -> Matrix3<f64> {
        let s = self.half_size;
        Matrix3::new(s, 0.0, self.centre.x, 0.0, s, self.centre.y, 0.0, 0.0, 1.0)
    }

    /// The increment K⁻¹ exp(x·A) K in reference pixels, or `None` (see [`expm`]).
    pub fn increment(&self, x: &[f64; DOF]) -> Option<Matrix3<f64>> {
        expm(&hat(x)).map(|e| self.k_inv() * e * self.k())
    }

    /// Normalised coordinates (u, v) of a level-0 reference pixel.
    pub fn normalise(&self, p: &Point2<f64>) -> (f64, f64) {
        (
            (p.x - self.centre.x) / self.half_size,
            (p.y - self.centre.y) / self.half_size,
        )
    }
}

/// The row vector g · J(u, v) for an image gradient g = (g_x, g_y) (see the module doc):
/// how a grey level at the warped point changes with each parameter, before the scale of
/// the level's pixels.
#[inline]
pub fn gradient_times_jacobian(gx: f32, gy: f32, u: f32, v: f32) -> [f32; DOF] {
    let radial = gx * u + gy * v;
    [
        gx,
        gy,
        gx * v,
        gy * u,
        gx * u - gy * v,
        gx * u + 2.0 * gy * v,
        -u * radial,
        -v * radial,
    ]
}

/// The homography `g` applied to a pixel, `None` when the point maps to or behind the
/// line at infinity (third coordinate ≤ 0 or not finite).
#[inline]
pub fn apply(g: &Matrix3<f64>, p: &Point2<f64>) -> Option<Point2<f64>> {
    let q = g * Vector3::new(p.x, p.y, 1.0);
    (q.z > 0.0 && q.z.is_finite()).then(|| Point2::new(q.x / q.z, q.y / q.z))
}

/// The 2 × 8 Jacobian ∂(G K⁻¹ exp(x·A) K p)/∂x at x = 0, in pixels of the current image
/// per unit parameter: the derivative of the homography at p* = p times s J(u, v).
/// `None` where [`apply`] is.
pub fn warp_jacobian(
    g: &Matrix3<f64>,
    n: &Normalisation,
    p: &Point2<f64>,
) -> Option<[[f64; DOF]; 2]> {
    let q = g * Vector3::new(p.x, p.y, 1.0);
    let w = apply(g, p)?;
    let d = [
        [
            (g[(0, 0)] - w.x * g[(2, 0)]) / q.z,
            (g[(0, 1)] - w.x * g[(2, 1)]) / q.z,
        ],
        [
            (g[(1, 0)] - w.y * g[(2, 0)]) / q.z,
            (g[(1, 1)] - w.y * g[(2, 1)]) / q.z,
        ],
    ];
    let (u, v) = n.normalise(p);
    let rows = [
        [1.0, 0.0, v, 0.0, u, u, -u * u, -u * v],
        [0.0, 1.0, 0.0, u, -v, 2.0 * v, -u * v, -v * v],
    ];
    let mut out = [[0.0; DOF]; 2];
    for (r, row) in out.iter_mut().enumerate() {
        for (i, o) in row.iter_mut().enumerate() {
            *o = n.half_size * (d[r][0] * rows[0][i] + d[r][1] * rows[1][i]);
        }
    }
    Some(out)
}

/// G scaled to det G = 1 (an element of SL(3)); `None` when G is not finite or singular.
pub fn to_sl3(g: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let det = g.determinant();
    if !det.is_finite() || det.abs() < 1e-300 {
        return None;
    }
    let out = g / det.cbrt();
    out.iter().all(|v| v.is_finite()).then_some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn norm() -> Normalisation {
        Normalisation {
            centre: Point2::new(320.0, 240.0),
            half_size: 200.0,
        }
    }

    #[test]
    fn exponential_matches_a_closed_form_and_has_unit_determinant() {
        // exp of a translation generator: the identity plus the generator.
        let e = expm(&hat(&[0.3, -0.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])).unwrap();
        let want = Matrix3::new(1.0, 0.0, 0.3, 0.0, 1.0, -0.2, 0.0, 0.0, 1.0);
        assert!((e - want).norm() < 1e-14);
        // exp of a diagonal scaling: the diagonal exponentials.
        let e = expm(&hat(&[0.0, 0.0, 0.0, 0.0, 0.7, 0.2, 0.0, 0.0])).unwrap();
        let want = Matrix3::from_diagonal(&Vector3::new(
            0.7f64.exp(),
            (-0.5f64).exp(),
            (-0.2f64).exp(),
        ));
        assert!((e - want).norm() < 1e-12, "{e}");
        // A general element: det = exp(trace) = 1, and exp(−m) is its inverse.
        let x = [0.4, -0.3, 0.2, -0.1, 0.5, -0.6, 0.3, 0.2];
        let e = expm(&hat(&x)).unwrap();
        assert!((e.determinant() - 1.0).abs() < 1e-12);
        let back = expm(&(-hat(&x))).unwrap();
        assert!((e * back - Matrix3::identity()).norm() < 1e-12);
        assert!(expm(&Matrix3::from_element(f64::NAN)).is_none());
    }

    /// ∂(G K⁻¹ exp(x·A) K p)/∂x against central differences.
    #[test]
    fn warp_jacobian_matches_finite_differences() {
        let n = norm();
        let g = Matrix3::new(1.05, 0.03, 12.0, -0.02, 0.97, -7.0, 2e-5, -3e-5, 1.0);
        for p in [
            Point2::new(300.0, 200.0),
            Point2::new(510.0, 90.0),
            Point2::new(100.0, 400.0),
        ] {
            let j = warp_jacobian(&g, &n, &p).unwrap();
            for i in 0..DOF {
                let h = 1e-6;
                let mut xp = [0.0; DOF];
                xp[i] = h;
                let mut xm = [0.0; DOF];
                xm[i] = -h;
                let fp = apply(&(g * n.increment(&xp).unwrap()), &p).unwrap();
                let fm = apply(&(g * n.increment(&xm).unwrap()), &p).unwrap();
                let fd = (fp - fm) / (2.0 * h);
                for r in 0..2 {
                    assert!(
                        (fd[r] - j[r][i]).abs() < 1e-4 * (1.0 + fd[r].abs()),
                        "parameter {i}, row {r}: {} vs {}",
                        fd[r],
                        j[r][i]
                    );
                }
            }
            // The gradient form agrees with the matrix at G = I.
            let ji = warp_jacobian(&Matrix3::identity(), &n, &p).unwrap();
            let (u, v) = n.normalise(&p);
            let gj = gradient_times_jacobian(0.7, -1.3, u as f32, v as f32);
            for i in 0..DOF {
                let want = 0.7 * ji[0][i] - 1.3 * ji[1][i];
                assert!((gj[i] as f64 * n.half_size - want).abs() < 1e-3 * (1.0 + want.abs()));
            }
        }
    }

    #[test]
    fn sl3_scaling_and_degenerate_homographies() {
        let g = Matrix3::new(2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0);
        assert!((to_sl3(&g).unwrap() - Matrix3::identity()).norm() < 1e-12);
        assert!(to_sl3(&Matrix3::zeros()).is_none());
        assert!(to_sl3(&Matrix3::from_element(f64::INFINITY)).is_none());
        let behind = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0);
        assert!(apply(&behind, &Point2::new(1.0, 2.0)).is_none());
    }
}
