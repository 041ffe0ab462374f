//! The pinhole camera: intrinsic matrix A, image size, projection and the pixel convention.
//!
//! Convention (MATH.md): the optical frame has z forward, x right (u grows), y down (v grows);
//! pixel (0, 0) is the centre of the top-left pixel, so a pixel's centre has integer
//! coordinates and the image spans [−0.5, w − 0.5] × [−0.5, h − 0.5].

use crate::na::{Isometry3, Matrix3, Point2, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Errors of the camera model.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CameraError {
    /// The intrinsic matrix is not invertible or has a non-finite or non-positive entry.
    #[error("invalid intrinsics: {0}")]
    InvalidIntrinsics(String),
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
        let vals = [self.fx, self.fy, self.u0, self.v0, self.skew];
        if vals.iter().any(|v| !v.is_finite()) {
            return Err(CameraError::InvalidIntrinsics(format!(
                "non-finite entry in {self:?}"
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

    /// Project a point given in the camera frame; `None` when it is not in front (z ≤ 0).
    pub fn project(&self, p_cam: &Point3<f64>) -> Option<Point2<f64>> {
        if !(p_cam.z > 0.0) || !p_cam.coords.iter().all(|v| v.is_finite()) {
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
        assert_eq!(c.project(&Point3::new(0.0, 0.0, 1.0)), Some(Point2::new(319.5, 239.5)));
        let mut bad = c;
        bad.fx = -1.0;
        assert!(bad.validate().unwrap_err().to_string().contains("fx"));
    }
}
