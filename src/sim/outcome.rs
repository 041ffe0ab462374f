//! What a run of either bed returns, and how a caller watches it frame by frame.

use std::sync::atomic::AtomicBool;

use crate::na::{Isometry3, Point2, Vector3};
use crate::outcome::{StageTimes, Stop, StopReason};
use crate::report::TelemetryRow;
use crate::robot::Arm;

/// The result of a run of either bed: the telemetry, how it ended, and the facts only
/// the simulator knows (truth, paths, timings). Every ending of a run, early ones
/// included, is one of these; an `Err` from a bed means the run could not start.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// One row per camera frame, in time order.
    pub rows: Vec<TelemetryRow>,
    /// How the run ended.
    pub stop: Stop,
    /// True z₁*: depth of feature 1 in the reference camera F*, metres.
    pub depth_true: f64,
    /// Finite-excitation time T (first λ_z above `excitation_threshold`), the estimator's:
    /// [`crate::control::DepthEstimator::excitation_time`].
    pub excitation_time: Option<f64>,
    /// RMS reconstruction error over the features at the last processed frame, metres.
    pub reconstruction_rms_m: Option<f64>,
    /// Largest reconstruction error at the last processed frame, metres.
    pub reconstruction_max_m: Option<f64>,
    /// Largest joint-limit excursion at any physics step (`None` without an arm).
    pub max_joint_limit_violation: Option<f64>,
    /// Frames that delivered no features because the camera dropped them.
    pub frames_dropped: usize,
    /// Ground-truth pose per row of the frame the errors judge: the camera's optical frame
    /// (world ← optical frame), or eye-to-hand the target frame.
    pub camera_poses: Vec<Isometry3<f64>>,
    /// Desired pose per row of the same frame.
    pub desired_poses: Vec<Isometry3<f64>>,
    /// Pixels of the features in the (first) desired image.
    pub desired_features: Vec<[f64; 2]>,
    /// Wall time per stage of the loop (set-up and output are the runner's).
    pub stage_times: StageTimes,
    /// A picture target's tracking and scene (`None` for dots).
    pub picture: Option<PictureOutcome>,
}

/// What a picture run adds: how many points were tracked, and the scene reconstructed at
/// the last processed frame.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PictureOutcome {
    /// Fewest inliers of any processed frame.
    pub tracked_points_min: Option<usize>,
    /// Inliers of the last processed frame.
    pub tracked_points_final: Option<usize>,
    /// The reference camera F* (world ← F*), to place the scene.
    pub reference_pose: Isometry3<f64>,
    /// Every inlier of the last processed frame: its reconstruction and the truth (the
    /// ray through its reference pixel cut by the true plane), in F*, metres.
    pub scene: Vec<ScenePoint>,
}

/// One tracked point of the scene, in F*.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScenePoint {
    /// m̄_i* reconstructed from ẑ₁* and n*.
    pub reconstructed: Vector3<f64>,
    /// The true point of the plane.
    pub truth: Vector3<f64>,
}

impl RunOutcome {
    /// A run interrupted before its first frame: no rows, stop reason `interrupted`, the
    /// set-up's wall time. `depth_true` is z₁* of the reference camera, known before the
    /// set-up measures anything.
    pub fn interrupted_in_setup(during: &str, depth_true: f64, setup_s: f64) -> Self {
        Self {
            rows: Vec::new(),
            stop: Stop::new(
                StopReason::Interrupted,
                format!("interrupted during the set-up ({during}), before the first frame"),
            ),
            depth_true,
            excitation_time: None,
            reconstruction_rms_m: None,
            reconstruction_max_m: None,
            max_joint_limit_violation: None,
            frames_dropped: 0,
            camera_poses: Vec::new(),
            desired_poses: Vec::new(),
            desired_features: Vec::new(),
            stage_times: StageTimes {
                setup: setup_s,
                ..StageTimes::default()
            },
            picture: None,
        }
    }

    /// The last row.
    pub fn last(&self) -> Option<&TelemetryRow> {
        self.rows.last()
    }

    /// Why the run ended.
    pub fn stop_reason(&self) -> StopReason {
        self.stop.reason
    }

    /// Camera positions per row, world frame.
    pub fn camera_positions(&self) -> Vec<[f64; 3]> {
        self.camera_poses
            .iter()
            .map(|p| p.translation.vector.into())
            .collect()
    }

    /// Desired camera positions per row, world frame.
    pub fn desired_positions(&self) -> Vec<[f64; 3]> {
        self.desired_poses
            .iter()
            .map(|p| p.translation.vector.into())
            .collect()
    }
}

/// What an observer sees at each camera frame, before the frame is measured.
pub struct FrameEvent<'a> {
    /// Frame index.
    pub index: usize,
    /// Frame time, seconds.
    pub t: f64,
    /// Ground-truth camera pose.
    pub camera_pose: Isometry3<f64>,
    /// The arm, for outside views (`None` on the free-flying bed).
    pub arm: Option<&'a Arm>,
    /// The target's world pose when the arm carries it (eye-to-hand); `None` when it is
    /// fixed in the world.
    pub target_pose: Option<Isometry3<f64>>,
}

/// Watches a run: frame dumps, progress, streaming telemetry, interrupts. Returning a
/// [`Stop`] ends the run cleanly at that frame (zero velocity, results kept).
pub trait RunObserver {
    /// Called at every camera frame before it is measured.
    fn on_frame(&mut self, _event: &FrameEvent<'_>) -> Result<(), Stop> {
        Ok(())
    }

    /// Called with every finished telemetry row.
    fn on_row(&mut self, _row: &TelemetryRow) -> Result<(), Stop> {
        Ok(())
    }

    /// Called, on a picture target, with the current pixels of the inliers G was fitted to
    /// in the image processed at frame `index` (after `on_frame`, before `on_row`).
    fn on_inliers(&mut self, _index: usize, _current: &[Point2<f64>]) {}

    /// A flag that, once raised, interrupts the run's set-up (the reference and desired
    /// captures, the teaching paths); frames are stopped through [`RunObserver::on_frame`].
    fn setup_interrupt(&self) -> Option<&AtomicBool> {
        None
    }

    /// Whether [`RunObserver::on_raw_frame`] should be called (it costs a copy of each
    /// image).
    fn wants_raw_frames(&self) -> bool {
        false
    }

    /// Called at every camera frame measured in the loop with the image its front end
    /// read and the realised motion handed to the pipeline with it (before any carried
    /// over from lost frames).
    fn on_raw_frame(
        &mut self,
        _index: usize,
        _t: f64,
        _image: &image::RgbaImage,
        _realised: &crate::control::RealisedMotion,
    ) -> Result<(), Stop> {
        Ok(())
    }
}

/// An observer that watches nothing.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoObserver;

impl RunObserver for NoObserver {}

/// Calls a closure at every frame (e.g. a progress bar or frame dumps).
pub struct OnFrame<F>(pub F);

impl<F: FnMut(&FrameEvent<'_>)> RunObserver for OnFrame<F> {
    fn on_frame(&mut self, event: &FrameEvent<'_>) -> Result<(), Stop> {
        (self.0)(event);
        Ok(())
    }
}
