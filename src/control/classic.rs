//! The classic laws the paper's controller is compared with, on the same front end.
//!
//! - Classic 2.5D (Malis, Chaumette, Boudet): the paper's error (e_v, e_ω) with the depth
//!   in the gain instead of in the feed-forward: ω_c as in eq. 13 and
//!   v_c = (z_1*/α_1) L_v⁻¹ (K_v e_v + φ). With z_1* ė_v = −α_1 L_v v_c + z_1* φ this gives
//!   ė_v = −K_v e_v when the depth is true (the paper's law gives ė_v = −(K_v/z_1*) e_v).
//! - IBVS: the normalised point features s = (x_i, y_i), ṡ = L v with the point
//!   interaction matrix L_i = [[−1/Z, 0, x/Z, xy, −(1+x²), y], [0, −1/Z, y/Z, 1+y², −xy,
//!   −x]], and (v_c, ω_c) = −diag(K_v, K_ω) L̂⁺ (s − s*) with L̂ at the current, the desired
//!   or the mean features (with K_v = K_ω = λ, the classic −λ L̂⁺ e).
//! - PBVS: the pose of the desired camera F_d seen from F, from the two homographies to F*
//!   scaled by the depth: ᶜR_d = R R_dᵀ, ᶜt_d = x_f − ᶜR_d x_fd. ω_c = K_ω log(ᶜR_d) turns
//!   about a fixed axis (θ̇ = −K_ω θ) and v_c = K_v ᶜt_d moves the camera origin straight
//!   at the desired one (in the world, ṗ_wc = K_v (p_wd − p_wc) with a scalar K_v); a wrong
//!   depth scales the speed, not the direction.
//!
//! IBVS and PBVS are regulation laws: while tracking they regulate towards the desired
//! image of the current time, with no feed-forward.

use super::law::{rotation_command, ControlOutput, Gains, IbvsInteraction, LawInputs, ViewPose};
use super::signals::{DesiredSignals, ErrorSignals};
use super::{finite3, ControlError};
use crate::geometry::{log_so3, Twist};
use crate::na::{DMatrix, DVector, Matrix2x6, Vector3};

fn finished(
    v: Vector3<f64>,
    w: Vector3<f64>,
    phi: Vector3<f64>,
) -> Result<ControlOutput, ControlError> {
    let twist = Twist::new(v, w);
    if !twist.is_finite() || !phi.iter().all(|x| x.is_finite()) {
        return Err(ControlError::NonFinite("camera twist"));
    }
    Ok(ControlOutput { twist, phi })
}

/// Classic 2.5D: ω_c = L_ω⁻¹(K_ω e_ω − Θ̇_d), φ = L_v \[m_1\]× ω_c − ṗ_ed and
/// v_c = (z_1*/α_1) L_v⁻¹ (K_v e_v + φ), with `depth` the law's z_1*. The feed-forward
/// terms Θ̇_d and ṗ_ed vanish for regulation.
pub fn classic_25d_law(
    errors: &ErrorSignals,
    desired: &DesiredSignals,
    depth: f64,
    gains: &Gains,
) -> Result<ControlOutput, ControlError> {
    if !(depth.is_finite() && depth > 0.0) {
        return Err(ControlError::NonFinite("depth of the 2.5D law"));
    }
    let omega = rotation_command(errors, desired, gains)?;
    finite3(&desired.p_ed_dot, "ṗ_ed")?;
    let phi = errors.phi(&omega, &desired.p_ed_dot);
    let rhs = Vector3::from(gains.k_v).component_mul(&errors.e_v) + phi;
    let v = errors
        .l_v
        .lu()
        .solve(&rhs)
        .ok_or(ControlError::SingularLv)?
        * (depth / errors.alpha1);
    finished(v, omega, phi)
}

/// The interaction matrix of a normalised image point (x, y) at depth z: ṡ = L (v_c, ω_c).
pub fn point_interaction(x: f64, y: f64, z: f64) -> Matrix2x6<f64> {
    let iz = 1.0 / z;
    Matrix2x6::new(
        -iz,
        0.0,
        x * iz,
        x * y,
        -(1.0 + x * x),
        y,
        0.0,
        -iz,
        y * iz,
        1.0 + y * y,
        -x * y,
        -x,
    )
}

fn goal<'a>(inputs: &LawInputs<'a>, law: &'static str) -> Result<ViewPose<'a>, ControlError> {
    inputs.goal.ok_or(ControlError::NoGoalView(law))
}

/// IBVS: (v_c, ω_c) = −diag(K_v, K_ω) L̂⁺ (s − s*), the pseudo-inverse by SVD (least
/// squares for more than three points).
pub fn ibvs_law(
    inputs: &LawInputs<'_>,
    interaction: IbvsInteraction,
    gains: &Gains,
) -> Result<ControlOutput, ControlError> {
    let goal = goal(inputs, "IBVS")?;
    let cur = &inputs.current.reconstruction.points_current;
    let des = &goal.reconstruction.points_current;
    if cur.len() != des.len() || cur.len() < 3 {
        return Err(ControlError::Interaction(
            "needs at least 3 points in both the current and the desired view",
        ));
    }
    let n = cur.len();
    let mut l = DMatrix::<f64>::zeros(2 * n, 6);
    let mut e = DVector::<f64>::zeros(2 * n);
    for (i, (c, d)) in cur.iter().zip(des).enumerate() {
        if !(c.z > 0.0 && d.z > 0.0) {
            return Err(ControlError::Interaction(
                "a point is not in front of the camera",
            ));
        }
        let (x, y, xd, yd) = (c.x / c.z, c.y / c.z, d.x / d.z, d.y / d.z);
        e[2 * i] = x - xd;
        e[2 * i + 1] = y - yd;
        let lc = point_interaction(x, y, c.z);
        let ld = point_interaction(xd, yd, d.z);
        let li = match interaction {
            IbvsInteraction::Current => lc,
            IbvsInteraction::Desired => ld,
            IbvsInteraction::Mean => (lc + ld) * 0.5,
        };
        l.fixed_slice_mut::<2, 6>(2 * i, 0).copy_from(&li);
    }
    let sol = l
        .svd(true, true)
        .solve(&e, 1e-12)
        .map_err(|_| ControlError::Interaction("pseudo-inverse failed"))?;
    let v = -Vector3::new(sol[0], sol[1], sol[2]).component_mul(&Vector3::from(gains.k_v));
    let w = -Vector3::new(sol[3], sol[4], sol[5]).component_mul(&Vector3::from(gains.k_omega));
    let phi = inputs.errors.phi(&w, &inputs.desired.p_ed_dot);
    finished(v, w, phi)
}

/// PBVS: ω_c = K_ω log(R R_dᵀ), v_c = K_v (x_f − R R_dᵀ x_fd).
pub fn pbvs_law(inputs: &LawInputs<'_>, gains: &Gains) -> Result<ControlOutput, ControlError> {
    let goal = goal(inputs, "PBVS")?;
    let r_cd = inputs.current.rotation * goal.rotation.inverse();
    let t_cd = inputs.current.reconstruction.x_f - r_cd * goal.reconstruction.x_f;
    let w = Vector3::from(gains.k_omega).component_mul(&log_so3(&r_cd));
    let v = Vector3::from(gains.k_v).component_mul(&t_cd);
    let phi = inputs.errors.phi(&w, &inputs.desired.p_ed_dot);
    finished(v, w, phi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::Intrinsics;
    use crate::control::reconstruction::Reconstruction;
    use crate::geometry::{exp_so3, se3_exp_body};
    use crate::na::{Isometry3, Point2, Point3, Rotation3, Translation3, UnitQuaternion};

    fn cam() -> Intrinsics {
        Intrinsics::centered(800.0, 640, 480)
    }

    fn pose(t: [f64; 3], r: [f64; 3]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_scaled_axis(Vector3::from(r)),
        )
    }

    fn move_body(t_wc: &Isometry3<f64>, twist: &Twist, dt: f64) -> Isometry3<f64> {
        let (dr, dp) = se3_exp_body(twist, dt);
        t_wc * Isometry3::from_parts(
            Translation3::from(dp),
            UnitQuaternion::from_rotation_matrix(&dr),
        )
    }

    /// R (F* into F), the features and the metric x_f of a camera at `t_wc`, reference at
    /// `t_wr`: the reconstruction a perfect front end with the true depth gives.
    fn view(
        t_wc: &Isometry3<f64>,
        t_wr: &Isometry3<f64>,
        pts: &[Point3<f64>],
    ) -> (Rotation3<f64>, Reconstruction) {
        let rot = (t_wc.rotation.inverse() * t_wr.rotation).to_rotation_matrix();
        let x_f = t_wc
            .inverse_transform_point(&Point3::from(t_wr.translation.vector))
            .coords;
        let pr: Vec<_> = pts
            .iter()
            .map(|p| t_wr.inverse_transform_point(p).coords)
            .collect();
        let pc: Vec<_> = pts
            .iter()
            .map(|p| t_wc.inverse_transform_point(p).coords)
            .collect();
        let rec = Reconstruction {
            d_star: 0.5,
            points_reference: pr,
            points_current: pc,
            x_f,
        };
        (rot, rec)
    }

    fn plane() -> Vec<Point3<f64>> {
        [(-0.05, -0.05), (0.05, -0.05), (0.05, 0.05), (-0.05, 0.05)]
            .iter()
            .map(|&(x, y)| Point3::new(x, y, 0.5))
            .collect()
    }

    /// The point interaction matrix against finite differences of the projection under a
    /// body twist (the crate's convention: Ṙ = −[ω]× R for points, twists in F).
    #[test]
    fn point_interaction_matches_finite_differences() {
        let t_wc = pose([0.02, -0.03, -0.05], [0.1, -0.2, 0.3]);
        let pw = Point3::new(0.04, 0.03, 0.6);
        let proj = |t: &Isometry3<f64>| {
            let p = t.inverse_transform_point(&pw);
            Vector3::new(p.x / p.z, p.y / p.z, p.z)
        };
        let s = proj(&t_wc);
        let l = point_interaction(s.x, s.y, s.z);
        for k in 0..6 {
            let mut a = [0.0; 6];
            a[k] = 1.0;
            let tw = Twist::new(
                Vector3::new(a[0], a[1], a[2]),
                Vector3::new(a[3], a[4], a[5]),
            );
            let h = 1e-6;
            let d =
                (proj(&move_body(&t_wc, &tw, h)) - proj(&move_body(&t_wc, &tw, -h))) / (2.0 * h);
            for r in 0..2 {
                assert!(
                    (d[r] - l[(r, k)]).abs() < 1e-7,
                    "row {r} col {k}: {} vs {}",
                    d[r],
                    l[(r, k)]
                );
            }
        }
    }

    fn inputs_for<'a>(
        errors: &'a ErrorSignals,
        desired: &'a DesiredSignals,
        cur: (&'a Rotation3<f64>, &'a Reconstruction),
        goal: (&'a Rotation3<f64>, &'a Reconstruction),
    ) -> LawInputs<'a> {
        LawInputs {
            errors,
            desired,
            depth: 0.5,
            current: ViewPose {
                rotation: cur.0,
                reconstruction: cur.1,
            },
            goal: Some(ViewPose {
                rotation: goal.0,
                reconstruction: goal.1,
            }),
        }
    }

    fn signals_of(rot: &Rotation3<f64>, rec: &Reconstruction) -> ErrorSignals {
        let c = cam();
        let p = rec.points_current[0];
        let alpha = rec.points_reference[0].z / p.z;
        let px: Point2<f64> = c.project(&Point3::from(p)).unwrap();
        ErrorSignals::new(rot, alpha, &px, &c, &DesiredSignals::default()).unwrap()
    }

    /// With three points L̂ is square: the current-matrix law gives ė = −λ e exactly
    /// (first order), and the desired/mean matrices give a twist that decreases ‖e‖.
    #[test]
    fn ibvs_closes_the_loop_on_the_feature_error() {
        let t_wr = Isometry3::identity();
        let pts: Vec<_> = plane().into_iter().take(3).collect();
        let t_wc = pose([0.03, -0.02, -0.06], [0.05, -0.04, 0.2]);
        let (r, rec) = view(&t_wc, &t_wr, &pts);
        let (rd, recd) = view(&t_wr, &t_wr, &pts);
        let es = signals_of(&r, &rec);
        let d = DesiredSignals::default();
        let feats = |t: &Isometry3<f64>| -> Vec<f64> {
            pts.iter()
                .flat_map(|p| {
                    let q = t.inverse_transform_point(p);
                    [q.x / q.z, q.y / q.z]
                })
                .collect()
        };
        let s0 = feats(&t_wc);
        let sd = feats(&t_wr);
        let e0: Vec<f64> = s0.iter().zip(&sd).map(|(a, b)| a - b).collect();
        let gains = Gains {
            k_omega: [0.7; 3],
            k_v: [0.7; 3],
        };
        for mode in [
            IbvsInteraction::Current,
            IbvsInteraction::Desired,
            IbvsInteraction::Mean,
        ] {
            let out =
                ibvs_law(&inputs_for(&es, &d, (&r, &rec), (&rd, &recd)), mode, &gains).unwrap();
            let h = 1e-6;
            let sp = feats(&move_body(&t_wc, &out.twist, h));
            let sm = feats(&move_body(&t_wc, &out.twist, -h));
            let de: Vec<f64> = sp
                .iter()
                .zip(&sm)
                .map(|(a, b)| (a - b) / (2.0 * h))
                .collect();
            let dot: f64 = de.iter().zip(&e0).map(|(a, b)| a * b).sum();
            assert!(dot < 0.0, "{mode:?}: ‖e‖ grows");
            if mode == IbvsInteraction::Current {
                for (a, b) in de.iter().zip(&e0) {
                    assert!((a + 0.7 * b).abs() < 1e-7, "ė {a} vs −λe {}", -0.7 * b);
                }
            }
        }
        // Mismatched or missing views are errors, not NaN.
        let mut short = recd.clone();
        short.points_current.pop();
        let err = ibvs_law(
            &inputs_for(&es, &d, (&r, &rec), (&rd, &short)),
            IbvsInteraction::Current,
            &gains,
        );
        assert!(matches!(err, Err(ControlError::Interaction(_))));
        let mut none = inputs_for(&es, &d, (&r, &rec), (&rd, &recd));
        none.goal = None;
        assert!(matches!(
            pbvs_law(&none, &gains),
            Err(ControlError::NoGoalView(_))
        ));
    }

    /// PBVS from the two views: the camera origin moves straight at the desired origin
    /// (world velocity K_v (p_wd − p_wc)) and turns about the axis of R_wcᵀ R_wd.
    #[test]
    fn pbvs_moves_straight_and_turns_about_a_fixed_axis() {
        let pts = plane();
        let t_wr = pose([0.01, 0.02, -0.03], [0.02, 0.1, -0.05]);
        let t_wd = pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]);
        let t_wc = pose([0.08, -0.05, -0.1], [0.2, -0.1, 0.4]);
        let (r, rec) = view(&t_wc, &t_wr, &pts);
        let (rd, recd) = view(&t_wd, &t_wr, &pts);
        let es = signals_of(&r, &rec);
        let d = DesiredSignals::default();
        let gains = Gains {
            k_omega: [0.8; 3],
            k_v: [1.3; 3],
        };
        let out = pbvs_law(&inputs_for(&es, &d, (&r, &rec), (&rd, &recd)), &gains).unwrap();
        let world_v = t_wc.rotation * out.twist.v;
        let expect = (t_wd.translation.vector - t_wc.translation.vector) * 1.3;
        assert!(
            (world_v - expect).norm() < 1e-12,
            "{world_v:?} vs {expect:?}"
        );
        let err_rot = (t_wc.rotation.inverse() * t_wd.rotation).to_rotation_matrix();
        let expect_w = log_so3(&err_rot) * 0.8;
        assert!((out.twist.w - expect_w).norm() < 1e-12);
        // Turning with ω for a while leaves the error about the same axis, θ e^{−K t}.
        let theta0 = log_so3(&err_rot);
        let r_after = exp_so3(&(-out.twist.w * 0.5)) * err_rot;
        let theta1 = log_so3(&r_after);
        assert!((theta1 - theta0 * (1.0 - 0.8 * 0.5)).norm() < 1e-12);
    }

    /// Classic 2.5D with the true depth: ė_v = −K_v e_v and ė_ω = −K_ω e_ω, against the
    /// open-loop model z_1* ė_v = −α_1 L_v v_c + z_1* φ and Θ̇ = −L_ω ω_c.
    #[test]
    fn classic_25d_with_true_depth_decouples_the_errors() {
        let r = exp_so3(&Vector3::new(0.2, -0.1, 0.3));
        let d = DesiredSignals {
            p_ed: Vector3::new(320.0, 240.0, 0.1),
            theta_d: Vector3::new(0.0, 0.05, 0.0),
            p_ed_dot: Vector3::new(1.0, -2.0, 0.01),
            theta_d_dot: Vector3::new(0.01, 0.0, -0.02),
        };
        let es = ErrorSignals::new(&r, 0.8, &Point2::new(350.0, 200.0), &cam(), &d).unwrap();
        let gains = Gains {
            k_omega: [1.0, 2.0, 3.0],
            k_v: [0.5, 1.5, 2.5],
        };
        let z = 0.6;
        let out = classic_25d_law(&es, &d, z, &gains).unwrap();
        let e_v_dot = es.u_term(&out.twist.v) / z + out.phi;
        let kv = Vector3::from(gains.k_v);
        assert!((e_v_dot + kv.component_mul(&es.e_v)).norm() < 1e-9);
        let e_w_dot = -crate::geometry::l_omega(&es.theta) * out.twist.w - d.theta_d_dot;
        assert!((e_w_dot + Vector3::from(gains.k_omega).component_mul(&es.e_omega)).norm() < 1e-12);
        assert!(classic_25d_law(&es, &d, f64::NAN, &gains).is_err());
        assert!(classic_25d_law(&es, &d, -1.0, &gains).is_err());
    }
}
