//! The law interface and the paper's control law.
//!
//! Every law sees the same front end (features → homography → error signals, the scene
//! reconstructed with the law's depth) through [`LawInputs`] and returns a camera twist in
//! F; [`LawConfig::command`] picks the law. The paper's law, eqs. 13–14, is
//! ω_c = L_ω⁻¹(K_ω e_ω − Θ̇_d), then v_c = (1/α_1) L_v⁻¹ (K_v e_v + φ ẑ_1*), which gives the
//! closed loop ė_ω = −K_ω e_ω and z_1* ė_v = −K_v e_v + φ z̃_1*. The classic laws it is
//! compared with live in [`super::classic`].

use super::classic::{classic_25d_law, ibvs_law, pbvs_law};
use super::reconstruction::Reconstruction;
use super::signals::{DesiredSignals, ErrorSignals};
use super::{finite3, ControlError};
use crate::geometry::{solve_l_omega, Twist};
use crate::na::{Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// Which control law turns the measurements of one image into a camera twist.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LawKind {
    /// The paper's law (eqs. 13–14) with the concurrent-learning depth estimate (eq. 15).
    #[default]
    Paper,
    /// Classic 2.5D visual servoing (Malis, Chaumette, Boudet): the same error, the depth
    /// from [`DepthSource`], ė_v = −K_v e_v and ė_ω = −K_ω e_ω with the true depth.
    #[serde(rename = "classic-2.5d")]
    Classic25d,
    /// Image-based visual servoing on the point features.
    Ibvs,
    /// Position-based visual servoing on the pose from the homography, the camera moving
    /// on a straight line to the desired position.
    Pbvs,
}

impl LawKind {
    /// Every law, in the order comparisons list them.
    pub const ALL: [LawKind; 4] = [
        LawKind::Paper,
        LawKind::Classic25d,
        LawKind::Ibvs,
        LawKind::Pbvs,
    ];

    /// The name used in scenario files and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            LawKind::Paper => "paper",
            LawKind::Classic25d => "classic-2.5d",
            LawKind::Ibvs => "ibvs",
            LawKind::Pbvs => "pbvs",
        }
    }

    /// The law of a name ([`LawKind::name`]); `None` for an unknown name.
    pub fn from_name(name: &str) -> Option<LawKind> {
        LawKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether the law regulates towards the desired view's features or pose (IBVS,
    /// PBVS), which the pipeline then reconstructs.
    pub fn needs_goal_view(&self) -> bool {
        matches!(self, LawKind::Ibvs | LawKind::Pbvs)
    }
}

impl std::fmt::Display for LawKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Where a classic law takes the depth z_1* of feature 1 in F* from (the paper's law
/// always uses its estimate). Written `"true"`, `"estimate"` or `"fixed"`; a bare `true`
/// (as `--set control.depth_source=true` parses) is read as `"true"`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", try_from = "DepthSourceText")]
pub enum DepthSource {
    /// The true z_1*, known to the simulator: the classic laws as the literature states
    /// them, with the depth known beforehand.
    #[default]
    True,
    /// The concurrent-learning estimate ẑ_1* (eq. 15), as the paper's law uses it.
    Estimate,
    /// The initial estimate ẑ_1*(0), held constant.
    Fixed,
}

/// How a depth source may be written: its name, or the boolean `true`.
#[derive(Deserialize)]
#[serde(untagged)]
enum DepthSourceText {
    Flag(bool),
    Name(String),
}

impl TryFrom<DepthSourceText> for DepthSource {
    type Error = String;

    fn try_from(v: DepthSourceText) -> Result<Self, Self::Error> {
        match v {
            DepthSourceText::Flag(true) => Ok(DepthSource::True),
            DepthSourceText::Name(n) if n == "true" => Ok(DepthSource::True),
            DepthSourceText::Name(n) if n == "estimate" => Ok(DepthSource::Estimate),
            DepthSourceText::Name(n) if n == "fixed" => Ok(DepthSource::Fixed),
            DepthSourceText::Flag(false) => Err(
                "`false` is not a depth source: expected \"true\", \"estimate\" or \"fixed\""
                    .into(),
            ),
            DepthSourceText::Name(n) => Err(format!(
                "unknown depth source `{n}`: expected \"true\", \"estimate\" or \"fixed\""
            )),
        }
    }
}

/// Where the IBVS interaction matrix is evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IbvsInteraction {
    /// At the current features and depths: L(s, Z).
    #[default]
    Current,
    /// At the desired features and depths: L(s*, Z*).
    Desired,
    /// The mean ½ (L(s, Z) + L(s*, Z*)).
    Mean,
}

/// The law and what it needs besides the gains.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LawConfig {
    /// Which law.
    pub kind: LawKind,
    /// Depth z_1* of the classic laws.
    pub depth_source: DepthSource,
    /// IBVS interaction matrix.
    pub ibvs_interaction: IbvsInteraction,
    /// The true z_1*, metres: required by a classic law with [`DepthSource::True`].
    pub depth_true: Option<f64>,
}

impl LawConfig {
    /// Whether the law runs on the depth estimate (so the estimator must run).
    pub fn uses_estimate(&self) -> bool {
        self.kind == LawKind::Paper || self.depth_source == DepthSource::Estimate
    }

    /// Check that the true depth is there when the law needs it.
    pub fn validate(&self) -> Result<(), ControlError> {
        if self.uses_estimate() || self.depth_source != DepthSource::True {
            return Ok(());
        }
        match self.depth_true {
            Some(z) if z.is_finite() && z > 0.0 => Ok(()),
            other => Err(ControlError::InvalidConfig {
                field: "depth_true",
                value: other.unwrap_or(f64::NAN),
                why: "depth_source = \"true\" needs the true z_1* (positive)",
            }),
        }
    }

    /// The camera twist of the configured law.
    pub fn command(
        &self,
        inputs: &LawInputs<'_>,
        gains: &Gains,
    ) -> Result<ControlOutput, ControlError> {
        match self.kind {
            LawKind::Paper => control_law(inputs.errors, inputs.desired, inputs.depth, gains),
            LawKind::Classic25d => {
                classic_25d_law(inputs.errors, inputs.desired, inputs.depth, gains)
            }
            LawKind::Ibvs => ibvs_law(inputs, self.ibvs_interaction, gains),
            LawKind::Pbvs => pbvs_law(inputs, gains),
        }
    }
}

/// One view of the plane relative to F*: R (F* into the view's frame) and the features
/// reconstructed in that frame with the law's depth.
#[derive(Debug, Clone, Copy)]
pub struct ViewPose<'a> {
    /// R of the view's homography.
    pub rotation: &'a Rotation3<f64>,
    /// Features and metric x_f in the view's frame.
    pub reconstruction: &'a Reconstruction,
}

/// What a law may use at one image.
#[derive(Debug, Clone, Copy)]
pub struct LawInputs<'a> {
    /// The paper's error signals (also the telemetry of every law).
    pub errors: &'a ErrorSignals,
    /// The desired signals (feed-forward derivatives at mid-interval).
    pub desired: &'a DesiredSignals,
    /// z_1* as the law's depth source gives it (ẑ_1* for the paper's law).
    pub depth: f64,
    /// The current view.
    pub current: ViewPose<'a>,
    /// The desired view at this time; the pipeline fills it for laws that
    /// [`LawKind::needs_goal_view`].
    pub goal: Option<ViewPose<'a>>,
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

/// Eq. 13, shared by the paper's law and classic 2.5D: ω_c = L_ω⁻¹(K_ω e_ω − Θ̇_d), so that
/// ė_ω = −L_ω ω_c − Θ̇_d = −K_ω e_ω.
pub fn rotation_command(
    errors: &ErrorSignals,
    desired: &DesiredSignals,
    gains: &Gains,
) -> Result<Vector3<f64>, ControlError> {
    finite3(&desired.theta_d_dot, "Θ̇_d")?;
    let k_w = Vector3::from(gains.k_omega);
    let rhs_w = k_w.component_mul(&errors.e_omega) - desired.theta_d_dot;
    solve_l_omega(&errors.theta, &rhs_w).ok_or(ControlError::SingularLOmega(errors.theta.norm()))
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
    let omega = rotation_command(errors, desired, gains)?;
    finite3(&desired.p_ed_dot, "ṗ_ed")?;
    let k_v = Vector3::from(gains.k_v);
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
