//! `summary.json`: the headline numbers of a run.

use super::telemetry::TelemetryRow;
use super::ReportError;
use serde::{Deserialize, Serialize};
use std::path::Path;

use crate::outcome::{converged, FrameErrors};
pub use crate::outcome::{Stage, StageTimes, Stop, StopCriteria, StopReason};

/// What the summary needs besides the telemetry rows.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryInputs {
    /// Scenario description or name, copied into the summary.
    pub scenario: String,
    /// How the run ended.
    pub stop: Stop,
    /// The scenario's stop criteria (they define `converged`).
    pub criteria: StopCriteria,
    /// The finite-excitation time T, as the depth estimator found it (the one computation
    /// of T: [`crate::control::DepthEstimator::excitation_time`]); `None` when λ_z never
    /// exceeded the threshold (or the law does not run the estimator).
    pub excitation_time_s: Option<f64>,
    /// Scene-reconstruction RMS error over the features at the end, mm (runner computes).
    pub reconstruction_rms_error_mm: Option<f64>,
    /// Scene-reconstruction maximum error at the end, mm.
    pub reconstruction_max_error_mm: Option<f64>,
    /// Joint position limits (lower, upper), one per joint; empty when there is no arm.
    /// Unbounded joints use infinite limits.
    pub joint_limits: Vec<(f64, f64)>,
    /// Largest joint-limit excursion over every physics step, when the runner saw them;
    /// otherwise it is taken from the rows' joint positions.
    pub max_joint_limit_violation: Option<f64>,
    /// Wall-clock duration of the whole run, set-up and output included, seconds.
    pub wall_time_s: f64,
    /// Where the wall time went.
    pub stage_times: StageTimes,
    /// Frames the camera dropped.
    pub frames_dropped: usize,
    /// A picture run's counts (`None` for dots: the summary then has none of their keys).
    pub picture: Option<PictureCounts>,
}

/// The tracked-point counts of a picture run.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PictureCounts {
    /// Points reconstructed at the last processed frame (the RMS and max are over them).
    pub reconstruction_points: usize,
    /// Fewest inliers of any processed frame.
    pub tracked_points_min: Option<usize>,
    /// Inliers of the last processed frame.
    pub tracked_points_final: Option<usize>,
    /// Share of the picture's area the initial camera sees, in [0, 1].
    pub picture_in_view_initial: Option<f64>,
}

/// The headline numbers of a run, written as `summary.json`. Absent values (never reached,
/// not applicable) are `null`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Scenario description or name.
    pub scenario: String,
    /// Whether the run ended normally and the convergence criteria held over the last
    /// `hold_s` seconds of it ([`crate::outcome::converged`]).
    pub converged: bool,
    /// Why the run ended.
    pub stop_reason: StopReason,
    /// The same in words, with the time and the cause.
    pub stop_message: String,
    /// The stage that failed, for `pipeline-failed` and `write-failed`.
    pub failed_stage: Option<Stage>,
    /// Simulated time at the last frame, seconds.
    pub simulated_time_s: f64,
    /// Number of camera frames.
    pub frames: usize,
    /// Frames whose features reached the controller (latency warm-up, loss and dropout
    /// frames do not).
    pub frames_with_features: usize,
    /// Frames the camera dropped (no features delivered).
    pub frames_dropped: usize,
    /// Translation error at the last frame, mm.
    pub final_translation_error_mm: Option<f64>,
    /// Rotation error at the last frame, degrees.
    pub final_rotation_error_deg: Option<f64>,
    /// RMS distance between the noise-free current and desired feature pixels at the last
    /// frame: the error the controller can see and regulates, pixels.
    pub final_image_error_px: Option<f64>,
    /// 95th percentile of the translation error over the last second, mm.
    pub steady_translation_error_mm_p95: Option<f64>,
    /// 95th percentile of the rotation error over the last second, degrees.
    pub steady_rotation_error_deg_p95: Option<f64>,
    /// Time after which the translation error stays below 1 mm.
    pub time_to_1mm_s: Option<f64>,
    /// Time after which the rotation error stays below 0.1°.
    pub time_to_0_1deg_s: Option<f64>,
    /// True z₁* at the last frame, metres.
    pub depth_true_m: Option<f64>,
    /// ẑ₁* at the last frame, metres.
    pub depth_estimate_m: Option<f64>,
    /// |ẑ₁* − z₁*| / z₁* at the last frame.
    pub depth_relative_error: Option<f64>,
    /// Time after which the relative depth error stays below 1 %.
    pub time_to_depth_1pct_s: Option<f64>,
    /// First time λ_z exceeded the excitation threshold (finite excitation holds): the
    /// depth estimator's T, the time of the image whose sample passed (with
    /// `camera.latency_frames` = L, L frames before the telemetry row that first shows it).
    pub excitation_time_s: Option<f64>,
    /// Scene-reconstruction RMS error, mm.
    pub reconstruction_rms_error_mm: Option<f64>,
    /// Scene-reconstruction maximum error, mm.
    pub reconstruction_max_error_mm: Option<f64>,
    /// Largest excursion of any joint beyond its limits over the run, rad (0 = none);
    /// `null` without an arm.
    pub max_joint_limit_violation_rad: Option<f64>,
    /// Fraction of frames with a joint at a position limit.
    pub position_limited_fraction: Option<f64>,
    /// Fraction of frames with saturated joint velocities.
    pub velocity_saturated_fraction: Option<f64>,
    /// Wall-clock duration of the whole run (set-up and output included), seconds.
    pub wall_time_s: f64,
    /// Simulated time / `wall_time_s`.
    pub realtime_factor: Option<f64>,
    /// Where the wall time went, seconds per stage.
    pub stage_times_s: StageTimes,
    /// Picture runs: points reconstructed at the end (the reconstruction RMS and max are
    /// over them). Absent for dots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reconstruction_points: Option<usize>,
    /// Picture runs: fewest inliers of any processed frame. Absent for dots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracked_points_min: Option<usize>,
    /// Picture runs: inliers of the last processed frame. Absent for dots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tracked_points_final: Option<usize>,
    /// Picture runs: the share of the picture's area in the initial camera's image, in
    /// [0, 1] (a 48 × 48 grid over the picture, pinhole). Absent for dots.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub picture_in_view_initial: Option<f64>,
    /// The adapter that drew the camera's images, with its backend and driver (absent when
    /// nothing was drawn: `--projected`). The backends' images differ at about 1e-8 in
    /// the telemetry, so a run names the one it used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub renderer: Option<String>,
}

/// The time after which `values` stays strictly below `threshold`: the time of the first
/// sample of the final run of samples that are all below it. `None` when the last sample is
/// not below (or not finite), or there are no samples. Samples must be in time order.
pub fn time_below(times: &[f64], values: &[f64], threshold: f64) -> Option<f64> {
    let n = times.len().min(values.len());
    if n == 0 || !threshold.is_finite() {
        return None;
    }
    let below = |v: f64| v.is_finite() && v < threshold;
    let mut first = None;
    for i in (0..n).rev() {
        if below(values[i]) {
            first = Some(i);
        } else {
            break;
        }
    }
    first.map(|i| times[i]).filter(|t| t.is_finite())
}

fn finite(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// The 95th percentile (nearest rank) of `f` over the rows of the last second.
fn steady_p95(rows: &[TelemetryRow], f: fn(&TelemetryRow) -> f64) -> Option<f64> {
    let end = rows.last()?.t;
    let mut v: Vec<f64> = rows
        .iter()
        .filter(|r| r.t >= end - 1.0 - 1e-9)
        .map(f)
        .filter(|x| x.is_finite())
        .collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let rank = ((0.95 * v.len() as f64).ceil() as usize).clamp(1, v.len());
    Some(v[rank - 1])
}

/// The largest excursion of any joint past its limits over the rows (0 = none).
fn rows_limit_violation(rows: &[TelemetryRow], limits: &[(f64, f64)]) -> f64 {
    let mut worst = 0.0f64;
    for r in rows {
        for (q, (lo, hi)) in r.q.iter().zip(limits) {
            let v = (lo - q).max(q - hi);
            if v.is_finite() && v > worst {
                worst = v;
            }
        }
    }
    worst
}

pub(crate) fn relative_depth_error(r: &TelemetryRow) -> f64 {
    if r.depth_true.is_finite() && r.depth_true > 0.0 && r.z_hat.is_finite() {
        (r.z_hat - r.depth_true).abs() / r.depth_true
    } else {
        f64::INFINITY
    }
}

impl Summary {
    /// Compute the summary from the telemetry rows (time order) and the facts only the
    /// runner knows. Time-to-threshold fields are "the time after which the error stays
    /// below": see [`time_below`].
    pub fn from_telemetry(rows: &[TelemetryRow], inputs: &SummaryInputs) -> Summary {
        let times: Vec<f64> = rows.iter().map(|r| r.t).collect();
        let trans: Vec<f64> = rows.iter().map(|r| r.translation_error_mm).collect();
        let rot: Vec<f64> = rows.iter().map(|r| r.rotation_error_deg).collect();
        let depth: Vec<f64> = rows.iter().map(relative_depth_error).collect();
        let last = rows.last();
        let simulated = last.and_then(|r| finite(r.t)).unwrap_or(0.0);
        let frame_errors: Vec<FrameErrors> = rows.iter().map(TelemetryRow::frame_errors).collect();
        let max_violation = if inputs.joint_limits.is_empty() {
            None
        } else {
            Some(
                inputs
                    .max_joint_limit_violation
                    .unwrap_or_else(|| rows_limit_violation(rows, &inputs.joint_limits)),
            )
        };
        let fraction = |f: fn(&TelemetryRow) -> bool| {
            if rows.is_empty() || inputs.joint_limits.is_empty() {
                None
            } else {
                Some(rows.iter().filter(|r| f(r)).count() as f64 / rows.len() as f64)
            }
        };
        let wall = if inputs.wall_time_s.is_finite() && inputs.wall_time_s >= 0.0 {
            inputs.wall_time_s
        } else {
            0.0
        };
        Summary {
            scenario: inputs.scenario.clone(),
            converged: converged(&inputs.criteria, inputs.stop.reason, &frame_errors),
            stop_reason: inputs.stop.reason,
            stop_message: inputs.stop.message.clone(),
            failed_stage: inputs.stop.stage,
            simulated_time_s: simulated,
            frames: rows.len(),
            frames_with_features: rows.iter().filter(|r| r.features_valid).count(),
            frames_dropped: inputs.frames_dropped,
            final_translation_error_mm: last.and_then(|r| finite(r.translation_error_mm)),
            final_rotation_error_deg: last.and_then(|r| finite(r.rotation_error_deg)),
            final_image_error_px: last.and_then(|r| finite(r.image_error_px)),
            steady_translation_error_mm_p95: steady_p95(rows, |r| r.translation_error_mm),
            steady_rotation_error_deg_p95: steady_p95(rows, |r| r.rotation_error_deg),
            time_to_1mm_s: time_below(&times, &trans, 1.0),
            time_to_0_1deg_s: time_below(&times, &rot, 0.1),
            depth_true_m: last.and_then(|r| finite(r.depth_true)),
            depth_estimate_m: last.and_then(|r| finite(r.z_hat)),
            depth_relative_error: last.and_then(|r| finite(relative_depth_error(r))),
            time_to_depth_1pct_s: time_below(&times, &depth, 0.01),
            excitation_time_s: inputs.excitation_time_s.and_then(finite),
            reconstruction_rms_error_mm: inputs.reconstruction_rms_error_mm.and_then(finite),
            reconstruction_max_error_mm: inputs.reconstruction_max_error_mm.and_then(finite),
            max_joint_limit_violation_rad: max_violation,
            position_limited_fraction: fraction(|r| r.position_limited),
            velocity_saturated_fraction: fraction(|r| r.velocity_saturated),
            wall_time_s: wall,
            realtime_factor: (wall > 0.0).then(|| simulated / wall).and_then(finite),
            stage_times_s: inputs.stage_times,
            reconstruction_points: inputs.picture.map(|p| p.reconstruction_points),
            tracked_points_min: inputs.picture.and_then(|p| p.tracked_points_min),
            tracked_points_final: inputs.picture.and_then(|p| p.tracked_points_final),
            picture_in_view_initial: inputs.picture.and_then(|p| p.picture_in_view_initial),
            renderer: None,
        }
    }

    /// Write as pretty-printed JSON.
    pub fn write_json(&self, path: impl AsRef<Path>) -> Result<(), ReportError> {
        let path = path.as_ref();
        let text = serde_json::to_string_pretty(self).map_err(|e| ReportError::Json {
            path: path.to_path_buf(),
            source: e,
        })?;
        super::write_atomic(path, (text + "\n").as_bytes())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::test_support::{decaying_rows, temp_dir};

    fn inputs() -> SummaryInputs {
        SummaryInputs {
            scenario: "synthetic".into(),
            stop: Stop::duration_elapsed(),
            criteria: StopCriteria::default(),
            excitation_time_s: Some(0.5),
            reconstruction_rms_error_mm: Some(0.5),
            reconstruction_max_error_mm: None,
            joint_limits: vec![(-1.0, 1.0), (-0.19, 1.0)],
            max_joint_limit_violation: None,
            wall_time_s: 2.0,
            stage_times: StageTimes::default(),
            frames_dropped: 0,
            picture: None,
        }
    }

    #[test]
    fn time_below_is_the_start_of_the_final_run_below() {
        // e^{-t} sampled at 100 Hz: below 0.01 from t = ln 100 = 4.605 s on.
        let t: Vec<f64> = (0..1000).map(|k| k as f64 / 100.0).collect();
        let v: Vec<f64> = t.iter().map(|t| (-t).exp()).collect();
        let got = time_below(&t, &v, 0.01).unwrap();
        assert!((got - 4.61).abs() < 1e-9, "{got}");
        // A late bump above the threshold moves the time after the bump.
        let mut bumped = v.clone();
        bumped[700] = 0.5;
        assert!((time_below(&t, &bumped, 0.01).unwrap() - 7.01).abs() < 1e-9);
        // Ending above: never. Always below: the first sample. Empty: never.
        let mut up = v.clone();
        *up.last_mut().unwrap() = 1.0;
        assert_eq!(time_below(&t, &up, 0.01), None);
        assert_eq!(time_below(&t, &v, 10.0), Some(0.0));
        assert_eq!(time_below(&[], &[], 1.0), None);
        // NaN counts as not below.
        let mut nan = v.clone();
        nan[900] = f64::NAN;
        assert!((time_below(&t, &nan, 0.01).unwrap() - 9.01).abs() < 1e-9);
    }

    #[test]
    fn summary_from_synthetic_decay() {
        let rows = decaying_rows(10.0);
        let s = Summary::from_telemetry(&rows, &inputs());
        // 150 e^{-t} < 1 mm after ln 150 = 5.01 s: first 30 Hz sample after it.
        let expect = |c: f64| ((c.ln() * 30.0).floor() + 1.0) / 30.0;
        assert!((s.time_to_1mm_s.unwrap() - expect(150.0)).abs() < 1e-9);
        assert!((s.time_to_0_1deg_s.unwrap() - expect(250.0)).abs() < 1e-9);
        // |ẑ − z| / z = 0.5 e^{-2t} < 0.01 after ln(50)/2.
        let tz = ((50f64.ln() / 2.0 * 30.0).floor() + 1.0) / 30.0;
        assert!((s.time_to_depth_1pct_s.unwrap() - tz).abs() < 1e-9);
        assert_eq!(s.excitation_time_s, Some(0.5));
        assert!(s.converged, "errors are tiny over the last second");
        assert!((s.final_translation_error_mm.unwrap() - 150.0 * (-10f64).exp()).abs() < 1e-12);
        assert_eq!(s.depth_true_m, Some(0.5));
        // q1 = −0.2 + 0.01 t starts 0.01 below its lower limit −0.19.
        assert!((s.max_joint_limit_violation_rad.unwrap() - 0.01).abs() < 1e-12);
        assert!((s.realtime_factor.unwrap() - 5.0).abs() < 1e-12);
        assert_eq!(s.frames, rows.len());
        // Over the last second (t ≥ 9 s, 31 rows) the largest of 150 e^{-t} is at 9 s;
        // the 95th percentile (rank 30 of 31) is the second largest, at 9 + 1/30 s.
        let p95 = s.steady_translation_error_mm_p95.unwrap();
        assert!(
            (p95 - 150.0 * (-(9.0 + 1.0 / 30.0f64)).exp()).abs() < 1e-9,
            "{p95}"
        );
        assert!((s.final_image_error_px.unwrap() - 40.0 * (-10f64).exp()).abs() < 1e-12);

        // Ending at 5.3 s: under 1 mm since 5.03 s, but the rotation is not yet under 0.1°
        // and nothing has held for hold_s = 1 s: not converged.
        let short = Summary::from_telemetry(&rows[..160], &inputs());
        assert!((short.time_to_1mm_s.unwrap() - expect(150.0)).abs() < 1e-9);
        assert_eq!(short.time_to_0_1deg_s, None);
        assert!(!short.converged);
        // Loose tolerances met since 5.03 s, and the run goes on until 6.03 s: converged.
        let mut loose = inputs();
        loose.criteria.rotation_tol_deg = 10.0;
        let held = |n: usize| Summary::from_telemetry(&rows[..n], &loose).converged;
        assert!(!held(160), "held 0.27 s < hold_s");
        assert!(held(182), "held 1.0 s");
        // Requiring depth convergence beyond what the data shows: not converged.
        let mut strict = inputs();
        strict.criteria.depth_tol = Some(1e-12);
        assert!(!Summary::from_telemetry(&rows, &strict).converged);
        // No rows: nothing known, nothing NaN.
        let empty = Summary::from_telemetry(&[], &inputs());
        assert!(!empty.converged);
        assert_eq!(empty.final_translation_error_mm, None);
        assert_eq!(empty.max_joint_limit_violation_rad, Some(0.0));
    }

    #[test]
    fn summary_json_has_every_required_key() {
        let dir = temp_dir("json");
        let path = dir.join("summary.json");
        let mut inp = inputs();
        inp.joint_limits.clear();
        inp.wall_time_s = 0.0;
        Summary::from_telemetry(&decaying_rows(2.0), &inp)
            .write_json(&path)
            .unwrap();
        let v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let obj = v.as_object().unwrap();
        for key in [
            "converged",
            "stop_reason",
            "final_translation_error_mm",
            "final_rotation_error_deg",
            "time_to_1mm_s",
            "time_to_0_1deg_s",
            "depth_true_m",
            "depth_estimate_m",
            "depth_relative_error",
            "time_to_depth_1pct_s",
            "excitation_time_s",
            "reconstruction_rms_error_mm",
            "reconstruction_max_error_mm",
            "max_joint_limit_violation_rad",
            "wall_time_s",
            "realtime_factor",
        ] {
            assert!(obj.contains_key(key), "summary.json lacks `{key}`");
        }
        assert_eq!(obj["stop_reason"], "duration-elapsed");
        // Options serialise as null.
        assert!(obj["reconstruction_max_error_mm"].is_null());
        assert!(obj["max_joint_limit_violation_rad"].is_null());
        assert!(obj["realtime_factor"].is_null());
        assert!(
            obj["time_to_1mm_s"].is_null(),
            "150 e^-2 mm is not below 1 mm"
        );
        // And it reads back.
        let back: Summary = serde_json::from_value(v).unwrap();
        assert_eq!(back.scenario, "synthetic");

        let err = Summary::from_telemetry(&[], &inp)
            .write_json(dir.join("missing/summary.json"))
            .unwrap_err();
        assert!(err.to_string().contains("missing/summary.json"), "{err}");
    }
}
