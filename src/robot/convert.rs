//! The one place where nalgebra (the crate's math types) meets rapier's glam types.

use crate::na::{Isometry3, Matrix3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d_f64::math::{Pose, Rotation, Vector};

/// nalgebra vector → glam vector.
pub(crate) fn vec_to_glam(v: &Vector3<f64>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

/// glam vector → nalgebra vector.
pub(crate) fn vec_from_glam(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// nalgebra unit quaternion → glam quaternion.
pub(crate) fn rot_to_glam(q: &UnitQuaternion<f64>) -> Rotation {
    let c = q.as_ref().coords; // (i, j, k, w)
    Rotation::from_xyzw(c.x, c.y, c.z, c.w).normalize()
}

/// glam quaternion → nalgebra unit quaternion.
pub(crate) fn rot_from_glam(q: Rotation) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(q.w, q.x, q.y, q.z))
}

/// nalgebra isometry → rapier pose.
pub(crate) fn iso_to_glam(iso: &Isometry3<f64>) -> Pose {
    Pose::from_parts(
        vec_to_glam(&iso.translation.vector),
        rot_to_glam(&iso.rotation),
    )
}

/// rapier pose → nalgebra isometry.
pub(crate) fn iso_from_glam(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(vec_from_glam(p.translation)),
        rot_from_glam(p.rotation),
    )
}

/// Unit quaternion of a proper rotation matrix given as nalgebra `Matrix3`, as glam.
pub(crate) fn rotmat_to_glam(m: &Matrix3<f64>) -> Rotation {
    let r = crate::na::Rotation3::from_matrix_unchecked(*m);
    rot_to_glam(&UnitQuaternion::from_rotation_matrix(&r))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_isometry() {
        let iso = Isometry3::new(Vector3::new(0.1, -2.0, 3.5), Vector3::new(0.3, -1.1, 2.0));
        let back = iso_from_glam(&iso_to_glam(&iso));
        assert!((back.to_homogeneous() - iso.to_homogeneous()).norm() < 1e-14);
        // The same point maps the same way through both representations.
        let p = Vector3::new(0.7, 0.2, -0.4);
        let a = iso.transform_point(&p.into());
        let b = iso_to_glam(&iso).transform_point(vec_to_glam(&p));
        assert!((a.coords - vec_from_glam(b)).norm() < 1e-14);
    }
}
