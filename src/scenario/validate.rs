//! [`Scenario::validate`]: everything that can be checked without running.

use super::error::{Problem, ScenarioError};
use super::limits::{self, *};
use super::sections::*;
use super::Scenario;
use crate::error_text::one_line as error_chain;
use crate::na::{Isometry3, Point3, Vector3};
use crate::pattern::Target;
use crate::robot::{camera_chain, is_movable, CameraChain};
use std::path::Path;

/// The scenario's target as loaded once for the checks (or why its picture does not load).
type TargetLoad = Result<Target, crate::pattern::TargetError>;

/// A value as a scenario file writes it (TOML: `0.5`, `[1.0, 2.0]`, `{ xyz = [...] }`),
/// a text (a path, a description of a derived value) as it is, `none` for an absent one.
pub(super) fn shown(value: &impl serde::Serialize) -> String {
    match toml::Value::try_from(value) {
        Ok(toml::Value::String(text)) => text,
        Ok(v) => v.to_string(),
        Err(_) => "none".into(),
    }
}

/// Collects problems; every check adds at most one problem per key.
struct Checker {
    problems: Vec<Problem>,
}

impl Checker {
    fn add(
        &mut self,
        key: impl Into<String>,
        value: impl serde::Serialize,
        reason: impl Into<String>,
    ) {
        self.problems.push(Problem {
            key: key.into(),
            value: shown(&value),
            reason: reason.into(),
        });
    }

    fn positive(&mut self, key: &str, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.add(key, v, "must be a positive finite number");
        }
    }

    fn non_negative(&mut self, key: &str, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            self.add(key, v, "must be a finite number ≥ 0");
        }
    }

    /// A pose's numbers must be finite, and its position within [`MAX_POSITION_M`] of the
    /// world's origin (finite is not sensible: 1e30 m is no place in a scene).
    fn finite_pose(&mut self, key: &str, p: &PoseConfig) {
        if !p.is_finite() {
            self.add(key, p, "every number of a pose must be finite");
            return;
        }
        let distance = Vector3::from(p.xyz).norm();
        if distance > MAX_POSITION_M {
            self.add(
                key,
                p,
                format!(
                    "its position is {distance:e} m from the origin, beyond the {MAX_POSITION_M} m a scene may span"
                ),
            );
        }
    }

    /// A calibration error pose (hand–eye, fixed camera) within [`MAX_CALIBRATION_ERROR_M`]
    /// and [`MAX_CALIBRATION_ERROR_DEG`]: beyond, it is no calibration error but another
    /// set-up.
    fn calibration_error(&mut self, key: &str, p: &PoseConfig) {
        self.finite_pose(key, p);
        if !p.is_finite() {
            return;
        }
        let pose = p.to_isometry();
        let (metres, degrees) = (
            pose.translation.vector.norm(),
            pose.rotation.angle().to_degrees(),
        );
        if metres > MAX_CALIBRATION_ERROR_M || degrees > MAX_CALIBRATION_ERROR_DEG {
            self.add(
                key,
                p,
                format!(
                    "an error of {metres:.3} m and {degrees:.1}°, beyond {MAX_CALIBRATION_ERROR_M} m or {MAX_CALIBRATION_ERROR_DEG}°"
                ),
            );
        }
    }

    fn unused<T: serde::Serialize>(&mut self, key: &str, v: &Option<T>, why: &str) {
        if let Some(v) = v {
            self.add(key, v, why);
        }
    }

    /// `p` (relative to `base_dir`) must be a file; returns it when it is.
    fn file(&mut self, key: &str, base_dir: &Path, p: &Path) -> Option<std::path::PathBuf> {
        let full = Scenario::resolve_path(base_dir, p);
        if full.is_dir() {
            self.add(
                key,
                p,
                format!("{} is a directory, not a file", full.display()),
            );
            None
        } else if !full.is_file() {
            self.add(key, p, format!("file {} does not exist", full.display()));
            None
        } else {
            Some(full)
        }
    }
}

impl Scenario {
    /// Check everything that can be checked without running: referenced files exist
    /// (relative paths against `base_dir`, normally the scenario file's directory, see
    /// [`Scenario::default_base_dir`]), the URDF parses and has the camera link, joint
    /// vectors fit the arm, rates, gains, tolerances and sizes are in range, the physics rate
    /// is a multiple of the camera rate, exactly one way of giving each choice is used, and
    /// the target is in view of every camera pose known before the run (initial pose, the
    /// reference pose, the desired poses sampled over the run). All problems are reported
    /// together in one [`ScenarioError::Invalid`].
    pub fn validate(&self, base_dir: &Path) -> Result<(), ScenarioError> {
        self.validated_target(base_dir).map(|_| ())
    }

    /// [`Scenario::validate`], returning the target it built to check the views (its
    /// picture decoded once), so that a run shares it instead of decoding it again.
    pub fn validated_target(&self, base_dir: &Path) -> Result<Target, ScenarioError> {
        let mut c = Checker {
            problems: Vec::new(),
        };
        let loaded = self.target.load_target(base_dir);
        let dof = self.check_robot(&mut c, base_dir);
        self.check_camera(&mut c);
        self.check_target(&mut c, base_dir, &loaded);
        self.check_features(&mut c);
        self.check_initial(&mut c, dof);
        self.check_reference(&mut c);
        self.check_desired(&mut c);
        self.check_control(&mut c);
        self.check_estimator(&mut c);
        self.check_sim(&mut c);
        self.check_stop(&mut c);
        self.check_output(&mut c);
        self.check_configuration(&mut c);
        if c.problems.is_empty() {
            self.check_budget(&mut c, dof);
            self.check_windows(&mut c);
        }
        let target = match loaded {
            Ok(target) => target,
            // The picture's check reported why it does not load.
            Err(_) => self.target.to_target(base_dir),
        };
        if c.problems.is_empty() {
            match self.sim.configuration {
                ArmConfiguration::EyeInHand => self.check_visibility(&mut c, &target),
                ArmConfiguration::EyeToHand => self.check_fixed_camera_view(&mut c, &target),
            }
        }
        if c.problems.is_empty() {
            Ok(target)
        } else {
            Err(ScenarioError::Invalid {
                origin: self.origin.clone(),
                problems: c.problems,
            })
        }
    }

    /// `[features]`: a front end the pattern can use, and sane picture settings.
    fn check_features(&self, c: &mut Checker) {
        let f = &self.features;
        if let Err(why) = f.front_end_for(self.target_is_picture()) {
            let name = f.front_end.map_or("(default)", |k| k.name());
            c.add("features.front_end", name, why);
        }
        if f.min_points < 4 {
            c.add(
                "features.min_points",
                f.min_points,
                "a homography needs at least 4 points",
            );
        }
        if !(f.min_area_fraction.is_finite() && (0.0..1.0).contains(&f.min_area_fraction)) {
            c.add(
                "features.min_area_fraction",
                f.min_area_fraction,
                "must be in [0, 1)",
            );
        }
        c.positive("features.ransac_threshold_px", f.ransac_threshold_px);
        if let Err(crate::features::direct::DirectError::Config { key, value, rule }) =
            f.direct.validate()
        {
            c.add(format!("features.direct.{key}"), value, rule);
        }
        if let Err(e) = f.points_config().validate() {
            c.add(format!("features.points.{}", e.key), e.value, e.reason);
        }
        let grid_points = f.grid[0].saturating_mul(f.grid[1]);
        if grid_points > MAX_GRID_POINTS {
            c.add(
                "features.grid",
                f.grid,
                format!("{grid_points} points in all, at most {MAX_GRID_POINTS}"),
            );
        } else if f.grid.iter().any(|&n| n < 2) || grid_points < f.min_points {
            c.add(
                "features.grid",
                f.grid,
                format!(
                    "needs at least 2 points per side and at least features.min_points = {} in all",
                    f.min_points
                ),
            );
        }
    }

    /// Returns the number of independent movable joints (`<mimic>` joints not counted)
    /// from the root to the camera link, when known.
    fn check_robot(&self, c: &mut Checker, base_dir: &Path) -> Option<usize> {
        // The free-flying bed ignores [robot] entirely.
        let robot = match (&self.robot, self.sim.mode) {
            (_, SimMode::FreeFlying) => return None,
            (Some(r), SimMode::Arm) => r,
            (None, SimMode::Arm) => {
                c.add(
                    "robot",
                    "missing",
                    "sim.mode = \"arm\" needs a [robot] section",
                );
                return None;
            }
        };
        c.finite_pose("robot.base", &robot.base);
        if let Some(m) = &robot.camera_mount {
            c.finite_pose(
                "robot.camera_mount",
                &PoseConfig {
                    xyz: m.xyz,
                    rpy: m.rpy,
                },
            );
            if robot.camera_link != super::sections::default_camera_link() {
                c.add(
                    "robot.camera_link",
                    &robot.camera_link,
                    "not used with [robot.camera_mount] (the optical frame is the mount): leave it out",
                );
            }
        }
        if robot.camera_link.trim().is_empty() {
            c.add("robot.camera_link", &robot.camera_link, "must name a link");
        }
        for (i, root) in robot.package_roots.iter().enumerate() {
            let full = Scenario::resolve_path(base_dir, root);
            if !full.is_dir() {
                c.add(
                    format!("robot.package_roots[{i}]"),
                    root,
                    format!("directory {} does not exist", full.display()),
                );
            }
        }
        let urdf = c.file("robot.urdf", base_dir, &robot.urdf)?;
        let model = match crate::robot::read_urdf(&urdf) {
            Ok(m) => m,
            Err(e) => {
                c.add("robot.urdf", &robot.urdf, error_chain(&e));
                return None;
            }
        };
        let (key, link) = match (&self.target.mount, &robot.camera_mount) {
            (Some(m), _) if self.sim.configuration == ArmConfiguration::EyeToHand => {
                ("target.mount.parent", m.parent.as_str())
            }
            (_, Some(m)) => ("robot.camera_mount.parent", m.parent.as_str()),
            _ => ("robot.camera_link", robot.camera_link.as_str()),
        };
        let Some(chain) = check_camera_chain(c, &model, key, link) else {
            check_robot_joints(c, robot, &model, &[], None);
            return None;
        };
        let dof = chain.independent.len();
        check_robot_joints(c, robot, &model, &chain.joints, Some(dof));
        Some(dof)
    }

    fn check_camera(&self, c: &mut Checker) {
        let cam = &self.camera;
        if cam.width == 0 {
            c.add("camera.width", cam.width, "must be non-zero");
        }
        if cam.height == 0 {
            c.add("camera.height", cam.height, "must be non-zero");
        }
        if cam.width != 0 && cam.height != 0 {
            if let Err(e) = cam.intrinsics().validate() {
                c.add(
                    "camera",
                    (cam.fx, cam.fy, cam.u0, cam.v0, cam.skew),
                    e.to_string(),
                );
            }
        }
        c.positive("camera.rate_hz", cam.rate_hz);
        c.non_negative("camera.pixel_noise_px", cam.pixel_noise_px);
        self.check_imperfections(c);
        if ![1, 4].contains(&cam.samples) {
            c.add("camera.samples", cam.samples, "must be 1 or 4");
        }
    }

    fn check_target(&self, c: &mut Checker, base_dir: &Path, loaded: &TargetLoad) {
        let t = &self.target;
        c.finite_pose("target.pose", &t.pose);
        c.positive("target.size_m", t.size_m);
        if t.size_m > MAX_TARGET_SIZE_M {
            c.add(
                "target.size_m",
                t.size_m,
                format!(
                    "at most {MAX_TARGET_SIZE_M} m (a target the camera sees from metres away)"
                ),
            );
        }
        c.positive("target.dot_radius_m", t.dot_radius_m);
        // Neighbouring dot centres are size (four dots) or size/2 (3×3 grid) apart.
        let spacing = match t.pattern {
            PatternKind::FourDots => t.size_m,
            PatternKind::Grid3x3 => t.size_m / 2.0,
            PatternKind::Picture => return self.check_picture(c, base_dir, loaded),
        };
        if t.size_m > 0.0 && t.dot_radius_m > 0.0 && 2.0 * t.dot_radius_m >= spacing {
            c.add(
                "target.dot_radius_m",
                t.dot_radius_m,
                format!("dots would touch: centres are {spacing} m apart"),
            );
        }
        if let Some(tex) = &t.texture {
            let is_png = tex
                .extension()
                .is_some_and(|e| e.eq_ignore_ascii_case("png"));
            if !is_png {
                c.add("target.texture", tex, "must be a .png file");
            } else if let Some(full) = c.file("target.texture", base_dir, tex) {
                let decoded = image::ImageReader::open(&full)
                    .and_then(|r| r.with_guessed_format())
                    .map_err(|e| e.to_string())
                    .and_then(|r| r.into_dimensions().map_err(|e| e.to_string()));
                match decoded {
                    Err(e) => c.add(
                        "target.texture",
                        tex,
                        format!("{} does not decode as an image: {e}", full.display()),
                    ),
                    Ok((w, h)) => check_texture_size(c, tex, (w, h)),
                }
            }
        }
    }

    /// `pattern = "picture"`: `texture` names a PNG or JPEG that decodes, at least
    /// [`crate::pattern::MIN_PICTURE_SIDE`] pixels a side and at most
    /// [`crate::pattern::MAX_PICTURE_PIXELS`] pixels.
    fn check_picture(&self, c: &mut Checker, base_dir: &Path, loaded: &TargetLoad) {
        let Some(tex) = &self.target.texture else {
            c.add(
                "target.texture",
                "none",
                "pattern = \"picture\" needs the picture file (PNG or JPEG)",
            );
            return;
        };
        if c.file("target.texture", base_dir, tex).is_none() {
            return;
        }
        if let Err(e) = loaded {
            c.add("target.texture", tex, error_chain(e));
        }
    }

    fn check_initial(&self, c: &mut Checker, dof: Option<usize>) {
        let i = &self.initial;
        // Eye-to-hand the arm's tool frame is the target: `target_pose` stands for
        // `camera_pose` (the configuration check refuses the wrong one).
        let tool_pose = i.camera_pose.as_ref().or(i.target_pose.as_ref());
        let one_of = "give exactly one of `joints` and `camera_pose` (eye-to-hand: `target_pose`)";
        match (&i.joints, tool_pose) {
            (Some(_), Some(_)) => c.add("initial", "joints and a pose", one_of),
            (None, None) => c.add("initial", "neither", one_of),
            _ => {}
        }
        if let Some(p) = &i.target_pose {
            c.finite_pose("initial.target_pose", p);
        }
        if let Some(p) = &i.camera_pose {
            c.finite_pose("initial.camera_pose", p);
        }
        let arm = self.sim.mode == SimMode::Arm;
        let mut joint_vector = |key: &str, q: &Vec<f64>| {
            if !arm {
                c.add(key, q, "only used with sim.mode = \"arm\"");
                return;
            }
            if q.iter().any(|v| !v.is_finite()) {
                c.add(key, q, "every joint position must be finite");
            }
            if let Some(n) = dof {
                if q.len() != n {
                    c.add(
                        key,
                        q,
                        format!(
                            "has {} entries but the arm has {n} movable joints up to the camera link (<mimic> joints, which follow, not counted)",
                            q.len()
                        ),
                    );
                }
            }
        };
        if let Some(q) = &i.joints {
            joint_vector("initial.joints", q);
        }
        if let Some(q) = &i.ik_seed {
            if tool_pose.is_none() {
                c.add(
                    "initial.ik_seed",
                    q,
                    "only used with `camera_pose` or `target_pose`",
                );
            } else {
                joint_vector("initial.ik_seed", q);
            }
        }
    }

    fn check_reference(&self, c: &mut Checker) {
        let r = &self.reference;
        match (r.kind, &r.camera_pose) {
            (ReferenceKind::Pose, None) => c.add(
                "reference.camera_pose",
                "missing",
                "kind = \"pose\" needs a camera_pose",
            ),
            (ReferenceKind::Initial, Some(p)) => c.add(
                "reference.camera_pose",
                shown(p),
                "only used with kind = \"pose\" (kind is \"initial\")",
            ),
            (ReferenceKind::Pose, Some(p)) => c.finite_pose("reference.camera_pose", p),
            (ReferenceKind::Initial, None) => {}
        }
    }

    fn check_desired(&self, c: &mut Checker) {
        let d = &self.desired;
        if d.smoother_window_frames == 0 {
            c.add(
                "desired.smoother_window_frames",
                0,
                "must be ≥ 1 (1 = no smoothing)",
            );
        }
        let not_circle = "only used with kind = \"circle\"";
        match d.kind {
            DesiredKind::Pose => {
                check_pose_like(c, d);
                c.unused("desired.radius_m", &d.radius_m, not_circle);
                c.unused("desired.frequency_hz", &d.frequency_hz, not_circle);
                c.unused(
                    "desired.yaw_amplitude_rad",
                    &d.yaw_amplitude_rad,
                    not_circle,
                );
                refuse_waypoints(c, d);
            }
            DesiredKind::Circle => {
                check_pose_like(c, d);
                check_circle(c, d, self.camera.rate_hz);
                refuse_waypoints(c, d);
            }
            DesiredKind::Waypoints => check_waypoints(c, d),
        }
    }

    fn check_control(&self, c: &mut Checker) {
        for (key, g) in [
            ("control.k_omega", self.control.k_omega),
            ("control.k_v", self.control.k_v),
        ] {
            if g.diagonal().iter().any(|k| !(k.is_finite() && *k > 0.0)) {
                c.add(key, g, "every gain must be positive and finite");
            }
        }
        if let Some(n) = self.control.prior_normal {
            let norm = n.iter().map(|v| v * v).sum::<f64>().sqrt();
            if !(norm.is_finite() && norm > 1e-9) {
                c.add(
                    "control.prior_normal",
                    n,
                    "must be a finite non-zero vector",
                );
            }
        }
    }

    fn check_estimator(&self, c: &mut Checker) {
        let e = &self.estimator;
        c.positive("estimator.gamma1", e.gamma1);
        c.non_negative("estimator.gamma2", e.gamma2);
        if e.stack_size == 0 {
            c.add(
                "estimator.stack_size",
                0,
                "the history stack needs N ≥ 1 slots",
            );
        }
        match (e.z_hat0, e.z_hat0_ratio) {
            (Some(z), Some(r)) => c.add(
                "estimator.z_hat0",
                z,
                format!("give at most one of `estimator.z_hat0` and `estimator.z_hat0_ratio` (it is {r})"),
            ),
            (Some(z), None) => c.positive("estimator.z_hat0", z),
            (None, Some(r)) => c.positive("estimator.z_hat0_ratio", r),
            (None, None) => {}
        }
        match e.form {
            EstimatorForm::Integral => {
                if e.window_frames == 0 {
                    c.add(
                        "estimator.window_frames",
                        0,
                        "the integral form needs a window ≥ 1 frame",
                    );
                }
            }
            EstimatorForm::SavitzkyGolay => {
                if e.window_frames < 5 || e.window_frames.is_multiple_of(2) {
                    c.add(
                        "estimator.window_frames",
                        e.window_frames,
                        "a centred Savitzky–Golay window must be odd and ≥ 5",
                    );
                }
            }
        }
        c.positive("estimator.excitation_threshold", e.excitation_threshold);
    }

    fn check_sim(&self, c: &mut Checker) {
        let s = &self.sim;
        c.positive("sim.physics_rate_hz", s.physics_rate_hz);
        c.positive("sim.duration_s", s.duration_s);
        let cam = self.camera.rate_hz;
        if s.physics_rate_hz.is_finite() && s.physics_rate_hz > 0.0 && cam.is_finite() && cam > 0.0
        {
            let ratio = s.physics_rate_hz / cam;
            if ratio < 1.0 - 1e-9 || (ratio - ratio.round()).abs() > 1e-9 * ratio.max(1.0) {
                c.add(
                    "sim.physics_rate_hz",
                    s.physics_rate_hz,
                    format!(
                        "must be an integer multiple of camera.rate_hz = {cam} (ratio is {ratio:.4}; e.g. {})",
                        (ratio.round().max(1.0) * cam)
                    ),
                );
            }
        }
    }

    fn check_output(&self, c: &mut Checker) {
        let o = &self.output;
        if o.animation_every == 0 {
            c.add(
                "output.animation_every",
                o.animation_every,
                "must be at least 1 (one animation image per that many camera frames)",
            );
        }
        if o.animation_max_kib < MIN_ANIMATION_KIB {
            c.add(
                "output.animation_max_kib",
                o.animation_max_kib,
                format!("must be at least {MIN_ANIMATION_KIB} (KiB)"),
            );
        }
        let Some(v) = &o.outside_view else {
            return;
        };
        if !v.eye.iter().chain(&v.look_at).all(|x| x.is_finite()) {
            c.add("output.outside_view", v, "eye and look_at must be finite");
            return;
        }
        let d: Vec<f64> = v.look_at.iter().zip(&v.eye).map(|(a, b)| a - b).collect();
        let len = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        if len < 1e-6 {
            c.add(
                "output.outside_view",
                v,
                "eye and look_at are the same point",
            );
        } else if (d[0] * d[0] + d[1] * d[1]).sqrt() < 1e-3 * len {
            c.add(
                "output.outside_view",
                v,
                "look_at is straight above or below eye: world z cannot be up in the picture",
            );
        }
    }

    fn check_stop(&self, c: &mut Checker) {
        let s = &self.stop;
        c.positive("stop.translation_tol_mm", s.translation_tol_mm);
        c.positive("stop.rotation_tol_deg", s.rotation_tol_deg);
        if let Some(d) = s.depth_tol {
            c.positive("stop.depth_tol", d);
        }
        c.non_negative("stop.hold_s", s.hold_s);
        if !(s.max_error_growth.is_finite() && s.max_error_growth > 1.0) {
            c.add(
                "stop.max_error_growth",
                s.max_error_growth,
                "must be finite and > 1",
            );
        }
        c.positive("stop.max_translation_error_mm", s.max_translation_error_mm);
        if !(s.max_rotation_error_deg > 0.0 && s.max_rotation_error_deg <= 180.0) {
            c.add(
                "stop.max_rotation_error_deg",
                s.max_rotation_error_deg,
                "must be in (0, 180]",
            );
        }
    }

    /// Every dot must be in front of the camera, on the printed side of the target, and
    /// inside the image, for every camera pose known before the run.
    fn check_visibility(&self, c: &mut Checker, target: &Target) {
        let a = self.camera.intrinsics();
        let check = |c: &mut Checker, key: &str, what: String, cam: &Isometry3<f64>| {
            if let Err(why) = target.check_in_view(&a, cam) {
                c.add(key, what, why.to_string());
            }
        };
        let mut poses: Vec<(&str, Isometry3<f64>)> = Vec::new();
        if let Some(p) = &self.initial.camera_pose {
            check(c, "initial.camera_pose", shown(p), &p.to_isometry());
            poses.push(("initial.camera_pose", p.to_isometry()));
        }
        if let (ReferenceKind::Pose, Some(p)) = (self.reference.kind, &self.reference.camera_pose) {
            check(c, "reference.camera_pose", shown(p), &p.to_isometry());
            poses.push(("reference.camera_pose", p.to_isometry()));
        }
        if let Some(m) = self.desired_motion() {
            let n = if m.is_tracking() { 200 } else { 1 };
            for k in 0..n {
                let t = self.sim.duration_s * k as f64 / n as f64;
                let before = c.problems.len();
                check(c, "desired", format!("pose at t = {t:.2} s"), &m.pose_at(t));
                if c.problems.len() > before {
                    break;
                }
                poses.push(("desired", m.pose_at(t)));
            }
        }
        if c.problems.is_empty() {
            self.check_dot_size_and_standoff(c, &poses);
        }
    }
}

/// `robot.home`, `robot.joint_overrides` and `robot.fixed_joints` against the URDF: known
/// movable joints, finite values, positive rates, joints held only off the camera chain
/// (`chain_end` is the link the camera chain ends at).
fn check_robot_joints(
    c: &mut Checker,
    robot: &RobotConfig,
    model: &urdf_rs::Robot,
    chain: &[usize],
    dof: Option<usize>,
) {
    let movable = |name: &str| movable_joint(model, name);
    if let Some(h) = &robot.home {
        if !h.iter().all(|x| x.is_finite()) {
            c.add("robot.home", h, "every joint position must be finite");
        }
        if let Some(n) = dof.filter(|&n| n != h.len()) {
            c.add(
                "robot.home",
                h,
                format!(
                    "has {} entries but the camera chain has {n} movable joints (<mimic> joints, which follow, not counted)",
                    h.len()
                ),
            );
        }
    }
    for (name, o) in &robot.joint_overrides {
        let key = format!("robot.joint_overrides.{name}");
        if movable(name).is_none() {
            c.add(
                &key,
                name,
                format!(
                    "no movable joint of that name (joints: {})",
                    movable_names(model)
                ),
            );
            continue;
        }
        let vals = [o.lower, o.upper, o.velocity, o.effort];
        if !vals.iter().flatten().all(|x| x.is_finite()) {
            c.add(&key, o, "every value must be finite");
        }
        if let (Some(l), Some(u)) = (o.lower, o.upper) {
            if l >= u {
                c.add(&key, o, "lower must be below upper");
            }
        }
        for (field, v) in [("velocity", o.velocity), ("effort", o.effort)] {
            if v.is_some_and(|v| v <= 0.0) {
                c.add(format!("{key}.{field}"), v, "must be positive");
            }
        }
    }
    check_fixed_joints(c, robot, model, chain);
}

/// `robot.fixed_joints`: known movable joints off the camera chain, not mimic joints,
/// finite values.
fn check_fixed_joints(
    c: &mut Checker,
    robot: &RobotConfig,
    model: &urdf_rs::Robot,
    chain: &[usize],
) {
    let movable = |name: &str| movable_joint(model, name);
    for (name, &v) in &robot.fixed_joints {
        let key = format!("robot.fixed_joints.{name}");
        let Some(j) = movable(name) else {
            c.add(
                &key,
                v,
                format!(
                    "no movable joint of that name (joints: {})",
                    movable_names(model)
                ),
            );
            continue;
        };
        if chain.iter().any(|&ji| model.joints[ji].name == j.name) {
            c.add(
                &key,
                v,
                "is a joint of the camera chain (the controller moves it)",
            );
        } else if let Some(m) = &j.mimic {
            c.add(
                &key,
                v,
                format!("is a <mimic> joint: it follows `{}`, set that one", m.joint),
            );
        } else if !v.is_finite() {
            c.add(&key, v, "must be finite");
        }
    }
}

/// The movable joints of the URDF, for messages.
fn movable_names(model: &urdf_rs::Robot) -> String {
    model
        .joints
        .iter()
        .filter(|j| is_movable(&j.joint_type))
        .map(|j| j.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// `[desired]` placed like a pose: at most one of `camera_pose` and `standoff_m`, each
/// valid.
fn check_pose_like(c: &mut Checker, d: &DesiredConfig) {
    if let (Some(p), Some(s)) = (&d.camera_pose, d.standoff_m) {
        c.add(
            "desired",
            (p, s),
            "give at most one of `camera_pose` and `standoff_m`",
        );
    }
    if let Some(p) = &d.camera_pose {
        c.finite_pose("desired.camera_pose", p);
    }
    if let Some(s) = d.standoff_m {
        c.positive("desired.standoff_m", s);
    }
}

/// `kind = "circle"`: a positive radius and frequency, a yaw amplitude below π; the camera
/// (at `rate_hz`) sees at least [`MIN_FRAMES_PER_TURN`] frames a turn.
fn check_circle(c: &mut Checker, d: &DesiredConfig, rate_hz: f64) {
    match d.radius_m {
        Some(r) => c.positive("desired.radius_m", r),
        None => c.add("desired.radius_m", "missing", "kind = \"circle\" needs it"),
    }
    match d.frequency_hz {
        Some(f) if f * MIN_FRAMES_PER_TURN > rate_hz => c.add(
            "desired.frequency_hz",
            f,
            format!(
                "the camera (camera.rate_hz = {rate_hz}) would see fewer than {MIN_FRAMES_PER_TURN} frames a turn: at most {} Hz",
                rate_hz / MIN_FRAMES_PER_TURN
            ),
        ),
        Some(f) => c.positive("desired.frequency_hz", f),
        None => c.add(
            "desired.frequency_hz",
            "missing",
            "kind = \"circle\" needs it",
        ),
    }
    if let Some(a) = d.yaw_amplitude_rad {
        if !(a.is_finite() && a.abs() < std::f64::consts::PI) {
            c.add(
                "desired.yaw_amplitude_rad",
                a,
                "must be finite with |A| < π",
            );
        }
    }
}

/// Waypoints are refused unless `kind = "waypoints"`.
fn refuse_waypoints(c: &mut Checker, d: &DesiredConfig) {
    if !d.waypoints.is_empty() {
        c.add(
            "desired.waypoints",
            d.waypoints.len(),
            "only used with kind = \"waypoints\"",
        );
    }
}

/// `kind = "waypoints"`: no pose or circle keys, at least one waypoint, times finite,
/// non-negative and increasing, poses finite.
fn check_waypoints(c: &mut Checker, d: &DesiredConfig) {
    let why = "not used with kind = \"waypoints\"";
    c.unused("desired.camera_pose", &d.camera_pose, why);
    c.unused("desired.target_pose", &d.target_pose, why);
    c.unused("desired.standoff_m", &d.standoff_m, why);
    c.unused("desired.radius_m", &d.radius_m, why);
    c.unused("desired.frequency_hz", &d.frequency_hz, why);
    c.unused("desired.yaw_amplitude_rad", &d.yaw_amplitude_rad, why);
    if d.waypoints.is_empty() {
        c.add(
            "desired.waypoints",
            "[]",
            "kind = \"waypoints\" needs at least one",
        );
    }
    let mut prev = f64::NEG_INFINITY;
    for (i, w) in d.waypoints.iter().enumerate() {
        let key = format!("desired.waypoints[{i}]");
        if !(w.t.is_finite() && w.t >= 0.0) {
            c.add(format!("{key}.t"), w.t, "must be finite and ≥ 0");
        } else if w.t <= prev {
            c.add(
                format!("{key}.t"),
                w.t,
                format!("must be later than the previous waypoint ({prev} s)"),
            );
        }
        if w.t.is_finite() {
            prev = w.t;
        }
        c.finite_pose(&key, &PoseConfig::new(w.xyz, w.rpy));
    }
}

/// The camera chain ending at `link` (written at `key`), with a problem for an unknown
/// link, a loop, or a `<mimic>` joint of the chain that cannot follow a joint of the chain
/// (which the arm refuses alike: both walk [`camera_chain`]).
fn check_camera_chain(
    c: &mut Checker,
    model: &urdf_rs::Robot,
    key: &str,
    link: &str,
) -> Option<CameraChain> {
    match camera_chain(model, link) {
        Ok(chain) if chain.joints.is_empty() => {
            c.add(
                key,
                link,
                "no movable joint lies between the URDF's root link and this link: the arm \
                 cannot move it (name a link the arm carries, e.g. its tool flange)",
            );
            None
        }
        Ok(chain) => Some(chain),
        Err(reason) => {
            c.add(key, link, reason.to_string());
            None
        }
    }
}

/// The movable joint of the URDF named `name`.
fn movable_joint<'a>(model: &'a urdf_rs::Robot, name: &str) -> Option<&'a urdf_rs::Joint> {
    model
        .joints
        .iter()
        .find(|j| j.name == name && is_movable(&j.joint_type))
}

impl Scenario {
    /// Bounds on time, rates, memory, image size and noise ([`super::limits`]), checked
    /// before anything is allocated.
    fn check_budget(&self, c: &mut Checker, dof: Option<usize>) {
        let sim = &self.sim;
        if sim.duration_s > MAX_DURATION_S {
            c.add(
                "sim.duration_s",
                sim.duration_s,
                format!("must be at most {MAX_DURATION_S} s (one day)"),
            );
        }
        if sim.physics_rate_hz > MAX_PHYSICS_RATE_HZ {
            c.add(
                "sim.physics_rate_hz",
                sim.physics_rate_hz,
                format!("must be at most {MAX_PHYSICS_RATE_HZ} Hz"),
            );
        }
        let steps = sim.duration_s * sim.physics_rate_hz;
        if sim.mode == SimMode::Arm && steps > MAX_PHYSICS_STEPS {
            c.add(
                "sim.duration_s",
                sim.duration_s,
                format!(
                    "{steps:.3e} physics steps at {} Hz: at most {MAX_PHYSICS_STEPS:.0e} per run",
                    sim.physics_rate_hz
                ),
            );
        }
        let cam = &self.camera;
        let side = max_image_side();
        for (key, v) in [("camera.width", cam.width), ("camera.height", cam.height)] {
            if v > side {
                c.add(
                    key,
                    v,
                    format!("the renderer draws images up to {side} pixels a side"),
                );
            }
        }
        let smaller = cam.width.min(cam.height) as f64;
        if cam.pixel_noise_px > MAX_PIXEL_NOISE_FRACTION * smaller {
            c.add(
                "camera.pixel_noise_px",
                cam.pixel_noise_px,
                format!(
                    "must be at most {} px ({MAX_PIXEL_NOISE_FRACTION} × the image's smaller side)",
                    MAX_PIXEL_NOISE_FRACTION * smaller
                ),
            );
        }
        self.check_memory(c, dof.unwrap_or(0));
        self.check_setup_images(c);
    }

    /// The images the set-up measures before the first frame (reference captures, and
    /// every desired image times its captures) must stay within [`MAX_SETUP_IMAGES`]; the
    /// key named is the capture count that multiplies them.
    fn check_setup_images(&self, c: &mut Checker) {
        let frames = (self.sim.duration_s * self.camera.rate_hz).ceil() + 1.0;
        let tracking = self.desired_motion().is_some_and(|m| m.is_tracking());
        let desired_images = if tracking { frames } else { 1.0 };
        let reference = self.reference.capture_frames as f64;
        let desired = desired_images * self.desired.capture_frames as f64;
        if reference + desired <= MAX_SETUP_IMAGES {
            return;
        }
        let (key, value) = if desired >= reference {
            ("desired.capture_frames", self.desired.capture_frames)
        } else {
            ("reference.capture_frames", self.reference.capture_frames)
        };
        c.add(
            key,
            value,
            format!(
                "the set-up would measure {:.0} images ({desired_images:.0} desired image(s) × {} captures, plus {reference:.0} reference captures), more than {MAX_SETUP_IMAGES:.0}",
                reference + desired,
                self.desired.capture_frames
            ),
        );
    }

    /// The memory a run plans for must stay within [`MAX_MEMORY_BYTES`].
    fn check_memory(&self, c: &mut Checker, dof: usize) {
        let frames = (self.sim.duration_s * self.camera.rate_hz).ceil() + 1.0;
        let n = self.target.dot_centres().len();
        let tracking = self.desired_motion().is_some_and(|m| m.is_tracking());
        let parts = [
            (
                "sim.duration_s",
                frames * limits::bytes_per_frame(dof, n),
                self.sim.duration_s,
            ),
            (
                "estimator.stack_size",
                self.estimator.stack_size as f64 * BYTES_PER_STACK_SLOT,
                self.estimator.stack_size as f64,
            ),
            (
                "camera.width",
                limits::image_bytes(self.camera.width, self.camera.height),
                self.camera.width as f64,
            ),
            (
                "desired.kind",
                if tracking {
                    frames * limits::bytes_per_desired_frame(n)
                } else {
                    0.0
                },
                frames,
            ),
            (
                "camera.latency_frames",
                self.camera.latency_frames as f64 * limits::bytes_per_queued_image(n),
                self.camera.latency_frames as f64,
            ),
        ];
        let total: f64 = parts.iter().map(|p| p.1).sum();
        if total > MAX_MEMORY_BYTES {
            let (key, bytes, value) =
                parts
                    .iter()
                    .copied()
                    .fold(("", 0.0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
            c.add(
                key,
                value,
                format!(
                    "the run would need about {:.1} GiB ({:.1} GiB for this setting), more than the {:.0} GiB limit",
                    total / GIB,
                    bytes / GIB,
                    MAX_MEMORY_BYTES / GIB
                ),
            );
        }
    }

    /// Windows and delays measured in frames must fit in the run: the estimator's window,
    /// the desired-trajectory smoother's window (tracking runs, which use it), and the
    /// camera's latency (a latency of the whole run would keep every image from the
    /// controller).
    fn check_windows(&self, c: &mut Checker) {
        let frames = (self.sim.duration_s * self.camera.rate_hz).round();
        let window_fits = |c: &mut Checker, key: &str, w: u32, run_frames: f64| {
            if w as f64 > run_frames {
                c.add(
                    key,
                    w,
                    format!(
                        "the window is longer than the run ({run_frames} frames): lengthen sim.duration_s or shorten {key}"
                    ),
                );
            }
        };
        window_fits(
            c,
            "estimator.window_frames",
            self.estimator.window_frames,
            frames,
        );
        if self.desired_motion().is_some_and(|m| m.is_tracking()) {
            window_fits(
                c,
                "desired.smoother_window_frames",
                self.desired.smoother_window_frames,
                frames + 1.0,
            );
        }
        let latency = self.camera.latency_frames;
        if latency as f64 >= frames.max(1.0) {
            c.add(
                "camera.latency_frames",
                latency,
                format!(
                    "a latency as long as the run ({frames} frames) or longer: no image would reach the controller; shorten it or lengthen sim.duration_s"
                ),
            );
        }
    }

    /// Dot size in pixels over the poses known before the run, and a start already past
    /// the divergence limit.
    fn check_dot_size_and_standoff(&self, c: &mut Checker, poses: &[(&str, Isometry3<f64>)]) {
        let a = self.camera.intrinsics();
        let f = a.fx.min(a.fy);
        let target = self.target.pose.to_isometry();
        let r = self.target.dot_radius_m;
        let smaller = a.width.min(a.height) as f64;
        for (key, cam) in poses {
            for d in self.target.dot_centres() {
                let p = target * Point3::new(d[0], d[1], d[2]);
                let px = limits::dot_radius_px(f, r, cam, &p);
                if px < MIN_DOT_RADIUS_PX {
                    c.add(
                        *key,
                        format!("dot radius {px:.2} px"),
                        format!(
                            "dots are too small to detect from this pose (radius {px:.2} px < {MIN_DOT_RADIUS_PX} px): move closer, enlarge target.dot_radius_m or the focal length"
                        ),
                    );
                    return;
                }
                if px.is_finite() && px > MAX_DOT_RADIUS_FRACTION * smaller {
                    c.add(
                        *key,
                        format!("dot radius {px:.0} px"),
                        format!(
                            "dots are too large for the detector from this pose (radius {px:.0} px > {} px)",
                            MAX_DOT_RADIUS_FRACTION * smaller
                        ),
                    );
                    return;
                }
            }
        }
        let initial = self.initial.camera_pose.map(|p| p.to_isometry());
        let desired = self.desired_motion().map(|m| m.pose_at(0.0));
        if let (Some(i), Some(d)) = (initial, desired) {
            let dist_mm = (i.translation.vector - d.translation.vector).norm() * 1e3;
            if dist_mm > self.stop.max_translation_error_mm {
                c.add(
                    "desired",
                    format!("{dist_mm:.0} mm from the start"),
                    format!(
                        "the desired pose is farther from the start than stop.max_translation_error_mm = {} mm: the run would stop as diverged at once",
                        self.stop.max_translation_error_mm
                    ),
                );
            }
        }
    }
}

const GIB: f64 = 1024.0 * 1024.0 * 1024.0;

impl Scenario {
    /// The imperfect-camera settings: lens, image degradation, dropout, captures and the
    /// `[calibration]` section.
    fn check_imperfections(&self, c: &mut Checker) {
        let cam = &self.camera;
        let unit = |c: &mut Checker, key: &str, v: f64, hi: f64, open: bool| {
            let ok = v.is_finite() && v >= 0.0 && if open { v < hi } else { v <= hi };
            if !ok {
                let bracket = if open { ")" } else { "]" };
                c.add(key, v, format!("must be in [0, {hi}{bracket}"));
            }
        };
        unit(c, "camera.image_noise", cam.image_noise, 1.0, false);
        unit(c, "camera.blur_px", cam.blur_px, 20.0, false);
        unit(
            c,
            "camera.dropout_probability",
            cam.dropout_probability,
            1.0,
            true,
        );
        for (key, n) in [
            ("reference.capture_frames", self.reference.capture_frames),
            ("desired.capture_frames", self.desired.capture_frames),
        ] {
            if !(1..=10_000).contains(&n) {
                c.add(key, n, "must be in 1 ..= 10000");
            }
        }
        let a = cam.intrinsics();
        self.check_lens(c, "camera.distortion", &cam.distortion, &a);
        let cal = &self.calibration;
        for (key, v) in [("calibration.fx", cal.fx), ("calibration.fy", cal.fy)] {
            if let Some(v) = v {
                c.positive(key, v);
            }
        }
        for (key, v) in [
            ("calibration.u0", cal.u0),
            ("calibration.v0", cal.v0),
            ("calibration.skew", cal.skew),
        ] {
            if v.is_some_and(|v| !v.is_finite()) {
                c.add(key, v, "must be finite");
            }
        }
        if let Some(d) = &cal.distortion {
            self.check_lens(c, "calibration.distortion", d, &a);
        }
        if let Some(m) = &cal.camera_mount_error {
            c.calibration_error("calibration.camera_mount_error", m);
            if self.sim.mode == SimMode::FreeFlying {
                c.add(
                    "calibration.camera_mount_error",
                    m,
                    "only used with sim.mode = \"arm\" (the free-flying camera has no mount)",
                );
            }
        }
    }

    /// Finite coefficients, invertible over the whole image (the corners undistort).
    fn check_lens(
        &self,
        c: &mut Checker,
        key: &str,
        d: &crate::camera::Distortion,
        a: &crate::camera::Intrinsics,
    ) {
        if !d.is_finite() {
            c.add(
                key,
                <[f64; 4]>::from(*d),
                "every coefficient must be finite",
            );
            return;
        }
        if let Some(p) = a.lens_fold(d) {
            c.add(
                key,
                <[f64; 4]>::from(*d),
                format!(
                    "the coefficients fold the image at pixel ({:.1}, {:.1}): the model is not one to one there, so no image point could be undistorted",
                    p.x, p.y
                ),
            );
        }
    }
}

/// The dots' texture goes to the renderer as it is: each side at most the renderer's
/// texture limit, and at most [`crate::pattern::MAX_PICTURE_PIXELS`] pixels.
fn check_texture_size(c: &mut Checker, tex: &Path, (w, h): (u32, u32)) {
    let side = max_image_side();
    let pixels = crate::pattern::MAX_PICTURE_PIXELS;
    if w.max(h) > side {
        c.add(
            "target.texture",
            tex,
            format!("the image is {w} × {h} px: the renderer takes textures up to {side} px a side; scale it down"),
        );
    } else if w as u64 * h as u64 > pixels {
        c.add(
            "target.texture",
            tex,
            format!("the image is {w} × {h} px: more than {pixels} pixels; scale it down"),
        );
    }
}

impl Scenario {
    /// The keys of the configuration `sim.configuration` names, and none of the other's:
    /// eye-to-hand needs the arm, `camera.pose`, `target.mount`, a desired target pose
    /// (or waypoints), F* at the start; eye-in-hand refuses those keys.
    fn check_configuration(&self, c: &mut Checker) {
        match self.sim.configuration {
            ArmConfiguration::EyeInHand => {
                let why = "only used with sim.configuration = \"eye-to-hand\"";
                c.unused("camera.pose", &self.camera.pose, why);
                c.unused("target.mount", &self.target.mount, why);
                c.unused("initial.target_pose", &self.initial.target_pose, why);
                c.unused("desired.target_pose", &self.desired.target_pose, why);
                c.unused(
                    "calibration.camera_pose_error",
                    &self.calibration.camera_pose_error,
                    why,
                );
            }
            ArmConfiguration::EyeToHand => self.check_eye_to_hand_keys(c),
        }
    }

    fn check_eye_to_hand_keys(&self, c: &mut Checker) {
        let why = "not used with sim.configuration = \"eye-to-hand\" (the camera is fixed at camera.pose, the arm carries the target)";
        if self.sim.mode != SimMode::Arm {
            c.add(
                "sim.configuration",
                "eye-to-hand",
                "needs sim.mode = \"arm\" (the arm carries the target)",
            );
        }
        match &self.camera.pose {
            Some(p) => c.finite_pose("camera.pose", p),
            None => c.add(
                "camera.pose",
                "missing",
                "eye-to-hand needs the fixed camera's pose",
            ),
        }
        match &self.target.mount {
            Some(m) => c.finite_pose("target.mount", &PoseConfig::new(m.xyz, m.rpy)),
            None => c.add(
                "target.mount",
                "missing",
                "eye-to-hand needs the link carrying the target: { parent = \"LINK\", xyz, rpy }",
            ),
        }
        if let Some(r) = &self.robot {
            c.unused("robot.camera_mount", &r.camera_mount, why);
        }
        c.unused("initial.camera_pose", &self.initial.camera_pose, why);
        c.unused("desired.camera_pose", &self.desired.camera_pose, why);
        c.unused("desired.standoff_m", &self.desired.standoff_m, why);
        c.unused(
            "calibration.camera_mount_error",
            &self.calibration.camera_mount_error,
            why,
        );
        if let Some(p) = &self.calibration.camera_pose_error {
            c.calibration_error("calibration.camera_pose_error", p);
        }
        if self.reference.kind == ReferenceKind::Pose {
            c.add(
                "reference.kind",
                "pose",
                "eye-to-hand F* is the camera's view of the target at t = 0 (kind = \"initial\")",
            );
        }
        let needs_pose = matches!(self.desired.kind, DesiredKind::Pose | DesiredKind::Circle);
        if needs_pose && self.desired.target_pose.is_none() {
            c.add(
                "desired.target_pose",
                "missing",
                "eye-to-hand kind = \"pose\" and \"circle\" need the desired target pose",
            );
        }
        if let Some(p) = &self.desired.target_pose {
            c.finite_pose("desired.target_pose", p);
        }
    }

    /// Eye-to-hand: the fixed camera sees every dot, in front and inside the image, with
    /// the target at `initial.target_pose` (when given) and at the desired target poses
    /// sampled over the run. (The start given by joints is checked by `check`.)
    fn check_fixed_camera_view(&self, c: &mut Checker, target: &Target) {
        let Some(camera) = self.camera.pose.map(|p| p.to_isometry()) else {
            return;
        };
        let a = self.camera.intrinsics();
        let mut target = target.clone();
        let mut check = |c: &mut Checker, key: &str, what: String, pose: Isometry3<f64>| {
            target.pose = pose;
            let failed = target.check_in_view(&a, &camera);
            if let Err(why) = &failed {
                c.add(key, what, format!("the fixed camera: {why}"));
            }
            failed.is_ok()
        };
        if let Some(p) = &self.initial.target_pose {
            check(c, "initial.target_pose", shown(p), p.to_isometry());
        }
        if let Some(m) = self.desired_motion() {
            let n = if m.is_tracking() { 200 } else { 1 };
            for k in 0..n {
                let t = self.sim.duration_s * k as f64 / n as f64;
                let what = format!("target pose at t = {t:.2} s");
                if !check(c, "desired", what, m.pose_at(t)) {
                    break;
                }
            }
        }
    }
}
