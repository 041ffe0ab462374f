//! The concurrent-learning depth estimator, eq. 15 in its corrected form:
//! dẑ_1*/dt = γ_1 e_vᵀ φ + γ_1 γ_2 Σ_k Y_kᵀ (U_k − Y_k ẑ_1*), with the history stack of
//! recorded pairs (Y_k, U_k), z_1* Y_k = U_k, kept to maximise λ_z = Σ‖Y_k‖².

use std::collections::VecDeque;

use super::signals::ErrorSignals;
use super::{finite3, ControlError};
use crate::geometry::{skew, Twist};
use crate::na::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// How the depth estimator obtains ė_v for the history stack (`estimator.form`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EstimatorForm {
    /// Integrate (12) over a window: no derivative, better at camera rates (see
    /// `docs/conventions.md`).
    #[default]
    Integral,
    /// Centred Savitzky–Golay derivative of the recorded e_v.
    SavitzkyGolay,
}

/// How Y_k = ė_v(t_k) − φ(t_k) is obtained, resolved from [`EstimatorConfig::form`] and
/// [`EstimatorConfig::window_frames`] by [`EstimatorConfig::regressor`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegressorForm {
    /// Integral form over a window of `window_frames` frame intervals: Y = (e_v(t) −
    /// e_v(t−Δ) − ∫φ)/Δ, U = (∫ −α_1 L_v v_c)/Δ (no derivative; averages pixel noise).
    /// Dividing by Δ keeps z_1* Y = U and makes γ_2 mean the same as in the derivative
    /// form (the raw integrals of `docs/conventions.md` need γ_2 scaled by 1/Δ² instead).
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

/// The initial depth estimate ẑ₁*(0), as [`EstimatorConfig::initial_depth`] reads it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InitialDepth {
    /// ẑ₁*(0) in metres.
    Absolute(f64),
    /// ẑ₁*(0) = ratio · z₁* (whoever knows the truth resolves it:
    /// [`EstimatorConfig::with_true_depth`]).
    Ratio(f64),
}

/// A candidate (Y, U) enters the history stack only when ‖Y‖² exceeds this (units of Y²):
/// a sample this weak says nothing about z₁* and would only take a slot while the stack
/// fills. It is a filter on one sample, not the finite-excitation test on λ_z = Σ‖Y_k‖²
/// ([`EstimatorConfig::excitation_threshold`]); the two were one setting once, and this is
/// the value both had by default.
pub const MIN_SAMPLE_EXCITATION: f64 = 1e-3;

/// Settings of the concurrent-learning depth estimator; also the scenario's `[estimator]`
/// table (unknown keys refused, every key optional), so its [`Default`] is the one
/// definition of the defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EstimatorConfig {
    /// γ₁ > 0, the adaptation gain (pixel units make it small: order 1e-6).
    pub gamma1: f64,
    /// γ₂ ≥ 0, the weight of the recorded data; 0 = classical gradient law. With the
    /// integral form, Y is about window times smaller, so γ₂ must grow about 1/Δ².
    pub gamma2: f64,
    /// N ≥ 1: history-stack slots.
    pub stack_size: u32,
    /// ẑ₁*(0) in metres (absolute). At most one of `z_hat0` and `z_hat0_ratio`.
    pub z_hat0: Option<f64>,
    /// ẑ₁*(0) as a multiple of the true z₁* (for experiments); 0.5 when neither is given.
    pub z_hat0_ratio: Option<f64>,
    /// "integral" or "savitzky-golay".
    pub form: EstimatorForm,
    /// Window in frames: the integration window Δ (integral, ≥ 1) or the Savitzky–Golay
    /// window (odd, ≥ 5; its half window is `window_frames / 2`).
    pub window_frames: u32,
    /// Finite-excitation threshold on λ_z = Σ‖Y_k‖² (units of Y²): the excitation time T is
    /// the first time λ_z exceeds it ([`DepthEstimator::excitation_time`]). > 0.
    pub excitation_threshold: f64,
}

impl Default for EstimatorConfig {
    fn default() -> Self {
        Self {
            gamma1: 2e-6,
            gamma2: 1.0,
            stack_size: 20,
            z_hat0: None,
            z_hat0_ratio: None,
            form: EstimatorForm::Integral,
            window_frames: 10,
            excitation_threshold: 1e-3,
        }
    }
}

impl EstimatorConfig {
    /// ẑ₁*(0): `z_hat0` if given, else `z_hat0_ratio`, else 0.5 z₁* (the reference set-up
    /// of `docs/conventions.md`). Scenario validation refuses both being given.
    pub fn initial_depth(&self) -> InitialDepth {
        match (self.z_hat0, self.z_hat0_ratio) {
            (Some(z), _) => InitialDepth::Absolute(z),
            (None, Some(r)) => InitialDepth::Ratio(r),
            (None, None) => InitialDepth::Ratio(0.5),
        }
    }

    /// These settings with ẑ₁*(0) in metres, a ratio resolved against the true z₁* (the
    /// runner knows it): what [`DepthEstimator::new`] needs.
    pub fn with_true_depth(self, depth_true: f64) -> Self {
        let z = match self.initial_depth() {
            InitialDepth::Absolute(z) => z,
            InitialDepth::Ratio(r) => r * depth_true,
        };
        Self {
            z_hat0: Some(z),
            z_hat0_ratio: None,
            ..self
        }
    }

    /// How Y_k is measured: the integral form over `window_frames` (at least 1), or the
    /// Savitzky–Golay derivative over the half window `window_frames / 2` (at least 1).
    pub fn regressor(&self) -> RegressorForm {
        let w = self.window_frames.max(1) as usize;
        match self.form {
            EstimatorForm::Integral => RegressorForm::Integral { window_frames: w },
            EstimatorForm::SavitzkyGolay => RegressorForm::SavitzkyGolay {
                half_window: (w / 2).max(1),
            },
        }
    }

    /// Check ranges (the estimator's own; scenario validation names the keys).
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
        match self.initial_depth() {
            InitialDepth::Absolute(z) if !z.is_finite() => {
                return bad("z_hat0", z, "must be finite")
            }
            InitialDepth::Ratio(r) => {
                return bad(
                    "z_hat0_ratio",
                    r,
                    "must be resolved against the true depth (EstimatorConfig::with_true_depth)",
                )
            }
            InitialDepth::Absolute(_) => {}
        }
        if !(self.excitation_threshold.is_finite() && self.excitation_threshold >= 0.0) {
            return bad(
                "excitation_threshold",
                self.excitation_threshold,
                "must be ≥ 0",
            );
        }
        Ok(())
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

/// Eq. 15 in its corrected form (`docs/conventions.md`):
/// dẑ/dt = γ_1 e_vᵀ φ + γ_1 γ_2 Σ_k Y_kᵀ (U_k − Y_k ẑ).
#[derive(Debug, Clone)]
pub struct DepthEstimator {
    config: EstimatorConfig,
    depth_estimate: f64,
    history_stack: HistoryStack,
    records: VecDeque<Record>,
    excitation_time: Option<f64>,
}

impl DepthEstimator {
    /// A new estimator at ẑ_1* = `config.z_hat0` (a ratio must have been resolved:
    /// [`EstimatorConfig::with_true_depth`]).
    pub fn new(config: EstimatorConfig) -> Result<Self, ControlError> {
        config.validate()?;
        Ok(Self {
            config,
            depth_estimate: config.z_hat0.unwrap_or_default(),
            history_stack: HistoryStack::new(config.stack_size as usize),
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

    /// The finite-excitation time T (Assumption 1): the time of the first frame after which
    /// λ_z exceeded [`EstimatorConfig::excitation_threshold`], if it has. The one
    /// computation of T (the summary's `excitation_time_s` reports it).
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
        let candidate = match self.config.regressor() {
            RegressorForm::Integral { window_frames } => self.integral_sample(window_frames),
            RegressorForm::SavitzkyGolay { half_window } => self.savitzky_golay_sample(half_window),
        };
        if let Some(c) = candidate {
            if c.y.norm_squared() > MIN_SAMPLE_EXCITATION {
                self.history_stack.offer(c);
            }
        }
        if self.excitation_time.is_none() && self.lambda_z() > self.config.excitation_threshold {
            self.excitation_time = Some(s.t);
        }
        Ok(())
    }

    /// The integral-form sample of the window ending at the newest record, once the
    /// window is full.
    fn integral_sample(&mut self, window_frames: usize) -> Option<StackSample> {
        while self.records.len() > window_frames + 1 {
            self.records.pop_front();
        }
        if self.records.len() != window_frames + 1 {
            return None;
        }
        let rec = *self.records.back()?;
        let first = *self.records.front()?;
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
            t: rec.t,
            y: y / span,
            u: u / span,
        })
    }

    /// The Savitzky–Golay sample of the centre of the 2h + 1 newest records, once there
    /// are that many.
    fn savitzky_golay_sample(&mut self, half_window: usize) -> Option<StackSample> {
        let len = 2 * half_window + 1;
        while self.records.len() > len {
            self.records.pop_front();
        }
        if self.records.len() != len {
            return None;
        }
        let centre = self.records[half_window];
        let span = self.records[len - 1].t - self.records[0].t;
        let dt = span / (len - 1) as f64;
        if !(dt > 0.0) {
            return None;
        }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Frames whose e_v grows by `slope` per second (Y = slope along x, U = 0).
    fn ramp(est: &mut DepthEstimator, slope: f64, frames: usize) {
        for k in 0..frames {
            let t = 0.1 * k as f64;
            let errors = ErrorSignals {
                p_e: Vector3::zeros(),
                e_v: Vector3::new(slope * t, 0.0, 0.0),
                theta: Vector3::zeros(),
                e_omega: Vector3::zeros(),
                m1: Vector3::zeros(),
                alpha1: 1.0,
                l_v: Matrix3::identity(),
            };
            est.observe(&EstimatorSample {
                t,
                errors,
                p_ed: Vector3::zeros(),
                p_ed_dot: Vector3::zeros(),
                twist: Twist::zero(),
                twist_integral: Twist::zero(),
            })
            .unwrap();
        }
    }

    #[test]
    fn excitation_time_is_the_threshold_on_lambda_z_not_the_sample_filter() {
        let cfg = EstimatorConfig {
            z_hat0: Some(0.5),
            window_frames: 1,
            ..Default::default()
        };
        // ‖Y‖² = 100 per sample: stored, and λ_z passes the default threshold at once.
        let mut est = DepthEstimator::new(cfg).unwrap();
        ramp(&mut est, 10.0, 5);
        assert_eq!(est.history_stack().samples().len(), 4);
        assert_eq!(est.excitation_time(), Some(0.1));
        // A threshold λ_z never reaches: no T, yet the samples are stored all the same.
        let high = EstimatorConfig {
            excitation_threshold: 1e9,
            ..cfg
        };
        let mut est = DepthEstimator::new(high).unwrap();
        ramp(&mut est, 10.0, 5);
        assert_eq!(est.history_stack().samples().len(), 4);
        assert_eq!(est.excitation_time(), None);
        // Samples at or under MIN_SAMPLE_EXCITATION are not stored, whatever the threshold.
        let low = EstimatorConfig {
            excitation_threshold: 0.0,
            ..cfg
        };
        let mut est = DepthEstimator::new(low).unwrap();
        ramp(&mut est, MIN_SAMPLE_EXCITATION.sqrt() * 0.5, 5);
        assert!(est.history_stack().samples().is_empty());
        assert_eq!(est.excitation_time(), None);
    }

    #[test]
    fn a_ratio_must_be_resolved_against_the_truth() {
        let cfg = EstimatorConfig::default();
        assert!(DepthEstimator::new(cfg).is_err(), "z_hat0 unresolved");
        let resolved = cfg.with_true_depth(0.6);
        assert_eq!((resolved.z_hat0, resolved.z_hat0_ratio), (Some(0.3), None));
        let est = DepthEstimator::new(resolved).unwrap();
        assert_eq!(est.depth_estimate(), 0.3);
        assert_eq!(
            EstimatorConfig {
                form: EstimatorForm::SavitzkyGolay,
                window_frames: 9,
                ..cfg
            }
            .regressor(),
            RegressorForm::SavitzkyGolay { half_window: 4 }
        );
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
            z_hat0: Some(0.1),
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
}
