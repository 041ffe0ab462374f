//! `<mimic>` joints on the camera chain: the controller's joint space is the independent
//! joints, the Jacobian over them (`J_full M`) matches finite differences, the physics
//! drives the followers so that the simulated camera agrees with the kinematic model, a
//! follower's own limits bound its leader, and scenarios with a mimic chain validate and
//! converge. The test arm is `tests/data/mimic_arm.urdf` (the 6-DOF arm with a wrist
//! joint mimicking the elbow, and an off-chain finger mimicking that wrist joint).

use homography_servo::geometry::{log_so3, Twist};
use homography_servo::na::{Isometry3, Vector3};
use homography_servo::robot::{Arm, LimitOverride, MappingConfig, PhysicsConfig, TwistMapper};
use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{check_scenario, run_scenario, FeatureMode, RunOptions};
use std::path::PathBuf;

mod common;
use common::repo;

const CAMERA: &str = "camera_optical_frame";
/// The independent joints, root first.
const JOINTS: [&str; 6] = [
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
];
/// `wrist_twin_joint = TWIN_K · elbow_joint + TWIN_C` (its `<mimic>`).
const TWIN_K: f64 = -0.5;
const TWIN_C: f64 = 0.1;
/// `finger_joint = 0.01 · wrist_twin_joint + 0.02`.
fn finger_of(twin: f64) -> f64 {
    0.01 * twin + 0.02
}

fn urdf_path() -> PathBuf {
    repo().join("tests/data/mimic_arm.urdf")
}

fn urdf_text() -> String {
    std::fs::read_to_string(urdf_path()).unwrap()
}

fn mimic_arm() -> Arm {
    Arm::load(&urdf_path(), CAMERA, &PhysicsConfig::default()).unwrap()
}

/// The same arm with the twin joint's `<mimic>` removed: a 7-joint arm whose twin joint
/// is independent (the ground truth for the coupled arm).
fn seven_joint_arm() -> Arm {
    let text = urdf_text().replace(
        r#"<mimic joint="elbow_joint" multiplier="-0.5" offset="0.1"/>"#,
        "",
    );
    assert!(!text.contains(r#"mimic joint="elbow_joint""#));
    Arm::from_urdf_str(
        &text,
        &repo().join("tests/data"),
        CAMERA,
        &PhysicsConfig::default(),
    )
    .unwrap()
}

/// The 7-joint configuration the coupled arm takes at independent joints `q`.
fn with_twin(q: &[f64]) -> Vec<f64> {
    let mut full = q[..3].to_vec();
    full.push(q[3]);
    full.push(TWIN_K * q[2] + TWIN_C);
    full.extend_from_slice(&q[4..]);
    full
}

/// Some configurations within the limits.
fn configurations() -> Vec<Vec<f64>> {
    vec![
        vec![0.1, -1.2, 1.5, -1.0, 0.4, 0.2],
        vec![-0.7, -0.6, -1.9, 0.8, -1.3, 2.0],
        vec![2.0, -2.0, 0.3, -2.5, 1.0, -0.4],
    ]
}

/// Pose `b` relative to pose `a` of two links of `poses`.
fn relative(poses: &[(String, Isometry3<f64>)], a: &str, b: &str) -> Isometry3<f64> {
    let find = |n: &str| poses.iter().find(|(m, _)| m == n).unwrap().1;
    find(a).inverse() * find(b)
}

/// The twin joint's angle (about x of `wrist_1_link`) from link poses.
fn twin_angle(poses: &[(String, Isometry3<f64>)]) -> f64 {
    let r = relative(poses, "wrist_1_link", "wrist_twin_link");
    let axis = r.rotation.scaled_axis();
    assert!(axis.y.abs() < 1e-7 && axis.z.abs() < 1e-7, "{axis:?}");
    axis.x
}

/// The finger's travel (along z of `wrist_3_link`, from its origin offset) from link poses.
fn finger_travel(poses: &[(String, Isometry3<f64>)]) -> f64 {
    relative(poses, "wrist_3_link", "finger_link").translation.z - 0.03
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let dt = (a.translation.vector - b.translation.vector).norm();
    let dr = (a.rotation.inverse() * b.rotation).angle();
    (dt, dr)
}

#[test]
fn the_controlled_joints_are_the_independent_ones_and_the_fk_couples_the_followers() {
    let arm = mimic_arm();
    assert_eq!(arm.joint_names(), JOINTS);
    assert_eq!(arm.dof(), 6);
    let seven = seven_joint_arm();
    assert_eq!(seven.dof(), 7);
    for q in configurations() {
        let (dt, dr) = pose_error(
            &arm.camera_pose_fk(&q),
            &seven.camera_pose_fk(&with_twin(&q)),
        );
        assert!(dt < 1e-12 && dr < 1e-12, "{q:?}: {dt} m, {dr} rad");
        // Link poses from the kinematics place both followers.
        let fk = arm.link_poses_fk(&q);
        assert!((twin_angle(&fk) - (TWIN_K * q[2] + TWIN_C)).abs() < 1e-12);
        assert!((finger_travel(&fk) - finger_of(TWIN_K * q[2] + TWIN_C)).abs() < 1e-12);
    }
}

#[test]
fn jacobian_over_the_independent_joints_matches_finite_differences() {
    let arm = mimic_arm();
    let seven = seven_joint_arm();
    let h = 1e-6;
    for q in configurations() {
        let j = arm.camera_jacobian(&q);
        assert_eq!((j.nrows(), j.ncols()), (6, 6));
        for i in 0..6 {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[i] += h;
            qm[i] -= h;
            let (tp, tm) = (arm.camera_pose_fk(&qp), arm.camera_pose_fk(&qm));
            let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            let w =
                log_so3(&(tp.rotation * tm.rotation.inverse()).to_rotation_matrix()) / (2.0 * h);
            for r in 0..3 {
                assert!((j[(r, i)] - v[r]).abs() < 1e-6, "q {q:?} col {i} row {r}");
                assert!(
                    (j[(r + 3, i)] - w[r]).abs() < 1e-6,
                    "q {q:?} col {i} row {}",
                    r + 3
                );
            }
        }
        // J = J_full M: the elbow's column carries the twin's, times its multiplier.
        let j7 = seven.camera_jacobian(&with_twin(&q));
        for r in 0..6 {
            assert!((j[(r, 2)] - (j7[(r, 2)] + TWIN_K * j7[(r, 4)])).abs() < 1e-12);
            assert!((j[(r, 3)] - j7[(r, 3)]).abs() < 1e-12);
        }
        assert!(
            (0..6).any(|r| (j[(r, 2)] - j7[(r, 2)]).abs() > 1e-3),
            "the twin moves the camera"
        );
    }
}

#[test]
fn follower_limits_bound_the_leader() {
    let arm = mimic_arm();
    let l = arm.joint_limits()[2];
    // twin ∈ [−1.0, 1.2] with twin = −0.5 elbow + 0.1 ⇔ elbow ∈ [−2.2, 2.2]; twin speed 1.0
    // ⇔ elbow speed 2.0. The elbow's own range is ±π at 3.15 rad/s.
    assert!(
        (l.lower + 2.2).abs() < 1e-12 && (l.upper - 2.2).abs() < 1e-12,
        "{l:?}"
    );
    assert!((l.velocity - 2.0).abs() < 1e-12, "{l:?}");
    // Without the coupling the elbow has its own, wider limits; the other joints keep
    // theirs.
    let seven = seven_joint_arm();
    let own = seven.joint_limits()[2];
    assert!(
        own.lower < -3.1 && own.upper > 3.1 && own.velocity > 3.0,
        "{own:?}"
    );
    for (i, k) in [(0, 0), (1, 1), (3, 3), (4, 5), (5, 6)] {
        assert_eq!(arm.joint_limits()[i], seven.joint_limits()[k]);
    }
    // An override of the follower's limits narrows the leader through the coupling:
    // twin ≥ −0.5 ⇔ elbow ≤ (−0.5 − 0.1)/(−0.5) = 1.2.
    let mut cfg = PhysicsConfig::default();
    cfg.joint_overrides.insert(
        "wrist_twin_joint".into(),
        LimitOverride {
            lower: Some(-0.5),
            ..LimitOverride::default()
        },
    );
    let over = Arm::load(&urdf_path(), CAMERA, &cfg).unwrap();
    let l = over.joint_limits()[2];
    assert!(
        (l.upper - 1.2).abs() < 1e-12 && (l.lower + 2.2).abs() < 1e-12,
        "{l:?}"
    );
    // Limits that leave the leader no range are refused, naming the follower.
    cfg.joint_overrides.insert(
        "wrist_twin_joint".into(),
        LimitOverride {
            lower: Some(1.15),
            upper: Some(1.19),
            ..LimitOverride::default()
        },
    );
    cfg.joint_overrides.insert(
        "elbow_joint".into(),
        LimitOverride {
            lower: Some(0.0),
            ..LimitOverride::default()
        },
    );
    let e = Arm::load(&urdf_path(), CAMERA, &cfg)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("wrist_twin_joint") && e.contains("no range"),
        "{e}"
    );
}

#[test]
fn physics_camera_pose_agrees_with_the_kinematic_model() {
    let mut arm = mimic_arm();
    let q0 = configurations()[0].clone();
    arm.set_configuration(&q0).unwrap();
    let (mut worst_t, mut worst_r, mut worst_twin, mut worst_finger) =
        (0.0f64, 0.0f64, 0.0f64, 0.0f64);
    // Commands ramp up over 0.2 s: a leader whose motor cannot realise a step of its
    // command (effort-bound) leaves its follower one step behind, by |multiplier| times
    // the velocity shortfall times dt, made up at the next step.
    for k in 0..1500 {
        let t = k as f64 * arm.dt();
        let ramp = (t / 0.2).min(1.0);
        let cmd = [
            0.3 * (2.0 * t).sin(),
            -0.4,
            1.2 * (3.0 * t).cos(),
            0.5,
            -0.6 * t.cos(),
            0.8,
        ]
        .map(|x| ramp * x);
        arm.step(&cmd).unwrap();
        let s = arm.state();
        let (dt, dr) = pose_error(&s.camera_pose, &arm.camera_pose_fk(&s.q));
        worst_t = worst_t.max(dt);
        worst_r = worst_r.max(dr);
        let poses = arm.link_poses();
        let twin = TWIN_K * s.q[2] + TWIN_C;
        worst_twin = worst_twin.max((twin_angle(&poses) - twin).abs());
        worst_finger = worst_finger.max((finger_travel(&poses) - finger_of(twin)).abs());
    }
    let s = arm.state();
    assert!(
        (s.q[2] - q0[2]).abs() > 0.2,
        "the elbow did not move: {:?}",
        s.q
    );
    assert!((s.q[1] - (q0[1] - 0.4 * 1.4)).abs() < 0.01, "{:?}", s.q);
    assert!(
        worst_t < 1e-6 && worst_r < 1e-6,
        "camera: {worst_t} m, {worst_r} rad"
    );
    assert!(worst_twin < 1e-6, "twin off its leader by {worst_twin} rad");
    assert!(
        worst_finger < 1e-6,
        "finger off its leader by {worst_finger} m"
    );
    // The physics link poses agree with the kinematic ones, and the visuals sit on them.
    let fk = arm.link_poses_fk(&s.q);
    for (name, pose) in arm.link_poses() {
        let k = fk.iter().find(|(n, _)| *n == name).unwrap().1;
        let (dt, dr) = pose_error(&pose, &k);
        assert!(dt < 1e-5 && dr < 1e-5, "{name}: {dt} m, {dr} rad");
    }
    let finger = common::pose_of(&arm.link_poses(), "finger_link");
    let v = common::visual_of(&arm.visuals(), "finger_link");
    assert!((v.world_pose.translation.vector - finger.translation.vector).norm() < 1e-12);
    // The realised twist is the Jacobian over the independent joints times their rates.
    let xd = arm.camera_jacobian(&s.q) * homography_servo::na::DVector::from_column_slice(&s.qdot);
    let r = s.camera_pose.rotation;
    assert!((r * s.realised_twist.v - Vector3::new(xd[0], xd[1], xd[2])).norm() < 1e-12);
}

#[test]
fn a_follower_whose_limit_binds_first_never_crosses_it() {
    let mut arm = mimic_arm();
    let mapper = TwistMapper::new(MappingConfig::default()).unwrap();
    // Elbow up drives the twin down to −1.0; elbow down drives it up to 1.2. The elbow's
    // own limits (±π) are never reached.
    for (dir, twin_bound) in [(1.0, -1.0), (-1.0, 1.2)] {
        let mut q = configurations()[0].clone();
        q[2] = 0.5 * dir;
        arm.set_configuration(&q).unwrap();
        let (mut worst, mut fastest, mut last) = (f64::NEG_INFINITY, 0.0f64, 0.0);
        let mut prev = twin_angle(&arm.link_poses());
        for _ in 0..2000 {
            let s = arm.state();
            let j = arm.camera_jacobian(&s.q);
            let r = s.camera_pose.rotation.inverse();
            let rate = dir * arm.joint_limits()[2].velocity;
            let v = Vector3::new(j[(0, 2)], j[(1, 2)], j[(2, 2)]) * rate;
            let w = Vector3::new(j[(3, 2)], j[(4, 2)], j[(5, 2)]) * rate;
            let cmd = mapper
                .try_map(&arm, &s.q, &Twist::new(r * v, r * w))
                .unwrap();
            arm.step(&cmd.qdot).unwrap();
            let twin = twin_angle(&arm.link_poses());
            worst = worst.max((twin - 1.2).max(-1.0 - twin));
            fastest = fastest.max((twin - prev).abs() / arm.dt());
            prev = twin;
            last = twin;
        }
        assert!(worst < 1e-4, "dir {dir}: twin past its limit by {worst}");
        assert!(
            (last - twin_bound).abs() < 0.05,
            "dir {dir}: twin stopped at {last}, not at its limit {twin_bound}"
        );
        assert!(
            fastest < 1.0 + 1e-3,
            "twin moved at {fastest} rad/s (limit 1.0)"
        );
        let elbow = arm.state().q[2];
        assert!(
            elbow.abs() < 2.2 + 1e-4 && elbow.abs() > 2.1,
            "elbow at {elbow}"
        );
    }
}

fn mimic_scenario() -> Scenario {
    let mut s = Scenario::from_file(repo().join("scenarios/regulation.toml")).unwrap();
    s.robot.as_mut().unwrap().urdf = urdf_path();
    s
}

#[test]
fn a_projected_regulation_on_a_mimic_chain_converges() {
    // The scenario's own 10 s (about half a second of wall time, projected).
    let s = mimic_scenario();
    let opts = RunOptions {
        features: FeatureMode::Projected,
        ..RunOptions::default()
    };
    let out = run_scenario(&s, &s.default_base_dir(), &opts).unwrap();
    assert!(out.summary.converged, "{}", out.stop_message);
    assert!(out.summary.final_translation_error_mm.unwrap() < 1.0);
    assert!(out.rows.iter().all(|r| r.q.len() == 6 && r.qd.len() == 6));
    // The twin stayed within its limits all along.
    for r in &out.rows {
        let twin = TWIN_K * r.q[2] + TWIN_C;
        assert!((-1.0..=1.2).contains(&twin), "twin {twin} at t = {}", r.t);
    }
}

#[test]
fn validation_and_check_accept_a_mimic_chain() {
    let s = mimic_scenario();
    let dir = s.default_base_dir();
    s.validate(&dir).unwrap();
    let notes = check_scenario(&s, &dir).unwrap().join("\n");
    assert!(notes.contains("robot: 6 joints"), "{notes}");
    assert!(notes.contains("desired joints (t = 0): "), "{notes}");
    assert!(
        notes.contains("elbow_joint = ") && notes.contains("margins"),
        "{notes}"
    );
    assert!(!notes.contains("wrist_twin_joint"), "{notes}");
    // `robot.home` lists the independent joints only; the IK prefers it.
    let mut homed = s.clone();
    let home = vec![0.0, -0.1, -1.9, -4.5, 1.4, -2.0];
    homed.robot.as_mut().unwrap().home = Some(home);
    let notes = check_scenario(&homed, &dir).unwrap().join("\n");
    assert!(notes.contains("elbow_joint = -1.95"), "{notes}");
    let mut seven = s.clone();
    seven.robot.as_mut().unwrap().home = Some(vec![0.0; 7]);
    let err = seven.validate(&dir).unwrap_err();
    let p = &err.problems()[0];
    assert_eq!(p.key, "robot.home");
    assert!(
        p.reason.contains("6 movable joints") && p.reason.contains("<mimic>"),
        "{p}"
    );
}

#[test]
fn a_chain_mimic_of_a_joint_off_the_chain_or_a_mimic_loop_is_refused_alike() {
    let tmp = std::env::temp_dir().join(format!("hs-mimic-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    // The twin follows the finger, which no longer mimics: a leader off the chain.
    let off_chain = urdf_text()
        .replace(
            r#"<mimic joint="wrist_twin_joint" multiplier="0.01" offset="0.02"/>"#,
            "",
        )
        .replace(
            r#"<mimic joint="elbow_joint""#,
            r#"<mimic joint="finger_joint""#,
        );
    // The twin follows the finger, which follows the twin: a loop.
    let looped = urdf_text().replace(
        r#"<mimic joint="elbow_joint""#,
        r#"<mimic joint="finger_joint""#,
    );
    for (name, text, why) in [
        ("off_chain", off_chain, "not a joint of the camera chain"),
        ("looped", looped, "loop"),
    ] {
        let e = Arm::from_urdf_str(&text, &tmp, CAMERA, &PhysicsConfig::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("wrist_twin_joint") && e.contains(why),
            "{name}: {e}"
        );
        let file = tmp.join(format!("{name}.urdf"));
        std::fs::write(&file, &text).unwrap();
        let mut s = mimic_scenario();
        s.robot.as_mut().unwrap().urdf = file;
        let err = s.validate(&s.default_base_dir()).unwrap_err();
        let p = &err.problems()[0];
        assert_eq!(p.key, "robot.camera_link", "{name}: {p}");
        assert!(
            p.reason.contains("wrist_twin_joint") && p.reason.contains(why),
            "{name}: {p}"
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
