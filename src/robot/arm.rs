//! [`Arm`]: one URDF parse feeding a `k` serial chain (kinematics) and a rapier3d-f64
//! multibody (dynamics).

use super::convert::{iso_from_glam, iso_to_glam, rotmat_to_glam, vec_to_glam};
use super::meshes::{load_mesh_parts, resolve_mesh_path};
use super::mimic::{first_leader, Coupling};
use super::model::{axis_of, inertia_in_link, is_movable, joint_motion, pose_of, Model};
use super::primitives::{box_mesh, capsule_mesh, cylinder_mesh, sphere_mesh};
use super::{JointLimits, PhysicsConfig, RobotError};
use crate::geometry::Twist;
use crate::mesh::TriMesh;
use crate::na::{self, DMatrix, DVector, Isometry3, Matrix3, UnitQuaternion, Vector3};
use rapier3d_f64::prelude::{
    ColliderBuilder, GenericJointBuilder, Group, InteractionGroups, InteractionTestMode,
    JointAxesMask, JointAxis, MassProperties, Multibody, MultibodyJointHandle, MultibodyJointSet,
    PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};
use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex};

mod ik;
mod mimic;
pub use ik::KEEP_AWAY;
use mimic::{follower_table, ChainMap, FollowerJoint, FOLLOWER_STIFFNESS};

/// One drawable piece of the arm: a mesh in a link, placed in the world.
///
/// A vertex `p` of `mesh` is drawn at `world_pose * (scale ⊙ p)`.
#[derive(Debug, Clone)]
pub struct VisualInstance {
    /// The URDF link the visual belongs to.
    pub link: String,
    /// The mesh, in its own frame (unscaled).
    pub mesh: Arc<TriMesh>,
    /// World pose of the mesh frame.
    pub world_pose: Isometry3<f64>,
    /// Per-axis scale applied to the mesh before `world_pose`.
    pub scale: [f64; 3],
    /// RGBA colour from the URDF material (grey when none).
    pub color: [f32; 4],
    /// On the camera's own rigid body (the links welded to the camera link by fixed
    /// joints: its housing, the flange it is bolted to). A real camera looks out of its
    /// housing, so these never hide the target ([`crate::occlusion`] passes over them);
    /// every link a joint moves relative to the camera can.
    pub camera_body: bool,
}

/// The measured state of the simulated arm.
#[derive(Debug, Clone)]
pub struct ArmState {
    /// Joint positions (encoders), in [`Arm::joint_names`] order.
    pub q: Vec<f64>,
    /// Joint velocities (encoders).
    pub qdot: Vec<f64>,
    /// World pose of the camera optical frame, from the physics body carrying it.
    pub camera_pose: Isometry3<f64>,
    /// `J(q) q̇` rotated into the camera frame: the realised camera twist.
    pub realised_twist: Twist,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Revolute,
    Prismatic,
}

impl Kind {
    fn axis(self) -> JointAxis {
        match self {
            Kind::Revolute => JointAxis::AngX,
            Kind::Prismatic => JointAxis::LinX,
        }
    }
    fn coord(self) -> usize {
        match self {
            Kind::Revolute => 3,
            Kind::Prismatic => 0,
        }
    }
}

#[derive(Debug, Clone)]
struct VisualTemplate {
    link: String,
    mesh: Arc<TriMesh>,
    /// Mesh pose in the body frame.
    local: Isometry3<f64>,
    body: RigidBodyHandle,
    scale: [f64; 3],
    color: [f32; 4],
}

/// A URDF arm: `k` kinematics and a rapier3d multibody, both from one parse.
///
/// Controlled joints are the independent movable joints on the path from the root link to
/// the camera link. A `<mimic>` joint whose first leader is a controlled joint (on the
/// path or off it) is no controlled joint: it has no entry in `q`, the telemetry or the
/// plots; the kinematics place it at `multiplier · q_leader + offset` and the physics
/// drives it there. Other movable joints off the path (e.g. gripper fingers) are held at
/// their configured or default position (0 clamped into the limits), welded to their
/// parent body.
pub struct Arm {
    /// The URDF file (`<string>` for [`Arm::from_urdf_str`]).
    path: String,
    /// The controlled joints.
    joints: Joints,
    /// Forward kinematics and the camera Jacobian.
    kinematics: Kinematics,
    /// The rapier multibody.
    physics: Physics,
    /// Where the camera sits on the physics bodies.
    camera: CameraBody,
    /// What is drawn, and where.
    drawing: Drawing,
}

/// The controlled joints, in `q` order (root first).
struct Joints {
    /// URDF names.
    names: Vec<String>,
    /// Position, velocity and effort limits (effort scaled by
    /// [`Arm::scale_effort_limits`]).
    limits: Vec<JointLimits>,
    /// Revolute or prismatic.
    kinds: Vec<Kind>,
}

/// The `k` chains, from the same parse as the physics.
struct Kinematics {
    /// Root → camera serial chain: camera pose and Jacobian.
    chain: k::SerialChain<f64>,
    /// The whole tree (held joints included): link poses.
    full_chain: k::Chain<f64>,
    /// The serial chain's joints (and the followers off it) from the controlled joints.
    map: ChainMap,
    /// `k` nodes share interior mutability: one kinematic pass at a time.
    lock: Mutex<()>,
}

/// The rapier world and the multibody's layout.
struct Physics {
    /// Bodies, joints and colliders.
    world: PhysicsWorld,
    /// Per controlled joint: its multibody joint handle.
    handles: Vec<MultibodyJointHandle>,
    /// Per controlled joint: its multibody link id.
    link_ids: Vec<usize>,
    /// Per controlled joint: its index in the generalised coordinates.
    dof_ids: Vec<usize>,
    /// The joints driven to follow a controlled joint.
    followers: Vec<FollowerJoint>,
    /// The body of the URDF root link (or of the floating joint's child).
    root_body: RigidBodyHandle,
    /// Pose of the physics root body relative to the URDF root link.
    root_offset: Isometry3<f64>,
    /// The root body is free (floating base).
    floating: bool,
    /// Velocity-motor damping factor ([`PhysicsConfig::motor_factor`]).
    motor_factor: f64,
    /// Time step (s).
    dt: f64,
}

/// The body carrying the camera optical frame and the frame's pose in it.
struct CameraBody {
    body: RigidBodyHandle,
    offset: Isometry3<f64>,
}

/// Per link its body and pose in the body; the visual meshes on their bodies.
struct Drawing {
    link_bodies: Vec<(String, RigidBodyHandle, Isometry3<f64>)>,
    visuals: Vec<VisualTemplate>,
}

impl std::fmt::Debug for Arm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Arm")
            .field("path", &self.path)
            .field("joints", &self.joints.names)
            .field("limits", &self.joints.limits)
            .finish_non_exhaustive()
    }
}

fn check_cfg(cfg: &PhysicsConfig) -> Result<(), RobotError> {
    if !(cfg.dt.is_finite() && cfg.dt > 0.0) {
        return Err(RobotError::Config(format!(
            "dt = {} must be positive",
            cfg.dt
        )));
    }
    if !cfg.gravity.iter().all(|g| g.is_finite()) {
        return Err(RobotError::Config(format!(
            "gravity {:?} not finite",
            cfg.gravity
        )));
    }
    let h = cfg.base_pose.to_homogeneous();
    if !h.iter().all(|x| x.is_finite()) {
        return Err(RobotError::Config("base_pose not finite".into()));
    }
    if !(cfg.motor_factor.is_finite() && cfg.motor_factor >= 0.0) {
        return Err(RobotError::Config(format!(
            "motor_factor = {} must be ≥ 0",
            cfg.motor_factor
        )));
    }
    Ok(())
}

/// Rotation taking the x axis onto unit vector `a`.
fn x_to(a: &Vector3<f64>) -> UnitQuaternion<f64> {
    UnitQuaternion::rotation_between(&Vector3::x(), a).unwrap_or_else(|| {
        // Anti-parallel: half a turn about z.
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)
    })
}

/// Grey, for visuals without a colour in the URDF or the mesh file.
const DEFAULT_COLOR: [f32; 4] = [0.7, 0.7, 0.72, 1.0];

/// The URDF `<material>` colour of a visual: inline `<color>`, or the colour of the
/// robot-level material of that name.
fn color_of(v: &urdf_rs::Visual, robot: &urdf_rs::Robot) -> Option<[f32; 4]> {
    let from = |c: &urdf_rs::Color| c.rgba.0.map(|x| x as f32);
    let m = v.material.as_ref()?;
    if let Some(c) = &m.color {
        return Some(from(c));
    }
    robot
        .materials
        .iter()
        .find(|g| g.name == m.name)
        .and_then(|g| g.color.as_ref())
        .map(from)
}

/// What the visuals of one link need to know about it.
struct LinkCtx<'a> {
    model: &'a Model,
    base_dir: &'a Path,
    cfg: &'a PhysicsConfig,
    body: RigidBodyHandle,
    /// The link's pose in its body's frame.
    off: Isometry3<f64>,
}

/// The visuals of link `l`, one per mesh part: coloured by the URDF material when the
/// visual has one, else by the mesh file's material, else grey. A visual mesh that cannot
/// be loaded is replaced by the link's collision geometry (once per link), with a warning
/// naming the file.
fn link_visuals(
    ctx: &LinkCtx<'_>,
    l: &urdf_rs::Link,
    cache: &mut MeshCache,
    out: &mut Vec<VisualTemplate>,
) -> Result<(), RobotError> {
    let el = |kind: &str, i: usize| format!("link '{}' {kind} #{i}", l.name);
    let load = ctx.cfg.load_visuals;
    let mut fell_back = false;
    let mut push =
        |parts: Vec<MeshPart>, origin: &urdf_rs::Pose, scale, color: Option<[f32; 4]>| {
            for (mesh, part_color) in parts {
                out.push(VisualTemplate {
                    link: l.name.clone(),
                    mesh,
                    local: ctx.off * pose_of(origin),
                    body: ctx.body,
                    scale,
                    color: color.or(part_color).unwrap_or(DEFAULT_COLOR),
                });
            }
        };
    for (vi, v) in l.visual.iter().enumerate() {
        let color = color_of(v, &ctx.model.robot);
        match geometry_mesh(&v.geometry, ctx.base_dir, ctx.cfg, cache, load) {
            Ok((parts, scale)) => push(parts, &v.origin, scale, color),
            Err(e) if matches!(v.geometry, urdf_rs::Geometry::Mesh { .. }) => {
                tracing::warn!(
                    "{}: {e}; drawing the link's collision geometry instead",
                    el("visual", vi)
                );
                if fell_back {
                    continue;
                }
                fell_back = true;
                for (ci, c) in l.collision.iter().enumerate() {
                    let (parts, scale) =
                        geometry_mesh(&c.geometry, ctx.base_dir, ctx.cfg, cache, load).map_err(
                            |e| with_element(e, ctx.model, el("collision (visual fallback)", ci)),
                        )?;
                    push(parts, &c.origin, scale, color);
                }
            }
            Err(e) => return Err(with_element(e, ctx.model, el("visual", vi))),
        }
    }
    Ok(())
}

/// Total mass, centre of mass, principal moments and principal frame of a body.
type BodyMass = (f64, Vector3<f64>, Vector3<f64>, Matrix3<f64>);

/// Accumulated mass properties of one body (in the body frame).
#[derive(Default)]
struct MassAcc {
    /// (mass, com, inertia about own com in body frame)
    parts: Vec<(f64, Vector3<f64>, Matrix3<f64>)>,
}

impl MassAcc {
    fn add(&mut self, offset: &Isometry3<f64>, inertial: &urdf_rs::Inertial) {
        let m = inertial.mass.value;
        if m <= 0.0 {
            return;
        }
        let com_link = pose_of(&inertial.origin).translation.vector;
        let com = offset.transform_point(&com_link.into()).coords;
        let r = offset.rotation.to_rotation_matrix();
        let i = r.matrix() * inertia_in_link(inertial) * r.matrix().transpose();
        self.parts.push((m, com, i));
    }

    /// (mass, com, principal moments, principal frame)
    fn total(&self) -> Option<BodyMass> {
        let mass: f64 = self.parts.iter().map(|p| p.0).sum();
        if mass <= 0.0 {
            return None;
        }
        let com = self.parts.iter().map(|p| p.1 * p.0).sum::<Vector3<f64>>() / mass;
        let mut inertia = Matrix3::zeros();
        for (m, c, i) in &self.parts {
            let d = c - com;
            inertia += i + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * *m;
        }
        let inertia = (inertia + inertia.transpose()) * 0.5;
        let eig = na::SymmetricEigen::new(inertia);
        let mut frame = eig.eigenvectors;
        if frame.determinant() < 0.0 {
            let c = -frame.column(2);
            frame.set_column(2, &c);
        }
        // Floor tiny principal moments (point masses): rapier treats 0 as infinite inertia.
        let floor = 1e-9_f64.max(1e-9 * eig.eigenvalues.amax());
        let moments = eig.eigenvalues.map(|x| x.max(floor));
        Some((mass, com, moments, frame))
    }
}

impl Arm {
    /// Load a URDF file. Mesh paths resolve relative to the file's directory and
    /// `cfg.package_roots`.
    pub fn load(
        urdf_path: &Path,
        camera_link: &str,
        cfg: &PhysicsConfig,
    ) -> Result<Arm, RobotError> {
        let xml = std::fs::read_to_string(urdf_path).map_err(|source| RobotError::Io {
            path: urdf_path.display().to_string(),
            source,
        })?;
        let base = urdf_path.parent().unwrap_or(Path::new("."));
        Self::build(
            &xml,
            &urdf_path.display().to_string(),
            base,
            camera_link,
            cfg,
        )
    }

    /// Build from URDF text; relative mesh paths resolve against `base_dir`.
    pub fn from_urdf_str(
        xml: &str,
        base_dir: &Path,
        camera_link: &str,
        cfg: &PhysicsConfig,
    ) -> Result<Arm, RobotError> {
        Self::build(xml, "<string>", base_dir, camera_link, cfg)
    }

    /// Parse, validate, then build the kinematic chain, the multibody and the visuals:
    /// parse → camera mount → model → k chains → held joints → bodies → joints → visuals.
    fn build(
        xml: &str,
        path: &str,
        base_dir: &Path,
        camera_link: &str,
        cfg: &PhysicsConfig,
    ) -> Result<Arm, RobotError> {
        let model = parse_model(xml, path, camera_link, cfg)?;
        let driven = model.driven();
        let (kinematics, names) = kinematic_chains(&model)?;
        // Hold the joints the physics does not drive (fixed by the configuration,
        // following a held mimic leader, or at their default), in k too for link poses.
        let held = held_positions(&model, &driven, &cfg.fixed_joints)?;
        for (&ji, &q) in &held {
            if let Some(node) = kinematics.full_chain.find(&model.robot.joints[ji].name) {
                node.set_joint_position_unchecked(q);
            }
        }
        let tree = BodyTree::new(&model, &driven, &held);
        let floating = cfg.floating_base || model.floating_joint.is_some();
        let mut world = new_world(cfg);
        let root_pose = cfg.base_pose * tree.root_offset;
        let bodies = insert_bodies(&mut world, &model, &tree, root_pose, floating)?;
        let joint_of = insert_joints(&mut world, &model, &tree, &bodies, cfg)?;
        let (kinds, handles, link_ids, dof_ids) = joint_table(&world, &model, &joint_of)?;
        let followers = follower_table(&world, &model, &joint_of)?;
        let damped = model
            .independent
            .iter()
            .copied()
            .zip(dof_ids.iter().copied());
        let damped = damped.chain(
            model
                .followers
                .iter()
                .zip(&followers)
                .map(|(f, fj)| (f.joint, fj.dof_id)),
        );
        configure_multibody(&mut world, handles[0], &model, damped, cfg);
        let drawing = attach_links(&mut world, &model, &tree, &bodies, base_dir, cfg)?;
        let cam_name = &model.robot.links[model.camera].name;
        let camera = tree.link_body[model.camera]
            .map(|(b, offset)| CameraBody {
                body: bodies[b],
                offset,
            })
            .ok_or_else(|| model.invalid(format!("link '{cam_name}'"), "has no body".into()))?;
        let mut arm = Arm {
            path: path.to_string(),
            joints: Joints {
                names,
                limits: model.limits.clone(),
                kinds,
            },
            kinematics,
            physics: Physics {
                world,
                handles,
                link_ids,
                dof_ids,
                followers,
                root_body: bodies[0],
                root_offset: tree.root_offset,
                floating,
                motor_factor: cfg.motor_factor,
                dt: cfg.dt,
            },
            camera,
            drawing,
        };
        arm.kinematics.chain.set_origin(cfg.base_pose);
        let q0: Vec<f64> = arm.joints.limits.iter().map(|l| l.clamp(0.0)).collect();
        arm.set_configuration(&q0)?;
        Ok(arm)
    }

    /// Number of controlled joints.
    pub fn dof(&self) -> usize {
        self.joints.names.len()
    }

    /// The independent movable joints of the camera chain by their URDF names, root first:
    /// the order of `q`, `q̇`, the Jacobian's columns, [`Arm::joint_limits`] and the
    /// telemetry's `q_<name>` columns. `<mimic>` joints, which follow one of these, are
    /// not listed: nothing records them, their position is `multiplier · q_leader +
    /// offset`.
    pub fn joint_names(&self) -> &[String] {
        &self.joints.names
    }

    /// Limits of the controlled joints (narrowed so that no joint following one is driven
    /// past its own limits).
    pub fn joint_limits(&self) -> &[JointLimits] {
        &self.joints.limits
    }

    /// Per controlled joint (the order of `q`): true for a prismatic joint (metres), false
    /// for a revolute one (radians).
    pub fn joint_is_prismatic(&self) -> Vec<bool> {
        self.joints
            .kinds
            .iter()
            .map(|k| *k == Kind::Prismatic)
            .collect()
    }

    /// Physics time step (s).
    pub fn dt(&self) -> f64 {
        self.physics.dt
    }

    /// The URDF file this arm came from (`<string>` for [`Arm::from_urdf_str`]).
    pub fn source(&self) -> &str {
        &self.path
    }

    fn check_q(&self, q: &[f64]) -> Result<(), RobotError> {
        if q.len() != self.dof() {
            return Err(RobotError::BadJointVector(format!(
                "{} values for {} joints",
                q.len(),
                self.dof()
            )));
        }
        if let Some(i) = q.iter().position(|x| !x.is_finite()) {
            return Err(RobotError::BadJointVector(format!(
                "joint '{}' value {} is not finite",
                self.joints.names[i], q[i]
            )));
        }
        Ok(())
    }

    /// Scale all effort limits (motor max forces, the followers' too) by `factor` > 0,
    /// e.g. to simulate weak motors. `joint_limits()` reports the scaled values.
    pub fn scale_effort_limits(&mut self, factor: f64) -> Result<(), RobotError> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(RobotError::Config(format!(
                "effort factor {factor} must be > 0"
            )));
        }
        let n = self.joints.names.len();
        let mb = multibody_mut(
            &mut self.physics.world.multibody_joints,
            self.physics.handles[0],
        );
        for i in 0..n {
            self.joints.limits[i].effort *= factor;
            if let Some(link) = mb.link_mut(self.physics.link_ids[i]) {
                link.joint
                    .data
                    .set_motor_max_force(self.joints.kinds[i].axis(), self.joints.limits[i].effort);
            }
        }
        for f in &mut self.physics.followers {
            f.effort *= factor;
            if let Some(link) = mb.link_mut(f.link_id) {
                link.joint.data.set_motor_max_force(f.kind.axis(), f.effort);
            }
        }
        Ok(())
    }

    /// Teleport both the kinematic chain and the physics to configuration `q` (within the
    /// position limits) with zero velocities; the followers to their leaders' coupled
    /// positions.
    pub fn set_configuration(&mut self, q: &[f64]) -> Result<(), RobotError> {
        self.check_q(q)?;
        for (i, (&qi, l)) in q.iter().zip(&self.joints.limits).enumerate() {
            if qi < l.lower || qi > l.upper {
                return Err(RobotError::OutOfLimits {
                    joint: self.joints.names[i].clone(),
                    value: qi,
                    lower: l.lower,
                    upper: l.upper,
                });
            }
        }
        self.kinematics_at(q, |_| ());
        let ndofs = multibody_mut(
            &mut self.physics.world.multibody_joints,
            self.physics.handles[0],
        )
        .ndofs();
        let mut disp = vec![0.0; ndofs];
        self.place_followers(q, &mut disp);
        let world = &mut self.physics.world;
        let mb = multibody_mut(&mut world.multibody_joints, self.physics.handles[0]);
        for i in 0..q.len() {
            let link = mb.link(self.physics.link_ids[i]).expect("link exists");
            let cur = link.joint.coords()[self.joints.kinds[i].coord()];
            disp[self.physics.dof_ids[i]] = q[i] - cur;
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&world.bodies, false);
        mb.update_rigid_bodies(&mut world.bodies, true);
        for (_, rb) in world.bodies.iter_mut() {
            rb.set_linvel(Default::default(), true);
            rb.set_angvel(Default::default(), true);
        }
        Ok(())
    }

    /// Joint positions and velocities from the physics.
    pub fn joint_state(&self) -> (Vec<f64>, Vec<f64>) {
        let (mb, _) = self
            .physics
            .world
            .multibody_joints
            .get(self.physics.handles[0])
            .expect("multibody exists");
        let vel = mb.generalized_velocity();
        let mut q = Vec::with_capacity(self.dof());
        let mut qd = Vec::with_capacity(self.dof());
        for i in 0..self.dof() {
            let link = mb.link(self.physics.link_ids[i]).expect("link exists");
            q.push(link.joint.coords()[self.joints.kinds[i].coord()]);
            qd.push(vel[self.physics.dof_ids[i]]);
        }
        (q, qd)
    }

    /// Update the k chain origin from the physics root (floating base only).
    fn sync_base(&self) {
        if self.physics.floating {
            let root = iso_from_glam(self.physics.world.bodies[self.physics.root_body].position());
            self.kinematics
                .chain
                .set_origin(root * self.physics.root_offset.inverse());
        }
    }

    /// World pose of the camera optical frame at configuration `q` (forward kinematics).
    /// Entries of a wrong-length `q` beyond the arm are ignored, missing ones read as 0.
    pub fn camera_pose_fk(&self, q: &[f64]) -> Isometry3<f64> {
        self.kinematics_at(q, |k| k.chain.end_transform())
    }

    /// `f` applied to the kinematics with the serial chain at `q` (see [`Arm::set_k`]),
    /// under the kinematics lock.
    fn kinematics_at<R>(&self, q: &[f64], f: impl FnOnce(&Kinematics) -> R) -> R {
        let _g = self
            .kinematics
            .lock
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        self.set_k(q);
        f(&self.kinematics)
    }

    /// Put the serial chain at `q` (its followers at their coupled positions, those off it
    /// too): entries beyond the arm ignored, missing or non-finite ones read as 0.
    fn set_k(&self, q: &[f64]) {
        let mut qq = vec![0.0; self.dof()];
        for (d, s) in qq.iter_mut().zip(q) {
            *d = if s.is_finite() { *s } else { 0.0 };
        }
        let map = &self.kinematics.map;
        self.kinematics
            .chain
            .set_joint_positions_unchecked(&map.expand(&qq));
        map.place_off_chain(&qq);
    }

    /// The 6×n Jacobian of the camera frame at `q` over the controlled joints: world frame,
    /// linear rows first, reference point the camera origin (so `[v; ω] = J q̇`). With
    /// `<mimic>` joints on the chain, `J = J_full M` (see `ChainMap::reduce`).
    pub fn camera_jacobian(&self, q: &[f64]) -> DMatrix<f64> {
        self.kinematics_at(q, |k| k.map.reduce(k::jacobian(&k.chain)))
    }

    /// Camera pose and Jacobian at `q` in one kinematic pass.
    pub fn camera_pose_and_jacobian(&self, q: &[f64]) -> (Isometry3<f64>, DMatrix<f64>) {
        self.kinematics_at(q, |k| {
            (k.chain.end_transform(), k.map.reduce(k::jacobian(&k.chain)))
        })
    }

    /// World poses of every link from the physics bodies.
    pub fn link_poses(&self) -> Vec<(String, Isometry3<f64>)> {
        self.drawing
            .link_bodies
            .iter()
            .map(|(n, b, off)| {
                (
                    n.clone(),
                    iso_from_glam(self.physics.world.bodies[*b].position()) * off,
                )
            })
            .collect()
    }

    /// World poses of every link from `k` forward kinematics at `q` (held joints at their
    /// held positions, followers at their leaders' coupled positions).
    pub fn link_poses_fk(&self, q: &[f64]) -> Vec<(String, Isometry3<f64>)> {
        self.kinematics_at(q, |k| self.link_poses_of(&k.full_chain, k.chain.origin()))
    }

    /// World poses of the links that have a body, from `full_chain` placed at `origin`.
    fn link_poses_of(
        &self,
        full_chain: &k::Chain<f64>,
        origin: Isometry3<f64>,
    ) -> Vec<(String, Isometry3<f64>)> {
        full_chain.set_origin(origin);
        full_chain.update_transforms();
        let mut out = Vec::new();
        for node in full_chain.iter() {
            // Never hold the link and joint guards at once (same mutex).
            let name = node.link().as_ref().map(|l| l.name.clone());
            let Some(name) = name else { continue };
            if let Some(t) = node.world_transform() {
                if self.drawing.link_bodies.iter().any(|(n, _, _)| *n == name) {
                    out.push((name, t));
                }
            }
        }
        out
    }

    /// One physics step of `dt`: the joint velocity motors track `qdot_command` (clamped to
    /// the velocity limits), bounded by the effort limits; the followers' motors track
    /// their leaders.
    pub fn step(&mut self, qdot_command: &[f64]) -> Result<(), RobotError> {
        self.check_q(qdot_command)?;
        let n = self.joints.names.len();
        let mb = multibody_mut(
            &mut self.physics.world.multibody_joints,
            self.physics.handles[0],
        );
        for (i, &cmd) in qdot_command.iter().enumerate().take(n) {
            let v = cmd.clamp(
                -self.joints.limits[i].velocity,
                self.joints.limits[i].velocity,
            );
            if let Some(link) = mb.link_mut(self.physics.link_ids[i]) {
                link.joint.data.set_motor_velocity(
                    self.joints.kinds[i].axis(),
                    v,
                    self.physics.motor_factor,
                );
            }
        }
        self.drive_followers(qdot_command);
        self.physics.world.step();
        self.sync_base();
        Ok(())
    }

    /// The measured state: encoders, camera pose from the physics body, realised twist.
    pub fn state(&self) -> ArmState {
        let (q, qdot) = self.joint_state();
        let camera_pose = iso_from_glam(self.physics.world.bodies[self.camera.body].position())
            * self.camera.offset;
        let j = self.camera_jacobian(&q);
        let xd = &j * DVector::from_column_slice(&qdot);
        let r = camera_pose.rotation.inverse();
        let realised_twist = Twist::new(
            r * Vector3::new(xd[0], xd[1], xd[2]),
            r * Vector3::new(xd[3], xd[4], xd[5]),
        );
        ArmState {
            q,
            qdot,
            camera_pose,
            realised_twist,
        }
    }

    /// Every visual of the arm at its current physics pose, those on the camera's own
    /// rigid body marked ([`VisualInstance::camera_body`]).
    pub fn visuals(&self) -> Vec<VisualInstance> {
        self.drawing
            .visuals
            .iter()
            .map(|v| VisualInstance {
                link: v.link.clone(),
                mesh: v.mesh.clone(),
                world_pose: iso_from_glam(self.physics.world.bodies[v.body].position()) * v.local,
                scale: v.scale,
                color: v.color,
                camera_body: v.body == self.camera.body,
            })
            .collect()
    }
}

/// The arm's multibody (every controlled joint belongs to the one multibody of `handle`).
fn multibody_mut(joints: &mut MultibodyJointSet, handle: MultibodyJointHandle) -> &mut Multibody {
    let (mb, _) = joints.get_mut(handle).expect("the arm's multibody exists");
    mb
}

/// Read and parse the URDF file at `path` (urdf-rs), errors as `parse_error` gives them.
pub fn read_urdf(path: &std::path::Path) -> Result<urdf_rs::Robot, RobotError> {
    urdf_rs::read_file(path).map_err(|source| {
        let shown = path.display().to_string();
        match std::fs::read_to_string(path) {
            Ok(xml) => parse_error(&xml, &shown, source),
            Err(_) => RobotError::Parse {
                path: shown,
                source,
            },
        }
    })
}

/// Why a URDF did not parse: where the XML is malformed when it is (urdf-rs's own message,
/// e.g. "No elements found", names no line), else urdf-rs's schema error.
fn parse_error(xml: &str, path: &str, source: urdf_rs::UrdfError) -> RobotError {
    match roxmltree::Document::parse(xml) {
        Err(e) => {
            let (line, column) = match e {
                // A truncated file: the parser gives no position; it stopped at the end.
                roxmltree::Error::UnexpectedEndOfStream | roxmltree::Error::UnclosedRootNode => {
                    end_of(xml)
                }
                _ => (e.pos().row, e.pos().col),
            };
            RobotError::MalformedXml {
                path: path.to_string(),
                line,
                column,
                message: e.to_string(),
            }
        }
        Ok(_) => RobotError::Parse {
            path: path.to_string(),
            source,
        },
    }
}

/// The 1-based line and column just past the last character of `text`.
fn end_of(text: &str) -> (u32, u32) {
    let line = text.matches('\n').count() + 1;
    let column = text.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line as u32, column as u32)
}

/// Check the configuration, parse the URDF, add the camera mount and validate the tree.
fn parse_model(
    xml: &str,
    path: &str,
    camera_link: &str,
    cfg: &PhysicsConfig,
) -> Result<Model, RobotError> {
    check_cfg(cfg)?;
    let mut robot =
        urdf_rs::read_from_string(xml).map_err(|source| parse_error(xml, path, source))?;
    let camera_link = match &cfg.camera_mount {
        Some(m) => mount_camera(&mut robot, path, m)?,
        None => camera_link,
    };
    Model::new(path, robot, camera_link, &cfg.joint_overrides)
}

/// The `k` chain of the whole tree and the serial chain root → camera (checked to hold the
/// model's camera-chain joints in the same order), with the names of the controlled joints.
fn kinematic_chains(model: &Model) -> Result<(Kinematics, Vec<String>), RobotError> {
    let robot = &model.robot;
    let full_chain: k::Chain<f64> = k::Chain::from(robot);
    let cam_name = &robot.links[model.camera].name;
    let end = full_chain.find_link(cam_name).ok_or_else(|| {
        model.invalid(
            format!("link '{cam_name}'"),
            "not found in the kinematic chain".into(),
        )
    })?;
    let chain = k::SerialChain::from_end(end);
    if chain.dof() != model.path_joints.len() {
        return Err(model.invalid(
            format!("link '{cam_name}'"),
            format!(
                "kinematic chain has {} joints, expected {}",
                chain.dof(),
                model.path_joints.len()
            ),
        ));
    }
    let names: Vec<String> = chain.iter_joints().map(|j| j.name.clone()).collect();
    for (n, &ji) in names.iter().zip(&model.path_joints) {
        if *n != robot.joints[ji].name {
            return Err(model.invalid(
                format!("joint '{n}'"),
                "joint order differs between kinematics and the URDF tree".into(),
            ));
        }
    }
    let map = ChainMap::new(model, &full_chain);
    let names = model
        .independent
        .iter()
        .map(|&ji| robot.joints[ji].name.clone())
        .collect();
    let kinematics = Kinematics {
        chain,
        full_chain,
        map,
        lock: Mutex::new(()),
    };
    Ok((kinematics, names))
}

/// One physics body: links welded together by fixed (or held) joints.
struct BodyDef {
    /// The link at the top of the group.
    top: usize,
    /// The joint moving this body: (parent body, joint index, joint frame in the parent
    /// body); `None` for the root body.
    joint: Option<(usize, usize, Isometry3<f64>)>,
    /// The links' masses, in the body frame.
    mass: MassAcc,
}

/// The links grouped into physics bodies.
struct BodyTree {
    /// The bodies, root first, each after its parent.
    bodies: Vec<BodyDef>,
    /// Per link: its body and its pose in the body frame (`None` off the tree).
    link_body: Vec<Option<(usize, Isometry3<f64>)>>,
    /// Pose of the physics root body relative to the URDF root link.
    root_offset: Isometry3<f64>,
}

impl BodyTree {
    /// Walk the tree from the physics root: a driven joint (camera chain or follower)
    /// starts a new body, any other joint welds its child to the parent's body (at its
    /// held position).
    fn new(model: &Model, driven: &[bool], held: &HashMap<usize, f64>) -> Self {
        let robot = &model.robot;
        let (phys_root, root_offset) = match model.floating_joint {
            Some(fj) => (model.child_of(fj), pose_of(&robot.joints[fj].origin)),
            None => (model.root, Isometry3::identity()),
        };
        let mut link_body: Vec<Option<(usize, Isometry3<f64>)>> = vec![None; robot.links.len()];
        let mut bodies = vec![BodyDef {
            top: phys_root,
            joint: None,
            mass: MassAcc::default(),
        }];
        link_body[phys_root] = Some((0, Isometry3::identity()));
        let mut stack = vec![phys_root];
        while let Some(l) = stack.pop() {
            let (b, off) = link_body[l].expect("visited link has a body");
            bodies[b].mass.add(&off, &robot.links[l].inertial);
            for &ji in &model.child_joints[l] {
                let j = &robot.joints[ji];
                let c = model.child_of(ji);
                if driven[ji] {
                    let frame1 = off * pose_of(&j.origin) * x_to(&axis_of(j));
                    bodies.push(BodyDef {
                        top: c,
                        joint: Some((b, ji, frame1)),
                        mass: MassAcc::default(),
                    });
                    link_body[c] = Some((bodies.len() - 1, Isometry3::identity()));
                } else {
                    let motion = match held.get(&ji) {
                        Some(&q) => joint_motion(j, q),
                        None => Isometry3::identity(),
                    };
                    link_body[c] = Some((b, off * pose_of(&j.origin) * motion));
                }
                stack.push(c);
            }
        }
        Self {
            bodies,
            link_body,
            root_offset,
        }
    }
}

/// An empty rapier world with the configured gravity, step and solver iterations.
fn new_world(cfg: &PhysicsConfig) -> PhysicsWorld {
    let mut world = PhysicsWorld {
        gravity: vec_to_glam(&Vector3::from(cfg.gravity)),
        ..Default::default()
    };
    world.integration_parameters.dt = cfg.dt;
    world.integration_parameters.num_solver_iterations = cfg.solver_iterations.max(1);
    world.integration_parameters.num_internal_pgs_iterations = cfg.pgs_iterations.max(1);
    world
}

/// Insert one rigid body per [`BodyDef`] at its pose for zero joint positions (the root
/// fixed unless the base floats); returns their handles in body order.
fn insert_bodies(
    world: &mut PhysicsWorld,
    model: &Model,
    tree: &BodyTree,
    root_pose: Isometry3<f64>,
    floating: bool,
) -> Result<Vec<RigidBodyHandle>, RobotError> {
    let robot = &model.robot;
    let mut handles = Vec::with_capacity(tree.bodies.len());
    let mut poses: Vec<Isometry3<f64>> = Vec::with_capacity(tree.bodies.len());
    for (bi, b) in tree.bodies.iter().enumerate() {
        let dynamic = bi > 0 || floating;
        let pose = match &b.joint {
            None => root_pose,
            Some((pb, ji, frame1)) => {
                let r = x_to(&axis_of(&robot.joints[*ji]));
                poses[*pb]
                    * frame1
                    * Isometry3::from_parts(na::Translation3::identity(), r.inverse())
            }
        };
        poses.push(pose);
        let mut builder = if dynamic {
            RigidBodyBuilder::dynamic()
        } else {
            RigidBodyBuilder::fixed()
        }
        .pose(iso_to_glam(&pose))
        .can_sleep(false)
        .linear_damping(0.0)
        .angular_damping(0.0);
        if dynamic {
            builder = builder.additional_mass_properties(mass_properties(model, b)?);
        }
        handles.push(world.bodies.insert(builder.build()));
    }
    Ok(handles)
}

/// Rapier mass properties of a moving body; a body without mass is an error naming its top
/// link and what moves it.
fn mass_properties(model: &Model, b: &BodyDef) -> Result<MassProperties, RobotError> {
    let robot = &model.robot;
    let Some((mass, com, moments, frame)) = b.mass.total() else {
        let by = match &b.joint {
            Some((_, ji, _)) => format!(" (moved by joint '{}')", robot.joints[*ji].name),
            None => " (floating base)".into(),
        };
        return Err(model.invalid(
            format!("link '{}'", robot.links[b.top].name),
            format!("zero mass{by}: <inertial><mass> must be > 0 for a moving link"),
        ));
    };
    Ok(MassProperties::with_principal_inertia_frame(
        vec_to_glam(&com),
        mass,
        vec_to_glam(&moments),
        rotmat_to_glam(&frame),
    ))
}

/// The multibody joint handle and kind of each camera-chain joint, by URDF joint index.
type JointHandles = HashMap<usize, (MultibodyJointHandle, Kind)>;

/// Insert a multibody joint (motor bounded by the effort limit, position limits when
/// finite) for every body moved by a driven joint: a velocity motor for a controlled
/// joint, a position-and-velocity motor for a follower ([`FOLLOWER_STIFFNESS`]); then
/// settle the root type.
fn insert_joints(
    world: &mut PhysicsWorld,
    model: &Model,
    tree: &BodyTree,
    bodies: &[RigidBodyHandle],
    cfg: &PhysicsConfig,
) -> Result<JointHandles, RobotError> {
    let mut joint_of = HashMap::new();
    for (bi, b) in tree.bodies.iter().enumerate() {
        let Some((pb, ji, frame1)) = &b.joint else {
            continue;
        };
        let j = &model.robot.joints[*ji];
        let kind = if j.joint_type == urdf_rs::JointType::Prismatic {
            Kind::Prismatic
        } else {
            Kind::Revolute
        };
        let mask = match kind {
            Kind::Revolute => JointAxesMask::LOCKED_REVOLUTE_AXES,
            Kind::Prismatic => JointAxesMask::LOCKED_PRISMATIC_AXES,
        };
        let frame2 = Isometry3::from_parts(na::Translation3::identity(), x_to(&axis_of(j)));
        let lim = model.driven_limits(*ji).ok_or_else(|| {
            model.invalid(
                format!("joint '{}'", j.name),
                "is not a driven joint".into(),
            )
        })?;
        let builder = GenericJointBuilder::new(mask)
            .local_frame1(iso_to_glam(frame1))
            .local_frame2(iso_to_glam(&frame2))
            .contacts_enabled(false);
        let builder = if model.independent.contains(ji) {
            builder.motor_velocity(kind.axis(), 0.0, cfg.motor_factor)
        } else {
            builder.set_motor(kind.axis(), 0.0, 0.0, FOLLOWER_STIFFNESS, 0.0)
        };
        let mut gj = builder.motor_max_force(kind.axis(), lim.effort);
        if lim.is_bounded() {
            gj = gj.limits(kind.axis(), [lim.lower, lim.upper]);
        }
        let h = world
            .multibody_joints
            .insert(bodies[*pb], bodies[bi], gj.build(), true)
            .ok_or_else(|| {
                model.invalid(
                    format!("joint '{}'", j.name),
                    "rapier rejected the joint".into(),
                )
            })?;
        joint_of.insert(*ji, (h, kind));
    }
    // Settle the root type (fixed or free) so that the dof layout is final.
    if let Some((h, _)) = joint_of.values().next() {
        multibody_mut(&mut world.multibody_joints, *h).forward_kinematics(&world.bodies, true);
    }
    Ok(joint_of)
}

/// Per controlled joint, in `q` order: kind, multibody joint handle, multibody link id and
/// generalised-coordinate index.
type JointTable = (Vec<Kind>, Vec<MultibodyJointHandle>, Vec<usize>, Vec<usize>);

/// The [`JointTable`] of the inserted multibody.
fn joint_table(
    world: &PhysicsWorld,
    model: &Model,
    joint_of: &JointHandles,
) -> Result<JointTable, RobotError> {
    let (mut kinds, mut handles, mut link_ids, mut dof_ids) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for &ji in &model.independent {
        let (h, kind) = joint_of[&ji];
        let missing = |what: &str| {
            model.invalid(
                format!("joint '{}'", model.robot.joints[ji].name),
                what.into(),
            )
        };
        let (mb, link_id) = world
            .multibody_joints
            .get(h)
            .ok_or_else(|| missing("missing in multibody"))?;
        let link = mb.link(link_id).ok_or_else(|| missing("missing link"))?;
        handles.push(h);
        kinds.push(kind);
        link_ids.push(link_id);
        dof_ids.push(link.assembly_id());
    }
    Ok((kinds, handles, link_ids, dof_ids))
}

/// No self-contacts; joint damping from the URDF `<dynamics damping>` when enabled, for
/// each `(joint, generalised coordinate)` of `driven`.
fn configure_multibody(
    world: &mut PhysicsWorld,
    handle: MultibodyJointHandle,
    model: &Model,
    driven: impl Iterator<Item = (usize, usize)>,
    cfg: &PhysicsConfig,
) {
    let mb = multibody_mut(&mut world.multibody_joints, handle);
    mb.set_self_contacts_enabled(false);
    let damping = mb.damping_mut();
    damping.fill(0.0);
    if !cfg.joint_damping {
        return;
    }
    for (ji, dof) in driven {
        if let Some(d) = &model.robot.joints[ji].dynamics {
            if d.damping.is_finite() && d.damping > 0.0 {
                damping[dof] = d.damping;
            }
        }
    }
}

/// Every link's body and offset, its visuals, and (when configured) its colliders.
fn attach_links(
    world: &mut PhysicsWorld,
    model: &Model,
    tree: &BodyTree,
    bodies: &[RigidBodyHandle],
    base_dir: &Path,
    cfg: &PhysicsConfig,
) -> Result<Drawing, RobotError> {
    let mut drawing = Drawing {
        link_bodies: Vec::new(),
        visuals: Vec::new(),
    };
    let mut mesh_cache = MeshCache::new();
    for (li, l) in model.robot.links.iter().enumerate() {
        let Some((b, off)) = tree.link_body[li] else {
            continue;
        };
        let body = bodies[b];
        drawing.link_bodies.push((l.name.clone(), body, off));
        let ctx = LinkCtx {
            model,
            base_dir,
            cfg,
            body,
            off,
        };
        link_visuals(&ctx, l, &mut mesh_cache, &mut drawing.visuals)?;
        if cfg.colliders {
            link_colliders(world, &ctx, l, &mut mesh_cache)?;
        }
    }
    Ok(drawing)
}

/// Colliders for the collision geometry of link `l`, in a group that never collides with
/// itself (the arm's links pass through each other).
fn link_colliders(
    world: &mut PhysicsWorld,
    ctx: &LinkCtx<'_>,
    l: &urdf_rs::Link,
    cache: &mut MeshCache,
) -> Result<(), RobotError> {
    let group = InteractionGroups::new(
        Group::GROUP_1,
        Group::ALL.difference(Group::GROUP_1),
        InteractionTestMode::And,
    );
    for (ci, c) in l.collision.iter().enumerate() {
        let local = ctx.off * pose_of(&c.origin);
        let element = format!("link '{}' collision #{ci}", l.name);
        let builder = collider_of(&c.geometry, ctx.base_dir, ctx.cfg, cache)
            .map_err(|e| with_element(e, ctx.model, element))?;
        if let Some((shape_pose, cb)) = builder {
            let col = cb
                .position(iso_to_glam(&(local * shape_pose)))
                .density(0.0)
                .collision_groups(group)
                .build();
            world
                .colliders
                .insert_with_parent(col, ctx.body, &mut world.bodies);
        }
    }
    Ok(())
}

/// Name of the optical frame link a [`CameraMount`](super::CameraMount) adds.
pub const MOUNT_LINK: &str = "camera_mount_optical_frame";

/// Add the mount's optical frame to `robot` as a massless link on a fixed joint from the
/// mount's parent link; returns the new link's name.
fn mount_camera(
    robot: &mut urdf_rs::Robot,
    path: &str,
    mount: &super::CameraMount,
) -> Result<&'static str, RobotError> {
    let invalid = |message: String| RobotError::Invalid {
        path: path.to_string(),
        element: "camera_mount".into(),
        message,
    };
    if !robot.links.iter().any(|l| l.name == mount.parent) {
        let names: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
        return Err(invalid(format!(
            "parent link '{}' not found (links: {})",
            mount.parent,
            names.join(", ")
        )));
    }
    if robot.links.iter().any(|l| l.name == MOUNT_LINK) {
        return Err(invalid(format!(
            "the URDF already has a link named '{MOUNT_LINK}'"
        )));
    }
    if !mount.xyz.iter().chain(&mount.rpy).all(|x| x.is_finite()) {
        return Err(invalid("xyz/rpy not finite".into()));
    }
    robot.links.push(urdf_rs::Link {
        name: MOUNT_LINK.into(),
        inertial: Default::default(),
        visual: Vec::new(),
        collision: Vec::new(),
    });
    robot.joints.push(urdf_rs::Joint {
        name: format!("{MOUNT_LINK}_joint"),
        joint_type: urdf_rs::JointType::Fixed,
        origin: urdf_rs::Pose {
            xyz: urdf_rs::Vec3(mount.xyz),
            rpy: urdf_rs::Vec3(mount.rpy),
        },
        parent: urdf_rs::LinkName {
            link: mount.parent.clone(),
        },
        child: urdf_rs::LinkName {
            link: MOUNT_LINK.into(),
        },
        axis: Default::default(),
        limit: Default::default(),
        calibration: None,
        dynamics: None,
        mimic: None,
        safety_controller: None,
    });
    Ok(MOUNT_LINK)
}

/// `fixed`: each name a movable joint off the camera chain, not a mimic, its value within
/// the joint's limits.
fn check_fixed_joints(
    model: &Model,
    fixed: &std::collections::BTreeMap<String, f64>,
) -> Result<(), RobotError> {
    let robot = &model.robot;
    let index_of = |name: &str| robot.joints.iter().position(|j| j.name == name);
    for (name, &v) in fixed {
        let el = format!("fixed_joints.{name}");
        let Some(ji) = index_of(name).filter(|&ji| is_movable(&robot.joints[ji].joint_type)) else {
            return Err(model.invalid(el, "names no movable joint of the URDF".into()));
        };
        let j = &robot.joints[ji];
        if model.path_joints.contains(&ji) {
            return Err(model.invalid(
                el,
                "is a joint of the camera chain (the controller moves it)".into(),
            ));
        }
        if let Some(m) = &j.mimic {
            return Err(model.invalid(
                el,
                format!("is a mimic joint: it follows '{}', set that one", m.joint),
            ));
        }
        let lim = super::model::limits_of(j, None).map_err(|m| model.invalid(el.clone(), m))?;
        if !(v.is_finite() && v >= lim.lower && v <= lim.upper) {
            return Err(model.invalid(
                el,
                format!(
                    "value {v} outside the joint's limits [{}, {}]",
                    lim.lower, lim.upper
                ),
            ));
        }
    }
    Ok(())
}

/// Positions of the movable joints the physics does not drive (`driven` false), which are
/// held: the configured value (`fixed`, within the joint's limits), `multiplier · leader +
/// offset` for a `<mimic>` joint of a held leader, or the default (0 clamped into the
/// limits).
fn held_positions(
    model: &Model,
    driven: &[bool],
    fixed: &std::collections::BTreeMap<String, f64>,
) -> Result<HashMap<usize, f64>, RobotError> {
    check_fixed_joints(model, fixed)?;
    let robot = &model.robot;
    let mut held = HashMap::new();
    for (ji, j) in robot.joints.iter().enumerate() {
        if !is_movable(&j.joint_type) || driven[ji] {
            continue;
        }
        let el = || format!("joint '{}'", j.name);
        let coupling = first_leader(robot, ji)
            .map_err(|e| model.invalid(el(), e.to_string()))?
            .unwrap_or_else(|| Coupling::identity(ji));
        let lead = &robot.joints[coupling.leader];
        let base = match fixed.get(&lead.name) {
            Some(&v) => v,
            None => default_position(lead),
        };
        let q = coupling.position(base);
        if !q.is_finite() {
            return Err(model.invalid(
                el(),
                "<mimic multiplier/offset> give a non-finite position".into(),
            ));
        }
        held.insert(ji, q);
    }
    Ok(held)
}

/// 0 clamped into the joint's URDF position limits (0 for a continuous joint).
fn default_position(j: &urdf_rs::Joint) -> f64 {
    match super::model::limits_of(j, None) {
        Ok(l) if l.is_bounded() => l.clamp(0.0),
        _ => 0.0,
    }
}

fn with_element(e: RobotError, model: &Model, element: String) -> RobotError {
    match e {
        RobotError::MeshNotFound { filename, tried } => model.invalid(
            element,
            format!("mesh file '{filename}' not found (looked in: {tried})"),
        ),
        RobotError::Mesh { path, message } => {
            model.invalid(element, format!("cannot load mesh '{path}': {message}"))
        }
        other => other,
    }
}

/// The parts of a mesh file: a mesh and the file's material colour, if any.
type MeshPart = (Arc<TriMesh>, Option<[f32; 4]>);

/// Mesh files loaded so far, by path (a file used by several visuals is read once).
type MeshCache = HashMap<std::path::PathBuf, Arc<Vec<MeshPart>>>;

fn mesh_scale(scale: &Option<urdf_rs::Vec3>) -> [f64; 3] {
    scale.as_ref().map(|s| s.0).unwrap_or([1.0; 3])
}

fn load_cached(path: &Path, cache: &mut MeshCache) -> Result<Arc<Vec<MeshPart>>, RobotError> {
    if let Some(m) = cache.get(path) {
        return Ok(m.clone());
    }
    let parts: Vec<MeshPart> = load_mesh_parts(path)?
        .into_iter()
        .map(|p| (Arc::new(p.mesh), p.color))
        .collect();
    let m = Arc::new(parts);
    cache.insert(path.to_path_buf(), m.clone());
    Ok(m)
}

/// The drawable mesh parts and scale of a URDF geometry (none when `load` is false; mesh
/// files are still resolved so a missing file is reported).
fn geometry_mesh(
    g: &urdf_rs::Geometry,
    base_dir: &Path,
    cfg: &PhysicsConfig,
    cache: &mut MeshCache,
    load: bool,
) -> Result<(Vec<MeshPart>, [f64; 3]), RobotError> {
    use urdf_rs::Geometry as G;
    let bad = |m: String| RobotError::Mesh {
        path: "<primitive>".into(),
        message: m,
    };
    let mesh = match g {
        G::Box { size } => {
            if !size.0.iter().all(|s| s.is_finite() && *s > 0.0) {
                return Err(bad(format!("box size {:?} must be positive", size.0)));
            }
            box_mesh(size.0)
        }
        G::Cylinder { radius, length } => {
            if !(*radius > 0.0 && *length > 0.0 && radius.is_finite() && length.is_finite()) {
                return Err(bad(format!(
                    "cylinder radius {radius} length {length} must be positive"
                )));
            }
            cylinder_mesh(*radius, *length, 32)
        }
        G::Capsule { radius, length } => {
            if !(*radius > 0.0 && *length >= 0.0 && radius.is_finite() && length.is_finite()) {
                return Err(bad(format!(
                    "capsule radius {radius} length {length} invalid"
                )));
            }
            capsule_mesh(*radius, *length, 16, 32)
        }
        G::Sphere { radius } => {
            if !(*radius > 0.0 && radius.is_finite()) {
                return Err(bad(format!("sphere radius {radius} must be positive")));
            }
            sphere_mesh(*radius, 16, 32)
        }
        G::Mesh { filename, scale } => {
            let p = resolve_mesh_path(filename, base_dir, &cfg.package_roots)?;
            let s = mesh_scale(scale);
            if !s.iter().all(|x| x.is_finite() && *x != 0.0) {
                return Err(bad(format!("mesh scale {s:?} invalid")));
            }
            if !load {
                return Ok((Vec::new(), s));
            }
            return Ok((load_cached(&p, cache)?.as_ref().clone(), s));
        }
    };
    if !load {
        return Ok((Vec::new(), [1.0; 3]));
    }
    Ok((vec![(Arc::new(mesh), None)], [1.0; 3]))
}

/// A collider for a URDF collision geometry: (pose of the rapier shape in the geometry
/// frame, builder). Cylinders and capsules are along z in URDF, along y in rapier.
fn collider_of(
    g: &urdf_rs::Geometry,
    base_dir: &Path,
    cfg: &PhysicsConfig,
    cache: &mut MeshCache,
) -> Result<Option<(Isometry3<f64>, ColliderBuilder)>, RobotError> {
    use urdf_rs::Geometry as G;
    let z_to_y = Isometry3::rotation(Vector3::x() * std::f64::consts::FRAC_PI_2);
    Ok(match g {
        G::Box { size } => Some((
            Isometry3::identity(),
            ColliderBuilder::cuboid(size.0[0] * 0.5, size.0[1] * 0.5, size.0[2] * 0.5),
        )),
        G::Cylinder { radius, length } => {
            Some((z_to_y, ColliderBuilder::cylinder(length * 0.5, *radius)))
        }
        G::Capsule { radius, length } => {
            Some((z_to_y, ColliderBuilder::capsule_y(length * 0.5, *radius)))
        }
        G::Sphere { radius } => Some((Isometry3::identity(), ColliderBuilder::ball(*radius))),
        G::Mesh { filename, scale } => {
            let p = resolve_mesh_path(filename, base_dir, &cfg.package_roots)?;
            let s = mesh_scale(scale);
            let parts = load_cached(&p, cache)?;
            let pts: Vec<_> = parts
                .iter()
                .flat_map(|(m, _)| m.positions.iter())
                .map(|v| {
                    vec_to_glam(&Vector3::new(
                        v[0] as f64 * s[0],
                        v[1] as f64 * s[1],
                        v[2] as f64 * s[2],
                    ))
                })
                .collect();
            let cb = ColliderBuilder::convex_hull(&pts).ok_or_else(|| RobotError::Mesh {
                path: p.display().to_string(),
                message: "convex hull failed (degenerate mesh)".into(),
            })?;
            Some((Isometry3::identity(), cb))
        }
    })
}
