//! Rotation helpers and the paper's interaction matrices: skew matrices, the axis–angle
//! exponential and logarithm (well behaved near θ = 0 and θ = π), `sinc`, `L_ω` and `L_v`.
//!
//! Pure math: no I/O, no global state.

use crate::na::{Matrix3, Rotation3, Vector3};

/// A camera twist: linear velocity `v` and angular velocity `w`, both expressed in the
/// camera frame F (the paper's v_c and ω_c).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Linear velocity v_c (m/s).
    pub v: Vector3<f64>,
    /// Angular velocity ω_c (rad/s).
    pub w: Vector3<f64>,
}

impl Twist {
    /// A twist from its linear and angular parts.
    pub fn new(v: Vector3<f64>, w: Vector3<f64>) -> Self {
        Self { v, w }
    }

    /// The zero twist.
    pub fn zero() -> Self {
        Self::default()
    }

    /// [v_x, v_y, v_z, ω_x, ω_y, ω_z].
    pub fn to_array(&self) -> [f64; 6] {
        [self.v.x, self.v.y, self.v.z, self.w.x, self.w.y, self.w.z]
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.v.iter().chain(self.w.iter()).all(|x| x.is_finite())
    }
}

/// The skew-symmetric matrix `[a]×` with `[a]× b = a × b`.
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// The vector of a skew-symmetric matrix (its antisymmetric part, to be exact).
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (m[(2, 1)] - m[(1, 2)]),
        0.5 * (m[(0, 2)] - m[(2, 0)]),
        0.5 * (m[(1, 0)] - m[(0, 1)]),
    )
}

/// `sinc(x) = sin(x)/x`, with its Taylor series near 0.
pub fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        let x2 = x * x;
        1.0 - x2 / 6.0 + x2 * x2 / 120.0
    } else {
        x.sin() / x
    }
}

/// The rotation `exp([Θ]×)` of an axis–angle vector Θ = u θ (Rodrigues' formula).
pub fn exp_so3(theta: &Vector3<f64>) -> Rotation3<f64> {
    let t2 = theta.norm_squared();
    let t = t2.sqrt();
    // a = sin t / t, b = (1 - cos t) / t²
    let (a, b) = if t < 1e-4 {
        (
            1.0 - t2 / 6.0 + t2 * t2 / 120.0,
            0.5 - t2 / 24.0 + t2 * t2 / 720.0,
        )
    } else {
        (t.sin() / t, (1.0 - t.cos()) / t2)
    };
    let k = skew(theta);
    let m = Matrix3::identity() + k * a + k * k * b;
    Rotation3::from_matrix_unchecked(m)
}

/// The rotation nearest to an almost-orthogonal matrix (Newton iterations of the polar
/// decomposition, sign fixed to det = +1).
pub fn nearest_rotation(m: &Matrix3<f64>) -> Rotation3<f64> {
    let mut r = *m;
    if r.determinant() < 0.0 {
        r = -r;
    }
    for _ in 0..8 {
        let Some(inv_t) = r.try_inverse().map(|i| i.transpose()) else {
            break;
        };
        let next = (r + inv_t) * 0.5;
        let delta = (next - r).norm();
        r = next;
        if delta < 1e-16 {
            break;
        }
    }
    Rotation3::from_matrix_unchecked(r)
}

/// The axis–angle vector Θ = u θ of a rotation, θ ∈ [0, π].
///
/// Well behaved near θ = 0 (first-order series) and near θ = π (axis from the symmetric
/// part, sign from the antisymmetric part), unlike `arccos` + `(R − Rᵀ)/(2 sin θ)`.
pub fn log_so3(r: &Rotation3<f64>) -> Vector3<f64> {
    let m = r.matrix();
    let w = vee(m); // = sin θ · u
    let s = w.norm();
    let c = 0.5 * (m.trace() - 1.0);
    let theta = s.atan2(c.clamp(-1.0, 1.0));
    if theta < 1e-6 {
        // R ≈ I + [Θ]× : Θ ≈ w (error O(θ³)).
        return w * (1.0 + theta * theta / 6.0);
    }
    if theta < std::f64::consts::PI - 1e-3 {
        return w * (theta / s);
    }
    // Near π: R + Rᵀ = 2 I + 2(1 − cos θ) [u]×² = 2 cos θ I + 2 (1 − cos θ) u uᵀ.
    let one_minus_c = 1.0 - c;
    let b = (m + m.transpose()) * 0.5 - Matrix3::identity() * c; // (1 − c) u uᵀ
                                                                 // Pick the column with the largest diagonal for a stable axis.
    let (mut k, mut best) = (0, b[(0, 0)]);
    for i in 1..3 {
        if b[(i, i)] > best {
            best = b[(i, i)];
            k = i;
        }
    }
    let mut u = b.column(k).into_owned() / (best.max(0.0) * one_minus_c).sqrt().max(1e-300);
    u /= u.norm().max(1e-300);
    // Sign of the axis from sin θ · u = w.
    if u.dot(&w) < 0.0 {
        u = -u;
    }
    u * theta
}

/// `L_ω = I − (θ/2)[u]× + (1 − sinc θ / sinc²(θ/2)) [u]×²`, so that `Θ̇ = −L_ω ω_c`.
///
/// Written with Θ = u θ to avoid dividing by θ: `[u]× θ = [Θ]×`, and the last term is
/// `c(θ) [Θ]×²` with `c(θ) = (1 − sinc θ / sinc²(θ/2)) / θ²` (→ 1/12 as θ → 0).
pub fn l_omega(theta_vec: &Vector3<f64>) -> Matrix3<f64> {
    let t = theta_vec.norm();
    let k = skew(theta_vec);
    let c = if t < 1e-3 {
        let t2 = t * t;
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0
    } else {
        (1.0 - sinc(t) / (sinc(0.5 * t) * sinc(0.5 * t))) / (t * t)
    };
    Matrix3::identity() - k * 0.5 + k * k * c
}

/// Solve `L_ω x = b` (L_ω is invertible for θ ∈ (−π, π)). Returns `None` when the
/// system is numerically singular (θ at ±π) or any input is non-finite.
pub fn solve_l_omega(theta_vec: &Vector3<f64>, b: &Vector3<f64>) -> Option<Vector3<f64>> {
    let l = l_omega(theta_vec);
    let x = l.lu().solve(b)?;
    x.iter().all(|v| v.is_finite()).then_some(x)
}

/// `L_v = (A with u0, v0 zeroed) · [[1, 0, −m_x], [0, 1, −m_y], [0, 0, 1]]` for the
/// normalised coordinates `m_1 = (m_x, m_y, 1)` of feature 1.
pub fn l_v(a: &Matrix3<f64>, m1: &Vector3<f64>) -> Matrix3<f64> {
    let mut a0 = *a;
    a0[(0, 2)] = 0.0;
    a0[(1, 2)] = 0.0;
    let b = Matrix3::new(1.0, 0.0, -m1.x, 0.0, 1.0, -m1.y, 0.0, 0.0, 1.0);
    a0 * b
}

/// Motion over `dt` of a frame moving with a constant body twist (v, ω expressed in the
/// moving frame): the SE(3) exponential, returned as (rotation, translation) of the new
/// frame in the old one.
pub fn se3_exp_body(twist: &Twist, dt: f64) -> (Rotation3<f64>, Vector3<f64>) {
    let phi = twist.w * dt;
    let rho = twist.v * dt;
    let t2 = phi.norm_squared();
    let t = t2.sqrt();
    // V = I + b [φ]× + c [φ]×², b = (1 − cos t)/t², c = (t − sin t)/t³
    let (b, c) = if t < 1e-4 {
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        ((1.0 - t.cos()) / t2, (t - t.sin()) / (t2 * t))
    };
    let k = skew(&phi);
    let v = Matrix3::identity() + k * b + k * k * c;
    (exp_so3(&phi), v * rho)
}

/// Angle (rad) of the rotation `a⁻¹ b`.
pub fn rotation_angle_between(a: &Rotation3<f64>, b: &Rotation3<f64>) -> f64 {
    log_so3(&(a.inverse() * b)).norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_axis(rng: &mut ChaCha8Rng) -> Vector3<f64> {
        loop {
            let v = Vector3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            );
            let n = v.norm();
            if n > 0.1 && n < 1.0 {
                return v / n;
            }
        }
    }

    #[test]
    fn skew_is_cross_product() {
        let a = Vector3::new(0.3, -1.2, 2.0);
        let b = Vector3::new(-0.7, 0.1, 0.5);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
        assert!((vee(&skew(&a)) - a).norm() < 1e-15);
    }

    #[test]
    fn exp_log_round_trip_all_angles() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        for i in 0..2000 {
            let u = random_axis(&mut rng);
            let theta = match i % 4 {
                0 => rng.gen_range(0.0..1e-7),
                1 => std::f64::consts::PI - rng.gen_range(0.0..1e-6),
                _ => rng.gen_range(0.0..std::f64::consts::PI),
            };
            let r = exp_so3(&(u * theta));
            assert!((r.matrix().determinant() - 1.0).abs() < 1e-12);
            let back = log_so3(&r);
            let r2 = exp_so3(&back);
            assert!(
                (r2.matrix() - r.matrix()).norm() < 1e-12,
                "theta {theta}: {back:?}"
            );
            if theta < std::f64::consts::PI - 1e-3 {
                assert!((back - u * theta).norm() < 1e-10, "theta {theta}");
            }
        }
    }

    #[test]
    fn exp_matches_nalgebra() {
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        for _ in 0..200 {
            let th = random_axis(&mut rng) * rng.gen_range(0.0..3.0);
            let r = exp_so3(&th);
            let r_na = Rotation3::new(th);
            assert!((r.matrix() - r_na.matrix()).norm() < 1e-12);
        }
    }

    #[test]
    fn se3_exp_matches_fine_integration() {
        let tw = Twist::new(Vector3::new(0.1, -0.2, 0.3), Vector3::new(0.5, 0.2, -0.4));
        let (r, p) = se3_exp_body(&tw, 0.7);
        // Integrate ṗ = R v, Ṙ = R [ω]× with many small steps.
        let n = 20000;
        let h = 0.7 / n as f64;
        let mut rr = Rotation3::identity();
        let mut pp = Vector3::zeros();
        for _ in 0..n {
            let (dr, dp) = (exp_so3(&(tw.w * h)), tw.v * h);
            pp += rr * (exp_so3(&(tw.w * (h / 2.0))) * dp);
            rr *= dr;
        }
        assert!((rr.matrix() - r.matrix()).norm() < 1e-9);
        assert!((pp - p).norm() < 1e-8, "{pp:?} vs {p:?}");
    }

    #[test]
    fn sinc_is_continuous_at_switch() {
        let a = sinc(0.99999e-4);
        let b = sinc(1.00001e-4);
        assert!((a - b).abs() < 1e-12);
        assert!((sinc(0.0) - 1.0).abs() < 1e-15);
    }

    /// Θ̇ = −L_ω ω_c when Ṙ = −[ω_c]× R (R maps F* into F, ω_c expressed in F).
    #[test]
    fn l_omega_matches_finite_differences() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for i in 0..300 {
            let theta = if i % 10 == 0 {
                1e-5
            } else {
                rng.gen_range(0.0..3.0)
            };
            let th = random_axis(&mut rng) * theta;
            let w = random_axis(&mut rng) * rng.gen_range(0.1..2.0);
            let r = exp_so3(&th);
            let h = 1e-6;
            // R(t+h) = exp(−[ω]× h) R(t)
            let rp = exp_so3(&(-w * h)) * r;
            let rm = exp_so3(&(w * h)) * r;
            let fd = (log_so3(&rp) - log_so3(&rm)) / (2.0 * h);
            let model = -l_omega(&th) * w;
            assert!(
                (fd - model).norm() < 1e-6,
                "θ={theta}: fd {fd:?} vs {model:?}"
            );
        }
    }

    #[test]
    fn l_omega_is_identity_at_zero_and_solvable() {
        assert!((l_omega(&Vector3::zeros()) - Matrix3::identity()).norm() < 1e-15);
        let th = Vector3::new(0.4, -1.0, 0.7);
        let b = Vector3::new(1.0, 2.0, 3.0);
        let x = solve_l_omega(&th, &b).unwrap();
        assert!((l_omega(&th) * x - b).norm() < 1e-12);
        assert!(solve_l_omega(&Vector3::new(f64::NAN, 0.0, 0.0), &b).is_none());
    }

    #[test]
    fn l_v_structure() {
        let a = Matrix3::new(800.0, 0.0, 320.0, 0.0, 810.0, 240.0, 0.0, 0.0, 1.0);
        let m = Vector3::new(0.1, -0.2, 1.0);
        let l = l_v(&a, &m);
        let expected = Matrix3::new(800.0, 0.0, -80.0, 0.0, 810.0, 162.0, 0.0, 0.0, 1.0);
        assert!((l - expected).norm() < 1e-12);
    }
}
