"""Step by step: the same loop as `run`, commands of one's own, observations, errors."""

import importlib.util

import numpy as np
import pytest

import homography_servo as hs
from conftest import DEFAULT, ROOT, assert_columns_equal_csv, assert_same_telemetry


def drive(sim):
    obs = sim.observation
    while not sim.done:
        obs = sim.step()
    return obs


@pytest.mark.parametrize("projected", [True, False])
def test_stepping_with_no_command_is_the_run(projected):
    run = hs.run(DEFAULT, projected=projected)
    sim = hs.Sim(DEFAULT, projected=projected)
    last = drive(sim)
    assert sim.stop_reason == run.stop_reason == "duration-elapsed"
    assert_same_telemetry(sim.telemetry(), run.telemetry)
    assert sim.summary()["converged"]
    assert last.t == run.telemetry["t"][-1]


def test_write_gives_the_cli_files(tmp_path):
    sim = hs.Sim(DEFAULT, projected=True)
    drive(sim)
    run = sim.write(tmp_path)
    assert run.converged
    assert_columns_equal_csv(sim.telemetry(), tmp_path / "telemetry.csv")
    assert (tmp_path / "summary.json").exists()


def test_observation_fields_and_the_law_it_shows():
    sim = hs.Sim(DEFAULT)
    obs = sim.observation
    assert obs.index == 0 and obs.t == 0.0
    image = obs.image
    assert image.shape == (480, 640, 3) and image.dtype == np.uint8
    assert image.min() < 60 and image.max() > 200, "dark dots on a light target"
    assert obs.features.shape == obs.desired_features.shape == (4, 2)
    assert not np.isnan(obs.features).any()
    assert obs.camera_pose.shape == (4, 4)
    np.testing.assert_allclose(obs.camera_pose[3], [0, 0, 0, 1])
    assert obs.joints.shape == (6,) and len(sim.joint_names) == 6
    servo = obs.servo
    assert servo.twist.shape == (6,) and servo.e_v.shape == servo.e_omega.shape == (3,)
    # The law's twist is what the run commands on that frame.
    nxt = sim.step()
    assert nxt.index == 1 and nxt.t == pytest.approx(sim.frame_dt)
    cmd = sim.telemetry()
    np.testing.assert_array_equal(
        [cmd[k][0] for k in ("vcmd_x", "vcmd_y", "vcmd_z", "wcmd_x", "wcmd_y", "wcmd_z")],
        servo.twist,
    )
    # G maps the reference pixels (the camera at t = 0 is the reference) onto the
    # current ones.
    for _ in range(10):
        later = sim.step()
    p = np.c_[obs.features, np.ones(4)] @ later.homography.T
    np.testing.assert_allclose(p[:, :2] / p[:, 2:], later.features, atol=0.05)
    assert np.abs(later.features - obs.features).max() > 1.0, "the camera moved"


def test_projected_has_no_image():
    sim = hs.Sim(DEFAULT, projected=True)
    assert sim.observation.image is None


def test_a_command_of_the_wrong_length_is_a_value_error():
    sim = hs.Sim(DEFAULT, projected=True)
    with pytest.raises(ValueError, match="6 values"):
        sim.step(twist=[0.0] * 5)
    with pytest.raises(ValueError, match="6 joints"):
        sim.step(joint_velocities=[0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="not finite"):
        sim.step(twist=[np.nan, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="not both"):
        sim.step(twist=[0.0] * 6, joint_velocities=[0.0] * 6)
    with pytest.raises(TypeError):
        sim.step(twist="fast")
    # Nothing moved: the run is still at its first frame.
    assert sim.observation.index == 0 and sim.telemetry()["t"].size == 0


def test_commands_go_through_the_limits_and_move_the_camera():
    sim = hs.Sim(DEFAULT, projected=True)
    z0 = sim.observation.camera_pose[:3, 3]
    axis = sim.observation.camera_pose[:3, 2]
    for _ in range(15):
        obs = sim.step(twist=[0.0, 0.0, 0.02, 0.0, 0.0, 0.0])
    moved = obs.camera_pose[:3, 3] - z0
    # Half a second at 2 cm/s along the optical axis (the first frames accelerate).
    assert 0.5 * 0.01 < moved @ axis < 1.2 * 0.01
    # Far too fast joint velocities are scaled to the limits, never beyond.
    tel = sim.telemetry()
    assert tel["velocity_saturated"].sum() == 0
    sim.step(joint_velocities=[100.0, 0, 0, 0, 0, 0])
    assert sim.telemetry()["velocity_saturated"][-1] == 1
    sim.reset()
    assert sim.observation.index == 0 and sim.telemetry()["t"].size == 0


def test_a_step_after_the_end_is_a_run_error():
    sim = hs.Sim(DEFAULT, projected=True, set={"sim.duration_s": 0.1})
    drive(sim)
    with pytest.raises(hs.RunError, match="ended"):
        sim.step()


def test_own_law_example_converges():
    spec = importlib.util.spec_from_file_location(
        "own_law", ROOT / "python" / "examples" / "own_law.py"
    )
    own_law = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(own_law)
    summary = own_law.main(DEFAULT, projected=True)
    assert summary["converged"], summary
    assert summary["final_translation_error_mm"] < 1.0
