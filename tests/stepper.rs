//! The step-wise loop: stepped with the law it is the run; a caller's commands go through
//! the mapping's limits and move the camera as commanded; bad commands are refused.

mod common;

use common::{run_with, scenario, setup_env};
use homography_servo::geometry::Twist;
use homography_servo::na::Vector3;
use homography_servo::sim::runner::{FeatureMode, Stepper};
use homography_servo::sim::{Command, StepError};

fn stepper(set: &[&str]) -> Stepper {
    setup_env();
    let s = scenario("regulation.toml", set);
    Stepper::new(&s, &s.default_base_dir(), FeatureMode::Projected).unwrap()
}

fn drive(st: &mut Stepper) {
    while !st.done() {
        st.step(&Command::Law).unwrap();
    }
}

#[test]
fn stepping_with_the_law_is_the_run() {
    // With a frame of latency `run` renders on the camera thread and the stepper inline:
    // the telemetry must still be the same, row for row.
    for set in [
        &["camera.pixel_noise_px=0.3"][..],
        &["camera.latency_frames=1"][..],
    ] {
        let s = scenario("regulation.toml", set);
        let run = run_with(&s, FeatureMode::Projected);
        let mut st = stepper(set);
        drive(&mut st);
        assert_eq!(st.rows(), &run.rows[..], "{set:?}");
        assert_eq!(st.stop().unwrap().reason, run.summary.stop_reason);
        let summary = st.summary();
        assert!(summary.converged, "{set:?}: {}", summary.stop_message);
        assert_eq!(
            summary.final_translation_error_mm,
            run.summary.final_translation_error_mm
        );
    }
}

#[test]
fn a_twist_moves_the_camera_along_its_optical_axis() {
    let mut st = stepper(&["sim.duration_s=2.0"]);
    let p0 = st.observation().camera_pose;
    let v = 0.02;
    let frames = 30;
    for _ in 0..frames {
        let forward = Twist::new(Vector3::new(0.0, 0.0, v), Vector3::zeros());
        st.step(&Command::Twist(forward)).unwrap();
    }
    let p1 = st.observation().camera_pose;
    let axis = p0.rotation * Vector3::z();
    let along = (p1.translation.vector - p0.translation.vector).dot(&axis);
    let expected = v * frames as f64 * st.frame_dt();
    // The joints' motors take a few frames to reach the command.
    assert!(
        along > 0.8 * expected && along < 1.05 * expected,
        "{along} m along the axis, {expected} commanded"
    );
    let sideways = (p1.translation.vector - p0.translation.vector - axis * along).norm();
    assert!(sideways < 0.1 * expected, "{sideways} m sideways");
    let rows = st.rows();
    assert_eq!(rows.last().unwrap().twist_cmd, [0.0, 0.0, v, 0.0, 0.0, 0.0]);
}

#[test]
fn joint_velocities_are_limited_and_bad_commands_refused() {
    let mut st = stepper(&["sim.duration_s=0.2"]);
    let too_short = st.step(&Command::JointVelocities(vec![0.1; 3]));
    assert_eq!(
        too_short,
        Err(StepError::CommandLength {
            expected: 6,
            got: 3
        })
    );
    let nan = st.step(&Command::JointVelocities(vec![f64::NAN; 6]));
    assert!(matches!(nan, Err(StepError::NotFinite { .. })));
    assert!(st.rows().is_empty(), "a refused command moves nothing");
    st.step(&Command::JointVelocities(vec![
        50.0, 0.0, 0.0, 0.0, 0.0, 0.0,
    ]))
    .unwrap();
    let row = &st.rows()[0];
    assert!(row.velocity_saturated && row.twist_cmd.iter().all(|v| v.is_nan()));
    drive(&mut st);
    assert!(matches!(st.step(&Command::Law), Err(StepError::Ended(_))));
}
