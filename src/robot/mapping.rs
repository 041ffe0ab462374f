//! Camera twist → joint velocities: damped least squares with singularity-dependent
//! damping, joint position limits (lock joints heading into a limit within a margin),
//! uniform scaling to the velocity limits (direction preserved), and a null-space term
//! keeping a redundant arm's joints away from their limits.

use super::{Arm, JointLimits, RobotError};
use crate::geometry::Twist;
use crate::na::{DMatrix, DVector, Isometry3, Vector3};

/// Tuning of [`TwistMapper`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MappingConfig {
    /// Largest damping λ (same units as the Jacobian's singular values), used at a
    /// singularity; default 0.05.
    pub damping_max: f64,
    /// Smallest singular value of the (active) Jacobian below which damping starts:
    /// λ² = λ_max² (1 − (σ_min/threshold)²); default 0.04.
    pub singular_threshold: f64,
    /// Gain of the null-space joint-limit avoidance (1/s); 0 disables it; default 1.
    pub null_space_gain: f64,
    /// Distance to a position limit (rad, or m for prismatic joints) within which a joint
    /// may not move further towards it; default 0.05.
    pub limit_margin_rad: f64,
    /// How long a command is held (s): no joint may cross its limit within that time;
    /// default 1/30 (one camera frame).
    pub command_period: f64,
    /// Fraction of the URDF velocity limits the mapper may use (0, 1]; default 1.
    pub velocity_fraction: f64,
}

impl Default for MappingConfig {
    fn default() -> Self {
        Self {
            damping_max: 0.05,
            singular_threshold: 0.04,
            null_space_gain: 1.0,
            limit_margin_rad: 0.05,
            command_period: 1.0 / 30.0,
            velocity_fraction: 1.0,
        }
    }
}

impl MappingConfig {
    /// Check that every field is finite and in range.
    pub fn validate(&self) -> Result<(), RobotError> {
        let ok = self.damping_max.is_finite()
            && self.damping_max >= 0.0
            && self.singular_threshold.is_finite()
            && self.singular_threshold > 0.0
            && self.null_space_gain.is_finite()
            && self.null_space_gain >= 0.0
            && self.limit_margin_rad.is_finite()
            && self.limit_margin_rad >= 0.0
            && self.command_period.is_finite()
            && self.command_period > 0.0
            && self.velocity_fraction > 0.0
            && self.velocity_fraction <= 1.0;
        if ok {
            Ok(())
        } else {
            Err(RobotError::Config(format!(
                "invalid mapping configuration {self:?}"
            )))
        }
    }
}

/// The joint velocities for one camera twist, with what the limits did to it.
#[derive(Debug, Clone, PartialEq)]
pub struct JointCommand {
    /// Joint velocities (within the velocity limits).
    pub qdot: Vec<f64>,
    /// Damping λ used (0 away from singularities).
    pub damping: f64,
    /// Uniform scale (≤ 1) applied to meet the velocity limits and the limit-crossing bound.
    pub velocity_scale: f64,
    /// True when a limit changed the command: velocity scaling or a position-limited joint.
    pub saturated: bool,
    /// Joints held because they were within the margin of a limit and heading into it.
    pub position_limited: Vec<usize>,
    /// `J q̇` in the camera frame: the twist this command produces.
    pub achieved_twist: Twist,
    /// ‖achieved − commanded‖ / max(‖commanded‖, 1e-12) (stacked [v; ω]).
    pub twist_error: f64,
    /// True when damping or saturation changed the twist (relative error > 1e-6).
    pub twist_changed: bool,
}

/// Maps camera twists to joint velocity commands for an [`Arm`].
#[derive(Debug, Clone, Default)]
pub struct TwistMapper {
    config: MappingConfig,
}

impl TwistMapper {
    /// A mapper with `config` (checked).
    pub fn new(config: MappingConfig) -> Result<Self, RobotError> {
        config.validate()?;
        Ok(Self { config })
    }

    /// The configuration.
    pub fn config(&self) -> &MappingConfig {
        &self.config
    }

    /// Map `twist_in_camera` (v_c, ω_c in the camera frame) at configuration `q`.
    ///
    /// Invalid input (a `q` of the wrong length, non-finite values) is an error.
    pub fn try_map(
        &self,
        arm: &Arm,
        q: &[f64],
        twist_in_camera: &Twist,
    ) -> Result<JointCommand, RobotError> {
        let n = arm.dof();
        if q.len() != n || !q.iter().all(|x| x.is_finite()) {
            return Err(RobotError::BadJointVector(format!(
                "configuration {q:?} for {n} joints"
            )));
        }
        if !twist_in_camera.is_finite() {
            return Err(RobotError::BadJointVector(format!(
                "twist {twist_in_camera:?} not finite"
            )));
        }
        let c = &self.config;
        let limits = arm.joint_limits();
        let (pose, jac) = arm.camera_pose_and_jacobian(q);
        let r = pose.rotation;
        let vw = r * twist_in_camera.v;
        let ww = r * twist_in_camera.w;
        let xd = DVector::from_column_slice(&[vw.x, vw.y, vw.z, ww.x, ww.y, ww.z]);
        let q0 = null_space_objective(limits, q, c);
        let (qdot, lambda, locked) = solve_with_locks(&jac, &xd, q, &q0, limits, c);
        Ok(limited_command(
            qdot,
            lambda,
            &locked,
            (q, limits, c),
            (&jac, &pose, &xd),
        ))
    }

    /// Joint velocities given directly (a caller's own law) through the same limits as a
    /// mapped twist: a joint within the margin of a position limit and heading into it is
    /// held, then one uniform scale keeps every joint within its velocity limit and short
    /// of its position limits for one command period. `achieved_twist` is the camera
    /// twist the limited command produces; `twist_error` compares it with the unlimited
    /// command's twist.
    ///
    /// Invalid input (vectors of the wrong length, non-finite values) is an error.
    pub fn limit_joint_velocities(
        &self,
        arm: &Arm,
        q: &[f64],
        qdot: &[f64],
    ) -> Result<JointCommand, RobotError> {
        let n = arm.dof();
        for (what, v) in [("configuration", q), ("joint velocities", qdot)] {
            if v.len() != n || !v.iter().all(|x| x.is_finite()) {
                return Err(RobotError::BadJointVector(format!(
                    "{what} {v:?} for {n} joints"
                )));
            }
        }
        let c = &self.config;
        let limits = arm.joint_limits();
        let (pose, jac) = arm.camera_pose_and_jacobian(q);
        let mut v = DVector::from_column_slice(qdot);
        let xd = &jac * &v;
        let mut locked = vec![false; n];
        lock_joints_heading_into_limits(&mut v, &mut locked, q, limits, c);
        for (i, &lk) in locked.iter().enumerate() {
            if lk {
                v[i] = 0.0;
            }
        }
        Ok(limited_command(
            v,
            0.0,
            &locked,
            (q, limits, c),
            (&jac, &pose, &xd),
        ))
    }
}

/// The command for joint velocities `qdot` after the position locks: the uniform scale of
/// the velocity and limit-crossing bounds applied, and the twist it achieves against the
/// wanted world twist `xd`.
fn limited_command(
    mut qdot: DVector<f64>,
    lambda: f64,
    locked: &[bool],
    (q, limits, c): (&[f64], &[JointLimits], &MappingConfig),
    (jac, pose, xd): (&DMatrix<f64>, &Isometry3<f64>, &DVector<f64>),
) -> JointCommand {
    let n = q.len();
    let scale = limit_scale(&qdot, q, limits, c);
    qdot *= scale;

    let xa = jac * &qdot;
    let ri = pose.rotation.inverse();
    let achieved = Twist::new(
        ri * Vector3::new(xa[0], xa[1], xa[2]),
        ri * Vector3::new(xa[3], xa[4], xa[5]),
    );
    let err = (&xa - xd).norm() / xd.norm().max(1e-12);
    let position_limited: Vec<usize> = (0..n).filter(|&i| locked[i]).collect();
    let saturated = scale < 1.0 - 1e-12 || !position_limited.is_empty();
    let qdot: Vec<f64> = qdot
        .iter()
        .map(|x| if x.is_finite() { *x } else { 0.0 })
        .collect();
    JointCommand {
        qdot,
        damping: lambda,
        velocity_scale: scale,
        saturated,
        position_limited,
        achieved_twist: achieved,
        twist_error: if err.is_finite() { err } else { 1.0 },
        twist_changed: err.is_nan() || err > 1e-6,
    }
}

/// Null-space velocities away from the joint limits: the negative gradient of the barrier
/// H = Σ r² / (4 (u − q)(q − l)) (r the range), which grows as a joint nears a limit; each
/// component is bounded by the gain so the term never dominates the task through velocity
/// scaling. Zero for unbounded joints or a zero gain.
fn null_space_objective(limits: &[JointLimits], q: &[f64], c: &MappingConfig) -> Vec<f64> {
    (0..q.len())
        .map(|i| {
            let l = &limits[i];
            if !l.is_bounded() || c.null_space_gain == 0.0 {
                return 0.0;
            }
            let r = l.upper - l.lower;
            let (du, dl) = ((l.upper - q[i]).max(1e-6), (q[i] - l.lower).max(1e-6));
            let grad = r * r * (dl - du) / (4.0 * du * du * dl * dl);
            (-c.null_space_gain * grad / r.max(1e-12)).clamp(-c.null_space_gain, c.null_space_gain)
        })
        .collect()
}

/// Damped least squares for `xd` (world-frame twist), plus the projected null-space term
/// `(I − J⁺J) q0` for a redundant arm, repeated with every joint that would move further
/// into a limit (within the margin) locked, until no new joint locks. Returns the joint
/// velocities (0 for locked or non-finite entries), the damping used and the locked joints.
fn solve_with_locks(
    jac: &DMatrix<f64>,
    xd: &DVector<f64>,
    q: &[f64],
    q0: &[f64],
    limits: &[JointLimits],
    c: &MappingConfig,
) -> (DVector<f64>, f64, Vec<bool>) {
    let n = q.len();
    let mut locked = vec![false; n];
    let mut qdot = DVector::zeros(n);
    let mut lambda = 0.0;
    for _ in 0..=n {
        let mut ja = jac.clone();
        for (i, &lk) in locked.iter().enumerate() {
            if lk {
                ja.column_mut(i).fill(0.0);
            }
        }
        let (task, lam, proj) = dls(&ja, xd, c);
        lambda = lam;
        qdot = task;
        if n > 6 && c.null_space_gain > 0.0 {
            let z = DVector::from_iterator(n, (0..n).map(|i| if locked[i] { 0.0 } else { q0[i] }));
            let nz = &z - &proj * &z;
            for i in 0..n {
                if !locked[i] {
                    qdot[i] += nz[i];
                }
            }
        }
        if !lock_joints_heading_into_limits(&mut qdot, &mut locked, q, limits, c) {
            break;
        }
    }
    for i in 0..q.len() {
        if locked[i] || !qdot[i].is_finite() {
            qdot[i] = 0.0;
        }
    }
    (qdot, lambda, locked)
}

/// Zero the locked joints of `qdot` and lock every joint within the margin of a limit that
/// `qdot` moves towards it; true when a joint was newly locked.
fn lock_joints_heading_into_limits(
    qdot: &mut DVector<f64>,
    locked: &mut [bool],
    q: &[f64],
    limits: &[JointLimits],
    c: &MappingConfig,
) -> bool {
    let mut changed = false;
    for i in 0..q.len() {
        let l = &limits[i];
        if locked[i] {
            qdot[i] = 0.0;
            continue;
        }
        let near_low = q[i] - l.lower < c.limit_margin_rad && qdot[i] < 0.0;
        let near_up = l.upper - q[i] < c.limit_margin_rad && qdot[i] > 0.0;
        if near_low || near_up {
            locked[i] = true;
            changed = true;
        }
    }
    changed
}

/// The uniform scale in [0, 1] that keeps every joint within its (fractional) velocity limit
/// and short of its position limits for one command period.
fn limit_scale(qdot: &DVector<f64>, q: &[f64], limits: &[JointLimits], c: &MappingConfig) -> f64 {
    let mut scale: f64 = 1.0;
    for i in 0..q.len() {
        let l = &limits[i];
        let v = qdot[i];
        if v == 0.0 {
            continue;
        }
        let mut cap = l.velocity * c.velocity_fraction;
        let dist = if v > 0.0 {
            l.upper - q[i]
        } else {
            q[i] - l.lower
        };
        if dist.is_finite() {
            cap = cap.min(dist.max(0.0) / c.command_period);
        }
        scale = scale.min(cap / v.abs());
    }
    scale.clamp(0.0, 1.0)
}

/// Damped least squares through the SVD of `j` (6×n): returns the joint velocities, the
/// damping λ, and the projector `J⁺J` onto the row space (for the null-space term).
fn dls(
    j: &DMatrix<f64>,
    xd: &DVector<f64>,
    c: &MappingConfig,
) -> (DVector<f64>, f64, DMatrix<f64>) {
    let n = j.ncols();
    // SVD of Jᵀ (n×6, n ≥ 6 or not) gives the right singular vectors of J as U.
    let svd = j.transpose().svd(true, true);
    let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
        return (DVector::zeros(n), c.damping_max, DMatrix::zeros(n, n));
    };
    // Jᵀ = U Σ Vᵀ  ⇒  J = V Σ Uᵀ: columns of U are joint-space directions, rows of Vᵀ task.
    let sig = &svd.singular_values;
    let smax = sig.max();
    let tol = 1e-10 * smax.max(1e-300);
    // Task-space rank: min(6, n) singular values exist; the smallest non-locked one decides.
    let m = sig.len();
    let mut smin = f64::INFINITY;
    for k in 0..m {
        if sig[k] > tol {
            smin = smin.min(sig[k]);
        }
    }
    // Smallest singular value including those that should exist (a 6-task needs 6).
    let task_rank = m.min(6);
    let nonzero = (0..m).filter(|&k| sig[k] > tol).count();
    if nonzero < task_rank {
        smin = 0.0;
    }
    let lam2 = if smin < c.singular_threshold {
        let r = smin / c.singular_threshold;
        c.damping_max * c.damping_max * (1.0 - r * r)
    } else {
        0.0
    };
    let mut qd = DVector::zeros(n);
    let mut proj = DMatrix::zeros(n, n);
    for k in 0..m {
        let s = sig[k];
        if s <= tol {
            continue;
        }
        let uk = u.column(k);
        let vk = v_t.row(k).transpose();
        let coef = s / (s * s + lam2) * vk.dot(xd);
        qd += uk * coef;
        proj += uk * uk.transpose();
    }
    (qd, lam2.sqrt(), proj)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::PhysicsConfig;
    use std::path::Path;

    fn arm(name: &str) -> Arm {
        let p = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("robots")
            .join(name);
        Arm::load(&p, "camera_optical_frame", &PhysicsConfig::default()).unwrap()
    }

    #[test]
    fn exact_twist_away_from_limits_and_singularities() {
        let a = arm("arm6.urdf");
        let q = [0.3, -1.2, 1.4, -1.6, -1.57, 0.2];
        let t = Twist::new(
            Vector3::new(0.02, 0.01, -0.03),
            Vector3::new(0.05, 0.0, 0.1),
        );
        let c = TwistMapper::default().try_map(&a, &q, &t).unwrap();
        assert!(!c.saturated && c.damping == 0.0 && c.velocity_scale == 1.0);
        assert!(c.twist_error < 1e-10 && !c.twist_changed);
        assert!(
            (c.achieved_twist.v - t.v).norm() < 1e-12 && (c.achieved_twist.w - t.w).norm() < 1e-12
        );
    }

    /// The fastest joint of `qdot`, relative to its velocity limit, is exactly at it.
    fn assert_one_joint_at_its_velocity_limit(a: &Arm, qdot: &[f64]) {
        let worst = qdot
            .iter()
            .zip(a.joint_limits())
            .map(|(v, l)| v.abs() / l.velocity)
            .fold(0.0, f64::max);
        assert!(
            (worst - 1.0).abs() < 1e-9,
            "one joint at its limit: {worst}"
        );
    }

    #[test]
    fn velocity_scaling_preserves_direction() {
        let a = arm("arm6.urdf");
        let q = [0.3, -1.2, 1.4, -1.6, -1.57, 0.2];
        let t = Twist::new(Vector3::new(2.0, 1.0, -3.0), Vector3::new(5.0, 0.0, 10.0));
        let c = TwistMapper::default().try_map(&a, &q, &t).unwrap();
        assert!(c.saturated && c.velocity_scale < 1.0);
        // Achieved twist is the command scaled by velocity_scale.
        let s = c.velocity_scale;
        assert!((c.achieved_twist.v - t.v * s).norm() < 1e-9 * t.v.norm());
        assert!((c.achieved_twist.w - t.w * s).norm() < 1e-9 * t.w.norm());
        assert_one_joint_at_its_velocity_limit(&a, &c.qdot);
    }

    #[test]
    fn joint_velocities_meet_the_same_limits_as_a_mapped_twist() {
        let a = arm("arm6.urdf");
        let q = [0.3, -1.2, 1.4, -1.6, -1.57, 0.2];
        let m = TwistMapper::default();
        // Within the limits: passed as they are, the achieved twist is J q̇.
        let small = [0.01, -0.02, 0.0, 0.03, 0.0, -0.01];
        let c = m.limit_joint_velocities(&a, &q, &small).unwrap();
        assert_eq!(c.qdot, small.to_vec());
        assert!(!c.saturated && c.twist_error < 1e-12);
        // Far beyond: one uniform scale puts the fastest joint at its limit.
        let fast = [10.0, 0.0, 0.0, 0.0, 0.0, -20.0];
        let c = m.limit_joint_velocities(&a, &q, &fast).unwrap();
        assert!(c.saturated && c.velocity_scale < 1.0);
        assert!(
            (c.qdot[5] / c.qdot[0] - -2.0).abs() < 1e-12,
            "direction kept"
        );
        assert_one_joint_at_its_velocity_limit(&a, &c.qdot);
        // At a position limit, heading into it: held.
        let mut at_limit = q;
        at_limit[1] = a.joint_limits()[1].upper - 1e-3;
        let c = m
            .limit_joint_velocities(&a, &at_limit, &[0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
            .unwrap();
        assert_eq!(c.position_limited, vec![1]);
        assert_eq!(c.qdot[1], 0.0);
        // Wrong length, non-finite: errors.
        assert!(m.limit_joint_velocities(&a, &q, &[0.0; 5]).is_err());
        assert!(m
            .limit_joint_velocities(&a, &q, &[f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0])
            .is_err());
    }

    #[test]
    fn damping_grows_at_a_singularity() {
        let a = arm("arm6.urdf");
        // Wrist singularity: wrist_2 = 0 aligns wrist_1 and wrist_3 axes.
        let q = [0.3, -1.2, 1.4, -1.6, 0.0, 0.2];
        let t = Twist::new(Vector3::new(0.0, 0.0, 0.0), Vector3::new(0.1, 0.1, 0.1));
        let c = TwistMapper::default().try_map(&a, &q, &t).unwrap();
        assert!(c.damping > 0.0 && c.twist_changed);
        assert!(c.qdot.iter().all(|v| v.is_finite()));
        let c2 = TwistMapper::default()
            .try_map(&a, &[0.3, -1.2, 1.4, -1.6, -1.57, 0.2], &t)
            .unwrap();
        assert_eq!(c2.damping, 0.0);
    }

    #[test]
    fn null_space_moves_redundant_arm_away_from_limits_without_moving_camera() {
        let a = arm("arm7.urdf");
        // Joint 1 near its upper limit; zero twist: only the null-space term acts.
        let q = [2.7, -0.4, 0.1, -2.2, 0.1, 1.9, 0.6];
        let c = TwistMapper::default()
            .try_map(&a, &q, &Twist::zero())
            .unwrap();
        assert!(
            c.qdot[0] < 0.0,
            "joint 1 moves back from its limit: {:?}",
            c.qdot
        );
        let j = a.camera_jacobian(&q);
        let xd = &j * DVector::from_column_slice(&c.qdot);
        assert!(xd.norm() < 1e-9, "camera stays still: {xd}");
        // A 6-DOF arm has no null space: zero twist gives zero motion.
        let a6 = arm("arm6.urdf");
        let c6 = TwistMapper::default()
            .try_map(&a6, &[0.3, -1.2, 1.4, -1.6, -1.57, 0.2], &Twist::zero())
            .unwrap();
        assert!(c6.qdot.iter().all(|v| v.abs() < 1e-12));
    }

    #[test]
    fn invalid_input_is_an_error() {
        let a = arm("arm6.urdf");
        let t = Twist::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::zeros());
        let m = TwistMapper::default();
        assert!(m.try_map(&a, &[0.0; 6], &t).is_err());
        assert!(m.try_map(&a, &[f64::INFINITY; 6], &Twist::zero()).is_err());
        assert!(m.try_map(&a, &[0.0; 5], &Twist::zero()).is_err());
        assert!(TwistMapper::new(MappingConfig {
            command_period: 0.0,
            ..Default::default()
        })
        .is_err());
    }
}
