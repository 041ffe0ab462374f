//! URDF arm: loading, k kinematics, rapier3d multibody, twist → joint mapping, IK.
//!
//! One URDF parse (urdf-rs) feeds both the `k` kinematic chain (forward kinematics and the
//! camera Jacobian) and a rapier3d-f64 reduced-coordinate multibody (one rigid body per
//! group of links welded by fixed joints, full inertia from `<inertial>`, velocity motors
//! bounded by the effort limits, gravity on, no self-contacts). [`TwistMapper`] turns a
//! camera twist into joint velocities under position, velocity and effort limits.
//!
//! What a URDF from elsewhere needs: a camera frame mounted at an offset from any link
//! ([`CameraMount`]) without editing the file; STL, OBJ (with `.mtl` materials) and
//! Collada meshes, URDF `<material>` colours, and the collision geometry drawn in place of
//! a visual mesh that cannot be loaded; `<safety_controller>` soft limits in place of the
//! hard range, and [`LimitOverride`]s over both; joints off the camera chain held at a
//! configured position, `<mimic>` joints following their leader — on the camera chain
//! too, where the controller's joint space is the independent joints and the camera
//! Jacobian is `J_full M` (see [`Arm`]).
//!
//! Frames: the world frame is the physics frame (z up with the default gravity); the
//! camera frame is the URDF link named by `camera_link` (or the mount) in the optical
//! convention (z forward, x right, y down). Jacobians are 6×n, world frame, linear rows first,
//! reference point the camera origin. Conversions to rapier's glam types live in
//! `convert` alone.

mod arm;
pub(crate) mod convert;
mod mapping;
pub mod meshes;
mod mimic;
mod model;
pub(crate) use model::{camera_chain, is_movable, CameraChain};
pub mod primitives;

pub use arm::{read_urdf, Arm, ArmState, VisualInstance, KEEP_AWAY, MOUNT_LINK};
pub use mapping::{JointCommand, MappingConfig, TwistMapper};

use crate::na::Isometry3;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// Everything that can go wrong loading or driving an arm. Messages name the file and
/// the URDF element involved.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// The URDF file could not be read.
    #[error("cannot read URDF '{path}': {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The URDF is not well-formed XML or does not match the URDF schema.
    #[error("cannot parse URDF '{path}': {source}")]
    Parse {
        /// The file (or `<string>`).
        path: String,
        /// The parser's error.
        #[source]
        source: urdf_rs::UrdfError,
    },
    /// The URDF is not well-formed XML (truncated, a tag left open): where the XML parser
    /// stopped, and why.
    #[error("cannot parse URDF '{path}': not well-formed XML at line {line}, column {column}: {message}")]
    MalformedXml {
        /// The file (or `<string>`).
        path: String,
        /// 1-based line.
        line: u32,
        /// 1-based column.
        column: u32,
        /// The XML parser's message.
        message: String,
    },
    /// The URDF is well-formed but describes an invalid or unsupported robot.
    #[error("invalid URDF '{path}': {element}: {message}")]
    Invalid {
        /// The file (or `<string>`).
        path: String,
        /// The element, e.g. `joint 'elbow'` or `link 'tool0'`.
        element: String,
        /// What is wrong with it.
        message: String,
    },
    /// A mesh file named in the URDF was not found.
    #[error("mesh file '{filename}' not found (looked in: {tried})")]
    MeshNotFound {
        /// The file name as written in the URDF.
        filename: String,
        /// The paths tried.
        tried: String,
    },
    /// A mesh file could not be read or is not a valid STL/OBJ.
    #[error("cannot load mesh '{path}': {message}")]
    Mesh {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// The camera link is not a link of the URDF.
    #[error("invalid URDF '{path}': camera link '{link}' not found (links: {available})")]
    MissingCameraLink {
        /// The file.
        path: String,
        /// The requested link.
        link: String,
        /// The links the URDF does have.
        available: String,
    },
    /// A joint vector has the wrong length or a non-finite entry.
    #[error("bad joint vector: {0}")]
    BadJointVector(String),
    /// A configuration lies outside the joint position limits.
    #[error("joint '{joint}' position {value} outside its limits [{lower}, {upper}]")]
    OutOfLimits {
        /// Joint name.
        joint: String,
        /// The requested position.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// Inverse kinematics did not reach the tolerance.
    #[error("IK did not converge: position error {pos_err:.3e} m, rotation error {rot_err:.3e} rad after {iterations} iterations")]
    IkNoConvergence {
        /// Remaining position error (m).
        pos_err: f64,
        /// Remaining rotation error (rad).
        rot_err: f64,
        /// Iterations used.
        iterations: usize,
    },
    /// A pose the arm reaches only with a joint past its limits.
    #[error("out of reach within the joint limits: joint '{joint}' would need {value:.4}, outside its limits [{lower:.4}, {upper:.4}]")]
    BlockedByLimit {
        /// The joint whose limit blocks the pose.
        joint: String,
        /// The position it would need.
        value: f64,
        /// Its lower limit.
        lower: f64,
        /// Its upper limit.
        upper: f64,
    },
    /// A configuration value is invalid (non-positive dt, non-finite gravity, …).
    #[error("invalid physics configuration: {0}")]
    Config(String),
}

/// Physics settings of an [`Arm`].
#[derive(Debug, Clone)]
pub struct PhysicsConfig {
    /// Physics time step (s); default 1e-3 (1 kHz).
    pub dt: f64,
    /// Gravity in the world frame (m/s²); default `[0, 0, −9.81]`.
    pub gravity: [f64; 3],
    /// World pose of the URDF root link (fixed base) or its initial pose (floating base).
    pub base_pose: Isometry3<f64>,
    /// Extra folders searched for `package://NAME/…` mesh URIs (as `root/NAME` or, when
    /// the root itself is named `NAME`, as `root`).
    pub package_roots: Vec<PathBuf>,
    /// A floating base: the root link is a free dynamic body instead of fixed to the world.
    /// Also implied by a URDF `floating` joint from a massless root link (e.g. `world`).
    pub floating_base: bool,
    /// Create colliders (primitives; convex hulls of meshes). They never collide with each
    /// other (arm links are in one collision group that excludes itself), only with
    /// bodies a user adds later. Off by default: nothing else is in the scene.
    pub colliders: bool,
    /// Velocity-motor damping factor: 0 gives a rigid velocity constraint bounded by the
    /// effort limit; a small positive value makes the motor soft.
    pub motor_factor: f64,
    /// Viscous joint damping from URDF `<dynamics damping>` is applied when true.
    pub joint_damping: bool,
    /// Solver iterations per step (rapier's `num_solver_iterations`). The motors of a
    /// multibody are coupled through its mass matrix and rapier does not warm-start them,
    /// so Gauss–Seidel needs many iterations to track velocities closely. Default 1 (with
    /// 16 internal PGS iterations: measured 0.01–0.04 % twist error at ~20 µs/step).
    pub solver_iterations: usize,
    /// Internal PGS iterations per solver iteration (rapier's
    /// `num_internal_pgs_iterations`).
    pub pgs_iterations: usize,
    /// Load visual meshes (set false to skip mesh I/O when only dynamics are needed;
    /// missing mesh files are still reported).
    pub load_visuals: bool,
    /// The camera's optical frame at a fixed offset from a link, added to the robot without
    /// editing the URDF (the `camera_link` argument of [`Arm::load`] is then unused).
    pub camera_mount: Option<CameraMount>,
    /// Per joint (URDF name): limits that replace the URDF's (and its soft limits).
    pub joint_overrides: BTreeMap<String, LimitOverride>,
    /// Per joint off the camera chain (URDF name): the position it is held at (a gripper
    /// opening). `<mimic>` joints of a held leader follow its held position; those of a
    /// camera-chain joint follow it as it moves.
    pub fixed_joints: BTreeMap<String, f64>,
}

/// The camera's optical frame (z forward, x right, y down) at `xyz`, `rpy` (URDF origin
/// convention) from the link `parent`: a massless link named [`MOUNT_LINK`] on a fixed
/// joint, as if the URDF had it.
///
/// Also the scenario's `[robot.camera_mount]` table (and `target.mount`, the same shape
/// eye-to-hand): unknown keys are refused, `xyz` and `rpy` default to zero.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraMount {
    /// The link carrying the camera.
    pub parent: String,
    /// Offset from the parent link's frame, metres. Default [0, 0, 0].
    #[serde(default)]
    pub xyz: [f64; 3],
    /// Roll, pitch, yaw of the optical frame in the parent link's frame, radians.
    /// Default [0, 0, 0].
    #[serde(default)]
    pub rpy: [f64; 3],
}

/// Limits of one joint set from the configuration; `None` keeps the URDF's value.
///
/// Also the scenario's `robot.joint_overrides.NAME` table: a key left out keeps the URDF's
/// limit, unknown keys are refused.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitOverride {
    /// Lower position limit (rad or m).
    pub lower: Option<f64>,
    /// Upper position limit (rad or m).
    pub upper: Option<f64>,
    /// Velocity limit (rad/s or m/s), > 0.
    pub velocity: Option<f64>,
    /// Effort limit (N·m or N), > 0.
    pub effort: Option<f64>,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            gravity: [0.0, 0.0, -9.81],
            base_pose: Isometry3::identity(),
            package_roots: Vec::new(),
            floating_base: false,
            colliders: false,
            motor_factor: 0.0,
            joint_damping: true,
            solver_iterations: 1,
            pgs_iterations: 16,
            load_visuals: true,
            camera_mount: None,
            joint_overrides: BTreeMap::new(),
            fixed_joints: BTreeMap::new(),
        }
    }
}

/// Limits of one actuated joint: the URDF `<limit>` element, its `<safety_controller>`
/// soft range in place of the position range when present, and any [`LimitOverride`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad or m); −∞ for continuous joints.
    pub lower: f64,
    /// Upper position limit (rad or m); +∞ for continuous joints.
    pub upper: f64,
    /// Velocity limit (rad/s or m/s), > 0.
    pub velocity: f64,
    /// Effort limit (N·m or N), > 0: the motors' maximum force.
    pub effort: f64,
}

impl JointLimits {
    /// True when the joint has finite position limits.
    pub fn is_bounded(&self) -> bool {
        self.lower.is_finite() && self.upper.is_finite()
    }

    /// `q` clamped into the position limits.
    pub fn clamp(&self, q: f64) -> f64 {
        q.clamp(self.lower, self.upper)
    }
}
