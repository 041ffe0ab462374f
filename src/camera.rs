//! The pinhole camera: intrinsic matrix A, image size, projection and the pixel convention.
//!
//! Lens distortion is the Brown–Conrady model ([`Distortion`]) on normalised coordinates.
//!
//! Convention (docs/conventions.md): the optical frame has z forward, x right (u grows), y down (v grows);
//! pixel (0, 0) is the centre of the top-left pixel, so a pixel's centre has integer
//! coordinates and the image spans [−0.5, w − 0.5] × [−0.5, h − 0.5].

use crate::na::{Isometry3, Matrix3, Point2, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Errors of the camera model.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum CameraError {
    /// The intrinsic matrix is not invertible or has a non-finite or non-positive entry.
    #[error("invalid intrinsics: {0}")]
    InvalidIntrinsics(String),
}

/// Brown–Conrady lens distortion on normalised coordinates (x, y) = (X/Z, Y/Z), with
/// r² = x² + y²:
///
///   x_d = x (1 + k₁ r² + k₂ r⁴) + 2 p₁ x y + p₂ (r² + 2 x²)
///   y_d = y (1 + k₁ r² + k₂ r⁴) + p₁ (r² + 2 y²) + 2 p₂ x y
///
/// and the distorted pixel is A (x_d, y_d, 1). All zero is the ideal pinhole. Scenario files
/// write it as `[k1, k2, p1, p2]`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(from = "[f64; 4]", into = "[f64; 4]")]
pub struct Distortion {
    /// Radial coefficient of r².
    pub k1: f64,
    /// Radial coefficient of r⁴.
    pub k2: f64,
    /// First tangential coefficient.
    pub p1: f64,
    /// Second tangential coefficient.
    pub p2: f64,
}

impl From<[f64; 4]> for Distortion {
    fn from(c: [f64; 4]) -> Self {
        Self {
            k1: c[0],
            k2: c[1],
            p1: c[2],
            p2: c[3],
        }
    }
}

impl From<Distortion> for [f64; 4] {
    fn from(d: Distortion) -> Self {
        [d.k1, d.k2, d.p1, d.p2]
    }
}

impl Distortion {
    /// No distortion.
    pub fn is_zero(&self) -> bool {
        self.k1 == 0.0 && self.k2 == 0.0 && self.p1 == 0.0 && self.p2 == 0.0
    }

    /// Whether every coefficient is finite.
    pub fn is_finite(&self) -> bool {
        [self.k1, self.k2, self.p1, self.p2]
            .iter()
            .all(|v| v.is_finite())
    }

    /// Distorted normalised coordinates of ideal ones.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        (
            x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x),
            y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y,
        )
    }

    /// The 2×2 Jacobian ∂(x_d, y_d)/∂(x, y) as [[a, b], [c, d]].
    pub fn jacobian(&self, x: f64, y: f64) -> [[f64; 2]; 2] {
        let r2 = x * x + y * y;
        let radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2;
        // ∂radial/∂x = (2 k1 + 4 k2 r²) x
        let dr = 2.0 * self.k1 + 4.0 * self.k2 * r2;
        [
            [
                radial + x * dr * x + 2.0 * self.p1 * y + 6.0 * self.p2 * x,
                x * dr * y + 2.0 * self.p1 * x + 2.0 * self.p2 * y,
            ],
            [
                y * dr * x + 2.0 * self.p1 * x + 2.0 * self.p2 * y,
                radial + y * dr * y + 6.0 * self.p1 * y + 2.0 * self.p2 * x,
            ],
        ]
    }

    /// Ideal normalised coordinates of distorted ones: Newton's method on
    /// distort(x, y) = (x_d, y_d) from (x_d, y_d). `None` when it does not converge (far
    /// outside the field where the model is invertible).
    pub fn undistort(&self, xd: f64, yd: f64) -> Option<(f64, f64)> {
        if self.is_zero() {
            return Some((xd, yd));
        }
        let (mut x, mut y) = (xd, yd);
        for _ in 0..50 {
            let (fx, fy) = self.distort(x, y);
            let (ex, ey) = (fx - xd, fy - yd);
            if ex.abs() < 1e-15 && ey.abs() < 1e-15 {
                return Some((x, y));
            }
            let [[a, b], [c, d]] = self.jacobian(x, y);
            let det = a * d - b * c;
            if !(det.abs() > 1e-12) {
                return None;
            }
            x -= (d * ex - b * ey) / det;
            y -= (a * ey - c * ex) / det;
            if !(x.is_finite() && y.is_finite()) {
                return None;
            }
        }
        let (fx, fy) = self.distort(x, y);
        ((fx - xd).abs() < 1e-10 && (fy - yd).abs() < 1e-10).then_some((x, y))
    }
}

/// Camera intrinsics (the paper's A) and image size.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Intrinsics {
    /// Focal length along u, in pixels.
    pub fx: f64,
    /// Focal length along v, in pixels.
    pub fy: f64,
    /// Principal point u0, in pixels.
    pub u0: f64,
    /// Principal point v0, in pixels.
    pub v0: f64,
    /// Skew (usually 0).
    #[serde(default)]
    pub skew: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
}

/// `fx = 800, fy = 800, u0 = 319.5, v0 = 239.5, skew = 0, 640 × 480 px`.
impl std::fmt::Display for Intrinsics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "fx = {}, fy = {}, u0 = {}, v0 = {}, skew = {}, {} × {} px",
            self.fx, self.fy, self.u0, self.v0, self.skew, self.width, self.height
        )
    }
}

impl Intrinsics {
    /// A camera with square pixels, no skew and the principal point at the image centre.
    pub fn centered(f: f64, width: u32, height: u32) -> Self {
        Self {
            fx: f,
            fy: f,
            u0: (width as f64 - 1.0) / 2.0,
            v0: (height as f64 - 1.0) / 2.0,
            skew: 0.0,
            width,
            height,
        }
    }

    /// Check that A is usable (finite, positive focal lengths, non-zero size).
    pub fn validate(&self) -> Result<(), CameraError> {
        let named = [
            ("fx", self.fx),
            ("fy", self.fy),
            ("u0", self.u0),
            ("v0", self.v0),
            ("skew", self.skew),
        ];
        let bad: Vec<String> = named
            .iter()
            .filter(|(_, v)| !v.is_finite())
            .map(|(name, v)| format!("{name} = {v}"))
            .collect();
        if !bad.is_empty() {
            return Err(CameraError::InvalidIntrinsics(format!(
                "{} not finite ({self})",
                bad.join(", ")
            )));
        }
        if self.fx <= 0.0 || self.fy <= 0.0 {
            return Err(CameraError::InvalidIntrinsics(format!(
                "focal lengths must be positive (fx = {}, fy = {})",
                self.fx, self.fy
            )));
        }
        if self.width == 0 || self.height == 0 {
            return Err(CameraError::InvalidIntrinsics(format!(
                "image size must be non-zero ({}x{})",
                self.width, self.height
            )));
        }
        Ok(())
    }

    /// The intrinsic matrix A.
    pub fn matrix(&self) -> Matrix3<f64> {
        Matrix3::new(
            self.fx, self.skew, self.u0, 0.0, self.fy, self.v0, 0.0, 0.0, 1.0,
        )
    }

    /// A⁻¹ (closed form; A is upper triangular).
    pub fn inverse_matrix(&self) -> Matrix3<f64> {
        let (fx, fy, s, u0, v0) = (self.fx, self.fy, self.skew, self.u0, self.v0);
        Matrix3::new(
            1.0 / fx,
            -s / (fx * fy),
            (s * v0 - fy * u0) / (fx * fy),
            0.0,
            1.0 / fy,
            -v0 / fy,
            0.0,
            0.0,
            1.0,
        )
    }

    /// Pixel p = A m of the normalised coordinates m = (x/z, y/z, 1).
    pub fn pixel_of_normalized(&self, m: &Vector3<f64>) -> Point2<f64> {
        Point2::new(
            self.fx * m.x + self.skew * m.y + self.u0,
            self.fy * m.y + self.v0,
        )
    }

    /// Normalised coordinates m = A⁻¹ p of a pixel.
    pub fn normalized_of_pixel(&self, p: &Point2<f64>) -> Vector3<f64> {
        let y = (p.y - self.v0) / self.fy;
        let x = (p.x - self.u0 - self.skew * y) / self.fx;
        Vector3::new(x, y, 1.0)
    }

    /// The pixel of normalised coordinates seen through `lens`: A (distort(m)).
    pub fn distorted_pixel_of_normalized(
        &self,
        m: &Vector3<f64>,
        lens: &Distortion,
    ) -> Point2<f64> {
        let (xd, yd) = lens.distort(m.x, m.y);
        self.pixel_of_normalized(&Vector3::new(xd, yd, 1.0))
    }

    /// The ideal (undistorted) pixel of a pixel seen through `lens`, both with this A:
    /// A undistort(A⁻¹ p). `None` where the model cannot be inverted.
    pub fn undistort_pixel(&self, p: &Point2<f64>, lens: &Distortion) -> Option<Point2<f64>> {
        let md = self.normalized_of_pixel(p);
        let (x, y) = lens.undistort(md.x, md.y)?;
        Some(self.pixel_of_normalized(&Vector3::new(x, y, 1.0)))
    }

    /// Where `lens` folds the image, if anywhere: the first pixel, scanning every 16th
    /// row and column and both diagonals (a sample every 2 px, the image's border rows and
    /// columns included), at which the model cannot be inverted, its Jacobian
    /// ∂(x_d, y_d)/∂(x, y) has a determinant ≤ 0 (the image is folded over itself), or the
    /// ideal points stop advancing along the scanned line (they turn back). `None` when
    /// the lens maps the whole image one to one.
    pub fn lens_fold(&self, lens: &Distortion) -> Option<Point2<f64>> {
        if lens.is_zero() {
            return None;
        }
        let (w, h) = (self.width as f64 - 0.5, self.height as f64 - 0.5);
        let mut lines = vec![
            (Point2::new(-0.5, -0.5), Point2::new(w, h)),
            (Point2::new(w, -0.5), Point2::new(-0.5, h)),
        ];
        let every = |n: u32| {
            (0..n)
                .step_by(16)
                .map(f64::from)
                .chain([f64::from(n) - 1.0])
        };
        lines.extend(every(self.height).map(|v| (Point2::new(-0.5, v), Point2::new(w, v))));
        lines.extend(every(self.width).map(|u| (Point2::new(u, -0.5), Point2::new(u, h))));
        lines
            .into_iter()
            .find_map(|(a, b)| self.fold_along(lens, &a, &b))
    }

    /// The first pixel of the segment a → b (sampled every 2 px) where `lens` folds; see
    /// [`Intrinsics::lens_fold`].
    fn fold_along(
        &self,
        lens: &Distortion,
        a: &Point2<f64>,
        b: &Point2<f64>,
    ) -> Option<Point2<f64>> {
        let samples = ((b - a).norm() / 2.0).ceil().max(1.0) as usize;
        let along = self.normalized_of_pixel(b) - self.normalized_of_pixel(a);
        let mut previous: Option<(f64, f64)> = None;
        for i in 0..=samples {
            let p = a + (b - a) * (i as f64 / samples as f64);
            let md = self.normalized_of_pixel(&p);
            let Some((x, y)) = lens.undistort(md.x, md.y) else {
                return Some(p);
            };
            let [[j00, j01], [j10, j11]] = lens.jacobian(x, y);
            let turned =
                previous.is_some_and(|(px, py)| (x - px) * along.x + (y - py) * along.y <= 0.0);
            if j00 * j11 - j01 * j10 <= 0.0 || turned {
                return Some(p);
            }
            previous = Some((x, y));
        }
        None
    }

    /// Project a point given in the camera frame; `None` when it is not in front (z ≤ 0).
    pub fn project(&self, p_cam: &Point3<f64>) -> Option<Point2<f64>> {
        if p_cam.z.is_nan() || p_cam.z <= 0.0 || !p_cam.coords.iter().all(|v| v.is_finite()) {
            return None;
        }
        Some(self.pixel_of_normalized(&(p_cam.coords / p_cam.z)))
    }

    /// Project a world point seen from a camera whose optical frame has pose `t_wc`.
    pub fn project_world(&self, t_wc: &Isometry3<f64>, p_w: &Point3<f64>) -> Option<Point2<f64>> {
        self.project(&t_wc.inverse_transform_point(p_w))
    }

    /// True when the pixel lies inside the image, `margin` pixels away from its border.
    pub fn contains(&self, p: &Point2<f64>, margin: f64) -> bool {
        p.x >= -0.5 + margin
            && p.y >= -0.5 + margin
            && p.x <= self.width as f64 - 0.5 - margin
            && p.y <= self.height as f64 - 0.5 - margin
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A non-finite intrinsic is named with its value, the intrinsics written as a
    /// scenario has them (no Rust `Debug` text).
    #[test]
    fn a_non_finite_intrinsic_is_named() {
        let a = Intrinsics {
            fx: f64::NAN,
            ..Intrinsics::centered(800.0, 640, 480)
        };
        let e = a.validate().unwrap_err().to_string();
        assert!(e.contains("fx = NaN not finite"), "{e}");
        assert!(
            e.contains("640 × 480 px") && !e.contains("Intrinsics {"),
            "{e}"
        );
    }

    fn vga() -> Intrinsics {
        Intrinsics {
            fx: 800.0,
            fy: 800.0,
            u0: 319.5,
            v0: 239.5,
            skew: 0.0,
            width: 640,
            height: 480,
        }
    }

    #[test]
    fn a_strong_barrel_lens_folds_inside_the_image_though_its_corners_invert() {
        let a = vga();
        let lens = Distortion {
            k1: -50.0,
            ..Distortion::default()
        };
        // Newton finds a (flipped) root at every corner: the corners alone pass it.
        for (u, v) in [(-0.5, -0.5), (639.5, -0.5), (-0.5, 479.5), (639.5, 479.5)] {
            assert!(a.undistort_pixel(&Point2::new(u, v), &lens).is_some());
        }
        let fold = a.lens_fold(&lens).expect("k1 = -50 folds the image");
        // There the model has no one-to-one inverse: Newton fails, or its root lies past
        // the fold r = 1/√(3·50) of r (1 + k1 r²) (beyond it both factors of the Jacobian's
        // determinant (1 + k1 r²)(1 + 3 k1 r²) are negative, so only the ideal points
        // turning back along the scanned line reveal it).
        let md = a.normalized_of_pixel(&fold);
        if let Some((x, y)) = lens.undistort(md.x, md.y) {
            assert!(
                (x * x + y * y).sqrt() > 1.0 / 150f64.sqrt(),
                "fold at {fold:?}"
            );
        }
    }

    #[test]
    fn ordinary_lenses_and_no_lens_do_not_fold() {
        let a = vga();
        assert_eq!(a.lens_fold(&Distortion::default()), None);
        for lens in [
            Distortion {
                k1: -0.25,
                k2: 0.05,
                p1: 0.001,
                p2: -0.001,
            },
            Distortion {
                k1: 0.3,
                k2: 0.1,
                p1: 0.0,
                p2: 0.0,
            },
        ] {
            assert_eq!(a.lens_fold(&lens), None, "{lens:?}");
        }
    }

    #[test]
    fn inverse_is_inverse() {
        let c = Intrinsics {
            fx: 800.0,
            fy: 790.0,
            u0: 319.5,
            v0: 239.5,
            skew: 1.5,
            width: 640,
            height: 480,
        };
        assert!((c.matrix() * c.inverse_matrix() - Matrix3::identity()).norm() < 1e-12);
        let p = Point2::new(100.25, 400.75);
        let m = c.normalized_of_pixel(&p);
        assert!((c.pixel_of_normalized(&m) - p).norm() < 1e-12);
        let am = c.matrix() * m;
        assert!((Point2::new(am.x, am.y) - p).norm() < 1e-12);
    }

    #[test]
    fn behind_camera_is_none_and_validation_names_field() {
        let c = Intrinsics::centered(800.0, 640, 480);
        assert!(c.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
        assert!(c.project(&Point3::new(f64::NAN, 0.0, 1.0)).is_none());
        assert_eq!(
            c.project(&Point3::new(0.0, 0.0, 1.0)),
            Some(Point2::new(319.5, 239.5))
        );
        let mut bad = c;
        bad.fx = -1.0;
        assert!(bad.validate().unwrap_err().to_string().contains("fx"));
    }

    #[test]
    fn distortion_jacobian_matches_finite_differences_and_undistort_inverts() {
        let lens = Distortion {
            k1: -0.25,
            k2: 0.1,
            p1: 1e-3,
            p2: -2e-3,
        };
        let h = 1e-7;
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.45, 0.35), (0.1, 0.4)] {
            let j = lens.jacobian(x, y);
            let (px, py) = lens.distort(x + h, y);
            let (mx, my) = lens.distort(x - h, y);
            let (qx, qy) = lens.distort(x, y + h);
            let (nx, ny) = lens.distort(x, y - h);
            let fd = [
                [(px - mx) / (2.0 * h), (qx - nx) / (2.0 * h)],
                [(py - my) / (2.0 * h), (qy - ny) / (2.0 * h)],
            ];
            for r in 0..2 {
                for c in 0..2 {
                    assert!((j[r][c] - fd[r][c]).abs() < 1e-7, "{j:?} vs {fd:?}");
                }
            }
            let (xd, yd) = lens.distort(x, y);
            let (ux, uy) = lens.undistort(xd, yd).unwrap();
            assert!((ux - x).abs() < 1e-12 && (uy - y).abs() < 1e-12);
        }
        // Barrel distortion pulls a corner point towards the centre.
        let (xd, _) = lens.distort(0.4, 0.0);
        assert!(xd < 0.4);
        // Pixels round-trip through A.
        let a = Intrinsics::centered(800.0, 640, 480);
        let m = Vector3::new(0.3, -0.25, 1.0);
        let pd = a.distorted_pixel_of_normalized(&m, &lens);
        let back = a.undistort_pixel(&pd, &lens).unwrap();
        assert!((back - a.pixel_of_normalized(&m)).norm() < 1e-9);
        assert_eq!(Distortion::default().undistort(0.7, 0.2), Some((0.7, 0.2)));
        let json = serde_json::to_string(&lens).unwrap();
        assert_eq!(json, "[-0.25,0.1,0.001,-0.002]");
    }
}
