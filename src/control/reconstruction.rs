//! Scene reconstruction from ẑ_1* and n*: d̂* = ẑ_1* n*ᵀ m_1*, z_i* = d̂* / (n*ᵀ m_i*),
//! m̄_i* = z_i* m_i*, m̄_i = (z_i*/α_i) m_i and x_f = d̂* (x_f/d*).

use super::ControlError;
use crate::na::Vector3;

/// The scene reconstructed from ẑ_1* and n* (`docs/conventions.md`, "Scene reconstruction").
#[derive(Debug, Clone, PartialEq)]
pub struct Reconstruction {
    /// d̂* = ẑ_1* n*ᵀ m_1*.
    pub d_star: f64,
    /// m̄_i* for every feature, in F* (metres).
    pub points_reference: Vec<Vector3<f64>>,
    /// m̄_i for every feature, in F (metres).
    pub points_current: Vec<Vector3<f64>>,
    /// Metric x_f = d̂* (x_f/d*).
    pub x_f: Vector3<f64>,
}

/// Reconstruct every feature on the plane from ẑ_1*, n*, the normalised reference and
/// current coordinates, the depth ratios and x_f/d*.
pub fn reconstruct(
    depth_estimate: f64,
    normal: &Vector3<f64>,
    m_star: &[Vector3<f64>],
    m_current: &[Vector3<f64>],
    alphas: &[f64],
    t_over_d: &Vector3<f64>,
) -> Result<Reconstruction, ControlError> {
    if m_star.is_empty() || m_star.len() != m_current.len() || m_star.len() != alphas.len() {
        return Err(ControlError::Trajectory(
            "reconstruction needs matching, non-empty point lists".into(),
        ));
    }
    let d_star = depth_estimate * normal.dot(&m_star[0]);
    if !d_star.is_finite() {
        return Err(ControlError::NonFinite("d*"));
    }
    let mut points_reference = Vec::with_capacity(m_star.len());
    let mut points_current = Vec::with_capacity(m_star.len());
    for ((ms, mc), a) in m_star.iter().zip(m_current).zip(alphas) {
        let den = normal.dot(ms);
        if !(den.abs() > 1e-12 && a.is_finite() && *a > 0.0) {
            return Err(ControlError::NonFinite("feature depth"));
        }
        let z_star = d_star / den;
        points_reference.push(ms * z_star);
        points_current.push(mc * (z_star / a));
    }
    Ok(Reconstruction {
        d_star,
        points_reference,
        points_current,
        x_f: t_over_d * d_star,
    })
}

/// Points of the plane n*ᵀ m̄* = d̂* seen at normalised reference coordinates m_i*:
/// m̄_i* = (d̂* / (n*ᵀ m_i*)) m_i* (the tracked points of a picture, in F*, metres).
pub fn reconstruct_on_plane(
    d_star: f64,
    normal: &Vector3<f64>,
    m_star: &[Vector3<f64>],
) -> Result<Vec<Vector3<f64>>, ControlError> {
    if !d_star.is_finite() {
        return Err(ControlError::NonFinite("d*"));
    }
    m_star
        .iter()
        .map(|m| {
            let den = normal.dot(m);
            let p = m * (d_star / den);
            (den > 1e-12 && p.iter().all(|v| v.is_finite()))
                .then_some(p)
                .ok_or(ControlError::NonFinite("tracked point depth"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::exp_so3;

    #[test]
    fn reconstruction_is_exact_with_true_depth() {
        let n = Vector3::new(0.1, -0.2, 1.0).normalize();
        let pts: Vec<Vector3<f64>> = [(-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (-0.05, 0.05)]
            .iter()
            .map(|&(x, y)| {
                // points on the plane nᵀ X = 0.5
                let xy = Vector3::new(x, y, 0.0);
                let z = (0.5 - n.x * x - n.y * y) / n.z;
                xy + Vector3::new(0.0, 0.0, z)
            })
            .collect();
        let r = exp_so3(&Vector3::new(0.1, 0.2, -0.1));
        let x_f = Vector3::new(0.02, -0.01, 0.05);
        let m_star: Vec<_> = pts.iter().map(|p| p / p.z).collect();
        let cur: Vec<_> = pts.iter().map(|p| x_f + r * p).collect();
        let m_cur: Vec<_> = cur.iter().map(|p| p / p.z).collect();
        let alphas: Vec<_> = pts.iter().zip(&cur).map(|(a, b)| a.z / b.z).collect();
        let rec = reconstruct(pts[0].z, &n, &m_star, &m_cur, &alphas, &(x_f / 0.5)).unwrap();
        for (a, b) in rec.points_reference.iter().zip(&pts) {
            assert!((a - b).norm() < 1e-12);
        }
        for (a, b) in rec.points_current.iter().zip(&cur) {
            assert!((a - b).norm() < 1e-12);
        }
        assert!((rec.x_f - x_f).norm() < 1e-12);
    }
}
