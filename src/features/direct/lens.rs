//! The believed lens of the direct trackers: how a template pixel of the (distorted)
//! reference image reaches the (distorted) current image.
//!
//! G relates *ideal* pixels, those a pinhole camera of the believed intrinsics A would
//! see: p ∝ G p\*. The images are seen through the lens, so a template pixel x\* of the
//! reference image maps to the current image by
//!
//!   w(x\*) = D(G · U(x\*)),  U(x) = A undistort(A⁻¹ x),  D(p) = A distort(A⁻¹ p)
//!
//! ([`crate::camera::Distortion`]). U(x\*) is fixed per template pixel and computed once;
//! D and its Jacobian are evaluated at each warped point. The chain rule gives the image
//! gradient with respect to the ideal point: ∇_p I(D(p)) = ∇I(x) · ∂D/∂p, with
//! ∂D/∂p = A₂ J_d(A⁻¹ p) A₂⁻¹ (A₂ the upper-left 2 × 2 of A, J_d the Jacobian of `distort`).
//! Without a lens (D the identity) the same code runs through [`Pinhole`].

use crate::camera::{Distortion, Intrinsics};
use crate::na::{Point2, Vector3};

/// How ideal level-0 pixels reach the image: the identity ([`Pinhole`]) or through a
/// believed lens ([`Lens`]).
pub trait PixelMap {
    /// What the chain rule needs at a mapped point (∂D/∂p for a lens, nothing otherwise).
    type Local: Copy;

    /// The image pixel of the ideal pixel `p` and the local derivative there; `None` when
    /// the result is not finite.
    fn forward(&self, p: [f64; 2]) -> Option<([f64; 2], Self::Local)>;

    /// A gradient with respect to the image pixel, pulled back to the ideal pixel:
    /// g · ∂D/∂p.
    fn pull(&self, local: &Self::Local, g: [f64; 2]) -> [f64; 2];

    /// The ideal pixel of an image pixel, U(x); `None` where the lens cannot be inverted.
    fn backward(&self, x: &Point2<f64>) -> Option<Point2<f64>>;
}

/// No lens: image pixels are ideal pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pinhole;

impl PixelMap for Pinhole {
    type Local = ();

    #[inline]
    fn forward(&self, p: [f64; 2]) -> Option<([f64; 2], ())> {
        Some((p, ()))
    }

    #[inline]
    fn pull(&self, _: &(), g: [f64; 2]) -> [f64; 2] {
        g
    }

    #[inline]
    fn backward(&self, x: &Point2<f64>) -> Option<Point2<f64>> {
        Some(*x)
    }
}

/// A believed lens: intrinsics A and Brown–Conrady distortion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lens {
    /// The believed A.
    pub intrinsics: Intrinsics,
    /// The believed distortion (not all zero: a zero one is [`Pinhole`]).
    pub distortion: Distortion,
}

impl PixelMap for Lens {
    type Local = [[f64; 2]; 2];

    /// D(p) = A distort(A⁻¹ p) and ∂D/∂p = A₂ J_d A₂⁻¹.
    #[inline]
    fn forward(&self, p: [f64; 2]) -> Option<([f64; 2], [[f64; 2]; 2])> {
        let a = &self.intrinsics;
        let m = a.normalized_of_pixel(&Point2::new(p[0], p[1]));
        let (xd, yd) = self.distortion.distort(m.x, m.y);
        let x = a.pixel_of_normalized(&Vector3::new(xd, yd, 1.0));
        let [[j00, j01], [j10, j11]] = self.distortion.jacobian(m.x, m.y);
        // A₂ J_d: rows (fx j0· + s j1·, fy j1·); then times A₂⁻¹ = [[1/fx, −s/(fx fy)], [0, 1/fy]].
        let (fx, fy, s) = (a.fx, a.fy, a.skew);
        let aj = [
            [fx * j00 + s * j10, fx * j01 + s * j11],
            [fy * j10, fy * j11],
        ];
        let (i00, i01, i11) = (1.0 / fx, -s / (fx * fy), 1.0 / fy);
        let d = [
            [aj[0][0] * i00, aj[0][0] * i01 + aj[0][1] * i11],
            [aj[1][0] * i00, aj[1][0] * i01 + aj[1][1] * i11],
        ];
        let finite =
            x.x.is_finite() && x.y.is_finite() && d.iter().flatten().all(|v| v.is_finite());
        finite.then_some(([x.x, x.y], d))
    }

    #[inline]
    fn pull(&self, d: &[[f64; 2]; 2], g: [f64; 2]) -> [f64; 2] {
        [
            g[0] * d[0][0] + g[1] * d[1][0],
            g[0] * d[0][1] + g[1] * d[1][1],
        ]
    }

    fn backward(&self, x: &Point2<f64>) -> Option<Point2<f64>> {
        self.intrinsics.undistort_pixel(x, &self.distortion)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lens() -> Lens {
        Lens {
            intrinsics: Intrinsics {
                fx: 800.0,
                fy: 780.0,
                u0: 322.0,
                v0: 236.0,
                skew: 0.8,
                width: 640,
                height: 480,
            },
            distortion: Distortion {
                k1: -0.22,
                k2: 0.08,
                p1: 1e-3,
                p2: -6e-4,
            },
        }
    }

    /// ∂D/∂p against central differences of D, and U inverting D.
    #[test]
    fn lens_derivative_matches_finite_differences_and_backward_inverts() {
        let l = lens();
        let h = 1e-4;
        for p in [[320.0, 240.0], [20.0, 15.0], [610.0, 450.0], [100.0, 400.0]] {
            let (x, d) = l.forward(p).unwrap();
            for c in 0..2 {
                let (mut a, mut b) = (p, p);
                a[c] += h;
                b[c] -= h;
                let (xa, _) = l.forward(a).unwrap();
                let (xb, _) = l.forward(b).unwrap();
                for r in 0..2 {
                    let fd = (xa[r] - xb[r]) / (2.0 * h);
                    assert!(
                        (fd - d[r][c]).abs() < 1e-7,
                        "{p:?} ∂{r}/∂{c}: {fd} vs {}",
                        d[r][c]
                    );
                }
            }
            let back = l.backward(&Point2::new(x[0], x[1])).unwrap();
            assert!((back.x - p[0]).abs() < 1e-9 && (back.y - p[1]).abs() < 1e-9);
            // The pulled gradient is the gradient of I∘D for a linear I.
            let g = [0.7, -1.3];
            let pulled = l.pull(&d, g);
            let (xa, _) = l.forward([p[0] + h, p[1]]).unwrap();
            let (xb, _) = l.forward([p[0] - h, p[1]]).unwrap();
            let fd = (g[0] * (xa[0] - xb[0]) + g[1] * (xa[1] - xb[1])) / (2.0 * h);
            assert!((fd - pulled[0]).abs() < 1e-7);
        }
        assert_eq!(Pinhole.forward([3.0, 4.0]), Some(([3.0, 4.0], ())));
    }
}
