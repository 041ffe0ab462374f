//! The control room, one file per stage: the paper's error signals ([`signals`]), the
//! control laws behind one interface ([`law`], the classic ones in [`classic`]), the concurrent-learning depth estimator
//! with its history stack ([`estimator`], eq. 15 in the corrected form of
//! `docs/conventions.md`), the desired-trajectory smoother ([`trajectory`]), scene
//! reconstruction ([`reconstruction`]) and the [`VisualServo`] pipeline that wires them
//! ([`pipeline`]).
//!
//! Pure math: no I/O, no global state. Time enters only as sample times and step lengths
//! handed in by the caller (the runner in [`crate::sim`] owns time).

use crate::na::Vector3;

pub mod classic;
pub mod estimator;
pub mod law;
pub mod pipeline;
pub mod reconstruction;
pub mod signals;
pub mod trajectory;

pub use classic::{classic_25d_law, ibvs_law, pbvs_law, point_interaction};
pub use estimator::{
    DepthEstimator, EstimatorConfig, EstimatorForm, EstimatorSample, HistoryStack, InitialDepth,
    RegressorForm, StackSample, MIN_SAMPLE_EXCITATION,
};
pub use law::{
    control_law, rotation_command, ControlOutput, DepthSource, Gains, IbvsInteraction, LawConfig,
    LawInputs, LawKind, ViewPose,
};
pub use pipeline::{
    Observation, PictureConfig, RealisedMotion, ServoConfig, ServoError, ServoOutput,
    TrackedPoints, VisualServo,
};
pub use reconstruction::{reconstruct, reconstruct_on_plane, Reconstruction};
pub use signals::{p_e, DesiredSignals, ErrorSignals};
pub use trajectory::DesiredTrajectory;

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
    /// A law that regulates towards the desired view was not given one.
    #[error("the {0} law needs the desired view")]
    NoGoalView(&'static str),
    /// The IBVS interaction matrix cannot be formed or inverted.
    #[error("IBVS interaction matrix: {0}")]
    Interaction(&'static str),
    /// The desired trajectory needs samples.
    #[error("desired trajectory: {0}")]
    Trajectory(String),
}

pub(crate) fn finite3(v: &Vector3<f64>, what: &'static str) -> Result<(), ControlError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ControlError::NonFinite(what))
    }
}
