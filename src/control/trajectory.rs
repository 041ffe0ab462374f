//! The desired trajectory: p_ed(t), Θ_d(t) and their derivatives from the desired images
//! (constant for regulation, smoothed samples for tracking).

use super::signals::DesiredSignals;
use super::ControlError;
use crate::na::{Matrix3, Vector3};

/// A desired trajectory: constant (regulation) or sampled desired images smoothed into
/// continuous p_ed(t), Θ_d(t) with derivatives (Remark 1).
#[derive(Debug, Clone, PartialEq)]
pub enum DesiredTrajectory {
    /// One desired image: constant p_ed and Θ_d, zero derivatives.
    Constant {
        /// p_ed.
        p_ed: Vector3<f64>,
        /// Θ_d.
        theta_d: Vector3<f64>,
    },
    /// Samples at a fixed period, smoothed by local quadratic (Savitzky–Golay) fits at the
    /// knots and joined by cubic Hermite segments (C¹ in time).
    Sampled {
        /// Time of the first sample.
        t0: f64,
        /// Sample period.
        dt: f64,
        /// Smoothed [p_ed, Θ_d] at the knots.
        values: Vec<[f64; 6]>,
        /// Their time derivatives at the knots.
        slopes: Vec<[f64; 6]>,
    },
}

impl DesiredTrajectory {
    /// Smooth samples `[p_ed, Θ_d]` taken every `dt` from `t0` with a (2h+1)-sample local
    /// quadratic fit (windows shrink, one-sided, at the ends).
    pub fn from_samples(
        t0: f64,
        dt: f64,
        samples: &[[f64; 6]],
        half_window: usize,
    ) -> Result<Self, ControlError> {
        if samples.len() < 3 {
            return Err(ControlError::Trajectory(format!(
                "needs at least 3 samples, got {}",
                samples.len()
            )));
        }
        if !(dt.is_finite() && dt > 0.0 && t0.is_finite()) {
            return Err(ControlError::Trajectory(format!("bad sample period {dt}")));
        }
        if samples.iter().flatten().any(|v| !v.is_finite()) {
            return Err(ControlError::NonFinite("desired sample"));
        }
        let n = samples.len();
        let h = half_window.max(1);
        let mut values = Vec::with_capacity(n);
        let mut slopes = Vec::with_capacity(n);
        for i in 0..n {
            let lo = i.saturating_sub(h);
            let hi = (i + h).min(n - 1);
            let (lo, hi) = if hi - lo < 2 {
                (lo.min(n - 3), (lo.min(n - 3) + 2).max(hi))
            } else {
                (lo, hi)
            };
            // Least squares quadratic in τ = (j − i) (units of samples).
            let mut m = Matrix3::zeros();
            for j in lo..=hi {
                let tau = j as f64 - i as f64;
                let b = Vector3::new(1.0, tau, tau * tau);
                m += b * b.transpose();
            }
            let Some(inv) = m.try_inverse() else {
                return Err(ControlError::Trajectory("singular smoothing fit".into()));
            };
            let mut val = [0.0; 6];
            let mut slope = [0.0; 6];
            for c in 0..6 {
                let mut rhs = Vector3::zeros();
                for (j, s) in samples.iter().enumerate().take(hi + 1).skip(lo) {
                    let tau = j as f64 - i as f64;
                    rhs += Vector3::new(1.0, tau, tau * tau) * s[c];
                }
                let coef = inv * rhs;
                val[c] = coef[0];
                slope[c] = coef[1] / dt;
            }
            values.push(val);
            slopes.push(slope);
        }
        Ok(Self::Sampled {
            t0,
            dt,
            values,
            slopes,
        })
    }

    /// The desired signals at time `t` (held at the ends of a sampled trajectory).
    pub fn eval(&self, t: f64) -> DesiredSignals {
        match self {
            Self::Constant { p_ed, theta_d } => DesiredSignals {
                p_ed: *p_ed,
                theta_d: *theta_d,
                ..Default::default()
            },
            Self::Sampled {
                t0,
                dt,
                values,
                slopes,
            } => {
                let n = values.len();
                let x = ((t - t0) / dt).clamp(0.0, (n - 1) as f64);
                let x = if x.is_finite() { x } else { 0.0 };
                let i = (x.floor() as usize).min(n - 2);
                let s = x - i as f64;
                let (h00, h10, h01, h11) = (
                    2.0 * s * s * s - 3.0 * s * s + 1.0,
                    s * s * s - 2.0 * s * s + s,
                    -2.0 * s * s * s + 3.0 * s * s,
                    s * s * s - s * s,
                );
                let (d00, d10, d01, d11) = (
                    6.0 * s * s - 6.0 * s,
                    3.0 * s * s - 4.0 * s + 1.0,
                    -6.0 * s * s + 6.0 * s,
                    3.0 * s * s - 2.0 * s,
                );
                let mut out = [0.0; 6];
                let mut der = [0.0; 6];
                for c in 0..6 {
                    let (p0, p1) = (values[i][c], values[i + 1][c]);
                    let (m0, m1) = (slopes[i][c] * dt, slopes[i + 1][c] * dt);
                    out[c] = h00 * p0 + h10 * m0 + h01 * p1 + h11 * m1;
                    der[c] = (d00 * p0 + d10 * m0 + d01 * p1 + d11 * m1) / dt;
                }
                let beyond = t < *t0 || t > t0 + dt * (n - 1) as f64;
                DesiredSignals {
                    p_ed: Vector3::new(out[0], out[1], out[2]),
                    theta_d: Vector3::new(out[3], out[4], out[5]),
                    p_ed_dot: if beyond {
                        Vector3::zeros()
                    } else {
                        Vector3::new(der[0], der[1], der[2])
                    },
                    theta_d_dot: if beyond {
                        Vector3::zeros()
                    } else {
                        Vector3::new(der[3], der[4], der[5])
                    },
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn desired_trajectory_recovers_smooth_signal_and_derivative() {
        let dt = 1.0 / 30.0;
        let f = |t: f64| {
            [
                t.sin(),
                (2.0 * t).cos(),
                0.1 * t,
                0.3 * t.sin(),
                0.0,
                -0.2 * t,
            ]
        };
        let df = |t: f64| {
            [
                t.cos(),
                -2.0 * (2.0 * t).sin(),
                0.1,
                0.3 * t.cos(),
                0.0,
                -0.2,
            ]
        };
        let samples: Vec<_> = (0..90).map(|k| f(k as f64 * dt)).collect();
        let tr = DesiredTrajectory::from_samples(0.0, dt, &samples, 3).unwrap();
        for k in 10..80 {
            let t = k as f64 * dt + 0.37 * dt;
            let s = tr.eval(t);
            let (v, d) = (f(t), df(t));
            assert!((s.p_ed.x - v[0]).abs() < 1e-3);
            assert!((s.p_ed_dot.x - d[0]).abs() < 1e-2);
            assert!((s.p_ed_dot.y - d[1]).abs() < 5e-2);
            assert!((s.theta_d_dot.z - d[5]).abs() < 1e-9);
        }
        assert!(DesiredTrajectory::from_samples(0.0, dt, &samples[..2], 3).is_err());
    }
}
