//! From a [`Scenario`] to the library types of a run: the arm, the pipeline settings, the
//! loop configuration of either bed.

use std::path::Path;

use crate::camera::Intrinsics;
use crate::control::ServoConfig;
use crate::na::{Isometry3, Point2, Point3};
use crate::pattern::Target;
use crate::robot::{Arm, CameraMount, MappingConfig, PhysicsConfig, RobotError};
use crate::scenario::{ArmConfiguration, ReferenceKind, Scenario};
use crate::sim::arm::{ArmLoopConfig, InitialCondition};
use crate::sim::{
    CameraModel, Configuration, DesiredMotion, EyeToHand, FreeFlyingConfig, PictureSetup,
};

use super::RunError;

/// The world target of a scenario.
pub fn target_of(s: &Scenario, base_dir: &Path) -> Target {
    s.target.to_target(base_dir)
}

/// The true camera intrinsics of a scenario.
pub fn intrinsics_of(s: &Scenario) -> Intrinsics {
    s.camera.intrinsics()
}

/// The intrinsics the controller believes: `[calibration]` over the true camera.
pub fn believed_intrinsics_of(s: &Scenario) -> Intrinsics {
    let t = s.camera.intrinsics();
    let c = &s.calibration;
    Intrinsics {
        fx: c.fx.unwrap_or(t.fx),
        fy: c.fy.unwrap_or(t.fy),
        u0: c.u0.unwrap_or(t.u0),
        v0: c.v0.unwrap_or(t.v0),
        skew: c.skew.unwrap_or(t.skew),
        ..t
    }
}

/// The true camera and its imperfections.
pub fn camera_model_of(s: &Scenario) -> CameraModel {
    CameraModel {
        intrinsics: intrinsics_of(s),
        distortion: s.camera.distortion,
        believed_distortion: s.calibration.distortion.unwrap_or(s.camera.distortion),
        dropout_probability: s.camera.dropout_probability,
        reference_captures: s.reference.capture_frames.max(1) as usize,
        desired_captures: s.desired.capture_frames.max(1) as usize,
    }
}

/// The pipeline settings of a scenario, given the true z_1* (for `z_hat0_ratio` and the
/// classic laws' "true" depth): [`crate::servo::servo_config`] of `[control]` and
/// `[estimator]` with the believed intrinsics.
pub(super) fn servo_config_of(s: &Scenario, depth_true: f64) -> ServoConfig {
    crate::servo::servo_config(
        believed_intrinsics_of(s),
        &s.control,
        s.estimator.with_true_depth(depth_true),
        Some(depth_true),
    )
}

/// Half window of the desired-trajectory smoother, frames.
pub(super) fn half_window_of(s: &Scenario) -> usize {
    crate::servo::smoother_half_window(s.desired.smoother_window_frames)
}

pub(super) fn desired_of(s: &Scenario) -> Result<DesiredMotion, RunError> {
    s.desired_motion().ok_or(RunError::Incomplete {
        section: "[desired]",
        why: "does not describe a motion",
    })
}

/// The frame the arm's kinematics end at, when it is a mount: `target.mount` eye-to-hand
/// (the arm's tool frame is then the target frame), else `robot.camera_mount`.
fn tool_mount_of(s: &Scenario) -> Option<&CameraMount> {
    match s.sim.configuration {
        ArmConfiguration::EyeInHand => s.robot.as_ref()?.camera_mount.as_ref(),
        ArmConfiguration::EyeToHand => s.target.mount.as_ref(),
    }
}

/// Which of camera and target the arm carries, the arm's tool frame being at `tool0` at
/// t = 0 (eye-to-hand, the scene holds the target there: P = T_wt(0)).
pub fn configuration_of(s: &Scenario, tool0: &Isometry3<f64>) -> Configuration {
    let pose = |p: Option<crate::scenario::PoseConfig>| {
        p.map_or_else(Isometry3::identity, |p| p.to_isometry())
    };
    match s.sim.configuration {
        ArmConfiguration::EyeInHand => Configuration::EyeInHand {
            mount_error: pose(s.calibration.camera_mount_error),
        },
        ArmConfiguration::EyeToHand => {
            let camera = pose(s.camera.pose);
            Configuration::EyeToHand(EyeToHand {
                camera,
                believed_camera: camera * pose(s.calibration.camera_pose_error).inverse(),
                scene_target: *tool0,
            })
        }
    }
}

/// The camera F* and z₁* are taken from at t = 0: the arm's kinematic camera eye-in-hand
/// (its mount error aside), the fixed camera eye-to-hand.
pub(super) fn start_camera(conf: &Configuration, tool0: &Isometry3<f64>) -> Isometry3<f64> {
    match conf {
        Configuration::EyeInHand { .. } => *tool0,
        Configuration::EyeToHand(e) => e.camera,
    }
}

/// Load the scenario's arm (physics at `sim.physics_rate_hz`).
pub fn load_arm(s: &Scenario, base_dir: &Path) -> Result<Arm, RunError> {
    let robot = s.robot.as_ref().ok_or(RunError::Incomplete {
        section: "[robot]",
        why: "sim.mode = \"arm\" needs a [robot] section",
    })?;
    let cfg = PhysicsConfig {
        dt: 1.0 / s.sim.physics_rate_hz,
        base_pose: robot.base.to_isometry(),
        package_roots: robot
            .package_roots
            .iter()
            .map(|p| Scenario::resolve_path(base_dir, p))
            .collect(),
        camera_mount: tool_mount_of(s).cloned(),
        joint_overrides: robot.joint_overrides.clone(),
        fixed_joints: robot.fixed_joints.clone(),
        ..PhysicsConfig::default()
    };
    Ok(Arm::load(
        &Scenario::resolve_path(base_dir, &robot.urdf),
        &robot.camera_link,
        &cfg,
    )?)
}

/// The joint angles an arm starts at: `initial.joints`, or inverse kinematics of
/// `initial.camera_pose` (from `initial.ik_seed` alone when given, else over several seeds
/// preferring `robot.home`).
pub(super) fn initial_joints(s: &Scenario, arm: &Arm) -> Result<Vec<f64>, RunError> {
    let place = |source: RobotError| RunError::Unreachable {
        what: match s.sim.configuration {
            ArmConfiguration::EyeInHand => "[initial] camera_pose".into(),
            ArmConfiguration::EyeToHand => "[initial] target_pose".into(),
        },
        source,
    };
    // The arm's tool frame is the target eye-to-hand: its pose is reached the same way.
    let tool_pose = s
        .initial
        .camera_pose
        .as_ref()
        .or(s.initial.target_pose.as_ref());
    match (&s.initial.joints, tool_pose, &s.initial.ik_seed) {
        (Some(q), _, _) => Ok(q.clone()),
        (None, Some(p), Some(seed)) => arm.solve_ik(&p.to_isometry(), seed).map_err(place),
        (None, Some(p), None) => {
            let home = s.robot.as_ref().and_then(|r| r.home.as_deref());
            arm.solve_ik_preferring(&p.to_isometry(), home, IK_EXTRA_SEEDS, 0)
                .map_err(place)
        }
        (None, None, _) => Err(RunError::Incomplete {
            section: "[initial]",
            why: "needs `joints`, `camera_pose` or (eye-to-hand) `target_pose`",
        }),
    }
}

/// Pseudo-random IK seeds tried besides the home and mid-range postures.
pub(super) const IK_EXTRA_SEEDS: usize = 12;

/// The initial camera pose of a scenario (placing the arm, by IK when needed).
pub(super) fn initial_camera_pose(
    s: &Scenario,
    arm: Option<&mut Arm>,
) -> Result<Isometry3<f64>, RunError> {
    match arm {
        Some(arm) => {
            let q = initial_joints(s, arm)?;
            arm.set_configuration(&q)
                .map_err(|source| RunError::Unreachable {
                    what: "[initial] joints".into(),
                    source,
                })?;
            Ok(arm.state().camera_pose)
        }
        None => s
            .initial
            .camera_pose
            .map(|p| p.to_isometry())
            .ok_or(RunError::Incomplete {
                section: "[initial]",
                why: "sim.mode = \"free-flying\" needs camera_pose",
            }),
    }
}

pub(super) fn reference_pose(s: &Scenario, pose0: &Isometry3<f64>) -> Isometry3<f64> {
    match (s.reference.kind, s.reference.camera_pose) {
        (ReferenceKind::Pose, Some(p)) => p.to_isometry(),
        _ => *pose0,
    }
}

/// The library form of a scenario's arm loop (places `arm` at the initial condition to
/// find F* and the true z_1*).
pub fn arm_loop_config(
    s: &Scenario,
    base_dir: &Path,
    arm: &mut Arm,
) -> Result<ArmLoopConfig, RunError> {
    initial_camera_pose(s, Some(arm))?;
    arm_loop_config_of(s, &target_of(s, base_dir), arm)
}

/// [`arm_loop_config`] of an arm already at its initial joints, with the world target
/// already built.
pub(super) fn arm_loop_config_of(
    s: &Scenario,
    target: &Target,
    arm: &Arm,
) -> Result<ArmLoopConfig, RunError> {
    let pose0 = arm.state().camera_pose;
    let configuration = configuration_of(s, &pose0);
    // Eye-to-hand the loop's scene holds the target still at its start pose.
    let target = configuration.scene_target(target);
    let picture = picture_setup_of(s, &target);
    let points = points_world_of(&target, picture.as_ref());
    let reference = reference_pose(s, &start_camera(&configuration, &pose0));
    let depth_true = reference.inverse_transform_point(&points[0]).z;
    Ok(ArmLoopConfig {
        camera_rate_hz: s.camera.rate_hz,
        duration_s: s.sim.duration_s,
        latency_frames: s.camera.latency_frames as usize,
        // The joint angles just found (IK is not solved twice).
        initial: InitialCondition::Joints(arm.joint_state().0),
        reference_pose: matches!(s.reference.kind, ReferenceKind::Pose).then_some(reference),
        desired: desired_of(s)?,
        servo: servo_config_of(s, depth_true),
        trajectory_half_window: half_window_of(s),
        mapping: MappingConfig {
            command_period: 1.0 / s.camera.rate_hz,
            ..MappingConfig::default()
        },
        stop: s.stop,
        points_world: points,
        camera: camera_model_of(s),
        configuration,
        seed: s.sim.seed,
        overlap_camera: s.sim.overlap_camera && !s.output.raw_frames,
        picture,
    })
}

/// The free-flying bed's configuration of a scenario.
pub fn free_flying_config(s: &Scenario, base_dir: &Path) -> Result<FreeFlyingConfig, RunError> {
    free_flying_config_of(s, &target_of(s, base_dir))
}

/// [`free_flying_config`] with the world target already built.
pub(super) fn free_flying_config_of(
    s: &Scenario,
    target: &Target,
) -> Result<FreeFlyingConfig, RunError> {
    let picture = picture_setup_of(s, target);
    let points = points_world_of(target, picture.as_ref());
    let pose0 = initial_camera_pose(s, None)?;
    let reference = reference_pose(s, &pose0);
    let depth_true = reference.inverse_transform_point(&points[0]).z;
    Ok(FreeFlyingConfig {
        points_world: points,
        initial_pose: pose0,
        reference_pose: matches!(s.reference.kind, ReferenceKind::Pose).then_some(reference),
        desired: desired_of(s)?,
        camera_rate_hz: s.camera.rate_hz,
        duration_s: s.sim.duration_s,
        servo: servo_config_of(s, depth_true),
        pixel_noise_px: s.camera.pixel_noise_px,
        latency_frames: s.camera.latency_frames as usize,
        seed: s.sim.seed,
        trajectory_half_window: half_window_of(s),
        stop: s.stop,
        camera: camera_model_of(s),
        picture,
    })
}

/// The points the law and the truth follow: a picture's virtual points (its centre, then
/// its corners), else the dot centres.
fn points_world_of(target: &Target, picture: Option<&PictureSetup>) -> Vec<Point3<f64>> {
    picture.map_or_else(|| target.dot_centers_world(), |p| p.virtual_world.clone())
}

/// A picture target's set-up: the virtual points (the picture's centre, the virtual
/// feature point p₁, then its four corners, the outline the front ends are given), the
/// `features.grid` of plane points the projected source reports (cell centres over the
/// picture), and the inlier requirements of `[features]`. `None` for dot patterns.
pub fn picture_setup_of(s: &Scenario, target: &Target) -> Option<PictureSetup> {
    target.picture()?;
    let mut virtual_world = vec![target.center_world()];
    virtual_world.extend(target.outline_world());
    let [nu, nv] = s.features.grid;
    let grid_world = (0..nv)
        .flat_map(|j| (0..nu).map(move |i| (i, j)))
        .map(|(i, j)| {
            let uv = Point2::new((i as f64 + 0.5) / nu as f64, (j as f64 + 0.5) / nv as f64);
            target.world_of_uv(&uv)
        })
        .collect();
    Some(PictureSetup {
        virtual_world,
        grid_world,
        config: crate::servo::picture_config(
            &s.features,
            s.sim.seed,
            (s.camera.width, s.camera.height),
        ),
    })
}
