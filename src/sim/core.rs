//! The part of a camera frame both beds share: the latency queue, the pipeline step, the
//! feature-loss policy, and the divergence and convergence checks against ground truth.

use std::collections::VecDeque;
use std::time::Instant;

use crate::camera::Intrinsics;
use crate::control::{Observation, RealisedMotion, ServoError, ServoOutput, VisualServo};
use crate::na::{Isometry3, Point2, Point3, Vector3};
use crate::outcome::{
    ConvergenceMonitor, DroppedFramePolicy, Stage, StageTimes, Stop, StopCriteria, StopReason,
};
use crate::report::{TelemetryRow, TrackingStats};
use crate::servo::{Servo, ServoRefusal};

use super::outcome::{PictureOutcome, ScenePoint};
use super::source::FeatureLoss;

/// An image on its way to the controller: capture time, what was measured, and the
/// realised motion up to the capture.
type InFlight = (f64, Result<Observation, FeatureLoss>, RealisedMotion);

/// The stage a pipeline error comes from.
fn stage_of(e: &ServoError) -> Stage {
    match e {
        ServoError::Homography(_) | ServoError::Tracking(_) => Stage::Homography,
        ServoError::Control(_) | ServoError::WrongObservation { .. } => Stage::Control,
    }
}

/// What the simulator knows and the controller does not: the true camera, the points and
/// the reference camera, for the ground-truth columns of every row.
#[derive(Debug, Clone)]
pub(crate) struct Truth {
    /// The true intrinsics (pinhole; the image error is measured without distortion).
    pub intrinsics: Intrinsics,
    /// Feature points in the world, in id order.
    pub points_world: Vec<Point3<f64>>,
    /// The reference camera F*.
    pub reference_pose: Isometry3<f64>,
    /// The same points in F*.
    pub points_reference: Vec<Vector3<f64>>,
}

impl Truth {
    pub fn new(
        intrinsics: Intrinsics,
        points_world: Vec<Point3<f64>>,
        reference_pose: Isometry3<f64>,
    ) -> Self {
        let points_reference = points_world
            .iter()
            .map(|p| reference_pose.inverse_transform_point(p).coords)
            .collect();
        Self {
            intrinsics,
            points_world,
            reference_pose,
            points_reference,
        }
    }

    /// The true point of the target plane seen at pixel `p` of the reference image (the
    /// ray through A⁻¹ p cut by the plane of the first three points), in F*; `None` when
    /// the ray misses the plane in front of F*.
    pub fn plane_point(&self, p: &Point2<f64>) -> Option<Vector3<f64>> {
        let [a, b, c] = [0, 1, 2].map(|i| self.points_reference.get(i).copied());
        let (a, b, c) = (a?, b?, c?);
        let normal = (b - a).cross(&(c - a)).try_normalize(1e-12)?;
        let m = self.intrinsics.normalized_of_pixel(p);
        let s = normal.dot(&a) / normal.dot(&m);
        (s.is_finite() && s > 0.0).then(|| m * s)
    }

    /// z₁*: the depth of feature 1 in F*.
    pub fn depth(&self) -> f64 {
        self.points_reference.first().map_or(f64::NAN, |p| p.z)
    }

    /// RMS distance between the ideal pixels seen from `camera` and from `desired`.
    pub fn image_error_px(&self, camera: &Isometry3<f64>, desired: &Isometry3<f64>) -> f64 {
        let mut sum = 0.0;
        for p in &self.points_world {
            match (
                self.intrinsics.project_world(camera, p),
                self.intrinsics.project_world(desired, p),
            ) {
                (Some(a), Some(b)) => sum += (a - b).norm_squared(),
                _ => return f64::NAN,
            }
        }
        (sum / self.points_world.len().max(1) as f64).sqrt()
    }
}

/// Per-frame pipeline state shared by the free-flying bed and the arm loop: the servo
/// (the one a camera outside the simulator feeds), the latency queue in front of it, and
/// what the simulator judges it by.
pub(crate) struct LoopCore {
    pub servo: Servo,
    /// The ground truth of the scene.
    pub truth: Truth,
    queue: VecDeque<InFlight>,
    latency: usize,
    criteria: StopCriteria,
    n_features: usize,
    lost_frames: usize,
    initial_translation_mm: Option<f64>,
    monitor: ConvergenceMonitor,
    /// The last successful pipeline output (for the final reconstruction).
    pub last_out: Option<ServoOutput>,
    /// Wall time of the stages this core runs.
    pub times: StageTimes,
    /// Fewest inliers of a processed picture frame.
    tracked_min: Option<usize>,
}

impl LoopCore {
    pub fn new(servo: Servo, truth: Truth, latency: usize, criteria: StopCriteria) -> Self {
        let n_features = truth.points_world.len();
        Self {
            servo,
            truth,
            queue: VecDeque::with_capacity(latency + 1),
            latency,
            criteria,
            n_features,
            lost_frames: 0,
            initial_translation_mm: None,
            monitor: ConvergenceMonitor::new(criteria),
            last_out: None,
            times: StageTimes::default(),
            tracked_min: None,
        }
    }

    /// A row for frame time `t` with the ground truth of the true camera pose `camera`
    /// against `desired` filled in, and no features yet.
    pub fn row(&self, t: f64, camera: &Isometry3<f64>, desired: &Isometry3<f64>) -> TelemetryRow {
        let (te, re) = super::pose_error(camera, desired);
        let in_reference = self.truth.reference_pose.inverse() * camera;
        TelemetryRow {
            t,
            translation_error_mm: te * 1e3,
            rotation_error_deg: re.to_degrees(),
            depth_true: self.truth.depth(),
            image_error_px: self.truth.image_error_px(camera, desired),
            z_hat: self.servo.pipeline().estimator().depth_estimate(),
            lambda_z: self.servo.pipeline().estimator().lambda_z(),
            features: vec![None; self.n_features],
            reconstruction_error_mm: vec![f64::NAN; self.n_features],
            camera_in_reference_estimate: [f64::NAN; 3],
            camera_in_reference: in_reference.translation.vector.into(),
            ..Default::default()
        }
    }

    /// Queue the observation of the frame captured at `t_img`, with the realised motion up
    /// to that capture.
    pub fn push(
        &mut self,
        t_img: f64,
        observed: Result<Observation, FeatureLoss>,
        realised: RealisedMotion,
    ) {
        self.queue.push_back((t_img, observed, realised));
    }

    /// Run the servo, at frame time `t`, on the queued image now due (more than
    /// `latency` images queued). Returns the pipeline output, or `None` when no image is
    /// due (latency warm-up) or its features were lost within the policy's grace: the
    /// caller then commands zero velocity.
    pub fn process(&mut self, t: f64, row: &mut TelemetryRow) -> Result<Option<ServoOutput>, Stop> {
        if self.queue.len() <= self.latency {
            return Ok(None);
        }
        let Some((t_img, observed, realised)) = self.queue.pop_front() else {
            return Ok(None);
        };
        let observation = match observed {
            Ok(observation) => observation,
            Err(loss) => {
                // The motion of a frame without features belongs to the next processed
                // interval: the estimator integrates between the images it sees.
                self.servo.carry_over(&realised);
                if let Some(kept) = self.kept_for_dropped(&loss, row) {
                    return Ok(kept);
                }
                return self.lost(t_img, loss).map(|_| None);
            }
        };
        if let Observation::Dots(pixels) = &observation {
            row.features = pixels.iter().map(|p| Some([p.x, p.y])).collect();
            row.features_valid = true;
        }
        let t0 = Instant::now();
        let step = self.servo.step(t_img, &observation, realised);
        self.times.control += t0.elapsed().as_secs_f64();
        let out = match step {
            Ok(out) => out,
            Err(ServoRefusal::Frame { front_end, source }) => {
                let loss = FeatureLoss::Tracking { front_end, source };
                return self.lost(t_img, loss).map(|_| None);
            }
            Err(ServoRefusal::Pipeline(e)) => {
                return Err(Stop::failed(
                    StopReason::PipelineFailed,
                    stage_of(&e),
                    format!("{} failed at t = {t:.3} s: {e}", stage_of(&e)),
                ))
            }
            Err(other) => {
                return Err(Stop::failed(
                    StopReason::PipelineFailed,
                    Stage::Control,
                    format!("the servo refused the frame at t = {t:.3} s: {other}"),
                ))
            }
        };
        self.lost_frames = 0;
        if self.servo.pipeline().is_picture() {
            row.features = out.features.iter().map(|p| Some([p.x, p.y])).collect();
            row.features_valid = true;
        }
        if let Some(tracked) = &out.tracked {
            let q = tracked.quality;
            row.tracking = Some(tracking_stats(&q));
            self.tracked_min = Some(self.tracked_min.map_or(q.inliers, |m| m.min(q.inliers)));
        }
        row.e_v = out.errors.e_v.into();
        row.e_omega = out.errors.e_omega.into();
        row.twist_cmd = out.command.to_array();
        row.z_hat = out.depth_estimate;
        row.lambda_z = out.lambda_z;
        self.record_reconstruction(&out, row);
        self.last_out = Some(out.clone());
        Ok(Some(out))
    }

    /// For a frame the camera dropped under [`DroppedFramePolicy::KeepCommand`], the last
    /// output (its command recorded in `row`), or `Some(None)` before the first; `None`
    /// when the loss is not a dropped frame or the policy treats it as a feature loss.
    fn kept_for_dropped(
        &self,
        loss: &FeatureLoss,
        row: &mut TelemetryRow,
    ) -> Option<Option<ServoOutput>> {
        let keep = self.criteria.on_dropped_frame == DroppedFramePolicy::KeepCommand;
        if !(keep && matches!(loss, FeatureLoss::Dropped { .. })) {
            return None;
        }
        if let Some(last) = &self.last_out {
            row.twist_cmd = last.command.to_array();
        }
        Some(self.last_out.clone())
    }

    /// Reconstruction errors per feature and the camera position recovered in F*:
    /// m̄ = x_f + R m̄*, so F's origin in F* is −Rᵀ x_f.
    fn record_reconstruction(&self, out: &ServoOutput, row: &mut TelemetryRow) {
        let rec = &out.reconstruction;
        if rec.points_reference.len() == self.truth.points_reference.len() {
            row.reconstruction_error_mm = rec
                .points_reference
                .iter()
                .zip(&self.truth.points_reference)
                .map(|(a, b)| (a - b).norm() * 1e3)
                .collect();
        }
        let r = out.measurement.solution.rotation;
        row.camera_in_reference_estimate = (-(r.transpose() * rec.x_f)).into();
    }

    /// A frame without features: a failed stage ends the run; a loss ends it once more
    /// frames in a row than the policy allows were lost, as features-occluded when the
    /// arm hid them and features-lost otherwise.
    fn lost(&mut self, t_img: f64, loss: FeatureLoss) -> Result<(), Stop> {
        if let Some(stage) = loss.failed_stage() {
            return Err(Stop::failed(
                StopReason::PipelineFailed,
                stage,
                format!("{stage} failed at t = {t_img:.3} s: {loss}"),
            ));
        }
        self.lost_frames += 1;
        if self.lost_frames > self.criteria.lost_frames_allowed() {
            let (reason, what) = if loss.is_occlusion() {
                (StopReason::FeaturesOccluded, "occluded")
            } else {
                (StopReason::FeaturesLost, "lost")
            };
            return Err(Stop::new(
                reason,
                format!("features {what} at t = {t_img:.3} s: {loss}"),
            ));
        }
        Ok(())
    }

    /// Divergence and convergence from the row's ground truth.
    pub fn judge(&mut self, row: &TelemetryRow) -> Option<Stop> {
        let e = row.frame_errors();
        let init = *self.initial_translation_mm.get_or_insert(e.translation_mm);
        if let Some(why) = self.criteria.divergence(&e, init) {
            return Some(Stop::new(StopReason::Diverged, why));
        }
        self.monitor.update(&e);
        (self.criteria.stop_when_converged && self.monitor.has_held()).then(|| {
            Stop::new(
                StopReason::Converged,
                format!("converged at t = {:.3} s", e.t),
            )
        })
    }

    /// RMS and largest reconstruction error of the last processed frame against the true
    /// feature coordinates in F*.
    pub fn reconstruction_errors(&self) -> (Option<f64>, Option<f64>) {
        if let Some(picture) = self.picture_outcome() {
            let errs: Vec<f64> = picture
                .scene
                .iter()
                .map(|p| (p.reconstructed - p.truth).norm())
                .collect();
            if errs.is_empty() {
                return (None, None);
            }
            let rms = (errs.iter().map(|e| e * e).sum::<f64>() / errs.len() as f64).sqrt();
            return (Some(rms), errs.iter().copied().reduce(f64::max));
        }
        let truth_reference = &self.truth.points_reference;
        match &self.last_out {
            Some(out) if out.reconstruction.points_reference.len() == truth_reference.len() => {
                let errs: Vec<f64> = out
                    .reconstruction
                    .points_reference
                    .iter()
                    .zip(truth_reference)
                    .map(|(a, b)| (a - b).norm())
                    .collect();
                let rms =
                    (errs.iter().map(|e| e * e).sum::<f64>() / errs.len().max(1) as f64).sqrt();
                (Some(rms), errs.iter().copied().reduce(f64::max))
            }
            _ => (None, None),
        }
    }
}

impl LoopCore {
    /// A picture run's tracking counts and the scene of its last processed frame (`None`
    /// for dots): each inlier reconstructed, with the true plane point at its reference
    /// pixel.
    pub fn picture_outcome(&self) -> Option<PictureOutcome> {
        if !self.servo.pipeline().is_picture() {
            return None;
        }
        let tracked = self.last_out.as_ref().and_then(|o| o.tracked.as_ref());
        let scene = tracked.map_or_else(Vec::new, |t| {
            t.reference
                .iter()
                .zip(&t.points_reference)
                .filter_map(|(px, rec)| {
                    Some(ScenePoint {
                        reconstructed: *rec,
                        truth: self.truth.plane_point(px)?,
                    })
                })
                .collect()
        });
        Some(PictureOutcome {
            tracked_points_min: self.tracked_min,
            tracked_points_final: tracked.map(|t| t.quality.inliers),
            reference_pose: self.truth.reference_pose,
            scene,
        })
    }
}

/// The frame schedule of a run: frames of `frame_dt` (a whole number of physics steps).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Timing {
    pub frame_dt: f64,
    pub steps_per_frame: usize,
    pub frames: usize,
}

impl Timing {
    /// Frames at `camera_rate_hz` over `duration_s`, each `steps_per_frame` physics steps
    /// of `physics_dt`.
    pub fn new(
        camera_rate_hz: f64,
        duration_s: f64,
        physics_dt: f64,
    ) -> Result<Self, super::SimError> {
        let bad = |field: &'static str, why: String| super::SimError::InvalidConfig { field, why };
        if !(camera_rate_hz.is_finite() && camera_rate_hz > 0.0) {
            return Err(bad(
                "camera_rate_hz",
                format!("{camera_rate_hz} is not a positive rate"),
            ));
        }
        if !(duration_s.is_finite() && duration_s > 0.0) {
            return Err(bad(
                "duration_s",
                format!("{duration_s} is not a positive duration"),
            ));
        }
        if !(physics_dt.is_finite() && physics_dt > 0.0) {
            return Err(bad(
                "physics_dt",
                format!("{physics_dt} is not a positive step"),
            ));
        }
        let steps_per_frame = (1.0 / camera_rate_hz / physics_dt).round().max(1.0) as usize;
        let frame_dt = steps_per_frame as f64 * physics_dt;
        Ok(Self {
            frame_dt,
            steps_per_frame,
            frames: (duration_s / frame_dt).round() as usize,
        })
    }

    /// A latency of the whole run or longer is refused: no image would ever reach the
    /// controller (and the queue would be as long as the run).
    pub fn check_latency(&self, latency_frames: usize) -> Result<(), super::SimError> {
        if latency_frames >= self.frames.max(1) {
            return Err(super::SimError::InvalidConfig {
                field: "latency_frames",
                why: format!(
                    "{latency_frames} frames is as long as the run ({} frames) or longer: the controller would never act",
                    self.frames
                ),
            });
        }
        Ok(())
    }
}

/// The servo of a run: the pipeline the set-up prepared, measuring with the front end
/// the source's set-up left in the state the first frame should find it (none for a
/// projection, whose observations the loop hands the servo), believing `believed` and
/// `lens`, its estimator integrated over `frame_dt`.
pub(crate) fn servo_of_run(
    pipeline: VisualServo,
    source: &mut dyn super::FeatureSource,
    (believed, lens): (Intrinsics, crate::camera::Distortion),
    frame_dt: f64,
) -> Result<Servo, super::SimError> {
    let front_end = source.take_front_end(pipeline.reference_pixels());
    let mut servo = Servo::without_front_end(pipeline, believed, lens, frame_dt).map_err(|e| {
        super::SimError::InvalidConfig {
            field: "camera_rate_hz",
            why: e.to_string(),
        }
    })?;
    if let Some(front_end) = front_end {
        servo.set_front_end(front_end);
    }
    Ok(servo)
}

/// A front end's statistics as telemetry's tracking columns (NaN where it has none).
pub(crate) fn tracking_stats(q: &crate::features::front_end::Quality) -> TrackingStats {
    TrackingStats {
        points: q.points,
        inliers: q.inliers,
        area_px: q.area_px,
        iterations: q.iterations,
        photometric_rms: q.photometric_rms.unwrap_or(f64::NAN),
        outlier_fraction: q.outlier_fraction.unwrap_or(f64::NAN),
    }
}
