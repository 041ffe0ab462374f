//! What the integration tests share: the environment a renderer needs, the renderer, the
//! shipped scenarios, fresh folders, the command line (spawning and interrupting it), and
//! random views of the target with the pinhole quantities they are checked against.
//!
//! Each test binary includes this module with `mod common;` and uses part of it.
#![allow(dead_code)]

use std::f64::consts::PI;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::{Duration, Instant};

use homography_servo::camera::Intrinsics;
use homography_servo::na::{Isometry3, Matrix3, Point3, Translation3, UnitQuaternion, Vector3};
use homography_servo::pattern::{PatternKind, Target};
use homography_servo::render::{look_at, RenderConfig, Renderer};
use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{run_scenario, FeatureMode, RunOptions, RunOutput};
use rand::Rng;

/// The command-line binary.
pub const EXE: &str = env!("CARGO_BIN_EXE_homography-servo");

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A shipped scenario file, `scenarios/<name>`.
pub fn scenario_path(name: &str) -> PathBuf {
    repo().join("scenarios").join(name)
}

/// The default scenario file, `scenarios/regulation.toml`.
pub fn regulation_path() -> PathBuf {
    scenario_path("regulation.toml")
}

/// A shipped scenario with `set` (`key=value`) overrides applied.
pub fn scenario(name: &str, set: &[&str]) -> Scenario {
    let path = scenario_path(name);
    let mut s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    s.apply_overrides(set).unwrap();
    s
}

/// Run a scenario through the library with the given feature source (the environment set
/// up for the renderer first).
pub fn run_with(s: &Scenario, features: FeatureMode) -> RunOutput {
    setup_env();
    run_scenario(
        s,
        &s.default_base_dir(),
        &RunOptions {
            features,
            ..Default::default()
        },
    )
    .unwrap()
}

/// Give the process an `XDG_RUNTIME_DIR` (a private folder under the temp dir) when it has
/// none: the Vulkan loader warns without one. Done once per process.
pub fn setup_env() {
    static XDG: std::sync::Once = std::sync::Once::new();
    XDG.call_once(|| {
        if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
            use std::os::unix::fs::PermissionsExt;
            let d = std::env::temp_dir().join(format!("hs-xdg-{}", std::process::id()));
            if std::fs::create_dir_all(&d).is_ok()
                && std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700)).is_ok()
            {
                std::env::set_var("XDG_RUNTIME_DIR", &d);
            }
        }
    });
}

/// A renderer on whatever adapter wgpu finds (llvmpipe / lavapipe without a GPU).
pub fn renderer(config: &RenderConfig) -> Renderer {
    setup_env();
    let r = Renderer::new(config).expect(
        "a wgpu adapter (install mesa-vulkan-drivers or libegl-mesa0 on a GPU-less machine)",
    );
    eprintln!("adapter: {}", r.adapter_info());
    r
}

/// A renderer of the default configuration at `width` × `height`.
pub fn renderer_sized(width: u32, height: u32) -> Renderer {
    renderer(&RenderConfig {
        width,
        height,
        ..RenderConfig::default()
    })
}

/// A path under the temp dir that does not exist yet, unique to this process and call.
pub fn fresh_dir(tag: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "hs-{tag}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// A fresh empty folder under the temp dir.
pub fn empty_dir(tag: &str) -> PathBuf {
    let d = fresh_dir(tag);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// An error and its causes, outermost first, joined by ": " as the CLI prints them.
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        text.push_str(": ");
        text.push_str(&c.to_string());
        cause = c.source();
    }
    text
}

/// Write `dir/name`, a sweep file on the default scenario with `body` after its
/// `scenario` line.
pub fn write_sweep_file(dir: &Path, name: &str, body: &str) -> PathBuf {
    let p = dir.join(name);
    let text = format!(
        "scenario = {:?}\n{body}",
        regulation_path().display().to_string()
    );
    std::fs::write(&p, text).unwrap();
    p
}

/// `sweep FILE --out OUT --projected EXTRA…` with the binary, waited for.
pub fn sweep_projected(file: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--projected",
    ];
    args.extend_from_slice(extra);
    cli(&args)
}

/// Run the binary with `args` and wait for it.
pub fn cli(args: &[&str]) -> Output {
    Command::new(EXE)
        .args(args)
        .output()
        .expect("the binary runs")
}

/// A command's stdout as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A command's stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Assert that a command succeeded (showing both streams when not); its stdout.
pub fn succeeded(o: &Output) -> String {
    let out = stdout(o);
    assert!(o.status.success(), "{out}\n{}", stderr(o));
    out
}

/// Assert that a command failed (showing its stdout when not); its stderr.
pub fn failed(o: &Output) -> String {
    assert!(!o.status.success(), "succeeded: {}", stdout(o));
    stderr(o)
}

/// Start a `--projected` run of the default scenario long enough to be interrupted
/// (3000 s simulated) into `out`, its output captured.
pub fn spawn_long_run(out: &Path) -> Child {
    Command::new(EXE)
        .arg("run")
        .arg(regulation_path())
        .args(["--projected", "--set", "sim.duration_s=3000", "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts")
}

/// Wait (up to 10 s) until the run into `out` streams its telemetry (into the folder's
/// staging folder), that is until it is under way.
pub fn wait_until_running(out: &Path) {
    let partial = out
        .join(".homography-servo-staging")
        .join(".telemetry.partial.csv");
    let t0 = Instant::now();
    while !partial.is_file() && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(25));
    }
}

/// Send `signal` (`INT`, `TERM`) to a child process; whether `kill` succeeded.
pub fn send_signal(child: &Child, signal: &str) -> bool {
    Command::new("kill")
        .args([format!("-{signal}"), child.id().to_string()])
        .status()
        .is_ok_and(|s| s.success())
}

/// A world pose for the target that is not the identity, lying on the ground (z = 0).
pub fn target_on_ground(pattern: PatternKind) -> Target {
    Target::new(
        Isometry3::from_parts(
            Translation3::new(0.4, 0.1, 0.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.3),
        ),
        pattern,
    )
}

/// Plane (target frame x, y) → pixel homography of the target seen from `t_wc`:
/// `A [r₁ r₂ t]` of the target pose in the camera frame.
pub fn plane_homography(intr: &Intrinsics, t_wc: &Isometry3<f64>, target: &Target) -> Matrix3<f64> {
    let t_ct = t_wc.inverse() * target.pose;
    let r = t_ct.rotation.to_rotation_matrix();
    let m = Matrix3::from_columns(&[
        r.matrix().column(0).into_owned(),
        r.matrix().column(1).into_owned(),
        t_ct.translation.vector,
    ]);
    intr.matrix() * m
}

/// Every dot (centre ± radius) inside the pinhole image with `margin` px to spare (barrel
/// distortion only pulls points towards the centre, so distorted dots are inside too).
pub fn all_dots_inside(
    intr: &Intrinsics,
    t_wc: &Isometry3<f64>,
    target: &Target,
    margin: f64,
) -> bool {
    target.dots().iter().all(|d| {
        (0..16).all(|k| {
            let a = 2.0 * PI * k as f64 / 16.0;
            let p = target.pose.transform_point(&Point3::new(
                d.center_target.x + d.radius * a.cos(),
                d.center_target.y + d.radius * a.sin(),
                0.0,
            ));
            intr.project_world(t_wc, &p)
                .is_some_and(|q| intr.contains(&q, margin))
        })
    })
}

/// Random camera looking at the target with every dot 4 px inside the image: distance
/// 0.3–0.7 m, tilt ≤ 40°, any roll, aimed at a point up to `aim_off` (x, y, metres) off
/// the target centre.
pub fn random_view(
    rng: &mut impl Rng,
    intr: &Intrinsics,
    target: &Target,
    aim_off: (f64, f64),
) -> Isometry3<f64> {
    loop {
        let d = rng.gen_range(0.3..0.7);
        let tilt = rng.gen_range(0.0..40f64.to_radians());
        let az = rng.gen_range(0.0..2.0 * PI);
        let roll = rng.gen_range(0.0..2.0 * PI);
        let look = Point3::new(
            rng.gen_range(-aim_off.0..aim_off.0),
            rng.gen_range(-aim_off.1..aim_off.1),
            0.0,
        );
        let dir = Vector3::new(tilt.sin() * az.cos(), tilt.sin() * az.sin(), tilt.cos());
        let up = Vector3::new(roll.cos(), roll.sin(), 0.0);
        let Ok(p) = look_at(look + d * dir, look, up) else {
            continue;
        };
        let t_wc = target.pose * p;
        if all_dots_inside(intr, &t_wc, target, 4.0) {
            return t_wc;
        }
    }
}

/// The median (upper median for an even count) of `v`, sorting it.
pub fn median(v: &mut [f64]) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

/// The largest value of `v`, at least 0.
pub fn max(v: &[f64]) -> f64 {
    v.iter().copied().fold(0.0, f64::max)
}

/// The pose of `link` in a list of named link poses (`Arm::link_poses`, `link_poses_fk`).
pub fn pose_of(poses: &[(String, Isometry3<f64>)], link: &str) -> Isometry3<f64> {
    poses
        .iter()
        .find(|(n, _)| n == link)
        .unwrap_or_else(|| panic!("no link `{link}`"))
        .1
}

/// The first visual of `link` among the arm's visuals.
pub fn visual_of(
    visuals: &[homography_servo::robot::VisualInstance],
    link: &str,
) -> homography_servo::robot::VisualInstance {
    visuals
        .iter()
        .find(|v| v.link == link)
        .unwrap_or_else(|| panic!("no visual of `{link}`"))
        .clone()
}

/// `arm6.urdf` with a thin red pole (8 mm square, 0.8 m tall, centred 0.4 m up) fixed to
/// the base at `(x, y)`, written to a fresh folder named after `tag`; returns its path.
/// Tests use it as a link that stands between a camera and the target.
pub fn arm_with_pole(tag: &str, x: f64, y: f64) -> PathBuf {
    let dir = empty_dir(tag);
    let urdf = std::fs::read_to_string(repo().join("robots/arm6.urdf")).unwrap();
    let pole = format!(
        r#"  <link name="pole">
    <visual>
      <geometry><box size="0.008 0.008 0.8"/></geometry>
      <material name="pole_red"><color rgba="0.8 0.1 0.1 1"/></material>
    </visual>
  </link>
  <joint name="pole_mount" type="fixed">
    <parent link="base_link"/>
    <child link="pole"/>
    <origin xyz="{x} {y} 0.4" rpy="0 0 0"/>
  </joint>
</robot>"#
    );
    let path = dir.join("arm6_pole.urdf");
    std::fs::write(&path, urdf.replace("</robot>", &pole)).unwrap();
    path
}
