//! The sections of a scenario file, one struct per `[table]`.
//!
//! World frame: z up, the robot base at the origin unless `[robot] base` says otherwise.
//! Poses are `{ xyz = [m, m, m], rpy = [rad, rad, rad] }` with the URDF convention
//! R = R_z(yaw) · R_y(pitch) · R_x(roll) (fixed axes x, y, z). Camera poses are poses of the
//! camera's optical frame (z forward, x right, y down; see `docs/conventions.md`).

use crate::camera::{Distortion, Intrinsics};
use crate::control::{DepthSource, IbvsInteraction, LawConfig, LawKind};
use crate::na::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// A rigid pose: translation in metres and roll-pitch-yaw in radians (URDF convention).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseConfig {
    /// Translation [x, y, z] in metres.
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Rotation [roll, pitch, yaw] in radians: R = R_z(yaw) R_y(pitch) R_x(roll).
    #[serde(default)]
    pub rpy: [f64; 3],
}

impl PoseConfig {
    /// A pose from its translation and roll-pitch-yaw angles.
    pub fn new(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        Self { xyz, rpy }
    }

    /// The pose as an isometry (maps points of the posed frame into the parent frame).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let [x, y, z] = self.xyz;
        let [r, p, yaw] = self.rpy;
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_euler_angles(r, p, yaw),
        )
    }

    /// True when every number is finite.
    pub fn is_finite(&self) -> bool {
        self.xyz
            .iter()
            .chain(self.rpy.iter())
            .all(|v| v.is_finite())
    }
}

/// A gain: one number for all three axes, or one per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(
    untagged,
    expecting = "a positive number or an array of 3 positive numbers"
)]
pub enum Gain {
    /// The same gain on every axis.
    Scalar(f64),
    /// One gain per axis (x, y, z of the error vector).
    PerAxis([f64; 3]),
}

impl Gain {
    /// The diagonal of the gain matrix.
    pub fn diagonal(&self) -> [f64; 3] {
        match *self {
            Gain::Scalar(k) => [k; 3],
            Gain::PerAxis(k) => k,
        }
    }

    /// The diagonal as a vector.
    pub fn as_vector(&self) -> Vector3<f64> {
        Vector3::from(self.diagonal())
    }
}

impl Default for Gain {
    fn default() -> Self {
        Gain::Scalar(1.0)
    }
}

/// `[robot]`: the arm carrying the camera.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    /// URDF file, relative to the scenario file's directory (or absolute).
    pub urdf: PathBuf,
    /// Name of the URDF link whose frame is the camera's optical frame (z forward, x right,
    /// y down).
    #[serde(default = "default_camera_link")]
    pub camera_link: String,
    /// Pose of the robot's root link in the world.
    #[serde(default)]
    pub base: PoseConfig,
    /// Directories searched for `package://NAME/...` mesh URIs (a `package://NAME/rest`
    /// resolves to `ROOT/NAME/rest`); relative to the scenario file's directory.
    #[serde(default)]
    pub package_roots: Vec<PathBuf>,
    /// The camera's optical frame at an offset from a link, without editing the URDF
    /// (`camera_link` is then unused). Default: none (the optical frame is `camera_link`).
    #[serde(default)]
    pub camera_mount: Option<CameraMount>,
    /// Preferred joint posture (one angle per controlled joint of the camera chain, the
    /// `<mimic>` joints, which follow their leader, not counted): inverse
    /// kinematics picks, among its solutions, the one closest to it that keeps away from
    /// the limits. Default: none (the solution farthest from the limits).
    #[serde(default)]
    pub home: Option<Vec<f64>>,
    /// Per joint (URDF name): limits replacing the URDF's `<limit>` and soft limits.
    /// Default: none.
    #[serde(default)]
    pub joint_overrides: BTreeMap<String, LimitOverride>,
    /// Per joint off the camera chain (URDF name): the position it is held at, e.g. a
    /// gripper opening; `<mimic>` joints follow. Default: none (0 clamped into the limits).
    #[serde(default)]
    pub fixed_joints: BTreeMap<String, f64>,
}

/// `[robot.camera_mount]` (and `target.mount`): the library's own type, one definition of
/// its keys and defaults.
pub use crate::robot::CameraMount;
/// `robot.joint_overrides.NAME`: limits of one joint, the library's own type.
pub use crate::robot::LimitOverride;

/// The default of `robot.camera_link`.
pub(crate) fn default_camera_link() -> String {
    "camera_optical_frame".to_string()
}

/// `[camera]`: intrinsics, image size, frame rate and image imperfections.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraConfig {
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u coordinate, pixels (pixel (0,0) is the centre of the top-left pixel).
    pub u0: f64,
    /// Principal point v coordinate, pixels.
    pub v0: f64,
    /// Skew of the intrinsic matrix (0 for square pixels).
    pub skew: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Frame rate in Hz: the controller runs once per frame.
    pub rate_hz: f64,
    /// Frames of delay between exposure and the controller seeing the image.
    pub latency_frames: u32,
    /// Standard deviation of Gaussian noise added to detected feature pixels, pixels.
    pub pixel_noise_px: f64,
    /// Multisample anti-aliasing sample count of the renderer: 1 (default: the dots are
    /// drawn with their exact pixel coverage, the most accurate and fastest path) or 4
    /// (MSAA over the textured plane; the counts every wgpu adapter supports).
    pub samples: u32,
    /// Brown–Conrady lens distortion `[k1, k2, p1, p2]` of the true camera (all 0: none).
    pub distortion: Distortion,
    /// Gaussian intensity noise added to every rendered image, σ as a fraction of full
    /// scale (0.02 = 2 %); 0 for none.
    pub image_noise: f64,
    /// Gaussian point-spread of the lens, σ in pixels, applied to every rendered image;
    /// 0 for none.
    pub blur_px: f64,
    /// Probability that a frame delivers no image (a dropped frame); the loop then follows
    /// `stop.on_dropped_frame` (by default it keeps the last command for that frame).
    pub dropout_probability: f64,
    /// World pose of the fixed camera's optical frame with `sim.configuration =
    /// "eye-to-hand"` (required there, refused eye-in-hand, where the arm carries it).
    /// Default: none.
    pub pose: Option<PoseConfig>,
}

impl Default for CameraConfig {
    fn default() -> Self {
        let a = Intrinsics::centered(800.0, 640, 480);
        Self {
            fx: a.fx,
            fy: a.fy,
            u0: a.u0,
            v0: a.v0,
            skew: 0.0,
            width: a.width,
            height: a.height,
            rate_hz: 30.0,
            latency_frames: 0,
            pixel_noise_px: 0.0,
            samples: 1,
            distortion: Distortion::default(),
            image_noise: 0.0,
            blur_px: 0.0,
            dropout_probability: 0.0,
            pose: None,
        }
    }
}

impl CameraConfig {
    /// The intrinsics (the paper's A) and image size.
    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics {
            fx: self.fx,
            fy: self.fy,
            u0: self.u0,
            v0: self.v0,
            skew: self.skew,
            width: self.width,
            height: self.height,
        }
    }

    /// Frame period in seconds (1 / rate_hz).
    pub fn frame_period_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
}

/// The printed pattern on the target plane (`target.pattern`): the library's own type.
pub use crate::pattern::PatternKind;

/// `[target]`: the planar object the camera looks at.
///
/// The pattern lies in the x–y plane of the target frame, centred on its origin; its printed
/// face looks along the target frame's +z (the plane normal, towards the camera).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetConfig {
    /// Pose of the target frame in the world.
    pub pose: PoseConfig,
    /// Side of the square spanned by the dot centres, metres; for a picture, its width.
    pub size_m: f64,
    /// Radius of each dot, metres.
    pub dot_radius_m: f64,
    /// Dot layout: "four-dots" or "grid3x3"; or "picture" (no dots: `texture` printed on
    /// the plane).
    pub pattern: PatternKind,
    /// Optional PNG drawn on the plane behind the dots, relative to the scenario file; with
    /// `pattern = "picture"`, the picture itself (PNG or JPEG, required).
    pub texture: Option<PathBuf>,
    /// With `sim.configuration = "eye-to-hand"`: the target frame rigidly on the link
    /// `parent` at `xyz`, `rpy` (URDF origin convention), so it moves with the arm; `pose`
    /// is then unused. Required there, refused eye-in-hand. Default: none.
    pub mount: Option<CameraMount>,
}

impl Default for TargetConfig {
    fn default() -> Self {
        Self {
            pose: default_target_pose(),
            size_m: 0.1,
            dot_radius_m: 0.01,
            pattern: PatternKind::FourDots,
            texture: None,
            mount: None,
        }
    }
}

/// The reference target placement: a vertical plane 0.9 m in front of the base (+x), centre
/// 0.4 m high, printed face towards the arm (target z = −x world), target x = −y world,
/// target y = up. A camera 0.5 m from it sits 0.4 m in front of the base, mid-reach.
pub fn default_target_pose() -> PoseConfig {
    PoseConfig::new(
        [0.9, 0.0, 0.4],
        [
            std::f64::consts::FRAC_PI_2,
            0.0,
            -std::f64::consts::FRAC_PI_2,
        ],
    )
}

impl TargetConfig {
    /// The world target this section describes (the renderer's and the detector's model;
    /// a relative texture path is resolved against `base_dir`). A picture is read here
    /// ([`crate::pattern::Picture::load`]); when it cannot be, the target has no picture and
    /// [`crate::pattern::Target::validate`] refuses it (scenario validation has already named
    /// the file and the reason: [`TargetConfig::load_target`] gives them).
    pub fn to_target(&self, base_dir: &std::path::Path) -> crate::pattern::Target {
        self.load_target(base_dir)
            .unwrap_or_else(|_| self.target_without_picture(base_dir))
    }

    /// [`TargetConfig::to_target`], with the picture's load error when it cannot be read.
    pub fn load_target(
        &self,
        base_dir: &std::path::Path,
    ) -> Result<crate::pattern::Target, crate::pattern::TargetError> {
        let mut target = self.target_without_picture(base_dir);
        if self.pattern == PatternKind::Picture {
            let path = self.texture_path(base_dir).ok_or_else(|| {
                crate::pattern::TargetError::NoPicture("target.texture is not set".into())
            })?;
            target.picture = Some(crate::pattern::Picture::load(path)?);
        }
        Ok(target)
    }

    /// The texture file, resolved against `base_dir`.
    pub fn texture_path(&self, base_dir: &std::path::Path) -> Option<PathBuf> {
        self.texture
            .as_ref()
            .map(|p| super::Scenario::resolve_path(base_dir, p))
    }

    fn target_without_picture(&self, base_dir: &std::path::Path) -> crate::pattern::Target {
        let picture = self.pattern == PatternKind::Picture;
        crate::pattern::Target {
            pose: self.pose.to_isometry(),
            size_m: self.size_m,
            dot_radius_m: self.dot_radius_m,
            pattern: self.pattern,
            texture_path: if picture {
                None
            } else {
                self.texture_path(base_dir)
            },
            ..crate::pattern::Target::default()
        }
    }

    /// Dot centres in the target frame (z = 0), in feature order (feature 0 is the paper's
    /// O_1), as [`crate::pattern::Target::dots`] lays them out.
    pub fn dot_centres(&self) -> Vec<[f64; 3]> {
        self.target_without_picture(std::path::Path::new("."))
            .dots()
            .iter()
            .map(|d| [d.center_target.x, d.center_target.y, 0.0])
            .collect()
    }
}

/// `[initial]`: where the camera starts. Exactly one of `joints` and `camera_pose`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InitialConfig {
    /// Initial joint positions (rad or m), one per controlled joint from the root to the
    /// camera link (`<mimic>` joints follow), in chain order. Arm mode only.
    pub joints: Option<Vec<f64>>,
    /// Initial camera (optical frame) pose in the world; on an arm it is reached by inverse
    /// kinematics before t = 0.
    pub camera_pose: Option<PoseConfig>,
    /// Joint positions to start the inverse kinematics from (arm mode, with `camera_pose`
    /// or `target_pose`).
    pub ik_seed: Option<Vec<f64>>,
    /// Eye-to-hand: the initial world pose of the target frame (reached by inverse
    /// kinematics of the arm carrying it); one of `joints` and `target_pose` there.
    pub target_pose: Option<PoseConfig>,
}

/// How the reference camera F* is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ReferenceKind {
    /// F* is the camera at t = 0 (the paper's choice).
    #[default]
    Initial,
    /// F* is the explicit `camera_pose`.
    Pose,
}

/// `[reference]`: the reference camera F* whose image p_i* all homographies refer to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReferenceConfig {
    /// "initial" (default) or "pose".
    pub kind: ReferenceKind,
    /// World pose of the reference camera, required with kind = "pose".
    pub camera_pose: Option<PoseConfig>,
    /// The reference image is the average of this many captures (each with its own
    /// noise), ≥ 1.
    pub capture_frames: u32,
}

impl Default for ReferenceConfig {
    fn default() -> Self {
        Self {
            kind: ReferenceKind::default(),
            camera_pose: None,
            capture_frames: 1,
        }
    }
}

/// `[calibration]`: what the controller believes about the camera. Every field defaults
/// to the true camera of `[camera]` (a perfectly calibrated set-up).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationConfig {
    /// Believed focal length along u, pixels.
    pub fx: Option<f64>,
    /// Believed focal length along v, pixels.
    pub fy: Option<f64>,
    /// Believed principal point u, pixels.
    pub u0: Option<f64>,
    /// Believed principal point v, pixels.
    pub v0: Option<f64>,
    /// Believed skew.
    pub skew: Option<f64>,
    /// Believed distortion `[k1, k2, p1, p2]`, used to undistort the detected points.
    pub distortion: Option<Distortion>,
    /// Where the true camera sits relative to where the twist → joint mapping believes it
    /// is: true optical frame = believed optical frame × this pose. Eye-in-hand only.
    pub camera_mount_error: Option<PoseConfig>,
    /// Eye-to-hand only: the hand–eye error. The true camera sits at `camera.pose`; the
    /// twist mapping believes it at `camera.pose × this⁻¹` (true = believed × this, as
    /// for `camera_mount_error`).
    pub camera_pose_error: Option<PoseConfig>,
}

/// The kind of desired camera motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DesiredKind {
    /// Regulation to a fixed camera pose.
    #[default]
    Pose,
    /// Tracking a circle with a sinusoidal yaw about the optical axis.
    Circle,
    /// Tracking a piecewise-linear (position) / slerp (rotation) path through waypoints.
    Waypoints,
}

/// A waypoint of a desired path: time and camera pose in the world.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Waypoint {
    /// Time in seconds.
    pub t: f64,
    /// Camera position in the world, metres.
    pub xyz: [f64; 3],
    /// Camera roll-pitch-yaw in the world, radians.
    pub rpy: [f64; 3],
}

/// `[desired]`: the desired camera F_d (fixed for regulation, moving for tracking). The
/// desired images are rendered from a virtual camera at this pose, at the camera rate
/// (teach by showing).
///
/// A desired pose is either explicit (`camera_pose`, world frame) or `standoff_m` metres
/// along the target normal, looking at the target centre with image x along target x (the
/// camera frame is the target frame turned by π about its x axis). `kind = "pose"` and
/// `kind = "circle"` take one of the two (the circle's centre); `kind = "waypoints"` takes
/// `waypoints`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DesiredConfig {
    /// "pose" (regulation), "circle" or "waypoints" (tracking).
    pub kind: DesiredKind,
    /// Explicit desired camera pose (or circle centre) in the world.
    pub camera_pose: Option<PoseConfig>,
    /// Eye-to-hand: the desired world pose of the target frame (or the circle's centre,
    /// the circle then lying in that target frame's x–y plane with the yaw about its z);
    /// required there for kind = "pose" and "circle", which refuse `camera_pose` and
    /// `standoff_m`; waypoints are then target poses. Default: none.
    pub target_pose: Option<PoseConfig>,
    /// Desired camera (or circle centre) this far from the target along its normal, metres.
    /// When neither this nor `camera_pose` is given: 0.5 m (the reference set-up of
    /// `docs/conventions.md`).
    pub standoff_m: Option<f64>,
    /// Circle radius, metres; the circle lies in the centre camera's x–y plane:
    /// offset r (cos 2πft, sin 2πft, 0) in the centre camera's frame.
    pub radius_m: Option<f64>,
    /// Circle frequency, Hz.
    pub frequency_hz: Option<f64>,
    /// Amplitude of the yaw about the optical axis, A sin(2πft), radians.
    pub yaw_amplitude_rad: Option<f64>,
    /// Waypoints for kind = "waypoints", times strictly increasing; held before the first
    /// and after the last.
    pub waypoints: Vec<Waypoint>,
    /// Window, in frames, of the smoother applied to the desired-image signals (p_ed, Θ_d)
    /// and their derivatives; 1 = no smoothing.
    pub smoother_window_frames: u32,
    /// Each desired image is the average of this many captures (each with its own
    /// noise), ≥ 1.
    pub capture_frames: u32,
}

impl Default for DesiredConfig {
    fn default() -> Self {
        Self {
            kind: DesiredKind::Pose,
            camera_pose: None,
            target_pose: None,
            standoff_m: None,
            radius_m: None,
            frequency_hz: None,
            yaw_amplitude_rad: None,
            waypoints: Vec::new(),
            smoother_window_frames: 5,
            capture_frames: 1,
        }
    }
}

/// `[control]`: the control law and its gains.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ControlConfig {
    /// "paper" (eqs. 13–15), "classic-2.5d", "ibvs" or "pbvs".
    pub law: LawKind,
    /// K_ω: rotation gain, scalar or [x, y, z], 1/s, > 0.
    pub k_omega: Gain,
    /// K_v: translation gain, scalar or [x, y, z], 1/s, > 0.
    pub k_v: Gain,
    /// Prior for the plane normal n* in F*, used to pick the homography decomposition until
    /// the images give evidence; need not be unit length (it is normalised).
    pub prior_normal: Option<[f64; 3]>,
    /// Depth z₁* of the classic laws: "true" (default), "estimate" (eq. 15, as the paper's
    /// law) or "fixed" (ẑ₁*(0) held). The paper's law always uses its estimate.
    pub depth_source: DepthSource,
    /// Where IBVS evaluates its interaction matrix: "current", "desired" or "mean".
    pub ibvs_interaction: IbvsInteraction,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            law: LawKind::default(),
            k_omega: Gain::Scalar(1.0),
            k_v: Gain::Scalar(1.0),
            prior_normal: None,
            depth_source: DepthSource::default(),
            ibvs_interaction: IbvsInteraction::default(),
        }
    }
}

impl ControlConfig {
    /// The law settings of the pipeline, given the true z₁* where it is known (a
    /// simulator knows it; a real camera does not, and then depth_source = "true" is
    /// refused by [`LawConfig::validate`]).
    pub fn law_config(&self, depth_true: Option<f64>) -> LawConfig {
        LawConfig {
            kind: self.law,
            depth_source: self.depth_source,
            ibvs_interaction: self.ibvs_interaction,
            depth_true,
        }
    }
}

/// `[estimator]`: the concurrent-learning depth update (15); the library's own type, so
/// every default is defined once, in [`crate::control::estimator`].
pub use crate::control::{EstimatorConfig, EstimatorForm, InitialDepth};

/// What is simulated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SimMode {
    /// The camera on the arm: physics, joint mapping, limits.
    #[default]
    Arm,
    /// The ideal camera bed: the camera moves with exactly the commanded twist.
    FreeFlying,
}

/// `[sim]`: time and randomness.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// Physics rate in Hz; an integer multiple of `camera.rate_hz` (990 = 33 × 30).
    pub physics_rate_hz: f64,
    /// Simulated duration, seconds, > 0.
    pub duration_s: f64,
    /// Seed of every random number (pixel noise, ...): any u64. TOML integers stop at
    /// 2⁶³ − 1, so larger seeds are written as a string of digits.
    #[serde(with = "seed_text")]
    pub seed: u64,
    /// "arm" or "free-flying".
    pub mode: SimMode,
    /// With `camera.latency_frames` ≥ 1 on the arm: render and detect each frame on a
    /// second thread while the physics of the next interval runs. The telemetry is the
    /// same either way; only the wall time changes.
    pub overlap_camera: bool,
    /// "eye-in-hand" (the arm carries the camera) or "eye-to-hand" (the camera is fixed at
    /// `camera.pose`, the arm carries the target at `target.mount`); arm mode only.
    pub configuration: ArmConfiguration,
}

/// Which of camera and target the arm carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ArmConfiguration {
    /// The camera on the arm, the target fixed in the world.
    #[default]
    EyeInHand,
    /// The camera fixed in the world, the target on the arm.
    EyeToHand,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            physics_rate_hz: 990.0,
            duration_s: 10.0,
            seed: 0,
            mode: SimMode::Arm,
            overlap_camera: true,
            configuration: ArmConfiguration::EyeInHand,
        }
    }
}

impl SimConfig {
    /// Physics steps per camera frame (`physics_rate_hz / camera_rate_hz`, rounded).
    pub fn steps_per_frame(&self, camera_rate_hz: f64) -> u32 {
        let r = self.physics_rate_hz / camera_rate_hz;
        if r.is_finite() && r >= 1.0 {
            r.round().min(u32::MAX as f64) as u32
        } else {
            1
        }
    }
}

/// `[stop]`: convergence and abort criteria (ground truth from the simulator); the
/// library's own type, so every default is defined once, in [`crate::outcome`].
pub use crate::outcome::{DroppedFramePolicy, FeatureLossPolicy, StopCriteria};

/// `[output]`: what the run writes besides telemetry and summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Write every k-th camera frame as PNG (0 = none).
    pub frames_every: u32,
    /// Also render a third-person view of arm, camera and target for the written frames.
    pub write_outside_view: bool,
    /// Write the PNG plots at the end of the run.
    pub plots: bool,
    /// Viewpoint of the outside views (`render`, `--frames` and the animation). Default:
    /// none, framed on the arm, the camera and the target so that all of them are in the
    /// picture.
    pub outside_view: Option<OutsideViewConfig>,
    /// Write `animation.gif` (the camera view with its features, the outside view and the
    /// errors) at the end of the run; `run --animation` turns it on too.
    pub animation: bool,
    /// One animation image per this many camera frames, ≥ 1.
    pub animation_every: u32,
    /// Largest `animation.gif`, KiB (≥ 64): frames are dropped evenly (each shown longer)
    /// until the file fits, so it stays small enough for an e-mail or a README.
    pub animation_max_kib: u32,
    /// Write every image the front end read, without overlays, into `raw/` (one PNG per
    /// camera frame, `frame_NNNNN.png`) with the realised camera motion at each
    /// (`raw/motion.csv`), so that `replay` can run the servo over them again. Arm runs
    /// with a rendered camera; the camera is then measured inline (no camera thread).
    pub raw_frames: bool,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            frames_every: 0,
            write_outside_view: false,
            plots: true,
            outside_view: None,
            animation: false,
            animation_every: 5,
            animation_max_kib: 4096,
            raw_frames: false,
        }
    }
}

/// `output.outside_view`: a viewpoint in the world looking at a point, world z up in the
/// picture.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutsideViewConfig {
    /// Where the outside camera is, world metres.
    pub eye: [f64; 3],
    /// The world point at the centre of the picture, metres; not straight above or below
    /// `eye` (world z is up in the picture).
    pub look_at: [f64; 3],
}

/// A u64 in TOML: an integer up to i64::MAX, a string of digits above it (TOML integers are
/// signed 64-bit).
mod seed_text {
    use serde::{de, Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
        match i64::try_from(*v) {
            Ok(i) => s.serialize_i64(i),
            Err(_) => s.serialize_str(&v.to_string()),
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Seed {
        Int(i64),
        Text(String),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        match Seed::deserialize(d)? {
            Seed::Int(i) => u64::try_from(i).map_err(|_| {
                de::Error::custom(format!("seed {i} is negative: seeds are 0 ..= 2^64 - 1"))
            }),
            Seed::Text(t) => t.trim().parse::<u64>().map_err(|_| {
                de::Error::custom(format!("seed `{t}` is not an integer in 0 ..= 2^64 - 1"))
            }),
        }
    }
}
