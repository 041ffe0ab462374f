//! Plane geometry the point tracker needs: a homography applied to a pixel and its local
//! Jacobian (the reference region is [`crate::features::front_end::Region`]).
//!
//! Pure math on pixels (pixel (0, 0) the centre of the top-left pixel).

use crate::na::{Matrix2, Matrix3, Point2, Vector3};

/// π(G p̃): the pixel `p` mapped through `g`, or `None` when it maps to (or behind) the
/// line at infinity (|w| ≤ 1e-12 or non-finite).
pub fn transfer(g: &Matrix3<f64>, p: &Point2<f64>) -> Option<Point2<f64>> {
    let x = g * Vector3::new(p.x, p.y, 1.0);
    let q = Point2::new(x.x / x.z, x.y / x.z);
    (x.z.abs() > 1e-12 && q.x.is_finite() && q.y.is_finite()).then_some(q)
}

/// The local Jacobian ∂π(G p̃)/∂p at `p`: with x = G p̃ and (u, v) = (x₁, x₂)/x₃,
/// ∂u/∂p_j = (G₀ⱼ − u G₂ⱼ)/x₃ and ∂v/∂p_j = (G₁ⱼ − v G₂ⱼ)/x₃ (j = 0, 1).
/// The affine model p + J d of G near p is what the patch tracker warps the reference
/// window with.
pub fn local_jacobian(g: &Matrix3<f64>, p: &Point2<f64>) -> Option<Matrix2<f64>> {
    let x = g * Vector3::new(p.x, p.y, 1.0);
    if x.z.abs() <= 1e-12 {
        return None;
    }
    let (u, v) = (x.x / x.z, x.y / x.z);
    let j = Matrix2::new(
        (g[(0, 0)] - u * g[(2, 0)]) / x.z,
        (g[(0, 1)] - u * g[(2, 1)]) / x.z,
        (g[(1, 0)] - v * g[(2, 0)]) / x.z,
        (g[(1, 1)] - v * g[(2, 1)]) / x.z,
    );
    j.iter().all(|e| e.is_finite()).then_some(j)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::features::front_end::Region;

    #[test]
    fn jacobian_matches_finite_differences() {
        let g = Matrix3::new(1.1, 0.05, 12.0, -0.03, 0.95, -7.0, 2e-4, -1e-4, 1.0);
        let p = Point2::new(200.0, 150.0);
        let j = local_jacobian(&g, &p).unwrap();
        let h = 1e-4;
        for c in 0..2 {
            let mut a = p;
            let mut b = p;
            a[c] += h;
            b[c] -= h;
            let d = (transfer(&g, &a).unwrap() - transfer(&g, &b).unwrap()) / (2.0 * h);
            assert!((d.x - j[(0, c)]).abs() < 1e-7 && (d.y - j[(1, c)]).abs() < 1e-7);
        }
        let at_infinity = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0);
        assert!(transfer(&at_infinity, &p).is_none());
        assert!(local_jacobian(&at_infinity, &p).is_none());
    }

    #[test]
    fn region_contains_with_margin() {
        let sq = [
            Point2::new(0.0, 0.0),
            Point2::new(10.0, 0.0),
            Point2::new(10.0, 10.0),
            Point2::new(0.0, 10.0),
        ];
        let r = Region::new(&sq).unwrap();
        assert!((r.area() - 100.0).abs() < 1e-12);
        assert!(r.contains(&Point2::new(5.0, 5.0), 4.9));
        assert!(!r.contains(&Point2::new(5.0, 5.0), 5.1));
        assert!(!r.contains(&Point2::new(11.0, 5.0), 0.0));
        assert!(Region::new(&sq[..2]).is_none());
        assert!(Region::new(&[sq[0], sq[1], Point2::new(20.0, 0.0)]).is_none());
    }
}
