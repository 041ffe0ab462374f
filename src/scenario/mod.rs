//! Scenario files: serde configuration and validation.
//!
//! A scenario is a TOML file with the sections `[robot]`, `[camera]`, `[target]`,
//! `[initial]`, `[reference]`, `[desired]`, `[control]`, `[estimator]`, `[sim]`, `[stop]` and
//! `[output]` (see `scenarios/example.toml`, which documents every field). Unknown keys are
//! errors. Loading ([`Scenario::from_file`], [`Scenario::from_str`]) checks the schema;
//! [`Scenario::validate`] checks everything else that can be checked without running.
//! Command-line overrides (`--set camera.rate_hz=60`) go through
//! [`Scenario::apply_overrides`], which edits the parsed TOML tree and deserialises again, so
//! an override is checked exactly like the file.

mod error;
mod features;
pub mod limits;
mod motion;
mod sections;
mod validate;

pub use error::{Problem, ScenarioError};
pub use features::{FeaturesConfig, FrontEndKind};
pub use motion::{standoff_pose, DesiredMotion};
pub use sections::{
    default_target_pose, ArmConfiguration, CalibrationConfig, CameraConfig, CameraMount,
    ControlConfig, DesiredConfig, DesiredKind, DroppedFramePolicy, EstimatorConfig, EstimatorForm,
    FeatureLossPolicy, Gain, InitialConfig, InitialDepth, LimitOverride, OutputConfig,
    OutsideViewConfig, PatternKind, PoseConfig, ReferenceConfig, ReferenceKind, RobotConfig,
    SimConfig, SimMode, StopCriteria, TargetConfig, Waypoint,
};

use crate::na::Isometry3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// A whole scenario: every section of the file, with defaults filled in.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Scenario {
    /// Free text shown by `check` and written into the summary.
    pub description: String,
    /// `[robot]`: the arm (required in arm mode, ignored in free-flying mode).
    pub robot: Option<RobotConfig>,
    /// `[camera]`: intrinsics, image size, rate, latency, noise.
    pub camera: CameraConfig,
    /// `[target]`: the planar pattern.
    pub target: TargetConfig,
    /// `[features]`: the front end and what a picture's images need.
    pub features: FeaturesConfig,
    /// `[initial]`: the starting camera pose or joint positions.
    pub initial: InitialConfig,
    /// `[reference]`: the reference camera F*.
    pub reference: ReferenceConfig,
    /// `[desired]`: the desired camera F_d(t).
    pub desired: DesiredConfig,
    /// `[control]`: controller gains.
    pub control: ControlConfig,
    /// `[estimator]`: depth estimator.
    pub estimator: EstimatorConfig,
    /// `[sim]`: rates, duration, seed, mode.
    pub sim: SimConfig,
    /// `[calibration]`: what the controller believes about the camera.
    pub calibration: CalibrationConfig,
    /// `[stop]`: convergence and abort criteria.
    pub stop: StopCriteria,
    /// `[output]`: frame dumps and plots.
    pub output: OutputConfig,
    /// Where the scenario came from (file path or given name); used in error messages.
    #[serde(skip)]
    origin: String,
}

impl Scenario {
    /// Whether the target is a picture (`target.pattern = "picture"`, measured by a picture
    /// front end) rather than dots.
    pub fn target_is_picture(&self) -> bool {
        self.target.pattern == PatternKind::Picture
    }

    /// Read and parse a scenario file. Errors name the file, the line/column and key.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Scenario::from_str(&text, &path.display().to_string())
    }

    /// Parse scenario text; `origin` names it in error messages (usually the file path).
    pub fn from_str(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let mut scenario: Scenario = error::parse(origin, text)?;
        scenario.origin = origin.to_string();
        Ok(scenario)
    }

    /// Where the scenario came from (file path or the name given to [`Scenario::from_str`]).
    pub fn origin(&self) -> &str {
        &self.origin
    }

    /// Apply `key.path=value` overrides in order (the CLI's `--set`). The value is parsed as
    /// a TOML value (`60`, `true`, `[1, 2, 3]`, `"text"`) and falls back to a plain string
    /// (`free-flying`). The key must be a field of the scenario schema (it need not be
    /// written in the file: defaults can be overridden); an unknown key, a value of the
    /// wrong type or a path through a non-table is an error naming the assignment. On error
    /// `self` is left unchanged.
    ///
    /// Works on the TOML tree of the current values (file values, defaults and any changes
    /// made in code), so nothing but the overridden keys changes.
    pub fn apply_overrides<S: AsRef<str>>(&mut self, overrides: &[S]) -> Result<(), ScenarioError> {
        let mut tree = match toml::Value::try_from(&*self) {
            Ok(toml::Value::Table(t)) => t,
            Ok(other) => {
                return Err(ScenarioError::Override {
                    origin: self.origin.clone(),
                    assignment: String::new(),
                    reason: format!("scenario serialised to a {}", other.type_str()),
                })
            }
            Err(e) => {
                return Err(ScenarioError::Override {
                    origin: self.origin.clone(),
                    assignment: String::new(),
                    reason: format!("cannot serialise the scenario for editing: {e}"),
                })
            }
        };
        for assignment in overrides {
            let assignment = assignment.as_ref();
            let fail = |reason: String| ScenarioError::Override {
                origin: self.origin.clone(),
                assignment: assignment.to_string(),
                reason,
            };
            let (key, value) = assignment
                .split_once('=')
                .ok_or_else(|| fail("expected KEY=VALUE".to_string()))?;
            let key = key.trim();
            let path: Vec<&str> = key.split('.').map(str::trim).collect();
            if path.iter().any(|p| p.is_empty()) {
                return Err(fail(format!("bad key path `{key}`")));
            }
            let text = value.trim();
            let parsed = parse_value(text);
            // Digits TOML cannot hold as an integer fall back to text.
            let too_large = matches!(parsed, toml::Value::String(_)) && is_integer_text(text);
            set_path(&mut tree, &path, parsed).map_err(fail)?;
            // Check this override on its own, so the error names the key that broke.
            deserialize_tree(&tree).map_err(|(k, m)| {
                let k = k.unwrap_or_else(|| key.to_string());
                if m.contains("unknown field") {
                    fail(format!("unknown key `{key}` ({m})"))
                } else if too_large {
                    fail(format!(
                        "in `{k}`: {text} is out of range (integers lie within ±{})",
                        i64::MAX
                    ))
                } else {
                    fail(format!("in `{k}`: {m}"))
                }
            })?;
        }
        let mut scenario = deserialize_tree(&tree).map_err(|(_, m)| ScenarioError::Override {
            origin: self.origin.clone(),
            assignment: overrides
                .iter()
                .map(|s| s.as_ref().to_string())
                .collect::<Vec<_>>()
                .join(" "),
            reason: m,
        })?;
        scenario.origin = std::mem::take(&mut self.origin);
        *self = scenario;
        Ok(())
    }

    /// The directory relative paths of a scenario file are resolved against: the parent of
    /// the file named by `origin` (or `.` for a bare file name).
    pub fn default_base_dir(&self) -> PathBuf {
        match Path::new(&self.origin).parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        }
    }

    /// Resolve a path written in the scenario against `base_dir` (absolute paths unchanged).
    pub fn resolve_path(base_dir: &Path, p: &Path) -> PathBuf {
        if p.is_absolute() {
            p.to_path_buf()
        } else {
            base_dir.join(p)
        }
    }

    /// The desired camera motion in the world (eye-to-hand: the desired target motion);
    /// `None` when `[desired]` lacks a field its kind needs ([`Scenario::validate`] names
    /// it).
    pub fn desired_motion(&self) -> Option<DesiredMotion> {
        motion::resolve(&self.desired, &self.target)
    }

    /// The target frame's pose in the world.
    pub fn target_pose(&self) -> Isometry3<f64> {
        self.target.pose.to_isometry()
    }

    /// A short human-readable description (what `check` prints).
    pub fn describe(&self) -> String {
        let mut s = String::new();
        let name = if self.description.is_empty() {
            self.origin.as_str()
        } else {
            self.description.as_str()
        };
        s.push_str(&format!("scenario: {name}\n"));
        match (&self.sim.mode, &self.robot) {
            (SimMode::Arm, Some(r)) => s.push_str(&format!(
                "  mode: arm, URDF {}, {}\n",
                r.urdf.display(),
                match self.sim.configuration {
                    ArmConfiguration::EyeInHand => describe_camera_frame(r),
                    ArmConfiguration::EyeToHand => "carrying the target".to_string(),
                }
            )),
            (SimMode::Arm, None) => s.push_str("  mode: arm (no [robot] section!)\n"),
            (SimMode::FreeFlying, _) => s.push_str("  mode: free-flying camera\n"),
        }
        s.push_str(&self.describe_configuration());
        let c = &self.camera;
        s.push_str(&format!(
            "  camera: {}x{} px, fx {} fy {}, {} Hz, latency {} frames, noise {} px\n",
            c.width, c.height, c.fx, c.fy, c.rate_hz, c.latency_frames, c.pixel_noise_px
        ));
        s.push_str(&self.describe_target());
        s.push_str(&self.describe_start_and_goal());
        let e = &self.estimator;
        s.push_str(&format!(
            "  control: law {}, K_ω {:?}, K_v {:?}; estimator γ₁ {} γ₂ {} N {} ({} form, {} frames), ẑ₁*(0) {}\n",
            self.control.law,
            self.control.k_omega.diagonal(),
            self.control.k_v.diagonal(),
            e.gamma1,
            e.gamma2,
            e.stack_size,
            schema_name(&e.form),
            e.window_frames,
            match e.initial_depth() {
                crate::control::InitialDepth::Absolute(z) => format!("= {z} m"),
                crate::control::InitialDepth::Ratio(r) => format!("= {r} × z₁*"),
            }
        ));
        s.push_str(&match self.sim.mode {
            SimMode::Arm => format!(
                "  sim: {} s at {} Hz physics ({} steps per frame), seed {}",
                self.sim.duration_s,
                self.sim.physics_rate_hz,
                self.sim.steps_per_frame(self.camera.rate_hz),
                self.sim.seed
            ),
            SimMode::FreeFlying => format!(
                "  sim: {} s, the camera moved exactly by the command (no physics), seed {}",
                self.sim.duration_s, self.sim.seed
            ),
        });
        s
    }
}

impl Scenario {
    /// The eye-to-hand line of [`Scenario::describe`] (empty eye-in-hand): where the fixed
    /// camera is and the link carrying the target.
    fn describe_configuration(&self) -> String {
        let (ArmConfiguration::EyeToHand, Some(cam), Some(m)) = (
            self.sim.configuration,
            &self.camera.pose,
            &self.target.mount,
        ) else {
            return String::new();
        };
        format!(
            "  eye-to-hand: camera fixed at xyz {} rpy {}, target on link `{}` at xyz {} rpy {}\n",
            fmt3(&cam.xyz),
            fmt3(&cam.rpy),
            m.parent,
            fmt3(&m.xyz),
            fmt3(&m.rpy)
        )
    }

    /// The `initial:` and `desired:` lines of [`Scenario::describe`].
    fn describe_start_and_goal(&self) -> String {
        let start = match (
            &self.initial.joints,
            &self.initial.camera_pose,
            &self.initial.target_pose,
        ) {
            (Some(q), _, _) => format!("joints {q:?}"),
            (None, Some(p), _) => format!("camera at xyz {:?} rpy {:?}", p.xyz, p.rpy),
            (None, None, Some(p)) => format!("target at xyz {:?} rpy {:?}", p.xyz, p.rpy),
            (None, None, None) => "unspecified".to_string(),
        };
        let desired = match self.desired_motion() {
            Some(DesiredMotion::Fixed(p)) => {
                let what = match self.sim.configuration {
                    ArmConfiguration::EyeInHand => "camera",
                    ArmConfiguration::EyeToHand => "target",
                };
                format!(
                    "regulation to {what} at {}",
                    fmt3(p.translation.vector.as_slice())
                )
            }
            Some(DesiredMotion::Circle {
                radius_m,
                frequency_hz,
                yaw_amplitude_rad,
                ..
            }) => format!(
                "circle r = {radius_m} m at {frequency_hz} Hz, yaw ±{yaw_amplitude_rad} rad"
            ),
            Some(DesiredMotion::Waypoints(w)) => format!("{} waypoints", w.len()),
            Some(DesiredMotion::Seen { .. }) => "the fixed camera's view of the target".into(),
            None => "incomplete".to_string(),
        };
        format!("  initial: {start}\n  desired: {desired}\n")
    }

    /// The target line of [`Scenario::describe`]: the dots and their square, or the
    /// picture's file, its pixel size (from its header) and its size on the plane.
    fn describe_target(&self) -> String {
        let t = &self.target;
        // Eye-to-hand the target rides on its link (the line above says where).
        let place = match (&t.mount, self.sim.configuration) {
            (Some(m), ArmConfiguration::EyeToHand) => format!("on link `{}`", m.parent),
            _ => format!("at xyz {:?}", t.pose.xyz),
        };
        if t.pattern != PatternKind::Picture {
            return format!(
                "  target: {} dots, {} m square {place}\n",
                t.pattern.feature_count(),
                t.size_m,
            );
        }
        let Some(path) = t.texture_path(&self.default_base_dir()) else {
            return "  target: picture, no target.texture given\n".to_string();
        };
        match crate::pattern::Picture::probe(&path) {
            Ok((w, h)) => format!(
                "  target: picture {}, {w}x{h} px, {:.3} m x {:.3} m {place}\n",
                path.display(),
                t.size_m,
                t.size_m * h as f64 / w as f64,
            ),
            Err(e) => format!("  target: picture {}: {e}\n", path.display()),
        }
    }
}

/// `[a, b, c]` with 3 decimals.
/// Where the camera's optical frame is: the mount (parent link and offset) when
/// `[robot.camera_mount]` is set, else the camera link.
fn describe_camera_frame(r: &RobotConfig) -> String {
    match &r.camera_mount {
        Some(m) => format!(
            "camera mounted on link `{}` at xyz {} rpy {}",
            m.parent,
            fmt3(&m.xyz),
            fmt3(&m.rpy)
        ),
        None => format!("camera link `{}`", r.camera_link),
    }
}

fn fmt3(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:.3}")).collect();
    format!("[{}]", parts.join(", "))
}

/// Parse an override value as TOML, falling back to a plain string.
fn parse_value(text: &str) -> toml::Value {
    let doc = format!("v = {text}");
    match toml::from_str::<toml::Table>(&doc) {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(text.to_string())),
        Err(_) => toml::Value::String(text.to_string()),
    }
}

/// Set `path` in `tree`, creating missing tables; array elements are addressed by index.
fn set_path(tree: &mut toml::Table, path: &[&str], value: toml::Value) -> Result<(), String> {
    let (last, parents) = path.split_last().ok_or("empty key")?;
    let mut cur: &mut toml::Value = {
        let first = parents.first().copied().unwrap_or(last);
        if parents.is_empty() {
            tree.insert(last.to_string(), value);
            return Ok(());
        }
        tree.entry(first.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
    };
    let mut walked = parents[0].to_string();
    for part in &parents[1..] {
        cur = step(cur, part, &walked)?;
        walked = format!("{walked}.{part}");
    }
    match cur {
        toml::Value::Table(t) => {
            t.insert(last.to_string(), value);
            Ok(())
        }
        toml::Value::Array(a) => {
            let i: usize = last
                .parse()
                .map_err(|_| format!("`{walked}` is an array: `{last}` is not an index"))?;
            let n = a.len();
            let slot = a
                .get_mut(i)
                .ok_or_else(|| format!("`{walked}` has {n} elements, no index {i}"))?;
            *slot = value;
            Ok(())
        }
        other => Err(format!("`{walked}` is a {}, not a table", other.type_str())),
    }
}

fn step<'a>(
    cur: &'a mut toml::Value,
    part: &str,
    walked: &str,
) -> Result<&'a mut toml::Value, String> {
    match cur {
        toml::Value::Table(t) => Ok(t
            .entry(part.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))),
        toml::Value::Array(a) => {
            let n = a.len();
            let i: usize = part
                .parse()
                .map_err(|_| format!("`{walked}` is an array: `{part}` is not an index"))?;
            a.get_mut(i)
                .ok_or_else(|| format!("`{walked}` has {n} elements, no index {i}"))
        }
        other => Err(format!("`{walked}` is a {}, not a table", other.type_str())),
    }
}

/// Deserialise a scenario from an edited tree; on error, the key path (when found) and the
/// message.
fn deserialize_tree(tree: &toml::Table) -> Result<Scenario, (Option<String>, String)> {
    let text = toml::to_string(tree).map_err(|e| (None, e.to_string()))?;
    error::from_toml::<Scenario>(&text).map_err(|(key, e)| (key, e.message().trim().to_string()))
}

/// Whether `text` is an integer written in digits (with a sign, perhaps).
fn is_integer_text(text: &str) -> bool {
    let digits = text.strip_prefix(['-', '+']).unwrap_or(text);
    !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())
}

/// An enum value as the scenario file spells it (its serde name: "integral",
/// "four-dots"), for messages; empty for a value that is not a plain name.
pub fn schema_name<T: serde::Serialize>(value: &T) -> String {
    serde_json::to_value(value)
        .ok()
        .and_then(|v| v.as_str().map(String::from))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The description names the estimator's settings as a scenario writes them, with
    /// no Rust `Debug` text.
    #[test]
    fn the_description_spells_settings_as_the_file_does() {
        let mut s = Scenario::from_str("", "empty").unwrap();
        let line = s.describe();
        assert!(
            line.contains("(integral form, 10 frames), ẑ₁*(0) = 0.5 × z₁*"),
            "{line}"
        );
        assert!(
            !line.contains("Ratio(") && !line.contains("Integral"),
            "{line}"
        );
        s.apply_overrides(&["estimator.z_hat0=0.3", "estimator.form=\"savitzky-golay\""])
            .unwrap();
        let line = s.describe();
        assert!(line.contains("(savitzky-golay form"), "{line}");
        assert!(line.contains("ẑ₁*(0) = 0.3 m"), "{line}");
    }

    /// An integer beyond what TOML holds is refused as out of range, naming the key,
    /// not as text of the wrong type; a negative one where none may be keeps serde's
    /// reason.
    #[test]
    fn an_integer_too_large_is_out_of_range_naming_the_key() {
        let mut s = Scenario::from_str("", "empty").unwrap();
        let e = s
            .apply_overrides(&["camera.width=18446744073709551616"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`camera.width`") && e.contains("out of range"),
            "{e}"
        );
        assert!(!e.contains("invalid type: string"), "{e}");
        let e = s
            .apply_overrides(&["camera.width=-1"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("-1") && !e.contains("out of range"), "{e}");
    }

    #[test]
    fn defaults_parse_from_empty_text() {
        let s = Scenario::from_str("", "empty").unwrap();
        assert_eq!(s.camera.fx, 800.0);
        assert_eq!(s.camera.width, 640);
        assert_eq!(s.estimator.stack_size, 20);
        assert_eq!(s.estimator.initial_depth(), InitialDepth::Ratio(0.5));
        assert_eq!(s.origin(), "empty");
        assert_eq!(s.sim.steps_per_frame(s.camera.rate_hz), 33);
    }

    #[test]
    fn override_values_parse_as_toml_then_string() {
        assert_eq!(parse_value("60"), toml::Value::Integer(60));
        assert_eq!(parse_value("true"), toml::Value::Boolean(true));
        assert_eq!(
            parse_value("free-flying"),
            toml::Value::String("free-flying".into())
        );
        assert_eq!(parse_value("\"x y\""), toml::Value::String("x y".into()));
        assert!(matches!(parse_value("[1, 2, 3]"), toml::Value::Array(a) if a.len() == 3));
    }

    #[test]
    fn overrides_index_arrays_and_refuse_scalars_as_tables() {
        let mut s = Scenario::from_str(
            "[desired]\nkind = \"waypoints\"\n[[desired.waypoints]]\nt = 0.0\nxyz = [0, 0, 0]\nrpy = [0, 0, 0]\n",
            "w",
        )
        .unwrap();
        s.apply_overrides(&["desired.waypoints.0.t=2.5"]).unwrap();
        assert_eq!(s.desired.waypoints[0].t, 2.5);
        let e = s.apply_overrides(&["desired.waypoints.3.t=1"]).unwrap_err();
        assert!(e.to_string().contains("no index 3"), "{e}");
        let e = s.apply_overrides(&["camera.fx.deep=1"]).unwrap_err();
        assert!(e.to_string().contains("camera.fx"), "{e}");
        let e = s.apply_overrides(&["no_equals_sign"]).unwrap_err();
        assert!(e.to_string().contains("KEY=VALUE"), "{e}");
        // Failed overrides leave the scenario as it was.
        assert_eq!(s.desired.waypoints[0].t, 2.5);
    }

    #[test]
    fn overrides_keep_changes_made_in_code() {
        let mut s = Scenario::default();
        s.camera.rate_hz = 60.0;
        s.control.prior_normal = Some([0.0, 0.0, -1.0]);
        s.apply_overrides(&["sim.physics_rate_hz=1200", "target.pattern=grid3x3"])
            .unwrap();
        assert_eq!(s.camera.rate_hz, 60.0);
        assert_eq!(s.control.prior_normal, Some([0.0, 0.0, -1.0]));
        assert_eq!(s.sim.physics_rate_hz, 1200.0);
        assert_eq!(s.target.pattern, PatternKind::Grid3x3);
        assert_eq!(s.target.dot_centres().len(), 9);
    }
}
