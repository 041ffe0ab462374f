//! `check`'s dry run of the first frame, and the setting to blame when it fails.
//!
//! The dry run is the run itself, rendered, stopped as the frame after the first image
//! that reaches the controller begins: the reference and desired images are rendered and
//! measured, the front end and the pipeline build their state, and the first image goes
//! through detection, the homography and the law. Whatever would end a real run there
//! (an image the detector cannot read, a calibration that makes the homography
//! degenerate) ends the dry run the same way, because it is the same code.
//!
//! When it fails, each camera imperfection the scenario sets (`calibration.*`,
//! `camera.blur_px`, `camera.image_noise`, `camera.distortion`, `camera.pixel_noise_px`,
//! `camera.dropout_probability`), then each `[features]` setting that differs from its
//! default, is removed (put back at its default) in turn and the dry run repeated: the
//! first setting whose removal lets it pass is named as the cause. A `run` whose set-up fails on
//! the images is blamed the same way, with its own feature source.

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::outcome::StopReason;
use crate::scenario::Scenario;

use super::{run_planned, FeatureMode, Plan, RunError, RunOptions};

/// Why the first frame fails.
#[derive(Debug, thiserror::Error)]
pub enum FirstFrameFailure {
    /// The set-up failed: the reference, initial or desired images, or the pipeline's
    /// construction.
    #[error(transparent)]
    SetUp(Box<RunError>),
    /// The run started and ended at its first processed image.
    #[error("{reason} at the first frame: {message}")]
    Stopped {
        /// How it ended.
        reason: StopReason,
        /// The stop message.
        message: String,
    },
    /// The first image reached the controller without usable features.
    #[error("the first image's features were not found")]
    NoFeatures,
}

/// A scenario setting named as the cause of a failing first frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Culprit {
    /// The key, as in the scenario file.
    pub key: String,
    /// Its value, as the user wrote it (units in the key's documentation).
    pub value: String,
}

impl std::fmt::Display for Culprit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {}", self.key, self.value)
    }
}

/// The dry run of `s`: a note on success, else the failure with the setting to blame.
pub(super) fn dry_run(plan: &mut Plan) -> Result<String, RunError> {
    let Err(failure) = attempt(plan, FeatureMode::Rendered) else {
        return Ok(
            "first frame: the reference and desired images rendered and measured, the first image tracked and the law evaluated"
                .into(),
        );
    };
    let culprit = culprit(plan.scenario(), plan.base_dir(), FeatureMode::Rendered);
    let source = match failure {
        FirstFrameFailure::SetUp(e) => {
            FirstFrameFailure::SetUp(Box::new(unblamed_picture(*e, culprit.as_ref())))
        }
        other => other,
    };
    Err(RunError::FirstFrame { culprit, source })
}

/// A failure blamed on a front-end setting is not the picture's: its "too plain" is
/// taken off, leaving what the front end reported.
fn unblamed_picture(e: RunError, culprit: Option<&Culprit>) -> RunError {
    match (e, culprit) {
        (RunError::PictureUntrackable { source, .. }, Some(c))
            if c.key.starts_with("features.") =>
        {
            RunError::Sim(*source)
        }
        (e, _) => e,
    }
}

/// A run's set-up error `e`, with the setting to blame when it failed on the images and
/// one camera imperfection or front-end setting explains it; other errors as they are.
pub(super) fn blame_set_up(
    s: &Scenario,
    base_dir: &Path,
    features: FeatureMode,
    e: RunError,
) -> RunError {
    use crate::sim::SimError;
    let on_images = matches!(
        &e,
        RunError::Sim(SimError::NotInView { .. } | SimError::Servo(_))
            | RunError::PictureUntrackable { .. }
    );
    match on_images.then(|| culprit(s, base_dir, features)).flatten() {
        Some(culprit) => RunError::FirstFrame {
            source: FirstFrameFailure::SetUp(Box::new(unblamed_picture(e, Some(&culprit)))),
            culprit: Some(culprit),
        },
        None => e,
    }
}

/// The first camera imperfection or front-end setting of `s` whose removal lets the first
/// frame pass.
fn culprit(s: &Scenario, base_dir: &Path, features: FeatureMode) -> Option<Culprit> {
    suspects(s)
        .into_iter()
        .find(|(_, without)| {
            // `s` passed the checks: `without` is such a scenario with an imperfection
            // removed.
            Plan::without_checks(without, base_dir)
                .is_ok_and(|mut plan| attempt(&mut plan, features).is_ok())
        })
        .map(|(culprit, _)| culprit)
}

/// One dry run of `plan` with `features`.
fn attempt(plan: &mut Plan, features: FeatureMode) -> Result<(), FirstFrameFailure> {
    let last = plan.scenario().camera.latency_frames as usize;
    let stop = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        features,
        interrupt: Some(stop.clone()),
        ..RunOptions::default()
    };
    // The first image reaches the controller at frame `latency`; the run is stopped as
    // the frame after it begins, before that frame is measured.
    let mut frame = 0usize;
    let mut progress = |_: f64, _: f64| {
        if frame > last {
            stop.store(true, Ordering::SeqCst);
        }
        frame += 1;
    };
    let out = run_planned(plan, &opts, &mut progress, std::time::Instant::now())
        .map_err(|e| FirstFrameFailure::SetUp(Box::new(e)))?;
    let reason = out.summary.stop_reason;
    if reason != StopReason::Interrupted && !reason.is_normal_end() {
        return Err(FirstFrameFailure::Stopped {
            reason,
            message: out.stop_message,
        });
    }
    let seen = out.rows.get(last).is_some_and(|r| r.features_valid);
    if !seen && out.summary.frames_dropped == 0 {
        return Err(FirstFrameFailure::NoFeatures);
    }
    Ok(())
}

/// Each camera imperfection `s` sets, with `s` without it.
fn suspects(s: &Scenario) -> Vec<(Culprit, Scenario)> {
    let mut out = Vec::new();
    let mut add = |key: &'static str, value: String, clear: &dyn Fn(&mut Scenario)| {
        let mut without = s.clone();
        clear(&mut without);
        let key = key.to_string();
        out.push((Culprit { key, value }, without));
    };
    let cal = &s.calibration;
    let focal = [("calibration.fx", cal.fx), ("calibration.fy", cal.fy)];
    let centre = [("calibration.u0", cal.u0), ("calibration.v0", cal.v0)];
    for (key, v) in focal.into_iter().chain(centre) {
        if let Some(v) = v {
            add(key, format!("{v}"), &|w| clear_calibration(w, key));
        }
    }
    if let Some(v) = cal.skew {
        add("calibration.skew", format!("{v}"), &|w| {
            w.calibration.skew = None
        });
    }
    if let Some(d) = cal.distortion {
        add("calibration.distortion", lens(&d), &|w| {
            w.calibration.distortion = None
        });
    }
    let cam = &s.camera;
    if cam.blur_px > 0.0 {
        add("camera.blur_px", format!("{} px", cam.blur_px), &|w| {
            w.camera.blur_px = 0.0
        });
    }
    if cam.image_noise > 0.0 {
        add("camera.image_noise", format!("{}", cam.image_noise), &|w| {
            w.camera.image_noise = 0.0
        });
    }
    if cam.distortion != crate::camera::Distortion::default() {
        add("camera.distortion", lens(&cam.distortion), &|w| {
            w.camera.distortion = Default::default();
            w.calibration.distortion = None;
        });
    }
    if cam.pixel_noise_px > 0.0 {
        add(
            "camera.pixel_noise_px",
            format!("{} px", cam.pixel_noise_px),
            &|w| w.camera.pixel_noise_px = 0.0,
        );
    }
    if cam.dropout_probability > 0.0 {
        add(
            "camera.dropout_probability",
            format!("{}", cam.dropout_probability),
            &|w| w.camera.dropout_probability = 0.0,
        );
    }
    out.extend(front_end_suspects(s));
    out
}

/// Each `[features]` setting `s` gives another value than the default (the front ends'
/// own sections included), with `s` with that one key back at its default: a setting that
/// makes tracking impossible is named, not blamed on the picture.
fn front_end_suspects(s: &Scenario) -> Vec<(Culprit, Scenario)> {
    let (Ok(given), Ok(default)) = (
        toml::Value::try_from(&s.features),
        toml::Value::try_from(crate::scenario::FeaturesConfig::default()),
    ) else {
        return Vec::new();
    };
    let mut changed = Vec::new();
    differing_leaves("features", &given, &default, &mut changed);
    changed
        .into_iter()
        .filter(|(key, _, _)| key != "features.front_end")
        .filter_map(|(key, value, default)| {
            let mut without = s.clone();
            without
                .apply_overrides(&[format!("{key}={default}")])
                .ok()?;
            Some((Culprit { key, value }, without))
        })
        .collect()
}

/// The keys (`prefix.…`) whose values differ between `given` and `default`, with both
/// values as TOML writes them.
fn differing_leaves(
    prefix: &str,
    given: &toml::Value,
    default: &toml::Value,
    out: &mut Vec<(String, String, String)>,
) {
    match (given, default) {
        (toml::Value::Table(g), toml::Value::Table(d)) => {
            for (k, gv) in g {
                if let Some(dv) = d.get(k) {
                    differing_leaves(&format!("{prefix}.{k}"), gv, dv, out);
                }
            }
        }
        (g, d) if g != d => out.push((prefix.to_string(), written(g), d.to_string())),
        _ => {}
    }
}

/// A value as a user would write it: TOML's text, a float far from 1 in exponent form
/// (`1e30`, not thirty digits).
fn written(v: &toml::Value) -> String {
    match v {
        toml::Value::Float(x) if *x != 0.0 && !(1e-4..1e6).contains(&x.abs()) => format!("{x:e}"),
        v => v.to_string(),
    }
}

/// Remove one believed intrinsic (the controller then believes the true value).
fn clear_calibration(s: &mut Scenario, key: &str) {
    let cal = &mut s.calibration;
    match key {
        "calibration.fx" => cal.fx = None,
        "calibration.fy" => cal.fy = None,
        "calibration.u0" => cal.u0 = None,
        _ => cal.v0 = None,
    }
}

/// Lens coefficients as written in a scenario: `[k1, k2, p1, p2]`.
fn lens(d: &crate::camera::Distortion) -> String {
    let c: [f64; 4] = (*d).into();
    format!("[{}, {}, {}, {}]", c[0], c[1], c[2], c[3])
}
