//! Integration tests of the URDF arm: kinematics vs finite differences, physics vs
//! kinematics, realised twists under gravity, limits, bad URDFs, IK.

use homography_servo::geometry::Twist;
use homography_servo::na::{Isometry3, Vector3};
use homography_servo::robot::{Arm, MappingConfig, PhysicsConfig, RobotError, TwistMapper};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::path::{Path, PathBuf};

fn robots_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("robots")
}

fn arm6() -> Arm {
    Arm::load(
        &robots_dir().join("arm6.urdf"),
        "camera_optical_frame",
        &PhysicsConfig::default(),
    )
    .unwrap()
}

fn arm7() -> Arm {
    Arm::load(
        &robots_dir().join("arm7.urdf"),
        "camera_optical_frame",
        &PhysicsConfig::default(),
    )
    .unwrap()
}

/// A typical working configuration (camera looking down-ish, away from singularities).
fn home(arm: &Arm) -> Vec<f64> {
    match arm.dof() {
        6 => vec![0.3, -1.2, 1.4, -1.6, -1.57, 0.2],
        7 => vec![0.1, -0.4, 0.1, -2.2, 0.1, 1.9, 0.6],
        n => vec![0.0; n],
    }
}

fn random_q(arm: &Arm, rng: &mut ChaCha8Rng) -> Vec<f64> {
    arm.joint_limits()
        .iter()
        .map(|l| {
            let (lo, hi) = if l.is_bounded() {
                (l.lower, l.upper)
            } else {
                (-3.0, 3.0)
            };
            let m = 0.05 * (hi - lo);
            rng.gen_range(lo + m..hi - m)
        })
        .collect()
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    let dp = (a.translation.vector - b.translation.vector).norm();
    let dr = (a.rotation.inverse() * b.rotation).angle();
    (dp, dr)
}

#[test]
fn arms_load_with_expected_dofs_and_limits() {
    let a6 = arm6();
    assert_eq!(a6.dof(), 6);
    assert_eq!(a6.joint_names()[0], "shoulder_pan_joint");
    let a7 = arm7();
    assert_eq!(a7.dof(), 7, "fingers are off the camera path");
    assert_eq!(a7.joint_names()[6], "panda_joint7");
    let l4 = a7.joint_limits()[3];
    assert!((l4.lower + 3.0718).abs() < 1e-9 && (l4.upper + 0.0698).abs() < 1e-9);
    assert!(a7
        .joint_limits()
        .iter()
        .all(|l| l.velocity > 0.0 && l.effort > 0.0));
    // Initial configuration: 0 clamped into limits.
    let (q, qd) = a7.joint_state();
    assert!((q[3] + 0.0698).abs() < 1e-12 && qd.iter().all(|v| *v == 0.0));
    assert!(!a6.visuals().is_empty() && !a7.visuals().is_empty());
}

fn check_jacobian_fd(arm: &Arm, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let h = 1e-6;
    for _ in 0..20 {
        let q = random_q(arm, &mut rng);
        let j = arm.camera_jacobian(&q);
        assert_eq!((j.nrows(), j.ncols()), (6, arm.dof()));
        for c in 0..arm.dof() {
            let mut qp = q.clone();
            let mut qm = q.clone();
            qp[c] += h;
            qm[c] -= h;
            let tp = arm.camera_pose_fk(&qp);
            let tm = arm.camera_pose_fk(&qm);
            let v = (tp.translation.vector - tm.translation.vector) / (2.0 * h);
            let w = (tp.rotation * tm.rotation.inverse()).scaled_axis() / (2.0 * h);
            for r in 0..3 {
                assert!(
                    (j[(r, c)] - v[r]).abs() < 1e-8,
                    "lin r{r} c{c}: {} vs {}",
                    j[(r, c)],
                    v[r]
                );
                assert!(
                    (j[(r + 3, c)] - w[r]).abs() < 1e-8,
                    "ang r{r} c{c}: {} vs {}",
                    j[(r + 3, c)],
                    w[r]
                );
            }
        }
    }
}

#[test]
fn camera_jacobian_matches_finite_differences_arm6() {
    check_jacobian_fd(&arm6(), 11);
}

#[test]
fn camera_jacobian_matches_finite_differences_arm7() {
    check_jacobian_fd(&arm7(), 12);
}

fn check_physics_matches_fk(arm: &mut Arm, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for k in 0..6 {
        let q = if k == 0 {
            arm.joint_state().0
        } else {
            random_q(arm, &mut rng)
        };
        arm.set_configuration(&q).unwrap();
        let phys = arm.link_poses();
        let fk = arm.link_poses_fk(&q);
        assert_eq!(phys.len(), fk.len());
        for ((n1, p1), (n2, p2)) in phys.iter().zip(fk.iter()) {
            assert_eq!(n1, n2);
            let (dp, dr) = pose_error(p1, p2);
            assert!(dp < 1e-6 && dr < 1e-6, "link {n1}: {dp} m, {dr} rad");
        }
        let s = arm.state();
        let (dp, dr) = pose_error(&s.camera_pose, &arm.camera_pose_fk(&q));
        assert!(dp < 1e-6 && dr < 1e-6, "camera: {dp} m {dr} rad");
        assert!(s.qdot.iter().all(|v| *v == 0.0));
        for (a, b) in s.q.iter().zip(&q) {
            assert!((a - b).abs() < 1e-12);
        }
    }
}

#[test]
fn physics_link_poses_equal_forward_kinematics() {
    check_physics_matches_fk(&mut arm6(), 21);
    check_physics_matches_fk(&mut arm7(), 22);
    // With a non-trivial base pose too.
    let cfg = PhysicsConfig {
        base_pose: Isometry3::new(Vector3::new(0.3, -0.2, 0.5), Vector3::new(0.1, 0.2, 0.7)),
        ..Default::default()
    };
    let mut a = Arm::load(
        &robots_dir().join("arm7.urdf"),
        "camera_optical_frame",
        &cfg,
    )
    .unwrap();
    check_physics_matches_fk(&mut a, 23);
}

/// Drive a constant camera twist through the mapper for 50 ms under gravity.
fn realised_twist_error(arm: &mut Arm, twist: Twist) -> f64 {
    let mapper = TwistMapper::default();
    let q0 = home(arm);
    arm.set_configuration(&q0).unwrap();
    let mut worst_late: f64 = 0.0;
    for k in 0..50 {
        let s = arm.state();
        let cmd = mapper
            .try_map(arm, &s.q, &twist)
            .expect("valid state and twist");
        assert!(!cmd.saturated, "step {k}: {cmd:?}");
        arm.step(&cmd.qdot).unwrap();
        let s = arm.state();
        let e = ((s.realised_twist.v - twist.v).norm_squared()
            + (s.realised_twist.w - twist.w).norm_squared())
        .sqrt()
            / (twist.v.norm_squared() + twist.w.norm_squared()).sqrt();
        if k >= 45 {
            worst_late = worst_late.max(e);
        }
    }
    worst_late
}

#[test]
fn constant_camera_twist_is_realised_under_gravity() {
    let twist = Twist::new(
        Vector3::new(0.05, -0.03, 0.04),
        Vector3::new(0.1, -0.2, 0.15),
    );
    for mut arm in [arm6(), arm7()] {
        let e = realised_twist_error(&mut arm, twist);
        println!(
            "{}: realised twist error after 50 ms: {:.4} %",
            arm.source(),
            100.0 * e
        );
        assert!(e < 0.02, "{}: {e}", arm.source());
    }
}

/// The camera twist (camera frame) produced by moving joint `i` alone at `rate`.
fn twist_of_joint(arm: &Arm, q: &[f64], i: usize, rate: f64) -> Twist {
    let j = arm.camera_jacobian(q);
    let r = arm.camera_pose_fk(q).rotation.inverse();
    let v = Vector3::new(j[(0, i)], j[(1, i)], j[(2, i)]) * rate;
    let w = Vector3::new(j[(3, i)], j[(4, i)], j[(5, i)]) * rate;
    Twist::new(r * v, r * w)
}

/// Run the mapper + physics for `steps` with a constant twist; returns (worst limit
/// violation, saw saturation, saw a position-limited joint).
fn drive(arm: &mut Arm, mapper: &TwistMapper, twist: &Twist, steps: usize) -> (f64, bool, bool) {
    let (mut worst, mut sat, mut pos): (f64, bool, bool) = (0.0, false, false);
    for _ in 0..steps {
        let s = arm.state();
        let cmd = mapper
            .try_map(arm, &s.q, twist)
            .expect("valid state and twist");
        assert!(cmd.qdot.iter().all(|v| v.is_finite()));
        assert!(cmd.velocity_scale <= 1.0 && cmd.achieved_twist.is_finite());
        sat |= cmd.saturated;
        pos |= !cmd.position_limited.is_empty();
        for (v, l) in cmd.qdot.iter().zip(arm.joint_limits()) {
            assert!(v.abs() <= l.velocity * (1.0 + 1e-9));
        }
        arm.step(&cmd.qdot).unwrap();
        let s = arm.state();
        assert!(s.q.iter().chain(&s.qdot).all(|v| v.is_finite()));
        for (q, l) in s.q.iter().zip(arm.joint_limits()) {
            worst = worst.max(l.lower - q).max(q - l.upper);
        }
    }
    (worst, sat, pos)
}

#[test]
fn joints_driven_into_limits_stay_within_and_report_saturation() {
    let mapper = TwistMapper::new(MappingConfig::default()).unwrap();
    for mut arm in [arm6(), arm7()] {
        let mut worst_all: f64 = 0.0;
        for i in 0..arm.dof() {
            let l = arm.joint_limits()[i];
            for dir in [1.0, -1.0] {
                // Start 0.15 rad from the limit, command the twist of that joint moving
                // towards it at full speed: the mapper must stop it at the limit.
                let mut q = home(&arm);
                q[i] = if dir > 0.0 {
                    l.upper - 0.15
                } else {
                    l.lower + 0.15
                };
                arm.set_configuration(&q).unwrap();
                let twist = twist_of_joint(&arm, &q, i, dir * l.velocity);
                let (worst, sat, pos) = drive(&mut arm, &mapper, &twist, 400);
                worst_all = worst_all.max(worst);
                assert!(
                    sat && pos,
                    "{} joint {i} dir {dir}: saturation not reported",
                    arm.source()
                );
            }
        }
        // And a large arbitrary twist held for 3 s.
        arm.set_configuration(&home(&arm)).unwrap();
        let big = Twist::new(Vector3::new(0.0, 0.0, 2.0), Vector3::new(3.0, 0.0, 0.0));
        let (worst, sat, _) = drive(&mut arm, &mapper, &big, 3000);
        worst_all = worst_all.max(worst);
        assert!(sat);
        println!(
            "{}: worst limit violation {worst_all:.2e} rad",
            arm.source()
        );
        assert!(
            worst_all < 1e-4,
            "{}: limit exceeded by {worst_all}",
            arm.source()
        );
    }
}

#[test]
fn weak_motors_degrade_but_never_explode() {
    for mut arm in [arm6(), arm7()] {
        let q0 = home(&arm);
        arm.set_configuration(&q0).unwrap();
        arm.scale_effort_limits(0.1).unwrap(); // too weak to hold the arm up against gravity
        let mapper = TwistMapper::default();
        let twist = Twist::new(Vector3::new(0.05, 0.0, 0.05), Vector3::zeros());
        let mut max_qd: f64 = 0.0;
        let mut max_err: f64 = 0.0;
        let mut worst: f64 = 0.0;
        for _ in 0..1500 {
            let s = arm.state();
            let cmd = mapper
                .try_map(&arm, &s.q, &twist)
                .expect("valid state and twist");
            arm.step(&cmd.qdot).unwrap();
            let s = arm.state();
            assert!(s.q.iter().chain(&s.qdot).all(|v| v.is_finite()));
            assert!(s.realised_twist.is_finite());
            max_qd = max_qd.max(s.qdot.iter().fold(0.0, |a, b| a.max(b.abs())));
            let e = (s.realised_twist.v - twist.v).norm();
            max_err = max_err.max(e);
            for (q, l) in s.q.iter().zip(arm.joint_limits()) {
                worst = worst.max(l.lower - q).max(q - l.upper);
            }
        }
        // Falling into the hard stops: a small overshoot is allowed, no blow-up.
        assert!(worst < 0.05, "{}: limit overshoot {worst}", arm.source());
        println!(
            "{}: weak motors: max |qdot| {max_qd:.3} rad/s, max twist error {max_err:.3} m/s, limit overshoot {worst:.2e}",
            arm.source()
        );
        // Degrades: the twist is visibly not tracked; never explodes: bounded velocities.
        assert!(
            max_err > 0.01,
            "{}: weak motors should not track perfectly",
            arm.source()
        );
        assert!(max_qd < 30.0, "{}: qdot {max_qd}", arm.source());
    }
}

#[test]
fn ik_converges_on_both_arms() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for arm in [arm6(), arm7()] {
        let q_home = home(&arm);
        for _ in 0..5 {
            // A target reachable by a nearby configuration; seed from home.
            let q_true: Vec<f64> = q_home
                .iter()
                .zip(arm.joint_limits())
                .map(|(q, l)| l.clamp(q + rng.gen_range(-0.3..0.3)))
                .collect();
            let target = arm.camera_pose_fk(&q_true);
            let q = arm.solve_ik(&target, &q_home).unwrap();
            let (dp, dr) = pose_error(&arm.camera_pose_fk(&q), &target);
            assert!(dp < 1e-6 && dr < 1e-6, "{dp} {dr}");
            for (qi, l) in q.iter().zip(arm.joint_limits()) {
                assert!(*qi >= l.lower && *qi <= l.upper);
            }
        }
        // Unreachable target: a clear error, not a bogus answer.
        let far = Isometry3::translation(5.0, 0.0, 0.0);
        assert!(matches!(
            arm.solve_ik(&far, &q_home),
            Err(RobotError::IkNoConvergence { .. })
        ));
    }
}

// ---------------------------------------------------------------- bad URDFs

const GOOD: &str = r#"<robot name="t">
  <link name="base"><inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l1"><inertial><mass value="MASS"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    VISUAL</link>
  <link name="cam"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1" effort="10"/></joint>
  <joint name="jc" type="fixed"><parent link="PARENT"/><child link="cam"/><origin xyz="0 0 0.1"/></joint>
  EXTRA
</robot>"#;

fn variant(mass: &str, parent: &str, visual: &str, extra: &str) -> String {
    GOOD.replace("MASS", mass)
        .replace("PARENT", parent)
        .replace("VISUAL", visual)
        .replace("EXTRA", extra)
}

fn load_str(xml: &str, cam: &str) -> Result<Arm, RobotError> {
    Arm::from_urdf_str(
        xml,
        Path::new(env!("CARGO_MANIFEST_DIR")),
        cam,
        &PhysicsConfig::default(),
    )
}

#[test]
fn good_minimal_urdf_loads() {
    let arm = load_str(&variant("1", "l1", "", ""), "cam").unwrap();
    assert_eq!(arm.dof(), 1);
}

#[test]
fn bad_urdfs_give_clear_errors() {
    let msg = |r: Result<Arm, RobotError>| r.map(|_| ()).unwrap_err().to_string();
    // Malformed XML.
    let m = msg(load_str("<robot name=\"x\"><link name=\"a\"></robot>", "a"));
    assert!(m.contains("cannot parse URDF"), "{m}");
    // Missing camera link.
    let m = msg(load_str(
        &variant("1", "l1", "", ""),
        "camera_optical_frame",
    ));
    assert!(
        m.contains("camera link 'camera_optical_frame' not found") && m.contains("cam"),
        "{m}"
    );
    // Joint referencing an unknown link.
    let m = msg(load_str(&variant("1", "ghost", "", ""), "cam"));
    assert!(
        m.contains("joint 'jc'") && m.contains("parent link 'ghost' is not defined"),
        "{m}"
    );
    // Closed loop: a link with two parents.
    let extra =
        r#"<joint name="jloop" type="fixed"><parent link="base"/><child link="cam"/></joint>"#;
    let m = msg(load_str(&variant("1", "l1", "", extra), "cam"));
    assert!(
        m.contains("link 'cam'") && m.contains("two parent joints") && m.contains("jloop"),
        "{m}"
    );
    // Missing visual mesh file: the link's collision geometry stands in (none here: the
    // link is drawn without it); when that cannot be loaded either, the error names both.
    let vis = r#"<visual><geometry><mesh filename="package://nopkg/meshes/missing.stl"/></geometry></visual>"#;
    let arm = load_str(&variant("1", "l1", vis, ""), "cam").unwrap();
    assert!(arm.visuals().iter().all(|v| v.link != "l1"));
    let vis_col =
        format!("{vis}<collision><geometry><mesh filename=\"gone.stl\"/></geometry></collision>");
    let m = msg(load_str(&variant("1", "l1", &vis_col, ""), "cam"));
    assert!(
        m.contains("link 'l1' collision (visual fallback) #0")
            && m.contains("gone.stl")
            && m.contains("not found"),
        "{m}"
    );
    // Zero mass on a moving link.
    let m = msg(load_str(&variant("0", "l1", "", ""), "cam"));
    assert!(
        m.contains("link 'l1'") && m.contains("zero mass") && m.contains("j1"),
        "{m}"
    );
    // Negative mass.
    let m = msg(load_str(&variant("-2", "l1", "", ""), "cam"));
    assert!(m.contains("link 'l1'") && m.contains("negative"), "{m}");
    // Missing file.
    let m = msg(Arm::load(
        Path::new("/nonexistent/robot.urdf"),
        "cam",
        &PhysicsConfig::default(),
    ));
    assert!(m.contains("/nonexistent/robot.urdf"), "{m}");
    // A movable joint without velocity/effort limits.
    let bad_lim = variant("1", "l1", "", "")
        .replace(r#"velocity="1" effort="10""#, r#"velocity="0" effort="10""#);
    let m = msg(load_str(&bad_lim, "cam"));
    assert!(m.contains("joint 'j1'") && m.contains("velocity"), "{m}");
}

// ------------------------------------------------- real-world URDF features

fn write_mesh_package(root: &Path) {
    let meshes = root.join("test_pkg").join("meshes");
    std::fs::create_dir_all(&meshes).unwrap();
    // A tetrahedron as binary STL (via stl_io) and as OBJ.
    let p = [
        [0.0f32, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
    ];
    let faces = [[0usize, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
    let tris: Vec<stl_io::Triangle> = faces
        .iter()
        .map(|f| stl_io::Triangle {
            normal: stl_io::Normal::new([0.0, 0.0, 0.0]),
            vertices: [
                stl_io::Vertex::new(p[f[0]]),
                stl_io::Vertex::new(p[f[1]]),
                stl_io::Vertex::new(p[f[2]]),
            ],
        })
        .collect();
    let mut file = std::fs::File::create(meshes.join("tet.stl")).unwrap();
    stl_io::write_stl(&mut file, tris.iter()).unwrap();
    let mut obj = String::new();
    for v in p {
        obj += &format!("v {} {} {}\n", v[0], v[1], v[2]);
    }
    for f in faces {
        obj += &format!("f {} {} {}\n", f[0] + 1, f[1] + 1, f[2] + 1);
    }
    std::fs::write(meshes.join("tet.obj"), obj).unwrap();
}

#[test]
fn mesh_urdf_with_package_paths_continuous_and_prismatic_joints() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data");
    let urdf = data.join("mesh_arm.urdf");
    let tmp = std::env::temp_dir().join(format!("hs_robot_pkg_{}", std::process::id()));
    write_mesh_package(&tmp);
    let cfg = PhysicsConfig {
        package_roots: vec![tmp.clone()],
        colliders: true,
        ..Default::default()
    };
    let mut arm = Arm::load(&urdf, "tool", &cfg).unwrap();
    assert_eq!(arm.dof(), 3);
    let lim = arm.joint_limits();
    assert!(
        lim[0].lower.is_infinite() && lim[0].upper.is_infinite(),
        "continuous"
    );
    assert!((lim[1].upper - 0.3).abs() < 1e-12, "prismatic");
    let vis = arm.visuals();
    let stl = vis.iter().find(|v| v.link == "link_a").unwrap();
    assert_eq!(stl.mesh.indices.len(), 12);
    assert_eq!(stl.scale, [0.1, 0.1, 0.1]);
    let obj = vis.iter().find(|v| v.link == "link_b").unwrap();
    assert_eq!(obj.mesh.indices.len(), 12);
    assert_eq!(obj.scale, [0.05, 0.05, 0.2]);
    // Relative mesh path (tests/data/tet_rel.obj is committed).
    assert!(vis.iter().any(|v| v.link == "tool_body"));
    // Kinematics and physics agree; the arm moves under commands.
    let q = vec![4.0, 0.1, -0.5];
    arm.set_configuration(&q).unwrap();
    for ((n, a), (_, b)) in arm.link_poses().iter().zip(arm.link_poses_fk(&q).iter()) {
        let (dp, dr) = pose_error(a, b);
        assert!(dp < 1e-6 && dr < 1e-6, "{n}");
    }
    check_jacobian_fd(&arm, 31);
    for _ in 0..100 {
        arm.step(&[0.5, 0.05, -0.2]).unwrap();
    }
    let s = arm.state();
    assert!(
        (s.qdot[0] - 0.5).abs() < 1e-3 && (s.qdot[1] - 0.05).abs() < 1e-3,
        "{:?}",
        s.qdot
    );
    assert!(s.q[0] > 4.0 + 0.04);
}

#[test]
fn floating_base_falls_under_gravity() {
    let cfg = PhysicsConfig {
        floating_base: true,
        ..Default::default()
    };
    let mut arm = Arm::load(
        &robots_dir().join("arm6.urdf"),
        "camera_optical_frame",
        &cfg,
    )
    .unwrap();
    let z0 = arm.state().camera_pose.translation.z;
    let n = arm.dof();
    for _ in 0..100 {
        arm.step(&vec![0.0; n]).unwrap();
    }
    let s = arm.state();
    let z1 = s.camera_pose.translation.z;
    // Free fall for 0.1 s: about ½ g t² = 4.9 cm.
    assert!((z0 - z1 - 0.049).abs() < 0.005, "fell {}", z0 - z1);
    // Kinematics follows the floating base.
    let (dp, _) = pose_error(&s.camera_pose, &arm.camera_pose_fk(&s.q));
    assert!(dp < 1e-6, "{dp}");
}
