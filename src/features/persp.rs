//! Plane-to-image homography (normalised DLT) and the perspective bias of disc centroids.
//!
//! The image of a circle under a homography H is an ellipse, and the centroid of the image
//! of a filled disc is the centre of that ellipse, which is **not** the image of the circle's
//! centre (perspective bias, up to ~0.1 px for the reference target at 40° tilt). With the
//! conic C of the circle, the image conic is C' = H⁻ᵀ C H⁻¹ and its centre solves
//! C'₂ₓ₂ x = −c'. [`disc_centroid_bias`] returns centre(H(disc)) − H(centre), computed in
//! closed form this way.

use crate::camera::{Distortion, Intrinsics};
use crate::homography::{estimate_projective, EstimateOptions};
use crate::na::{Matrix3, Point2, Vector2, Vector3};

/// Homography H with `dst ~ H src` from ≥ 4 correspondences: the crate's estimator
/// ([`crate::homography::estimate_projective`]: Hartley-normalised DLT or exact 4-point
/// solution, LM refinement for N > 4). `None` when degenerate (collinear, repeated,
/// non-finite).
pub fn fit_homography(src: &[Point2<f64>], dst: &[Point2<f64>]) -> Option<Matrix3<f64>> {
    estimate_projective(src, dst, &EstimateOptions::default())
        .ok()
        .map(|h| h.g)
}

/// Apply a homography to a point; `None` at infinity.
pub fn apply(h: &Matrix3<f64>, p: &Point2<f64>) -> Option<Point2<f64>> {
    let q = h * Vector3::new(p.x, p.y, 1.0);
    (q.z.abs() > 1e-12).then(|| Point2::new(q.x / q.z, q.y / q.z))
}

/// Centre of the image (under `h`) of the circle of centre `c`, radius `r`: the centroid of
/// the imaged disc. `None` when the image is not an ellipse (the circle crosses the
/// vanishing line).
pub fn imaged_disc_centroid(h: &Matrix3<f64>, c: &Point2<f64>, r: f64) -> Option<Point2<f64>> {
    let conic = Matrix3::new(
        1.0,
        0.0,
        -c.x,
        0.0,
        1.0,
        -c.y,
        -c.x,
        -c.y,
        c.x * c.x + c.y * c.y - r * r,
    );
    let hi = h.try_inverse()?;
    let ci = hi.transpose() * conic * hi;
    let a = ci.fixed_slice::<2, 2>(0, 0).into_owned();
    let b = Vector2::new(ci[(0, 2)], ci[(1, 2)]);
    // An ellipse has a definite 2 × 2 part.
    if a.determinant() <= 0.0 {
        return None;
    }
    let x = a.try_inverse()? * (-b);
    x.iter().all(|v| v.is_finite()).then(|| Point2::from(x))
}

/// Perspective bias centre(H(disc)) − H(centre) of a disc of centre `c` and radius `r`.
pub fn disc_centroid_bias(h: &Matrix3<f64>, c: &Point2<f64>, r: f64) -> Option<Vector2<f64>> {
    Some(imaged_disc_centroid(h, c, r)? - apply(h, c)?)
}

/// Vertices of the boundary polygon in [`distorted_disc_centroid`]: the centroid of the
/// inscribed polygon differs from the curve's by O(ρ (2π/n)²) times the variation of its
/// curvature, under 1e-4 px for a 20 px dot.
const LENS_POLYGON_VERTICES: usize = 720;

/// Centroid of the image of the disc of centre `c`, radius `r` (plane coordinates) seen
/// through the plane-to-ideal-pixel homography `h` and then the lens: each boundary point q
/// maps to A distort(A⁻¹ h q). The image is no longer a conic, so the centroid is the area
/// centroid of the mapped boundary polygon (Green's theorem: x̄ = Σ (xᵢ + xᵢ₊₁) cᵢ / 3 Σ cᵢ
/// with cᵢ = xᵢ yᵢ₊₁ − xᵢ₊₁ yᵢ). With no distortion it equals [`imaged_disc_centroid`].
/// `None` when a boundary point is at infinity or the polygon is degenerate.
pub fn distorted_disc_centroid(
    h: &Matrix3<f64>,
    c: &Point2<f64>,
    r: f64,
    intr: &Intrinsics,
    lens: &Distortion,
) -> Option<Point2<f64>> {
    let n = LENS_POLYGON_VERTICES;
    let mut pts = Vec::with_capacity(n);
    for k in 0..n {
        let t = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
        let ideal = apply(h, &Point2::new(c.x + r * t.cos(), c.y + r * t.sin()))?;
        let m = intr.normalized_of_pixel(&ideal);
        pts.push(intr.distorted_pixel_of_normalized(&m, lens));
    }
    let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let (p, q) = (pts[i], pts[(i + 1) % n]);
        let cr = p.x * q.y - q.x * p.y;
        a += cr;
        cx += (p.x + q.x) * cr;
        cy += (p.y + q.y) * cr;
    }
    let out = Point2::new(cx / (3.0 * a), cy / (3.0 * a));
    (a.abs() > 1e-12 && out.x.is_finite() && out.y.is_finite()).then_some(out)
}

/// Bias centroid − image of the centre of a disc seen through `h` and the lens (see
/// [`distorted_disc_centroid`]): what a distorted dot's raw centroid is off by.
pub fn distorted_disc_centroid_bias(
    h: &Matrix3<f64>,
    c: &Point2<f64>,
    r: f64,
    intr: &Intrinsics,
    lens: &Distortion,
) -> Option<Vector2<f64>> {
    let centre = intr.distorted_pixel_of_normalized(&intr.normalized_of_pixel(&apply(h, c)?), lens);
    Some(distorted_disc_centroid(h, c, r, intr, lens)? - centre)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_h() -> Matrix3<f64> {
        Matrix3::new(800.0, 30.0, 320.0, -20.0, 790.0, 240.0, 0.4, -0.3, 1.0)
    }

    #[test]
    fn dlt_recovers_a_homography() {
        let h = sample_h();
        let src: Vec<_> = [
            (-0.05, -0.05),
            (0.05, -0.05),
            (0.05, 0.05),
            (-0.05, 0.05),
            (0.0, 0.02),
        ]
        .iter()
        .map(|&(x, y)| Point2::new(x, y))
        .collect();
        let dst: Vec<_> = src.iter().map(|p| apply(&h, p).unwrap()).collect();
        let e = fit_homography(&src, &dst).unwrap();
        for p in &src {
            assert!((apply(&e, p).unwrap() - apply(&h, p).unwrap()).norm() < 1e-6);
        }
        let col: Vec<_> = (0..4)
            .map(|i| Point2::new(i as f64, 2.0 * i as f64))
            .collect();
        assert!(fit_homography(&col, &dst[..4]).is_none());
    }

    #[test]
    fn conic_centre_matches_polygon_centroid() {
        let h = sample_h();
        let c = Point2::new(0.03, -0.04);
        let r = 0.01;
        // Centroid of the imaged polygon with many vertices.
        let n = 4000;
        let pts: Vec<_> = (0..n)
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                apply(&h, &Point2::new(c.x + r * t.cos(), c.y + r * t.sin())).unwrap()
            })
            .collect();
        let (mut a, mut cx, mut cy) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let (p, q) = (pts[i], pts[(i + 1) % n]);
            let cr = p.x * q.y - q.x * p.y;
            a += cr;
            cx += (p.x + q.x) * cr;
            cy += (p.y + q.y) * cr;
        }
        let poly = Point2::new(cx / (3.0 * a), cy / (3.0 * a));
        let conic = imaged_disc_centroid(&h, &c, r).unwrap();
        assert!((poly - conic).norm() < 1e-6, "{poly} vs {conic}");
        let bias = disc_centroid_bias(&h, &c, r).unwrap();
        assert!(bias.norm() > 1e-3, "this homography has a visible bias");
    }

    /// The boundary polygon agrees with the conic centre without a lens, and under a lens
    /// with an area integral (midpoint rule in polar coordinates, each sample weighted by the
    /// Jacobian determinant of plane → distorted pixel, taken by central differences).
    #[test]
    fn distorted_disc_centroid_matches_closed_form_and_area_integral() {
        let intr = Intrinsics::centered(800.0, 640, 480);
        let h =
            intr.matrix() * Matrix3::new(0.9, 0.1, 0.08, -0.05, 0.95, -0.06, 0.3, -0.2, 0.5) / 0.5;
        let c = Point2::new(0.03, -0.04);
        let r = 0.01;
        let none = Distortion::default();
        let poly = distorted_disc_centroid(&h, &c, r, &intr, &none).unwrap();
        let conic = imaged_disc_centroid(&h, &c, r).unwrap();
        assert!((poly - conic).norm() < 1e-4, "{poly} vs {conic}");
        let lens = Distortion {
            k1: -0.25,
            k2: 0.1,
            p1: 1e-3,
            p2: -2e-3,
        };
        let map = |q: Point2<f64>| {
            let m = intr.normalized_of_pixel(&apply(&h, &q).unwrap());
            intr.distorted_pixel_of_normalized(&m, &lens)
        };
        let (nr, nt, e) = (300, 600, 1e-7);
        let (mut w_sum, mut x_sum) = (0.0, Vector2::zeros());
        for i in 0..nr {
            let rho = r * (i as f64 + 0.5) / nr as f64;
            for k in 0..nt {
                let t = 2.0 * std::f64::consts::PI * (k as f64 + 0.5) / nt as f64;
                let q = Point2::new(c.x + rho * t.cos(), c.y + rho * t.sin());
                let dx =
                    (map(q + Vector2::new(e, 0.0)) - map(q - Vector2::new(e, 0.0))) / (2.0 * e);
                let dy =
                    (map(q + Vector2::new(0.0, e)) - map(q - Vector2::new(0.0, e))) / (2.0 * e);
                let w = (dx.x * dy.y - dx.y * dy.x).abs() * rho;
                w_sum += w;
                x_sum += w * map(q).coords;
            }
        }
        let area = Point2::from(x_sum / w_sum);
        let poly = distorted_disc_centroid(&h, &c, r, &intr, &lens).unwrap();
        let bias = distorted_disc_centroid_bias(&h, &c, r, &intr, &lens).unwrap();
        assert!((poly - area).norm() < 1e-3, "{poly} vs {area}");
        assert!(bias.norm() > 1e-2, "a visible bias: {bias}");
        // The lens changes the bias (else the pinhole correction would do).
        let pinhole_bias = disc_centroid_bias(&h, &c, r).unwrap();
        assert!(
            (bias - pinhole_bias).norm() > 1e-3,
            "{bias} vs {pinhole_bias}"
        );
    }
}
