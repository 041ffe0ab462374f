//! URDF validation and the link/joint tree shared by the kinematic and physics builders.

use super::{JointLimits, LimitOverride, RobotError};
use crate::na::{Isometry3, Matrix3, Translation3, UnitQuaternion, Vector3};
use std::collections::BTreeMap;
use std::collections::HashMap;
use urdf_rs::JointType;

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
    /// Movable joints on the root → camera path, root first.
    pub path_joints: Vec<usize>,
    /// Limits of `path_joints`.
    pub limits: Vec<JointLimits>,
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

impl Model {
    /// Validate `robot` (parsed from `path`) and locate the camera link.
    pub fn new(
        path: &str,
        robot: urdf_rs::Robot,
        camera_link: &str,
        overrides: &BTreeMap<String, LimitOverride>,
    ) -> Result<Self, RobotError> {
        let invalid = |element: String, message: String| RobotError::Invalid {
            path: path.to_string(),
            element,
            message,
        };
        let mut link_index = HashMap::new();
        for (i, l) in robot.links.iter().enumerate() {
            if link_index.insert(l.name.clone(), i).is_some() {
                return Err(invalid(
                    format!("link '{}'", l.name),
                    "defined twice".into(),
                ));
            }
        }
        if robot.links.is_empty() {
            return Err(invalid("robot".into(), "has no links".into()));
        }
        let n = robot.links.len();
        let mut parent_joint: Vec<Option<usize>> = vec![None; n];
        let mut child_joints = vec![Vec::new(); n];
        let mut joint_names = HashMap::new();
        for (ji, j) in robot.joints.iter().enumerate() {
            let el = format!("joint '{}'", j.name);
            if joint_names.insert(j.name.clone(), ji).is_some() {
                return Err(invalid(el, "defined twice".into()));
            }
            let p = *link_index.get(&j.parent.link).ok_or_else(|| {
                invalid(
                    el.clone(),
                    format!("parent link '{}' is not defined", j.parent.link),
                )
            })?;
            let c = *link_index.get(&j.child.link).ok_or_else(|| {
                invalid(
                    el.clone(),
                    format!("child link '{}' is not defined", j.child.link),
                )
            })?;
            if p == c {
                return Err(invalid(
                    el,
                    format!("link '{}' is its own parent", j.parent.link),
                ));
            }
            if let Some(other) = parent_joint[c] {
                return Err(invalid(
                    format!("link '{}'", j.child.link),
                    format!(
                        "has two parent joints '{}' and '{}': closed kinematic loops are not supported (a URDF must be a tree)",
                        robot.joints[other].name, j.name
                    ),
                ));
            }
            parent_joint[c] = Some(ji);
            child_joints[p].push(ji);
            let finite = j
                .origin
                .xyz
                .iter()
                .chain(j.origin.rpy.iter())
                .all(|x| x.is_finite());
            if !finite {
                return Err(invalid(el, "non-finite <origin>".into()));
            }
            match j.joint_type {
                JointType::Planar | JointType::Spherical => {
                    return Err(invalid(
                        el,
                        format!("joint type {:?} is not supported", j.joint_type),
                    ));
                }
                _ => {}
            }
            if is_movable(&j.joint_type) {
                let a = Vector3::new(j.axis.xyz[0], j.axis.xyz[1], j.axis.xyz[2]);
                if !a.iter().all(|x| x.is_finite()) || a.norm() <= 1e-9 {
                    return Err(invalid(el, format!("<axis xyz> {a:?} is not a direction")));
                }
            }
        }
        for (ji, j) in robot.joints.iter().enumerate() {
            if let Some(m) = &j.mimic {
                if !joint_names.contains_key(&m.joint) {
                    return Err(invalid(
                        format!("joint '{}'", j.name),
                        format!("<mimic joint='{}'> names an unknown joint", m.joint),
                    ));
                }
            }
            let _ = ji;
        }
        let roots: Vec<usize> = (0..n).filter(|&i| parent_joint[i].is_none()).collect();
        let root = match roots.as_slice() {
            [r] => *r,
            [] => {
                return Err(invalid(
                    "robot".into(),
                    "every link has a parent: the joints form a closed loop".into(),
                ))
            }
            many => {
                return Err(invalid(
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
        // Every link reachable from the root (otherwise a cycle hides off the tree).
        let mut seen = vec![false; n];
        let mut stack = vec![root];
        while let Some(l) = stack.pop() {
            seen[l] = true;
            for &ji in &child_joints[l] {
                let c = link_index[&robot.joints[ji].child.link];
                if !seen[c] {
                    stack.push(c);
                }
            }
        }
        if let Some(l) = (0..n).find(|&l| !seen[l]) {
            return Err(invalid(
                format!("link '{}'", robot.links[l].name),
                "not reachable from the root link: its joints form a closed loop".into(),
            ));
        }
        // Masses and inertias.
        for l in &robot.links {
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
            if vals.iter().any(|v| !v.is_finite())
                || i.origin
                    .xyz
                    .iter()
                    .chain(i.origin.rpy.iter())
                    .any(|v| !v.is_finite())
            {
                return Err(invalid(el, "non-finite value in <inertial>".into()));
            }
            if i.mass.value < 0.0 {
                return Err(invalid(
                    el,
                    format!("<inertial><mass value=\"{}\"> is negative", i.mass.value),
                ));
            }
            let eig = inertia_in_link(i).symmetric_eigenvalues();
            let scale = eig.amax().max(1e-12);
            if eig.min() < -1e-9 * scale {
                return Err(invalid(
                    el,
                    format!("<inertia> is not positive semi-definite (principal moments {eig:?})"),
                ));
            }
        }
        // Floating joints: only as a free base below a massless root (e.g. `world`).
        let mut floating_joint = None;
        for (ji, j) in robot.joints.iter().enumerate() {
            if j.joint_type == JointType::Floating {
                let p = link_index[&j.parent.link];
                if p != root
                    || robot.links[root].inertial.mass.value != 0.0
                    || child_joints[root].len() != 1
                {
                    return Err(invalid(
                        format!("joint '{}'", j.name),
                        "a floating joint is only supported as the single joint of a massless root link (a free base)".into(),
                    ));
                }
                floating_joint = Some(ji);
            }
        }
        let camera = *link_index
            .get(camera_link)
            .ok_or_else(|| RobotError::MissingCameraLink {
                path: path.to_string(),
                link: camera_link.to_string(),
                available: robot
                    .links
                    .iter()
                    .map(|l| l.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
            })?;
        // Root → camera path.
        let mut path_joints = Vec::new();
        let mut l = camera;
        while let Some(ji) = parent_joint[l] {
            if is_movable(&robot.joints[ji].joint_type) {
                path_joints.push(ji);
            }
            l = link_index[&robot.joints[ji].parent.link];
        }
        path_joints.reverse();
        if path_joints.is_empty() {
            return Err(invalid(
                format!("link '{camera_link}'"),
                "no movable joint between the root link and the camera link".into(),
            ));
        }
        for name in overrides.keys() {
            let movable = robot
                .joints
                .iter()
                .any(|j| j.name == *name && is_movable(&j.joint_type));
            if !movable {
                return Err(invalid(
                    format!("joint_overrides.{name}"),
                    "names no movable joint of the URDF".into(),
                ));
            }
        }
        let mut limits = Vec::new();
        for &ji in &path_joints {
            let j = &robot.joints[ji];
            if j.mimic.is_some() {
                return Err(invalid(
                    format!("joint '{}'", j.name),
                    "mimic joints on the camera path are not supported".into(),
                ));
            }
            let lim = limits_of(j, overrides.get(&j.name))
                .map_err(|m| invalid(format!("joint '{}'", j.name), m))?;
            limits.push(lim);
        }
        Ok(Self {
            path: path.to_string(),
            robot,
            link_index,

            child_joints,
            root,
            camera,
            path_joints,
            limits,
            floating_joint,
        })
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
