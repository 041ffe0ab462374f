//! The camera on its own thread (`sim.overlap_camera`, with ≥ 1 frame of latency) changes
//! the wall time, never the results: the telemetry is the same as with the camera inline.

use homography_servo::sim::runner::FeatureMode;

mod common;

fn telemetry(set: &[&str], features: FeatureMode) -> (String, homography_servo::report::Summary) {
    let out = common::run_with(&common::scenario("regulation.toml", set), features);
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
