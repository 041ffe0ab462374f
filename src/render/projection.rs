//! Camera projection for wgpu from the intrinsics A, with the crate's pixel convention.
//!
//! wgpu's framebuffer pixel (i, j) covers [i, i + 1] × [j, j + 1] with its centre at
//! (i + ½, j + ½), NDC x = −1 at the left edge and NDC y = +1 at the top edge, depth 0..1.
//! The crate's pixel (0, 0) is the centre of the top-left pixel, so u = x_fb − ½ and
//! v = y_fb − ½: the matrix below maps the optical-frame point (X, Y, Z) to clip coordinates
//! whose perspective division lands exactly on `Intrinsics::project`.

use crate::camera::Intrinsics;
use crate::na::{Isometry3, Matrix4, Point3, Vector3};

/// Clip-space projection (wgpu conventions, depth 0 at `near`, 1 at `far`) of points given
/// in the camera optical frame (x right, y down, z forward).
pub fn projection_matrix(intr: &Intrinsics, near: f64, far: f64) -> Matrix4<f64> {
    let w = intr.width as f64;
    let h = intr.height as f64;
    let a = far / (far - near);
    let b = -far * near / (far - near);
    Matrix4::new(
        2.0 * intr.fx / w,
        2.0 * intr.skew / w,
        2.0 * (intr.u0 + 0.5) / w - 1.0,
        0.0,
        0.0,
        -2.0 * intr.fy / h,
        1.0 - 2.0 * (intr.v0 + 0.5) / h,
        0.0,
        0.0,
        0.0,
        a,
        b,
        0.0,
        0.0,
        1.0,
        0.0,
    )
}

/// Pixel (crate convention) of an NDC point of a `width` × `height` framebuffer.
pub fn pixel_of_ndc(ndc_x: f64, ndc_y: f64, width: u32, height: u32) -> (f64, f64) {
    (
        (ndc_x + 1.0) * 0.5 * width as f64 - 0.5,
        (1.0 - ndc_y) * 0.5 * height as f64 - 0.5,
    )
}

/// A camera pose (optical frame: z towards `target`, x right, y down in the image) at `eye`
/// looking at `target` with `up` the world direction that should appear up in the image.
/// `None` when eye and target coincide, a value is not finite, or `up` is parallel to the
/// viewing direction.
pub fn look_at_opt(
    eye: &Point3<f64>,
    target: &Point3<f64>,
    up: &Vector3<f64>,
) -> Option<Isometry3<f64>> {
    let d = target - eye;
    if !d
        .iter()
        .chain(up.iter())
        .chain(eye.coords.iter())
        .all(|v| v.is_finite())
    {
        return None;
    }
    let z = d.try_normalize(1e-12)?;
    let x = z.cross(up).try_normalize(1e-9)?;
    let y = z.cross(&x);
    let rot = crate::na::Rotation3::from_basis_unchecked(&[x, y, z]);
    Some(Isometry3::from_parts(
        crate::na::Translation3::from(eye.coords),
        crate::na::UnitQuaternion::from_rotation_matrix(&rot),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::na::{Point2, Vector4};

    #[test]
    fn projection_lands_on_the_pinhole_pixel() {
        let intr = Intrinsics {
            fx: 810.0,
            fy: 790.0,
            u0: 300.25,
            v0: 250.75,
            skew: 2.0,
            width: 640,
            height: 480,
        };
        let p = projection_matrix(&intr, 0.01, 20.0);
        for pt in [
            Point3::new(0.0, 0.0, 1.0),
            Point3::new(0.1, -0.2, 0.5),
            Point3::new(-0.3, 0.25, 2.0),
        ] {
            let c = p * Vector4::new(pt.x, pt.y, pt.z, 1.0);
            let (u, v) = pixel_of_ndc(c.x / c.w, c.y / c.w, 640, 480);
            let want = intr.project(&pt).unwrap();
            assert!(
                (Point2::new(u, v) - want).norm() < 1e-9,
                "{u} {v} vs {want}"
            );
            let depth = c.z / c.w;
            assert!(depth > 0.0 && depth < 1.0);
        }
        let near = p * Vector4::new(0.0, 0.0, 0.01, 1.0);
        assert!((near.z / near.w).abs() < 1e-12);
        let far = p * Vector4::new(0.0, 0.0, 20.0, 1.0);
        assert!((far.z / far.w - 1.0).abs() < 1e-12);
    }

    #[test]
    fn look_at_is_optical_and_rejects_degenerate() {
        let eye = Point3::new(0.0, 0.0, 0.0);
        let pose = look_at_opt(&eye, &Point3::new(1.0, 0.0, 0.0), &Vector3::z()).unwrap();
        let r = pose.rotation;
        assert!((r * Vector3::z() - Vector3::x()).norm() < 1e-12);
        assert!(
            (r * Vector3::y() - (-Vector3::z())).norm() < 1e-12,
            "y must point down"
        );
        assert!((r * Vector3::x() - (-Vector3::y())).norm() < 1e-12);
        assert!(look_at_opt(&eye, &eye, &Vector3::z()).is_none());
        assert!(look_at_opt(&eye, &Point3::new(0.0, 0.0, 1.0), &Vector3::z()).is_none());
        assert!(look_at_opt(&eye, &Point3::new(f64::NAN, 0.0, 1.0), &Vector3::y()).is_none());
    }
}
