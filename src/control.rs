//! The paper's error signals, controller (eqs. 13–14), concurrent-learning depth estimator
//! (eq. 15 in the MATH.md form), desired-trajectory smoothing and scene reconstruction.
//!
//! Pure math: no I/O, no global state. Time enters only as sample times and step lengths
//! handed in by the caller (the runner in [`crate::sim`] owns time).

use std::collections::VecDeque;

use crate::camera::Intrinsics;
use crate::geometry::{l_v, log_so3, skew, solve_l_omega, Twist};
use crate::homography::{
    measure, EstimateOptions, HomographyError, HomographyMeasurement, NormalTracker,
    NormalTrackerConfig,
};
use crate::na::{Matrix3, Point2, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Errors of the control room.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControlError {
    /// A signal handed in is NaN or infinite.
    #[error("non-finite {0}")]
    NonFinite(&'static str),
    /// α₁ must be positive (feature 1 in front of both cameras).
    #[error("depth ratio α₁ = {0} is not positive")]
    BadDepthRatio(f64),
    /// L_ω is singular (rotation error at ±π).
    #[error("L_ω is singular (rotation error θ = {0} rad, at ±π)")]
    SingularLOmega(f64),
    /// L_v is singular (bad intrinsics).
    #[error("L_v is singular")]
    SingularLv,
    /// A configuration value is out of range.
    #[error("invalid {field}: {value} ({why})")]
    InvalidConfig {
        /// Which field.
        field: &'static str,
        /// Its value.
        value: f64,
        /// What is required.
        why: &'static str,
    },
    /// The desired trajectory needs samples.
    #[error("desired trajectory: {0}")]
    Trajectory(String),
}

fn finite3(v: &Vector3<f64>, what: &'static str) -> Result<(), ControlError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ControlError::NonFinite(what))
    }
}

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

    /// φ = L_v [m_1]× ω_c − ṗ_ed for a camera angular velocity ω_c.
    pub fn phi(&self, omega: &Vector3<f64>, p_ed_dot: &Vector3<f64>) -> Vector3<f64> {
        self.l_v * skew(&self.m1) * omega - p_ed_dot
    }

    /// U = −α_1 L_v v_c: the right-hand side of z_1* Y = U for a linear velocity v_c.
    pub fn u_term(&self, v: &Vector3<f64>) -> Vector3<f64> {
        -(self.l_v * v) * self.alpha1
    }
}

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

/// How Y_k = ė_v(t_k) − φ(t_k) is obtained for the history stack.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "form", rename_all = "kebab-case", deny_unknown_fields)]
pub enum RegressorForm {
    /// Integral form over a window of `window_frames` frame intervals: Y = (e_v(t) −
    /// e_v(t−Δ) − ∫φ)/Δ, U = (∫ −α_1 L_v v_c)/Δ (no derivative; averages pixel noise).
    /// Dividing by Δ keeps z_1* Y = U and makes γ_2 mean the same as in the derivative
    /// form (MATH.md's raw integrals need γ_2 scaled by 1/Δ² instead).
    Integral {
        /// Window length Δ in frame intervals.
        window_frames: usize,
    },
    /// Centred Savitzky–Golay derivative of e_v over 2h + 1 frames (quadratic fit); the
    /// sample of frame k − h enters the stack when frame k arrives.
    SavitzkyGolay {
        /// Half window h.
        half_window: usize,
    },
}

/// Settings of the concurrent-learning depth estimator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EstimatorConfig {
    /// γ_1 > 0 (order 1e-6 with pixel units).
    pub gamma1: f64,
    /// γ_2 ≥ 0; 0 gives the classical gradient law.
    pub gamma2: f64,
    /// History stack size N.
    pub stack_size: usize,
    /// ẑ_1*(0), metres.
    pub z_hat0: f64,
    /// How Y_k is measured.
    pub form: RegressorForm,
    /// A sample enters the stack only if ‖Y‖² exceeds this (finite-excitation threshold).
    pub min_excitation: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            gamma1: 2e-6,
            gamma2: 1.0,
            stack_size: 20,
            z_hat0: 0.25,
            form: RegressorForm::Integral { window_frames: 10 },
            min_excitation: 1e-9,
        }
    }
}

impl EstimatorConfig {
    /// Check ranges.
    pub fn validate(&self) -> Result<(), ControlError> {
        let bad = |field, value: f64, why| Err(ControlError::InvalidConfig { field, value, why });
        if !(self.gamma1.is_finite() && self.gamma1 > 0.0) {
            return bad("gamma1", self.gamma1, "must be positive");
        }
        if !(self.gamma2.is_finite() && self.gamma2 >= 0.0) {
            return bad("gamma2", self.gamma2, "must be ≥ 0");
        }
        if self.stack_size == 0 {
            return bad("stack_size", 0.0, "must be ≥ 1");
        }
        if !self.z_hat0.is_finite() {
            return bad("z_hat0", self.z_hat0, "must be finite");
        }
        if !(self.min_excitation.is_finite() && self.min_excitation >= 0.0) {
            return bad("min_excitation", self.min_excitation, "must be ≥ 0");
        }
        match self.form {
            RegressorForm::Integral { window_frames: 0 } => {
                bad("window_frames", 0.0, "must be ≥ 1")
            }
            RegressorForm::SavitzkyGolay { half_window: 0 } => {
                bad("half_window", 0.0, "must be ≥ 1")
            }
            _ => Ok(()),
        }
    }
}

/// One recorded pair (Y_k, U_k) with z_1* Y_k = U_k.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StackSample {
    /// Time t_k the sample refers to.
    pub t: f64,
    /// Y_k.
    pub y: Vector3<f64>,
    /// U_k.
    pub u: Vector3<f64>,
}

/// The history stack: N slots, a new sample replacing the weakest one only if that
/// increases λ_z = Σ‖Y_k‖² (Remark 2).
#[derive(Debug, Clone, PartialEq)]
pub struct HistoryStack {
    capacity: usize,
    samples: Vec<StackSample>,
}

impl HistoryStack {
    /// An empty stack of `capacity` slots.
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity: capacity.max(1),
            samples: Vec::with_capacity(capacity),
        }
    }

    /// Offer a sample; returns true when it was stored.
    pub fn offer(&mut self, s: StackSample) -> bool {
        if !(s.y.iter().chain(s.u.iter()).all(|v| v.is_finite())) {
            return false;
        }
        if self.samples.len() < self.capacity {
            self.samples.push(s);
            return true;
        }
        let (weakest, w) = self
            .samples
            .iter()
            .enumerate()
            .map(|(i, x)| (i, x.y.norm_squared()))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
        if s.y.norm_squared() > w {
            self.samples[weakest] = s;
            true
        } else {
            false
        }
    }

    /// λ_z = Σ‖Y_k‖².
    pub fn lambda_z(&self) -> f64 {
        self.samples.iter().map(|s| s.y.norm_squared()).sum()
    }

    /// Σ Y_kᵀ U_k.
    pub fn sum_yu(&self) -> f64 {
        self.samples.iter().map(|s| s.y.dot(&s.u)).sum()
    }

    /// The stored samples.
    pub fn samples(&self) -> &[StackSample] {
        &self.samples
    }
}

/// What the estimator needs from one camera frame. Twists are the *realised* ones
/// (encoders through the Jacobian), never the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EstimatorSample {
    /// Frame time.
    pub t: f64,
    /// Error signals of this frame.
    pub errors: ErrorSignals,
    /// p_ed at this frame.
    pub p_ed: Vector3<f64>,
    /// ṗ_ed at this frame.
    pub p_ed_dot: Vector3<f64>,
    /// Realised camera twist at the frame instant.
    pub twist: Twist,
    /// ∫ of the realised twist (components in the moving frame F) since the previous
    /// frame, as integrated at the physics rate; zero for the first frame.
    pub twist_integral: Twist,
}

#[derive(Debug, Clone, Copy)]
struct Record {
    t: f64,
    e_v: Vector3<f64>,
    p_ed: Vector3<f64>,
    /// L_v [m_1]×
    lm: Matrix3<f64>,
    /// α_1 L_v
    al: Matrix3<f64>,
    /// Y contribution of the interval ending here: ∫ L_v[m]×ω (trapezoid on the matrix).
    int_lm_w: Vector3<f64>,
    /// U contribution of the interval ending here: ∫ −α_1 L_v v.
    int_u: Vector3<f64>,
    phi: Vector3<f64>,
    u: Vector3<f64>,
}

/// Eq. 15 (MATH.md form): dẑ/dt = γ_1 e_vᵀ φ + γ_1 γ_2 Σ_k Y_kᵀ (U_k − Y_k ẑ).
#[derive(Debug, Clone)]
pub struct DepthEstimator {
    config: EstimatorConfig,
    depth_estimate: f64,
    history_stack: HistoryStack,
    records: VecDeque<Record>,
    excitation_time: Option<f64>,
}

impl DepthEstimator {
    /// A new estimator at ẑ_1* = `config.z_hat0`.
    pub fn new(config: EstimatorConfig) -> Result<Self, ControlError> {
        config.validate()?;
        Ok(Self {
            config,
            depth_estimate: config.z_hat0,
            history_stack: HistoryStack::new(config.stack_size),
            records: VecDeque::new(),
            excitation_time: None,
        })
    }

    /// ẑ_1*.
    pub fn depth_estimate(&self) -> f64 {
        self.depth_estimate
    }

    /// λ_z = Σ‖Y_k‖² of the history stack.
    pub fn lambda_z(&self) -> f64 {
        self.history_stack.lambda_z()
    }

    /// The time T at which λ_z first became positive (Assumption 1), if it has.
    pub fn excitation_time(&self) -> Option<f64> {
        self.excitation_time
    }

    /// The history stack.
    pub fn history_stack(&self) -> &HistoryStack {
        &self.history_stack
    }

    /// The configuration.
    pub fn config(&self) -> &EstimatorConfig {
        &self.config
    }

    /// Record one frame and offer the stack whatever (Y, U) it completes.
    pub fn observe(&mut self, s: &EstimatorSample) -> Result<(), ControlError> {
        let e = &s.errors;
        for (v, what) in [
            (e.e_v, "e_v"),
            (s.p_ed, "p_ed"),
            (s.twist.v, "realised v_c"),
            (s.twist.w, "realised ω_c"),
            (s.twist_integral.v, "∫v_c"),
            (s.twist_integral.w, "∫ω_c"),
        ] {
            finite3(&v, what)?;
        }
        let lm = e.l_v * skew(&e.m1);
        let al = e.l_v * e.alpha1;
        let (int_lm_w, int_u) = match self.records.back() {
            Some(prev) => (
                (prev.lm + lm) * 0.5 * s.twist_integral.w,
                -((prev.al + al) * 0.5 * s.twist_integral.v),
            ),
            None => (Vector3::zeros(), Vector3::zeros()),
        };
        let rec = Record {
            t: s.t,
            e_v: e.e_v,
            p_ed: s.p_ed,
            lm,
            al,
            int_lm_w,
            int_u,
            phi: lm * s.twist.w - s.p_ed_dot,
            u: -(al * s.twist.v),
        };
        self.records.push_back(rec);
        let candidate = match self.config.form {
            RegressorForm::Integral { window_frames } => {
                while self.records.len() > window_frames + 1 {
                    self.records.pop_front();
                }
                if self.records.len() == window_frames + 1 {
                    let first = self.records.front().copied().unwrap_or(rec);
                    let mut y = rec.e_v - first.e_v + (rec.p_ed - first.p_ed);
                    let mut u = Vector3::zeros();
                    for r in self.records.iter().skip(1) {
                        y -= r.int_lm_w;
                        u += r.int_u;
                    }
                    // Divide both sides by Δ: window averages of ė_v − φ and −α_1 L_v v_c,
                    // so γ_2 means the same as with a derivative (z_1* Y = U still holds).
                    let span = rec.t - first.t;
                    (span > 0.0).then(|| StackSample {
                        t: s.t,
                        y: y / span,
                        u: u / span,
                    })
                } else {
                    None
                }
            }
            RegressorForm::SavitzkyGolay { half_window } => {
                let len = 2 * half_window + 1;
                while self.records.len() > len {
                    self.records.pop_front();
                }
                if self.records.len() == len {
                    let centre = self.records[half_window];
                    let span = rec.t - self.records[0].t;
                    let dt = span / (len - 1) as f64;
                    if !(dt > 0.0) {
                        None
                    } else {
                        let h = half_window as f64;
                        let denom = h * (h + 1.0) * (2.0 * h + 1.0) / 3.0 * dt;
                        let mut de = Vector3::zeros();
                        for (j, r) in self.records.iter().enumerate() {
                            de += r.e_v * (j as f64 - h);
                        }
                        de /= denom;
                        // The twist is held between frames and the centred derivative
                        // straddles the centre frame: average φ and U over the intervals
                        // on both sides of it.
                        let after = self.records[half_window + 1];
                        Some(StackSample {
                            t: centre.t,
                            y: de - (centre.phi + after.phi) * 0.5,
                            u: (centre.u + after.u) * 0.5,
                        })
                    }
                } else {
                    None
                }
            }
        };
        if let Some(c) = candidate {
            if c.y.norm_squared() > self.config.min_excitation {
                self.history_stack.offer(c);
            }
        }
        if self.excitation_time.is_none() && self.lambda_z() > self.config.min_excitation {
            self.excitation_time = Some(s.t);
        }
        Ok(())
    }

    /// Integrate eq. 15 over `dt` holding e_v and φ (the gradient term) and the stack.
    /// The concurrent-learning part is linear in ẑ and is integrated exactly
    /// (exponential), so the update is stable for any γ_1 γ_2 λ_z dt.
    pub fn advance(
        &mut self,
        e_v: &Vector3<f64>,
        phi: &Vector3<f64>,
        dt: f64,
    ) -> Result<f64, ControlError> {
        finite3(e_v, "e_v")?;
        finite3(phi, "φ")?;
        if !(dt.is_finite() && dt >= 0.0) {
            return Err(ControlError::InvalidConfig {
                field: "dt",
                value: dt,
                why: "must be ≥ 0",
            });
        }
        let g = self.config.gamma1 * e_v.dot(phi);
        let a = self.config.gamma1 * self.config.gamma2 * self.history_stack.lambda_z();
        let z = self.depth_estimate;
        let next = if a * dt > 1e-12 {
            let b = self.config.gamma1 * self.config.gamma2 * self.history_stack.sum_yu();
            // ż = g + b − a z  ⇒  z(dt) = z∞ + (z − z∞) e^{−a dt}, z∞ = (g + b)/a.
            let z_inf = (g + b) / a;
            z_inf + (z - z_inf) * (-a * dt).exp()
        } else {
            let b = self.config.gamma1 * self.config.gamma2 * self.history_stack.sum_yu();
            z + (g + b - a * z) * dt
        };
        if !next.is_finite() {
            return Err(ControlError::NonFinite("depth estimate"));
        }
        self.depth_estimate = next;
        Ok(next)
    }
}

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

/// The scene reconstructed from ẑ_1* and n* (MATH.md, "Scene reconstruction").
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

/// Settings of the [`VisualServo`] pipeline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoConfig {
    /// Camera intrinsics A.
    pub intrinsics: Intrinsics,
    /// K_ω, K_v.
    pub gains: Gains,
    /// Depth estimator settings.
    pub estimator: EstimatorConfig,
    /// Homography estimation options.
    pub estimate: EstimateOptions,
    /// Normal tracker settings (prior normal).
    pub tracker: NormalTrackerConfig,
}

/// The realised camera motion handed to the estimator (from encoders, or exact in the
/// free-flying bed).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RealisedMotion {
    /// Realised twist at the frame instant.
    pub twist: Twist,
    /// ∫ realised twist since the previous frame.
    pub twist_integral: Twist,
}

/// What one frame of the pipeline produced.
#[derive(Debug, Clone, PartialEq)]
pub struct ServoOutput {
    /// The commanded camera twist.
    pub command: Twist,
    /// Error signals.
    pub errors: ErrorSignals,
    /// Desired signals used.
    pub desired: DesiredSignals,
    /// φ with the commanded ω_c.
    pub phi: Vector3<f64>,
    /// ẑ_1* used for this command (before the update).
    pub depth_estimate: f64,
    /// λ_z of the history stack.
    pub lambda_z: f64,
    /// The homography measurement.
    pub measurement: HomographyMeasurement,
    /// Scene reconstructed with the current ẑ_1* and n*.
    pub reconstruction: Reconstruction,
}

/// Errors of the pipeline: the homography or the control room.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ServoError {
    /// Homography estimation or decomposition failed.
    #[error(transparent)]
    Homography(#[from] HomographyError),
    /// Control signals failed.
    #[error(transparent)]
    Control(#[from] ControlError),
}

/// The paper's loop from pixels to a camera twist: homography to the reference image,
/// error signals against the desired trajectory, eqs. 13–14, eq. 15, reconstruction.
#[derive(Debug, Clone)]
pub struct VisualServo {
    config: ServoConfig,
    reference_pixels: Vec<Point2<f64>>,
    m_star: Vec<Vector3<f64>>,
    tracker: NormalTracker,
    trajectory: DesiredTrajectory,
    estimator: DepthEstimator,
}

impl VisualServo {
    /// A pipeline with reference image `reference_pixels` (F*) and, until
    /// [`Self::set_desired_images`] is called, the reference as the desired image.
    pub fn new(
        config: ServoConfig,
        reference_pixels: Vec<Point2<f64>>,
    ) -> Result<Self, ServoError> {
        config.gains.validate()?;
        let estimator = DepthEstimator::new(config.estimator)?;
        if reference_pixels.len() < 4 {
            return Err(HomographyError::TooFewPoints(reference_pixels.len()).into());
        }
        if reference_pixels
            .iter()
            .any(|p| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(ControlError::NonFinite("reference pixel").into());
        }
        let m_star = reference_pixels
            .iter()
            .map(|p| config.intrinsics.normalized_of_pixel(p))
            .collect();
        Ok(Self {
            config,
            reference_pixels,
            m_star,
            tracker: NormalTracker::new(config.tracker),
            trajectory: DesiredTrajectory::Constant {
                p_ed: Vector3::zeros(),
                theta_d: Vector3::zeros(),
            },
            estimator,
        }
        .with_reference_as_desired())
    }

    fn with_reference_as_desired(mut self) -> Self {
        let p = self.reference_pixels[0];
        self.trajectory = DesiredTrajectory::Constant {
            p_ed: p_e(&p, 1.0),
            theta_d: Vector3::zeros(),
        };
        self
    }

    /// The homography of `pixels` to the reference image, decomposed and selected.
    fn measure(&mut self, pixels: &[Point2<f64>]) -> Result<HomographyMeasurement, ServoError> {
        Ok(measure(
            &self.reference_pixels,
            pixels,
            &self.config.intrinsics,
            &self.config.estimate,
            &mut self.tracker,
        )?)
    }

    /// (p_ed, Θ_d) of one desired image, via its homography to the reference.
    fn desired_sample(&mut self, pixels: &[Point2<f64>]) -> Result<[f64; 6], ServoError> {
        let m = self.measure(pixels)?;
        let pe = p_e(&pixels[0], m.euclidean.alphas[0]);
        let th = log_so3(&m.solution.rotation);
        Ok([pe.x, pe.y, pe.z, th.x, th.y, th.z])
    }

    /// Desired images (teach by showing): one image gives regulation; several, sampled
    /// every `dt` from `t0`, give a smoothed tracking trajectory.
    pub fn set_desired_images(
        &mut self,
        t0: f64,
        dt: f64,
        images: &[Vec<Point2<f64>>],
        half_window: usize,
    ) -> Result<(), ServoError> {
        let mut samples = Vec::with_capacity(images.len());
        for img in images {
            samples.push(self.desired_sample(img)?);
        }
        self.trajectory = match samples.len() {
            0 => return Err(ControlError::Trajectory("no desired image".into()).into()),
            1 | 2 => {
                let s = samples[samples.len() - 1];
                DesiredTrajectory::Constant {
                    p_ed: Vector3::new(s[0], s[1], s[2]),
                    theta_d: Vector3::new(s[3], s[4], s[5]),
                }
            }
            _ => DesiredTrajectory::from_samples(t0, dt, &samples, half_window)?,
        };
        Ok(())
    }

    /// The desired trajectory in use.
    pub fn trajectory(&self) -> &DesiredTrajectory {
        &self.trajectory
    }

    /// The depth estimator.
    pub fn estimator(&self) -> &DepthEstimator {
        &self.estimator
    }

    /// The normal tracker.
    pub fn normal_tracker(&self) -> &NormalTracker {
        &self.tracker
    }

    /// The reference pixels p_i*.
    pub fn reference_pixels(&self) -> &[Point2<f64>] {
        &self.reference_pixels
    }

    /// One frame: pixels captured at time `t` (in feature-id order), the realised motion up
    /// to `t`, and the time `dt_next` until the next frame (the estimator is integrated
    /// over it).
    pub fn step(
        &mut self,
        t: f64,
        pixels: &[Point2<f64>],
        realised: &RealisedMotion,
        dt_next: f64,
    ) -> Result<ServoOutput, ServoError> {
        let measurement = self.measure(pixels)?;
        let desired_now = self.trajectory.eval(t);
        // The command is held for `dt_next`: feed forward the desired velocities of the
        // middle of that interval. (With the derivatives at t, a zero-order hold leaves a
        // steady tracking error of about Θ̈_d Δt / (2K); at mid-interval it is O(Δt²).)
        let ahead = self.trajectory.eval(t + 0.5 * dt_next.max(0.0));
        let desired = DesiredSignals {
            p_ed_dot: ahead.p_ed_dot,
            theta_d_dot: ahead.theta_d_dot,
            ..desired_now
        };
        let alpha1 = measurement.euclidean.alphas[0];
        let errors = ErrorSignals::new(
            &measurement.solution.rotation,
            alpha1,
            &pixels[0],
            &self.config.intrinsics,
            &desired,
        )?;
        let depth_estimate = self.estimator.depth_estimate();
        let out = control_law(&errors, &desired, depth_estimate, &self.config.gains)?;
        self.estimator.observe(&EstimatorSample {
            t,
            errors,
            p_ed: desired_now.p_ed,
            p_ed_dot: desired_now.p_ed_dot,
            twist: realised.twist,
            twist_integral: realised.twist_integral,
        })?;
        // The gradient term uses φ of the ω_c applied over the coming interval.
        self.estimator.advance(&errors.e_v, &out.phi, dt_next)?;
        let m_cur: Vec<_> = pixels
            .iter()
            .map(|p| self.config.intrinsics.normalized_of_pixel(p))
            .collect();
        let normal = measurement
            .solution
            .normal
            .unwrap_or_else(|| self.tracker.normal());
        let reconstruction = reconstruct(
            depth_estimate,
            &normal,
            &self.m_star,
            &m_cur,
            &measurement.euclidean.alphas,
            &measurement.solution.t_over_d,
        )?;
        Ok(ServoOutput {
            command: out.twist,
            errors,
            desired,
            phi: out.phi,
            depth_estimate,
            lambda_z: self.estimator.lambda_z(),
            measurement,
            reconstruction,
        })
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

    #[test]
    fn history_stack_maximises_lambda_z() {
        let mut s = HistoryStack::new(2);
        let mk = |y: f64| StackSample {
            t: 0.0,
            y: Vector3::new(y, 0.0, 0.0),
            u: Vector3::new(0.5 * y, 0.0, 0.0),
        };
        assert!(s.offer(mk(1.0)));
        assert!(s.offer(mk(3.0)));
        assert!(!s.offer(mk(0.5)));
        assert!(s.offer(mk(2.0)));
        assert!((s.lambda_z() - 13.0).abs() < 1e-12);
        assert!(!s.offer(StackSample {
            t: 0.0,
            y: Vector3::new(f64::NAN, 0.0, 0.0),
            u: Vector3::zeros()
        }));
    }

    #[test]
    fn estimator_converges_on_consistent_data_and_gradient_law_when_gamma2_zero() {
        let cfg = EstimatorConfig {
            gamma1: 1.0,
            gamma2: 1.0,
            stack_size: 3,
            z_hat0: 0.1,
            ..Default::default()
        };
        let mut est = DepthEstimator::new(cfg).unwrap();
        est.history_stack.offer(StackSample {
            t: 0.0,
            y: Vector3::new(1.0, 2.0, 0.0),
            u: Vector3::new(0.5, 1.0, 0.0),
        });
        for _ in 0..1000 {
            est.advance(&Vector3::zeros(), &Vector3::zeros(), 0.01)
                .unwrap();
        }
        assert!((est.depth_estimate() - 0.5).abs() < 1e-9);
        let mut grad = DepthEstimator::new(EstimatorConfig { gamma2: 0.0, ..cfg }).unwrap();
        grad.advance(
            &Vector3::new(1.0, 0.0, 0.0),
            &Vector3::new(2.0, 0.0, 0.0),
            0.1,
        )
        .unwrap();
        assert!((grad.depth_estimate() - (0.1 + 0.2)).abs() < 1e-12);
        assert!(DepthEstimator::new(EstimatorConfig { gamma1: 0.0, ..cfg }).is_err());
    }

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
