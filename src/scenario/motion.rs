//! The desired camera motion F_d(t) described by `[desired]`, resolved into world poses.

use super::sections::{DesiredConfig, DesiredKind, PoseConfig, TargetConfig};
use crate::na::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// The desired camera motion in the world, ready to be sampled.
#[derive(Debug, Clone, PartialEq)]
pub enum DesiredMotion {
    /// Regulation: a fixed camera pose.
    Fixed(Isometry3<f64>),
    /// A circle of the camera position in the centre camera's x–y plane, with a sinusoidal
    /// yaw about the optical axis.
    Circle {
        /// Centre camera pose in the world.
        centre: Isometry3<f64>,
        /// Radius, metres.
        radius_m: f64,
        /// Frequency, Hz.
        frequency_hz: f64,
        /// Yaw amplitude about the optical axis, radians.
        yaw_amplitude_rad: f64,
    },
    /// Waypoints (time, world pose), times strictly increasing.
    Waypoints(Vec<(f64, Isometry3<f64>)>),
    /// Eye-to-hand: the fixed `camera`'s view of a target moving along `target`, as the
    /// pose of a camera seeing a target held at `scene_target` the same way:
    /// scene_target · T_wt(t)⁻¹ · camera (only the relative pose T_wt⁻¹ T_wc matters to
    /// the image).
    Seen {
        /// The target's motion in the world.
        target: Box<DesiredMotion>,
        /// The fixed camera's optical frame in the world.
        camera: Isometry3<f64>,
        /// Where the scene holds the target still.
        scene_target: Isometry3<f64>,
    },
}

impl DesiredMotion {
    /// The desired camera pose at time `t` (seconds). Non-finite `t` is treated as 0.
    pub fn pose_at(&self, t: f64) -> Isometry3<f64> {
        let t = if t.is_finite() { t } else { 0.0 };
        match self {
            DesiredMotion::Fixed(p) => *p,
            DesiredMotion::Circle {
                centre,
                radius_m,
                frequency_hz,
                yaw_amplitude_rad,
            } => {
                let phase = 2.0 * std::f64::consts::PI * frequency_hz * t;
                let offset = Vector3::new(radius_m * phase.cos(), radius_m * phase.sin(), 0.0);
                let yaw = yaw_amplitude_rad * phase.sin();
                let local = Isometry3::from_parts(
                    Translation3::from(offset),
                    UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
                );
                centre * local
            }
            DesiredMotion::Waypoints(w) => interpolate(w, t),
            DesiredMotion::Seen {
                target,
                camera,
                scene_target,
            } => scene_target * target.pose_at(t).inverse() * camera,
        }
    }

    /// True for tracking (a moving desired camera).
    pub fn is_tracking(&self) -> bool {
        match self {
            DesiredMotion::Seen { target, .. } => target.is_tracking(),
            other => !matches!(other, DesiredMotion::Fixed(_)),
        }
    }
}

fn interpolate(w: &[(f64, Isometry3<f64>)], t: f64) -> Isometry3<f64> {
    let Some(first) = w.first() else {
        return Isometry3::identity();
    };
    if t <= first.0 {
        return first.1;
    }
    for pair in w.windows(2) {
        let (t0, p0) = pair[0];
        let (t1, p1) = pair[1];
        if t <= t1 {
            let s = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
            let tr = p0.translation.vector.lerp(&p1.translation.vector, s);
            let rot = p0
                .rotation
                .try_slerp(&p1.rotation, s, 1e-9)
                .unwrap_or(if s < 0.5 { p0.rotation } else { p1.rotation });
            return Isometry3::from_parts(Translation3::from(tr), rot);
        }
    }
    w[w.len() - 1].1
}

/// The camera pose `standoff` metres along the target normal, looking at the target centre,
/// image x along the target x (target frame turned by π about its x axis).
pub fn standoff_pose(target: &PoseConfig, standoff: f64) -> Isometry3<f64> {
    let t = target.to_isometry();
    let local = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, standoff),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    );
    t * local
}

/// The standoff used when `[desired]` gives neither `camera_pose` nor `standoff_m`.
pub const DEFAULT_STANDOFF_M: f64 = 0.5;

/// The pose `[desired]` names with `target_pose` (eye-to-hand), `camera_pose` or
/// `standoff_m` (explicit poses first; validation allows one of them).
pub(crate) fn desired_base_pose(d: &DesiredConfig, target: &TargetConfig) -> Isometry3<f64> {
    match (d.target_pose, d.camera_pose, d.standoff_m) {
        (Some(p), _, _) => p.to_isometry(),
        (None, Some(p), _) => p.to_isometry(),
        (None, None, s) => standoff_pose(&target.pose, s.unwrap_or(DEFAULT_STANDOFF_M)),
    }
}

/// Resolve a validated `[desired]` section; `None` when a field its kind needs is missing
/// (validation reports which).
pub(crate) fn resolve(d: &DesiredConfig, target: &TargetConfig) -> Option<DesiredMotion> {
    match d.kind {
        DesiredKind::Pose => Some(DesiredMotion::Fixed(desired_base_pose(d, target))),
        DesiredKind::Circle => Some(DesiredMotion::Circle {
            centre: desired_base_pose(d, target),
            radius_m: d.radius_m?,
            frequency_hz: d.frequency_hz?,
            yaw_amplitude_rad: d.yaw_amplitude_rad.unwrap_or(0.0),
        }),
        DesiredKind::Waypoints => {
            if d.waypoints.is_empty() {
                return None;
            }
            Some(DesiredMotion::Waypoints(
                d.waypoints
                    .iter()
                    .map(|w| (w.t, PoseConfig::new(w.xyz, w.rpy).to_isometry()))
                    .collect(),
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::na::Point3;
    use crate::scenario::sections::default_target_pose;

    #[test]
    fn standoff_camera_looks_at_target_centre_upright() {
        let target = default_target_pose();
        let cam = standoff_pose(&target, 0.5);
        // Camera at 0.4 m in front of the base, 0.4 m high.
        assert!((cam.translation.vector - Vector3::new(0.4, 0.0, 0.4)).norm() < 1e-12);
        // Target centre straight ahead, 0.5 m along the optical axis.
        let c = cam.inverse_transform_point(&Point3::new(0.9, 0.0, 0.4));
        assert!((c.coords - Vector3::new(0.0, 0.0, 0.5)).norm() < 1e-12);
        // Image y (down) is world −z: the picture is upright.
        let down = cam.rotation * Vector3::y();
        assert!((down - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    }

    #[test]
    fn circle_and_waypoints_sample_as_documented() {
        let centre = standoff_pose(&default_target_pose(), 0.5);
        let m = DesiredMotion::Circle {
            centre,
            radius_m: 0.05,
            frequency_hz: 0.1,
            yaw_amplitude_rad: 0.3,
        };
        // Quarter period: offset r along the centre camera's y, yaw at its maximum.
        let p = m.pose_at(2.5);
        let local = centre.inverse() * p;
        assert!((local.translation.vector - Vector3::new(0.0, 0.05, 0.0)).norm() < 1e-12);
        assert!((local.rotation.angle() - 0.3).abs() < 1e-12);
        assert!(m.is_tracking());

        let a = Isometry3::translation(0.0, 0.0, 0.0);
        let b = Isometry3::from_parts(
            Translation3::new(1.0, 0.0, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1.0),
        );
        let w = DesiredMotion::Waypoints(vec![(1.0, a), (3.0, b)]);
        assert_eq!(w.pose_at(0.0), a);
        assert_eq!(w.pose_at(f64::NAN), a);
        assert_eq!(w.pose_at(10.0), b);
        let mid = w.pose_at(2.0);
        assert!((mid.translation.vector.x - 0.5).abs() < 1e-12);
        assert!((mid.rotation.angle() - 0.5).abs() < 1e-12);
    }
}
