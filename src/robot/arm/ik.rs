//! Inverse kinematics of the camera frame: damped least squares from one seed, a search
//! over several seeds that prefers a home posture kept away from the joint limits, and the
//! diagnosis of a pose the arm reaches only past a limit.

use super::{Arm, Kind};
use crate::geometry::log_so3;
use crate::na::{DMatrix, DVector, Isometry3, Vector6};
use crate::robot::{JointLimits, RobotError};
use std::f64::consts::TAU;

/// The normalised limit margin (distance to the nearer limit over the range) a solution
/// must keep on every bounded joint to be chosen for its closeness to the home posture.
pub const KEEP_AWAY: f64 = 0.05;

/// The range a joint's angle is drawn from: its limits, or one turn when unbounded.
fn span(l: &JointLimits) -> (f64, f64) {
    if l.is_bounded() {
        (l.lower, l.upper)
    } else {
        (-std::f64::consts::PI, std::f64::consts::PI)
    }
}

/// How far `x` lies outside `[l.lower, l.upper]` (0 inside).
fn violation(x: f64, l: &JointLimits) -> f64 {
    (l.lower - x).max(x - l.upper).max(0.0)
}

impl Arm {
    /// The smallest normalised limit margin of `q`: min over bounded joints of
    /// `min(q − lower, upper − q) / (upper − lower)` (0.5 at mid-range, 0 on a limit, +∞
    /// when no joint is bounded).
    pub fn limit_margin(&self, q: &[f64]) -> f64 {
        q.iter()
            .zip(&self.joints.limits)
            .filter(|(_, l)| l.is_bounded())
            .map(|(x, l)| ((x - l.lower).min(l.upper - x)) / (l.upper - l.lower))
            .fold(f64::INFINITY, f64::min)
    }

    /// Squared distance from `q` to `home`, each joint over its range (one turn when
    /// unbounded).
    fn distance_to(&self, q: &[f64], home: &[f64]) -> f64 {
        q.iter()
            .zip(home)
            .zip(&self.joints.limits)
            .map(|((a, b), l)| {
                let (lo, hi) = span(l);
                ((a - b) / (hi - lo)).powi(2)
            })
            .sum()
    }

    /// IK seeds: `home` (when given), the mid-range configuration, then `extra` seeded
    /// pseudo-random configurations within the limits (deterministic for `rng_seed`).
    fn ik_seeds(&self, home: Option<&[f64]>, extra: usize, rng_seed: u64) -> Vec<Vec<f64>> {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(rng_seed);
        let mid: Vec<f64> = self
            .joints
            .limits
            .iter()
            .map(|l| {
                let (a, b) = span(l);
                0.5 * (a + b)
            })
            .collect();
        let mut seeds: Vec<Vec<f64>> = home.map(|h| h.to_vec()).into_iter().collect();
        seeds.push(mid);
        for _ in 0..extra {
            seeds.push(
                self.joints
                    .limits
                    .iter()
                    .map(|l| {
                        let (a, b) = span(l);
                        a + (b - a) * rng.gen_range(0.1..0.9)
                    })
                    .collect(),
            );
        }
        seeds
    }

    /// Inverse kinematics from several seeds (the mid-range configuration and `extra`
    /// seeded pseudo-random ones); among the converged solutions the one farthest from the
    /// joint limits ([`Arm::limit_margin`] maximised), so the loop starts with room to move.
    pub fn solve_ik_spread(
        &self,
        target: &Isometry3<f64>,
        extra: usize,
        rng_seed: u64,
    ) -> Result<Vec<f64>, RobotError> {
        self.solve_ik_preferring(target, None, extra, rng_seed)
    }

    /// Inverse kinematics that prefers a posture. Seeds: `home` (when given), mid-range,
    /// `extra` pseudo-random ones. With `home`, the solution chosen is the one closest to
    /// it (range-normalised distance) among those keeping [`KEEP_AWAY`] from every limit,
    /// or the one farthest from the limits when none does; without, the one farthest from
    /// the limits. When no seed converges within the limits, the error names the joint
    /// whose limit blocks the pose ([`RobotError::BlockedByLimit`]) when the pose is
    /// reachable with the limits lifted, or says the pose is out of reach.
    pub fn solve_ik_preferring(
        &self,
        target: &Isometry3<f64>,
        home: Option<&[f64]>,
        extra: usize,
        rng_seed: u64,
    ) -> Result<Vec<f64>, RobotError> {
        if let Some(h) = home {
            self.check_q(h)?;
        }
        let seeds = self.ik_seeds(home, extra, rng_seed);
        let mut found: Vec<(f64, Vec<f64>)> = Vec::new();
        let mut first_err = None;
        for seed in &seeds {
            match self.solve_ik(target, seed) {
                Ok(q) => found.push((self.limit_margin(&q), q)),
                Err(e) => {
                    first_err.get_or_insert(e);
                }
            }
        }
        let farthest = |found: &[(f64, Vec<f64>)]| {
            let mut best: Option<&(f64, Vec<f64>)> = None;
            for c in found {
                if best.is_none_or(|b| c.0 > b.0) {
                    best = Some(c);
                }
            }
            best.map(|b| b.1.clone())
        };
        let near_home = home.and_then(|h| {
            found
                .iter()
                .filter(|(m, _)| *m >= KEEP_AWAY)
                .map(|(_, q)| (self.distance_to(q, h), q))
                .min_by(|a, b| a.0.total_cmp(&b.0))
                .map(|(_, q)| q.clone())
        });
        if let Some(q) = near_home.or_else(|| farthest(&found)) {
            return Ok(q);
        }
        Err(self
            .blocking_limit(target, &seeds)
            .or(first_err)
            .unwrap_or_else(|| RobotError::BadJointVector("no IK seed".into())))
    }

    /// For a pose with no solution within the limits: solve with the limits lifted from
    /// each seed, bring revolute angles by whole turns as close to their range as they go,
    /// and name the joint of the least-violating solution that is farthest past its limit.
    /// `None` when no seed converges even without limits (out of the arm's reach).
    fn blocking_limit(&self, target: &Isometry3<f64>, seeds: &[Vec<f64>]) -> Option<RobotError> {
        let mut best: Option<(f64, usize, f64)> = None;
        for seed in seeds {
            let Ok(mut q) = self.solve_ik_from(target, seed, false) else {
                continue;
            };
            for ((x, l), kind) in q
                .iter_mut()
                .zip(&self.joints.limits)
                .zip(&self.joints.kinds)
            {
                if *kind == Kind::Revolute {
                    *x = (-3..=3)
                        .map(|k| *x + k as f64 * TAU)
                        .min_by(|a, b| violation(*a, l).total_cmp(&violation(*b, l)))
                        .unwrap_or(*x);
                }
            }
            let (worst, v) = q
                .iter()
                .zip(&self.joints.limits)
                .map(|(x, l)| violation(*x, l))
                .enumerate()
                .max_by(|a, b| a.1.total_cmp(&b.1))?;
            if best.is_none_or(|b| v < b.0) {
                best = Some((v, worst, q[worst]));
            }
        }
        let (v, joint, value) = best?;
        (v > 0.0).then(|| {
            let l = self.joints.limits[joint];
            RobotError::BlockedByLimit {
                joint: self.joints.names[joint].clone(),
                value,
                lower: l.lower,
                upper: l.upper,
            }
        })
    }

    /// Damped-least-squares (Levenberg–Marquardt) inverse kinematics for the camera pose
    /// `target`, starting at `seed` and staying within the position limits. Fails unless
    /// the result is within 1e-6 m and 1e-6 rad of the target.
    pub fn solve_ik(&self, target: &Isometry3<f64>, seed: &[f64]) -> Result<Vec<f64>, RobotError> {
        self.solve_ik_from(target, seed, true)
    }

    /// Revolute joints of `q`: the same pose with each angle taken by whole turns as close
    /// to `seed` as the limits allow (when `bounded`), away from the ±2π ends of wide ranges.
    fn wrap_towards(&self, q: &mut [f64], seed: &[f64], bounded: bool) {
        for (((qi, l), s0), kind) in q
            .iter_mut()
            .zip(&self.joints.limits)
            .zip(seed)
            .zip(&self.joints.kinds)
        {
            if *kind == Kind::Prismatic {
                continue;
            }
            let k = ((*qi - s0) / TAU).round();
            let cand = *qi - k * TAU;
            if k != 0.0 && (!bounded || (cand >= l.lower && cand <= l.upper)) {
                *qi = cand;
            }
        }
    }

    /// [`Arm::solve_ik`], within the position limits when `bounded`.
    fn solve_ik_from(
        &self,
        target: &Isometry3<f64>,
        seed: &[f64],
        bounded: bool,
    ) -> Result<Vec<f64>, RobotError> {
        self.check_q(seed)?;
        if !target.to_homogeneous().iter().all(|x| x.is_finite()) {
            return Err(RobotError::BadJointVector("IK target is not finite".into()));
        }
        let clamp = |q: &mut [f64]| {
            if bounded {
                for (qi, l) in q.iter_mut().zip(&self.joints.limits) {
                    *qi = l.clamp(*qi);
                }
            }
        };
        let err_of = |t: &Isometry3<f64>| -> Vector6<f64> {
            let ep = target.translation.vector - t.translation.vector;
            let er = log_so3(&(target.rotation * t.rotation.inverse()).to_rotation_matrix());
            Vector6::new(ep.x, ep.y, ep.z, er.x, er.y, er.z)
        };
        let mut q = seed.to_vec();
        clamp(&mut q);
        let (t, mut jac) = self.camera_pose_and_jacobian(&q);
        let mut e = err_of(&t);
        let mut lambda = 1e-2;
        let mut it = 0;
        while it < 1000 {
            if e.fixed_rows::<3>(0).norm() < 1e-9 && e.fixed_rows::<3>(3).norm() < 1e-9 {
                break;
            }
            it += 1;
            let jjt = &jac * jac.transpose();
            let mut accepted = false;
            for _ in 0..12 {
                let a = &jjt + DMatrix::identity(6, 6) * (lambda * lambda);
                let Some(y) = a
                    .cholesky()
                    .map(|c| c.solve(&DVector::from_column_slice(e.as_slice())))
                else {
                    lambda *= 10.0;
                    continue;
                };
                let dq = jac.transpose() * y;
                let mut qn: Vec<f64> = q.iter().zip(dq.iter()).map(|(a, b)| a + b).collect();
                clamp(&mut qn);
                let (tn, jn) = self.camera_pose_and_jacobian(&qn);
                let en = err_of(&tn);
                if en.norm() < e.norm() {
                    q = qn;
                    jac = jn;
                    e = en;
                    lambda = (lambda * 0.3).max(1e-9);
                    accepted = true;
                    break;
                }
                lambda *= 4.0;
            }
            if !accepted {
                break;
            }
        }
        let (pe, re) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
        if !(pe < 1e-6 && re < 1e-6 && q.iter().all(|x| x.is_finite())) {
            return Err(RobotError::IkNoConvergence {
                pos_err: pe,
                rot_err: re,
                iterations: it,
            });
        }
        self.wrap_towards(&mut q, seed, bounded);
        Ok(q)
    }
}
