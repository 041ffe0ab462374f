//! The camera on its own thread (`sim.overlap_camera`, with ≥ 1 frame of latency) changes
//! the wall time, never the results: the telemetry is the same as with the camera inline.

use std::path::Path;

use homography_servo::scenario::Scenario;
use homography_servo::sim::runner::{run_scenario, FeatureMode, RunOptions};

fn setup_env() {
    if std::env::var_os("XDG_RUNTIME_DIR").is_none() {
        let d = std::env::temp_dir().join(format!("hs-xdg-{}", std::process::id()));
        let _ = std::fs::create_dir_all(&d);
        use std::os::unix::fs::PermissionsExt;
        let _ = std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o700));
        std::env::set_var("XDG_RUNTIME_DIR", d);
    }
}

fn telemetry(set: &[&str], features: FeatureMode) -> (String, homography_servo::report::Summary) {
    setup_env();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/regulation.toml");
    let mut s = Scenario::from_file(&path).unwrap();
    s.apply_overrides(set).unwrap();
    let out = run_scenario(
        &s,
        &s.default_base_dir(),
        &RunOptions {
            features,
            ..Default::default()
        },
    )
    .unwrap();
    (format!("{:?}", out.rows), out.summary)
}

#[test]
fn overlapped_camera_gives_the_inline_telemetry() {
    for (latency, features, extra) in [
        (
            "camera.latency_frames=1",
            FeatureMode::Projected,
            "camera.pixel_noise_px=0.3",
        ),
        (
            "camera.latency_frames=2",
            FeatureMode::Projected,
            "camera.dropout_probability=0.2",
        ),
        (
            "camera.latency_frames=1",
            FeatureMode::Rendered,
            "camera.pixel_noise_px=0.0",
        ),
    ] {
        let common = [
            latency,
            extra,
            "sim.duration_s=1.5",
            "stop.on_feature_loss=hold",
            "stop.feature_loss_grace_frames=5",
        ];
        let mut inline: Vec<&str> = common.to_vec();
        inline.push("sim.overlap_camera=false");
        let mut overlapped: Vec<&str> = common.to_vec();
        overlapped.push("sim.overlap_camera=true");
        let (a, sa) = telemetry(&inline, features);
        let (b, sb) = telemetry(&overlapped, features);
        assert_eq!(a, b, "{latency} {extra} {features:?}: the modes differ");
        assert_eq!(sa.stop_reason, sb.stop_reason);
        assert!(sa.frames_with_features > 30, "{}", sa.frames_with_features);
        println!(
            "{latency} {extra} {features:?}: identical; wall inline {:.3} s, overlapped {:.3} s",
            sa.wall_time_s, sb.wall_time_s
        );
    }
}
