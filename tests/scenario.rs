//! Scenario files: the shipped ones parse and validate, errors name file, key and value,
//! `--set` overrides work.

use homography_servo::scenario::{
    DesiredMotion, EstimatorForm, Gain, InitialDepth, PatternKind, Scenario, ScenarioError, SimMode,
};
use std::path::PathBuf;

mod common;
use common::{empty_dir, repo};

const SHIPPED: [&str; 10] = [
    "regulation.toml",
    "eye-to-hand.toml",
    "eye-to-hand-tracking.toml",
    "tracking.toml",
    "gradient-only.toml",
    "arm7.toml",
    "example.toml",
    "optical-axis-rotation.toml",
    "large-translation.toml",
    "imperfect-camera.toml",
];

/// A copy of the repository layout the scenarios expect: `scenarios/` beside `robots/`
/// holding tiny arm6/arm7 URDFs. Returns the scenarios directory.
fn fake_tree() -> PathBuf {
    let root = empty_dir("tree");
    std::fs::create_dir_all(root.join("robots")).unwrap();
    std::fs::create_dir_all(root.join("scenarios")).unwrap();
    // The real arms: `check` builds the scene (physics, IK), not just the file.
    for arm in ["arm6.urdf", "arm7.urdf"] {
        std::fs::copy(
            repo().join("robots").join(arm),
            root.join("robots").join(arm),
        )
        .unwrap();
    }
    root.join("scenarios")
}

fn shipped(name: &str) -> Scenario {
    Scenario::from_file(repo().join("scenarios").join(name))
        .unwrap_or_else(|e| panic!("{name}: {e}"))
}

#[test]
fn every_shipped_scenario_parses_and_validates() {
    let dir = fake_tree();
    for name in SHIPPED {
        let s = shipped(name);
        assert!(!s.description.is_empty(), "{name} has a description");
        // Validate against the fake tree (robots/*.urdf exist there).
        s.validate(&dir).unwrap_or_else(|e| panic!("{name}: {e}"));
        // Against an empty directory the URDF is missing, and the error says which.
        let empty = empty_dir("empty");
        let err = s.validate(&empty).unwrap_err();
        assert!(
            err.problems().iter().any(|p| p.key == "robot.urdf"),
            "{name}: {err}"
        );
        let text = err.to_string();
        assert!(
            text.contains(name) && text.contains("does not exist"),
            "{text}"
        );
        // The description is printable.
        assert!(s.describe().contains("desired"));
    }
    // When the real robots exist (another engineer writes them), validate against them too.
    let real = repo().join("robots");
    if real.join("arm6.urdf").is_file() && real.join("arm7.urdf").is_file() {
        for name in SHIPPED {
            let s = shipped(name);
            s.validate(&s.default_base_dir())
                .unwrap_or_else(|e| panic!("{name} against robots/: {e}"));
        }
    }
}

#[test]
fn shipped_scenarios_say_what_they_are_about() {
    let reg = shipped("regulation.toml");
    assert_eq!(reg.sim.mode, SimMode::Arm);
    assert_eq!(
        reg.robot.as_ref().unwrap().camera_link,
        "camera_optical_frame"
    );
    let motion = reg.desired_motion().unwrap();
    let DesiredMotion::Fixed(desired) = motion else {
        panic!("regulation has a fixed desired pose");
    };
    // 0.5 m from the target centre.
    let centre = reg.target_pose().translation.vector;
    assert!(((desired.translation.vector - centre).norm() - 0.5).abs() < 1e-12);
    // Start ~0.15 m and ~25° off.
    let start = reg.initial.camera_pose.unwrap().to_isometry();
    let dist = (start.translation.vector - desired.translation.vector).norm();
    let angle = (desired.rotation.inverse() * start.rotation)
        .angle()
        .to_degrees();
    assert!((dist - 0.15).abs() < 0.01, "{dist}");
    assert!((angle - 25.0).abs() < 1.0, "{angle}");
    assert_eq!(reg.estimator.initial_depth(), InitialDepth::Ratio(0.5));

    let grad = shipped("gradient-only.toml");
    assert_eq!(grad.estimator.gamma2, 0.0);

    let tr = shipped("tracking.toml");
    match tr.desired_motion().unwrap() {
        DesiredMotion::Circle {
            radius_m,
            frequency_hz,
            yaw_amplitude_rad,
            ..
        } => {
            assert_eq!(
                (radius_m, frequency_hz, yaw_amplitude_rad),
                (0.05, 0.1, 0.3)
            );
        }
        other => panic!("tracking.toml: {other:?}"),
    }
    assert!(shipped("arm7.toml")
        .robot
        .unwrap()
        .urdf
        .ends_with("arm7.urdf"));
    let ex = shipped("example.toml");
    assert_eq!(ex.target.pattern, PatternKind::FourDots);
    assert_eq!(ex.estimator.form, EstimatorForm::Integral);
    assert_eq!(ex.control.k_v, Gain::PerAxis([1.0; 3]));
}

#[test]
fn unknown_key_names_key_and_file() {
    let dir = empty_dir("unknown");
    let path = dir.join("typo.toml");
    std::fs::write(&path, "[camera]\nfx = 800.0\nrate_hx = 30.0\n").unwrap();
    let err = Scenario::from_file(&path).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("typo.toml"), "{text}");
    assert!(text.contains("rate_hx"), "{text}");
    assert!(text.contains("camera.rate_hx"), "{text}");
    match err {
        ScenarioError::Parse {
            line, key, message, ..
        } => {
            assert_eq!(line, Some(3));
            assert_eq!(key.as_deref(), Some("camera.rate_hx"));
            assert!(message.contains("unknown field"), "{message}");
        }
        other => panic!("expected a parse error, got {other:?}"),
    }
    // Unknown sections too.
    let err = Scenario::from_str("[camra]\nfx = 1.0\n", "inline.toml").unwrap_err();
    assert!(err.to_string().contains("camra") && err.to_string().contains("inline.toml"));
}

#[test]
fn bad_value_type_names_the_field_and_value() {
    let err = Scenario::from_str("[camera]\nrate_hz = \"fast\"\n", "bad.toml").unwrap_err();
    let text = err.to_string();
    assert!(text.contains("camera.rate_hz"), "{text}");
    assert!(text.contains("fast"), "{text}");
    assert!(text.contains("bad.toml:2:"), "{text}");

    let err = Scenario::from_str(
        "[initial]\ncamera_pose = { xyz = [0, 0, 0], rpy = \"up\" }\n",
        "bad.toml",
    )
    .unwrap_err();
    assert!(err.to_string().contains("initial.camera_pose.rpy"), "{err}");

    let err = Scenario::from_str("[sim]\nmode = \"flying\"\n", "bad.toml").unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("sim.mode") && text.contains("flying"),
        "{text}"
    );

    let err = Scenario::from_str("[control]\nk_v = [1.0, 2.0]\n", "bad.toml").unwrap_err();
    assert!(err.to_string().contains("control.k_v"), "{err}");

    // Not TOML at all.
    let err = Scenario::from_str("[camera\n", "broken.toml").unwrap_err();
    assert!(err.to_string().contains("broken.toml:1"), "{err}");

    // A file that does not exist.
    let err = Scenario::from_file("/definitely/not/here.toml").unwrap_err();
    assert!(matches!(err, ScenarioError::Read { .. }));
    assert!(err.to_string().contains("/definitely/not/here.toml"));
}

fn free_flying(extra: &str) -> String {
    format!(
        "[sim]\nmode = \"free-flying\"\n[initial]\ncamera_pose = {{ xyz = [0.37, 0.02, 0.42], rpy = [-1.608631, 0.087204, -1.611811] }}\n{extra}"
    )
}

#[test]
fn initial_needs_exactly_one_of_joints_and_camera_pose() {
    let dir = fake_tree();
    let both = "[robot]\nurdf = \"../robots/arm6.urdf\"\n[initial]\njoints = [0, 0, 0, 0, 0, 0]\ncamera_pose = { xyz = [0.37, 0.02, 0.42], rpy = [-1.608631, 0.087204, -1.611811] }\n";
    let s = Scenario::from_str(both, "both.toml").unwrap();
    let err = s.validate(&dir).unwrap_err();
    assert!(
        err.problems()
            .iter()
            .any(|p| p.key == "initial" && p.reason.contains("exactly one")),
        "{err}"
    );
    assert!(err.to_string().contains("both.toml"));

    let neither = "[robot]\nurdf = \"../robots/arm6.urdf\"\n";
    let err = Scenario::from_str(neither, "neither.toml")
        .unwrap()
        .validate(&dir)
        .unwrap_err();
    assert!(err.problems().iter().any(|p| p.key == "initial"), "{err}");

    // Joints alone are fine when they fit the arm...
    let joints =
        "[robot]\nurdf = \"../robots/arm6.urdf\"\n[initial]\njoints = [0, 0, 0, 0, 0, 0]\n";
    Scenario::from_str(joints, "j.toml")
        .unwrap()
        .validate(&dir)
        .unwrap();
    // ...and refused when they do not.
    let short = "[robot]\nurdf = \"../robots/arm6.urdf\"\n[initial]\njoints = [0, 0, 0]\n";
    let err = Scenario::from_str(short, "j.toml")
        .unwrap()
        .validate(&dir)
        .unwrap_err();
    let p = &err.problems()[0];
    assert_eq!(p.key, "initial.joints");
    assert!(p.reason.contains("6 movable joints"), "{p}");
    assert!(p.value.contains("[0.0, 0.0, 0.0]"), "{p}");
}

#[test]
fn validation_names_key_and_value_of_every_problem() {
    let dir = empty_dir("val");
    let text = free_flying("[camera]\nrate_hz = 30.0\npixel_noise_px = -1.0\nsamples = 3\n");
    let mut s = Scenario::from_str(&text, "v.toml").unwrap();
    s.sim.physics_rate_hz = 1000.0;
    s.estimator.gamma1 = 0.0;
    s.estimator.gamma2 = -1.0;
    s.estimator.stack_size = 0;
    s.sim.duration_s = 0.0;
    s.control.k_omega = Gain::PerAxis([1.0, -1.0, 1.0]);
    s.camera.width = 0;
    s.output.animation_every = 0;
    s.output.animation_max_kib = 10;
    let err = s.validate(&dir).unwrap_err();
    let keys: Vec<&str> = err.problems().iter().map(|p| p.key.as_str()).collect();
    for k in [
        "output.animation_every",
        "output.animation_max_kib",
        "camera.pixel_noise_px",
        "camera.samples",
        "camera.width",
        "sim.physics_rate_hz",
        "sim.duration_s",
        "estimator.gamma1",
        "estimator.gamma2",
        "estimator.stack_size",
        "control.k_omega",
    ] {
        assert!(keys.contains(&k), "{k} missing from {keys:?}");
    }
    let text = err.to_string();
    assert!(text.contains("1000"), "{text}");
    assert!(text.contains("integer multiple"), "{text}");

    // γ₂ = 0 (gradient only) is allowed, and a free-flying scenario needs no robot.
    let mut ok = Scenario::from_str(&free_flying(""), "ok.toml").unwrap();
    ok.estimator.gamma2 = 0.0;
    ok.validate(&dir).unwrap();
}

#[test]
fn validation_checks_choices_files_and_visibility() {
    let dir = empty_dir("vis");
    // Desired both ways at once.
    let s = Scenario::from_str(
        &free_flying("[desired]\nstandoff_m = 0.5\ncamera_pose = { xyz = [0.4, 0.0, 0.4] }\n"),
        "d.toml",
    )
    .unwrap();
    let err = s.validate(&dir).unwrap_err();
    assert!(err.problems().iter().any(|p| p.key == "desired"), "{err}");

    // Circle without radius; circle fields on a pose.
    let s = Scenario::from_str(
        &free_flying("[desired]\nkind = \"circle\"\nfrequency_hz = 0.1\n"),
        "c.toml",
    )
    .unwrap();
    let err = s.validate(&dir).unwrap_err();
    assert!(
        err.problems().iter().any(|p| p.key == "desired.radius_m"),
        "{err}"
    );
    let s = Scenario::from_str(&free_flying("[desired]\nradius_m = 0.05\n"), "c.toml").unwrap();
    let err = s.validate(&dir).unwrap_err();
    assert!(
        err.problems()
            .iter()
            .any(|p| p.key == "desired.radius_m" && p.reason.contains("circle")),
        "{err}"
    );

    // Waypoints out of order.
    let s = Scenario::from_str(
        &free_flying("[desired]\nkind = \"waypoints\"\nwaypoints = [{ t = 1.0, xyz = [0.4, 0, 0.4], rpy = [-1.5707963267948966, 0, -1.5707963267948966] }, { t = 0.5, xyz = [0.4, 0, 0.4], rpy = [-1.5707963267948966, 0, -1.5707963267948966] }]\n"),
        "w.toml",
    )
    .unwrap();
    let err = s.validate(&dir).unwrap_err();
    assert!(
        err.problems()
            .iter()
            .any(|p| p.key == "desired.waypoints[1].t"),
        "{err}"
    );

    // A texture that does not exist, and one that does.
    let s =
        Scenario::from_str(&free_flying("[target]\ntexture = \"wood.png\"\n"), "t.toml").unwrap();
    let err = s.validate(&dir).unwrap_err();
    assert!(
        err.problems().iter().any(|p| p.key == "target.texture"),
        "{err}"
    );
    std::fs::write(dir.join("wood.png"), b"a text file named .png").unwrap();
    let err = s.validate(&dir).unwrap_err();
    assert!(err.to_string().contains("does not decode"), "{err}");
    image::RgbaImage::from_pixel(2, 2, image::Rgba([200, 150, 100, 255]))
        .save(dir.join("wood.png"))
        .unwrap();
    s.validate(&dir).unwrap();

    // A desired camera looking away from the target.
    let s = Scenario::from_str(
        &free_flying("[desired]\ncamera_pose = { xyz = [0.4, 0.0, 0.4], rpy = [0.0, 0.0, 0.0] }\n"),
        "away.toml",
    )
    .unwrap();
    let err = s.validate(&dir).unwrap_err();
    assert!(err.problems().iter().any(|p| p.key == "desired"), "{err}");

    // The camera link must exist in the URDF.
    let tree = fake_tree();
    let s = Scenario::from_str(
        "[robot]\nurdf = \"../robots/arm6.urdf\"\ncamera_link = \"eye\"\n[initial]\njoints = [0, 0, 0, 0, 0, 0]\n",
        "link.toml",
    )
    .unwrap();
    let err = s.validate(&tree).unwrap_err();
    assert!(
        err.problems()
            .iter()
            .any(|p| p.key == "robot.camera_link" && p.reason.contains("eye")),
        "{err}"
    );

    // A URDF that is not XML.
    let bad = empty_dir("badurdf");
    std::fs::write(bad.join("arm.urdf"), "this is not xml").unwrap();
    let s = Scenario::from_str(
        "[robot]\nurdf = \"arm.urdf\"\n[initial]\njoints = []\n",
        "x.toml",
    )
    .unwrap();
    let err = s.validate(&bad).unwrap_err();
    assert!(
        err.problems().iter().any(|p| p.key == "robot.urdf"),
        "{err}"
    );
}

#[test]
fn overrides_edit_file_values_and_defaults() {
    let mut s = shipped("regulation.toml");
    s.apply_overrides(&[
        "estimator.gamma2=0",
        "camera.pixel_noise_px=0.5",
        "sim.mode=free-flying",
        "stop.depth_tol=0.01",
        "control.k_v=[1.0, 2.0, 3.0]",
        "description=\"overridden\"",
    ])
    .unwrap();
    assert_eq!(s.estimator.gamma2, 0.0);
    assert_eq!(s.camera.pixel_noise_px, 0.5);
    assert_eq!(s.sim.mode, SimMode::FreeFlying);
    assert_eq!(s.stop.depth_tol, Some(0.01));
    assert_eq!(s.control.k_v, Gain::PerAxis([1.0, 2.0, 3.0]));
    assert_eq!(s.description, "overridden");
    // Values written in the file are kept.
    assert_eq!(s.estimator.gamma1, 2e-6);
    assert!(s.origin().ends_with("regulation.toml"));
    // A later override sees the earlier ones.
    s.apply_overrides(&["estimator.gamma2=3"]).unwrap();
    assert_eq!(s.estimator.gamma2, 3.0);
    assert_eq!(s.camera.pixel_noise_px, 0.5);
}

#[test]
fn override_with_unknown_key_or_bad_value_errors() {
    let mut s = shipped("regulation.toml");
    let before = s.clone();
    let err = s.apply_overrides(&["camera.rate_hx=60"]).unwrap_err();
    let text = err.to_string();
    assert!(matches!(err, ScenarioError::Override { .. }));
    assert!(text.contains("camera.rate_hx"), "{text}");
    assert!(text.contains("unknown key"), "{text}");
    assert!(text.contains("regulation.toml"), "{text}");

    let err = s.apply_overrides(&["nosuchsection.x=1"]).unwrap_err();
    assert!(err.to_string().contains("nosuchsection.x"), "{err}");

    let err = s.apply_overrides(&["camera.rate_hz=fast"]).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("camera.rate_hz") && text.contains("fast"),
        "{text}"
    );

    // Nothing was changed by the failed overrides.
    assert_eq!(s, before);
}

#[test]
fn example_documents_every_field() {
    let text = std::fs::read_to_string(repo().join("scenarios/example.toml")).unwrap();
    let s = shipped("example.toml");
    let tree = toml::Value::try_from(&s).unwrap();
    fn keys(v: &toml::Value, out: &mut Vec<String>) {
        if let toml::Value::Table(t) = v {
            for (k, v) in t {
                out.push(k.clone());
                keys(v, out);
            }
        }
    }
    let mut all = Vec::new();
    keys(&tree, &mut all);
    // Optional fields that are unset in the example serialise to nothing: list them.
    all.extend(
        [
            "texture",
            "joints",
            "ik_seed",
            "camera_pose",
            "standoff_m",
            "radius_m",
            "frequency_hz",
            "yaw_amplitude_rad",
            "waypoints",
            "prior_normal",
            "z_hat0",
            "z_hat0_ratio",
            "depth_tol",
            "camera_mount_error",
            "outside_view",
            "pose",
            "mount",
            "target_pose",
            "camera_pose_error",
        ]
        .map(String::from),
    );
    for k in all {
        let written = text.lines().any(|l| {
            let l = l.trim_start_matches(|c: char| c == '#' || c.is_whitespace());
            l.starts_with(&format!("{k} ="))
                || l.starts_with(&format!("[{k}]"))
                || (l.starts_with('[') && l.ends_with(&format!(".{k}]")))
                || l.starts_with(&format!("[[desired.{k}]]"))
                || l.contains(&format!(" {k} = "))
        });
        assert!(written, "example.toml does not show `{k}`");
    }
}

#[test]
fn cli_check_accepts_valid_and_rejects_invalid_scenarios() {
    let dir = fake_tree();
    let src = std::fs::read_to_string(repo().join("scenarios/regulation.toml")).unwrap();
    let path = dir.join("regulation.toml");
    std::fs::write(&path, src).unwrap();
    let path = path.to_str().unwrap();
    let check = |set: &str| common::cli(&["check", path, "--set", set]);
    let stdout = common::succeeded(&check("camera.pixel_noise_px=0.5"));
    assert!(
        stdout.contains("noise 0.5 px") && stdout.contains("is valid"),
        "{stdout}"
    );

    let stderr = common::failed(&check("camera.rate_hx=60"));
    assert!(
        stderr.contains("camera.rate_hx") && stderr.contains("regulation.toml"),
        "{stderr}"
    );

    let stderr = common::failed(&check("sim.physics_rate_hz=1000"));
    assert!(stderr.contains("sim.physics_rate_hz"), "{stderr}");
}

/// `min_points` and `min_area_fraction` are `[features]`'s, for every front end: written
/// under `[features.points]` they are refused naming the key, not silently overwritten.
#[test]
fn inlier_bounds_are_one_key_each() {
    let text = "[features]\nmin_points = 20\n[features.points]\nmin_points = 5\n";
    let e = Scenario::from_str(text, "twice.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("features.points") && e.contains("min_points"),
        "{e}"
    );
    let text = "[features.points]\nmin_area_fraction = 0.2\n";
    let e = Scenario::from_str(text, "twice.toml")
        .unwrap_err()
        .to_string();
    assert!(e.contains("min_area_fraction"), "{e}");
    let s = Scenario::from_str("[features]\nmin_points = 20\n", "once.toml").unwrap();
    assert_eq!(s.features.points_config().min_points, 20);
}

/// Sizes that would eat the machine or never finish a set-up are refused naming the key
/// and the bound: a huge projected grid, millions of tracker iterations or points.
#[test]
fn unbounded_front_end_sizes_are_refused_naming_the_bound() {
    let base = repo().join("scenarios");
    for (set, key, bound) in [
        ("features.grid=[100000, 100000]", "features.grid", "65536"),
        ("features.grid=[2000, 2000]", "features.grid", "65536"),
        (
            "features.points.iterations=1000000000",
            "features.points.iterations",
            "1000",
        ),
        (
            "features.points.max_points=10000000",
            "features.points.max_points",
            "20000",
        ),
        (
            "features.direct.max_iterations=1000000",
            "features.direct.max_iterations",
            "1000",
        ),
    ] {
        let mut s = shipped("picture.toml");
        s.apply_overrides(&[set]).unwrap();
        let e = s.validate(&base).unwrap_err().to_string();
        assert!(e.contains(key) && e.contains(bound), "{set}: {e}");
    }
}

/// Finite is not sensible: a kilometre-wide target, a pose 1e30 m away, a calibration
/// error of a metre and 172°, a circle the camera sees twice a turn are each refused
/// naming the key and the bound.
#[test]
fn finite_but_senseless_values_are_refused_naming_the_key() {
    let base = repo().join("scenarios");
    let cases: [(&str, &[&str], &str, &str); 6] = [
        ("regulation.toml", &["target.size_m=1e9"], "target.size_m", "at most 10 m"),
        (
            "eye-to-hand.toml",
            &["camera.pose={ xyz = [1e30, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] }"],
            "camera.pose",
            "1000 m",
        ),
        (
            "eye-to-hand.toml",
            &["target.mount={ parent = \"ee_link\", xyz = [1e30, 0.0, 0.0], rpy = [0.0, 0.0, 0.0] }"],
            "target.mount",
            "1000 m",
        ),
        (
            "eye-to-hand.toml",
            &["calibration.camera_pose_error={ xyz = [1.0, 0.0, 0.0], rpy = [3.0, 0.0, 0.0] }"],
            "calibration.camera_pose_error",
            "beyond 0.5 m or 45°",
        ),
        (
            "regulation.toml",
            &["calibration.camera_mount_error={ xyz = [0.0, 0.0, 0.0], rpy = [0.0, 1.5, 0.0] }"],
            "calibration.camera_mount_error",
            "85.9°",
        ),
        (
            "tracking.toml",
            &["desired.frequency_hz=1e6"],
            "desired.frequency_hz",
            "at most 3 Hz",
        ),
    ];
    for (name, set, key, words) in cases {
        let mut s = shipped(name);
        s.apply_overrides(set).unwrap();
        let e = s.validate(&base).unwrap_err().to_string();
        assert!(e.contains(key) && e.contains(words), "{set:?}: {e}");
    }
}
