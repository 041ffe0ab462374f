//! Reachability of a scenario's poses on its arm: the joints inverse kinematics chooses
//! for the start and along the desired motion, their limit margins, and the joint whose
//! limit blocks a desired pose out of reach.

use crate::na::Isometry3;
use crate::robot::Arm;
use crate::scenario::{DesiredMotion, Scenario};

use super::build::IK_EXTRA_SEEDS;
use super::RunError;

/// Desired poses sampled per second of a moving desired motion (plus both ends).
const SAMPLES_PER_S: f64 = 4.0;
/// At most this many samples of a moving desired motion.
const MAX_SAMPLES: usize = 400;

/// `name = q (margins a below, b above)` for every joint of `q`.
pub fn describe_joints(arm: &Arm, q: &[f64]) -> String {
    arm.joint_names()
        .iter()
        .zip(q)
        .zip(arm.joint_limits())
        .map(|((n, x), l)| {
            if l.is_bounded() {
                format!(
                    "{n} = {x:.4} (margins {:.4} below, {:.4} above)",
                    x - l.lower,
                    l.upper - x
                )
            } else {
                format!("{n} = {x:.4} (unbounded)")
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The times the desired motion is checked at: t = 0 alone for a fixed pose, else both
/// ends and [`SAMPLES_PER_S`] per second between (at most [`MAX_SAMPLES`]).
fn sample_times(desired: &DesiredMotion, duration_s: f64) -> Vec<f64> {
    if matches!(desired, DesiredMotion::Fixed(_)) || duration_s <= 0.0 {
        return vec![0.0];
    }
    let n = ((duration_s * SAMPLES_PER_S).ceil() as usize).clamp(1, MAX_SAMPLES);
    (0..=n).map(|k| duration_s * k as f64 / n as f64).collect()
}

/// The joints reaching `pose`, warm-started at `previous` (a continuous motion stays on
/// its branch), else searched from the home posture and several seeds.
fn reach(
    arm: &Arm,
    pose: &Isometry3<f64>,
    previous: &[f64],
    home: Option<&[f64]>,
) -> Result<Vec<f64>, crate::robot::RobotError> {
    arm.solve_ik(pose, previous)
        .or_else(|_| arm.solve_ik_preferring(pose, home, IK_EXTRA_SEEDS, 0))
}

/// The joints of the desired motion at one sampled time.
pub struct DesiredJoints {
    /// Time, seconds.
    pub t: f64,
    /// The joints reaching the desired camera pose at `t`.
    pub q: Vec<f64>,
}

/// Notes on the start `q0` and the desired motion: chosen joints and limit margins; an
/// error naming the time and the blocking joint when a desired pose is out of reach
/// within the limits. Returns the notes and the joints at each sampled time.
pub fn reach_notes(
    s: &Scenario,
    arm: &Arm,
    q0: &[f64],
    desired: &DesiredMotion,
) -> Result<(Vec<String>, Vec<DesiredJoints>), RunError> {
    let home = s.robot.as_ref().and_then(|r| r.home.as_deref());
    let mut notes = vec![format!("start joints: {}", describe_joints(arm, q0))];
    let times = sample_times(desired, s.sim.duration_s);
    let mut q = q0.to_vec();
    let mut worst: Option<(f64, f64, Vec<f64>)> = None;
    let mut sampled = Vec::with_capacity(times.len());
    for &t in &times {
        q = reach(arm, &desired.pose_at(t), &q, home).map_err(|source| RunError::Unreachable {
            what: format!("desired camera pose at t = {t:.3} s"),
            source,
        })?;
        if t == 0.0 {
            notes.push(format!(
                "desired joints (t = 0): {}",
                describe_joints(arm, &q)
            ));
        }
        let m = arm.limit_margin(&q);
        if worst.as_ref().is_none_or(|w| m < w.0) {
            worst = Some((m, t, q.clone()));
        }
        sampled.push(DesiredJoints { t, q: q.clone() });
    }
    if let (true, Some((m, t, qw))) = (times.len() > 1, worst) {
        notes.push(format!(
            "desired motion reachable at {} sampled times; tightest at t = {t:.3} s (normalised margin {m:.3}): {}",
            times.len(),
            describe_joints(arm, &qw)
        ));
    }
    Ok((notes, sampled))
}

/// Whether the arm's own links hide the target from the camera at the start (`q0`, the
/// arm's tool frame at `pose0`) and at each sampled desired pose, the camera and the
/// target placed by `configuration`: an error naming the pose, the links and the dots
/// whose centres are hidden; a note for dots only partly hidden. The links welded to the
/// tool frame (the camera's body, or the target's) never hide it.
pub fn occlusion_notes(
    arm: &mut Arm,
    (camera, configuration): (
        (&crate::camera::Intrinsics, &crate::camera::Distortion),
        &crate::sim::Configuration,
    ),
    target: &crate::pattern::Target,
    (q0, pose0): (&[f64], &Isometry3<f64>),
    desired: &[DesiredJoints],
    motion: &DesiredMotion,
) -> Result<Vec<String>, RunError> {
    let near = crate::sim::source::near_m();
    let mut occlusion = crate::occlusion::Occlusion::new(camera.0, camera.1, near);
    let mut notes = Vec::new();
    let starts = std::iter::once(("initial".to_string(), q0, *pose0));
    let ends = desired.iter().map(|d| {
        let which = format!("desired (t = {:.3} s)", d.t);
        (which, &d.q[..], motion.pose_at(d.t))
    });
    for (which, q, pose) in starts.chain(ends) {
        arm.set_configuration(q)
            .map_err(|source| RunError::Unreachable {
                what: format!("the {which} posture"),
                source,
            })?;
        let visuals = arm.visuals();
        let (pose, target) = configuration.world_at(&pose, target);
        let in_view = occlusion.in_view(&pose, &visuals);
        let hidden = occlusion.hidden_dots(&pose, &target, &in_view);
        if hidden.iter().any(|h| h.centre) {
            return Err(RunError::Occluded {
                which,
                loss: crate::sim::FeatureLoss::Occluded {
                    hidden: hidden.into_iter().filter(|h| h.centre).collect(),
                    detector: None,
                },
            });
        }
        if !hidden.is_empty() {
            let loss = crate::sim::FeatureLoss::Occluded {
                hidden,
                detector: None,
            };
            notes.push(format!("warning: the {which} camera: {loss}"));
        }
    }
    arm.set_configuration(q0)
        .map_err(|source| RunError::Unreachable {
            what: "[initial] posture".into(),
            source,
        })?;
    notes.push(format!(
        "no link of the arm hides the target at the start or the {} sampled desired pose(s)",
        desired.len()
    ));
    Ok(notes)
}
