//! The paper's error signals at one image: p_e, e_v = p_e − p_ed (eq. 8), e_ω = Θ − Θ_d
//! (eq. 9), L_v, and the open-loop terms φ = L_v \[m_1\]× ω_c − ṗ_ed and U = −α_1 L_v v_c of
//! z_1* ė_v = −α_1 L_v v_c + z_1* φ.

use super::{finite3, ControlError};
use crate::camera::Intrinsics;
use crate::geometry::{l_v, log_so3, skew};
use crate::na::{Matrix3, Point2, Rotation3, Vector3};

/// The desired signals at one time: p_ed, Θ_d and their time derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DesiredSignals {
    /// p_ed = [u_1d, v_1d, −ln α_1d].
    pub p_ed: Vector3<f64>,
    /// Θ_d = u_d θ_d, the axis–angle vector of R_d.
    pub theta_d: Vector3<f64>,
    /// ṗ_ed.
    pub p_ed_dot: Vector3<f64>,
    /// Θ̇_d.
    pub theta_d_dot: Vector3<f64>,
}

/// p_e = [u_1, v_1, −ln α_1] of feature 1's pixel and depth ratio.
pub fn p_e(p1: &Point2<f64>, alpha1: f64) -> Vector3<f64> {
    Vector3::new(p1.x, p1.y, -alpha1.ln())
}

/// The paper's error signals and the interaction matrices at one image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorSignals {
    /// p_e = [u_1, v_1, −ln α_1].
    pub p_e: Vector3<f64>,
    /// e_v = p_e − p_ed (eq. 8).
    pub e_v: Vector3<f64>,
    /// Θ = u θ of R.
    pub theta: Vector3<f64>,
    /// e_ω = Θ − Θ_d (eq. 9).
    pub e_omega: Vector3<f64>,
    /// m_1 = A⁻¹ p_1, normalised coordinates of feature 1 in F.
    pub m1: Vector3<f64>,
    /// α_1 = z_1*/z_1.
    pub alpha1: f64,
    /// L_v at m_1.
    pub l_v: Matrix3<f64>,
}

impl ErrorSignals {
    /// Error signals from the decomposition's rotation R, α_1, feature 1's pixel and the
    /// desired signals.
    pub fn new(
        rotation: &Rotation3<f64>,
        alpha1: f64,
        p1: &Point2<f64>,
        intrinsics: &Intrinsics,
        desired: &DesiredSignals,
    ) -> Result<Self, ControlError> {
        if !(alpha1.is_finite() && alpha1 > 0.0) {
            return Err(ControlError::BadDepthRatio(alpha1));
        }
        if !(p1.x.is_finite() && p1.y.is_finite()) {
            return Err(ControlError::NonFinite("pixel of feature 1"));
        }
        if !rotation.matrix().iter().all(|x| x.is_finite()) {
            return Err(ControlError::NonFinite("rotation"));
        }
        finite3(&desired.p_ed, "p_ed")?;
        finite3(&desired.theta_d, "Θ_d")?;
        let p_e = p_e(p1, alpha1);
        let theta = log_so3(rotation);
        let m1 = intrinsics.normalized_of_pixel(p1);
        Ok(Self {
            p_e,
            e_v: p_e - desired.p_ed,
            theta,
            e_omega: theta - desired.theta_d,
            m1,
            alpha1,
            l_v: l_v(&intrinsics.matrix(), &m1),
        })
    }

    /// φ = L_v \[m_1\]× ω_c − ṗ_ed for a camera angular velocity ω_c.
    pub fn phi(&self, omega: &Vector3<f64>, p_ed_dot: &Vector3<f64>) -> Vector3<f64> {
        self.l_v * skew(&self.m1) * omega - p_ed_dot
    }

    /// U = −α_1 L_v v_c: the right-hand side of z_1* Y = U for a linear velocity v_c.
    pub fn u_term(&self, v: &Vector3<f64>) -> Vector3<f64> {
        -(self.l_v * v) * self.alpha1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::exp_so3;
    use crate::na::{Isometry3, Point3, Translation3, UnitQuaternion};

    fn cam() -> Intrinsics {
        Intrinsics::centered(800.0, 640, 480)
    }

    /// Exact signals of one point seen from F (pose T_wc) against reference F* (T_wr).
    fn signals(
        t_wc: &Isometry3<f64>,
        t_wr: &Isometry3<f64>,
        pw: &Point3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let c = cam();
        let pc = t_wc.inverse_transform_point(pw);
        let pr = t_wr.inverse_transform_point(pw);
        let p1 = c.project(&pc).unwrap();
        let alpha = pr.z / pc.z;
        let r = t_wc.rotation.inverse() * t_wr.rotation;
        (p_e(&p1, alpha), log_so3(&r.to_rotation_matrix()))
    }

    /// z_1* ė_v = −α_1 L_v v_c + z_1* φ and Θ̇ = −L_ω ω_c, against finite differences of
    /// the exact projection under a body twist.
    #[test]
    fn open_loop_dynamics_match_finite_differences() {
        let c = cam();
        let t_wr =
            Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.0), UnitQuaternion::identity());
        let pw = Point3::new(0.03, -0.02, 0.5);
        let mut rng_state = 1u64;
        let mut rnd = || {
            rng_state = rng_state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((rng_state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for _ in 0..50 {
            let t_wc = Isometry3::from_parts(
                Translation3::new(0.05 * rnd(), 0.05 * rnd(), -0.1 * rnd().abs()),
                UnitQuaternion::from_scaled_axis(Vector3::new(
                    0.3 * rnd(),
                    0.3 * rnd(),
                    0.3 * rnd(),
                )),
            );
            let v = Vector3::new(rnd(), rnd(), rnd()) * 0.1;
            let w = Vector3::new(rnd(), rnd(), rnd()) * 0.5;
            let h = 1e-6;
            let step = |s: f64| {
                let d = exp_so3(&(w * s));
                // Constant body twist over a short time: first-order screw.
                let dp = v * s;
                t_wc * Isometry3::from_parts(
                    Translation3::from(dp),
                    UnitQuaternion::from_rotation_matrix(&d),
                )
            };
            let (pe_p, th_p) = signals(&step(h), &t_wr, &pw);
            let (pe_m, th_m) = signals(&step(-h), &t_wr, &pw);
            let pe_dot = (pe_p - pe_m) / (2.0 * h);
            let th_dot = (th_p - th_m) / (2.0 * h);
            let pc = t_wc.inverse_transform_point(&pw);
            let pr = t_wr.inverse_transform_point(&pw);
            let z_star = pr.z;
            let alpha = pr.z / pc.z;
            let p1 = c.project(&pc).unwrap();
            let r = t_wc.rotation.inverse() * t_wr.rotation;
            let es = ErrorSignals::new(
                &r.to_rotation_matrix(),
                alpha,
                &p1,
                &c,
                &DesiredSignals::default(),
            )
            .unwrap();
            let model = (es.u_term(&v) + es.phi(&w, &Vector3::zeros()) * z_star) / z_star;
            assert!(
                (pe_dot - model).norm() < 1e-5 * (1.0 + model.norm()),
                "{pe_dot:?} vs {model:?}"
            );
            let model_th = -crate::geometry::l_omega(&es.theta) * w;
            assert!(
                (th_dot - model_th).norm() < 1e-6,
                "{th_dot:?} vs {model_th:?}"
            );
        }
    }
}
