//! How a run ends: the stop criteria of a scenario's `[stop]` section, the reasons a run can
//! stop, and the one decision of whether it converged.
//!
//! Both simulation beds, the summary and the runner decide convergence here and nowhere
//! else: a run has converged when it ended normally ([`StopReason::Converged`] or
//! [`StopReason::DurationElapsed`]) and every tolerance of [`StopCriteria`] held without a
//! break for at least `hold_s` before its last frame ([`ConvergenceMonitor`]).
//!
//! Pure: no I/O, no simulation types, so the report writers and the loops can share it.

use serde::{Deserialize, Serialize};

/// Why a run ended. Every ending of a run is one of these, and each is written to
/// `summary.json` as its kebab-case name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// The convergence criteria held for the hold time (with `stop_when_converged`).
    Converged,
    /// The configured duration elapsed.
    DurationElapsed,
    /// An error grew past a divergence limit.
    Diverged,
    /// Features were lost (out of view, undetectable, dropped) and the feature-loss policy
    /// ended the run.
    FeaturesLost,
    /// Links of the arm hid features from the camera and the feature-loss policy ended
    /// the run.
    FeaturesOccluded,
    /// A stage of the loop failed; [`Stop::stage`] says which.
    PipelineFailed,
    /// The run was interrupted (SIGINT, SIGTERM, or a caller's interrupt flag).
    Interrupted,
    /// Results could not be written; the run was stopped.
    WriteFailed,
}

impl StopReason {
    /// Every reason, in a fixed order (for documentation and exhaustive tests).
    pub const ALL: [StopReason; 8] = [
        StopReason::Converged,
        StopReason::DurationElapsed,
        StopReason::Diverged,
        StopReason::FeaturesLost,
        StopReason::FeaturesOccluded,
        StopReason::PipelineFailed,
        StopReason::Interrupted,
        StopReason::WriteFailed,
    ];

    /// The kebab-case name used in `summary.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::Converged => "converged",
            StopReason::DurationElapsed => "duration-elapsed",
            StopReason::Diverged => "diverged",
            StopReason::FeaturesLost => "features-lost",
            StopReason::FeaturesOccluded => "features-occluded",
            StopReason::PipelineFailed => "pipeline-failed",
            StopReason::Interrupted => "interrupted",
            StopReason::WriteFailed => "write-failed",
        }
    }

    /// Whether the run ended the way a run is meant to end (its criteria or its duration),
    /// the only endings that can count as converged.
    pub fn is_normal_end(self) -> bool {
        matches!(self, StopReason::Converged | StopReason::DurationElapsed)
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A stage of the loop, named when it fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Stage {
    /// Rendering the camera view.
    Render,
    /// Feature extraction from the image.
    Features,
    /// Homography estimation, decomposition and normal selection.
    Homography,
    /// Error signals, control law and depth estimator.
    Control,
    /// Camera twist → joint velocities.
    Mapping,
    /// The physics step.
    Physics,
    /// Writing results.
    Output,
}

impl Stage {
    /// The kebab-case name used in `summary.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            Stage::Render => "render",
            Stage::Features => "features",
            Stage::Homography => "homography",
            Stage::Control => "control",
            Stage::Mapping => "mapping",
            Stage::Physics => "physics",
            Stage::Output => "output",
        }
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// How and when a run ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Stop {
    /// Why.
    pub reason: StopReason,
    /// The same in words, with the time and the cause.
    pub message: String,
    /// The failing stage, for [`StopReason::PipelineFailed`] and
    /// [`StopReason::WriteFailed`].
    pub stage: Option<Stage>,
}

impl Stop {
    /// A stop without a failing stage.
    pub fn new(reason: StopReason, message: impl Into<String>) -> Self {
        Self {
            reason,
            message: message.into(),
            stage: None,
        }
    }

    /// A stop caused by a failing stage.
    pub fn failed(reason: StopReason, stage: Stage, message: impl Into<String>) -> Self {
        Self {
            reason,
            message: message.into(),
            stage: Some(stage),
        }
    }

    /// The run went on for its whole duration.
    pub fn duration_elapsed() -> Self {
        Self::new(StopReason::DurationElapsed, "duration elapsed")
    }
}

/// When a run counts as converged, when it ends early, and what it does when features are
/// lost: the scenario's `[stop]` section, in its units (mm, degrees).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StopCriteria {
    /// Converged when the camera–desired translation error is below this, mm, > 0.
    pub translation_tol_mm: f64,
    /// ... and the rotation error below this, degrees, > 0.
    pub rotation_tol_deg: f64,
    /// ... and, when given, |ẑ₁* − z₁*| / z₁* below this (relative, > 0).
    pub depth_tol: Option<f64>,
    /// The errors must stay under the tolerances for this long, seconds, ≥ 0.
    pub hold_s: f64,
    /// End the run once converged (otherwise run for `sim.duration_s`).
    pub stop_when_converged: bool,
    /// Diverged when the translation error exceeds this multiple of its initial value, > 1.
    pub max_error_growth: f64,
    /// Diverged when the translation error exceeds this, mm, > 0.
    pub max_translation_error_mm: f64,
    /// Diverged when the rotation error exceeds this, degrees, in (0, 180].
    pub max_rotation_error_deg: f64,
    /// "stop" or "hold" when features are lost.
    pub on_feature_loss: FeatureLossPolicy,
    /// Frames features may stay lost before the policy applies ("hold": before the run ends).
    pub feature_loss_grace_frames: u32,
    /// What a frame the camera dropped (`camera.dropout_probability`) does; features the
    /// front end cannot find follow `on_feature_loss` instead.
    pub on_dropped_frame: DroppedFramePolicy,
}

impl Default for StopCriteria {
    fn default() -> Self {
        Self {
            translation_tol_mm: 1.0,
            rotation_tol_deg: 0.1,
            depth_tol: None,
            hold_s: 1.0,
            stop_when_converged: false,
            max_error_growth: 10.0,
            max_translation_error_mm: 500.0,
            max_rotation_error_deg: 120.0,
            on_feature_loss: FeatureLossPolicy::Stop,
            feature_loss_grace_frames: 0,
            on_dropped_frame: DroppedFramePolicy::KeepCommand,
        }
    }
}

/// What the loop does when a frame delivers no features.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FeatureLossPolicy {
    /// End the run at the first lost frame (after the grace frames).
    #[default]
    Stop,
    /// Hold zero velocity and wait for the features to come back, up to
    /// `feature_loss_grace_frames` frames in a row.
    Hold,
}

/// What the loop does with a frame the camera dropped (no image delivered).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum DroppedFramePolicy {
    /// Keep commanding the last twist the law computed for that frame (zero before the
    /// first); the motion over the dropped interval is integrated into the next image's,
    /// so the estimator loses nothing. A dropped frame never ends the run.
    #[default]
    KeepCommand,
    /// Treat the frame as lost features: `on_feature_loss` and its grace frames apply.
    FeatureLoss,
}

/// The ground-truth errors of one frame that the criteria look at.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameErrors {
    /// Frame time, seconds.
    pub t: f64,
    /// Camera–desired translation error, mm.
    pub translation_mm: f64,
    /// Camera–desired rotation error, degrees.
    pub rotation_deg: f64,
    /// |ẑ₁* − z₁*| / z₁* (infinite when unknown).
    pub depth_relative: f64,
}

impl StopCriteria {
    /// Whether every tolerance holds for these errors (strictly below; NaN never holds).
    pub fn within(&self, e: &FrameErrors) -> bool {
        e.translation_mm < self.translation_tol_mm
            && e.rotation_deg < self.rotation_tol_deg
            && self.depth_tol.is_none_or(|d| e.depth_relative < d)
    }

    /// Frames the features may stay lost in a row before the run ends.
    pub fn lost_frames_allowed(&self) -> usize {
        match self.on_feature_loss {
            FeatureLossPolicy::Stop => 0,
            FeatureLossPolicy::Hold => self.feature_loss_grace_frames as usize,
        }
    }

    /// Why the run diverged at this frame, if it did: past an absolute limit, or the
    /// translation error grown `max_error_growth` times past `initial_translation_mm`
    /// (floored at the convergence tolerance, so a start at the goal may still move
    /// within it).
    pub fn divergence(&self, e: &FrameErrors, initial_translation_mm: f64) -> Option<String> {
        if !(e.translation_mm <= self.max_translation_error_mm)
            || !(e.rotation_deg <= self.max_rotation_error_deg)
        {
            return Some(format!(
                "pose error {:.1} mm / {:.1}° past the divergence limit ({} mm / {}°) at t = {:.3} s",
                e.translation_mm,
                e.rotation_deg,
                self.max_translation_error_mm,
                self.max_rotation_error_deg,
                e.t
            ));
        }
        let init = initial_translation_mm.max(self.translation_tol_mm);
        if e.translation_mm > self.max_error_growth * init {
            return Some(format!(
                "translation error grew {:.1}× at t = {:.3} s",
                e.translation_mm / init,
                e.t
            ));
        }
        None
    }
}

/// Follows the criteria frame by frame: since when they have held without a break.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConvergenceMonitor {
    criteria: StopCriteria,
    since: Option<f64>,
    last_t: Option<f64>,
}

impl ConvergenceMonitor {
    /// A monitor that has seen no frame.
    pub fn new(criteria: StopCriteria) -> Self {
        Self {
            criteria,
            since: None,
            last_t: None,
        }
    }

    /// Take one frame (in time order).
    pub fn update(&mut self, e: &FrameErrors) {
        if self.criteria.within(e) {
            self.since.get_or_insert(e.t);
        } else {
            self.since = None;
        }
        self.last_t = Some(e.t);
    }

    /// The time since which every criterion has held, if it holds at the last frame.
    pub fn since(&self) -> Option<f64> {
        self.since
    }

    /// Whether the criteria have held for at least `hold_s` up to the last frame.
    pub fn has_held(&self) -> bool {
        match (self.since, self.last_t) {
            (Some(since), Some(t)) => t - since >= self.criteria.hold_s - 1e-9,
            _ => false,
        }
    }
}

/// The one convergence decision: the run ended normally and the criteria held for
/// `hold_s` up to its last frame. `frames` are the ground-truth errors in time order.
pub fn converged<'a>(
    criteria: &StopCriteria,
    reason: StopReason,
    frames: impl IntoIterator<Item = &'a FrameErrors>,
) -> bool {
    if !reason.is_normal_end() {
        return false;
    }
    let mut m = ConvergenceMonitor::new(*criteria);
    for e in frames {
        m.update(e);
    }
    m.has_held()
}

/// Wall time of a run per stage, seconds. `setup` is everything before the first frame
/// (adapter, pipelines, IK, reference and desired images); `output` is writing results.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StageTimes {
    /// Building the scene and the pipeline, before the first frame.
    pub setup: f64,
    /// Rendering the camera view and reading it back.
    pub render: f64,
    /// Feature extraction (or the ideal projection).
    pub detect: f64,
    /// Homography, control law and depth estimator.
    pub control: f64,
    /// Camera twist → joint velocities.
    pub mapping: f64,
    /// Physics steps.
    pub physics: f64,
    /// Telemetry, summary, plots and frame dumps.
    pub output: f64,
}

impl StageTimes {
    /// The sum over the stages.
    pub fn total(&self) -> f64 {
        self.setup
            + self.render
            + self.detect
            + self.control
            + self.mapping
            + self.physics
            + self.output
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decay(n: usize) -> Vec<FrameErrors> {
        (0..n)
            .map(|k| {
                let t = k as f64 / 30.0;
                FrameErrors {
                    t,
                    translation_mm: 150.0 * (-t).exp(),
                    rotation_deg: 25.0 * (-t).exp(),
                    depth_relative: 0.5 * (-2.0 * t).exp(),
                }
            })
            .collect()
    }

    #[test]
    fn converged_needs_the_hold_time_and_a_normal_end() {
        let c = StopCriteria::default();
        // 150 e^{-t} < 1 mm after 5.01 s; 25 e^{-t} < 0.1° after 5.52 s.
        let rows = decay(301);
        assert!(converged(&c, StopReason::DurationElapsed, &rows));
        assert!(converged(&c, StopReason::Converged, &rows));
        for r in [
            StopReason::Diverged,
            StopReason::FeaturesLost,
            StopReason::PipelineFailed,
            StopReason::Interrupted,
            StopReason::WriteFailed,
        ] {
            assert!(!converged(&c, r, &rows), "{r} never counts as converged");
        }
        // Ending at 6.3 s: the rotation has held 0.77 s < 1 s.
        assert!(!converged(&c, StopReason::DurationElapsed, &rows[..190]));
        // Ending at 6.6 s: held 1.07 s.
        assert!(converged(&c, StopReason::DurationElapsed, &rows[..199]));
        // A late bump restarts the hold.
        let mut bumped = rows.clone();
        bumped[290].translation_mm = 2.0;
        assert!(!converged(&c, StopReason::DurationElapsed, &bumped));
        // Depth required and not reached.
        let strict = StopCriteria {
            depth_tol: Some(1e-12),
            ..c
        };
        assert!(!converged(&strict, StopReason::DurationElapsed, &rows));
        assert!(!converged(&c, StopReason::DurationElapsed, &[]));
    }

    #[test]
    fn nan_errors_never_hold_and_diverge() {
        let c = StopCriteria::default();
        let e = FrameErrors {
            t: 1.0,
            translation_mm: f64::NAN,
            rotation_deg: 0.0,
            depth_relative: 0.0,
        };
        assert!(!c.within(&e));
        assert!(c.divergence(&e, 100.0).is_some());
        let ok = FrameErrors {
            translation_mm: 10.0,
            ..e
        };
        assert!(c.divergence(&ok, 100.0).is_none());
        let grown = FrameErrors {
            translation_mm: 400.0,
            ..e
        };
        let why = c.divergence(&grown, 20.0).unwrap();
        assert!(why.contains("20.0×"), "{why}");
        // Starting at the goal: growth is measured from the tolerance (1 mm).
        let small = FrameErrors {
            translation_mm: 5.0,
            ..e
        };
        assert!(c.divergence(&small, 0.0).is_none());
        let big = FrameErrors {
            translation_mm: 10.5,
            ..e
        };
        assert!(c.divergence(&big, 0.0).is_some());
    }

    #[test]
    fn names_are_the_summary_strings() {
        for r in StopReason::ALL {
            let json = serde_json::to_string(&r).unwrap();
            assert_eq!(json, format!("\"{}\"", r.as_str()));
        }
        assert_eq!(
            serde_json::to_string(&Stage::Homography).unwrap(),
            "\"homography\""
        );
    }
}
