//! Which of camera and target the arm carries, and everything that differs between the two
//! configurations: where the feature source's camera stands, where the arm's visuals are
//! drawn, which pose the errors judge, and how the law's twist becomes the twist of the
//! arm's tool frame (the frame its kinematics end at: the camera's optical frame
//! eye-in-hand, the target frame eye-to-hand).
//!
//! Eye-to-hand, the loop sees a *scene*: the target held still at `scene_target` (P) and a
//! camera at V = P · T_wt⁻¹ · T_wc, T_wt the target's world pose (the tool frame) and
//! T_wc the fixed camera. The image depends only on the relative pose T_wt⁻¹ T_wc, so the
//! scene's image is the world's (the renderer's light is a head light), and the law's
//! camera twist is the body twist of V, i.e. of the camera relative to the target:
//!
//!   ξ_c = −Ad(T_ct) ξ_t,  ξ_t = −Ad(T_tc) ξ_c,  T_tc = T_wt⁻¹ T_wc = T_ct⁻¹,
//!
//! ξ_t the tool's body twist (what [`crate::robot::TwistMapper`] maps) and
//! Ad(R, p)(v, ω) = (R v + p × R ω, R ω). The derivation is in `docs/conventions.md`.

use crate::geometry::Twist;
use crate::na::Isometry3;
use crate::pattern::Target;
use crate::robot::VisualInstance;
use crate::scenario::DesiredMotion;

/// Which of camera and target the arm carries (see the module documentation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Configuration {
    /// The camera on the arm's tool frame, the target fixed in the world.
    EyeInHand {
        /// The true optical frame relative to the one the kinematics place (the mount the
        /// twist → joint mapping believes in): true = believed × this.
        mount_error: Isometry3<f64>,
    },
    /// The camera fixed in the world, the target on the arm's tool frame.
    EyeToHand(EyeToHand),
}

impl Default for Configuration {
    fn default() -> Self {
        Configuration::EyeInHand {
            mount_error: Isometry3::identity(),
        }
    }
}

/// The fixed camera of the eye-to-hand configuration and the scene the loop sees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EyeToHand {
    /// T_wc: the true optical frame in the world.
    pub camera: Isometry3<f64>,
    /// The optical frame the twist mapping believes in (the hand–eye calibration).
    pub believed_camera: Isometry3<f64>,
    /// P: where the scene holds the target still. The feature source's target and the
    /// loop's `points_world` must be placed here; with P = T_wt(0) the scene is the world
    /// at t = 0.
    pub scene_target: Isometry3<f64>,
}

/// Ad(T) ξ: the twist ξ of a frame B expressed in a frame A, T = T_AB.
pub fn adjoint(t: &Isometry3<f64>, xi: &Twist) -> Twist {
    let w = t.rotation * xi.w;
    Twist::new(t.rotation * xi.v + t.translation.vector.cross(&w), w)
}

impl EyeToHand {
    /// V = P · T_wt⁻¹ · T_wc: the scene camera for the target (tool) at `tool`.
    pub fn view(&self, tool: &Isometry3<f64>) -> Isometry3<f64> {
        self.scene_target * tool.inverse() * self.camera
    }

    /// P · T_wt⁻¹: what carries the world at this instant into the scene.
    pub fn scene_motion(&self, tool: &Isometry3<f64>) -> Isometry3<f64> {
        self.scene_target * tool.inverse()
    }

    /// ξ_t = −Ad(T_tc) ξ_c with the believed camera: the target's body twist that moves
    /// the camera relative to the target with `relative` (the law's twist).
    pub fn tool_twist(&self, tool: &Isometry3<f64>, relative: &Twist) -> Twist {
        negated(adjoint(&(tool.inverse() * self.believed_camera), relative))
    }

    /// ξ_c = −Ad(T_ct) ξ_t with the believed camera: the relative twist the controller
    /// infers from the tool's measured body twist (the inverse of
    /// [`EyeToHand::tool_twist`]).
    pub fn relative_twist(&self, tool: &Isometry3<f64>, tool_twist: &Twist) -> Twist {
        negated(adjoint(
            &(self.believed_camera.inverse() * tool),
            tool_twist,
        ))
    }
}

fn negated(t: Twist) -> Twist {
    Twist::new(-t.v, -t.w)
}

impl Configuration {
    /// The pose the feature source sees from, for the tool frame at `tool`: the true
    /// camera eye-in-hand, the scene camera V eye-to-hand.
    pub fn view(&self, tool: &Isometry3<f64>) -> Isometry3<f64> {
        match self {
            Configuration::EyeInHand { mount_error } => tool * mount_error,
            Configuration::EyeToHand(e) => e.view(tool),
        }
    }

    /// The arm's visuals placed in the scene (unchanged eye-in-hand).
    pub fn scene_visuals(
        &self,
        tool: &Isometry3<f64>,
        mut visuals: Vec<VisualInstance>,
    ) -> Vec<VisualInstance> {
        if let Configuration::EyeToHand(e) = self {
            let m = e.scene_motion(tool);
            for v in &mut visuals {
                v.world_pose = m * v.world_pose;
            }
        }
        visuals
    }

    /// The desired motion of the scene camera for a desired motion of the judged frame
    /// (the camera eye-in-hand, the target eye-to-hand).
    pub fn desired_view(&self, desired: &DesiredMotion) -> DesiredMotion {
        match self {
            Configuration::EyeInHand { .. } => desired.clone(),
            Configuration::EyeToHand(e) => DesiredMotion::Seen {
                target: Box::new(desired.clone()),
                camera: e.camera,
                scene_target: e.scene_target,
            },
        }
    }

    /// The scene camera's desired pose at `t` for a desired motion of the judged frame
    /// (the same as [`Configuration::desired_view`] sampled at `t`).
    pub fn desired_view_at(&self, desired: &DesiredMotion, t: f64) -> Isometry3<f64> {
        match self {
            Configuration::EyeInHand { .. } => desired.pose_at(t),
            Configuration::EyeToHand(e) => e.view(&desired.pose_at(t)),
        }
    }

    /// The target as the loop's scene holds it: `target` itself eye-in-hand, the same
    /// target at P eye-to-hand.
    pub fn scene_target(&self, target: &Target) -> Target {
        match self {
            Configuration::EyeInHand { .. } => target.clone(),
            Configuration::EyeToHand(e) => Target {
                pose: e.scene_target,
                ..target.clone()
            },
        }
    }

    /// The world as the camera sees it with the judged frame at `judged`: (camera pose,
    /// target). Eye-in-hand the camera is at `judged` and the target is `target`;
    /// eye-to-hand the camera is the fixed one and the target is `target` at `judged`.
    pub fn world_at(&self, judged: &Isometry3<f64>, target: &Target) -> (Isometry3<f64>, Target) {
        match self {
            Configuration::EyeInHand { .. } => (*judged, target.clone()),
            Configuration::EyeToHand(e) => (
                e.camera,
                Target {
                    pose: *judged,
                    ..target.clone()
                },
            ),
        }
    }

    /// The world pose the errors judge against the desired motion: the true camera
    /// eye-in-hand, the target eye-to-hand.
    pub fn judged(&self, tool: &Isometry3<f64>) -> Isometry3<f64> {
        match self {
            Configuration::EyeInHand { mount_error } => tool * mount_error,
            Configuration::EyeToHand(_) => *tool,
        }
    }

    /// The true camera in the world.
    pub fn world_camera(&self, tool: &Isometry3<f64>) -> Isometry3<f64> {
        match self {
            Configuration::EyeInHand { mount_error } => tool * mount_error,
            Configuration::EyeToHand(e) => e.camera,
        }
    }

    /// The target's world pose when the arm carries it (`None`: fixed in the world).
    pub fn carried_target(&self, tool: &Isometry3<f64>) -> Option<Isometry3<f64>> {
        match self {
            Configuration::EyeInHand { .. } => None,
            Configuration::EyeToHand(_) => Some(*tool),
        }
    }

    /// The tool frame's body twist for the law's twist (the camera twist eye-in-hand, the
    /// camera's twist relative to the target eye-to-hand).
    pub fn tool_twist(&self, tool: &Isometry3<f64>, law: &Twist) -> Twist {
        match self {
            Configuration::EyeInHand { .. } => *law,
            Configuration::EyeToHand(e) => e.tool_twist(tool, law),
        }
    }

    /// The law's twist realised by the tool's measured body twist (what the estimator is
    /// fed).
    pub fn law_twist(&self, tool: &Isometry3<f64>, realised: &Twist) -> Twist {
        match self {
            Configuration::EyeInHand { .. } => *realised,
            Configuration::EyeToHand(e) => e.relative_twist(tool, realised),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::log_so3;
    use crate::na::{Translation3, UnitQuaternion, Vector3};

    fn pose(xyz: [f64; 3], rpy: [f64; 3]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(xyz[0], xyz[1], xyz[2]),
            UnitQuaternion::from_euler_angles(rpy[0], rpy[1], rpy[2]),
        )
    }

    /// T · exp(ε ξ) to first order in ε, the body twist ξ applied for ε seconds.
    fn advance(t: &Isometry3<f64>, xi: &Twist, eps: f64) -> Isometry3<f64> {
        t * Isometry3::from_parts(
            Translation3::from(xi.v * eps),
            UnitQuaternion::from_scaled_axis(xi.w * eps),
        )
    }

    /// The body twist that carries `a` to `b` in `eps` seconds (central-difference ready).
    fn body_twist(a: &Isometry3<f64>, b: &Isometry3<f64>, eps: f64) -> Twist {
        let d = a.inverse() * b;
        Twist::new(
            d.translation.vector / eps,
            log_so3(&d.rotation.to_rotation_matrix()) / eps,
        )
    }

    fn e2h() -> EyeToHand {
        EyeToHand {
            camera: pose([1.2, -0.3, 0.8], [-2.0, 0.1, 1.4]),
            believed_camera: pose([1.2, -0.3, 0.8], [-2.0, 0.1, 1.4]),
            scene_target: pose([0.4, 0.2, 0.5], [0.3, -0.2, 0.9]),
        }
    }

    #[test]
    fn the_tool_twist_moves_the_scene_camera_with_the_laws_twist() {
        let e = e2h();
        let tool = pose([0.5, 0.1, 0.6], [1.0, 0.4, -0.7]);
        let law = Twist::new(
            Vector3::new(0.03, -0.02, 0.05),
            Vector3::new(0.2, -0.1, 0.3),
        );
        let xi_t = e.tool_twist(&tool, &law);
        let eps = 1e-6;
        let before = e.view(&advance(&tool, &xi_t, -eps));
        let after = e.view(&advance(&tool, &xi_t, eps));
        let seen = body_twist(&before, &after, 2.0 * eps);
        assert!((seen.v - law.v).norm() < 1e-7, "{seen:?} vs {law:?}");
        assert!((seen.w - law.w).norm() < 1e-7, "{seen:?} vs {law:?}");
        // The opposite sign moves the relative pose the other way.
        let wrong = negated(xi_t);
        let seen = body_twist(
            &e.view(&advance(&tool, &wrong, -eps)),
            &e.view(&advance(&tool, &wrong, eps)),
            2.0 * eps,
        );
        assert!((seen.v + law.v).norm() < 1e-7);
    }

    #[test]
    fn the_relative_twist_inverts_the_tool_twist_and_the_scene_is_the_world_at_p() {
        let e = e2h();
        let tool = pose([0.2, -0.4, 0.3], [-0.5, 0.8, 2.0]);
        let law = Twist::new(Vector3::new(-0.1, 0.04, 0.02), Vector3::new(0.0, 0.5, -0.2));
        let back = e.relative_twist(&tool, &e.tool_twist(&tool, &law));
        assert!((back.v - law.v).norm() < 1e-12 && (back.w - law.w).norm() < 1e-12);
        // With the tool at P the scene camera is the world camera.
        let v = e.view(&e.scene_target);
        assert!((v.translation.vector - e.camera.translation.vector).norm() < 1e-12);
        assert!(v.rotation.angle_to(&e.camera.rotation) < 1e-12);
        // The relative pose camera ← target is the same in the scene and the world.
        let rel_world = e.camera.inverse() * tool;
        let rel_scene = e.view(&tool).inverse() * e.scene_target;
        assert!((rel_world.translation.vector - rel_scene.translation.vector).norm() < 1e-12);
    }

    #[test]
    fn eye_in_hand_passes_twists_through_and_applies_the_mount_error() {
        let err = pose([0.01, 0.0, 0.0], [0.0, 0.0, 0.03]);
        let c = Configuration::EyeInHand { mount_error: err };
        let tool = pose([0.3, 0.1, 0.5], [0.1, 0.2, 0.3]);
        let law = Twist::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(4.0, 5.0, 6.0));
        assert_eq!(c.tool_twist(&tool, &law), law);
        assert_eq!(c.law_twist(&tool, &law), law);
        assert_eq!(c.view(&tool), tool * err);
        assert_eq!(c.judged(&tool), tool * err);
        assert_eq!(c.carried_target(&tool), None);
    }
}
