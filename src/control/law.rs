//! The paper's control law, eqs. 13–14: ω_c = L_ω⁻¹(K_ω e_ω − Θ̇_d), then
//! v_c = (1/α_1) L_v⁻¹ (K_v e_v + φ ẑ_1*), which gives the closed loop ė_ω = −K_ω e_ω and
//! z_1* ė_v = −K_v e_v + φ z̃_1*.

use super::signals::{DesiredSignals, ErrorSignals};
use super::{finite3, ControlError};
use crate::geometry::{solve_l_omega, Twist};
use crate::na::Vector3;
use serde::{Deserialize, Serialize};

/// Diagonal positive gains K_ω and K_v.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Gains {
    /// Diagonal of K_ω.
    pub k_omega: [f64; 3],
    /// Diagonal of K_v.
    pub k_v: [f64; 3],
}

impl Default for Gains {
    fn default() -> Self {
        Self {
            k_omega: [1.0; 3],
            k_v: [1.0; 3],
        }
    }
}

impl Gains {
    /// Check that every gain is finite and positive.
    pub fn validate(&self) -> Result<(), ControlError> {
        for (field, vals) in [("k_omega", self.k_omega), ("k_v", self.k_v)] {
            for v in vals {
                if !(v.is_finite() && v > 0.0) {
                    return Err(ControlError::InvalidConfig {
                        field,
                        value: v,
                        why: "gains must be positive",
                    });
                }
            }
        }
        Ok(())
    }
}

/// The controller's output at one image.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// The commanded camera twist (v_c, ω_c) in F.
    pub twist: Twist,
    /// φ computed with the commanded ω_c.
    pub phi: Vector3<f64>,
}

/// Eqs. 13–14: ω_c = L_ω⁻¹(K_ω e_ω − Θ̇_d) first, then φ, then
/// v_c = (1/α_1) L_v⁻¹ (K_v e_v + φ ẑ_1*).
pub fn control_law(
    errors: &ErrorSignals,
    desired: &DesiredSignals,
    depth_estimate: f64,
    gains: &Gains,
) -> Result<ControlOutput, ControlError> {
    if !depth_estimate.is_finite() {
        return Err(ControlError::NonFinite("depth estimate"));
    }
    finite3(&desired.theta_d_dot, "Θ̇_d")?;
    finite3(&desired.p_ed_dot, "ṗ_ed")?;
    let k_w = Vector3::from(gains.k_omega);
    let k_v = Vector3::from(gains.k_v);
    let rhs_w = k_w.component_mul(&errors.e_omega) - desired.theta_d_dot;
    let omega = solve_l_omega(&errors.theta, &rhs_w)
        .ok_or(ControlError::SingularLOmega(errors.theta.norm()))?;
    let phi = errors.phi(&omega, &desired.p_ed_dot);
    let rhs_v = k_v.component_mul(&errors.e_v) + phi * depth_estimate;
    let v = errors
        .l_v
        .lu()
        .solve(&rhs_v)
        .ok_or(ControlError::SingularLv)?
        / errors.alpha1;
    let twist = Twist::new(v, omega);
    if !twist.is_finite() {
        return Err(ControlError::NonFinite("camera twist"));
    }
    Ok(ControlOutput { twist, phi })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Intrinsics;
    use crate::geometry::exp_so3;
    use crate::na::Point2;

    fn cam() -> Intrinsics {
        Intrinsics::centered(800.0, 640, 480)
    }

    #[test]
    fn closed_loop_cancels_as_designed() {
        let c = cam();
        let r = exp_so3(&Vector3::new(0.2, -0.1, 0.3));
        let es = ErrorSignals::new(
            &r,
            0.8,
            &Point2::new(350.0, 200.0),
            &c,
            &DesiredSignals {
                p_ed: Vector3::new(320.0, 240.0, 0.1),
                theta_d: Vector3::new(0.0, 0.05, 0.0),
                p_ed_dot: Vector3::new(1.0, -2.0, 0.01),
                theta_d_dot: Vector3::new(0.01, 0.0, -0.02),
            },
        )
        .unwrap();
        let d = DesiredSignals {
            p_ed: Vector3::new(320.0, 240.0, 0.1),
            theta_d: Vector3::new(0.0, 0.05, 0.0),
            p_ed_dot: Vector3::new(1.0, -2.0, 0.01),
            theta_d_dot: Vector3::new(0.01, 0.0, -0.02),
        };
        let gains = Gains {
            k_omega: [1.0, 2.0, 3.0],
            k_v: [0.5, 1.5, 2.5],
        };
        let (z, z_hat) = (0.6, 0.4);
        let out = control_law(&es, &d, z_hat, &gains).unwrap();
        // ė_ω = −L_ω ω − Θ̇_d = −K_ω e_ω
        let e_w_dot = -crate::geometry::l_omega(&es.theta) * out.twist.w - d.theta_d_dot;
        let kw = Vector3::from(gains.k_omega);
        assert!((e_w_dot + kw.component_mul(&es.e_omega)).norm() < 1e-12);
        // z ė_v = −α L_v v + z φ = −K_v e_v + φ (z − ẑ)
        let lhs = es.u_term(&out.twist.v) + out.phi * z;
        let kv = Vector3::from(gains.k_v);
        let rhs = -kv.component_mul(&es.e_v) + out.phi * (z - z_hat);
        assert!((lhs - rhs).norm() < 1e-9, "{lhs:?} vs {rhs:?}");
    }
}
