//! URDF validation and the link/joint tree shared by the kinematic and physics builders.

use super::mimic::{constrain_leader, first_leader, Coupling};
use super::{JointLimits, LimitOverride, RobotError};
use crate::na::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::collections::HashMap;
use urdf_rs::JointType;

/// A movable joint that follows an independent joint of the camera chain.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Follower {
    /// The joint (index into `robot.joints`).
    pub joint: usize,
    /// Its first leader as an entry of [`Model::independent`], with the composed
    /// multiplier and offset.
    pub coupling: Coupling,
    /// Its own limits.
    pub limits: JointLimits,
}

/// A validated URDF tree.
pub(crate) struct Model {
    /// File name used in messages.
    pub path: String,
    /// The parsed robot.
    pub robot: urdf_rs::Robot,
    /// Link name → index into `robot.links`.
    pub link_index: HashMap<String, usize>,
    /// Per link: joints whose parent it is.
    pub child_joints: Vec<Vec<usize>>,
    /// The URDF root link.
    pub root: usize,
    /// The camera link.
    pub camera: usize,
    /// Movable joints on the root → camera path, root first (mimic joints included).
    pub path_joints: Vec<usize>,
    /// Per entry of `path_joints`: the entry of `independent` it follows.
    pub coupling: Vec<Coupling>,
    /// The independent joints of `path_joints`: the controller's joint space, root first.
    pub independent: Vec<usize>,
    /// Limits of `independent`, narrowed by the limits of the joints that follow them.
    pub limits: Vec<JointLimits>,
    /// Every `<mimic>` joint whose first leader is an independent joint, on the camera
    /// chain or off it: driven to follow it.
    pub followers: Vec<Follower>,
    /// A URDF `floating` joint from the (massless) root: its index.
    pub floating_joint: Option<usize>,
}

/// The limits of movable joint `j`: its `<limit>` (±∞ position limits for a continuous
/// joint), the `<safety_controller>` soft range in place of the position range when
/// present, then any field of `over` in place of the URDF's.
pub(crate) fn limits_of(
    j: &urdf_rs::Joint,
    over: Option<&LimitOverride>,
) -> Result<JointLimits, String> {
    let lim = &j.limit;
    let (mut lower, mut upper) = if j.joint_type == JointType::Continuous {
        (f64::NEG_INFINITY, f64::INFINITY)
    } else {
        (lim.lower, lim.upper)
    };
    if let Some(sc) = &j.safety_controller {
        lower = sc.soft_lower_limit;
        upper = sc.soft_upper_limit;
    }
    let (mut velocity, mut effort) = (lim.velocity, lim.effort);
    if let Some(o) = over {
        lower = o.lower.unwrap_or(lower);
        upper = o.upper.unwrap_or(upper);
        velocity = o.velocity.unwrap_or(velocity);
        effort = o.effort.unwrap_or(effort);
    }
    let continuous = j.joint_type == JointType::Continuous
        && lower == f64::NEG_INFINITY
        && upper == f64::INFINITY;
    let bounded = lower.is_finite() && upper.is_finite() && lower < upper;
    if !(continuous || bounded) {
        let from = match (over, &j.safety_controller) {
            (Some(o), _) if o.lower.is_some() || o.upper.is_some() => "the override's",
            (_, Some(_)) => "<safety_controller soft_lower_limit/soft_upper_limit>",
            _ => "<limit lower/upper>",
        };
        return Err(format!(
            "position limits [{lower}, {upper}] (from {from}) must be finite with lower < upper"
        ));
    }
    if !(velocity.is_finite() && velocity > 0.0) {
        return Err(format!("velocity limit {velocity} must be positive"));
    }
    if !(effort.is_finite() && effort > 0.0) {
        return Err(format!("effort limit {effort} must be positive"));
    }
    Ok(JointLimits {
        lower,
        upper,
        velocity,
        effort,
    })
}

/// `origin` of a URDF element as an isometry (rpy = fixed-axis roll, pitch, yaw).
pub(crate) fn pose_of(p: &urdf_rs::Pose) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(p.xyz[0], p.xyz[1], p.xyz[2]),
        UnitQuaternion::from_euler_angles(p.rpy[0], p.rpy[1], p.rpy[2]),
    )
}

/// True for joint types that move (and become physics joints).
pub(crate) fn is_movable(t: &JointType) -> bool {
    matches!(
        t,
        JointType::Revolute | JointType::Continuous | JointType::Prismatic
    )
}

/// The joint's unit axis (validated non-zero).
pub(crate) fn axis_of(j: &urdf_rs::Joint) -> Vector3<f64> {
    let a = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
    a / a.norm()
}

/// The rigid motion of a movable joint at position `q` (rotation about or translation
/// along its axis), in the joint frame.
pub(crate) fn joint_motion(j: &urdf_rs::Joint, q: f64) -> Isometry3<f64> {
    let a = axis_of(j);
    match j.joint_type {
        JointType::Prismatic => Isometry3::translation(a.x * q, a.y * q, a.z * q),
        JointType::Revolute | JointType::Continuous => {
            Isometry3::from_parts(Translation3::identity(), UnitQuaternion::new(a * q))
        }
        _ => Isometry3::identity(),
    }
}

/// The inertia tensor of a link's `<inertial>` about its centre of mass, in the link frame.
pub(crate) fn inertia_in_link(i: &urdf_rs::Inertial) -> Matrix3<f64> {
    let t = &i.inertia;
    let m = Matrix3::new(
        t.ixx, t.ixy, t.ixz, //
        t.ixy, t.iyy, t.iyz, //
        t.ixz, t.iyz, t.izz,
    );
    let r = pose_of(&i.origin).rotation.to_rotation_matrix();
    r.matrix() * m * r.matrix().transpose()
}

/// Why the camera chain of a URDF cannot be walked.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub(crate) enum ChainError {
    /// The chain's end link is not a link of the URDF.
    #[error("no link named `{link}` in the URDF (links: {available})")]
    UnknownLink {
        /// The requested link.
        link: String,
        /// The links the URDF does have.
        available: String,
    },
    /// Walking up from the link never reaches a root.
    #[error("the URDF's joints form a loop")]
    Loop,
    /// A `<mimic>` element that cannot be followed.
    #[error("joint `{joint}`: {message}")]
    BadMimic {
        /// The mimic joint.
        joint: String,
        /// What is wrong with it.
        message: String,
    },
    /// A `<mimic>` joint of the camera chain whose first leader is not on the chain: the
    /// controller could not move it.
    #[error("joint `{joint}` of the camera chain is a <mimic> joint following `{leader}`, which is not a joint of the camera chain: not supported")]
    LeaderOffChain {
        /// The mimic joint.
        joint: String,
        /// Its first leader.
        leader: String,
    },
}

/// The movable joints between the root link and a link, and how they move.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct CameraChain {
    /// The movable joints (revolute, continuous, prismatic; mimic joints included) on the
    /// path from the root link down to the link, root first, as indices into
    /// `robot.joints`. Fixed joints on the path weld links and are skipped.
    pub joints: Vec<usize>,
    /// The independent joints of `joints` (no `<mimic>`), root first: the joints the
    /// controller moves, the order of its joint vector.
    pub independent: Vec<usize>,
    /// Per entry of `joints`: the entry of `independent` it follows, with the composed
    /// multiplier and offset (1 and 0 for an independent joint).
    pub coupling: Vec<Coupling>,
}

/// The camera chain ending at `link`: its movable joints, the independent ones among them
/// and how every one follows an independent joint (a `<mimic>` joint of the chain follows
/// its first leader, which must be on the chain too).
///
/// This is the one definition of "the joints the controller moves", used by the arm and by
/// scenario validation alike.
pub(crate) fn camera_chain(robot: &urdf_rs::Robot, link: &str) -> Result<CameraChain, ChainError> {
    if !robot.links.iter().any(|l| l.name == link) {
        return Err(ChainError::UnknownLink {
            link: link.to_string(),
            available: link_names(robot),
        });
    }
    let mut joints = Vec::new();
    let mut current = link;
    let mut steps = 0;
    while let Some(ji) = robot.joints.iter().position(|j| j.child.link == current) {
        let j = &robot.joints[ji];
        if is_movable(&j.joint_type) {
            joints.push(ji);
        }
        current = &j.parent.link;
        steps += 1;
        if steps > robot.joints.len() {
            return Err(ChainError::Loop);
        }
    }
    joints.reverse();
    let independent: Vec<usize> = joints
        .iter()
        .copied()
        .filter(|&ji| robot.joints[ji].mimic.is_none())
        .collect();
    let coupling = joints
        .iter()
        .map(|&ji| chain_coupling(robot, ji, &independent))
        .collect::<Result<Vec<_>, ChainError>>()?;
    Ok(CameraChain {
        joints,
        independent,
        coupling,
    })
}

/// How camera-chain joint `ji` follows an entry of `independent` (itself, when it is no
/// `<mimic>` joint).
fn chain_coupling(
    robot: &urdf_rs::Robot,
    ji: usize,
    independent: &[usize],
) -> Result<Coupling, ChainError> {
    let c = first_leader(robot, ji)?.unwrap_or_else(|| Coupling::identity(ji));
    let leader = independent
        .iter()
        .position(|&x| x == c.leader)
        .ok_or_else(|| ChainError::LeaderOffChain {
            joint: robot.joints[ji].name.clone(),
            leader: robot.joints[c.leader].name.clone(),
        })?;
    Ok(Coupling { leader, ..c })
}

/// The link names of `robot`, for messages.
fn link_names(robot: &urdf_rs::Robot) -> String {
    robot
        .links
        .iter()
        .map(|l| l.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

/// An [`RobotError::Invalid`] for `element` of the file `path`.
fn invalid(path: &str, element: String, message: String) -> RobotError {
    RobotError::Invalid {
        path: path.to_string(),
        element,
        message,
    }
}

/// The link tree of a URDF: the link index and, per link, its parent and child joints.
struct Tree {
    link_index: HashMap<String, usize>,
    parent_joint: Vec<Option<usize>>,
    child_joints: Vec<Vec<usize>>,
}

/// Index the links by name (each defined once, at least one).
fn index_links(path: &str, robot: &urdf_rs::Robot) -> Result<HashMap<String, usize>, RobotError> {
    let mut link_index = HashMap::new();
    for (i, l) in robot.links.iter().enumerate() {
        if link_index.insert(l.name.clone(), i).is_some() {
            return Err(invalid(
                path,
                format!("link '{}'", l.name),
                "defined twice".into(),
            ));
        }
    }
    if robot.links.is_empty() {
        return Err(invalid(path, "robot".into(), "has no links".into()));
    }
    Ok(link_index)
}

/// Connect the links through the joints: every joint defined once, between two defined
/// links, each link with at most one parent joint; each joint checked by [`check_joint`].
fn link_tree(path: &str, robot: &urdf_rs::Robot) -> Result<Tree, RobotError> {
    let link_index = index_links(path, robot)?;
    let n = robot.links.len();
    let mut parent_joint: Vec<Option<usize>> = vec![None; n];
    let mut child_joints = vec![Vec::new(); n];
    let mut joint_names = HashMap::new();
    for (ji, j) in robot.joints.iter().enumerate() {
        let el = format!("joint '{}'", j.name);
        if joint_names.insert(j.name.clone(), ji).is_some() {
            return Err(invalid(path, el, "defined twice".into()));
        }
        let link = |name: &str, role: &str| {
            link_index.get(name).copied().ok_or_else(|| {
                invalid(
                    path,
                    el.clone(),
                    format!("{role} link '{name}' is not defined"),
                )
            })
        };
        let (p, c) = (
            link(&j.parent.link, "parent")?,
            link(&j.child.link, "child")?,
        );
        if p == c {
            return Err(invalid(
                path,
                el,
                format!("link '{}' is its own parent", j.parent.link),
            ));
        }
        if let Some(other) = parent_joint[c] {
            return Err(invalid(
                path,
                format!("link '{}'", j.child.link),
                format!(
                    "has two parent joints '{}' and '{}': closed kinematic loops are not supported (a URDF must be a tree)",
                    robot.joints[other].name, j.name
                ),
            ));
        }
        parent_joint[c] = Some(ji);
        child_joints[p].push(ji);
        check_joint(path, j)?;
    }
    for j in &robot.joints {
        if let Some(m) = &j.mimic {
            if !joint_names.contains_key(&m.joint) {
                return Err(invalid(
                    path,
                    format!("joint '{}'", j.name),
                    format!("<mimic joint='{}'> names an unknown joint", m.joint),
                ));
            }
        }
    }
    Ok(Tree {
        link_index,
        parent_joint,
        child_joints,
    })
}

/// One joint: finite `<origin>`, a supported type, a direction as the axis of a movable one.
fn check_joint(path: &str, j: &urdf_rs::Joint) -> Result<(), RobotError> {
    let el = format!("joint '{}'", j.name);
    let finite = j
        .origin
        .xyz
        .iter()
        .chain(j.origin.rpy.iter())
        .all(|x| x.is_finite());
    if !finite {
        return Err(invalid(path, el, "non-finite <origin>".into()));
    }
    if matches!(j.joint_type, JointType::Planar | JointType::Spherical) {
        return Err(invalid(
            path,
            el,
            format!(
                "joint type \"{}\" is not supported",
                format!("{:?}", j.joint_type).to_lowercase()
            ),
        ));
    }
    if is_movable(&j.joint_type) {
        let a = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
        if !a.iter().all(|x| x.is_finite()) || a.norm() <= 1e-9 {
            return Err(invalid(
                path,
                el,
                format!(
                    "<axis xyz=\"{} {} {}\"> is not a direction",
                    j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]
                ),
            ));
        }
    }
    Ok(())
}

/// The single root link, from which every link is reachable (otherwise a cycle hides off
/// the tree).
fn find_root(path: &str, robot: &urdf_rs::Robot, tree: &Tree) -> Result<usize, RobotError> {
    let n = robot.links.len();
    let roots: Vec<usize> = (0..n).filter(|&i| tree.parent_joint[i].is_none()).collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => {
            return Err(invalid(
                path,
                "robot".into(),
                "every link has a parent: the joints form a closed loop".into(),
            ))
        }
        many => {
            return Err(invalid(
                path,
                "robot".into(),
                format!(
                    "several root links (links without a parent joint): {}",
                    many.iter()
                        .map(|&i| format!("'{}'", robot.links[i].name))
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ))
        }
    };
    let mut seen = vec![false; n];
    let mut stack = vec![root];
    while let Some(l) = stack.pop() {
        seen[l] = true;
        for &ji in &tree.child_joints[l] {
            let c = tree.link_index[&robot.joints[ji].child.link];
            if !seen[c] {
                stack.push(c);
            }
        }
    }
    if let Some(l) = (0..n).find(|&l| !seen[l]) {
        return Err(invalid(
            path,
            format!("link '{}'", robot.links[l].name),
            "not reachable from the root link: its joints form a closed loop".into(),
        ));
    }
    Ok(root)
}

/// A link's `<inertial>`: finite, non-negative mass, positive semi-definite inertia.
fn check_inertial(path: &str, l: &urdf_rs::Link) -> Result<(), RobotError> {
    let el = format!("link '{}'", l.name);
    let i = &l.inertial;
    let vals = [
        i.mass.value,
        i.inertia.ixx,
        i.inertia.ixy,
        i.inertia.ixz,
        i.inertia.iyy,
        i.inertia.iyz,
        i.inertia.izz,
    ];
    let origin = i.origin.xyz.iter().chain(i.origin.rpy.iter());
    if vals.iter().chain(origin).any(|v| !v.is_finite()) {
        return Err(invalid(path, el, "non-finite value in <inertial>".into()));
    }
    if i.mass.value < 0.0 {
        return Err(invalid(
            path,
            el,
            format!("<inertial><mass value=\"{}\"> is negative", i.mass.value),
        ));
    }
    let eig = inertia_in_link(i).symmetric_eigenvalues();
    let scale = eig.amax().max(1e-12);
    if eig.min() < -1e-9 * scale {
        return Err(invalid(
            path,
            el,
            format!(
                "<inertia> is not positive semi-definite (principal moments {:.3e}, {:.3e}, {:.3e})",
                eig[0], eig[1], eig[2]
            ),
        ));
    }
    Ok(())
}

/// The `floating` joint, supported only as the single joint of a massless root link (a
/// free base such as `world`).
fn floating_joint(
    path: &str,
    robot: &urdf_rs::Robot,
    tree: &Tree,
    root: usize,
) -> Result<Option<usize>, RobotError> {
    let mut floating = None;
    for (ji, j) in robot.joints.iter().enumerate() {
        if j.joint_type != JointType::Floating {
            continue;
        }
        let p = tree.link_index[&j.parent.link];
        if p != root
            || robot.links[root].inertial.mass.value != 0.0
            || tree.child_joints[root].len() != 1
        {
            return Err(invalid(
                path,
                format!("joint '{}'", j.name),
                "a floating joint is only supported as the single joint of a massless root link (a free base)".into(),
            ));
        }
        floating = Some(ji);
    }
    Ok(floating)
}

/// The camera chain of a validated tree ([`camera_chain`]), not empty.
fn chain_to_camera(
    path: &str,
    robot: &urdf_rs::Robot,
    camera_link: &str,
) -> Result<CameraChain, RobotError> {
    let chain = camera_chain(robot, camera_link).map_err(|e| chain_error(path, e))?;
    if chain.joints.is_empty() {
        return Err(invalid(
            path,
            format!("link '{camera_link}'"),
            "no movable joint between the root link and the camera link".into(),
        ));
    }
    Ok(chain)
}

/// A [`ChainError`] as a [`RobotError`] of the file `path`, naming the joint involved.
fn chain_error(path: &str, e: ChainError) -> RobotError {
    match e {
        ChainError::UnknownLink { link, available } => RobotError::MissingCameraLink {
            path: path.to_string(),
            link,
            available,
        },
        ChainError::Loop => invalid(path, "robot".into(), e.to_string()),
        ChainError::BadMimic { joint, message } => {
            invalid(path, format!("joint '{joint}'"), message)
        }
        ChainError::LeaderOffChain { ref joint, .. } => {
            invalid(path, format!("joint '{joint}'"), e.to_string())
        }
    }
}

/// Every override names a movable joint.
fn check_overrides(
    path: &str,
    robot: &urdf_rs::Robot,
    overrides: &BTreeMap<String, LimitOverride>,
) -> Result<(), RobotError> {
    for name in overrides.keys() {
        let movable = robot
            .joints
            .iter()
            .any(|j| j.name == *name && is_movable(&j.joint_type));
        if !movable {
            return Err(invalid(
                path,
                format!("joint_overrides.{name}"),
                "names no movable joint of the URDF".into(),
            ));
        }
    }
    Ok(())
}

/// The limits of movable joint `ji` ([`limits_of`]) as a [`RobotError`] of the file.
fn joint_limits(
    path: &str,
    robot: &urdf_rs::Robot,
    ji: usize,
    overrides: &BTreeMap<String, LimitOverride>,
) -> Result<JointLimits, RobotError> {
    let j = &robot.joints[ji];
    limits_of(j, overrides.get(&j.name))
        .map_err(|m| invalid(path, format!("joint '{}'", j.name), m))
}

/// The `<mimic>` joints whose first leader is an independent joint of `chain`, with their
/// own limits. Every mimic joint of the URDF is resolved, so a loop or an unknown leader
/// anywhere is an error.
fn followers_of(
    path: &str,
    robot: &urdf_rs::Robot,
    chain: &CameraChain,
    overrides: &BTreeMap<String, LimitOverride>,
) -> Result<Vec<Follower>, RobotError> {
    let mut followers = Vec::new();
    for ji in 0..robot.joints.len() {
        if !is_movable(&robot.joints[ji].joint_type) {
            continue;
        }
        let Some(c) = first_leader(robot, ji).map_err(|e| chain_error(path, e))? else {
            continue;
        };
        let Some(leader) = chain.independent.iter().position(|&x| x == c.leader) else {
            continue;
        };
        followers.push(Follower {
            joint: ji,
            coupling: Coupling { leader, ..c },
            limits: joint_limits(path, robot, ji, overrides)?,
        });
    }
    Ok(followers)
}

/// The limits of the independent camera-chain joints, each narrowed by the limits of the
/// joints that follow it ([`constrain_leader`]), so that moving a leader within its
/// limits never drives a follower past its own.
fn chain_limits(
    path: &str,
    robot: &urdf_rs::Robot,
    chain: &CameraChain,
    followers: &[Follower],
    overrides: &BTreeMap<String, LimitOverride>,
) -> Result<Vec<JointLimits>, RobotError> {
    let mut limits = chain
        .independent
        .iter()
        .map(|&ji| joint_limits(path, robot, ji, overrides))
        .collect::<Result<Vec<_>, _>>()?;
    for f in followers {
        let l = f.coupling.leader;
        limits[l] = constrain_leader(limits[l], &f.limits, &f.coupling).map_err(|m| {
            invalid(
                path,
                format!("joint '{}'", robot.joints[f.joint].name),
                format!(
                    "<mimic> of '{}': {m}",
                    robot.joints[chain.independent[l]].name
                ),
            )
        })?;
    }
    Ok(limits)
}

impl Model {
    /// Validate `robot` (parsed from `path`) and locate the camera link: the link tree,
    /// the inertials, the floating base, the camera chain, the joints following it and
    /// the limits of its independent joints.
    pub fn new(
        path: &str,
        robot: urdf_rs::Robot,
        camera_link: &str,
        overrides: &BTreeMap<String, LimitOverride>,
    ) -> Result<Self, RobotError> {
        let tree = link_tree(path, &robot)?;
        let root = find_root(path, &robot, &tree)?;
        for l in &robot.links {
            check_inertial(path, l)?;
        }
        let floating_joint = floating_joint(path, &robot, &tree, root)?;
        let camera =
            *tree
                .link_index
                .get(camera_link)
                .ok_or_else(|| RobotError::MissingCameraLink {
                    path: path.to_string(),
                    link: camera_link.to_string(),
                    available: link_names(&robot),
                })?;
        let chain = chain_to_camera(path, &robot, camera_link)?;
        check_overrides(path, &robot, overrides)?;
        let followers = followers_of(path, &robot, &chain, overrides)?;
        let limits = chain_limits(path, &robot, &chain, &followers, overrides)?;
        Ok(Self {
            path: path.to_string(),
            robot,
            link_index: tree.link_index,
            child_joints: tree.child_joints,
            root,
            camera,
            path_joints: chain.joints,
            coupling: chain.coupling,
            independent: chain.independent,
            limits,
            followers,
            floating_joint,
        })
    }

    /// Per URDF joint: true when the physics moves it on its own multibody joint (a
    /// camera-chain joint or a [`Follower`]); the other joints are held.
    pub fn driven(&self) -> Vec<bool> {
        let mut driven = vec![false; self.robot.joints.len()];
        for &ji in &self.path_joints {
            driven[ji] = true;
        }
        for f in &self.followers {
            driven[f.joint] = true;
        }
        driven
    }

    /// The limits of driven joint `ji`'s physics joint: a follower's own limits, an
    /// independent joint's narrowed ones.
    pub fn driven_limits(&self, ji: usize) -> Option<JointLimits> {
        if let Some(f) = self.followers.iter().find(|f| f.joint == ji) {
            return Some(f.limits);
        }
        let i = self.independent.iter().position(|&x| x == ji)?;
        Some(self.limits[i])
    }

    /// The child link index of joint `ji`.
    pub fn child_of(&self, ji: usize) -> usize {
        self.link_index[&self.robot.joints[ji].child.link]
    }

    /// An `Invalid` error for this file.
    pub fn invalid(&self, element: String, message: String) -> RobotError {
        RobotError::Invalid {
            path: self.path.clone(),
            element,
            message,
        }
    }
}
