//! Bringing one's own robot: a camera mounted at an offset without editing the URDF,
//! home-preferring IK and reachability checks, Collada/OBJ meshes with their materials and
//! URDF colours, the collision fallback of a broken visual, soft limits, limit overrides,
//! mimic joints and held gripper joints. The test arm is `tests/data/own_arm/own_arm.urdf`.

use homography_servo::geometry::Twist;
use homography_servo::na::{Isometry3, Vector3};
use homography_servo::robot::{
    Arm, CameraMount, LimitOverride, MappingConfig, PhysicsConfig, TwistMapper, KEEP_AWAY,
};
use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{
    arm_loop_config, check_scenario, intrinsics_of, load_arm, outside_view_of, run_scenario,
    scene_points, target_of, ArmSnapshot, FeatureMode, RunOptions,
};
use std::path::PathBuf;

mod common;
use common::{error_chain, repo};

fn own_urdf() -> PathBuf {
    repo().join("tests/data/own_arm/own_arm.urdf")
}

fn own_arm(cfg: &PhysicsConfig) -> Result<Arm, homography_servo::robot::RobotError> {
    Arm::load(&own_urdf(), "camera_optical_frame", cfg)
}

fn regulation() -> Scenario {
    Scenario::from_file(repo().join("scenarios/regulation.toml")).unwrap()
}

fn close(a: [f32; 4], b: [f32; 4]) -> bool {
    a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-6)
}

#[test]
fn mount_on_the_flange_reproduces_the_shipped_scenario() {
    let mut shipped = regulation();
    shipped.sim.duration_s = 2.0;
    let mut mounted = shipped.clone();
    // The shipped optical frame: ee_link → camera_mount (a translation) → camera_optical_
    // joint (a rotation); one offset with that translation and rotation is the same frame.
    let urdf = urdf_rs::read_file(repo().join("robots/arm6.urdf")).unwrap();
    let joint = |n: &str| {
        urdf.joints
            .iter()
            .find(|j| j.name == n)
            .unwrap()
            .origin
            .clone()
    };
    let (t, r) = (joint("camera_mount"), joint("camera_optical_joint"));
    assert_eq!((t.rpy.0, r.xyz.0), ([0.0; 3], [0.0; 3]));
    mounted.robot.as_mut().unwrap().camera_mount = Some(CameraMount {
        parent: "ee_link".into(),
        xyz: t.xyz.0,
        rpy: r.rpy.0,
    });
    let opts = RunOptions {
        features: FeatureMode::Projected,
        ..RunOptions::default()
    };
    let dir = shipped.default_base_dir();
    let a = run_scenario(&shipped, &dir, &opts).unwrap();
    let b = run_scenario(&mounted, &dir, &opts).unwrap();
    assert_eq!(a.rows.len(), 61);
    assert!(
        a.rows == b.rows,
        "telemetry differs between URDF frame and mount"
    );
    assert_eq!(a.camera_positions, b.camera_positions);
    // And the mounted frame moved the camera (not a run that stood still).
    let (p0, p1) = (a.camera_positions[0], a.camera_positions[60]);
    let moved = (0..3).map(|k| (p0[k] - p1[k]).powi(2)).sum::<f64>().sqrt();
    assert!(moved > 0.05, "camera moved only {moved} m");

    // A mount elsewhere changes the camera: the frame really comes from the mount.
    let arm = Arm::load(
        &repo().join("robots/arm6.urdf"),
        "unused",
        &PhysicsConfig {
            camera_mount: Some(CameraMount {
                parent: "ee_link".into(),
                xyz: [0.0, 0.1, 0.0],
                rpy: [0.0, 0.0, 0.0],
            }),
            ..PhysicsConfig::default()
        },
    )
    .unwrap();
    let q = vec![0.1, -1.2, 1.4, -1.6, -1.57, 0.2];
    let ee = common::pose_of(&arm.link_poses_fk(&q), "ee_link");
    let cam = arm.camera_pose_fk(&q);
    let expect = ee * Isometry3::translation(0.0, 0.1, 0.0);
    assert!((cam.translation.vector - expect.translation.vector).norm() < 1e-12);
    assert!((cam.rotation.inverse() * expect.rotation).angle() < 1e-12);

    // Errors: an unknown parent names it; camera_link set beside a mount is refused.
    let e = Arm::load(
        &repo().join("robots/arm6.urdf"),
        "unused",
        &PhysicsConfig {
            camera_mount: Some(CameraMount {
                parent: "nolink".into(),
                xyz: [0.0; 3],
                rpy: [0.0; 3],
            }),
            ..PhysicsConfig::default()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("camera_mount") && e.contains("nolink"), "{e}");
    let mut both = mounted.clone();
    both.robot.as_mut().unwrap().camera_link = "camera_link".into();
    let e = both.validate(&dir).unwrap_err().to_string();
    assert!(e.contains("robot.camera_link"), "{e}");
}

#[test]
fn check_rejects_a_desired_pose_blocked_by_a_limit_and_names_the_joint() {
    let s = regulation();
    let dir = s.default_base_dir();
    // Reachable: the notes give joints and margins for the start and the desired pose.
    let notes = check_scenario(&s, &dir).unwrap().join("\n");
    assert!(
        notes.contains("start joints: shoulder_pan_joint = "),
        "{notes}"
    );
    assert!(notes.contains("desired joints (t = 0): "), "{notes}");
    assert!(notes.contains("margins"), "{notes}");
    // Start at the IK solution of the initial pose (seeded there) and squeeze the elbow's
    // range around its start angle: the arm starts, but the desired pose needs the elbow
    // elsewhere on every branch.
    let arm = load_arm(&s, &dir).unwrap();
    let start = s.initial.camera_pose.unwrap().to_isometry();
    let q0 = arm.solve_ik_spread(&start, 12, 0).unwrap();
    let e0 = q0[2];
    let mut blocked = s.clone();
    blocked.initial.ik_seed = Some(q0);
    blocked.robot.as_mut().unwrap().joint_overrides.insert(
        "elbow_joint".into(),
        LimitOverride {
            lower: Some(e0 - 0.01),
            upper: Some(e0 + 0.01),
            ..LimitOverride::default()
        },
    );
    let e = error_chain(&check_scenario(&blocked, &dir).unwrap_err());
    assert!(
        e.contains("desired camera pose") && e.contains("joint 'elbow_joint'"),
        "{e}"
    );
    // An override naming no joint is refused with its key.
    let mut typo = s.clone();
    typo.robot
        .as_mut()
        .unwrap()
        .joint_overrides
        .insert("elbow".into(), LimitOverride::default());
    let e = typo.validate(&dir).unwrap_err().to_string();
    assert!(e.contains("robot.joint_overrides.elbow"), "{e}");
    // Holding a joint of the camera chain is refused with its key.
    let mut held = s.clone();
    held.robot
        .as_mut()
        .unwrap()
        .fixed_joints
        .insert("wrist_1_joint".into(), 0.0);
    let e = held.validate(&dir).unwrap_err().to_string();
    assert!(
        e.contains("robot.fixed_joints.wrist_1_joint") && e.contains("camera chain"),
        "{e}"
    );
    // A home posture of the wrong length is refused.
    let mut short = s.clone();
    short.robot.as_mut().unwrap().home = Some(vec![0.0; 3]);
    let e = short.validate(&dir).unwrap_err().to_string();
    assert!(e.contains("robot.home"), "{e}");
}

#[test]
fn ik_prefers_the_solution_closest_to_home_away_from_limits() {
    let arm = Arm::load(
        &repo().join("robots/arm6.urdf"),
        "camera_optical_frame",
        &PhysicsConfig::default(),
    )
    .unwrap();
    let q_true = vec![0.3, -1.2, 1.4, -1.6, -1.57, 0.2];
    let target = arm.camera_pose_fk(&q_true);
    // Distinct solutions of the same pose from many seeds.
    let mut solutions: Vec<Vec<f64>> = Vec::new();
    for seed in 0..40 {
        let mut rng_q = q_true.clone();
        for (k, x) in rng_q.iter_mut().enumerate() {
            *x += ((seed * 7 + k as u64 * 3) % 11) as f64 * 0.5 - 2.5;
        }
        let rng_q: Vec<f64> = rng_q
            .iter()
            .zip(arm.joint_limits())
            .map(|(x, l)| l.clamp(*x))
            .collect();
        if let Ok(q) = arm.solve_ik(&target, &rng_q) {
            if solutions
                .iter()
                .all(|s| s.iter().zip(&q).any(|(a, b)| (a - b).abs() > 1e-3))
            {
                solutions.push(q);
            }
        }
    }
    let away: Vec<&Vec<f64>> = solutions
        .iter()
        .filter(|q| arm.limit_margin(q) >= KEEP_AWAY)
        .collect();
    assert!(away.len() >= 2, "only {} distinct solutions", away.len());
    for s in away {
        // Home near this solution (0.1 rad off on every joint): IK returns it.
        let home: Vec<f64> = s.iter().map(|x| x + 0.1).collect();
        let home: Vec<f64> = home
            .iter()
            .zip(arm.joint_limits())
            .map(|(x, l)| l.clamp(*x))
            .collect();
        let q = arm
            .solve_ik_preferring(&target, Some(&home), 12, 0)
            .unwrap();
        let d = q
            .iter()
            .zip(s)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(d < 1e-5, "home {home:?} gave {q:?}, expected {s:?}");
        let pose = arm.camera_pose_fk(&q);
        assert!((pose.translation.vector - target.translation.vector).norm() < 1e-6);
    }
}

#[test]
fn materials_and_meshes_reach_the_visuals() {
    let arm = own_arm(&PhysicsConfig::default()).unwrap();
    let vis = arm.visuals();
    let of = |link: &str| vis.iter().filter(|v| v.link == link).collect::<Vec<_>>();
    // OBJ with two .mtl materials: two parts in their Kd colours (alpha from d).
    let base = of("base");
    assert_eq!(base.len(), 2);
    assert!(
        close(base[0].color, [0.1, 0.8, 0.2, 1.0]),
        "{:?}",
        base[0].color
    );
    assert!(
        close(base[1].color, [0.9, 0.9, 0.1, 0.5]),
        "{:?}",
        base[1].color
    );
    assert_eq!(base[0].mesh.indices.len(), 6);
    assert_eq!(base[1].mesh.indices.len(), 3);
    // Robot-level named material and an inline colour.
    assert!(close(of("link1")[0].color, [0.0, 0.0, 1.0, 1.0]));
    assert!(close(of("link2")[0].color, [1.0, 0.5, 0.0, 1.0]));
    // Collada: 4 triangles in its material's diffuse colour, its unit (cm) applied.
    let flange = of("flange");
    assert_eq!(flange.len(), 1);
    assert!(
        close(flange[0].color, [0.8, 0.1, 0.1, 1.0]),
        "{:?}",
        flange[0].color
    );
    assert_eq!(flange[0].mesh.indices.len(), 12);
    let extent = flange[0]
        .mesh
        .positions
        .iter()
        .flatten()
        .fold(0.0f32, |m, x| m.max(x.abs()));
    assert!((extent - 0.04).abs() < 1e-6, "extent {extent}");
    // The missing visual mesh: the link's collision box instead, in the visual's colour.
    let finger = of("finger_left");
    assert_eq!(finger.len(), 1);
    assert!(close(finger[0].color, [0.0, 0.0, 1.0, 1.0]));
    let xs: Vec<f32> = finger[0].mesh.positions.iter().map(|p| p[0]).collect();
    let span =
        xs.iter().cloned().fold(f32::MIN, f32::max) - xs.iter().cloned().fold(f32::MAX, f32::min);
    assert!((span - 0.02).abs() < 1e-6, "collision box x extent {span}");
    // No material anywhere: grey.
    assert!(close(of("finger_right")[0].color, [0.7, 0.7, 0.72, 1.0]));
}

#[test]
fn soft_limits_and_overrides_bound_the_joints_and_are_never_crossed() {
    let mut arm = own_arm(&PhysicsConfig::default()).unwrap();
    assert_eq!(arm.joint_names(), ["yaw", "pitch", "roll"]);
    let lim: Vec<(f64, f64)> = arm
        .joint_limits()
        .iter()
        .map(|l| (l.lower, l.upper))
        .collect();
    assert_eq!(lim, vec![(-1.0, 1.0), (-0.8, 0.8), (-3.0, 3.0)]);
    let mapper = TwistMapper::new(MappingConfig::default()).unwrap();
    for i in 0..2 {
        for dir in [1.0, -1.0] {
            let mut q = vec![0.0, 0.3, 0.0];
            q[i] = 0.5 * dir;
            arm.set_configuration(&q).unwrap();
            let (mut worst, mut last) = (f64::NEG_INFINITY, 0.0);
            for _ in 0..2000 {
                let s = arm.state();
                // The twist of joint i turning towards its limit at full speed.
                let j = arm.camera_jacobian(&s.q);
                let r = s.camera_pose.rotation.inverse();
                let rate = dir * arm.joint_limits()[i].velocity;
                let v = Vector3::new(j[(0, i)], j[(1, i)], j[(2, i)]) * rate;
                let w = Vector3::new(j[(3, i)], j[(4, i)], j[(5, i)]) * rate;
                let cmd = mapper
                    .try_map(&arm, &s.q, &Twist::new(r * v, r * w))
                    .expect("valid state and twist");
                arm.step(&cmd.qdot).unwrap();
                let q = arm.state().q;
                let l = arm.joint_limits()[i];
                worst = worst.max(q[i] - l.upper).max(l.lower - q[i]);
                last = q[i];
            }
            let l = arm.joint_limits()[i];
            assert!(
                worst < 1e-4,
                "joint {i} dir {dir}: soft limit crossed by {worst}"
            );
            let bound = if dir > 0.0 { l.upper } else { l.lower };
            assert!(
                (last - bound).abs() < 0.05,
                "joint {i} stopped at {last}, not at {bound}"
            );
        }
    }
    // Overrides replace the soft range too; an unknown joint is named.
    let mut over = PhysicsConfig::default();
    over.joint_overrides.insert(
        "yaw".into(),
        LimitOverride {
            lower: Some(-0.5),
            velocity: Some(0.7),
            ..LimitOverride::default()
        },
    );
    let arm = own_arm(&over).unwrap();
    let l = arm.joint_limits()[0];
    assert_eq!(
        (l.lower, l.upper, l.velocity, l.effort),
        (-0.5, 1.0, 0.7, 100.0)
    );
    over.joint_overrides
        .insert("nope".into(), LimitOverride::default());
    let e = own_arm(&over).unwrap_err().to_string();
    assert!(e.contains("joint_overrides.nope"), "{e}");
}

#[test]
fn mimic_fingers_follow_the_held_leader_in_physics_and_visuals() {
    let mut cfg = PhysicsConfig::default();
    cfg.fixed_joints.insert("finger_left_joint".into(), 0.03);
    let mut arm = own_arm(&cfg).unwrap();
    let local = |arm: &Arm, link: &str| {
        let poses = arm.link_poses();
        common::pose_of(&poses, "flange").inverse() * common::pose_of(&poses, link)
    };
    let check = |arm: &Arm| {
        let left = local(arm, "finger_left").translation.vector;
        let right = local(arm, "finger_right").translation.vector;
        assert!(
            (left - Vector3::new(0.03, 0.03, 0.0)).norm() < 1e-9,
            "{left:?}"
        );
        assert!(
            (right - Vector3::new(0.03, -0.03, 0.0)).norm() < 1e-9,
            "{right:?}"
        );
        // The visual of finger_right sits at its link pose (origin 0.01 along x).
        let link = common::pose_of(&arm.link_poses(), "finger_right");
        let v = common::visual_of(&arm.visuals(), "finger_right");
        let expect = link * Isometry3::translation(0.01, 0.0, 0.0);
        assert!((v.world_pose.translation.vector - expect.translation.vector).norm() < 1e-9);
    };
    arm.set_configuration(&[0.2, 0.3, -0.4]).unwrap();
    check(&arm);
    // Held while the arm moves under gravity and motors.
    for _ in 0..500 {
        arm.step(&[0.5, -0.3, 1.0]).unwrap();
    }
    assert!(arm.state().q[0] > 0.35, "the arm did not move");
    check(&arm);
    // The kinematic link poses agree.
    let q = arm.state().q;
    let fk = arm.link_poses_fk(&q);
    let f = common::pose_of(&fk, "flange");
    let r = common::pose_of(&fk, "finger_right");
    assert!(((f.inverse() * r).translation.vector - Vector3::new(0.03, -0.03, 0.0)).norm() < 1e-9);

    // Misuse is refused, naming the key.
    for (name, v, what) in [
        ("finger_right_joint", 0.01, "finger_left_joint"),
        ("pitch", 0.1, "camera chain"),
        ("finger_left_joint", 0.5, "outside"),
        ("thumb", 0.0, "no movable joint"),
    ] {
        let mut cfg = PhysicsConfig::default();
        cfg.fixed_joints.insert(name.into(), v);
        let e = own_arm(&cfg).unwrap_err().to_string();
        assert!(
            e.contains(&format!("fixed_joints.{name}")) && e.contains(what),
            "{e}"
        );
    }
}

#[test]
fn example_documents_the_robot_fields() {
    let text = std::fs::read_to_string(repo().join("scenarios/example.toml")).unwrap();
    for k in [
        "home =",
        "joint_overrides =",
        "joint_overrides.",
        "fixed_joints =",
        "fixed_joints.",
        "camera_mount = { parent =",
        "lower =",
        "upper =",
        "velocity =",
        "effort =",
    ] {
        assert!(text.contains(k), "example.toml does not show `{k}`");
    }
}

#[test]
fn robot_home_steers_the_start_posture_of_a_scenario() {
    let s = regulation();
    let dir = s.default_base_dir();
    let arm = load_arm(&s, &dir).unwrap();
    let start = s.initial.camera_pose.unwrap().to_isometry();
    let q_default = arm.solve_ik_spread(&start, 12, 0).unwrap();
    // Another solution of the start pose, clear of the limits: flip the shoulder.
    let mut other = None;
    for k in 0..24 {
        let mut seed = q_default.clone();
        seed[0] += std::f64::consts::PI;
        seed[1] = -3.0 + 0.25 * k as f64;
        seed[2] = -seed[2];
        if let Ok(q) = arm.solve_ik(&start, &seed) {
            let far = q.iter().zip(&q_default).any(|(a, b)| (a - b).abs() > 0.3);
            if far && arm.limit_margin(&q) >= KEEP_AWAY {
                other = Some(q);
                break;
            }
        }
    }
    let other = other.expect("a second IK branch");
    let start_line = |s: &Scenario| {
        check_scenario(s, &dir)
            .unwrap()
            .into_iter()
            .find(|n| n.starts_with("start joints:"))
            .unwrap()
    };
    let mut homed = s.clone();
    homed.robot.as_mut().unwrap().home = Some(other.clone());
    let line = start_line(&homed);
    let want = format!("shoulder_pan_joint = {:.4} ", other[0]);
    assert!(line.contains(&want), "{line} (wanted {want})");
    // Without home: the default (farthest from the limits), which differs.
    let line = start_line(&s);
    let want = format!("shoulder_pan_joint = {:.4} ", q_default[0]);
    assert!(line.contains(&want), "{line} (wanted {want})");
    assert!((other[0] - q_default[0]).abs() > 1e-3 || (other[1] - q_default[1]).abs() > 1e-3);
}

#[test]
fn telemetry_columns_and_joint_plot_name_the_urdf_joints() {
    let mut s = regulation();
    s.apply_overrides(&["sim.duration_s=0.5"]).unwrap();
    let out = std::env::temp_dir().join(format!("hs-own-names-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = RunOptions {
        out_dir: Some(out.clone()),
        features: FeatureMode::Projected,
        ..RunOptions::default()
    };
    run_scenario(&s, &s.default_base_dir(), &opts).unwrap();
    let text = std::fs::read_to_string(out.join("telemetry.csv")).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let arm6 = [
        "shoulder_pan_joint",
        "shoulder_lift_joint",
        "elbow_joint",
        "wrist_1_joint",
        "wrist_2_joint",
        "wrist_3_joint",
    ];
    let at = header.iter().position(|c| *c == "lambda_z").unwrap() + 1;
    let want: Vec<String> = arm6
        .iter()
        .map(|n| format!("q_{n}"))
        .chain(arm6.iter().map(|n| format!("qd_{n}")))
        .collect();
    assert_eq!(&header[at..at + 12], &want[..], "{header:?}");
    assert_eq!(header[at + 12], "position_limited");
    let back = homography_servo::report::read_telemetry_csv(out.join("telemetry.csv")).unwrap();
    assert_eq!(back.joint_names, Some(arm6.map(String::from).to_vec()));
    assert_eq!(back.dof, 6);
    assert!(!back.rows.is_empty() && back.rows.iter().all(|r| r.q.len() == 6));
    assert!(out.join("joints.png").is_file());
    let _ = std::fs::remove_dir_all(&out);
}

/// The default outside view of a shipped scenario's start: every link's origin and the
/// target centre project inside the image, and the scene is not lost in a corner of it.
#[test]
fn default_outside_view_frames_every_link_and_the_target() {
    for file in ["regulation.toml", "arm7.toml"] {
        let s = Scenario::from_file(repo().join("scenarios").join(file)).unwrap();
        let dir = s.default_base_dir();
        let mut arm = load_arm(&s, &dir).unwrap();
        arm_loop_config(&s, &dir, &mut arm).unwrap();
        let target = target_of(&s, &dir);
        let camera = arm.state().camera_pose;
        let snapshot = ArmSnapshot::of(&arm);
        let points = scene_points(&target, &[&snapshot], &[camera]);
        let view = outside_view_of(&s, &intrinsics_of(&s), &points).unwrap();
        let intr = view.intrinsics;
        let links = arm.link_poses();
        assert!(links.len() > arm.dof(), "{file}: {} links", links.len());
        let mut px = Vec::new();
        for (name, p) in links
            .iter()
            .map(|(n, p)| (n.as_str(), p.translation.vector))
            .chain([("target centre", target.pose.translation.vector)])
        {
            let uv = intr
                .project_world(&view.pose, &p.into())
                .unwrap_or_else(|| panic!("{file}: {name} is behind the outside camera"));
            assert!(
                intr.contains(&uv, 0.0),
                "{file}: {name} at {uv:?} is out of the picture"
            );
            px.push(uv);
        }
        let extent = |f: fn(&homography_servo::na::Point2<f64>) -> f64| {
            let v: Vec<f64> = px.iter().map(f).collect();
            v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
        };
        let fill = (extent(|p| p.x) / intr.width as f64).max(extent(|p| p.y) / intr.height as f64);
        assert!(
            fill > 0.3,
            "{file}: the scene spans only {fill:.2} of the picture"
        );
    }
}

/// `output.outside_view` replaces the framing; a view with no direction is refused with
/// the key named.
#[test]
fn outside_view_setting_is_used_and_checked() {
    let mut s = regulation();
    s.apply_overrides(&[
        "output.outside_view={ eye = [1.0, -2.0, 1.5], look_at = [0.5, 0.0, 0.4] }",
    ])
    .unwrap();
    let view = outside_view_of(&s, &intrinsics_of(&s), &[]).unwrap();
    assert!((view.pose.translation.vector - Vector3::new(1.0, -2.0, 1.5)).norm() < 1e-12);
    let axis = view.pose.rotation * Vector3::z();
    let want = (Vector3::new(0.5, 0.0, 0.4) - Vector3::new(1.0, -2.0, 1.5)).normalize();
    assert!((axis - want).norm() < 1e-9, "{axis:?}");
    for bad in [
        "output.outside_view.look_at=[1.0, -2.0, 1.5]",
        "output.outside_view.look_at=[1.0, -2.0, 0.0]",
    ] {
        let mut b = s.clone();
        b.apply_overrides(&[bad]).unwrap();
        let e = b.validate(&b.default_base_dir()).unwrap_err().to_string();
        assert!(e.contains("output.outside_view"), "{bad}: {e}");
    }
}

#[test]
fn describe_names_the_mount_instead_of_the_camera_link() {
    let mut s = regulation();
    let d = s.describe();
    assert!(d.contains("camera link `camera_optical_frame`"), "{d}");
    s.robot.as_mut().unwrap().camera_mount = Some(CameraMount {
        parent: "ee_link".into(),
        xyz: [0.02, 0.0, 0.0],
        rpy: [
            -std::f64::consts::FRAC_PI_2,
            0.0,
            -std::f64::consts::FRAC_PI_2,
        ],
    });
    let d = s.describe();
    assert!(
        d.contains("camera mounted on link `ee_link` at xyz [0.020, 0.000, 0.000] rpy [-1.571, 0.000, -1.571]"),
        "{d}"
    );
    assert!(!d.contains("camera link"), "{d}");
}
